"""Optimisation IK over a whole trajectory (the paper's eq. (15)).

For the points f_1..f_n of a trajectory, all four angles of every point are
unknowns, and one sparse least-squares problem is solved for all of them::

    min  sum_i |f_i - FK(theta_i)|^2                      (mm^2)
       + smooth * sum_i |theta_i - theta_{i-1}|^2          (rad^2)
       + r * sum_i (theta3_i - alpha * theta4_i)^2         (rad^2)

subject to the joint limits (bounds). The paper writes the coupling term as
``theta4 - alpha * theta3`` (a typo); condyle's coupling is ``theta3 = alpha *
theta4``, which this module uses. With ``r = 0`` the coupling is relaxed and
the flexion chain is redundant (four unknowns for three coordinates): the
smoothness term then picks the smooth joint path. The Jacobian is sparse
(each point's fingertip block, and the smoothness rows that tie neighbours),
and its normal matrix is block-tridiagonal (4 x 4 blocks): a bounded
Levenberg-Marquardt solve with a banded Cholesky factorisation
(:func:`scipy.linalg.solveh_banded`) takes O(n) per iteration and converges
in a few iterations even with the coupling relaxed, where the problem is
badly conditioned (scipy's ``least_squares`` with its iterative ``lsmr``
trust-region solver needed hundreds of evaluations there). Bounds are held
with an active set: an angle at a limit whose gradient points out of the box
stays there. The start is the Newton solution (clipped into the limits).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
from scipy.linalg import LinAlgError, solveh_banded

from .._validation import CondyleError, as_angles, as_positive
from ..kernels import chain
from ..kernels.lm_large import LargeRules, Status, damped_diagonal, scaled_gradient, solve_large
from ..tree.finger import finger_records_of
from . import engine
from ._result import STATUS_DTYPE, IKResult
from .arguments import check_targets, resolve_finger
from .seeds import start_tables

if TYPE_CHECKING:
    from .._typing import ArrayLike
    from ..finger import Finger

__all__ = ["DEFAULT_R", "DEFAULT_SMOOTH", "OPTIMIZE_TOL", "path_problem", "solve_optimize"]

#: Default weight of the soft coupling term (mm^2 per rad^2).
DEFAULT_R = 1.0
#: Default weight of the smoothness term (mm^2 per rad^2; the paper's is 1).
DEFAULT_SMOOTH = 1.0
#: Default residual tolerance of ``converged`` for this method, mm: the smoothness term
#: trades a little fingertip error for smooth paths, so exact zeros are not expected.
OPTIMIZE_TOL = 1e-3
#: Bound on the iterations of the least-squares solve: its trial steps, accepted or not
#: (the heart, coupling relaxed, takes 95, of which 49 accepted).
MAX_ITER = 200
#: Stop when an accepted step lowers the cost by less than this fraction.
FTOL = 1e-12
#: Stop when the largest step is below this, rad.
XTOL = 1e-12
#: Levenberg-Marquardt damping (relative to the normal matrix's diagonal): start and limits,
#: the factor it is divided by on an accepted step and multiplied by on a rejected one,
#: and the floor of Marquardt's scaling.
LAM_INIT = 1e-6
LAM_MIN, LAM_MAX = 1e-15, 1e12
LAM_FACTOR = 10.0
DIAG_FLOOR = 1e-12
#: The rules of the path's solve (:func:`condyle.kernels.lm_large.solve_large`): a step
#: is taken only when it lowers the cost (``strict``); ``max_iter`` is the caller's.
RULES = LargeRules(MAX_ITER, FTOL, XTOL, gtol=0.0, lam0=LAM_INIT, down=LAM_FACTOR,
                   up=LAM_FACTOR, lam_min=LAM_MIN, lam_max=LAM_MAX, diag_floor=DIAG_FLOOR,
                   strict=True)
#: Half bandwidth of the normal matrix: neighbours' angles are 4 columns apart.
_BAND = 4


def path_problem(geom, targets, alpha, r, smooth, theta_prev):
    """Residual and sparse Jacobian functions of eq. (15) for one trajectory.

    Parameters
    ----------
    geom : Geometry
        The finger's geometry.
    targets : ndarray, shape (n, 3)
        The trajectory's points, mm.
    alpha, r, smooth : float
        The coupling ratio, the coupling's and the smoothness's weights (mm^2/rad^2).
    theta_prev : ndarray, shape (4,), or None
        The pose before the first point, rad (None: no term).

    Returns
    -------
    fun, jac, correct : callable
        Of the angles ``x (4 n,)`` rad: the residuals ``(3 n + 4 n_smooth + n,)``
        (mm: fingertip errors, then the weighted smoothness and coupling rows),
        their Jacobian (CSR), and the second-order correction of a point.
    """
    n = targets.shape[0]
    ws, wr = np.sqrt(smooth), np.sqrt(r)
    n_smooth = n - 1 + (theta_prev is not None)
    # Fixed sparsity: fingertip blocks, then smoothness rows, then coupling rows.
    rows_tip = np.repeat(np.arange(3 * n).reshape(n, 3), 4, axis=1).ravel()
    cols_tip = np.tile(np.arange(4 * n).reshape(n, 1, 4), (1, 3, 1)).ravel()
    first = 0 if theta_prev is not None else 1
    pts = np.arange(first, n)
    base = 3 * n + 4 * np.arange(pts.size)
    rows_s = np.concatenate([base[:, None] + np.arange(4), base[:, None] + np.arange(4)], axis=1)
    cols_s = np.concatenate([4 * pts[:, None] + np.arange(4),
                             4 * (pts[:, None] - 1) + np.arange(4)], axis=1)
    vals_s = np.concatenate([np.full((pts.size, 4), ws), np.full((pts.size, 4), -ws)], axis=1)
    keep = cols_s >= 0  # the first point's link to theta_prev has no column
    rows_s, cols_s, vals_s = rows_s[keep], cols_s[keep], vals_s[keep]
    row0 = 3 * n + 4 * n_smooth
    rows_c = np.repeat(row0 + np.arange(n), 2)
    cols_c = (4 * np.arange(n)[:, None] + np.array([2, 3])).ravel()
    vals_c = np.tile([wr, -alpha * wr], n)
    shape = (row0 + n, 4 * n)
    rows = np.concatenate([rows_tip, rows_s, rows_c])
    cols = np.concatenate([cols_tip, cols_s, cols_c])

    def fun(x):
        theta = x.reshape(n, 4)
        tip = chain.fingertip(geom, theta)
        diff = np.diff(theta, axis=0)
        if theta_prev is not None:
            diff = np.vstack([theta[:1] - theta_prev, diff])
        return np.concatenate([(tip - targets).ravel(), ws * diff.ravel(),
                               wr * (theta[:, 2] - alpha * theta[:, 3])])

    def jac(x):
        _, j = chain.fingertip_and_jacobian(geom, x.reshape(n, 4))
        vals = np.concatenate([j.ravel(), vals_s, vals_c])
        return sp.csr_matrix((vals, (rows, cols)), shape=shape)

    def correct(x):
        # Second-order correction: the minimum-norm Gauss-Newton step of each
        # point's fingertip error alone, which brings a step that left the
        # curved set of exact poses back to it.
        tip, j = chain.fingertip_and_jacobian(geom, x.reshape(n, 4))
        jt = np.swapaxes(j, -1, -2)
        jjt = j @ jt
        ok = np.linalg.det(jjt) > 1e-12
        y = np.zeros((n, 3, 1))
        y[ok] = np.linalg.solve(jjt[ok], (tip - targets)[ok][..., None])
        return x - (jt @ y)[..., 0].ravel()

    return fun, jac, correct


def _banded(A, fixed):
    """Upper banded form ``(_BAND + 1, N)`` of the symmetric sparse ``A``, held rows made unit."""
    A = A.tocoo()
    upper = (A.col >= A.row) & (A.col - A.row <= _BAND)
    i, j, v = A.row[upper], A.col[upper], A.data[upper]
    v = np.where(fixed[i] | fixed[j], 0.0, v)
    ab = np.zeros((_BAND + 1, A.shape[0]))
    np.add.at(ab, (_BAND + i - j, j), v)
    ab[_BAND, fixed] = 1.0
    return ab


def _bounded_lm(fun, jac, correct, x, lb, ub, max_iter):
    """Bounded Levenberg-Marquardt with banded normal equations.

    The loop, the damping and the stopping rules are
    :func:`condyle.kernels.lm_large.solve_large`'s (:data:`RULES`); this is the
    linear algebra: the active set (an angle at a bound whose descent points out
    of the box is held), the banded Cholesky solve of the damped normal equations,
    the step clipped into the box. Each trial step is also tried with
    :func:`path_problem`'s second-order correction, and the better of the two is kept:
    with a relaxed coupling the minimum lies along a curved valley of exact poses
    that plain steps can follow only slowly.

    Returns a :class:`~condyle.kernels.lm_large.LargeResult` (``x`` the angles).
    """
    def linearise(x, F):
        J = jac(x)
        grad = J.T @ F  # the cost's half-gradient
        fixed = ((x <= lb) & (grad > 0.0)) | ((x >= ub) & (grad < 0.0))
        A = (J.T @ J).tocsr()
        diag = A.diagonal()
        lin = (_banded(A, fixed), np.where(fixed, 0.0, -grad), fixed)
        return lin, scaled_gradient(grad[~fixed], diag[~fixed], F @ F)

    def trial(x, F, lin, lam):
        ab, rhs, fixed = lin
        ab = ab.copy()
        ab[_BAND, ~fixed] = damped_diagonal(ab[_BAND, ~fixed], lam, RULES.diag_floor)
        try:
            step = solveh_banded(ab, rhs)
        except LinAlgError:  # pragma: no cover - damping makes it positive definite
            return None
        x_new = np.clip(x + step, lb, ub)
        F_new = fun(x_new)
        cost_new = F_new @ F_new
        x_soc = np.clip(correct(x_new), lb, ub)
        F_soc = fun(x_soc)
        cost_soc = F_soc @ F_soc
        if cost_soc < cost_new:
            x_new, F_new, cost_new = x_soc, F_soc, cost_soc
        return x_new, cost_new, F_new, np.abs(x_new - x).max(), None

    F = fun(x)
    return solve_large((x, F @ F, F), linearise, trial, RULES._replace(max_iter=max_iter))


def solve_optimize(finger: Finger, targets: ArrayLike, *, r: float = DEFAULT_R,
                   smooth: float = DEFAULT_SMOOTH, theta0: ArrayLike | None = None,
                   theta_prev: ArrayLike | str | None = "start", alpha: float | None = None,
                   limits: ArrayLike | None = None, tol: float = OPTIMIZE_TOL,
                   max_iter: int = MAX_ITER) -> IKResult:
    """Inverse kinematics of a trajectory by constrained optimisation (paper eq. (15)).

    Parameters
    ----------
    finger : Finger
        The finger.
    targets : array_like, shape (n, 3) or (..., n, 3)
        Trajectory points in order, mm; leading axes are separate
        trajectories, solved one after another. A single point ``(3,)`` is a
        trajectory of one.
    r : float
        Weight of the soft coupling ``(theta3 - alpha * theta4)^2``, mm^2 per
        rad^2; 0 relaxes the coupling (four unknowns per point).
    smooth : float
        Weight of ``|theta_i - theta_{i-1}|^2``, the change from the previous
        point, mm^2 per rad^2 (the paper's weight is 1).
    theta0 : array_like, shape (..., n, 4), optional
        Start, rad (default: the Newton solution, clipped into the limits).
    theta_prev : array_like, shape (4,), "start" or None
        The pose before the first point, rad, whose change to the first
        point is penalised like the others. The default ``"start"`` uses the
        start's first pose, which anchors the trajectory: without it a
        relaxed coupling (``r = 0``) leaves a self-motion of the whole path
        that costs nothing. None drops the term.
    alpha, limits : optional
        Override the finger's coupling ratio and joint limits (the bounds).
    tol : float
        Residual tolerance of ``converged``, mm.
    max_iter : int
        Bound on the solver's iterations per trajectory (its trial steps,
        accepted or rejected).

    Returns
    -------
    IKResult
        ``iterations`` is the solver's iteration count (trial steps) for each
        point's trajectory, ``status`` its trajectory's solve's code where the point
        is not reached (``COST`` where it is); ``reachable`` is None (not checked); the
        message ends with how the solves stopped.

    Examples
    --------
    >>> import condyle
    >>> finger = condyle.Finger.paper()
    >>> res = solve_optimize(finger, condyle.trajectories.line(n=21), r=0.0)
    >>> res.success, bool(res.residual.max() < 1e-3)
    (True, True)
    >>> bool(np.abs(np.diff(res.theta, 2, axis=0)).max() < 1e-2)   # smooth joint paths
    True
    """
    # The kernels' record from the tree of the caller's finger (checked first): an override
    # of alpha or the limits leaves the geometry, and that finger's record is the one kept.
    finger, geom = resolve_finger(finger, alpha, limits), finger_records_of(finger)
    targets = check_targets(targets)
    r = as_positive(r, "r", allow_zero=True)
    smooth = as_positive(smooth, "smooth", allow_zero=True)
    tol = as_positive(tol, "tol")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int | np.integer) or max_iter < 1:
        raise CondyleError(f"Expected `max_iter` to be a positive integer, got {max_iter!r}.")
    if targets.size == 0:
        return IKResult.build(finger, np.zeros((*targets.shape[:-1], 4)), targets,
                              limits=finger.limits, method="optimize", tol=tol, iterations=0,
                              geometry=geom)
    paths = targets[None] if targets.ndim == 1 else targets
    batch = paths.shape[:-2]
    paths = paths.reshape(-1, *paths.shape[-2:])
    n = paths.shape[1]
    lim = finger.limits
    if theta0 is None:
        # Each point's root-finding solve (solve_newton's, on every core).
        flat = np.ascontiguousarray(paths.reshape(-1, 3))
        theta = engine.solve_roots(geom, finger.alpha, flat, finger.coupled_limits,
                                   start_tables(geom, finger.alpha), engine.DEFAULT_TOL,
                                   engine.use_numba("auto", flat.shape[0]), None,
                                   limits=lim)[0]
        start = finger.clip(theta.reshape((*paths.shape[:-1], 4)))
    else:
        start = as_angles(theta0, "theta0")
        if start.shape[:-1] != targets.shape[:-1]:
            raise CondyleError(f"Expected `theta0` to have shape {(*targets.shape[:-1], 4)}, "
                               f"got {start.shape}.")
        start = finger.clip(start.reshape(-1, n, 4))
    anchor = isinstance(theta_prev, str) and theta_prev == "start"
    if theta_prev is not None and not anchor:
        theta_prev = as_angles(theta_prev, "theta_prev")
        if theta_prev.shape != (4,):
            raise CondyleError(f"Expected `theta_prev` to have shape (4,), got {theta_prev.shape}.")
    lb = np.tile(lim[:, 0], n)
    ub = np.tile(lim[:, 1], n)
    out = np.empty_like(start)
    iters = np.zeros(paths.shape[0], dtype=np.int64)
    statuses = []
    for k in range(paths.shape[0]):  # separate trajectories, not a hot path
        prev = start[k, 0] if anchor else theta_prev
        fun, jac, correct = path_problem(geom, paths[k], finger.alpha, r, smooth, prev)
        sol = _bounded_lm(fun, jac, correct, start[k].ravel(), lb, ub, int(max_iter))
        out[k], iters[k] = sol.x.reshape(n, 4), sol.iterations
        statuses.append(sol.status)
    shape = targets.shape[:-1]
    theta = out.reshape(*shape, 4)
    iterations = np.broadcast_to(iters.reshape(*batch, 1), (*batch, n)).reshape(shape)
    # Each point's solve is its trajectory's: its code, and its bound.
    ended = np.broadcast_to(np.array(statuses, dtype=STATUS_DTYPE).reshape(*batch, 1),
                            (*batch, n)).reshape(shape)
    res = IKResult.build(finger, theta, targets, limits=lim, method="optimize", tol=tol,
                         iterations=iterations, ended=ended, geometry=geom)
    bound = statuses.count(Status.MAX_ITER)
    note = (f" Solver: {len(statuses) - bound} of {len(statuses)} trajectories converged"
            + (f", {bound} stopped at max_iter={max_iter}" if bound else "") + ".")
    return dataclasses.replace(res, message=res.message + note)
