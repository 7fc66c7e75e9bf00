"""Every figure of condyle.plot: written, a valid PNG of the expected size, not blank."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from condyle import CondyleError, Finger
from condyle.plot import (
    finger_geometry,
    plot_finger,
    plot_ik,
    plot_joint_comparison,
    plot_joint_fit,
    plot_tracking,
    plot_workspace,
    save_figure,
    tip_errors,
)
from condyle.plot.figure import BAD_COLOR, CIRCULAR_COLOR, ELLIPTIC_COLOR, plane_axes

#: A figure counts as drawn when this share of its pixels differs from white.
MIN_INK = 0.02


def assert_figure(path, size):
    """The file is a PNG Pillow can decode, of ``size`` pixels, with something drawn on it."""
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        assert im.format == "PNG"
        assert im.size == size
        pixels = np.asarray(im.convert("L"), dtype=float)
    ink = np.mean(pixels < 250)
    assert ink > MIN_INK, f"{path} looks blank ({ink:.3%} non-white pixels)"
    assert pixels.std() > 5.0


def test_plotting_does_not_import_matplotlib_at_import_time():
    code = ("import sys, condyle, condyle.plot, condyle.report, condyle.cli; "
            "condyle.cli.build_parser(); "
            "sys.exit(1 if 'matplotlib' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


# ---------------------------------------------------------------------- the finger
def test_finger_geometry_chain_ends_at_the_fingertip(finger, rng):
    theta = rng.uniform(finger.limits[:, 0], finger.limits[:, 1], size=(7, 4))
    g = finger_geometry(finger, theta)
    np.testing.assert_allclose(g["chain"][..., -1, :], finger.fk(theta), atol=1e-9)
    np.testing.assert_allclose(g["chain"][..., 4, :], finger.landmarks(theta)[..., 2, :],
                               atol=1e-9)
    assert g["ellipses"]["pip"].shape == (7, 73, 3)


def test_finger_geometry_batch_matches_single_poses(rng):
    finger = Finger.paper_elliptic()
    theta = rng.uniform(finger.limits[:, 0], finger.limits[:, 1], size=(4, 4))
    batch = finger_geometry(finger, theta)
    for i in range(4):
        single = finger_geometry(finger, theta[i])
        for name in ("mcp", "dip"):
            np.testing.assert_allclose(batch["ellipses"][name][i], single["ellipses"][name])


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-1.5, 1.5), min_size=4, max_size=4))
def test_each_contact_point_lies_on_its_drawn_ellipse(angles):
    finger = Finger.paper_elliptic()
    g = finger_geometry(finger, np.array(angles))
    frames = finger.frames(np.array(angles))
    for k, (name, centre) in enumerate((("abduction", 0), ("mcp", 2), ("pip", 4),
                                        ("dip", 6))):
        joint = getattr(finger, name)
        T = frames[centre]
        for p in (g["contacts"][k], *g["ellipses"][name][::9]):
            local = T[:3, :3].T @ (p - T[:3, 3])
            u = local[0] if joint.plane == "abduction" else local[1]
            on = (u / joint.across) ** 2 + (local[2] / joint.along) ** 2
            assert on == pytest.approx(1.0, abs=1e-9)


def test_plot_finger_writes_elliptic_beside_circular(tmp_path):
    fig = plot_finger(Finger.paper_elliptic(), [10, 20, 21, 3], degrees=True)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[0] == "elliptic joints" and titles[1].startswith("circular")
    out = save_figure(fig, tmp_path / "finger.png")
    assert_figure(out, (1100, 900))


def test_plot_finger_alone_has_one_3d_view():
    fig = plot_finger(Finger.paper(), np.zeros(4), compare_circular=False)
    assert len(fig.axes) == 2


@pytest.mark.parametrize("theta, match", [
    (np.zeros(3), r"shape \(\.\.\., 4\)"),
    (np.zeros((2, 4)), r"shape \(4,\)"),
    ([0, 0, np.nan, 0], "finite"),
])
def test_plot_finger_rejects_bad_poses(theta, match):
    with pytest.raises(CondyleError, match=match):
        plot_finger(Finger.paper(), theta)


def test_finger_geometry_rejects_a_non_finger():
    with pytest.raises(CondyleError, match="to be a Finger"):
        finger_geometry("paper", np.zeros(4))


# ---------------------------------------------------------------------- one joint
def test_plot_joint_comparison(tmp_path):
    out = save_figure(plot_joint_comparison(), tmp_path / "joint.png")
    assert_figure(out, (1300, 450))


@pytest.mark.parametrize("kwargs, match", [
    ({"ratios": (0.5, -1.0)}, "ratio"),
    ({"ratios": ()}, "at least one"),
    ({"theta_max_deg": 200.0}, "at most 180"),
    ({"along": 0.0}, "along"),
])
def test_plot_joint_comparison_rejects_bad_arguments(kwargs, match):
    with pytest.raises(CondyleError, match=match):
        plot_joint_comparison(**kwargs)


# ---------------------------------------------------------------------- workspace
def test_plot_workspace_of_two_clouds(tmp_path, rng):
    f = Finger.paper()
    theta = rng.uniform(f.limits[:, 0], f.limits[:, 1], size=(600, 4))
    fig = plot_workspace((theta, f.fk(theta)),
                         compare=(theta, Finger.paper_elliptic().fk(theta)))
    assert len(fig.axes) == 13
    assert_figure(save_figure(fig, tmp_path / "ws.png"), (1400, 650))


def test_plot_workspace_interleaves_the_clouds_so_neither_hides_the_other(rng):
    from matplotlib.colors import to_hex

    f = Finger.paper()
    theta = rng.uniform(f.limits[:, 0], f.limits[:, 1], size=(400, 4))
    fig = plot_workspace((theta, f.fk(theta)), compare=(theta, Finger.paper_elliptic().fk(theta)))
    for ax in (fig.axes[0], fig.axes[5]):
        drawn = [c for c in ax.collections if len(c.get_offsets()) == 800]
        assert len(drawn) == 1  # one scatter of both clouds, not one drawn over the other
        colors = [to_hex(c) for c in drawn[0].get_facecolors()]
        assert set(colors) == {ELLIPTIC_COLOR, CIRCULAR_COLOR}
        # both colours in the first and in the last quarter of the drawing order
        for part in (colors[:200], colors[-200:]):
            assert {ELLIPTIC_COLOR, CIRCULAR_COLOR} <= set(part)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels[:2] == ["elliptic (400 samples)", "circular (400 samples)"]


def test_plot_workspace_takes_a_workspace_object(tmp_path):
    from condyle.workspace import sample_workspace

    ws = sample_workspace(Finger.paper(), 300, seed=3)
    assert_figure(save_figure(plot_workspace(ws), tmp_path / "ws.png"), (1400, 650))


def test_plot_workspace_rejects_mismatched_arrays():
    with pytest.raises(CondyleError, match=r"theta \(n, 4\) and tips \(n, 3\)"):
        plot_workspace((np.zeros((5, 4)), np.zeros((4, 3))))


# ---------------------------------------------------------------------- IK
def _path_solutions(n=40):
    f = Finger.paper()
    theta = f.couple(np.linspace(-0.3, 0.3, n), 0.4, np.linspace(0.3, 1.2, n))
    tips = f.fk(theta)
    noisy = tips + np.array([0.5, -0.3, 0.2])
    reached = np.ones(n, dtype=bool)
    reached[5:8] = False
    return tips, {"pcl": (theta, noisy), "newton": (theta, tips, reached)}


def test_tip_errors():
    np.testing.assert_allclose(tip_errors([[0, 0, 0]], [[1, 2, 2]]), [3.0])
    with pytest.raises(CondyleError, match="shape of `targets`"):
        tip_errors(np.zeros((3, 3)), np.zeros((2, 3)))


def test_plot_ik_two_methods(tmp_path):
    targets, sols = _path_solutions()
    fig = plot_ik(targets, sols, title="a test path")
    assert len(fig.axes) == 6
    # the exact method's errors are drawn on a log scale, the look-up's on a linear one
    assert fig.axes[1].get_yscale() == "linear" or fig.axes[4].get_yscale() == "log"
    assert_figure(save_figure(fig, tmp_path / "ik.png"), (1150, 1000))


def test_not_reached_points_are_one_solid_band_per_run_with_a_legend_entry():
    from matplotlib.colors import to_hex
    from matplotlib.patches import Polygon, Rectangle

    from condyle.plot.ik import not_reached_runs

    targets, sols = _path_solutions()
    theta, tips, reached = sols["newton"]
    reached = reached.copy()
    reached[20] = False
    fig = plot_ik(targets, {"newton": (theta, tips, reached)})
    angles = fig.axes[2]
    bands = [p for p in angles.patches if isinstance(p, Polygon | Rectangle)]
    assert len(bands) == 2 == len(not_reached_runs(reached))
    assert all(to_hex(b.get_facecolor()) == BAD_COLOR for b in bands)
    assert not [line for line in angles.lines if to_hex(line.get_color()) == BAD_COLOR]
    texts = [t.get_text() for t in angles.get_legend().get_texts()]
    assert "not reached (4)" in texts
    assert not_reached_runs(np.ones(3, bool)) == []
    assert not_reached_runs([False, True, False, False]) == [(0, 0), (2, 3)]


@pytest.mark.parametrize("solutions, match", [
    ({}, "at least one"),
    ({"x": np.zeros((40, 4))}, r"\(theta, tips\)"),
    ({"x": (np.zeros((40, 4)), np.zeros((39, 3)))}, "to hold theta"),
    ({"x": (np.zeros((40, 4)), np.zeros((40, 3)), np.ones(3, bool))}, "reached"),
])
def test_plot_ik_rejects_bad_solutions(solutions, match):
    targets, _ = _path_solutions()
    with pytest.raises(CondyleError, match=match):
        plot_ik(targets, solutions)


def test_plane_axes_finds_the_coordinate_plane_or_the_principal_one(rng):
    t = np.linspace(0, 2 * np.pi, 100, endpoint=False)
    circle = np.stack([15 * np.cos(t), 15 * np.sin(t) + 60, 0 * t + 40], axis=1)
    project, labels = plane_axes(circle)
    assert labels == ("x (mm)", "y (mm)")
    np.testing.assert_allclose(project(circle)[1], circle[:, 1])
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    tilted = circle @ R.T
    project, labels = plane_axes(tilted)
    assert "principal" in labels[0]
    u, v = project(tilted)
    np.testing.assert_allclose(np.hypot(u, v), 15.0, rtol=1e-9)


# ---------------------------------------------------------------------- joint fit
def _arc(n=120):
    t = np.linspace(0.1, 3.0, n)
    return np.stack([30 * np.cos(t), 20 * np.sin(t)], axis=1), t


def test_plot_joint_fit_with_errors(tmp_path):
    pts, _ = _arc()
    errors = {"circle": np.full(len(pts), 0.1), "ellipse": np.full(len(pts), 0.01)}
    fig = plot_joint_fit(pts, {"circle": (25, 25), "ellipse": (30, 20)}, errors)
    assert "MSE 0.0001" in fig.axes[1].get_legend().get_texts()[1].get_text()
    assert_figure(save_figure(fig, tmp_path / "fit.png"), (1300, 550))


def test_plot_joint_fit_draws_a_fitted_centre_and_the_raw_motion(tmp_path):
    from types import SimpleNamespace

    pts, _ = _arc()
    raw = np.column_stack([pts, 0.1 * pts[:, 0]])
    free = SimpleNamespace(centre=np.array([0.0, -10.0]), axes=np.array([28.0, 28.0]))
    fig = plot_joint_fit(pts, {"circle": (25, 25)}, {"circle": np.full(len(pts), 0.1)},
                         fitted={"circle, centre fitted": free}, raw=raw)
    fits, key, _, motion = fig.axes
    assert motion.name == "3d" and "3-D" in motion.get_title()
    texts = [t.get_text() for t in key.get_legend().get_texts()]
    assert "circle, centre fitted (r = 28.00 mm, centre (0.0, -10.0) mm)" in texts
    dashed = [line for line in fits.lines if line.get_linestyle() == "--"]
    x, y = dashed[0].get_data()
    np.testing.assert_allclose(np.hypot(x, y + 10.0), 28.0)
    # the arc spans the data as seen from its centre, not the whole circle
    seen = np.arctan2(pts[:, 1] + 10, pts[:, 0])
    drawn = np.arctan2(y + 10, x)
    assert drawn.min() < seen.min() and drawn.max() > seen.max()
    assert drawn.max() - drawn.min() < seen.max() - seen.min() + 0.5
    assert_figure(save_figure(fig, tmp_path / "fit.png"), (1300, 1100))


def test_plot_joint_fit_with_the_raw_motion_alone(tmp_path):
    pts, _ = _arc()
    fig = plot_joint_fit(pts, {"e": (30, 20)}, fitted={"c": ((0, -5), (26, 26))},
                         raw=np.column_stack([pts, np.zeros(len(pts))]))
    assert len(fig.axes) == 2 and fig.axes[1].name == "3d"
    assert_figure(save_figure(fig, tmp_path / "fit.png"), (1300, 550))


def test_plot_joint_fit_without_errors(tmp_path):
    pts, _ = _arc()
    fig = plot_joint_fit(pts, {"ellipse": (30, 20)})
    assert_figure(save_figure(fig, tmp_path / "fit.png"), (650, 550))


@pytest.mark.parametrize("models, errors, match", [
    ({}, None, "at least one model"),
    ({"e": (30,)}, None, r"semi-axes \(a, b\)"),
    ({"e": (30, -2)}, None, "positive"),
    ({"e": (30, 20)}, {"e": np.zeros(3)}, r"shape \(120,\)"),
])
def test_plot_joint_fit_rejects_bad_models(models, errors, match):
    pts, _ = _arc()
    with pytest.raises(CondyleError, match=match):
        plot_joint_fit(pts, models, errors)


@pytest.mark.parametrize("kwargs, match", [
    ({"fitted": {"c": 3.0}}, r"\(centre, \(a, b\)\)"),
    ({"fitted": {"c": ((0, 0, 0), (3, 3))}}, r"`c.centre` to have shape \(\.\.\., 2\)"),
    ({"fitted": {"c": ((0, 0), (3, -3))}}, "positive"),
    ({"raw": np.zeros((5, 2))}, r"`raw` to have shape \(\.\.\., 3\)"),
    ({"raw": np.zeros(3)}, r"`raw` to have shape \(m, 3\)"),
])
def test_plot_joint_fit_rejects_bad_fitted_models_and_motion(kwargs, match):
    pts, _ = _arc()
    with pytest.raises(CondyleError, match=match):
        plot_joint_fit(pts, {"e": (30, 20)}, **kwargs)


# ---------------------------------------------------------------------- tracking
def test_plot_tracking_two_runs(tmp_path, rng):
    t = np.linspace(0, 2 * np.pi, 80)
    rec = np.stack([10 * np.cos(t), 10 * np.sin(t) + 60, 0 * t + 40], axis=1)
    runs = {
        "circle": {"recorded": rec, "simulated": rec + rng.normal(0, 0.2, rec.shape),
                   "errors": {"pip": np.abs(rng.normal(0, 0.1, 80))}},
        "square": {"recorded": rec[::-1], "simulated": rec[::-1] + 0.3},
    }
    fig = plot_tracking(runs, title="tracking")
    assert len(fig.axes) == 4
    assert_figure(save_figure(fig, tmp_path / "track.png"), (1200, 950))


def test_plot_tracking_names_each_run_s_frame():
    t = np.linspace(0, 2 * np.pi, 50)
    rec = np.stack([10 * np.cos(t), 10 * np.sin(t) + 60, 0 * t + 40], axis=1)
    fig = plot_tracking({
        "paper": {"recorded": rec, "simulated": rec, "frame": "the device's axes, moved"},
        "condyle": {"recorded": rec, "simulated": rec, "frame": "the finger's frame 0"},
        "plain": {"recorded": rec, "simulated": rec},
    })
    titles = [fig.axes[k].get_title() for k in (0, 2, 4)]
    assert titles[0].endswith("fingertip paths\nin the device's axes, moved")
    assert titles[1].endswith("in the finger's frame 0")
    assert titles[2] == "(e) plain: fingertip paths"


@pytest.mark.parametrize("runs, match", [
    ({}, "at least one run"),
    ({"a": {"recorded": np.zeros((5, 3)), "simulated": np.zeros((5, 3)), "frame": 3}},
     "naming the frame"),
    ({"a": {"recorded": np.zeros((5, 3))}}, "'recorded' and 'simulated'"),
    ({"a": {"recorded": np.zeros((5, 3)), "simulated": np.zeros((4, 3))}}, "one shape"),
    ({"a": {"recorded": np.zeros((5, 3)), "simulated": np.zeros((5, 3)),
            "errors": {"pip": np.zeros(4)}}}, r"shape \(5,\)"),
])
def test_plot_tracking_rejects_bad_runs(runs, match):
    with pytest.raises(CondyleError, match=match):
        plot_tracking(runs)


# ---------------------------------------------------------------------- saving
def test_save_figure_rejects_unknown_formats_and_leaves_nothing(tmp_path):
    fig = plot_joint_fit(_arc()[0], {"e": (30, 20)})
    with pytest.raises(CondyleError, match="unknown figure format"):
        save_figure(fig, tmp_path / "fit.bmp")
    with pytest.raises(CondyleError, match="does not exist"):
        save_figure(fig, tmp_path / "missing" / "fit.png")
    assert list(tmp_path.iterdir()) == []
