"""Shared fixtures: the paper's recordings, and the fingers and hands several modules use."""

from __future__ import annotations

import os
import shutil
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

import condyle
from condyle.hand import Hand
from helpers.export import FITTED_LIKE, fitted_finger
from helpers.hand import HAND
from helpers.paths import data_folder
from helpers.reproduction import run_demo

# No per-example deadline: the first call of a compiled kernel may load or
# compile it, and the machines the suite runs on are shared.
settings.register_profile("condyle", deadline=None, print_blob=True)
settings.load_profile("condyle")

# No "compiling its kernels once" line in the stderr the tests check (tests/test_kernels_cache.py
# turns it on where it is the subject).
os.environ["CONDYLE_COMPILE_NOTICE"] = "0"


#: Test files whose tests share no costly module-scoped fixture, and take minutes together:
#: under pytest-xdist (``make test``) their tests are spread over the workers one by one.
#: Every other file's tests run in one worker (an ``xdist_group`` of the file, for
#: ``--dist loadgroup``), so a module-scoped fixture (a Dask cluster, a hand fit) is built once.
SPREAD = ("tests/test_doc_commands.py", "tests/test_reproduce.py")
#: Tests of :data:`SPREAD` that share a session fixture's costly run, by the group they run
#: in together (one worker, so that the run is made once): the whole reproduction
#: (``demo_run``, :mod:`helpers.reproduction`), the guides' hand fit (:mod:`helpers.fit_memo`).
SHARING = {
    "tests/test_reproduce.py::test_the_whole_reproduction_on_the_recordings": "reproduction",
    "tests/test_doc_commands.py::test_every_shell_command_runs[reproduce.rst]": "reproduction",
    "tests/test_doc_commands.py::test_every_shell_command_runs[export.rst]": "hand-fit",
    "tests/test_doc_commands.py::test_every_shell_command_runs[hand.rst]": "hand-fit",
}


#: Tests that time a signal or a deadline to a second or so (test ids, or their starts): under
#: pytest-xdist each runs alone, the other workers waiting between two of their tests, so
#: that it sees the machine as a serial run does.
ALONE = ("tests/test_cli_bad_input.py::test_ctrl_c_",
         "tests/test_batch_timeout.py::test_a_hanging_job_in_a_process_pool_is_ended_and_retried",
         "tests/test_batch_timeout.py::test_a_job_that_cannot_be_killed_is_given_up")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Each test leaves the Ctrl-C handler as it found it (a handler left ignoring SIGINT
    is inherited by every later subprocess, whose Ctrl-C tests then fail: under
    pytest-xdist a worker runs another sequence of tests than a serial run).

    Under pytest-xdist, every test holds a shared lock and a test of :data:`ALONE` the
    exclusive one (behind a turnstile, so that it is not starved), across its set-up
    (module fixtures included), call and tear-down.
    """
    import signal

    handler = signal.getsignal(signal.SIGINT)
    workerinput = getattr(item.config, "workerinput", None)
    if workerinput is None:
        yield
    else:
        import fcntl
        import tempfile

        alone = item.nodeid.startswith(ALONE)
        stem = Path(tempfile.gettempdir()) / f"condyle-tests-{workerinput['testrunuid']}"
        with open(f"{stem}.turnstile", "a") as gate, open(f"{stem}.lock", "a") as lock:
            fcntl.flock(gate, fcntl.LOCK_EX)
            fcntl.flock(lock, fcntl.LOCK_EX if alone else fcntl.LOCK_SH)
            if not alone:
                fcntl.flock(gate, fcntl.LOCK_UN)
            yield  # the files' closing releases the locks
    if handler is not None:
        signal.signal(signal.SIGINT, handler)


#: The units of work (a file's group, a group of :data:`SHARING`, or another test of
#: :data:`SPREAD`) that take longest under
#: ``make test``, with their seconds (the sum of their tests' durations, two workers, on a
#: loaded machine: the numbers only order them; units of 150 s or more listed). Under
#: pytest-xdist they are handed out first, longest first, so that none starts late while the
#: other worker runs out of work; the others follow, those with the most tests first, as
#: pytest-xdist orders them by default.
LONGEST = {
    "tests/test_export_cli.py": 818.0,
    "reproduction": 602.0,
    "tests/test_docs.py": 507.0,
    "tests/test_batch_chaos.py": 498.0,
    "tests/test_ik_newton.py": 415.0,
    "hand-fit": 391.0,
    "tests/test_hand_fit.py": 331.0,
    "tests/test_cli_outputs.py": 323.0,
    "tests/test_hand_validate.py": 293.0,
    "tests/test_doc_commands.py::test_every_shell_command_runs[batch.rst]": 243.0,
    "tests/test_kernels_lm.py": 238.0,
    "tests/test_batch_runner.py": 163.0,
    "tests/test_hand_opposition.py": 156.0,
    "tests/test_doc_commands.py::test_every_shell_command_runs[fit-finger.rst]": 151.0,
}


def _unit(nodeid):
    """The unit of work a test belongs to under ``--dist loadgroup``."""
    path = nodeid.split("::")[0]
    if nodeid in SHARING:
        return SHARING[nodeid]
    return nodeid if path in SPREAD else path


def pytest_configure(config):
    if config.pluginmanager.hasplugin("xdist"):
        # The units in the order pytest_collection_modifyitems gives them (not re-sorted by
        # their number of tests).
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(config, items):
    if not config.pluginmanager.hasplugin("xdist"):  # its marker is unknown without it
        return
    for item in items:
        if item.nodeid.split("::")[0] not in SPREAD or item.nodeid in SHARING:
            item.add_marker(pytest.mark.xdist_group(_unit(item.nodeid)))
    if getattr(config, "workerinput", None) is not None:  # a worker: its collection's order
        count = Counter(_unit(item.nodeid) for item in items)
        # sorted() is stable: a unit's tests keep their order.
        items[:] = sorted(items, key=lambda item: (-LONGEST.get(_unit(item.nodeid), 0.0),
                                                   -count[_unit(item.nodeid)]))


@pytest.fixture(scope="session")
def data_dir():
    """The folder of the paper's recordings (``../shared/data`` beside the repository).

    Skips when it is absent, except under CI, where its absence is a failure.
    """
    path = data_folder()
    if not path.is_dir():
        if os.environ.get("CI"):
            pytest.fail(f"data folder {path} is missing under CI")
        pytest.skip(f"data folder {path} is absent (set CONDYLE_DATA to point at it)")
    return path


#: The environment variable naming a folder for the whole reproduction (``demo_run``) to copy
#: its report into (``.ci/run`` sets it to ``demo-output``, where ``make docs`` and ``make
#: check-report`` find it, so neither runs a reproduction of its own).
KEEP_REPRODUCTION = "CONDYLE_KEEP_REPRODUCTION"


@pytest.fixture(scope="session")
def demo_run(data_dir, tmp_path_factory):
    """The reproduce guide's ``condyle demo`` on the recordings, run once for the tests that
    check it (:class:`helpers.reproduction.DemoRun`).

    Its report is copied into ``$CONDYLE_KEEP_REPRODUCTION`` where that is set; the kept
    folder must be new or empty, so that it holds only what this run wrote.
    """
    kept = os.environ.get(KEEP_REPRODUCTION)
    if kept:
        path = Path(kept)
        if path.exists() and (not path.is_dir() or any(path.iterdir())):
            pytest.fail(f"{KEEP_REPRODUCTION}={kept}: expected a new or empty folder")
    run = run_demo(data_dir, tmp_path_factory.mktemp("demo-run"))
    if kept:
        shutil.copytree(run.out, kept, dirs_exist_ok=True)
    return run


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(params=["paper", "paper_elliptic"])
def finger(request):
    return getattr(condyle.Finger, request.param)()


@pytest.fixture(scope="module", params=["paper", "paper_elliptic", "fitted", "fitted_like"])
def export_finger(request):
    """The exporters' four fingers: the paper's two, one fitted by condyle (once), one like it."""
    if request.param == "fitted":
        return fitted_finger()
    if request.param == "fitted_like":
        return FITTED_LIKE
    return getattr(condyle.Finger, request.param)()


@pytest.fixture(scope="session")
def hand():
    """The tests' hand (:data:`helpers.hand.HAND`): 190 mm by 85 mm, right, elliptic joints."""
    return HAND


@pytest.fixture(scope="session", params=[True, False], ids=["elliptic", "circular"])
def any_hand(request):
    """The tests' hand (190 mm by 85 mm, right) with elliptic and with circular joints."""
    return Hand.from_anthropometry(190.0, 85.0, elliptic=request.param)
