"""A job that hangs: ended at the study's timeout, recorded as failed, the study goes on."""

from __future__ import annotations

import concurrent.futures as cf
import sys
import time
from pathlib import Path

import pytest

from condyle import CondyleError
from condyle.batch import SerialExecutor, WorkerPool, load_study, run
from condyle.batch import runner as runner_module
from condyle.batch.study import DEFAULT_TIMEOUT_S, parse_timeout
from condyle.cli import main
from condyle.dask import warm_up
from helpers import sleepy

#: Wall-clock seconds a test of a hanging job may take, pool start included.
BUDGET_S = 10.0


@pytest.fixture
def stand_in(monkeypatch):
    """Jobs run by :func:`helpers.sleepy.execute` (``hang*`` recordings hang), which the
    runner gives the scheduler for :func:`condyle.batch.jobs.execute`."""
    monkeypatch.setattr(runner_module, "execute", sleepy.execute)
    sleepy.RELEASE.clear()
    yield
    sleepy.RELEASE.set()  # a thread pool's hanging jobs end with the test


def _by_recording(result):
    return {r["recording"]: r for r in result.rows}


def test_a_hanging_job_in_a_process_pool_is_ended_and_retried(tmp_path, stand_in):
    path = sleepy.hanging_study(tmp_path, timeout="1s", names=("a", "hang"))
    pool = WorkerPool(1)
    try:
        # The pool started first (seconds on a loaded machine): the run's time is the limit's.
        pool.submit(sleepy.execute, "fit-joint", "a.txt", {}).result()
        worker = pool.pids()
        start = time.monotonic()
        res = run(path, pool, summary=False)
        elapsed = time.monotonic() - start
        assert all(p not in pool.pids() for p in worker)  # the hanging worker was killed
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
    assert elapsed < BUDGET_S
    rows = _by_recording(res)
    assert res.n_failed == 1 and not res.success
    assert {name: r["status"] for name, r in rows.items()} == {"a.txt": "ok",
                                                               "hang.txt": "failed"}
    assert rows["hang.txt"]["error"] == (
        "timed out: s/hang.txt/fit-joint ran past the study's timeout of 1 s and was ended (a "
        "re-run tries it again; raise `timeout` in the study file)")
    assert pool.renewals == 1
    # A re-run tries it again (and only it): here it does not hang.
    sleepy.RELEASE.set()
    again = run(path, SerialExecutor(), summary=False)
    assert again.n_run == 1 and again.success


class Renewable(cf.Executor):
    """Threads that can be renewed, like WorkerPool (a hanging thread is left behind)."""

    slots = 1

    def __init__(self):
        self.renewals, self.submitted = 0, []
        self.threads = cf.ThreadPoolExecutor(1)
        self.old = []

    def submit(self, fn, /, *args, **kwargs):
        self.submitted.append(args[1])
        return self.threads.submit(fn, *args, **kwargs)

    def renew(self):
        self.old.append(self.threads)
        self.threads = cf.ThreadPoolExecutor(1)
        self.renewals += 1

    def shutdown(self, wait=True, *, cancel_futures=False):
        for threads in (*self.old, self.threads):
            threads.shutdown(wait=wait, cancel_futures=cancel_futures)


def test_the_jobs_behind_a_hanging_one_in_a_renewed_pool_run_again(tmp_path, stand_in):
    path = sleepy.hanging_study(tmp_path, names=("hang", "x", "y"))
    renewable = Renewable()
    try:
        res = run(path, renewable, summary=False)
    finally:
        sleepy.RELEASE.set()
        renewable.shutdown(cancel_futures=True)
    rows = _by_recording(res)
    assert {name: r["status"] for name, r in rows.items()} == {
        "hang.txt": "failed", "x.txt": "ok", "y.txt": "ok"}
    assert renewable.renewals == 1
    # x and y were in the pool with the hanging job: submitted again to the new one.
    assert sorted(Path(p).name for p in renewable.submitted) == [
        "hang.txt", "x.txt", "x.txt", "y.txt", "y.txt"]


def test_a_job_that_cannot_be_killed_is_given_up_and_the_study_goes_on(tmp_path, stand_in):
    path = sleepy.hanging_study(tmp_path, names=("hang", "a", "b"))
    with cf.ThreadPoolExecutor(1) as threads:  # one thread: the others wait behind the hang
        start = time.monotonic()
        res = run(path, threads, summary=False)
        elapsed = time.monotonic() - start
        sleepy.RELEASE.set()  # the abandoned job ends; its late result is ignored
    assert elapsed < BUDGET_S
    rows = _by_recording(res)
    assert rows["hang.txt"]["status"] == "failed"
    assert "timed out: s/hang.txt/fit-joint" in rows["hang.txt"]["error"]
    assert "timeout of 0.5 s" in rows["hang.txt"]["error"]
    # Its one thread still busy with the job given up, the others ran once it ended (here
    # after the run) or, waiting, timed out too: none was left unrecorded.
    assert set(rows) == {"hang.txt", "a.txt", "b.txt"}


def test_a_queued_job_does_not_time_out_while_it_waits(tmp_path, monkeypatch):
    """Jobs behind a slow one in a pool's queue: their time starts when a worker is free."""
    def slow(kind, path, options, upstream=None):
        time.sleep(0.3)
        return sleepy.execute(kind, path, options, upstream)

    monkeypatch.setattr(runner_module, "execute", slow)

    class Queued(cf.ThreadPoolExecutor):
        """Futures that say they run from submission (a Dask cluster's, a pool's call queue)."""

        slots = 1  # but it says how many jobs it runs at once, like WorkerPool

        def submit(self, fn, /, *args, **kwargs):
            future = cf.Future()
            future.set_running_or_notify_cancel()
            inner = super().submit(fn, *args, **kwargs)
            inner.add_done_callback(lambda f: future.set_result(f.result()))
            return future

    path = sleepy.hanging_study(tmp_path, timeout="0.5s", names=("a", "b", "c", "d"))
    with Queued(1) as queued:
        res = run(path, queued, summary=False)
    assert res.success, [r["error"] for r in res.rows]  # 4 x 0.3 s > 0.5 s, each < 0.5 s


def test_the_cli_prints_the_timed_out_job_and_exits_1(tmp_path, stand_in, capsys, monkeypatch):
    path = sleepy.hanging_study(tmp_path, names=("hang", "a"))

    class Threads(cf.ThreadPoolExecutor):
        def shutdown(self, wait=True, **kwargs):  # the CLI's pool: its hanging thread let go
            sleepy.RELEASE.set()
            super().shutdown(wait, **kwargs)

    monkeypatch.setattr("condyle.batch.default_executor", lambda n=None: Threads(2))
    rc = main(["batch", str(path), "--quiet", "--no-summary"])
    err = capsys.readouterr().err
    assert rc == 1
    assert "failed: s hang.txt fit-joint: timed out: s/hang.txt/fit-joint ran past" in err


@pytest.mark.parametrize(("value", "seconds"), [
    ('"10m"', 600.0), ('"1h30m"', 5400.0), ("90", 90.0), ("2.5", 2.5), ('"45s"', 45.0)])
def test_timeout_values(tmp_path, value, seconds):
    path = sleepy.hanging_study(tmp_path, timeout="1s")
    path.write_text(path.read_text().replace('timeout = "1s"', f"timeout = {value}"))
    assert load_study(path).timeout_s == seconds == parse_timeout(eval(value))


def test_the_default_timeout(tmp_path):
    path = sleepy.hanging_study(tmp_path)
    path.write_text(path.read_text().replace('timeout = "0.5s"\n', ""))
    assert load_study(path).timeout_s == DEFAULT_TIMEOUT_S == 3600


@pytest.mark.parametrize("value", ['"soon"', "0", "-3", "nan", "inf", "1e300", "true", '""',
                                   "[1]", '"10x"', "99999999999999999999"])
def test_bad_timeouts_are_one_line_naming_the_key(tmp_path, value):
    path = sleepy.hanging_study(tmp_path)
    path.write_text(path.read_text().replace('timeout = "0.5s"', f"timeout = {value}"))
    with pytest.raises(CondyleError, match=r"study\.toml: timeout: expected seconds in "
                                           r"\(0, 604800\] or a duration like \"10m\""):
        load_study(path)


# ---------------------------------------------------------------------- --workers 1


def _alive(pid):
    """Whether process ``pid`` runs (a zombie, killed and not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


needs_fork = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="forked workers on Linux only (elsewhere the pool spawns)")


@needs_fork
def test_a_forked_pool_ends_a_hanging_job_at_the_timeout(tmp_path, stand_in):
    path = sleepy.hanging_study(tmp_path, timeout="0.5s", names=("a", "hang", "b"))
    pool = WorkerPool(1, start_method="fork")
    seen = []
    real_submit = pool.submit

    def submit(fn, /, *args, **kwargs):  # the workers' pids, to see them gone
        future = real_submit(fn, *args, **kwargs)
        seen.extend(pool.pids())
        return future

    pool.submit = submit
    warm_up()  # this process's kernels, which the pool loads before it forks: not timed here
    start = time.monotonic()
    try:
        res = run(path, pool, summary=False)
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
    elapsed = time.monotonic() - start
    rows = _by_recording(res)
    assert {name: r["status"] for name, r in rows.items()} == {
        "a.txt": "ok", "hang.txt": "failed", "b.txt": "ok"}
    assert rows["hang.txt"]["error"].startswith(
        "timed out: s/hang.txt/fit-joint ran past the study's timeout of 0.5 s and was ended")
    assert pool.renewals == 1 and seen  # the pool renewed: the hanging worker killed
    assert elapsed < BUDGET_S  # a forked worker starts in milliseconds
    deadline = time.monotonic() + 5
    while _alive(seen[0]) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(seen[0])  # the hanging worker was killed


@needs_fork
def test_a_forked_worker_that_dies_costs_only_its_job(tmp_path, stand_in):
    path = sleepy.hanging_study(tmp_path, timeout="1m", names=("a", "die", "b"))
    with WorkerPool(1, start_method="fork") as pool:
        res = run(path, pool, summary=False)
    rows = _by_recording(res)
    assert {name: r["status"] for name, r in rows.items()} == {
        "a.txt": "ok", "die.txt": "failed", "b.txt": "ok"}
    assert rows["die.txt"]["error"] == ("its worker died 2 times while it ran alone (killed, "
                                        "or out of memory)")


@needs_fork
def test_the_cli_with_one_worker_ends_a_hanging_job(tmp_path, stand_in, capsys):
    path = sleepy.hanging_study(tmp_path, names=("hang", "a"))
    warm_up()  # the kernels, loaded once before the worker is forked: not timed here
    start = time.monotonic()
    rc = main(["batch", str(path), "--workers", "1", "--quiet", "--no-summary"])
    assert time.monotonic() - start < BUDGET_S
    err = capsys.readouterr().err
    assert rc == 1
    assert "failed: s hang.txt fit-joint: timed out: s/hang.txt/fit-joint ran past" in err


def test_a_pool_starts_its_workers_one_of_two_ways():
    with pytest.raises(CondyleError, match=r"Expected `start_method` to be one of spawn, fork, "
                                           r"got 'forkserver'\."):
        WorkerPool(1, start_method="forkserver")
