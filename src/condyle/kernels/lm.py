"""A bounded Levenberg-Marquardt for many small independent least-squares problems.

The one solver of every batch of small problems: the inverse kinematics'
bounded coupled solve (:mod:`condyle.kernels.ik`), the per-frame angle solve
of the whole-finger fit (:mod:`condyle.kernels.finger_fit`), the hand's per-frame solve.
:func:`make_solver` builds, for a residual function, the solve of one problem
(a few unknowns, a few residuals) on a back end of
:mod:`condyle.kernels.backend`: compiled, one problem per call, inlined into
a loop over problems; or numpy, a whole batch per call (every array then has
a trailing batch axis). One set of rules, a :class:`Rules` record:
Marquardt's scaling (the diagonal of ``J^T J``, floored), one damping per
problem, a step accepted when it does not raise the cost, the damping divided
on success and multiplied on failure, an optional trust region (the largest
change of any unknown per step), an optional box (an active set at the bounds,
then clipping), and a bound on iterations. Each problem has its own damping, so
that one hard problem never sets the others' steps.

The residual function ``resjac(params, data, x, r, J)`` writes the residuals
``r (rows,)`` and their Jacobian ``J (rows, m)`` at ``x (m,)``; it is called
once per iteration (twice after a rejected step: the trial's Jacobian is kept
when the step is accepted). :func:`dense_resjac` makes one problem's residual
function on the numpy back end the pair of functions
:func:`condyle.kernels.lm_large.check_jacobian` compares.

Each problem's solve ends with a :class:`~condyle.kernels.status.Status` code,
the convention :mod:`condyle.kernels.lm_large` shares: ``COST``, ``FTOL``,
``XTOL`` or ``DAMPING`` (in that order where several hold at once), or
``MAX_ITER``, the one code of a problem not done.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from .backend import called, compiled
from .status import Status

__all__ = ["Rules", "build_linear", "dense_resjac", "make_solver"]

# The status codes as plain ints, the constants the compiled solve is built with.
_MAX_ITER, _FTOL, _XTOL = int(Status.MAX_ITER), int(Status.FTOL), int(Status.XTOL)
_DAMPING, _COST = int(Status.DAMPING), int(Status.COST)


class Rules(NamedTuple):
    """The solver's rules, every one a float (the compiled code takes a tuple of floats).

    A problem is done when an accepted step changed no unknown by ``xtol`` or
    more (status ``XTOL``) or lowered the cost by at most ``ftol`` of it
    (``max(cost, tiny)``; ``FTOL``), when its cost is at most ``cost_tol``
    (squared residual units; ``COST``), or when its damping exceeds
    ``lam_max`` (no descent left: a minimum; ``DAMPING``); it stops undone at
    ``max_iter`` iterations (``MAX_ITER``). The damping starts at ``lam0``, is
    divided by ``down`` (not below ``lam_min``) on an accepted step and
    multiplied by ``up`` on a rejected one; Marquardt's scaling is floored at
    ``diag_floor``. No unknown changes by more than ``max_step`` in one step.
    The first ten fields are the tuple :func:`make_solver` took before the last
    two were added: a ten-tuple still works (``cost_tol=0``, no trust region).
    """

    max_iter: float
    xtol: float
    ftol: float
    lam0: float
    down: float
    up: float
    lam_min: float
    lam_max: float
    diag_floor: float
    tiny: float
    cost_tol: float = 0.0
    max_step: float = np.inf


def _extras(rules):
    # cost_tol and max_step of a ten- or twelve-field rules tuple.
    return (rules[10], rules[11]) if len(rules) > 10 else (0.0, np.inf)


@functools.cache
def _extras_nb():
    # _extras for compiled code: which fields exist is known when it is compiled.
    from numba.extending import overload

    def extras(rules):  # pragma: no cover - replaced by the overload
        return _extras(rules)

    @overload(extras, inline="always")
    def _typed(rules):
        if len(rules) > 10:
            return lambda rules: (rules[10], rules[11])
        return lambda rules: (0.0, np.inf)

    return extras


def build_linear(b):
    """Small dense solves on back end ``b``: ``(cholesky, cho_solve, solve3)``."""
    jit, where = b.jit, b.where

    @jit
    def cholesky(A, m):
        # The lower Cholesky factor of A[:m, :m] (symmetric positive definite), in place.
        for j in range(m):
            d = A[j, j]
            for k in range(j):
                d = d - A[j, k] * A[j, k]
            d = np.sqrt(d)
            A[j, j] = d
            for i in range(j + 1, m):
                s = A[i, j]
                for k in range(j):
                    s = s - A[i, k] * A[j, k]
                A[i, j] = s / d

    @jit
    def cho_solve(L, v, m):
        # v overwritten by the solution of L L^T x = v (L from cholesky).
        for i in range(m):
            s = v[i]
            for k in range(i):
                s = s - L[i, k] * v[k]
            v[i] = s / L[i, i]
        for i in range(m - 1, -1, -1):
            s = v[i]
            for k in range(i + 1, m):
                s = s - L[k, i] * v[k]
            v[i] = s / L[i, i]

    @jit
    def solve3(A, v):
        # v overwritten by the solution of the symmetric 3 x 3 A x = v (its lower
        # triangle read), by the adjugate: no square roots, 0 where A is singular.
        a11, a21, a22, a31, a32, a33 = A[0, 0], A[1, 0], A[1, 1], A[2, 0], A[2, 1], A[2, 2]
        c11 = a22 * a33 - a32 * a32
        c12 = a31 * a32 - a21 * a33
        c13 = a21 * a32 - a31 * a22
        c22 = a11 * a33 - a31 * a31
        c23 = a21 * a31 - a11 * a32
        c33 = a11 * a22 - a21 * a21
        det = a11 * c11 + a21 * c12 + a31 * c13
        inv = 1.0 / where(det == 0.0, 1.0, det)
        inv = where(det == 0.0, 0.0, inv)
        v1, v2, v3 = v[0] + 0.0, v[1] + 0.0, v[2] + 0.0  # (copies: numpy's rows are views)
        v[0] = (c11 * v1 + c12 * v2 + c13 * v3) * inv
        v[1] = (c12 * v1 + c22 * v2 + c23 * v3) * inv
        v[2] = (c13 * v1 + c23 * v2 + c33 * v3) * inv

    return cholesky, cho_solve, solve3


def _build_shape(b, m_fixed, rows_fixed):
    """The problem's ``size(x, r) -> (m, rows)`` and its ``linear_solve(A, v, m)``.

    Sizes known at build time are constants, so that the compiler unrolls the
    loops over unknowns and residuals; three unknowns are solved by the adjugate.
    """
    jit = b.jit
    cholesky, cho_solve, solve3 = b.get(build_linear)

    if m_fixed == 3:
        @jit
        def linear_solve(A, v, m):
            solve3(A, v)
    else:
        @jit
        def linear_solve(A, v, m):
            cholesky(A, m)
            cho_solve(A, v, m)

    if m_fixed is None:
        @jit
        def size(x, r):
            return x.shape[0], r.shape[0]
    elif rows_fixed is None:
        @jit
        def size(x, r):
            return m_fixed, r.shape[0]
    else:
        @jit
        def size(x, r):
            return m_fixed, rows_fixed

    return size, linear_solve


def _build_steps(b, m_fixed, rows_fixed, bounded):
    """The pieces of one iteration on back end ``b`` (see :func:`make_solver`)."""
    jit, where, clip = b.jit, b.where, b.clip
    size, linear_solve = _build_shape(b, m_fixed, rows_fixed)

    @jit
    def sumsq(r, rows):
        c = r[0] * r[0]
        for k in range(1, rows):
            c = c + r[k] * r[k]
        return c

    @jit
    def normal(J, r, A, step, m, rows):
        # The lower triangle of A = J^T J, and step = -J^T r (the descent direction).
        for a in range(m):
            g = J[0, a] * r[0]
            for k in range(1, rows):
                g = g + J[k, a] * r[k]
            step[a] = -g
            for c in range(a + 1):
                s = J[0, a] * J[0, c]
                for k in range(1, rows):
                    s = s + J[k, a] * J[k, c]
                A[a, c] = s

    @jit
    def damped_step(A, step, x, lam, floor, lo, hi, m):
        # Marquardt's damping, the active set (an unknown at a bound whose descent
        # points out of the box is held: its row and column become the identity's),
        # then the linear solve, in place in step.
        for a in range(m):
            A[a, a] = A[a, a] + lam * np.maximum(A[a, a], floor)
        if bounded:
            for a in range(m):
                held = ((x[a] <= lo[a]) & (step[a] < 0.0)) | ((x[a] >= hi[a]) & (step[a] > 0.0))
                keep = where(held, 0.0, 1.0)
                for c in range(a):
                    A[a, c] = A[a, c] * keep
                for c in range(a + 1, m):
                    A[c, a] = A[c, a] * keep
                A[a, a] = A[a, a] * keep + (1.0 - keep)
                step[a] = step[a] * keep
        linear_solve(A, step, m)

    @jit
    def trial_point(x, step, trial, max_step, lo, hi, m):
        # trial = x + step, the step shortened to the trust region and clipped to the
        # box; returns the largest change of an unknown.
        big = np.abs(step[0])
        for a in range(1, m):
            big = np.maximum(big, np.abs(step[a]))
        over = big > max_step
        shrink = where(over, max_step / where(over, big, 1.0), 1.0)
        moved = 0.0 * big
        for a in range(m):
            t = x[a] + step[a] * shrink
            if bounded:
                t = clip(t, lo[a], hi[a])
            trial[a] = t
            moved = np.maximum(moved, np.abs(t - x[a]))
        return moved

    return size, sumsq, normal, damped_step, trial_point


def make_solver(resjac, m=None, *, rows=None, bounded=False, primed=False, backend=None,
                inline=True):
    """The solve of one small least-squares problem, ``solve(...) -> (status, iters)``.

    Parameters
    ----------
    resjac : callable
        ``resjac(params, data, x, r, J)``, compiled on the same back end (a
        function of a kernel factory): writes the residuals ``r (rows,)`` and
        the Jacobian ``J (rows, m)`` at ``x (m,)``. ``params`` and ``data`` are
        passed through untouched (say, the model and one problem's
        measurements).
    m : int, optional
        The number of unknowns, if known when the solver is built: the loops
        over unknowns are then unrolled, and ``m == 3`` solves by the
        adjugate. Default: ``x.shape[0]``, a Cholesky solve.
    rows : int, optional
        The number of residuals, if known when the solver is built (and ``m``
        is): the loops over residuals are unrolled. Default ``r.shape[0]``.
    bounded : bool
        With True the solve takes two more arguments, ``lo (m,)`` and
        ``hi (m,)``: the box the unknowns stay in (the start is clipped into
        it, an unknown at a bound whose descent points out is held, every
        step is clipped).
    primed : bool
        With True the caller has put the residuals and the Jacobian at the
        start in ``r`` and ``J`` (say, evaluated for a whole block of problems
        at once, where the compiler vectorises them), and the start in the box:
        the solve does not evaluate them again.
    backend : Backend, optional
        The back end (default :func:`~condyle.kernels.backend.compiled`).
    inline : bool
        With False (compiled only) the solve is compiled once as a called function
        (:func:`condyle.kernels.backend.called`), not copied into the loop that calls
        it: for a solve that is big to compile (unknowns and residuals not known when
        it is built), whose one call per problem costs little beside its iterations.

    Returns
    -------
    solve : callable
        ``solve(params, data, x, r, J, rn, A, step, trial, rules[, lo, hi])
        -> (status, iters)``. A caller with ``m`` unknowns and ``rows``
        residuals allocates once, outside its loop over problems, the work
        arrays ``r`` and ``rn`` ``(rows,)``, ``J (rows, m)``, ``A (m, m)``,
        ``step`` and ``trial`` ``(m,)``; then, per problem, puts the start in
        ``x (m,)`` (say, that problem's row of an ``(n, m)`` output) and calls
        ``solve``. On return ``x`` holds the solution and ``r`` its residuals
        (the cost is ``r @ r``); ``status`` is the int code of the
        :class:`~condyle.kernels.status.Status` that ended the solve (see
        :class:`Rules`): ``status != Status.MAX_ITER`` when a tolerance of
        ``rules`` ended it, ``MAX_ITER`` (0) when ``max_iter`` did; ``iters``
        is the number of iterations. ``rules`` is a :class:`Rules`, or any tuple of
        its first ten or all twelve fields, as floats (pass ``tuple(rules)``
        into a compiled loop). On the numpy back end every array has a
        trailing batch axis (``x (m, n)``, ``J (rows, m, n)``, ...; ``lo``
        and ``hi`` ``(m,)`` or ``(m, n)``) and ``status``, ``iters`` are
        ``(n,)``.

    Examples
    --------
    >>> import numpy as np
    >>> from condyle.kernels.backend import NUMPY
    >>> def resjac(params, data, x, r, J):   # x^2 = data, one unknown
    ...     r[0] = x[0] * x[0] - data[0]
    ...     J[0, 0] = 2.0 * x[0]
    >>> solve = make_solver(resjac, 1, bounded=True, backend=NUMPY)
    >>> x, data = np.ones((1, 3)), np.array([[4.0, 9.0, 16.0]])
    >>> work = [np.empty(s) for s in [(1, 3), (1, 1, 3), (1, 3), (1, 1, 3), (1, 3), (1, 3)]]
    >>> rules = Rules(50, 1e-12, 1e-14, 1e-3, 3.0, 4.0, 1e-12, 1e10, 1e-12, 1e-300)
    >>> status, iters = solve(None, data, x, *work, rules, np.zeros(1), np.full(1, 3.5))
    >>> np.round(x, 12).tolist(), [Status(s).name for s in status]
    ([[2.0, 3.0, 3.5]], ['COST', 'COST', 'FTOL'])

    (the first two end on a zero cost, ``cost_tol`` being 0; the third at its bound.)
    """
    b = compiled() if backend is None else backend
    jit, where, any_, not_, clip = b.jit, b.where, b.any_, b.not_, b.clip
    extras = _extras if b.name == "numpy" else _extras_nb()
    size, sumsq, normal, damped_step, trial_point = _build_steps(b, m, rows, bounded)
    # numba inlines a function by copying its code, and that of everything it inlines,
    # into each caller: the iteration below, inlined into the unbounded solve and that into
    # a loop, is compiled twice.
    outer = jit if inline or b.name == "numpy" else called

    @outer
    def core(params, data, x, r, J, rn, A, step, trial, rules, lo, hi):
        max_iter, xtol, ftol, lam0, down, up = (rules[0], rules[1], rules[2], rules[3],
                                                rules[4], rules[5])
        lam_min, lam_max, floor, tiny = rules[6], rules[7], rules[8], rules[9]
        cost_tol, max_step = extras(rules)
        n, rows = size(x, r)
        if bounded and not primed:
            for a in range(n):
                x[a] = clip(x[a], lo[a], hi[a])
        if not primed:
            resjac(params, data, x, r, J)
        cost = sumsq(r, rows)
        lam = lam0 + 0.0 * cost
        active = cost > cost_tol
        status = where(active, _MAX_ITER, _COST)
        iters = where(active, 0, 0)
        it = 0
        # (a while loop, not a break: compiled, a break out of this inlined loop keeps
        # the compiler from pruning the reference counts of the arrays passed in, ~10 ns
        # each per problem)
        while it < max_iter and any_(active):
            it += 1
            iters = iters + where(active, 1, 0)
            normal(J, r, A, step, n, rows)
            damped_step(A, step, x, lam, floor, lo, hi, n)
            moved = trial_point(x, step, trial, max_step, lo, hi, n)
            resjac(params, data, trial, rn, J)
            c_new = sumsq(rn, rows)
            take = active & (c_new <= cost)
            for a in range(n):
                x[a] = where(take, trial[a], x[a])
            for k in range(rows):
                r[k] = where(take, rn[k], r[k])
            by_x = moved < xtol
            by_f = cost - c_new <= ftol * np.maximum(cost, tiny)
            cost = where(take, c_new, cost)
            lam = where(take, np.maximum(lam / down, lam_min), where(active, lam * up, lam))
            solved = cost <= cost_tol
            finished = (take & (by_x | by_f)) | (lam > lam_max) | solved
            # (the damping passes lam_max only on a rejected step: the last reason left)
            code = where(solved, _COST, where(take & by_f, _FTOL,
                                              where(take & by_x, _XTOL, _DAMPING)))
            status = where(active & finished, code, status)
            active = active & not_(finished)
            if any_(active & not_(take)):
                # J is the rejected trial's: the current point's again.
                resjac(params, data, x, rn, J)
        return status, iters

    if bounded:
        return core

    @jit
    def solve(params, data, x, r, J, rn, A, step, trial, rules):
        # (x stands in for the box, which is not read)
        return core(params, data, x, r, J, rn, A, step, trial, rules, x, x)

    return solve


def dense_resjac(resjac, params, data, rows):
    """One problem's residual function on the numpy back end as ``(fun, jac)`` of ``x``.

    The pair :func:`condyle.kernels.lm_large.check_jacobian` compares, so that
    every batch's residual function can be checked against central differences.

    Parameters
    ----------
    resjac : callable
        ``resjac(params, data, x, r, J)`` built on the numpy back end (every
        array with a trailing batch axis), as :func:`make_solver` takes it.
    params : tuple
        Passed through.
    data : array_like
        One problem's data, without the batch axis.
    rows : int
        The number of residuals.

    Returns
    -------
    fun : callable
        ``fun(x (m,)) -> r (rows,)``.
    jac : callable
        ``jac(x (m,)) -> J (rows, m)``.

    Examples
    --------
    >>> def resjac(params, data, x, r, J):   # x^2 = data
    ...     r[0] = x[0] * x[0] - data[0]
    ...     J[0, 0] = 2.0 * x[0]
    >>> fun, jac = dense_resjac(resjac, None, np.array([4.0]), 1)
    >>> fun(np.array([3.0])).tolist(), jac(np.array([3.0])).tolist()
    ([5.0], [[6.0]])
    """
    batch = np.asarray(data, dtype=float)[..., None]

    def evaluate(x):
        x = np.array(x, dtype=float).reshape(-1, 1)
        r, J = np.empty((rows, 1)), np.empty((rows, x.shape[0], 1))
        resjac(params, batch, x, r, J)
        return r[:, 0], J[:, :, 0]

    return (lambda x: evaluate(x)[0]), (lambda x: evaluate(x)[1])
