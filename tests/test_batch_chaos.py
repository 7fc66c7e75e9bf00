"""Chaos: a study on a process pool and on a LocalCluster, a worker killed, then the client.

Each run of ``condyle batch`` is a process of its own. One worker is killed
(SIGKILL) mid-run, then the client is interrupted (SIGINT), resumed and
killed (SIGKILL), and resumed to the end: the table must equal an
undisturbed run's, with no duplicate row, and no process the clients
started may outlive them.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from condyle.batch import SerialExecutor, read_results, run
from helpers.batch import comparable, synthetic_recording
from helpers.optional import require

pytestmark = pytest.mark.slow

N_RECORDINGS = 16
#: Frames per recording: a joint fit of about half a second, so a run can be caught mid-way.
N_FRAMES = 3000
#: Seconds for a condition (records on disk, a process gone) before the test fails.
WAIT_S = 120
#: Seconds a client's processes may take to end after it has.
ORPHAN_S = 15


def _study(root):
    for k in range(N_RECORDINGS):
        synthetic_recording(root / "rec" / f"r{k:02d}.txt", k + 1, abduction=0.0,
                            n_frames=N_FRAMES)
    body = ('jobs = ["fit-joint"]\n[fit-joint]\ncv = 5\n'
            '[[subjects]]\nname = "a"\nrecordings = ["rec/r0*.txt"]\n'
            '[[subjects]]\nname = "b"\nrecordings = ["rec/r1*.txt"]\n')
    (root / "ref.toml").write_text('output = "ref"\n' + body)
    path = root / "study.toml"
    path.write_text('output = "out"\n' + body)
    return path


def _records(root):
    return len(list((root / "out" / "subjects").rglob("*.json")))


def _wait(condition, what):
    deadline = time.monotonic() + WAIT_S
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def _start(path, where):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    return subprocess.Popen([sys.executable, "-m", "condyle", "batch", str(path), *where,
                             "--quiet", "--no-summary"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _family(proc, seen):
    """Every process the client has started (kept in ``seen``), now."""
    import psutil

    try:
        for child in psutil.Process(proc.pid).children(recursive=True):
            seen[child.pid] = child
    except psutil.NoSuchProcess:
        pass
    return seen


def _workers(proc):
    """The client's worker processes (not multiprocessing's resource tracker)."""
    import psutil

    out = []
    for child in psutil.Process(proc.pid).children(recursive=True):
        try:
            line = " ".join(child.cmdline())
        except psutil.Error:
            continue
        if "spawn_main" in line and "resource_tracker" not in line:
            out.append(child)
    return out


def _no_orphans(seen):
    import psutil

    _, alive = psutil.wait_procs(list(seen.values()), timeout=ORPHAN_S)
    assert not alive, f"processes outlived their client: {[p.pid for p in alive]}"


def _disturbed(path, root, where):
    seen = {}
    # 1. A worker killed mid-run: only its job is run again.
    proc = _start(path, where)
    _wait(lambda: _records(root) >= 2, "the first records")
    _family(proc, seen)
    _wait(lambda: len(_workers(proc)) >= 1, "a worker")
    os.kill(_workers(proc)[0].pid, signal.SIGKILL)
    before = _records(root)
    _wait(lambda: _records(root) >= before + 2 or proc.poll() is not None, "jobs after the kill")
    _family(proc, seen)
    # 2. Ctrl-C of the client: it ends, its workers with it, every finished job recorded.
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=WAIT_S)
    assert proc.returncode in (0, 1, 130), err
    assert "Traceback" not in err, err
    _no_orphans(seen)
    kept = _records(root)
    assert 3 <= kept < N_RECORDINGS, "interrupted too late to test anything"
    # 3. Resumed, then SIGKILL of the client: its workers die with it.
    proc = _start(path, where)
    _wait(lambda: _records(root) > kept or proc.poll() is not None, "a resumed job")
    _wait(lambda: len(_family(proc, seen)) > 0 or proc.poll() is not None, "its workers")
    _family(proc, seen)
    proc.kill()
    proc.communicate(timeout=WAIT_S)
    _no_orphans(seen)
    assert _records(root) < N_RECORDINGS, "killed too late to test anything"
    # 4. Resumed to the end.
    proc = _start(path, where)
    out, err = proc.communicate(timeout=10 * WAIT_S)
    assert proc.returncode == 0, err
    assert "skipped as complete" in out and "Traceback" not in err


@pytest.fixture(scope="module")
def undisturbed(tmp_path_factory):
    """The table of the study run serially, undisturbed (one run for both executors: the
    studies are the same, recordings and all)."""
    root = tmp_path_factory.mktemp("undisturbed")
    _study(root)
    reference = run(root / "ref.toml", SerialExecutor(), quiet=True, summary=False)
    assert reference.success and reference.n_jobs == N_RECORDINGS
    return comparable(read_results(reference.paths["csv"]))


@pytest.mark.parametrize("where", [["--workers", "2"], ["--dask", "local:2"]],
                         ids=["process-pool", "local-cluster"])
def test_killed_workers_and_clients_leave_the_table_of_an_undisturbed_run(tmp_path, where,
                                                                          undisturbed):
    require("psutil")
    if where[0] == "--dask":
        require("distributed")
    path = _study(tmp_path)
    _disturbed(path, tmp_path, where)
    rows = read_results(tmp_path / "out" / "results.csv")
    keys = [(r["subject"], r["recording"], r["job"], r["model"]) for r in rows]
    assert len(keys) == len(set(keys)) == 2 * N_RECORDINGS  # no duplicate rows
    assert comparable(rows) == undisturbed
