"""Optimisation IK (eq. (15)): smooth paths, soft coupling, bounds."""

import numpy as np
import pytest

import condyle
from condyle import CondyleError, Finger
from condyle.ik import solve


def coupling_gap(finger, theta):
    return np.abs(theta[..., 2] - finger.alpha * theta[..., 3])


def test_relaxed_coupling_gives_smooth_exact_paths(finger):
    path = condyle.trajectories.heart()
    res = solve(finger, path, method="optimize", r=0.0)
    assert res.success, res.message
    assert res.residual.max() < 1e-3 and np.all(res.within_limits)
    assert np.abs(np.diff(res.theta, 2, axis=0)).max() < 5e-3
    assert res.reachable is None and "converged" in res.message


def test_relaxed_coupling_reaches_the_whole_circle():
    # With theta4 free, the circle's points that need a hyperextended MCP under the
    # coupling are reached within the limits.
    finger = Finger.paper()
    circle = condyle.trajectories.circle()
    assert solve(finger, circle).n_converged == 258
    res = solve(finger, circle, method="optimize", r=0.0)
    assert res.success and np.all(res.within_limits)
    assert coupling_gap(finger, res.theta).max() > 1.0


def test_coupling_weight():
    finger = Finger.paper()
    heart = condyle.trajectories.heart()
    loose = solve(finger, heart, method="optimize", r=0.0)
    tight = solve(finger, heart, method="optimize", r=100.0)
    assert coupling_gap(finger, tight.theta).max() < 1e-4
    assert coupling_gap(finger, loose.theta).max() > 0.1
    newton = solve(finger, heart)
    np.testing.assert_allclose(tight.theta, newton.theta, atol=1e-3)
    # The smoothness weight trades fingertip error for smaller joint changes.
    stiff = solve(finger, heart, method="optimize", smooth=1e4, tol=1.0)
    assert stiff.residual.max() > tight.residual.max()
    assert np.abs(np.diff(stiff.theta, axis=0)).sum() < np.abs(np.diff(tight.theta, axis=0)).sum()


def test_bounds_hold_for_unreachable_points():
    finger = Finger.paper()
    res = solve(finger, condyle.trajectories.circle(), method="optimize", r=1e4)
    lo, hi = finger.limits[:, 0], finger.limits[:, 1]
    assert np.all(res.theta >= lo) and np.all(res.theta <= hi)
    assert res.n_converged == 258  # the others are out of reach with the coupling held


def test_trajectories_in_a_batch_are_solved_separately():
    finger = Finger.paper()
    paths = np.stack([condyle.trajectories.line(n=15), condyle.trajectories.line(n=15, z=55.0)])
    both = solve(finger, paths, method="optimize")
    assert both.theta.shape == (2, 15, 4)
    one = solve(finger, paths[1], method="optimize")
    np.testing.assert_allclose(both.theta[1], one.theta, atol=1e-9)
    point = solve(finger, paths[0, 3], method="optimize")
    assert point.theta.shape == (4,) and point.converged


def test_empty_trajectory():
    res = solve(Finger.paper(), np.zeros((0, 3)), method="optimize")
    assert res.theta.shape == (0, 4) and res.message == "optimize: no targets."


def test_theta_prev_and_start():
    finger = Finger.paper()
    line = condyle.trajectories.line(n=11)
    start = solve(finger, line).theta
    # 4 mm between points: the smoothness term costs a few micrometres of fingertip error.
    res = solve(finger, line, method="optimize", theta0=start, theta_prev=start[0], tol=0.01)
    assert res.success and res.residual.max() > 1e-4
    res = solve(finger, line, method="optimize", theta_prev=None, r=10.0, tol=0.01)
    assert res.success


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"r": -1.0}, r"Expected `r` to be finite and non-negative"),
        ({"smooth": np.nan}, r"Expected `smooth` to be finite and non-negative"),
        ({"max_iter": 0}, r"Expected `max_iter` to be a positive integer"),
        ({"theta_prev": [0.0, 0.0]}, r"Expected `theta_prev` to have shape \(\.\.\., 4\)"),
        ({"theta_prev": np.zeros((2, 4))}, r"Expected `theta_prev` to have shape \(4,\)"),
        ({"theta0": np.zeros((3, 4))}, r"Expected `theta0` to have shape \(5, 4\)"),
        ({"tol": -1.0}, r"Expected `tol` to be finite and positive"),
    ],
)
def test_bad_input(kwargs, match):
    with pytest.raises(CondyleError, match=match):
        solve(Finger.paper(), condyle.trajectories.line(n=5), method="optimize", **kwargs)
