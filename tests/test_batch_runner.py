"""The batch runner: fits of known fingers, failure kept to its jobs, resume, outputs, CLI."""

from __future__ import annotations

import concurrent.futures as cf
import json
import math

import numpy as np
import pytest

import condyle
from condyle.batch import (
    RESULT_COLUMNS,
    SerialExecutor,
    WorkerPool,
    load_study,
    read_results,
    run,
)
from condyle.cli import main
from helpers.batch import (
    N_FRAMES,
    NOISE_MM,
    TRUE_ALPHA,
    CountingExecutor,
    comparable,
    make_study,
    synthetic_recording,
)
from helpers.optional import require
from helpers.progress import last_bar


def _by_id(result):
    return {(r["subject"], r["recording"], r["job"], r["model"]): r for r in result.rows}


def test_fits_recover_the_finger_and_tracking_uses_it(tmp_path):
    res = run(make_study(tmp_path, corrupt=False), SerialExecutor(), quiet=True)
    assert res.success, res.message
    assert res.n_jobs == 8 and res.n_run == 8 and res.n_failed == 0
    rows = _by_id(res)
    for rec in ("s1/a.txt", "s1/b.txt"):
        fit = rows["s1", rec, "fit-finger", "circular"]
        assert fit["converged"] and fit["n_frames"] == N_FRAMES
        assert fit["alpha"] == pytest.approx(TRUE_ALPHA, abs=0.02)
        assert fit["rms_mm"] < 3 * NOISE_MM and fit["holdout_rms_mm"] < 5 * NOISE_MM
        track = rows["s1", rec, "track", "circular"]
        assert track["converged"] and track["n_frames"] == N_FRAMES
        # The subject's finger is the calibration's (a.txt) fit: its alpha, for both.
        assert track["alpha"] == rows["s1", "s1/a.txt", "fit-finger", "circular"]["alpha"]
        assert track["rms_mm"] < 0.4  # PIP and DIP, which the IK never sees
    # The fitted finger and the tracked frames are written beside the records.
    finger = condyle.Finger.from_file(tmp_path / "out/subjects/s1/s1_a.txt.circular.finger.toml")
    assert finger.alpha == rows["s1", "s1/a.txt", "fit-finger", "circular"]["alpha"]
    table = tmp_path / "out/subjects/s1/s1_b.txt.circular.track.csv"
    values, _ = condyle.tables.read_table(table, ["frame", "pip_error_mm", "dip_error_mm"])
    assert values.shape == (N_FRAMES, 3)
    rms = np.sqrt(np.mean(values[:, 1:] ** 2))
    assert rms == pytest.approx(rows["s1", "s1/b.txt", "track", "circular"]["rms_mm"], rel=1e-8)


def test_the_bar_ends_full_and_the_csvs_load_without_options(tmp_path, capsys):
    pd = pytest.importorskip("pandas")
    path = make_study(tmp_path, corrupt=False)
    res = run(path, SerialExecutor(), progress=True, summary=False)
    assert last_bar(capsys.readouterr().err, "batch") == (res.n_jobs, res.n_jobs)
    run(path, SerialExecutor(), progress=True, summary=False)  # every job complete already
    assert last_bar(capsys.readouterr().err, "batch") == (res.n_jobs, res.n_jobs)
    track = tmp_path / "out/subjects/s1/s1_b.txt.circular.track.csv"
    for table in (track, res.paths["csv"]):
        frame = pd.read_csv(table)
        loaded = np.genfromtxt(table, delimiter=",", names=True, dtype=None, encoding="utf-8")
        assert list(loaded.dtype.names) == list(frame.columns) and len(loaded) == len(frame)
    assert len(pd.read_csv(track)) == N_FRAMES
    assert condyle.tables.read_sidecar(track)["comment"].startswith("condyle batch: track")


def test_corrupt_file_fails_only_its_jobs_and_keeps_the_reason(tmp_path, capsys):
    res = run(make_study(tmp_path), SerialExecutor(), quiet=True)
    assert not res.success and res.n_failed == 2
    failed = [r for r in res.rows if r["status"] != "ok"]
    assert {(r["recording"], r["job"]) for r in failed} == {("s2/d.txt", "fit-finger"),
                                                           ("s2/d.txt", "track")}
    fit = next(r for r in failed if r["job"] == "fit-finger")
    assert "d.txt, line 7, column 5" in fit["error"] and "'oops'" in fit["error"]
    assert math.isnan(fit["rms_mm"]) and not fit["converged"]
    # The other subject-mate is tracked with the subject's calibration (c.txt) fit.
    assert _by_id(res)["s2", "s2/c.txt", "track", "circular"]["status"] == "ok"
    # Its own tracking reads the corrupt file itself: the same reason.
    track = next(r for r in failed if r["job"] == "track")
    assert "line 7, column 5" in track["error"]


def test_failed_calibration_fails_the_subjects_tracking(tmp_path):
    path = make_study(tmp_path, corrupt=False)
    synthetic_recording(tmp_path / "s1" / "a.txt", 1, corrupt_line=3)
    res = run(path, SerialExecutor(), quiet=True)
    rows = _by_id(res)
    reason = rows["s1", "s1/b.txt", "track", "circular"]["error"]
    assert reason.startswith("not run: s1/s1/a.txt/fit-finger.circular failed: ")
    assert "a.txt, line 3" in reason
    assert rows["s1", "s1/b.txt", "fit-finger", "circular"]["status"] == "ok"
    assert rows["s2", "s2/d.txt", "track", "circular"]["status"] == "ok"


def test_second_run_does_no_work_and_changes_rerun_only_their_jobs(tmp_path):
    path = make_study(tmp_path)
    first = run(path, SerialExecutor(), quiet=True)
    records = sorted((tmp_path / "out/subjects").rglob("*.json"))
    stamps = [p.stat().st_mtime_ns for p in records]
    again = CountingExecutor()
    second = run(path, again, quiet=True)
    assert again.submitted == 0 and second.n_run == 0 and second.n_skipped == 8
    assert [p.stat().st_mtime_ns for p in records] == stamps
    assert comparable(second.rows) == comparable(first.rows)
    assert [r["time_s"] for r in second.rows] == [r["time_s"] for r in first.rows]
    # A changed recording reruns its own jobs; the repaired corrupt file its two.
    synthetic_recording(tmp_path / "s2" / "d.txt", 4)
    third = CountingExecutor()
    res = run(path, third, quiet=True)
    assert third.submitted == 2 and res.success
    # A changed option reruns the jobs of that kind (and what needs them).
    path.write_text(path.read_text().replace("max_nfev = 60", "max_nfev = 61"))
    fourth = CountingExecutor()
    run(path, fourth, quiet=True)
    assert fourth.submitted == 8


def test_interrupted_study_resumes(tmp_path):
    path = make_study(tmp_path, corrupt=False)
    first = run(path, SerialExecutor(), quiet=True)
    # An interruption between a job's outputs and its record; an output lost or edited.
    (tmp_path / "out/subjects/s1/s1_b.txt.track.circular.json").unlink()
    (tmp_path / "out/subjects/s2/s2_d.txt.circular.track.csv").unlink()
    toml = tmp_path / "out/subjects/s2/s2_c.txt.circular.finger.toml"
    toml.write_text(toml.read_text() + "# edited\n")
    counting = CountingExecutor()
    res = run(path, counting, quiet=True)
    # s2's fit reran, so its tracking keys are unchanged: the three jobs run, nothing else.
    assert counting.submitted == 3 and res.n_skipped == 5
    assert comparable(res.rows) == comparable(first.rows)
    forced = CountingExecutor()
    run(path, forced, quiet=True, force=True, summary=False)
    assert forced.submitted == 8


def test_unexpected_failure_is_kept_and_tried_again(tmp_path):
    class Broken(cf.Executor):
        def submit(self, fn, /, *args, **kwargs):
            future = cf.Future()
            future.set_exception(BrokenPipeError("worker lost"))
            return future

    class Closed(cf.Executor):
        def submit(self, fn, /, *args, **kwargs):
            raise RuntimeError("cannot schedule new futures after shutdown")

    path = make_study(tmp_path, corrupt=False)
    closed = run(path, Closed(), quiet=True, summary=False)
    assert closed.n_failed == 8 and "RuntimeError: cannot schedule" in closed.rows[0]["error"]
    res = run(path, Broken(), quiet=True, summary=False)
    assert res.n_failed == 4 + 4  # every fit lost, every tracking not run
    assert {r["error"] for r in res.rows if r["job"] == "fit-finger"} == {
        "the worker failed: BrokenPipeError: worker lost"}
    record = json.loads((tmp_path / "out/subjects/s1/s1_a.txt.fit-finger.circular.json")
                        .read_text())
    assert record["final"] is False
    counting = CountingExecutor()
    assert run(path, counting, quiet=True, summary=False).success
    assert counting.submitted == 8


def test_table_files_agree(tmp_path):
    require("pyarrow")
    import pyarrow.parquet as pq

    res = run(make_study(tmp_path), SerialExecutor(), quiet=True)
    csv_rows = read_results(res.paths["csv"])
    assert [tuple(r) for r in csv_rows] == [RESULT_COLUMNS] * len(res.rows)
    table = pq.read_table(res.paths["parquet"]).to_pylist()
    assert len(table) == len(csv_rows) == 8
    for from_csv, from_pq, mine in zip(csv_rows, table, res.rows, strict=True):
        for column in RESULT_COLUMNS:
            a, b, c = from_csv[column], from_pq[column], mine[column]
            if isinstance(c, float) and math.isnan(c):
                assert math.isnan(a) and b is None
            elif isinstance(c, float):
                assert a == pytest.approx(c, rel=1e-9) and b == c
            else:
                assert a == b == c
    html = res.paths["html"].read_text()
    assert html.count("data:image/png;base64,") == 2  # a plot per subject
    assert "http" not in html and html.count("<img ") == 2  # self-contained
    assert "line 7, column 5" in html


def test_read_results_refuses_other_tables(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("a,b\n1,2\n")
    with pytest.raises(condyle.CondyleError, match=r"x\.csv, line 1: not a condyle batch"):
        read_results(path)


def test_run_refuses_a_non_executor(tmp_path):
    with pytest.raises(condyle.CondyleError, match="Expected `executor` to be a concurrent"):
        run(make_study(tmp_path), executor="dask", quiet=True)


def test_process_pool_table_equals_serial(tmp_path):
    path = make_study(tmp_path)
    study = load_study(path)
    serial = run(study, SerialExecutor(), quiet=True, summary=False)
    pooled = run(study, None, quiet=True, summary=False, force=True)  # default: process pool
    assert pooled.n_run == 8
    assert comparable(pooled.rows) == comparable(serial.rows)


def test_a_forked_pool_is_the_serial_run_bit_for_bit(tmp_path):
    path = make_study(tmp_path)
    study = load_study(path)
    serial = run(study, SerialExecutor(), quiet=True, summary=False)
    files = {p: p.read_bytes() for p in (tmp_path / "out").rglob("*.toml")}
    with WorkerPool(1, start_method="fork") as pool:  # what --workers 1 runs
        forked = run(study, pool, quiet=True, summary=False, force=True)
    assert forked.n_run == 8 and forked.cpu_s > 0  # the worker's CPU time, sent back
    assert comparable(forked.rows) == comparable(serial.rows)  # floats compared exactly
    assert files and {p: p.read_bytes() for p in files} == files  # the fitted fingers too


def test_cli_runs_resumes_and_exits_1_on_a_failure(tmp_path, capsys, monkeypatch):
    import condyle.cli._common as common

    path = make_study(tmp_path)
    assert main(["batch", str(path), "--workers", "1", "--quiet"]) == 1
    out, err = capsys.readouterr()
    assert "batch: 8 jobs: 8 run, 0 skipped as complete, 2 failed" in out
    assert "failed: s2 s2/d.txt fit-finger: " in err and "line 7, column 5" in err
    assert main(["batch", str(path), "--workers", "1", "--quiet", "--no-summary"]) == 1
    assert "0 run, 8 skipped" in capsys.readouterr().out
    synthetic_recording(tmp_path / "s2" / "d.txt", 4)
    monkeypatch.setattr(common, "stderr_is_terminal", lambda: True)  # bars at a terminal only
    assert main(["batch", str(path), "--workers", "2"]) == 0
    out, err = capsys.readouterr()
    assert "2 run, 6 skipped" in out
    assert "batch:  75%" in err and "6/8" in err  # the bar on stderr, from the 6 complete
    assert last_bar(err, "batch") == (8, 8)


def test_cli_dask_without_a_scheduler_is_one_line(tmp_path, capsys):
    require("distributed")
    path = make_study(tmp_path)
    assert main(["batch", str(path), "--dask", "local:0"]) == 2
    assert "--dask local:0: expected local or local:N" in capsys.readouterr().err


def test_cli_dask_without_the_extra_says_what_to_install(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # as if not installed
    path = make_study(tmp_path)
    assert main(["batch", str(path), "--dask", "local"]) == 2
    err = capsys.readouterr().err
    assert err == ("condyle batch: error: --dask needs dask and distributed: "
                   "pip install '.[dask]' in condyle's source tree (or its wheel with "
                   "[dask])\n")
    assert not (tmp_path / "out").exists()


def test_joint_fits_and_marker_names(tmp_path):
    path = make_study(tmp_path, "[fit-joint]\ncv = 3\n", corrupt=False,
                      top='jobs = ["fit-joint"]\n')
    for name, seed in (("a", 1), ("b", 2)):  # flexion only: the finger keeps to one plane
        synthetic_recording(tmp_path / "s1" / f"{name}.txt", seed, abduction=0.0)
    # s2 names markers its recordings do not have: its jobs fail with the reason.
    path.write_text(path.read_text() + '[subjects.fit-joint]\nmarkers = ["dip", "nail"]\n')
    res = run(path, SerialExecutor(), quiet=True, summary=False)
    rows = _by_id(res)
    for rec in ("s1/a.txt", "s1/b.txt"):
        # The fingertip of a circular finger turns about the DIP landmark: a circle.
        circle, ellipse = rows["s1", rec, "fit-joint", "circle"], rows["s1", rec, "fit-joint",
                                                                         "ellipse"]
        assert circle["n_frames"] == ellipse["n_frames"] == N_FRAMES
        assert circle["converged"] and circle["rms_mm"] < 3 * NOISE_MM
        assert circle["holdout_rms_mm"] < 10 * NOISE_MM
    failed = [r for r in res.rows if r["status"] != "ok"]
    assert [r["recording"] for r in failed] == ["s2/c.txt", "s2/d.txt"]
    assert all("no marker 'nail' (it has metacarpal_base, mcp, pip, dip, tip); set "
               "fit-joint.markers in the study file" in r["error"] for r in failed)
    path.write_text(path.read_text().replace('jobs = ["fit-joint"]', "") + (
        '[subjects.fit-finger]\nlandmarks = ["base", "mcp", "pip", "dip", "tip"]\n'))
    res = run(path, SerialExecutor(), quiet=True, summary=False)
    fit = _by_id(res)["s2", "s2/c.txt", "fit-finger", "circular"]
    assert "no marker 'base'" in fit["error"] and "`landmarks` in the study file" in fit["error"]


def test_interrupt_then_resume_runs_only_what_was_left(tmp_path):
    class Interrupted(CountingExecutor):
        def submit(self, fn, /, *args, **kwargs):
            if self.submitted == 3:
                raise KeyboardInterrupt
            return super().submit(fn, *args, **kwargs)

    path = make_study(tmp_path, corrupt=False)
    with pytest.raises(KeyboardInterrupt):
        run(path, Interrupted(), quiet=True)
    assert len(list((tmp_path / "out/subjects").rglob("*.json"))) == 3
    assert not (tmp_path / "out/results.csv").exists()  # no table of a partial run
    counting = CountingExecutor()
    res = run(path, counting, quiet=True, summary=False)
    assert counting.submitted == 5 and res.n_skipped == 3 and res.success


def test_tracked_frames_keep_the_recordings_numbers(tmp_path):
    path = make_study(tmp_path, '[track]\nframes = "11:60"\nstep = 2\n', corrupt=False)
    rec = tmp_path / "s1" / "b.txt"
    lines = rec.read_text().splitlines()
    lines[14] = " ".join(["0"] * 15)  # frame 15 dropped (Leap Motion writes zeros)
    rec.write_text("\n".join(lines) + "\n")
    res = run(path, SerialExecutor(), quiet=True, summary=False)
    assert res.success, res.message
    values, _ = condyle.tables.read_table(
        tmp_path / "out/subjects/s1/s1_b.txt.circular.track.csv", ["frame"])
    expected = [f for f in range(11, 61, 2) if f != 15]
    assert values[:, 0].tolist() == expected
    assert _by_id(res)["s1", "s1/b.txt", "track", "circular"]["n_frames"] == len(expected)
    # The fit of that recording left the dropped frame out as well.
    assert _by_id(res)["s1", "s1/b.txt", "fit-finger", "circular"]["n_frames"] == N_FRAMES - 1


def test_an_output_that_cannot_be_written_fails_its_job(tmp_path):
    path = make_study(tmp_path, corrupt=False)
    blocked = tmp_path / "out/subjects/s1/s1_b.txt.circular.finger.toml"
    blocked.mkdir(parents=True)  # a folder where the fitted finger's file should go
    res = run(path, SerialExecutor(), quiet=True, summary=False)
    row = _by_id(res)["s1", "s1/b.txt", "fit-finger", "circular"]
    assert row["status"] == "failed" and row["error"].startswith("writing its outputs failed")
    assert res.n_failed == 1  # b.txt is tracked with the subject's finger, fitted to a.txt
    blocked.rmdir()
    assert run(path, SerialExecutor(), quiet=True, summary=False).n_run == 1


def test_run_gives_condyle_executors_without_a_warm_up_the_kernels(tmp_path, monkeypatch):
    import condyle.batch.runner as runner_module

    calls = []
    monkeypatch.setattr(runner_module, "warm_up", lambda: calls.append("kernels"))
    executor = SerialExecutor()
    assert executor.warm_up is None  # built by a user: no warm-up of its own
    assert executor.submit(math.sqrt, 4.0).result() == 2.0 and calls == []
    res = run(make_study(tmp_path, corrupt=False), executor, quiet=True, summary=False)
    assert res.success and calls == ["kernels"]  # given by the run, once before its jobs
    own = SerialExecutor(warm_up=lambda: calls.append("own"))
    run(make_study(tmp_path / "b", corrupt=False), own, quiet=True, summary=False)
    assert calls == ["kernels", "own"]  # an executor's own warm-up is kept
    assert WorkerPool(1).warm_up is None


def test_a_worker_lifeline_is_one_function():
    import condyle.batch.pool as pool
    import condyle.dask as cdask
    import condyle.lifeline as lifeline

    assert pool.die_with is cdask.die_with is lifeline.die_with
    assert pool.PARENT_POLL_S == cdask.PARENT_POLL_S == lifeline.PARENT_POLL_S
