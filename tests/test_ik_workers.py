"""Newton IK on several threads: the same bits as on one, every chunked stage included."""

import numpy as np
import pytest

from condyle import CondyleError, Finger
from condyle.ik import IKResult, engine, solve_newton
from condyle.ik.arguments import check_targets
from condyle.ik.seeds import start_tables
from condyle.kernels import backend
from condyle.kernels import ik as kern

#: Targets of the batches below: more than two chunks of the first stage, so that two
#: workers share it.
BIG = 2 * backend.CHUNK + 8000
#: Of them, random points in a box about the hand (most out of reach or out of the
#: limits): the retry stages, the root scan and the reachability re-solve, each then
#: cut into many chunks of its own.
WILD = 6000
#: Targets given a known pose: every start for each (some ten solves a target).
WITH_THETA0 = 2 * backend.CHUNK + 1000

needs_numba = pytest.mark.skipif(not kern.HAVE_NUMBA, reason="numba not installed")


def batch(finger, n, wild, seed=3):
    rng = np.random.default_rng(seed)
    box = finger.coupled_limits
    x = rng.uniform(box[:, 0], box[:, 1], (n - wild, 3))
    targets = np.concatenate([finger.fk(finger.couple(*x.T)),
                              rng.uniform(-120.0, 120.0, (wild, 3))])
    return targets[rng.permutation(n)]


def assert_same(one, two):
    for name in ("theta", "tip", "residual", "converged", "within_limits", "reachable",
                 "iterations", "stopped", "status"):
        np.testing.assert_array_equal(getattr(one, name), getattr(two, name), err_msg=name)
    assert one.message == two.message


@needs_numba
@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper", "paper_elliptic"])
def test_two_workers_give_the_same_bits_as_one(name):
    finger = getattr(Finger, name)()
    targets = batch(finger, BIG, WILD)
    one = solve_newton(finger, targets, workers=1)
    assert_same(one, solve_newton(finger, targets, workers=2))
    # Every stage ran: retries, targets out of the limits and out of reach.
    assert not one.success and np.any(one.iterations > kern.LM_MAX_ITER)
    assert np.any(one.outside_limits) and not one.reachable.all()


@needs_numba
@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper", "paper_elliptic"])
def test_two_workers_give_the_same_bits_as_one_with_theta0(name):
    finger = getattr(Finger, name)()
    targets = batch(finger, WITH_THETA0, WILD // 4)
    theta0 = np.radians([5.0, 20.0, 30.0, 20.0])
    one = solve_newton(finger, targets, theta0=theta0, workers=1)
    assert_same(one, solve_newton(finger, targets, theta0=theta0, workers=2))


def test_retry_chunks_depend_on_the_batch_alone():
    assert engine.retry_chunk(0) == engine.RETRY_CHUNK
    assert engine.retry_chunk(12_100) == engine.RETRY_CHUNK  # 12 chunks
    assert engine.retry_chunk(160_000) == 10_000  # RETRY_SPLIT chunks
    assert engine.retry_chunk(10**7) == backend.CHUNK
    assert engine.retry_chunk(12_100, engine.NUMPY_SPLIT, engine.NUMPY_CHUNK) == 3025


@needs_numba
def test_chunked_retry_stages_match_the_whole_batch(rng):
    # The root scan, eq. (10)'s root and the starts in many chunks (on two threads)
    # against the same kernels over the whole batch at once.
    finger = Finger.paper_elliptic()
    g = finger.geometry
    targets = np.ascontiguousarray(rng.uniform(-40.0, 40.0, (9000, 3)))
    roots = engine.all_roots(g, targets, workers=2)
    whole = np.empty_like(roots)
    kern.all_roots_loop(g.abd_across, g.abd_along, targets, whole, 0, len(targets))
    np.testing.assert_array_equal(roots, whole)
    t1, Z = engine.theta1_roots(g, targets, kern.ROOT_TOL_START, workers=2)
    t1_whole, Z_whole = kern.theta1_root_np(g.abd_across, g.abd_along, targets[:, 0],
                                            targets[:, 2], kern.ROOT_TOL_START)
    np.testing.assert_array_equal(t1, t1_whole)
    np.testing.assert_array_equal(Z, Z_whole)
    tables, box = start_tables(g, finger.alpha), finger.coupled_limits
    starts = engine.starts_from(g, targets, roots, tables, box, skip=t1, workers=2)
    np.testing.assert_array_equal(starts, engine.starts_from(g, targets, roots, tables, box,
                                                             skip=t1, workers=1))
    assert starts.shape == (len(targets), 2 * kern.MAX_ROOTS + 1, 3)


def test_at_bound_in_chunks(rng):
    n = 2 * backend.CHUNK + 17
    iters = rng.integers(0, kern.LM_MAX_ITER + 3, n)
    err = rng.choice([0.0, 1.0], n)
    expected = (iters >= kern.LM_MAX_ITER) & (err > kern.STOP_TOL)
    np.testing.assert_array_equal(engine.at_bound(iters, err, kern.LM_MAX_ITER, 2), expected)


@pytest.mark.parametrize(("bad", "message"), [
    (np.nan, r"Expected `targets` to be finite, got nan at index \(140000, 1\)"),
    (-2e6, r"Expected `targets` to lie within 1e\+06 mm of the MCP on each axis, got -2e\+06 "
           r"at index \(140000, 1\)"),
])
def test_chunked_target_check_names_the_index_in_the_whole_batch(bad, message):
    targets = np.zeros((2 * backend.CHUNK + 10_000, 3))
    assert check_targets(targets, workers=2) is targets
    targets[140_000, 1] = bad
    with pytest.raises(CondyleError, match=message):
        check_targets(targets, workers=2)


def test_workers_are_checked_before_the_solve():
    with pytest.raises(CondyleError, match="Expected `workers` to be a positive integer"):
        solve_newton(Finger.paper(), np.zeros((3, 3)), workers=0)


def test_build_on_workers_matches_one_thread_and_the_definition(rng):
    finger = Finger.paper()
    n = 2 * backend.CHUNK + 5
    theta = rng.uniform(finger.limits[:, 0] - 0.05, finger.limits[:, 1] + 0.05, (n, 4))
    target = finger.fk(theta) + rng.normal(0.0, 1e-6, (n, 3))
    kw = {"limits": finger.limits, "method": "newton", "tol": 1e-6,
          "iterations": np.arange(n), "reachable": rng.random(n) < 0.5,
          "stopped": rng.random(n) < 0.5}
    one = IKResult.build(finger, theta, target, workers=1, **kw)
    two = IKResult.build(finger, theta, target, workers=2, **kw)
    assert_same(one, two)
    residual = np.linalg.norm(finger.fk(theta) - target, axis=-1)
    np.testing.assert_allclose(one.residual, residual, rtol=1e-15, atol=1e-15)
    within = finger.within_limits(theta)
    np.testing.assert_array_equal(one.within_limits, within)
    np.testing.assert_array_equal(one.converged, (residual <= 1e-6) & within)
    np.testing.assert_array_equal(one.reachable, kw["reachable"] | one.converged)
    np.testing.assert_array_equal(one.stopped, kw["stopped"] & ~one.converged)
    assert 0 < one.n_converged < n and not one.within_limits.all()


def test_build_of_one_target_gives_scalars():
    finger = Finger.paper()
    theta = np.array([0.0, 0.2, 0.3, 0.2])
    res = IKResult.build(finger, theta, finger.fk(theta), limits=finger.limits,
                         method="newton", tol=1e-6, iterations=3, reachable=True,
                         stopped=False)
    assert res.tip.shape == (3,) and res.iterations.shape == () and res.iterations == 3
    for flag in (res.residual, res.converged, res.within_limits, res.reachable, res.stopped):
        assert isinstance(flag, np.generic)
    assert res.converged and res.reachable and not res.stopped


def test_build_of_no_targets():
    finger = Finger.paper()
    res = IKResult.build(finger, np.zeros((0, 4)), np.zeros((0, 3)), limits=finger.limits,
                         method="newton", tol=1e-6, iterations=np.zeros(0, dtype=int))
    assert res.tip.shape == (0, 3) and res.residual.shape == (0,) and res.reachable is None
    assert res.message == "newton: no targets."


@pytest.mark.slow
def test_the_numpy_back_end_shares_its_chunked_stages_too():
    # The vectorised solves run whole; the retry stages' starts and roots in chunks
    # (more than two of NUMPY_CHUNK targets retried).
    finger = Finger.paper_elliptic()
    wild = 2 * engine.NUMPY_CHUNK + 100
    targets = batch(finger, wild + 1000, wild, seed=5)
    one = solve_newton(finger, targets, backend="numpy", workers=1)
    assert_same(one, solve_newton(finger, targets, backend="numpy", workers=2))
    assert np.count_nonzero(~one.converged) > 2 * engine.NUMPY_CHUNK
