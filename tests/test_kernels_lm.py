"""The batched small Levenberg-Marquardt: the per-frame angle solve, compiled against numpy."""

import functools

import numpy as np
import pytest

from condyle import Finger
from condyle.fit import frame_angles
from condyle.kernels import backend
from condyle.kernels.status import Status

pytestmark = pytest.mark.skipif(not backend.HAVE_NUMBA, reason="numba is not installed")
TRUTH = Finger.paper_elliptic().replace(alpha=1.5)
#: The worst relative error of an analytic Jacobian against central differences
#: (:func:`condyle.kernels.lm_large.check_jacobian`: their error ~1e-10 at its step).
JAC_TOL = 1e-6


def _problem(rng, n=300):
    theta = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(0, 1.3, n),
                             rng.uniform(0, 1.2, n), rng.uniform(0, 0.8, n)])
    data = TRUTH.landmarks(theta) + rng.normal(0, 0.1, (n, 5, 3))
    return theta, data, theta + rng.normal(0, 0.2, theta.shape)


def test_compiled_frame_solve_equals_the_numpy_one(rng, monkeypatch):
    _, data, start = _problem(rng)
    fast, fast_done = frame_angles.solve_angles(TRUTH.geometry, 1.5, data, start)
    monkeypatch.setattr(backend, "HAVE_NUMBA", False)
    slow, slow_done = frame_angles.solve_angles(TRUTH.geometry, 1.5, data, start)
    np.testing.assert_allclose(fast, slow, atol=1e-8)
    np.testing.assert_array_equal(fast_done, slow_done)
    assert fast_done.dtype.kind == "i" and np.all(fast_done != Status.MAX_ITER)


def test_frame_solve_stops_at_its_bound(rng):
    _, data, start = _problem(rng, 20)
    theta, status = frame_angles.solve_angles(TRUTH.geometry, 1.5, data, start, max_iter=1)
    assert np.all(status == Status.MAX_ITER) and np.all(np.isfinite(theta))
    theta, status = frame_angles.solve_angles(TRUTH.geometry, 1.5, data, start, max_iter=0)
    np.testing.assert_array_equal(theta, start)
    assert np.all(status == Status.MAX_ITER)


def test_normal_equations_match_numpy():
    from condyle.kernels.finger_fit import normal_equations

    rng = np.random.default_rng(3)
    J = rng.normal(size=(1000, 7))
    r = rng.normal(size=1000)
    A, g = normal_equations(J, r)
    np.testing.assert_allclose(A, J.T @ J, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(g, J.T @ r, rtol=1e-12, atol=1e-10)
    assert np.array_equal(A, A.T)


def test_project_out_matches_numpy_and_is_orthogonal():
    from condyle.kernels.finger_fit import project_out

    rng = np.random.default_rng(4)
    Jt = rng.normal(size=(50, 16, 4))
    Js = rng.normal(size=(50, 16, 15))
    JtT = Jt.transpose(0, 2, 1)
    want = Js - Jt @ np.linalg.solve(JtT @ Jt + 1e-9 * np.eye(4), JtT @ Js)
    got = project_out(Jt, Js, 1e-9)
    np.testing.assert_allclose(got, want, atol=1e-10)
    assert np.abs(JtT @ got).max() < 1e-8


# ---------------------------------------------------------------------- the solver itself
def _exp_resjac(params, data, x, r, J):
    # r_k = x0 exp(x1 t_k) - data_k on t = 0, 0.5, 1 (one problem's three residuals).
    for k in range(3):
        t = 0.5 * k
        e = np.exp(x[1] * t)
        r[k] = x[0] * e - data[k]
        J[k, 0] = e + 0.0 * x[0]
        J[k, 1] = x[0] * t * e


@functools.cache  # one compile per variant: each costs seconds
def _compiled_batch(bounded, m=None, inline=True):
    import numba

    from condyle.kernels import lm
    from condyle.kernels.backend import compiled

    b = compiled()
    entry = numba.njit
    solve = lm.make_solver(b.jit(_exp_resjac), m, rows=None, bounded=bounded, backend=b,
                           inline=inline)

    if bounded:
        @entry
        def run(data, x, lo, hi, rules, done, iters):
            r, rn, J, A = np.empty(3), np.empty(3), np.empty((3, 2)), np.empty((2, 2))
            step, trial = np.empty(2), np.empty(2)
            for i in range(x.shape[0]):
                done[i], iters[i] = solve(0.0, data[i], x[i], r, J, rn, A, step, trial, rules,
                                          lo, hi)
    else:
        @entry
        def run(data, x, lo, hi, rules, done, iters):
            r, rn, J, A = np.empty(3), np.empty(3), np.empty((3, 2)), np.empty((2, 2))
            step, trial = np.empty(2), np.empty(2)
            for i in range(x.shape[0]):
                done[i], iters[i] = solve(0.0, data[i], x[i], r, J, rn, A, step, trial, rules)
    return run


def _numpy_batch(data, x0, rules, lo=None, hi=None):
    from condyle.kernels import lm
    from condyle.kernels.backend import NUMPY

    n = len(x0)
    x = np.ascontiguousarray(x0.T)
    work = [np.empty(s) for s in ((3, n), (3, 2, n), (3, n), (2, 2, n), (2, n), (2, n))]
    bounded = lo is not None
    solve = lm.make_solver(_exp_resjac, 2, bounded=bounded, backend=NUMPY)
    box = (lo, hi) if bounded else ()
    done, iters = solve(0.0, data.T, x, *work, tuple(rules), *box)
    return x.T, done, iters


def _exp_problem(rng, n=40):
    truth = np.column_stack([rng.uniform(1.0, 3.0, n), rng.uniform(-1.0, 1.0, n)])
    t = np.array([0.0, 0.5, 1.0])
    data = truth[:, :1] * np.exp(truth[:, 1:] * t)
    return truth, data, truth + rng.normal(0.0, 0.3, truth.shape)


def test_solver_compiled_equals_numpy_and_finds_the_truth(rng):
    from condyle.kernels.lm import Rules

    truth, data, start = _exp_problem(rng)
    rules = Rules(50, 1e-13, 1e-15, 1e-3, 3.0, 4.0, 1e-12, 1e10, 1e-12, 1e-300)
    x = start.copy()
    done, iters = np.zeros(len(x), dtype=np.int64), np.zeros(len(x), dtype=np.int64)
    _compiled_batch(False)(data, x, x[0], x[0], tuple(rules), done, iters)
    xn, done_n, iters_n = _numpy_batch(data, start, rules)
    np.testing.assert_allclose(x, truth, atol=1e-9)
    np.testing.assert_allclose(xn, x, atol=1e-12)
    # (exp's last bit differs between the back ends: a problem may stop one step apart,
    # on a zero cost or on the step's size)
    np.testing.assert_array_equal(done_n != Status.MAX_ITER, done != Status.MAX_ITER)
    assert np.abs(np.broadcast_to(iters_n, iters.shape) - iters).max() <= 1
    assert done.all() and iters.max() < 50
    # The rules' first ten fields alone: the same solve (no cost tolerance, no trust region).
    x10 = start.copy()
    _compiled_batch(False, 2)(data, x10, x10[0], x10[0], tuple(rules)[:10], done, iters)
    np.testing.assert_allclose(x10, x, atol=1e-12)


def test_solver_called_not_inlined_is_the_same_solve(rng):
    # inline=False: the iteration compiled once as a called function; the same solve to
    # rounding (fused multiply-adds fall where the code is inlined). Unbounded, as the one
    # called solver (the hand markers') is: each variant compiled costs seconds.
    from condyle.kernels.lm import Rules

    _, data, start = _exp_problem(rng)
    rules = tuple(Rules(50, 1e-13, 1e-15, 1e-3, 3.0, 4.0, 1e-12, 1e10, 1e-12, 1e-300))
    lo, hi = np.full(2, -5.0), np.array([5.0, 0.5])
    out = []
    for inline in (True, False):
        x = start.copy()
        done, iters = np.zeros(len(x), dtype=np.int64), np.zeros(len(x), dtype=np.int64)
        _compiled_batch(False, inline=inline)(data, x, lo, hi, rules, done, iters)
        out.append((x, done, iters))
    # (on these tight tolerances a problem whose cost nears zero may take more steps)
    (x, done, _), (xc, done_c, _) = out
    np.testing.assert_allclose(xc, x, atol=1e-12)
    np.testing.assert_array_equal(done_c != Status.MAX_ITER, done != Status.MAX_ITER)


def test_solver_box_holds_an_unknown_at_its_bound_and_stops_at_its_iteration_bound(rng):
    from condyle.kernels.lm import Rules

    truth, data, start = _exp_problem(rng, 10)
    lo, hi = np.array([0.0, -5.0]), np.array([1.5, 5.0])  # most scales lie above 1.5
    rules = Rules(100, 1e-13, 1e-15, 1e-3, 3.0, 4.0, 1e-12, 1e10, 1e-12, 1e-300,
                  cost_tol=0.0, max_step=0.25)
    x = start.copy()
    done, iters = np.zeros(10, dtype=np.int64), np.zeros(10, dtype=np.int64)
    _compiled_batch(True, 2)(data, x, lo, hi, tuple(rules), done, iters)
    xn, done_n, _ = _numpy_batch(data, start, rules, lo, hi)
    assert np.all((x >= lo) & (x <= hi)) and done.all()
    above = truth[:, 0] > hi[0]
    np.testing.assert_array_equal(x[above, 0], hi[0])
    np.testing.assert_allclose(x[~above], truth[~above], atol=1e-9)
    np.testing.assert_allclose(xn, x, atol=1e-9)
    np.testing.assert_array_equal(done_n, done)
    x = start.copy()
    _compiled_batch(True, 2)(data, x, lo, hi, tuple(rules._replace(max_iter=1)), done, iters)
    assert np.all(done == Status.MAX_ITER) and np.all(iters == 1)


def test_primed_solver_takes_the_callers_start_evaluation(rng):
    from condyle.kernels import lm
    from condyle.kernels.backend import NUMPY
    from condyle.kernels.lm import Rules

    _, data, start = _exp_problem(rng, 12)
    rules = tuple(Rules(50, 1e-13, 1e-15, 1e-3, 3.0, 4.0, 1e-12, 1e10, 1e-12, 1e-300))
    lo, hi = np.array([0.0, -5.0]), np.array([1.5, 5.0])
    n = len(start)
    plain = lm.make_solver(_exp_resjac, 2, bounded=True, backend=NUMPY)
    primed = lm.make_solver(_exp_resjac, 2, bounded=True, primed=True, backend=NUMPY)
    shapes = ((3, n), (3, 2, n), (3, n), (2, 2, n), (2, n), (2, n))
    x_plain = np.ascontiguousarray(start.T)
    done, iters = plain(0.0, data.T, x_plain, *[np.empty(s) for s in shapes], rules, lo, hi)
    # Primed: the caller clips the start and evaluates it; the solve takes the same steps.
    x = np.clip(start, lo, hi).T.copy()
    work = [np.empty(s) for s in shapes]
    _exp_resjac(0.0, data.T, x, work[0], work[1])
    done_p, iters_p = primed(0.0, data.T, x, *work, rules, lo, hi)
    np.testing.assert_array_equal(x, x_plain)
    np.testing.assert_array_equal(done_p, done)
    np.testing.assert_array_equal(iters_p, iters)
    # A wrong evaluation handed in is taken as it is: the solve does not redo it.
    x = np.clip(start, lo, hi).T.copy()
    work = [np.zeros(s) for s in shapes]
    _, iters_0 = primed(0.0, data.T, x, *work, rules, lo, hi)
    np.testing.assert_array_equal(iters_0, 0)  # (a zero residual: solved at the start)


# ---------------------------------------------------------------------- the status codes
def _atan_resjac(params, data, x, r, J):
    # r = atan(x) - data: Gauss-Newton overshoots from |x| > 1.4 (a rejected step).
    r[0] = np.arctan(x[0]) - data[0]
    J[0, 0] = 1.0 / (1.0 + x[0] * x[0])


def _status_of(rules, start, data=0.0):
    from condyle.kernels import lm
    from condyle.kernels.backend import NUMPY

    solve = lm.make_solver(_atan_resjac, 1, rows=1, backend=NUMPY)
    x = np.array([[float(start)]])
    work = [np.empty(s) for s in ((1, 1), (1, 1, 1), (1, 1), (1, 1, 1), (1, 1), (1, 1))]
    status, iters = solve(None, np.array([[data]]), x, *work, tuple(rules))
    return Status(int(np.asarray(status).ravel()[0])), int(np.asarray(iters).ravel()[0])


@pytest.mark.parametrize(("change", "start", "want", "iters"), [
    ({"cost_tol": 1.0}, 0.5, Status.COST, 0),             # solved at the start
    ({"cost_tol": 1e-6}, 0.5, Status.COST, None),         # solved on the way
    ({"max_iter": 1}, 0.5, Status.MAX_ITER, 1),           # the bound, undone
    ({"xtol": 10.0}, 0.5, Status.XTOL, 1),                # any accepted step is small
    ({"ftol": 0.99}, 0.5, Status.FTOL, 1),                # any decrease is small
    ({"lam0": 1e-12, "lam_max": 1e-11, "up": 100.0}, 2.0, Status.DAMPING, 1),  # rejected
])
def test_solver_says_why_each_problem_ended(change, start, want, iters):
    from condyle.kernels.lm import Rules

    rules = Rules(50, 0.0, 0.0, 1e-3, 3.0, 4.0, 1e-15, 1e10, 1e-12, 1e-300)._replace(**change)
    got, it = _status_of(rules, start)
    assert got == want and (iters is None or it == iters)
    assert got.message.endswith(".") and (got == Status.MAX_ITER) == (it == rules.max_iter)


def test_solver_status_codes_are_the_same_compiled_and_numpy():
    from condyle.kernels.lm import Rules

    rng = np.random.default_rng(0)
    _, data, start = _exp_problem(rng, 30)
    data = data + rng.normal(0.0, 0.02, data.shape)  # (no exact fit: a cost left)
    # A cost bound, an ftol and an iteration bound that each end some of the problems
    # (numpy's counts: 23 COST, 6 FTOL, 1 MAX_ITER).
    rules = Rules(4, 1e-4, 1e-3, 1e-3, 3.0, 4.0, 1e-12, 1e10, 1e-12, 1e-300, cost_tol=4e-4)
    x = start.copy()
    status, iters = np.zeros(len(x), dtype=np.int64), np.zeros(len(x), dtype=np.int64)
    _compiled_batch(False, 2)(data, x, x[0], x[0], tuple(rules), status, iters)
    _, status_n, _ = _numpy_batch(data, start, rules)
    np.testing.assert_array_equal(status_n, status)
    assert {Status.COST, Status.FTOL, Status.MAX_ITER} <= set(status.tolist())


def test_status_messages_of_a_batch():
    from condyle.errors import CondyleError
    from condyle.kernels.status import messages

    got = messages(np.array([[0, 5], [2, 3]]))
    assert got.shape == (2, 2) and got[0, 0] == Status.MAX_ITER.message
    assert "cost_tol" in got[0, 1] and "ftol" in got[1, 0] and "xtol" in got[1, 1]
    with pytest.raises(CondyleError, match=r"Expected `status` to hold codes 0 to 5, got \[7\]"):
        messages([7])
    with pytest.raises(CondyleError, match="Expected `status` to hold codes"):
        messages([0.5])


# ---------------------------------------------------------------------- the derivative check
def _checked(resjac, params, data, rows, x):
    from condyle.kernels.lm import dense_resjac
    from condyle.kernels.lm_large import check_jacobian

    fun, jac = dense_resjac(resjac, params, data, rows)
    wrong = lambda x: jac(x) * np.where(np.arange(len(x)) == len(x) - 1, 1.01, 1.0)  # noqa: E731
    return check_jacobian(fun, jac, x), check_jacobian(fun, wrong, x)


def test_check_jacobian_of_the_ik_residual():
    from condyle.kernels import ik
    from condyle.kernels.backend import NUMPY

    resjac = NUMPY.get(ik.build_lm)[0]
    good, bad = _checked(resjac, (TRUTH.geometry, TRUTH.alpha), np.array([10.0, 40.0, 60.0]), 3,
                         np.array([0.1, 0.6, 0.9]))
    assert good < JAC_TOL and bad > 1e-3


def test_check_jacobian_of_the_finger_fit_frame_residual(rng):
    from condyle.kernels import finger_fit
    from condyle.kernels.backend import NUMPY

    resjac = NUMPY.get(finger_fit.build_frame)[0]
    theta, data, _ = _problem(rng, 1)
    good, bad = _checked(resjac, (TRUTH.geometry, 1.5, 2.0), data[0], finger_fit.FRAME_ROWS,
                         theta[0] + 0.05)
    assert good < JAC_TOL and bad > 1e-3
