"""Every command with bad arguments: one line on stderr, exit status 2, no file made or changed.

Also Ctrl-C (status 130 within a second, one line, nothing half written, also during
start-up and in ``reproduce``, which keeps the report of what finished), out of memory,
and the input that used to hang.
"""

import os
import re
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from condyle import Finger
from condyle.cli import main
from condyle.ik import PointCloud
from helpers.files import snapshot
from helpers.fuzz import count_report

# Files the bad command lines refer to, made in the working folder.
_FILES = {
    "angles.csv": "theta1,theta2,theta3,theta4\n0,0.1,0.2,0.3\n",
    "bad.csv": "theta1,theta2,theta3,theta4\n0,0.1,oops,0.3\n",
    "targets.csv": "x,y,z\n0,10,85\n",
    "huge.csv": "x,y,z\n1e155,0,0\n",
    "complex.csv": "x,y,z\n1j,0,89\n",
    "xy.csv": "x,y\n" + "".join(f"{20 * np.cos(t):.6f},{10 * np.sin(t):.6f}\n"
                                for t in np.linspace(0, 2, 20)),
    "hostile.csv": "x,y\n1e200,1\n2,3\n4,-1\n-3,2\n",
    "bad.toml": "format = 'condyle-finger'\nalpha = " + "9" * 400 + "\n",
    "report.txt": "a file, not a folder\n",
}

BAD = [
    [],
    ["nonsense"],
    ["fk"],
    ["fk", "--theta", "0,0,0,0", "--bogus"],
    ["fk", "--theta", "1,2,3"],
    ["fk", "--theta", "nan,0,0,0"],
    ["fk", "--theta", "0,0,0,1e9"],
    ["fk", "--theta", "0,0,0,0", "--finger", "missing.toml"],
    ["fk", "--theta", "0,0,0,0", "--finger", "bad.toml"],
    ["fk", "--angles", "missing.csv"],
    ["fk", "--angles", "bad.csv", "-o", "out.csv"],
    ["fk", "--angles", "angles.csv", "-o", "no/such/folder/out.csv"],
    ["fk", "--angles", "angles.csv", "-o", "angles.csv"],
    ["workspace", "-n", "0"],
    ["workspace", "-n", "-5", "-o", "ws.csv"],
    ["workspace", "-n", "abc"],
    ["workspace", "-n", "10", "--seed", "-1"],
    ["workspace", "-n", "10", "--seed", "1.5"],
    ["workspace", "-n", "100000000", "-o", "x.npz"],
    ["workspace", "-n", "100000000", "-o", "x.csv"],
    ["ik"],
    ["ik", "--trajectory", "heart", "--method", "bogus"],
    ["ik", "--targets", "bad.csv"],
    ["ik", "--targets", "huge.csv", "-o", "out.csv"],
    ["ik", "--targets", "complex.csv"],
    ["ik", "--trajectory", "heart", "--tol", "-1"],
    ["ik", "--trajectory", "heart", "--method", "pcl", "-n", "0"],
    ["ik", "--trajectory", "heart", "--method", "pcl", "--cloud", "truncated.npz"],
    ["ik", "--trajectory", "heart", "--method", "pcl", "-n", "1000000000000", "-o", "o.csv"],
    ["ik", "--targets", "targets.csv", "-o", "targets.csv"],
    ["fit-joint"],
    ["fit-joint", "missing.mat"],
    ["fit-joint", "xy.csv", "--rows", "5:2"],
    ["fit-joint", "xy.csv", "--centre", "a,b"],
    ["fit-joint", "xy.csv", "--cv", "1"],
    ["fit-joint", "xy.csv", "--method", "paper"],
    ["fit-joint", "hostile.csv", "--method", "paper", "--centre", "0,0", "--model", "ellipse"],
    ["fit-joint", "xy.csv", "-o", "xy.csv"],
    ["fit-finger", "missing.txt"],
    ["fit-finger", "xy.csv", "-o", "finger.txt"],
    ["fit-finger", "xy.csv", "--holdout", "2"],
    ["track", "missing.txt", "--frames", "1:2"],
    ["track", "xy.csv", "--frames", "1:2", "-o", "out.txt"],
    ["reproduce", "--only", ""],
    ["reproduce", "--only", "nosuch"],
    ["reproduce", "--data", "missing_dir"],
    ["reproduce", "-o", "report.txt", "--only", "model"],
    ["animate", "--trajectory", "heart", "-o", "x.png"],
    ["animate", "--trajectory", "heart", "-o", "x.gif", "--fps", "0"],
    ["demo", "-o", "report.txt"],
    ["export", "paper", "-o", "model.txt"],
    ["export", "bad.toml", "-o", "model.xml"],
    ["export", "missing.toml", "-o", "model.osim"],
    ["export", "paper", "-o", "-"],
    ["convert", "xy.csv", "xy.csv"],
    ["convert", "missing.c3d", "out.trc"],
    ["convert", "xy.csv", "out.txt"],
]


@pytest.fixture
def bad_workdir(tmp_path, monkeypatch):
    for name, text in _FILES.items():
        (tmp_path / name).write_text(text)
    cloud = PointCloud.build(Finger.paper(), 50, seed=0).save(tmp_path / "cloud.npz")
    data = cloud.read_bytes()
    (tmp_path / "truncated.npz").write_bytes(data[: len(data) // 2])
    monkeypatch.chdir(tmp_path)
    return tmp_path


def run_cli(argv, capsys):
    """(exit status, stdout, stderr) of ``condyle argv`` run in this process."""
    try:
        code = main(argv)
    except SystemExit as stop:  # argparse's own exit, as the console script would see it
        code = stop.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("argv", BAD, ids=[" ".join(a) or "(nothing)" for a in BAD])
def test_bad_arguments_one_line_status_2_nothing_written(argv, bad_workdir, capsys):
    before = snapshot(bad_workdir)
    code, _, err = run_cli(argv, capsys)
    assert code == 2, err
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert "Traceback" not in err and err.startswith("condyle"), err
    assert snapshot(bad_workdir) == before


def _commands():
    from condyle.cli import build_parser

    return sorted(build_parser().commands)


@pytest.mark.parametrize("command", _commands())
def test_every_command_gives_one_line_for_an_unknown_option(command, bad_workdir, capsys):
    before = snapshot(bad_workdir)
    code, _, err = run_cli([command, "--no-such-option"], capsys)
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"condyle {command}: error: ") and "Traceback" not in err
    assert snapshot(bad_workdir) == before


def test_argparse_errors_are_one_line_with_the_command(capsys):
    code, _, err = run_cli(["workspace", "-n", "abc"], capsys)
    assert code == 2
    assert err == ("condyle workspace: error: argument -n: invalid int value: 'abc' "
                   "(see condyle workspace --help)\n")


def test_out_of_memory_is_one_line(bad_workdir, capsys, monkeypatch):
    import condyle.cli.kinematics as kin

    def too_big(*args, **kwargs):
        raise MemoryError("Unable to allocate 2.98 GiB")

    monkeypatch.setattr(kin, "sample_workspace", too_big)
    # Small enough to pass the memory check before the work; the work itself fails.
    code, _, err = run_cli(["workspace", "-n", "1000000", "-o", "x.csv", "--force"], capsys)
    assert code == 2
    assert err.startswith("condyle workspace: error: out of memory (Unable to allocate")
    assert err.count("\n") == 1 and not (bad_workdir / "x.csv").exists()


def test_the_hostile_rotated_ellipse_returns(bad_workdir):
    # It used to hang inside LAPACK, beyond the reach of Ctrl-C.
    proc = subprocess.run([sys.executable, "-m", "condyle.cli", "fit-joint", "hostile.csv",
                           "--centre", "0,0", "--rotated", "--model", "ellipse"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode in (0, 1), proc.stderr
    assert "Traceback" not in proc.stderr and "ellipse" in proc.stdout


# ------------------------------------------------------------------ Ctrl-C

CONDYLE = [sys.executable, "-c", "import sys, _condyle_cli; sys.exit(_condyle_cli.main())"]
# The two ways condyle is the program: the console script's entry point, python -m condyle.
ENTRY_POINTS = {"console script": CONDYLE, "python -m condyle": [sys.executable, "-m", "condyle"]}


def _interrupt(argv, *, after=None, when_line=None, cwd=None, timeout=120, command=CONDYLE):
    """Start ``condyle argv``, send SIGINT (after seconds, or once stderr shows a line).

    Returns (status, stderr, seconds from the signal to the exit).
    """
    proc = subprocess.Popen([*command, *argv], cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    lines = []
    if when_line is not None:
        deadline = time.monotonic() + timeout
        for line in proc.stderr:
            lines.append(line)
            if when_line in line or time.monotonic() > deadline:
                break
    else:
        time.sleep(after)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    proc.wait(timeout=timeout)
    return proc.returncode, "".join(lines) + rest, time.monotonic() - sent


@pytest.mark.slow
def test_ctrl_c_ends_a_long_write_within_a_second(tmp_path):
    code, err, seconds = _interrupt(["workspace", "-n", "5000000", "-o", "ws.csv"],
                                    after=3.0, cwd=tmp_path)
    assert code == 130
    assert err == "condyle workspace: interrupted\n"
    assert seconds < 1.0
    assert list(tmp_path.iterdir()) == []  # no output, no temporary


_STUCK = """
import signal, sys, time
from condyle.cli._interrupt import interrupt_guard, own_process
from condyle.tables import atomic_write
own_process()  # this program is condyle's, as the console script's
# The main thread never reacts, as when it is inside one long compiled call.
signal.signal(signal.SIGINT, lambda *args: None)
with interrupt_guard(lambda: print("stuck: interrupted", file=sys.stderr)):
    with atomic_write(sys.argv[1]) as fh:
        fh.write("half")
        print("ready", file=sys.stderr, flush=True)
        time.sleep(60)
"""


def test_ctrl_c_ends_even_a_main_thread_that_never_returns(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", _STUCK, str(tmp_path / "out.csv")],
                            stderr=subprocess.PIPE, text=True)
    assert proc.stderr.readline() == "ready\n"
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    err = proc.stderr.read()
    proc.wait(timeout=30)
    assert proc.returncode == 130 and err == "stuck: interrupted\n"
    assert time.monotonic() - sent < 1.0
    assert list(tmp_path.iterdir()) == []  # the temporary was removed


def test_ctrl_c_inside_a_compilers_callback_is_delivered_again_outside_it():
    # ctypes would print a KeyboardInterrupt raised in llvmlite's callbacks (numba compiling a
    # kernel) with its traceback and swallow it: the guard's handler raises none there, and
    # leaves the signal to its watcher to deliver again.
    from types import SimpleNamespace

    from condyle.cli import _interrupt

    def frame(filename, back=None):
        return SimpleNamespace(f_code=SimpleNamespace(co_filename=filename), f_back=back)

    callback = frame(os.path.join("site-packages", "llvmlite", "binding", "executionengine.py"))
    assert _interrupt._raise_interrupt(signal.SIGINT, callback) is None
    assert _interrupt._DEFERRED.is_set()  # for the watcher to deliver again
    _interrupt._DEFERRED.clear()
    with pytest.raises(KeyboardInterrupt):
        _interrupt._raise_interrupt(signal.SIGINT, frame(os.path.join("condyle", "cli", "x.py")))
    with pytest.raises(KeyboardInterrupt):
        _interrupt._raise_interrupt(signal.SIGINT, None)


def test_ctrl_c_in_python_that_llvmlite_calls_is_delivered_again_outside_it():
    # numba's event listener, run from the exit of llvmlite's lock inside a finalizer
    # (ObjectRef.__del__), which would print the KeyboardInterrupt and swallow it.
    from types import SimpleNamespace

    from condyle.cli import _interrupt

    def frame(filename, back=None):
        return SimpleNamespace(f_code=SimpleNamespace(co_filename=filename), f_back=back)

    finalizer = frame(os.path.join("site-packages", "llvmlite", "binding", "ffi.py"))
    listener = frame(os.path.join("site-packages", "numba", "core", "event.py"), finalizer)
    assert _interrupt._raise_interrupt(signal.SIGINT, listener) is None
    assert _interrupt._DEFERRED.is_set()
    _interrupt._DEFERRED.clear()
    with pytest.raises(KeyboardInterrupt):
        _interrupt._raise_interrupt(signal.SIGINT, frame("x.py", frame("y.py")))


@pytest.mark.parametrize("entry", list(ENTRY_POINTS))
@pytest.mark.parametrize("after", [0.15, 0.3, 0.45])  # past the interpreter's start (~0.03 s)
def test_ctrl_c_during_start_up_prints_no_traceback(after, entry, tmp_path):
    # python -m condyle imports the package before its __main__ runs: the package's
    # imports, then the command line's, then the command.
    code, err, _ = _interrupt(["workspace", "-n", "10"], after=after, cwd=tmp_path,
                              command=ENTRY_POINTS[entry])
    assert code == 130, err
    assert err.count("\n") == 1 and "interrupted" in err and "Traceback" not in err


_EMBEDDED = """
import signal, sys
from condyle.cli import main
if sys.argv[1] == "deaf":  # a main thread that does not answer Ctrl-C (a long compiled call)
    signal.signal(signal.SIGINT, lambda *args: None)
print("calling", file=sys.stderr, flush=True)
status = main(["finger", "workspace", "-n", sys.argv[2], "-o", "ws.csv"])
print(f"returned {status}", file=sys.stderr, flush=True)
"""


@pytest.mark.parametrize("host", [pytest.param("deaf", marks=pytest.mark.slow), "default"])
def test_ctrl_c_never_ends_a_program_that_calls_main(host, tmp_path):
    # condyle.cli.main() called as a function: the process is the caller's, never ended
    # by the watcher; an ordinary KeyboardInterrupt is the line and status 130 returned.
    n = 1_000_000 if host == "deaf" else 5_000_000  # several seconds of sampling and writing
    proc = subprocess.Popen([sys.executable, "-c", _EMBEDDED, host, str(n)], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stderr.readline() == "calling\n"
    # Ctrl-C once the command writes (its temporary file is there), not after a fixed
    # time: on a loaded machine a second can pass before the command line is parsed.
    deadline = time.monotonic() + 120
    while not any(tmp_path.iterdir()) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    if host == "deaf":
        time.sleep(1.5)  # three times the watcher's grace: it did not end the process
        assert proc.poll() is None, proc.stderr.read()
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0
    if host == "deaf":  # the command went on to the end
        assert err.endswith("wrote ws.csv\nreturned 0\n"), err
        assert (tmp_path / "ws.csv").read_text().count("\n") > n
    else:
        assert err == "condyle finger workspace: interrupted\nreturned 130\n"
        assert list(tmp_path.iterdir()) == []  # nothing half written


@pytest.mark.slow
def test_interrupted_reproduce_keeps_the_report_of_what_finished(tmp_path):
    out = tmp_path / "report"
    code, err, _ = _interrupt(["reproduce", "-o", str(out), "--only", "model,workspace,ik_heart"],
                              when_line="[2/3] workspace: Th", cwd=tmp_path)
    assert code == 130
    last = err.strip().splitlines()[-1]
    # Interrupted in the second experiment (or, on a very fast machine, just after it).
    assert re.match(r"condyle reproduce: interrupted; the report of the [12] experiment", last)
    md = (out / "report.md").read_text()
    assert "not run: interrupted" in md and "(Figs. 2-4)" in md
    assert not [p for p in out.iterdir() if ".tmp" in p.name]


def test_importing_condyle_leaves_ctrl_c_alone(tmp_path):
    # Only `python -m condyle` answers a Ctrl-C in its imports; a program importing condyle,
    # even one run with -m, keeps Python's KeyboardInterrupt.
    check = ("import signal, condyle; "
             "assert signal.getsignal(signal.SIGINT) is signal.default_int_handler")
    assert subprocess.run([sys.executable, "-c", check]).returncode == 0
    (tmp_path / "host.py").write_text(check)
    assert subprocess.run([sys.executable, "-m", "host"], cwd=tmp_path).returncode == 0


def test_the_entry_point_module_imports_nothing_first():
    # The console script's module must stay import-free so that it can catch a Ctrl-C.
    code = ("import sys; import _condyle_cli; "
            "sys.exit(1 if 'numpy' in sys.modules or 'condyle' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
    assert Path(sys.modules["condyle"].__file__).parent.parent.joinpath(
        "_condyle_cli.py").is_file()


# ------------------------------------------------------------------ random command lines

_VALUES = ["0", "-1", "3", "50", "1.5", "1e309", "nan", "-inf", "abc", "", "1,2", "0,0,0,0",
           "0,0.5,0.5,0.2", "1:2", "5:2", "3:", "heart", "circle", "paper", "paper-elliptic",
           "fit", "xy.csv", "angles.csv", "targets.csv", "bad.csv", "huge.csv", "bad.toml",
           "truncated.npz", "cloud.npz", "missing.csv", "out.csv", "out.json", "out.npz",
           "out.toml", "-"]
_FAST = ["fk", "workspace", "ik", "fit-joint", "fit-finger", "track", "convert"]


@st.composite
def command_lines(draw):
    from condyle.cli import build_parser

    command = draw(st.sampled_from(_FAST))
    parser = build_parser().commands[command]
    options = [a for a in parser._actions if a.option_strings and a.dest != "help"]
    argv = [command]
    positional = [a for a in parser._actions if not a.option_strings]
    argv += [draw(st.sampled_from(_VALUES)) for _ in positional]
    for action in draw(st.lists(st.sampled_from(options), max_size=5, unique_by=id)):
        argv.append(action.option_strings[0])
        if action.nargs != 0:
            argv.append(draw(st.sampled_from(action.choices or _VALUES)
                             if action.choices else st.sampled_from(_VALUES)))
    return argv


@settings(max_examples=int(os.environ.get("CONDYLE_FUZZ_EXAMPLES", "30")), deadline=None,
          suppress_health_check=list(HealthCheck))
@given(argv=command_lines())
def test_random_command_lines_end_cleanly(argv, tmp_path_factory, capsys):
    work = tmp_path_factory.mktemp("cli")
    for name, text in _FILES.items():
        (work / name).write_text(text)
    cloud = PointCloud.build(Finger.paper(), 50, seed=0).save(work / "cloud.npz").read_bytes()
    (work / "truncated.npz").write_bytes(cloud[: len(cloud) // 2])
    inputs = snapshot(work)
    old = os.getcwd()
    os.chdir(work)
    try:
        code, _, err = run_cli(argv, capsys)
    finally:
        os.chdir(old)
    OUTCOMES_CLI[code] += 1
    assert code in (0, 1, 2), (argv, err)
    assert "Traceback" not in err, (argv, err)
    if code == 2:
        assert err.count("\n") == 1, (argv, err)
    after = snapshot(work)
    changed = {p for p in inputs if after.get(p) != inputs[p]}
    # Only the -o file may change, and only when no other argument names it (an input).
    outputs = {argv[i + 1] for i, a in enumerate(argv[:-1]) if a in ("-o", "--output")}
    others = {a for i, a in enumerate(argv) if i == 0 or argv[i - 1] not in ("-o", "--output")}
    allowed = {str(work / o) for o in outputs - others}
    assert changed <= allowed, (argv, changed)  # an input is never changed or removed


OUTCOMES_CLI = Counter()


_report_counts = count_report(OUTCOMES_CLI, lambda k: f"random command line: exit {k}")


def test_a_closed_stdout_pipe_is_not_an_error():
    # condyle workspace | head -1: the reader goes away while condyle still writes.
    proc = subprocess.Popen([*CONDYLE, "workspace", "-n", "200000", "--seed", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().startswith("theta1_rad")
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 0
    assert "Traceback" not in err and "Error" not in err
