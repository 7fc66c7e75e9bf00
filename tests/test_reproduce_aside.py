"""The reproduction's asides: an experiment's computing in a second process, beside the rest."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from condyle import DataFileError
from condyle.batch import pool as batch_pool
from condyle.report import Experiment, Result, reproduce
from condyle.report.runner import FAILED, OK, SKIPPED, Interrupted

#: Seconds the Ctrl-C test waits at most for the second process to start its aside.
START_TIMEOUT = 120.0
#: Seconds the second process's aside would sleep if nobody killed it.
ASLEEP_SECONDS = 60.0


def _answers_ctrl_c():
    return signal.getsignal(signal.SIGINT) is signal.default_int_handler


def _where(data_dir):
    """An aside: the process it ran in, and whether a Ctrl-C is a KeyboardInterrupt there."""
    return {"pid": os.getpid(), "answers": _answers_ctrl_c()}


def _written_here(ctx, computed):
    return Result(f"computed in {computed['pid']}, written in {os.getpid()}",
                  numbers={"computed_pid": computed["pid"], "written_pid": os.getpid(),
                           "answers": computed.get("answers")})


def _dies_aside(data_dir):
    """An aside whose second process dies (as one killed, or one that never started)."""
    import multiprocessing

    if multiprocessing.parent_process() is not None:
        os._exit(3)
    return {"pid": os.getpid()}


def _bad_file(data_dir):
    raise DataFileError(data_dir / "x.txt", "expected 15 columns, found 11", line=24, column=12)


def _asleep(data_dir):
    (data_dir / "pid").write_text(str(os.getpid()))
    time.sleep(ASLEEP_SECONDS)
    return {"pid": os.getpid()}


def _here(ctx):
    return Result("here", numbers={"pid": os.getpid()})


def _interrupted_once_the_aside_runs(ctx):
    deadline = time.monotonic() + START_TIMEOUT
    while not (ctx.data_dir / "pid").is_file() and time.monotonic() < deadline:
        time.sleep(0.05)
    raise KeyboardInterrupt


ASIDE = Experiment("aside", "Computed aside", _written_here, aside=_where)
HERE = Experiment("here", "Run here", _here)
BAD_ASIDE = Experiment("badaside", "Reads a bad file aside", _written_here, aside=_bad_file,
                       needs=("x.txt",))
MISSING = Experiment("missing", "Needs a file", _written_here, aside=_where,
                     needs=("absent.txt",))


def test_an_aside_is_computed_in_a_second_process_and_written_here(tmp_path):
    lines = []
    report = reproduce(None, tmp_path, experiments=[HERE, ASIDE], progress=lines.append)
    assert [o.status for o in report.outcomes] == [OK, OK]
    numbers = report.outcomes[1].result.numbers
    assert numbers["written_pid"] == os.getpid() != numbers["computed_pid"]
    # Ctrl-C is this process's to answer (a KeyboardInterrupt), not the second's.
    assert numbers["answers"] is False and _answers_ctrl_c()
    # Every experiment's two lines; the aside's start first, saying where it runs.
    assert len(lines) == 4
    assert lines[0] == "[2/2] aside: Computed aside ... (in a second process, beside the others)"
    assert lines[1] == "[1/2] here: Run here ..." and lines[-1].startswith("[2/2] aside: ok in")
    saved = json.loads((tmp_path / "results.json").read_text())["experiments"][1]
    assert saved["numbers"]["computed_pid"] == numbers["computed_pid"]


def test_an_aside_alone_or_on_one_core_runs_here(tmp_path, monkeypatch):
    alone = reproduce(None, tmp_path / "alone", experiments=[ASIDE])
    assert alone.outcomes[0].result.numbers["computed_pid"] == os.getpid()
    monkeypatch.setattr(batch_pool, "available_cores", lambda: 1)
    one_core = reproduce(None, tmp_path / "one", experiments=[HERE, ASIDE])
    assert one_core.outcomes[1].result.numbers["computed_pid"] == os.getpid()


def test_an_aside_whose_process_dies_is_computed_here(tmp_path):
    dies = Experiment("dies", "Its process dies", _written_here, aside=_dies_aside)
    report = reproduce(None, tmp_path, experiments=[HERE, dies])
    assert [o.status for o in report.outcomes] == [OK, OK]
    assert report.outcomes[1].result.numbers["computed_pid"] == os.getpid()


def test_an_aside_s_error_is_reported_as_if_it_ran_here(tmp_path):
    (tmp_path / "x.txt").write_text("1 2 3\n")
    aside = reproduce(tmp_path, tmp_path / "out", experiments=[HERE, BAD_ASIDE, MISSING])
    alone = reproduce(tmp_path, tmp_path / "alone", experiments=[BAD_ASIDE])
    assert [o.status for o in aside.outcomes] == [OK, FAILED, SKIPPED]
    failed = aside.outcomes[1]
    assert failed.reason == alone.outcomes[0].reason
    assert failed.reason.endswith("x.txt, line 24, column 12: expected 15 columns, found 11")
    assert aside.outcomes[2].reason.startswith("needs absent.txt, not found in")


def test_ctrl_c_kills_the_second_process_and_keeps_the_report(tmp_path):
    interrupted = Experiment("stop", "Interrupted", _interrupted_once_the_aside_runs)
    asleep = Experiment("asleep", "Asleep aside", _written_here, aside=_asleep)
    with pytest.raises(Interrupted) as stop:
        reproduce(tmp_path, tmp_path / "out", experiments=[interrupted, asleep])
    pid = int((tmp_path / "pid").read_text())
    with pytest.raises(ProcessLookupError):  # killed and reaped, not left to sleep
        os.kill(pid, 0)
    assert [o.reason for o in stop.value.report.outcomes] == ["not run: interrupted"] * 2
    assert (tmp_path / "out" / "report.md").is_file()
    assert not [p for p in (tmp_path / "out").iterdir() if ".tmp" in p.name]


_FAKES = """
import os, time
from pathlib import Path
from condyle.report import Experiment, Result

def done(data_dir):
    Path(data_dir, "pid").write_text(str(os.getpid()))
    return os.getpid()

def written(ctx, computed):
    return Result(f"computed in {computed}")

def waits(ctx):
    time.sleep(60)
    return Result("waited")

EXPERIMENTS = (Experiment("waits", "Waits", waits),
               Experiment("done", "Done aside", written, aside=done))
"""
_CLI = """
import sys
sys.path.insert(0, sys.argv[1])
import fakes
from condyle.cli import main
from condyle.cli._interrupt import own_process
from condyle.report import runner
runner.EXPERIMENTS = fakes.EXPERIMENTS
own_process()  # this program is condyle's, as the console script's
sys.exit(main(["reproduce", "--data", sys.argv[1], "-o", sys.argv[2], "--quiet"]))
"""


@pytest.mark.slow
def test_ctrl_c_at_a_terminal_is_answered_by_this_process_alone(tmp_path):
    # A terminal's Ctrl-C reaches the whole process group: the second process, its aside
    # done and waiting for work, must not answer it with a traceback of its own.
    (tmp_path / "fakes.py").write_text(_FAKES)
    proc = subprocess.Popen([sys.executable, "-c", _CLI, str(tmp_path), str(tmp_path / "out")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + START_TIMEOUT
    while not (tmp_path / "pid").is_file() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)  # its result sent back: the process waits for work
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=START_TIMEOUT)
    assert proc.returncode == 130
    assert err == ("condyle reproduce: interrupted; the report of the 0 experiments run is in "
                   f"{tmp_path / 'out' / 'report.html'}\n")
