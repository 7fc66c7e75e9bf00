"""Timing shared by the benchmark scripts (run them as ``python benchmarks/NAME.py``)."""

from __future__ import annotations

import os
import time


def best_of(func, repeat, clock=time.perf_counter):
    """Run ``func`` ``repeat`` times; return (the shortest time in s, the last output).

    ``clock`` is wall time by default; ``time.process_time`` counts only this
    process's CPU time, so that other load on a shared machine does not count.
    """
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = clock()
        out = func()
        best = min(best, clock() - t0)
    return best, out


def timed(func):
    """Run ``func`` once: ``(wall s, CPU s of every thread, CPU s of this thread, output)``.

    ``time.process_time`` counts the CPU time of all the process's threads (what
    ``os.times()`` reports, but in nanoseconds rather than its 10 ms ticks);
    ``time.thread_time`` that of the calling thread, which in a threaded run is its
    share of the chunks and the work that was not shared out.
    """
    w0, c0, m0 = time.perf_counter(), time.process_time(), time.thread_time()
    out = func()
    return (time.perf_counter() - w0, time.process_time() - c0, time.thread_time() - m0, out)


def paired_speedup(one, two, repeat, threads=2):
    """``two`` (on ``threads`` threads) against ``one`` (one thread), in ``repeat`` pairs.

    Each pair runs both now, in alternating order, so that a change of the
    machine's load hits both sides. Returns a dict: ``best``, the ratio of the
    two sides' shortest wall times (each the run least disturbed by other load),
    and ``median``, the median of the pairs' ratios; for those shortest runs
    ``wall1``, ``cpu1``, ``wall2``, ``cpu2``, ``main2`` (s) and ``cores``
    (``cpu2 / wall2``: the cores the threaded run got). From each side's run of
    least CPU time: ``overhead`` (threaded over one-thread CPU: what the threads
    cost beyond the work) and ``bound``, the speedup the CPU times allow if each
    thread had a core of its own, ``cpu1 / (serial + (cpu2 - serial) / threads)``,
    where the serial part is what the calling thread spent beyond the other
    threads' average (it takes chunks too). A wall ratio below
    ``bound`` is the machine's other load; ``bound`` itself below the goal is a
    shortfall of the code.
    """
    runs1, runs2 = [], []
    for r in range(repeat):
        if r % 2 == 0:
            runs1.append(timed(one))
            runs2.append(timed(two))
        else:
            runs2.append(timed(two))
            runs1.append(timed(one))
    ratios = sorted(a[0] / b[0] for a, b in zip(runs1, runs2, strict=True))
    wall1, cpu1, _, _ = min(runs1, key=lambda t: t[0])
    wall2, cpu2, main2, _ = min(runs2, key=lambda t: t[0])
    # The bound from each side's least CPU time: other load inflates CPU time too (shared
    # caches), less than wall time.
    least1 = min(t[1] for t in runs1)
    _, least2, least_main2, _ = min(runs2, key=lambda t: t[1])
    # The calling thread takes a share of the chunks beside the serial part: what it spent
    # beyond the other threads' average share is the serial part.
    serial = max(least_main2 - (least2 - least_main2) / max(threads - 1, 1), 0.0)
    bound = least1 / (serial + max(least2 - serial, 0.0) / threads)
    return {"best": wall1 / wall2, "median": ratios[len(ratios) // 2], "wall1": wall1,
            "cpu1": cpu1, "wall2": wall2, "cpu2": cpu2, "main2": main2, "cores": cpu2 / wall2,
            "overhead": least2 / least1, "bound": bound}


def speedup_line(label, s):
    """One line of :func:`paired_speedup`'s numbers."""
    return (f"{label}: {s['best']:.2f}x wall (shortest of each; median pair {s['median']:.2f}x): "
            f"one thread {s['wall1'] * 1e3:.0f} ms wall / {s['cpu1'] * 1e3:.0f} ms CPU, "
            f"threaded {s['wall2'] * 1e3:.0f} ms wall / {s['cpu2'] * 1e3:.0f} ms CPU "
            f"({s['main2'] * 1e3:.0f} ms on the calling thread): {s['cores']:.2f} cores used, "
            f"CPU overhead {s['overhead']:.2f}x, CPU-time bound {s['bound']:.2f}x")


# ---------------------------------------------------------------------- --json
#: Figures a benchmark chose to record (see :func:`record`), for ``--json``.
FIGURES = []


def record(what, value, unit="", against=""):
    """Note one figure for ``--json`` (the benchmark still prints it as it likes).

    ``against`` says what it is compared with, e.g. ``"63x a 4x4-matrix chain"``.
    """
    FIGURES.append({"what": what, "value": float(value), "unit": unit, "against": against})


class _Tee:
    """Writes to the terminal and keeps a copy."""

    def __init__(self, stream):
        self.stream, self.parts = stream, []

    def write(self, text):
        self.parts.append(text)
        return self.stream.write(text)

    def flush(self):
        self.stream.flush()


def _machine():
    import platform
    import re
    from pathlib import Path

    import numpy

    cpu = platform.processor() or platform.machine()
    info = Path("/proc/cpuinfo")
    if info.is_file():
        names = re.findall(r"^model name\s*:\s*(.+)$", info.read_text(), re.M)
        cpu = names[0].strip() if names else cpu
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {"cpu": cpu, "cores": cores, "system": f"{platform.system()} {platform.machine()}",
            "python": platform.python_version(), "numpy": numpy.__version__}


def run_json(json_path, script, args):
    """Run a benchmark script as ``__main__`` and write what it printed and recorded as JSON.

    The file holds the command, the date, the machine, the load average before and
    after, the wall time, the figures of :func:`record` and the printed output.
    """
    import ast
    import datetime
    import json
    import runpy
    import sys
    from pathlib import Path

    import _bench

    script = Path(script)
    sys.path.insert(0, str(script.resolve().parent))
    sys.argv = [str(script), *args]
    _bench.FIGURES.clear()
    load = [os.getloadavg()[0]]
    tee, stdout = _Tee(sys.stdout), sys.stdout
    sys.stdout = tee
    t0 = time.perf_counter()
    try:
        runpy.run_path(str(script), run_name="__main__")
    except SystemExit as exc:
        if exc.code not in (None, 0):
            raise
    finally:
        sys.stdout = stdout
    seconds = time.perf_counter() - t0
    load.append(os.getloadavg()[0])
    doc = (ast.get_docstring(ast.parse(script.read_text(encoding="utf-8"))) or "").strip()
    out = {
        "command": " ".join(["python", f"benchmarks/{script.name}", *args]),
        "description": doc.split("\n\n")[0].replace("\n", " "),
        "date": datetime.date.today().isoformat(), "machine": _machine(), "load": load,
        "seconds": seconds, "figures": list(_bench.FIGURES), "output": "".join(tee.parts),
    }
    path = Path(json_path)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    tmp.replace(path)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(
        description="Run a benchmark and keep its figures: "
                    "python benchmarks/_bench.py --json OUT.json benchmarks/NAME.py [ARGS...]")
    parser.add_argument("--json", required=True, metavar="OUT", help="the JSON file to write")
    parser.add_argument("script", help="the benchmark, e.g. benchmarks/fk.py")
    parser.add_argument("args", nargs=argparse.REMAINDER, help="its own options")
    ns = parser.parse_args()
    run_json(ns.json, ns.script, ns.args)
