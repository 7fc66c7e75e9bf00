"""The reproduction: registry, run, skip/fail handling, and the report it writes."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from condyle import CondyleError, DataFileError, Finger
from condyle.report import EXPERIMENTS, PUBLISHED, Experiment, Result, Row, reproduce
from condyle.report.document import Document
from condyle.report.runner import FAILED, OK, SKIPPED, Context, run_experiment

MIN_INK = 0.02


#: The whole reproduction takes about a minute on an idle 2-core machine.
REPRODUCE_HANG_SECONDS = 900.0

def assert_figure(path, size=None):
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        assert im.format == "PNG"
        if size is not None:
            assert im.size == size
        pixels = np.asarray(im.convert("L"), dtype=float)
    assert np.mean(pixels < 250) > MIN_INK, f"{path} looks blank"


# ---------------------------------------------------------------------- fake experiments
def _tiny_figure(ctx, name):
    from condyle.plot import new_figure

    fig = new_figure(3, 2)
    ax = fig.add_subplot()
    ax.plot([0, 1, 2], [0, 1, 0], lw=4)
    ax.set_xlabel("x (mm)")
    return ctx.save(fig, name, f"a tiny test figure {name}")


def _good(ctx):
    fig = _tiny_figure(ctx, "good.png")
    return Result("All is *well* with `good`.",
                  rows=(Row("a length", "about 2 mm", 2.5, 1e-9, unit="mm"),
                        Row("a ratio", "81.7 %", 80.5, 73.3, unit="%", fmt=".1f")),
                  figures=(fig,), numbers={"value": np.float64(2.5), "arr": np.arange(3)})


def _broken(ctx):
    raise ZeroDivisionError("division by zero in the fake")


def _bad_file(ctx):
    raise DataFileError(ctx.data("x.txt"), "expected 15 columns, found 11", line=24, column=12)


def _wrong_type(ctx):
    return {"not": "a Result"}


GOOD = Experiment("good", "A good experiment (Fig. 1)", _good, label="good")
BROKEN = Experiment("broken", "A broken experiment", _broken)
BAD_FILE = Experiment("badfile", "Reads a bad file", _bad_file, needs=("x.txt",))
NEEDS_DATA = Experiment("needsdata", "Needs a file", _good, needs=("absent.txt",))


# ---------------------------------------------------------------------- rows and documents
def test_row_cells_quote_the_paper_and_give_the_difference():
    row = Row("err", "\u00b12 mm", 2.5, 0.5, unit="mm")
    assert row.cells() == ("\u00b12 mm", "2.5 mm", "0.5 mm", "-2 mm")
    assert Row("r", "81.7 %", 80.5, 83.0, unit="%", fmt=".1f").cells()[3] == "+2.5 %"
    assert Row("n", "none", None, 1.0).cells() == ("none", "\u2014", "1", "\u2014")


@pytest.mark.parametrize(("row", "diff"), [
    (Row("e", "", 3.71, 5.69, unit="mm"), "+1.98 mm"),
    (Row("e", "", 3.26e-14, 1.1e-14, unit="mm"), "0"),           # both round-off
    (Row("e", "", 5.69, 5.6912, unit="mm"), "0"),                # below the last digit shown
    (Row("e", "", 0.0244, 0.0178, fmt=".4f"), "-0.0066"),
    (Row("n", "", 361.0, 258.0, fmt=".0f"), "-103"),
    (Row("r", "", 80.46, 73.31, unit="%", fmt=".1f"), "-7.1 %"),  # of the numbers, not the rounded
])
def test_differences_are_printed_to_the_numbers_precision(row, diff):
    assert row.cells()[3] == diff


def test_a_worse_better_procedure_gets_its_note():
    why = "it solves within the limits the paper ignores"
    worse = Row("largest error", "", 3.71, 5.69, unit="mm", note_if_worse=why)
    assert worse.worse and worse.note == why
    fewer = Row("solved", "", 361.0, 258.0, fmt=".0f", lower_is_better=False,
                note_if_worse=why)
    assert fewer.worse and fewer.note == why
    better = Row("largest error", "", 5.69, 3.71, unit="mm", note_if_worse=why)
    assert not better.worse and better.note == ""
    tie = Row("tip", "", 1.2e-14, 3.5e-14, unit="mm", note_if_worse=why)
    assert not tie.worse


def test_the_table_numbers_each_note(tmp_path):
    def worse(ctx):
        return Result("A worse row.", rows=(
            Row("largest error", "1 mm", 3.71, 5.69, unit="mm", note_if_worse="the limits."),
            Row("no reason", "1 mm", 1.0, 2.0, unit="mm")))

    exp = Experiment("worse", "A worse row", worse, label="worse")
    report = reproduce(None, tmp_path, experiments=[exp])
    md = report.paths["md"].read_text()
    assert "| worse | largest error | 1 mm | 3.71 mm | 5.69 mm | +1.98 mm [1] |" in md
    assert "- [1] worse, largest error: the limits." in md
    assert "- [2] worse, no reason: worse on this measure (no reason recorded)." in md
    saved = json.loads(report.paths["json"].read_text())["experiments"][0]["rows"][0]
    assert saved["note"] == "the limits." and saved["difference"] == pytest.approx(1.98)


def test_the_figures_get_the_options_that_show_the_findings(tmp_path, monkeypatch):
    import condyle.plot as plot
    from condyle.report import paper, runner

    seen = {}

    def spy(name):
        real = getattr(plot, name)

        def call(*args, **kwargs):
            seen[name] = (args, kwargs)
            return real(*args, **kwargs)
        return call

    for name in ("plot_workspace", "plot_ik"):
        monkeypatch.setattr(plot, name, spy(name))
    ctx = Context(None, tmp_path)
    paper.run_workspace(ctx)
    args, kwargs = seen["plot_workspace"]
    assert kwargs["labels"][0] == "paper's elliptic set"  # first: the elliptic colour, on top
    elliptic = args[0]
    np.testing.assert_allclose(elliptic.tips, Finger.paper_elliptic().fk(elliptic.theta))
    assert kwargs["compare"] is ctx.cache["workspace"]  # the circular cloud, second
    result = runner.run_ik_circle(ctx)
    assert "solid red band" in result.figures[0][1]


def test_the_dip_and_leap_figures_get_the_fitted_centre_raw_motion_and_frames(
        tmp_path, monkeypatch, data_dir):
    import condyle.plot as plot
    from condyle.report import recordings, runner

    seen = {}
    for name in ("plot_joint_fit", "plot_tracking"):
        real = getattr(plot, name)
        monkeypatch.setattr(plot, name, lambda *a, _real=real, _name=name, **k: (
            seen.__setitem__(_name, (a, k)), _real(*a, **k))[1])
    ctx = Context(data_dir, tmp_path)
    recordings.run_dip(ctx)
    _, kwargs = seen["plot_joint_fit"]
    assert list(kwargs["fitted"]) == ["circle, centre fitted (least squares)"]
    assert kwargs["raw"].shape == (1501, 3)
    runner.run_leap_square(ctx)  # the experiment, then recordings.leap_section
    (runs,), _ = seen["plot_tracking"]
    assert [r["frame"] for r in runs.values()] == list(recordings.LEAP_FRAMES.values())


def test_document_renders_the_same_content_twice(tmp_path):
    png = tmp_path / "f.png"
    Image.new("RGB", (4, 4), "red").save(png)
    doc = Document("T <1>")
    doc.heading("Part", status=FAILED)
    doc.paragraph("a `b` *c* <script>")
    doc.table(["x", "y|z"], [["1", "2"]], numeric=(1,))
    doc.figure(png, "a red square", tmp_path)
    doc.bullets(["one"])
    doc.preformatted("Traceback <x>")
    md, page = doc.markdown(), doc.html()
    assert "## Part \u2014 failed" in md and "![f.png](f.png)" in md and "*a red square*" in md
    assert "y\\|z" in md and "|---|---:|" in md
    assert "<script>" not in page and "&lt;script&gt;" in page
    assert "<code>b</code>" in page and "<em>c</em>" in page
    assert '<span class="failed">failed</span>' in page
    data = re.search(r'src="data:image/png;base64,([^"]+)"', page).group(1)
    assert base64.b64decode(data) == png.read_bytes()
    assert 'td class="num">2<' in page


# ---------------------------------------------------------------------- one experiment
def test_run_experiment_ok_skipped_and_failed(tmp_path):
    ctx = Context(None, tmp_path)
    ok = run_experiment(GOOD, ctx)
    assert ok.status == OK and ok.result.rows[0].quantity == "a length"
    assert (tmp_path / "good.png").is_file()
    skipped = run_experiment(NEEDS_DATA, ctx)
    assert skipped.status == SKIPPED and "no data folder given" in skipped.reason
    failed = run_experiment(BROKEN, ctx)
    assert failed.status == FAILED
    assert failed.reason == "ZeroDivisionError: division by zero in the fake"
    assert "Traceback" in failed.details
    wrong = run_experiment(Experiment("w", "w", _wrong_type), ctx)
    assert wrong.status == FAILED and "not Result" in wrong.reason


def test_a_data_file_error_is_reported_with_file_line_and_column(tmp_path):
    (tmp_path / "x.txt").write_text("1 2 3\n")
    outcome = run_experiment(BAD_FILE, Context(tmp_path, tmp_path))
    assert outcome.status == FAILED
    assert outcome.reason.endswith("x.txt, line 24, column 12: expected 15 columns, found 11")
    assert outcome.details == ""  # a user-facing error needs no traceback


def test_missing_file_in_a_data_folder_skips_with_the_name(tmp_path):
    outcome = run_experiment(NEEDS_DATA, Context(tmp_path, tmp_path))
    assert outcome.status == SKIPPED
    assert outcome.reason == f"needs absent.txt, not found in {tmp_path}"


# ---------------------------------------------------------------------- the whole run
def test_reproduce_writes_the_report_and_says_what_failed(tmp_path):
    lines = []
    report = reproduce(None, tmp_path / "out", experiments=[GOOD, BROKEN, NEEDS_DATA],
                       progress=lines.append)
    assert not report.success
    assert [o.status for o in report.outcomes] == [OK, FAILED, SKIPPED]
    assert report.message.startswith("1 of 3 experiments ran; 1 failed (broken); "
                                     "1 skipped (needsdata)")
    assert lines[0] == "[1/3] good: A good experiment (Fig. 1) ..."
    assert re.fullmatch(r"\[1/3\] good: ok in \d+\.\d s", lines[1])
    assert "failed" in lines[3] and "ZeroDivisionError" in lines[3]
    out = tmp_path / "out"
    assert sorted(p.name for p in out.iterdir()) == ["good.png", "report.html", "report.md",
                                                      "results.json"]
    md = (out / "report.md").read_text()
    assert "| good | a length | about 2 mm | 2.5 mm | < 1e-09 mm | -2.5 mm |" in md
    assert "| 81.7 % | 80.5 % | 73.3 % | -7.2 % |" in md
    assert "`broken` failed: ZeroDivisionError: division by zero in the fake" in md
    assert "`needsdata` skipped: needs absent.txt: no data folder given (--data)" in md
    assert "Exit status 1." in md
    assert "- `good.png`: a tiny test figure good.png" in md
    page = (out / "report.html").read_text()
    assert "data:image/png;base64," in page and 'src="good.png"' not in page
    results = json.loads((out / "results.json").read_text())
    assert results["success"] is False
    assert results["experiments"][0]["numbers"] == {"value": 2.5, "arr": [0, 1, 2]}
    assert results["experiments"][1]["reason"].startswith("ZeroDivisionError")


def test_reproduce_succeeds_when_only_skips(tmp_path):
    report = reproduce(None, tmp_path, experiments=[GOOD, NEEDS_DATA])
    assert report.success and len(report.skipped) == 1
    assert "Exit status 0." in report.paths["md"].read_text()


def test_reproduce_rejects_bad_arguments(tmp_path):
    with pytest.raises(CondyleError, match="no such folder"):
        reproduce(tmp_path / "nope", tmp_path)
    with pytest.raises(CondyleError, match="Unknown experiment 'nope'; expected one of model"):
        reproduce(None, tmp_path, experiments=["nope"])
    (tmp_path / "file").write_text("x")
    with pytest.raises(CondyleError, match="cannot create the folder"):
        reproduce(None, tmp_path / "file" / "out", experiments=[GOOD])


def test_the_registry_names_every_experiment_of_the_paper():
    names = [e.name for e in EXPERIMENTS]
    assert names == ["model", "workspace", "ik_heart", "ik_circle", "dip", "leap_circle",
                     "leap_square", "animation", "hand"]
    needs = {e.name: e.needs for e in EXPERIMENTS}
    assert needs["dip"] == ("Data1.mat",)
    assert needs["leap_circle"] == ("Circle.txt",) and needs["leap_square"] == ("rectangular.txt",)
    assert PUBLISHED["dip_mse_ellipse"] == "0.0196" and PUBLISHED["dip_mse_circle"] == "0.0244"
    assert PUBLISHED["dip_ratio"] == "81.7 %"
    assert PUBLISHED["pcl_heart"] == "\u00b12 mm" and PUBLISHED["pcl_circle"] == "maximum 6 mm"


# ---------------------------------------------------------------------- the paper's experiments
def test_simulated_experiments_write_their_figures(tmp_path):
    report = reproduce(None, tmp_path, experiments=["model", "workspace"])
    assert report.success, report.message
    sizes = {"joint_elliptic_vs_circular.png": (1300, 450),
             "finger_elliptic_vs_circular.png": (1100, 900), "workspace.png": (1400, 650)}
    for name, size in sizes.items():
        assert_figure(tmp_path / name, size)
    model = report.outcomes[0].result.numbers
    assert model["fk_check_max_error_mm"] < 1e-9


def test_ik_experiments_quote_the_paper_beside_both_methods(tmp_path):
    report = reproduce(None, tmp_path, experiments=["ik_heart", "ik_circle"])
    assert report.success, report.message
    heart, circle = ({r.quantity: r for r in o.result.rows} for o in report.outcomes)
    for rows in (heart, circle):
        pcl = rows["largest fingertip error, point-cloud IK"]
        assert 1.0 < pcl.ours_paper < 8.0  # a cloud of 8000 poses is millimetres apart
        assert rows["largest fingertip error, root-finding IK"].ours_paper < 1e-9
    assert heart["largest fingertip error, point-cloud IK"].paper == "\u00b12 mm"
    assert heart["largest fingertip error, point-cloud IK"].ours_better < 1e-9
    # part of the circle needs a hyperextended MCP: exact without the limits only
    assert circle["points solved exactly"].ours_paper == 361
    assert circle["points solved exactly"].ours_better == 258
    for name in ("ik_heart.png", "ik_circle.png"):
        assert_figure(tmp_path / name, (1700, 1000))
    md = (tmp_path / "report.md").read_text()
    assert "| IK heart (Fig. 7) | largest fingertip error, point-cloud IK | \u00b12 mm |" in md
    assert "| maximum 6 mm |" in md


def _write_leap_text(path, n_rows, bad_row=None):
    """A synthetic Leap Motion file: rows of 15 numbers, one short row if asked."""
    rng = np.random.default_rng(7)
    lines = []
    for i in range(n_rows):
        values = rng.normal(0, 30, 15 if i != bad_row else 11)
        lines.append(" ".join(f"{v:.4f}" for v in values))
    path.write_text("\n".join(lines) + "\n")


def test_corrupt_and_truncated_recordings_fail_alone(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    (data / "Data1.mat").write_bytes(b"MATLAB 5.0 MAT-file, truncated")
    _write_leap_text(data / "Circle.txt", 40, bad_row=23)  # truncated mid-row at line 24
    report = reproduce(data, tmp_path / "out",
                       experiments=["model", "dip", "leap_circle", "leap_square"])
    status = {o.name: o for o in report.outcomes}
    assert status["model"].status == OK
    assert status["dip"].status == FAILED
    assert "Data1.mat" in status["dip"].reason and "MATLAB" in status["dip"].reason
    assert status["leap_circle"].status == FAILED
    assert "Circle.txt, line 24, column 12" in status["leap_circle"].reason
    assert status["leap_square"].status == SKIPPED
    assert status["leap_square"].reason.startswith("needs rectangular.txt, not found in")
    assert not report.success
    md = (tmp_path / "out" / "report.md").read_text()
    assert "`dip` failed:" in md and "`leap_circle` failed:" in md
    assert "`leap_square` skipped:" in md and "Exit status 1." in md


def test_a_recording_too_short_for_the_paper_s_frames_fails_with_the_reason(tmp_path):
    _write_leap_text(tmp_path / "Circle.txt", 50)
    report = reproduce(tmp_path, tmp_path / "out", experiments=["leap_circle"])
    outcome = report.outcomes[0]
    assert outcome.status == FAILED
    assert "3030" in outcome.reason and "only 50 frames" in outcome.reason
    assert outcome.reason.endswith(f"(while reading {tmp_path / 'Circle.txt'})")


def test_the_whole_reproduction_on_the_recordings(demo_run, monkeypatch):
    # The reproduce guide's `condyle demo`, run once for this test and the guide's (its report
    # kept for the docs build under .ci/run: tests/conftest.py).
    out, report, lines = demo_run.out, demo_run.report, demo_run.lines
    monkeypatch.chdir(out.parent)  # the report's paths are the command's, relative to it
    assert demo_run.status == 0, demo_run.stdout + demo_run.stderr
    assert report.success, report.message
    assert report.data_dir == Path("../shared/data")
    assert not report.skipped
    # A bound on runaway work, not a timing (the machine may be loaded): about 1 min when idle.
    assert report.seconds < REPRODUCE_HANG_SECONDS
    assert len(lines) == 2 * len(EXPERIMENTS)
    rows = {(o.name, r.quantity): r for o in report.outcomes for r in o.result.rows}
    dip = {q: r for (n, q), r in rows.items() if n == "dip"}
    assert dip["MSE of the circle"].ours_paper == pytest.approx(0.0244, abs=5e-5)
    assert dip["MSE of the ellipse"].ours_paper == pytest.approx(0.0196, abs=5e-5)
    assert dip["MSE of the ellipse"].ours_better < dip["MSE of the ellipse"].ours_paper
    for run in ("leap_circle", "leap_square"):
        pip = rows[(run, "PIP error, rms (the IK never sees it)")]
        assert pip.ours_paper > 20.0 and pip.ours_better < 1.0
        assert rows[(run, "fingertip error, rms")].ours_better < 1e-6
    assert rows[("leap_circle", "fingertip error, rms")].ours_paper < 1e-6
    # Every row where the better procedure comes out worse says why (the hand's rows are
    # the hand section's own).
    worse = [(n, q) for (n, q), r in rows.items() if r.worse and n != "hand"]
    assert ("ik_circle", "points solved exactly") in worse
    assert all(rows[k].note for k in worse), worse
    # dip_fit: (a) the fits with the fitted-centre circle, (b) errors, (c) the raw 3-D motion.
    sizes = {"dip_fit.png": (1300, 1100), "leap_circle.png": (1200, 950),
             "leap_square.png": (1200, 950)}
    for name, size in sizes.items():
        assert_figure(out / name, size)
    figures = [p for o in report.outcomes for p, _ in o.result.figures]
    assert len(figures) == 10 and all(p.is_file() for p in figures)
    with Image.open(out / "heart.gif") as im:
        assert im.n_frames == 60
    md = (out / "report.md").read_text()
    for printed in ("0.0196", "0.0244", "81.7 %", "\u00b12 mm", "maximum 6 mm",
                    "\"very high accuracy\" (no number printed)"):
        assert f"| {printed} |" in md
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 9 and "data:image/gif;base64," in page
