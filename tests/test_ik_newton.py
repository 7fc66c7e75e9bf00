"""Newton IK: round trips, limits, reachability, back ends and errors."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import condyle
from condyle import CondyleError, Finger
from condyle.ik import EXTENDED_LIMITS, engine, solve, solve_newton, theta1_from_target
from condyle.ik.seeds import start_tables
from condyle.kernels import chain
from condyle.kernels import ik as kern
from condyle.workspace import sample_workspace

EXACT = 1e-9  # mm


def random_finger(rng):
    """A finger with plausible but random semi-axes, lengths and coupling."""
    p = [rng.uniform(1, 9), rng.uniform(1, 9), rng.uniform(3, 15), rng.uniform(2, 12),
         rng.uniform(1, 8), rng.uniform(1, 8), rng.uniform(1, 8), rng.uniform(1, 8),
         90.0, rng.uniform(25, 55), rng.uniform(15, 40), rng.uniform(10, 30)]
    return Finger.from_paper(p, alpha=rng.uniform(1.0, 10.0))


def fingers():
    rng = np.random.default_rng(2024)
    return [Finger.paper(), Finger.paper_elliptic()] + [random_finger(rng) for _ in range(12)]


@pytest.mark.parametrize("finger", fingers(), ids=lambda f: repr(f)[:40])
def test_round_trip_every_target_exact(finger):
    ws = sample_workspace(finger, 20000, seed=7, coupled=True)
    res = solve_newton(finger, ws.tips)
    assert res.success, res.message
    assert res.residual.max() < EXACT
    assert np.all(res.within_limits) and np.all(res.reachable)
    np.testing.assert_allclose(res.theta[:, 3], res.theta[:, 2] / finger.alpha, rtol=1e-15)
    np.testing.assert_allclose(res.tip, finger.fk(res.theta), atol=0)
    assert res.iterations.max() <= kern.LM_MAX_ITER + 14 * kern.LM_MAX_ITER_RETRY


def test_paper_finger_recovers_the_angles():
    # On the circular finger the in-limit coupled solution is unique: the angles come back.
    finger = Finger.paper()
    ws = sample_workspace(finger, 5000, seed=3, coupled=True)
    res = solve_newton(finger, ws.tips)
    np.testing.assert_allclose(res.theta, ws.theta, atol=1e-7)


def test_reference_pose_and_batch_shape():
    finger = Finger.paper()
    theta = finger.couple(np.radians([[10, -5], [0, 30]]), np.radians([[20, 40], [60, 5]]),
                          np.radians([[35, 70], [14, 80]]))
    res = solve(finger, finger.fk(theta))
    assert res.theta.shape == (2, 2, 4) and res.residual.shape == (2, 2)
    np.testing.assert_allclose(res.theta, theta, atol=1e-9)
    single = solve(finger, finger.fk(theta[1, 0]))
    assert single.theta.shape == (4,) and single.converged.shape == ()
    np.testing.assert_allclose(single.theta, res.theta[1, 0], atol=1e-12)


def test_batch_equals_single_targets(finger):
    ws = sample_workspace(finger, 30, seed=11, coupled=True)
    batch = solve_newton(finger, ws.tips)
    for k in range(0, 30, 7):
        one = solve_newton(finger, ws.tips[k])
        np.testing.assert_allclose(one.theta, batch.theta[k], atol=1e-12)


@pytest.mark.skipif(not kern.HAVE_NUMBA, reason="numba not installed")
def test_numpy_and_numba_back_ends_agree(finger):
    ws = sample_workspace(finger, 3000, seed=5, coupled=True)
    targets = np.vstack([ws.tips, condyle.trajectories.circle(), [[0.0, 0.0, 150.0]]])
    a = solve_newton(finger, targets, backend="numba")
    b = solve_newton(finger, targets, backend="numpy")
    np.testing.assert_array_equal(a.converged, b.converged)
    np.testing.assert_array_equal(a.reachable, b.reachable)
    np.testing.assert_allclose(a.theta, b.theta, atol=1e-8)
    np.testing.assert_allclose(a.residual, b.residual, atol=1e-8)


@pytest.mark.skipif(not kern.HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("finger", [Finger.paper(), Finger.paper_elliptic()],
                         ids=["paper", "elliptic"])
def test_first_solve_by_blocks_equals_one_target_at_a_time(finger):
    # The compiled first stage steps theta1's root for kern.BLOCK targets in lock-step and
    # evaluates their starts together: a batch of two blocks and a part, and the same
    # targets one call each, take the same steps to the same solutions.
    ws = sample_workspace(finger, 2 * kern.BLOCK + 37, seed=3, coupled=True)
    geom, box = finger.geometry, finger.coupled_limits
    tables = start_tables(geom, finger.alpha)
    theta, err, iters = engine.first_solve(geom, finger.alpha, ws.tips, box, tables, True)
    for k in range(0, len(ws.tips), 17):
        one = engine.first_solve(geom, finger.alpha, ws.tips[k:k + 1], box, tables, True)
        np.testing.assert_allclose(one[0][0], theta[k], rtol=0, atol=1e-12)
        assert one[2][0] == iters[k]
    # and the vectorised numpy stage agrees
    th_np, err_np, _ = engine.first_solve(geom, finger.alpha, ws.tips, box, tables, False)
    np.testing.assert_allclose(th_np, theta, atol=1e-9)
    np.testing.assert_array_equal(err_np > EXACT, err > EXACT)


@pytest.mark.skipif(not kern.HAVE_NUMBA, reason="numba not installed")
def test_retry_stages_compiled_equal_the_numpy_ones():
    # The retries' eq. (10) roots and further starts, compiled per target or vectorised:
    # the same starts (NaN where a root is missing or already tried).
    finger = Finger.paper_elliptic()
    geom, box = finger.geometry, finger.coupled_limits
    ws = sample_workspace(finger, 3000, seed=8, coupled=True)
    targets = ws.tips[engine.near_evolute(geom, ws.tips)]
    tables = start_tables(geom, finger.alpha)
    tried_nb, z_nb = engine.theta1_roots(geom, targets, kern.ROOT_TOL_START, numba=True)
    tried_np, z_np = engine.theta1_roots(geom, targets, kern.ROOT_TOL_START, numba=False)
    np.testing.assert_allclose(tried_nb, tried_np, atol=1e-12)
    np.testing.assert_allclose(z_nb, z_np, atol=1e-9)
    roots = engine.all_roots(geom, targets, True)
    a = engine.starts_from(geom, targets, roots, tables, box, skip=tried_np, numba=True)
    b = engine.starts_from(geom, targets, roots, tables, box, skip=tried_np, numba=False)
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_allclose(a, b, atol=1e-12)
    assert a.shape == (len(targets), 2 * kern.MAX_ROOTS + 1, 3)
    # the first stage's root is left out on the positive branch, kept on the negative
    k = kern.MAX_ROOTS
    same = np.abs(roots - tried_np[:, None]) < kern.SAME_ROOT
    assert np.all(np.isnan(a[:, :k, 0][same])) and np.all(np.isfinite(a[:, k:2 * k, 0][same]))
    np.testing.assert_allclose(a[:, -1, 1:], np.broadcast_to(box[1:].mean(axis=1), (len(a), 2)))


def test_full_angles_couple_theta4():
    theta3 = np.random.default_rng(4).uniform(-1.0, 1.0, (3 * 65536 + 5, 3))
    theta = engine.full_angles(theta3, 1.5, workers=2)
    np.testing.assert_array_equal(theta[:, :3], theta3)
    np.testing.assert_array_equal(theta[:, 3], theta3[:, 2] / 1.5)


@settings(max_examples=60)
@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.booleans())
def test_property_in_limit_poses_are_solved(u1, u2, u3, elliptic):
    finger = Finger.paper_elliptic() if elliptic else Finger.paper()
    box = finger.coupled_limits
    t = box[:, 0] + np.array([u1, u2, u3]) * (box[:, 1] - box[:, 0])
    target = finger.fk(finger.couple(*t))
    res = solve_newton(finger, target)
    assert bool(res.converged) and res.residual < EXACT


def test_theta1_from_target_is_eq_10(finger):
    ws = sample_workspace(finger, 2000, seed=1, coupled=True)
    t1, Z = theta1_from_target(finger, ws.tips)
    # Where the target lies outside the Ad/Ab evolute the root is unique: it is theta1.
    x, z = ws.tips[:, 0], ws.tips[:, 2]
    a, c = finger.abduction.across, finger.abduction.along
    e = abs(a * a - c * c)  # the evolute (an astroid) has cusps at x = e / a, z = e / c
    outside = (e == 0) | ((np.abs(x) * a / max(e, 1e-300)) ** (2 / 3)
                          + (np.abs(z) * c / max(e, 1e-300)) ** (2 / 3) > 1.05)
    np.testing.assert_allclose(t1[outside], ws.theta[outside, 0], atol=1e-10)
    # Z is the tip's coordinate along frame 1's z: the planar chain's.
    _, Zp, _, _ = chain.planar_tip(finger.geometry, *ws.theta[:, 1:].T)
    np.testing.assert_allclose(Z[outside], Zp[outside], atol=1e-9)


def test_targets_inside_the_evolute_try_the_other_roots():
    # Elliptic Ad/Ab: near the MCP several normals pass through the target, and the first
    # root found need not be the pose's; the solver tries the others.
    finger = Finger.paper_elliptic()
    theta = finger.couple(0.6195, 0.2182, 0.9657)
    target = finger.fk(theta)
    roots = engine.all_roots(finger.geometry, target[None])
    assert np.count_nonzero(np.isfinite(roots)) == 3
    t1, _ = theta1_from_target(finger, target)
    assert abs(t1 - theta[0]) > 0.1
    res = solve_newton(finger, target)
    assert bool(res.converged) and res.residual < EXACT


def test_far_target_is_flagged_not_solved(finger):
    res = solve_newton(finger, [[0.0, 0.0, 200.0], [0.0, 500.0, 0.0]])
    assert not res.converged.any() and not res.reachable.any()
    assert np.all(res.within_limits)
    # The nearest pose within the limits of a point straight ahead is the straight finger.
    np.testing.assert_allclose(res.residual[0], 200.0 - finger.length, atol=1e-6)
    assert "0 of 2 targets converged" in res.message and "2 out of reach" in res.message


def test_behind_the_palm_is_flagged():
    finger = Finger.paper()
    res = solve_newton(finger, [[0.0, -40.0, -30.0], [0.0, 0.0, -60.0]])
    assert not res.converged.any() and not res.reachable.any()
    assert np.all(res.residual > 30.0) and np.all(res.within_limits)


def test_nearest_in_limit_pose_beats_every_sample():
    # For targets out of reach within the limits, the returned pose is no farther from the
    # target than any of many random in-limit coupled poses.
    finger = Finger.paper()
    targets = np.array([[0.0, 40.0, 60.0], [0.0, 0.0, 150.0], [0.0, 45.0, 40.0],
                        [0.0, -40.0, -30.0], [70.0, 20.0, 20.0]])
    res = solve_newton(finger, targets)
    assert not res.converged.any()
    ws = sample_workspace(finger, 200000, seed=0, coupled=True)
    nearest = np.min(np.linalg.norm(ws.tips[None] - targets[:, None], axis=-1), axis=1)
    assert np.all(res.residual <= nearest + 1e-9)


def test_hyperextension_is_reachable_only_outside_the_limits():
    finger = Finger.paper()
    target = [0.0, 40.0, 60.0]
    res = solve_newton(finger, target)
    assert not res.converged and res.reachable and res.within_limits
    assert res.outside_limits
    free = solve_newton(finger, target, respect_limits=False)
    assert free.residual < EXACT and not free.within_limits and not free.converged
    assert free.theta[1] < 0  # a hyperextended MCP
    assert np.all(np.abs(free.theta[:3]) <= EXTENDED_LIMITS[:, 1])


def test_wider_limits_and_alpha_override():
    finger = Finger.paper()
    circle = condyle.trajectories.circle()
    assert solve(finger, circle).n_converged == 258
    limits = np.array(finger.limits)
    limits[1, 0] = np.radians(-20.0)
    assert solve(finger, circle, limits=limits).success
    other = finger.replace(alpha=1.5)
    theta = other.couple(0.1, 0.5, 0.8)
    res = solve(finger, other.fk(theta), alpha=1.5)
    np.testing.assert_allclose(res.theta, theta, atol=1e-9)


def test_limits_are_respected_and_tol_reported():
    finger = Finger.paper()
    res = solve(finger, condyle.trajectories.circle(), tol=1e-3)
    lo, hi = finger.limits[:, 0], finger.limits[:, 1]
    assert np.all(res.theta >= lo) and np.all(res.theta <= hi)
    assert res.tol == 1e-3
    assert np.all(res.converged == (res.residual <= 1e-3))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"targets": [[0.0, np.nan, 50.0]]}, r"Expected `targets` to be finite, got nan"),
        ({"targets": [np.inf, 0.0, 50.0]}, r"Expected `targets` to be finite"),
        ({"targets": [0.0, 50.0]}, r"Expected `targets` to have shape \(\.\.\., 3\), got \(2,\)"),
        ({"targets": "abc"}, r"Expected `targets` to be numeric"),
        ({"tol": 0.0}, r"Expected `tol` to be finite and positive"),
        ({"alpha": -1.0}, r"Expected `alpha` to be finite and positive"),
        ({"limits": np.zeros((3, 2))}, r"Expected `limits` to have shape \(4, 2\)"),
        ({"backend": "gpu"}, r"Expected `backend` to be one of"),
        ({"method": "magic"}, r"Expected `method` to be one of \('newton', 'pcl', 'optimize'\)"),
        ({"finger": "paper"}, r"Expected `model` to be a Finger or a Hand, got str\."),
    ],
)
def test_bad_input(kwargs, match):
    args = {"finger": Finger.paper(), "targets": [[0.0, 50.0, 50.0]], **kwargs}
    with pytest.raises(CondyleError, match=match):
        solve(args.pop("finger"), args.pop("targets"), **args)


def test_theta1_from_target_bad_input():
    with pytest.raises(CondyleError, match="to be finite"):
        theta1_from_target(Finger.paper(), [np.nan, 0.0, 1.0])


def test_empty_batch():
    res = solve(Finger.paper(), np.zeros((0, 3)))
    assert res.theta.shape == (0, 4) and res.success and res.message == "newton: no targets."


@pytest.mark.parametrize("method", ["newton", "pcl", "optimize"])
def test_absurdly_far_targets_are_refused(method):
    far = r"within 1e\+06 mm of the MCP.*1e\+155 at index \(0, 0\)"
    with pytest.raises(CondyleError, match=far):
        solve(Finger.paper(), [[1e155, 0, 0]], method=method)
    with pytest.raises(CondyleError, match=r"-2e\+07 at index \(1, 2\)"):
        solve(Finger.paper(), [[0, 0, 50], [0, 0, -2e7]], method=method)


def test_far_but_sane_target_is_an_honest_failure():
    res = solve_newton(Finger.paper(), [[0.0, 0.0, 1e5]])
    assert not res.converged[0] and not res.reachable[0]
    np.testing.assert_allclose(res.residual, 1e5 - 89.0)


@pytest.mark.skipif(not kern.HAVE_NUMBA, reason="numba not installed")
def test_workers_give_the_same_solutions(rng):
    finger = Finger.paper_elliptic()
    box = finger.coupled_limits
    x = rng.uniform(box[:, 0], box[:, 1], (140_000, 3))
    targets = finger.fk(finger.couple(*x.T))
    one = solve_newton(finger, targets, workers=1)
    two = solve_newton(finger, targets, workers=2)
    np.testing.assert_array_equal(one.theta, two.theta)
    assert one.success and one.residual.max() < 1e-9


def test_a_solve_stopped_at_its_iteration_bound_says_so():
    finger = Finger.paper()
    target = [[45.28492784555999, 73.60761912583976, -90.1032430726567]]  # out of reach
    res = solve_newton(finger, target)
    bound = kern.LM_MAX_ITER + 5 * kern.LM_MAX_ITER_RETRY
    assert res.iterations[0] == bound and res.stopped[0] and not res.converged[0]
    assert res.message.endswith("1 stopped at an iteration bound; status MAX_ITER 1).")
    easy = solve_newton(finger, finger.fk(finger.couple(0.1, 0.5, 0.6)))
    assert not easy.stopped.any() and "iteration bound" not in easy.message


@pytest.mark.skipif(not kern.HAVE_NUMBA, reason="numba not installed")
def test_root_scan_is_the_same_compiled_and_vectorised(rng):
    g = Finger.paper_elliptic().geometry
    t = np.column_stack([rng.uniform(-8, 8, 3000), rng.uniform(-10, 10, 3000),
                         rng.uniform(-6, 6, 3000)])
    t = t[engine.near_evolute(g, t)]
    fast, slow = engine.all_roots(g, t, True), engine.all_roots(g, t, False)
    np.testing.assert_array_equal(np.isnan(fast), np.isnan(slow))
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-12)
    assert np.any(np.isfinite(fast[:, 2]))  # some targets have three roots


@pytest.mark.parametrize("numba", [True, False])
def test_elliptic_start_is_good_near_the_straight_finger(numba):
    # The elliptic MCP's start table is read in the target's polar coordinates about
    # the MCP, smooth up to the straight finger: one step solves most nearly straight
    # targets (86 % here; tabulated by theta3 none, 4.7 steps on average). The rest are
    # targets whose first root of eq. (10) is not the pose's (the further starts' work).
    finger = Finger.paper_elliptic()
    rng = np.random.default_rng(11)
    n = 2000
    t3 = rng.uniform(0.02, 0.1, n)
    theta = np.stack([rng.uniform(-0.3, 0.3, n), rng.uniform(0.1, 1.2, n), t3,
                      t3 / finger.alpha], axis=-1)
    targets = np.ascontiguousarray(finger.fk(theta))
    geom = finger.geometry
    tables = start_tables(geom, finger.alpha)
    _, err, iters = engine.first_solve(geom, finger.alpha, targets, finger.coupled_limits,
                                         tables, numba)
    one_step = (iters <= 1) & (err < EXACT)
    assert one_step.mean() > 0.8 and iters.mean() < 2.0
