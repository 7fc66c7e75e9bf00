"""The paper's trajectories."""

import numpy as np
import pytest

from condyle import CondyleError
from condyle import trajectories as tr


def test_heart_is_the_authors():
    pts = tr.heart()
    assert pts.shape == (629, 3)
    t = np.arange(-np.pi, np.pi, 0.01)
    np.testing.assert_allclose(pts[:, 0], 16 * np.sin(t) ** 3)
    np.testing.assert_array_equal(pts[:, 1], 60.0)
    z = 13 * np.cos(t) - 5 * np.cos(2 * t) - 2 * np.cos(3 * t) - np.cos(4 * t) + 50
    np.testing.assert_allclose(pts[:, 2], z)
    assert np.isclose(pts[:, 0].max(), 16.0, atol=1e-3)
    big = tr.heart(scale=2.0, y=70.0, z=40.0, step=0.1)
    assert big.shape == (63, 3) and np.all(big[:, 1] == 70.0)
    np.testing.assert_allclose(big[0], [0.0, 70.0, 2 * -17.0 + 40.0], atol=1e-12)


def test_circle_is_the_authors():
    pts = tr.circle()
    assert pts.shape == (361, 3)
    np.testing.assert_allclose(pts[0], pts[-1], atol=1e-12)
    np.testing.assert_allclose(pts[0], [15.0, 60.0, 40.0])
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1] - 60.0), 15.0)
    np.testing.assert_array_equal(pts[:, 2], 40.0)
    np.testing.assert_allclose(tr.circle(step_deg=90.0, radius=2.0, center=(1.0, 2.0), z=3.0),
                               [[3, 2, 3], [1, 4, 3], [-1, 2, 3], [1, 0, 3], [3, 2, 3]],
                               atol=1e-12)


def test_line_and_square():
    line = tr.line()
    assert line.shape == (41, 3)
    np.testing.assert_allclose(np.diff(line[:, 0]), 1.0)
    np.testing.assert_array_equal(line[:, 1:], 50.0)
    sq = tr.square()
    assert sq.shape == (361, 3)
    np.testing.assert_allclose(sq[0], sq[-1])
    # Every point on the square's outline, evenly spaced along it.
    dx, dy = np.abs(sq[:, 0]), np.abs(sq[:, 1] - 60.0)
    np.testing.assert_allclose(np.maximum(dx, dy), 15.0)
    np.testing.assert_allclose(np.linalg.norm(np.diff(sq, axis=0), axis=1), 120.0 / 360)


def test_by_name():
    np.testing.assert_array_equal(tr.trajectory("heart"), tr.heart())
    assert set(tr.TRAJECTORIES) == {"heart", "circle", "line", "square"}
    with pytest.raises(CondyleError, match="Expected a trajectory name in"):
        tr.trajectory("star")


@pytest.mark.parametrize(
    ("func", "kwargs", "match"),
    [
        (tr.heart, {"step": 0.0}, "Expected `step` to be finite and positive"),
        (tr.heart, {"y": "a"}, "Expected `y` to be a number"),
        (tr.circle, {"radius": -1.0}, "Expected `radius` to be finite and positive"),
        (tr.circle, {"center": (1.0,)}, r"Expected `center` to be two finite numbers"),
        (tr.circle, {"z": np.inf}, "Expected `z` to be finite"),
        (tr.line, {"n": 1}, r"Expected `n` to be an integer >= 2"),
        (tr.square, {"n_per_side": 2.5}, r"Expected `n_per_side` to be an integer >= 2"),
        (tr.square, {"side": 0}, "Expected `side` to be finite and positive"),
    ],
)
def test_bad_parameters(func, kwargs, match):
    with pytest.raises(CondyleError, match=match):
        func(**kwargs)
