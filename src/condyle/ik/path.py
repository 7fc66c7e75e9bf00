"""Newton IK of a path that stays on one branch of solutions.

A target can have several exact in-limit solutions (on an elliptic Ad/Ab
joint eq. (10) has up to three roots theta1 when the target lies inside the
ellipse's evolute, near the MCP), and :func:`~condyle.ik.newton.solve_newton`
solving each point on its own returns the first it finds: along a trajectory
through such a region the solution can jump from one branch to another and
back, although a solution near the previous one exists. :func:`solve_path`
keeps the branch:

1. Every point is solved on its own (one vectorised solve).
2. Points whose solution jumps from its predecessor's by more than
   ``max_jump`` (:data:`MAX_JUMP`, 20 degrees, the Euclidean norm over the
   four angles) are found. If there are none, that is the answer (the usual
   case costs one solve and a difference).
3. From the first jump on, every point gets all its candidate solutions in one
   vectorised pass: its own solution, the solutions from every root of eq.
   (10) with both signs of theta3 and from the middle of the limits, and the
   one from the predecessor's pose (a start from ``theta0`` = the
   predecessor's solution, as :func:`solve_newton` would take it).
4. The branch is then followed: at each point, given the predecessor's
   choice, keep the point's own solution if it lies within ``max_jump`` of
   it, else take the candidate that converges nearest it if that lies within
   ``max_jump``, else keep the own solution (the branch ended: a real jump).
   So steps up to ``max_jump`` count as continuous, also from one branch to
   another where two branches come that close (near a fold of eq. (10)): a
   smaller ``max_jump`` holds the branch more tightly, for some more work.
   The rule maps each candidate of the predecessor to one of the point's,
   and the choices along the whole path are the prefix compositions of these
   maps, computed by doubling in ceil(log2 n) vectorised steps: no loop over
   points, however long the run on a wrong branch.
5. Points that still jump are solved again from the chosen predecessor's
   pose (new candidates, a new follow), for at most ``max_passes`` passes,
   each vectorised over the points.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import CondyleError, as_angles, as_positive
from ..kernels import chain
from ..kernels import ik as kern
from ..tree.finger import finger_records_of
from . import engine
from ._result import IKResult
from .arguments import check_targets, resolve_finger
from .seeds import start_tables

if TYPE_CHECKING:
    from .._typing import ArrayLike
    from ..finger import Finger

__all__ = ["MAX_JUMP", "MAX_PASSES", "solve_path"]

#: Largest change of the four joint angles between neighbouring points of a path that
#: counts as continuous: rad (20 degrees), Euclidean norm over theta1..theta4.
MAX_JUMP = float(np.radians(20.0))
#: Default bound on the passes that solve points still jumping again from their
#: predecessor's pose (step 5 of the module's notes).
MAX_PASSES = 4


def _step_map(src, cand, valid, polished, max_jump):
    """The slot ``(r, s)`` each source pose moves on to: step 4 of the module's notes.

    ``src (r, s, 4)`` are poses at a point, ``cand (r, k, 4)`` the next
    point's candidates (slot 0 its own solution), ``valid`` and ``polished``
    ``(r, k)`` those that converge and those solved to ``RETRY_TOL``.
    """
    k = cand.shape[1]

    def dist(j):
        d = np.linalg.norm(src - cand[:, j][:, None, :], axis=-1)
        return np.where(valid[:, j][:, None] & ~np.isnan(d), d, np.inf)

    d_min = dist(0)
    for j in range(1, k):
        d_min = np.minimum(d_min, dist(j))
    # Of the candidates tied with the nearest (within SAME_SOLUTION: the same solution,
    # found twice), the point's own, else one solved to RETRY_TOL, else the nearest.
    best_j = np.zeros(d_min.shape, dtype=np.intp)
    best_tier = np.full(d_min.shape, 3)
    best_d = np.full(d_min.shape, np.inf)
    for j in range(k):
        d = dist(j)
        tier = np.where(j == 0, 0, np.where(polished[:, j], 1, 2))[:, None]
        better = (d <= d_min + engine.SAME_SOLUTION) & (
            (tier < best_tier) | ((tier == best_tier) & (d < best_d)))
        best_j = np.where(better, j, best_j)
        best_tier = np.where(better, tier, best_tier)
        best_d = np.where(better, d, best_d)
    d_own = np.linalg.norm(src - cand[:, 0][:, None, :], axis=-1)
    return np.where(d_own <= max_jump, 0, np.where(d_min <= max_jump, best_j, 0))


def _follow(prev, cand, err, tol, max_jump):
    """Choose one candidate per point so that the path follows a branch.

    Parameters
    ----------
    prev : ndarray, shape (4,)
        The pose before the first point, rad.
    cand : ndarray, shape (m, k, 4)
        Candidate poses per point, rad; slot 0 is the point's own solution,
        NaN rows are absent.
    err : ndarray, shape (m, k)
        Their fingertip errors, mm (inf where absent).
    tol : float
        The residual tolerance of a candidate that converges, mm.
    max_jump : float
        The continuity threshold, rad.

    Returns
    -------
    ndarray of int, shape (m,)
        The chosen slot per point: given the predecessor's choice, the point's
        own solution if it lies within ``max_jump``, else the nearest candidate
        that converges if that does, else the own solution (step 4 of the
        module's notes).
    """
    m = cand.shape[0]
    valid = err <= tol
    polished = err <= engine.RETRY_TOL
    first = int(_step_map(prev[None, None], cand[:1], valid[:1], polished[:1], max_jump)[0, 0])
    choice = np.full(m, first)
    if m == 1:
        return choice
    # F[i, c]: the slot at point i + 1 given slot c at point i.
    F = _step_map(cand[:-1], cand[1:], valid[1:], polished[1:], max_jump)
    # Prefix compositions by doubling: G[i] = F[i] o F[i - 1] o ... o F[0].
    G = F
    step = 1
    while step < m - 1:
        G = np.concatenate([G[:step], np.take_along_axis(G[step:], G[:-step], axis=1)])
        step *= 2
    choice[1:] = G[:, first]
    return choice


def _steps(theta, prev):
    """The change of the four angles at each point of a path ``(n, 4)`` from its predecessor."""
    return np.linalg.norm(np.diff(theta, axis=0, prepend=prev[None]), axis=1)


def _rebranch(finger, geom, sub, theta, box, tol, max_jump, max_passes, numba):
    """Steps 3-5 of the module's notes on a window of the path.

    ``geom`` is the finger's kernel record, ``sub (m, 3)`` the window's targets,
    ``theta (m + 1, 4)`` its predecessor's pose and the points' own solutions. Returns the
    chosen poses ``(m, 4)``, the extra iterations ``(m,)`` and how many points moved.
    """
    alpha = finger.alpha
    tables = start_tables(geom, alpha)
    sub = np.ascontiguousarray(sub)
    prev, own = theta[0], theta[1:]
    own_err = np.linalg.norm(chain.fingertip(geom, own, "auto", None) - sub, axis=-1)
    guess = engine.guess_start(theta[:-1], box)
    cand, err, iters, _ = engine.candidates(geom, alpha, sub, own[:, :3], own_err, guess, box,
                                            tables, numba)
    cand = np.concatenate([cand, cand[..., 2:3] / alpha], axis=-1)
    m = sub.shape[0]
    rows = np.arange(m)
    choice = _follow(prev, cand, err, tol, max_jump)
    for _ in range(max_passes):
        chosen = cand[rows, choice]
        still = np.nonzero(_steps(chosen, prev) > max_jump)[0]
        if still.size == 0:
            break
        # Solve those again from the chosen predecessor's pose.
        pred = np.where((still > 0)[:, None], chosen[still - 1], prev)
        th, e, it = kern.solve_lm(geom, alpha, sub[still], engine.guess_start(pred, box), box,
                                  numba)
        iters[still] += it
        if not np.any(e <= tol):
            break
        slot = np.full((m, 1, 4), np.nan)
        slot[still, 0] = np.concatenate([th, th[:, 2:3] / alpha], axis=1)
        slot_err = np.full((m, 1), np.inf)
        slot_err[still, 0] = e
        cand = np.concatenate([cand, slot], axis=1)
        err = np.concatenate([err, slot_err], axis=1)
        new = _follow(prev, cand, err, tol, max_jump)
        if np.array_equal(new, choice):
            break
        choice = new
    return cand[rows, choice], iters, int(np.count_nonzero(choice))


def solve_path(finger: Finger, targets: ArrayLike, theta0: ArrayLike | None = None, *,
               max_jump: float = MAX_JUMP, max_passes: int = MAX_PASSES,
               alpha: float | None = None, limits: ArrayLike | None = None,
               tol: float = engine.DEFAULT_TOL, respect_limits: bool = True,
               backend: str = "auto") -> IKResult:
    """Newton IK of a trajectory whose consecutive solutions stay on one branch.

    Parameters
    ----------
    finger : Finger
        The finger; its ``alpha`` and ``limits`` unless overridden.
    targets : array_like, shape (n, 3)
        The path's fingertip targets in order, mm (finite).
    theta0 : array_like, shape (4,), optional
        A known pose near the first point, rad (e.g. the last solution of
        the path's previous piece): the first point gets the converged
        solution nearest it, as with ``solve_newton(..., theta0=...)``, and
        the path follows on from there. Default: the first point's own
        solution.
    max_jump : float
        A change of the four angles (Euclidean norm, rad) between
        neighbouring points larger than this is a jump, and the point takes
        a converged solution within ``max_jump`` of its predecessor's if one
        exists (default :data:`MAX_JUMP`, 20 degrees).
    max_passes : int
        Bound on the passes that solve points still jumping again from
        their predecessor's pose (each pass vectorised over the points).
    alpha, limits, tol, respect_limits, backend
        As for :func:`~condyle.ik.newton.solve_newton`.

    Returns
    -------
    IKResult
        ``theta (n, 4)`` rad, ``tip (n, 3)`` mm, ``residual (n,)`` mm and the
        flags as :func:`solve_newton` gives them (``method`` is
        ``"newton"``); ``iterations`` includes the extra solves. The message
        ends with how many points moved onto their predecessor's branch and
        how many jumps remain.

    Raises
    ------
    CondyleError
        On targets that are not ``(n, 3)`` or not finite, a ``theta0`` that
        is not ``(4,)`` or not finite, a ``max_jump`` that is not positive,
        a ``max_passes`` that is not a non-negative integer, or any bad
        option of :func:`solve_newton`.

    Examples
    --------
    Two exact in-limit solutions for each point near the MCP of an elliptic
    finger: the point-wise solve lands on the other branch for some points,
    the path does not:

    >>> import numpy as np, condyle
    >>> finger = condyle.Finger.paper_elliptic().replace(alpha=1.5)
    >>> s = np.linspace(0.0, 1.0, 81)
    >>> truth = finger.couple(np.radians(-38.0 + 8 * s), np.radians(10.4 + 1.6 * s),
    ...                       np.radians(78.0 + 12 * s))
    >>> targets = finger.fk(truth)
    >>> def worst_step(theta):  # degrees
    ...     return round(float(np.degrees(np.linalg.norm(np.diff(theta, axis=0), axis=1).max())))
    >>> worst_step(condyle.ik.solve(finger, targets).theta)
    87
    >>> res = solve_path(finger, targets)
    >>> worst_step(res.theta), bool(np.abs(res.theta - truth).max() < 1e-9), res.success
    (0, True, True)
    """
    # The kernels' record from the tree of the caller's finger (checked first): an override
    # of alpha or the limits leaves the geometry, and that finger's record is the one kept.
    finger, geom = resolve_finger(finger, alpha, limits), finger_records_of(finger)
    targets = check_targets(targets)
    if targets.ndim != 2:
        raise CondyleError(
            f"Expected `targets` to have shape (n, 3) (one path), got {tuple(targets.shape)}."
        )
    if theta0 is not None:
        theta0 = as_angles(theta0, "theta0")
        if theta0.shape != (4,):
            raise CondyleError(
                f"Expected `theta0` to have shape (4,) (a pose near the first point), "
                f"got {tuple(theta0.shape)}."
            )
    max_jump = as_positive(max_jump, "max_jump")
    if (isinstance(max_passes, bool) or not isinstance(max_passes, int | np.integer)
            or max_passes < 0):
        raise CondyleError(
            f"Expected `max_passes` to be a non-negative integer, got {max_passes!r}."
        )
    tol = as_positive(tol, "tol")
    n = targets.shape[0]
    box = finger.coupled_limits if respect_limits else engine.EXTENDED_LIMITS.copy()
    tables = start_tables(geom, finger.alpha)
    options: dict[str, Any] = {"limits": finger.limits, "respect_limits": respect_limits}
    # 1. Every point on its own, as solve_newton (on every core).
    flat = np.ascontiguousarray(targets)
    theta, _, iters, reachable, _ = engine.solve_roots(
        geom, finger.alpha, flat, box, tables, tol, engine.use_numba(backend, n), None,
        **options)
    if n and theta0 is not None:
        first, _, first_iters, _, _ = engine.solve_roots(
            geom, finger.alpha, flat[:1], box, tables, tol, engine.use_numba(backend, 1), None,
            theta0=theta0[None], **options)
        theta[0] = first[0]
        iters[0] += first_iters[0]

    jumps = _steps(theta, theta[0]) > max_jump if n else np.zeros(0, dtype=bool)
    moved = 0
    if jumps.any():
        # The window: from the first jump to the end; its predecessor stays.
        f = int(np.argmax(jumps))
        theta[f:], it, moved = _rebranch(finger, geom, targets[f:], theta[f - 1:], box, tol,
                                         max_jump, max_passes, engine.use_numba(backend))
        iters[f:] += it
    out = IKResult.build(finger, theta, targets, limits=finger.limits, method="newton",
                         tol=tol, iterations=iters, reachable=reachable, geometry=geom)
    left = int(np.count_nonzero(_steps(theta, theta[0]) > max_jump)) if n else 0
    note = (f" Path: {moved} of {n} points moved onto their predecessor's branch, "
            f"{left} jumps > {np.degrees(max_jump):.3g} degrees left.")
    return dataclasses.replace(out, message=out.message + note)
