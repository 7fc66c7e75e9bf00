"""Newton IK: theta1 from the target alone, then the coupled flexion angles.

The paper's root-finding method (section II-C, eqs. (10)-(14), Algorithm 2),
made exact, bounded and batch-wise:

1. theta1 (MCP Ad/Ab) is the only movement out of the flexion plane, so it
   follows from the target alone: the target must lie on the Ad/Ab ellipse's
   normal line at the contact point (eq. (10)), a 1-D root bracketed on
   (-pi/2, pi/2) and found by safeguarded Newton. The signed distance along
   that normal is the target's coordinate Z in the flexion plane.
2. In that plane the flexion chain with the PIP-DIP coupling
   ``theta4 = theta3 / alpha`` has two unknowns for two coordinates (eq. (12)).
   A start from a table of the chain's reach (exact for a circular MCP;
   for an elliptic one, corrected by a 2-D table of exact solutions built
   once per finger and cached) is polished by box-constrained
   Levenberg-Marquardt with the analytic Jacobian (eqs. (13)-(14) with
   damping), theta1 included, so that a target out of reach ends at a local
   minimum of the fingertip error within the limits: the nearest reachable
   in-limit pose. From these starts one or two steps reach 1e-11 mm.
3. A target not solved from that start gets more starts: the other roots of
   eq. (10) (there are up to three when the target lies inside the Ad/Ab
   ellipse's evolute), both signs of theta3 and the middle of the limits. If
   none solves it, the same solve with the limits widened to
   :data:`EXTENDED_LIMITS` tells whether the target is reachable outside the
   limits (``IKResult.reachable``).
4. With ``theta0`` (a known pose: the previous frame's, a guess), every target
   gets all of these starts and one from ``theta0`` at once, and of the
   solutions that converge the one nearest ``theta0`` is returned: a target
   can have several exact in-limit solutions (several roots of eq. (10)).
   :func:`condyle.ik.path.solve_path` builds on it to keep a trajectory on one
   branch.

Steps 1-4 are :func:`condyle.ik.engine.solve_roots`, on a finger's geometry; the
other methods call it too (the point cloud's refinement, the path, the smoothing's
start), as siblings of this one. Every loop has a bound; a target is ``converged``
only if its fingertip residual is within ``tol`` *and* its angles within the
limits. The maths of
steps 1-2 is written once in :mod:`condyle.kernels.ik` and runs compiled
(numba, one loop over targets) or vectorised (numpy).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._validation import as_positive
from ..kernels import ik as kern
from ..tree.finger import finger_records_of
from . import engine
from ._result import IKResult
from .arguments import as_theta0, check_targets, resolve_finger
from .engine import DEFAULT_TOL, EXTENDED_LIMITS
from .seeds import start_tables

if TYPE_CHECKING:
    from .._typing import ArrayLike
    from ..finger import Finger

__all__ = ["DEFAULT_TOL", "EXTENDED_LIMITS", "solve_newton", "theta1_from_target"]


# ---------------------------------------------------------------------- public
def theta1_from_target(finger: Finger, targets: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """theta1 and the in-plane coordinate Z from targets alone (paper eq. (10)).

    Parameters
    ----------
    finger : Finger
        The finger (only its Ad/Ab semi-axes a1, c1 matter).
    targets : array_like, shape (..., 3)
        Fingertip targets, mm.

    Returns
    -------
    theta1 : ndarray, shape (...)
        The root of eq. (10) on (-pi/2, pi/2), rad (not clipped to the limits).
    Z : ndarray, shape (...)
        The target's signed distance along the Ad/Ab normal, i.e. its z
        coordinate in frame 1's flexion plane, mm (its y coordinate is the
        target's y).

    Examples
    --------
    >>> import condyle
    >>> finger = condyle.Finger.paper()
    >>> t1, Z = theta1_from_target(finger, finger.fk(np.radians([10, 20, 35, 5])))
    >>> round(float(np.degrees(t1)), 9)
    10.0
    """
    finger = resolve_finger(finger, None, None)
    targets = check_targets(targets)
    geom = finger_records_of(finger)
    t, Z = engine.theta1_roots(geom, targets, kern.ROOT_TOL)
    return np.asarray(t), np.asarray(Z)


def solve_newton(finger: Finger, targets: ArrayLike, *, theta0: ArrayLike | None = None,
                 alpha: float | None = None, limits: ArrayLike | None = None,
                 tol: float = DEFAULT_TOL, respect_limits: bool = True, backend: str = "auto",
                 workers: int | None = None) -> IKResult:
    """Inverse kinematics by root finding and Newton (paper eqs. (10)-(14)).

    Parameters
    ----------
    finger : Finger
        The finger; its ``alpha`` and ``limits`` unless overridden.
    targets : array_like, shape (..., 3)
        Fingertip targets in frame 0, mm. NaN or infinite entries are
        rejected.
    theta0 : array_like, shape (..., 4), optional
        Known poses, rad (theta1..theta4; e.g. the previous frame's
        solution, or a guess), broadcastable to the targets' batch shape
        ``(..., 4)``. A target can have several exact in-limit solutions
        (several roots of eq. (10)); with ``theta0`` every target is solved
        from all the starts (the first stage's, one from ``theta0``, every
        root of eq. (10) with both signs of theta3, the middle of the
        limits), and of the solutions that converge (residual within ``tol``
        and angles within the limits) the nearest ``theta0`` is returned
        (Euclidean norm over the four angles, rad). A target that no start
        solves gets the least residual, as without ``theta0``. This costs
        some ten bounded solves per target instead of one. Default None: the
        first solution found.
    alpha : float, optional
        PIP-DIP coupling ratio, ``theta3 = alpha * theta4`` (default the
        finger's).
    limits : array_like, shape (4, 2), optional
        Joint limits, rad (default the finger's).
    tol : float
        Residual tolerance of ``converged``, mm.
    respect_limits : bool
        With False the solve ignores the limits (angles within
        :data:`EXTENDED_LIMITS`): targets reachable only outside the limits
        come back solved, flagged ``within_limits=False`` and not
        ``converged``.
    backend : {"auto", "numba", "numpy"}
        Compiled per-target loops (numba, the default when installed) or
        vectorised numpy; both run the same maths.
    workers : int, optional
        Threads sharing the compiled solves of a large batch (chunks of
        65536 targets); default every core this process may use.

    Returns
    -------
    IKResult
        ``theta (..., 4)`` rad with ``theta4 = theta3 / alpha``, the tips,
        residuals, flags, ``reachable`` (an exact solution exists, the
        limits ignored) and ``status`` (``COST`` reached, ``MAX_ITER`` the solve
        at its iteration bound, ``FTOL`` at rest short of the target).

    Examples
    --------
    >>> import condyle
    >>> finger = condyle.Finger.paper_elliptic()
    >>> targets = finger.fk(finger.couple([0.1, -0.2], [0.3, 0.9], [0.6, 1.2]))
    >>> res = solve_newton(finger, targets)
    >>> res.converged, bool(res.residual.max() < 1e-9)
    (array([ True,  True]), True)
    >>> res = solve_newton(finger, [[0.0, 0.0, 150.0]])   # 57.5 mm too far
    >>> res.converged, res.reachable, np.round(res.residual, 6)
    (array([False]), array([False]), array([57.5]))
    >>> from condyle.kernels.status import Status
    >>> res.status, Status(res.status[0]).name
    (array([2], dtype=int8), 'FTOL')
    >>> res = solve_newton(condyle.Finger.paper(), [[0.0, 40.0, 60.0]])  # needs theta2 < 0
    >>> res.converged, res.reachable, np.round(res.residual, 3)
    (array([False]), array([ True]), array([5.219]))
    >>> res = solve_newton(condyle.Finger.paper(), [[0.0, 40.0, 60.0]], respect_limits=False)
    >>> res.residual < 1e-9, res.within_limits, round(float(np.degrees(res.theta[0, 1])), 3)
    (array([ True]), array([False]), -7.704)

    Two exact in-limit solutions; ``theta0`` picks the one nearest a known pose:

    >>> finger = condyle.Finger.paper_elliptic().replace(alpha=1.5)
    >>> pose = finger.couple(*np.radians([13.39, 11.45, 59.77]))
    >>> np.round(np.degrees(solve_newton(finger, finger.fk(pose)).theta[:2]), 2)
    array([-46.32,  11.46])
    >>> res = solve_newton(finger, finger.fk(pose), theta0=np.radians([10.0, 10.0, 50.0, 30.0]))
    >>> np.round(np.degrees(res.theta[:2]), 2), bool(res.converged), bool(res.residual < 1e-9)
    (array([13.39, 11.45]), True, True)
    """
    # The kernels' record from the tree of the caller's finger (checked first): an override
    # of alpha or the limits leaves the geometry, and that finger's record is the one kept.
    finger, geom = resolve_finger(finger, alpha, limits), finger_records_of(finger)
    targets = check_targets(targets, workers=workers)
    tol = as_positive(tol, "tol")
    numba = engine.use_numba(backend, int(np.prod(targets.shape[:-1])))
    batch = targets.shape[:-1]
    flat = np.ascontiguousarray(targets.reshape(-1, 3))
    box = finger.coupled_limits if respect_limits else EXTENDED_LIMITS.copy()
    if theta0 is not None:
        theta0 = as_theta0(theta0, batch).reshape(-1, 4)
    theta, _, iters, reachable, stopped = engine.solve_roots(
        geom, finger.alpha, flat, box, start_tables(geom, finger.alpha), tol, numba, workers,
        theta0=theta0, limits=finger.limits, respect_limits=respect_limits)
    return IKResult.build(finger, theta.reshape(*batch, 4), targets, limits=finger.limits,
                          method="newton", tol=tol, iterations=iters.reshape(batch),
                          reachable=reachable.reshape(batch), stopped=stopped.reshape(batch),
                          geometry=geom, workers=workers)
