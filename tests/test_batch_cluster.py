"""A study of the shared recordings and synthetic ones on a Dask LocalCluster (2 processes)."""

from __future__ import annotations

import concurrent.futures as cf

import pytest

from condyle.batch import SerialExecutor, read_results, run
from condyle.cli import main
from helpers.batch import close_rows, comparable, synthetic_recording
from helpers.optional import require

#: Relative agreement of a cluster's table with a serial run's (floats).
CLUSTER_RTOL = 1e-9

STUDY = """\
output = "{output}"
jobs = ["fit-finger", "track"]

[fit-finger]
model = "circular"
step = 10
max_nfev = 60

[[subjects]]
name = "circle"
recordings = ["{data}/Circle.txt"]
jobs = ["fit-finger", "track", "fit-joint"]
[subjects.track]
frames = "3030:3200"
[subjects.fit-joint]
step = 4

[[subjects]]
name = "square"
recordings = ["{data}/rectangular.txt"]
[subjects.fit-finger]
frames = "1:2700"
length_tolerance = 0.005
[subjects.track]
frames = "750:1050"

[[subjects]]
name = "synthetic"
recordings = ["synthetic/*.txt"]
calibration = "synthetic/a.txt"
[subjects.fit-finger]
registration = "rigid"
step = 1
"""


class Counting(cf.Executor):
    """Forwards to another executor, counting what it is given."""

    def __init__(self, inner):
        self.inner, self.submitted = inner, 0

    def submit(self, fn, /, *args, **kwargs):
        self.submitted += 1
        return self.inner.submit(fn, *args, **kwargs)


@pytest.fixture(scope="module")
def client():
    distributed = require("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=":0")
    with cluster, distributed.Client(cluster) as c:
        yield c


def _studies(root, data_dir):
    synthetic_recording(root / "synthetic" / "a.txt", 11)
    synthetic_recording(root / "synthetic" / "b.txt", 12)
    synthetic_recording(root / "synthetic" / "broken.txt", 13, corrupt_line=40)
    paths = {}
    for name in ("serial", "cluster"):
        paths[name] = root / f"{name}.toml"
        paths[name].write_text(STUDY.format(output=name, data=data_dir.resolve()))
    return paths


@pytest.mark.slow
def test_cluster_table_equals_serial_and_resumes(tmp_path, data_dir, client):
    paths = _studies(tmp_path, data_dir)
    serial = run(paths["serial"], SerialExecutor(), quiet=True, summary=False)
    executor = Counting(client.get_executor())
    first = run(paths["cluster"], executor, quiet=True)
    assert executor.submitted == first.n_jobs == 11
    assert len(first.rows) == 12  # the joint fit has a row per curve
    # The cluster's workers against a serial run in this process: equal to rounding (the
    # workers' BLAS may run single-threaded, as Dask's nanny sets it, this process's not; a
    # process pool is compared bit for bit in test_batch_runner).
    assert close_rows(first.rows, serial.rows, CLUSTER_RTOL)
    assert close_rows(read_results(first.paths["csv"]), read_results(serial.paths["csv"]),
                      CLUSTER_RTOL)
    # Both shared recordings fit and track within a fraction of a millimetre.
    ok = {(r["subject"], r["job"], r["model"]): r for r in first.rows if r["status"] == "ok"}
    for subject in ("circle", "square"):
        assert ok[subject, "fit-finger", "circular"]["rms_mm"] < 0.3
        assert ok[subject, "track", "circular"]["rms_mm"] < 1.0
    # The joint fits' cross-validation of Circle.txt has a fold that fails (held-out rms
    # inf): diverged, not ok, its numbers kept.
    joint = {r["model"]: r for r in first.rows if r["job"] == "fit-joint"}
    assert joint["ellipse"]["n_frames"] == 1519  # every 4th of 6073
    assert {r["status"] for r in joint.values()} == {"diverged"}
    assert joint["ellipse"]["holdout_rms_mm"] == float("inf")
    assert "diverged" in first.message
    broken = [r for r in first.rows if r["status"] == "failed"]
    assert {(r["recording"], r["job"]) for r in broken} == {
        ("synthetic/broken.txt", "fit-finger"), ("synthetic/broken.txt", "track")}
    assert all("broken.txt, line 40, column 5: 'oops' is not a number" in r["error"]
               for r in broken)
    # A second run does no work.
    again = Counting(client.get_executor())
    second = run(paths["cluster"], again, quiet=True)
    assert again.submitted == 0 and second.n_run == 0 and second.n_skipped == 11
    assert comparable(second.rows) == comparable(first.rows)


@pytest.mark.slow
def test_cli_on_a_scheduler_address(tmp_path, data_dir, client, capsys):
    paths = _studies(tmp_path, data_dir)
    address = client.scheduler.address
    assert main(["batch", str(paths["cluster"]), "--dask", address, "--quiet"]) == 1
    out = capsys.readouterr().out
    assert "11 jobs: 11 run, 0 skipped as complete, 3 failed (1 diverged)" in out
    assert main(["batch", str(paths["cluster"]), "--dask", address, "--quiet"]) == 1
    assert "0 run, 11 skipped" in capsys.readouterr().out


@pytest.mark.slow
def test_cli_starts_and_stops_a_local_cluster(tmp_path, capsys):
    require("distributed")
    synthetic_recording(tmp_path / "a.txt", 21)
    study = tmp_path / "study.toml"
    study.write_text('jobs = ["fit-joint"]\n[[subjects]]\nname = "s"\nrecordings = ["a.txt"]\n')
    assert main(["batch", str(study), "--dask", "local:1", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "batch: 1 job: 1 run, 0 skipped as complete, 0 failed" in out
    assert read_results(tmp_path / "batch-output" / "results.csv")[0]["status"] == "ok"


@pytest.mark.slow
def test_a_lost_scheduler_or_the_last_worker_gone_is_one_line_and_resumable(tmp_path,
                                                                            monkeypatch):
    distributed = require("distributed")
    import condyle.batch.schedule as schedule
    from condyle.batch import ClusterLostError
    from condyle.dask import ClusterExecutor, setup_workers

    monkeypatch.setattr(schedule, "HEARTBEAT_S", 0.05)
    for name in ("a", "b"):
        synthetic_recording(tmp_path / f"{name}.txt", 31, abduction=0.0)
    study = tmp_path / "study.toml"
    study.write_text('jobs = ["fit-joint"]\n[fit-joint]\ncv = 2\n'
                     '[[subjects]]\nname = "s"\nrecordings = ["*.txt"]\n')
    with distributed.LocalCluster(n_workers=0, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client:
        executor = ClusterExecutor(client, timeout=0.5)
        with pytest.raises(ClusterLostError, match=r"^the Dask cluster has no worker left "
                                                   r"\(for 0\.5 s\): 0 of 2 jobs done"):
            run(study, executor, quiet=True, summary=False)
        cluster.scale(1)
        client.wait_for_workers(1, timeout=60)
        setup_workers(client)
        assert executor.lost() is None
        res = run(study, executor, quiet=True, summary=False)
        assert res.success and res.n_run == 2
        cluster.close()  # the scheduler goes: the client cannot reach it
        with pytest.raises(ClusterLostError, match=r"^the Dask scheduler( tcp://\S+)? does "
                                                   r"not answer: 0 of 2 jobs done and recorded"):
            # Dask's own executor too (run makes it a ClusterExecutor of the same client).
            run(study, client.get_executor(), quiet=True, summary=False, force=True)
    assert run(study, SerialExecutor(), quiet=True, summary=False).n_run == 0  # resumable


@pytest.mark.slow
def test_a_job_past_its_timeout_is_ended_on_the_cluster(tmp_path, monkeypatch):
    """Its worker's process ended (its nanny starts another): not left running, hung."""
    import os
    import time

    distributed = require("distributed")
    from condyle.batch import runner as runner_module
    from condyle.dask import ClusterExecutor
    from helpers import sleepy

    monkeypatch.setattr(runner_module, "execute", sleepy.execute)
    path = sleepy.hanging_study(tmp_path, timeout="3s", names=("hang", "a", "b"))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client:
        before = set(client.run(os.getpid).values())
        executor = ClusterExecutor(client)
        res = run(path, executor, quiet=True, summary=False)
        after, deadline = set(), time.monotonic() + 60
        while (not after or after & before) and time.monotonic() < deadline:
            time.sleep(0.2)  # the ended worker goes, its nanny's new one comes
            after = {pid for pid in client.run(os.getpid, on_error="ignore").values()
                     if isinstance(pid, int)}
    rows = {r["recording"]: r for r in res.rows}
    assert {name: r["status"] for name, r in rows.items()} == {
        "hang.txt": "failed", "a.txt": "ok", "b.txt": "ok"}, [r["error"] for r in res.rows]
    assert "timed out: s/hang.txt/fit-joint" in rows["hang.txt"]["error"]
    # Cancelled only, the task would hold its worker's thread for good, in the same process.
    assert before and after and not before & after  # the hanging worker's process is gone
