"""Every IK result's per-target status: the kernels' Status codes, consistent with its flags."""

from __future__ import annotations

import json

import numpy as np
import pytest

import condyle
from condyle import Finger
from condyle.ik import IKResult, solve_newton, solve_path, solve_pcl
from condyle.ik._result import STATUS_DTYPE, status_counts, target_status
from condyle.ik.hand import solve_hand, solve_hand_landmarks
from condyle.ik.optimize import solve_optimize
from condyle.kernels import ik as kern
from condyle.kernels.status import Status

#: A target the Newton solve leaves at its iteration bound (tests/test_ik_newton.py).
AT_BOUND = [45.28492784555999, 73.60761912583976, -90.1032430726567]
#: Out of reach altogether (57.5 mm too far), and reachable only with theta2 < 0.
TOO_FAR = [0.0, 0.0, 150.0]
OUTSIDE = [0.0, 40.0, 60.0]


def assert_consistent(res):
    """The status says what the flags say: COST within the limits is converged."""
    status = np.asarray(res.status)
    assert status.dtype == STATUS_DTYPE and status.shape == np.shape(res.converged)
    np.testing.assert_array_equal(res.converged, (status == Status.COST) & res.within_limits)
    assert res.success == bool(np.all(status == Status.COST) and np.all(res.within_limits))
    assert f"status {status_counts(status)}" in res.message
    out = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert out["status"] == status.tolist()


def test_the_rule():
    got = target_status([True, False, False, True], stopped=[True, True, False, False])
    assert got.dtype == STATUS_DTYPE and got.tolist() == [5, 0, 2, 5]
    # A method's own codes where not reached; a COST of the solve's own tolerance is short.
    got = target_status([False, False, True], ended=[Status.XTOL, Status.COST, Status.FTOL])
    assert got.tolist() == [Status.XTOL, Status.FTOL, Status.COST]
    assert status_counts(got) == "FTOL 1, XTOL 1, COST 1" and status_counts([]) == ""


def test_reachable_unreachable_and_iteration_bound_targets_of_a_finger():
    finger = Finger.paper()
    reachable = finger.fk(finger.couple(0.1, 0.5, 0.6))
    res = solve_newton(finger, [reachable, TOO_FAR, OUTSIDE, AT_BOUND])
    assert res.status.tolist() == [Status.COST, Status.FTOL, Status.FTOL, Status.MAX_ITER]
    assert res.reachable.tolist() == [True, False, True, False]
    assert res.stopped.tolist() == [False, False, False, True]
    assert res.iterations[3] == kern.LM_MAX_ITER + 5 * kern.LM_MAX_ITER_RETRY
    assert_consistent(res)
    assert res.message.endswith("; status MAX_ITER 1, FTOL 2, COST 1).")
    one = solve_newton(finger, reachable)
    assert one.status.shape == () and one.status == Status.COST and one.success
    assert_consistent(one)


def test_a_target_reached_outside_the_limits_is_cost_not_converged():
    res = solve_newton(Finger.paper(), [OUTSIDE], respect_limits=False)
    assert res.status.tolist() == [Status.COST]
    assert not res.within_limits[0] and not res.converged[0] and not res.success
    assert_consistent(res)


def test_batch_shape_and_the_methods(rng):
    finger = Finger.paper_elliptic()
    box = finger.coupled_limits
    x = rng.uniform(box[:, 0], box[:, 1], (2, 3, 3))
    targets = finger.fk(finger.couple(*np.moveaxis(x, -1, 0)))
    for res in (solve_newton(finger, targets), solve_pcl(finger, targets, refine=True),
                solve_newton(finger, targets, theta0=finger.couple(*np.moveaxis(x, -1, 0)))):
        assert res.status.shape == (2, 3) and (res.status == Status.COST).all()
        assert_consistent(res)
    path = solve_path(finger, targets[0])
    assert (path.status == Status.COST).all() and "Path:" in path.message
    assert_consistent(path)


def test_a_look_up_not_reached_is_not_done():
    finger = Finger.paper()
    targets = finger.fk(finger.couple([0.1, 0.2], [0.3, 0.5], [0.4, 0.8]))
    res = solve_pcl(finger, targets, n_samples=200)
    assert not res.converged.any() and (res.status == Status.MAX_ITER).all()
    assert res.stopped is None and (res.iterations == 0).all()
    assert_consistent(res)


def test_optimize_carries_its_trajectorys_code():
    finger = Finger.paper()
    line = condyle.trajectories.line(n=21)
    done = solve_optimize(finger, line, r=0.0)
    assert done.success and (done.status == Status.COST).all()
    assert_consistent(done)
    far = np.array([TOO_FAR, [0.0, 10.0, 140.0]])
    bound = solve_optimize(finger, far, max_iter=1)
    assert not bound.converged.any() and "stopped at max_iter=1" in bound.message
    assert (bound.status == Status.MAX_ITER).all()
    assert_consistent(bound)
    rest = solve_optimize(finger, far)
    assert not rest.converged.any() and "stopped" not in rest.message
    assert set(rest.status.tolist()) <= {Status.FTOL, Status.XTOL, Status.GTOL, Status.DAMPING}
    assert_consistent(rest)


def test_a_result_built_by_hand_gets_its_status():
    finger = Finger.paper()
    theta = finger.couple(0.1, 0.5, 0.6)
    res = IKResult.build(finger, theta, finger.fk(theta), limits=finger.limits,
                         method="newton", tol=1e-6, iterations=3)
    again = IKResult(res.theta, res.tip, res.target, res.residual, res.converged,
                     res.within_limits, None, res.iterations, "newton", res.tol)
    assert res.status == Status.COST and again.status == Status.COST


def _hand_pose():
    return np.radians([10, 10, 0, 20, 20] + [0, 30, 40, 40 / 1.5] * 4)


def test_reachable_and_unreachable_digits_of_a_hand(hand):
    q = _hand_pose()
    targets = hand.fk(q)
    far = targets.copy()
    far[2] += [0.0, 0.0, 200.0]  # the middle tip out of reach
    res = solve_hand(hand, np.stack([targets, far]))
    assert res.status.shape == (2, 5) and res.status.dtype == STATUS_DTYPE
    assert (res.status[0] == Status.COST).all()
    assert res.status[1].tolist() == [Status.COST, Status.COST, Status.FTOL, Status.COST,
                                      Status.COST]
    assert_consistent(res)
    anatomical = solve_hand(hand.replace(coupling="anatomical"), far)  # the recoupled solve
    assert anatomical.status[2] != Status.COST and not anatomical.converged[2]
    assert_consistent(anatomical)
    path = condyle.ik.solve_path(hand, np.stack([targets, far]))
    assert path.status.shape == (2, 5) and path.status[1, 2] != Status.COST
    assert_consistent(path)


def test_a_thumb_at_its_iteration_bound(hand, monkeypatch):
    monkeypatch.setattr("condyle.ik.hand.THUMB_MAX_ITER", 1)
    q = _hand_pose()
    res = solve_hand(hand, hand.fk(q))
    assert res.status[0] == Status.MAX_ITER and not res.converged[0]
    assert (res.status[1:] == Status.COST).all()
    assert_consistent(res)


def test_landmarks_a_digit_not_seen_is_not_solved(hand):
    q = _hand_pose()
    names = ["index_tip", "index_dip", "middle_tip"]
    points = hand.points(q, names)
    res = solve_hand_landmarks(hand, points, names)
    assert res.status.tolist() == [Status.MAX_ITER, Status.COST, Status.COST,
                                   Status.MAX_ITER, Status.MAX_ITER]
    assert_consistent(res)
    hidden = solve_hand_landmarks(hand, points, names, mask=np.array([True, True, False]))
    assert hidden.status[2] == Status.MAX_ITER and not hidden.converged[2]


@pytest.mark.parametrize("kind", ["finger", "hand"])
def test_status_is_in_the_dict(kind, hand):
    if kind == "finger":
        finger = Finger.paper()
        res = condyle.ik.solve(finger, [TOO_FAR, finger.fk(np.zeros(4))])
    else:
        res = condyle.ik.solve(hand, hand.fk(_hand_pose()))
    out = res.to_dict()
    assert out["status"] == np.asarray(res.status).tolist() and out["success"] == res.success
