"""Inverse kinematics of the hand: five tip targets per frame to a state.

Each finger is solved by the finger's own Newton IK (:func:`condyle.ik.newton.solve_newton`,
its target moved into the finger's frame 0), with its coupling and limits
and the same honesty (``converged``, ``within_limits``, the residual, and
the nearest in-limit pose when a target is out of reach); a hand whose coupling is
anatomical (:attr:`~condyle.hand.Hand.coupling`) then moves each finger's solution
onto it by a damped least squares from there. The thumb has five
movements for three coordinates: its tip is solved by a damped least squares
(:func:`condyle.kernels.hand_markers.solve_digit`) that also pulls gently toward
a reference pose (:data:`THUMB_REST_WEIGHT`) and keeps the limits by a
one-sided penalty, then is clipped into its limits: of the many exact
solutions it returns the one nearest the reference. :func:`solve_hand_path`
keeps a trajectory on one branch: the fingers by
:func:`condyle.ik.path.solve_path`, the thumb by taking each frame's
predecessor as its reference. The kernels' records (each digit's, its base's placement, the
limits, the couplings) are packed from the hand's tree
(:func:`condyle.hand.tree.hand_records_of`), once a solve.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .._validation import CondyleError, as_finite_array
from ..kernels.status import Status
from ..results import SolveResult
from ._result import STATUS_DTYPE, status_counts, target_status
from .newton import DEFAULT_TOL, solve_newton
from .path import MAX_JUMP, solve_path

if TYPE_CHECKING:
    from collections.abc import Sequence

    from .._typing import ArrayLike
    from ..hand.model import Hand

__all__ = ["THUMB_REST_WEIGHT", "HandIKResult", "LandmarkIKResult", "solve_hand",
           "solve_hand_landmarks", "solve_hand_path"]

#: The thumb's pull toward its reference pose, mm/rad (small: a tip error of 0.01 mm
#: outweighs a 0.1 rad change).
THUMB_REST_WEIGHT = 0.1
#: The thumb's one-sided limit penalty, mm/rad.
THUMB_LIMIT_WEIGHT = 1e3
#: Iteration bound of the thumb's solve.
THUMB_MAX_ITER = 100


@dataclass(frozen=True, eq=False)
class HandIKResult(SolveResult):
    """The result of :func:`solve_hand`: per digit (thumb, index, middle, ring, little).

    Attributes
    ----------
    q : ndarray, shape (..., 21)
        States, rad (within the limits).
    tips : ndarray, shape (..., 5, 3)
        The tips they reach, mm.
    targets : ndarray, shape (..., 5, 3)
    residual : ndarray, shape (..., 5)
        Distance from each tip to its target, mm (``rms`` their root mean square).
    converged : ndarray of bool, shape (..., 5)
        Residual within ``tol`` and the digit within its limits.
    within_limits : ndarray of bool, shape (..., 5)
    tol : float
    message : str
    hand : Hand
        The hand solved (``angles`` are its anatomical angles of ``q``).
    status : ndarray of int8, shape (..., 5)
        Per digit, how its solve ended, by :class:`~condyle.ik.IKResult`'s rule (``MAX_ITER``
        too for a digit with no landmark seen): ``converged`` is ``COST`` within the limits.
    """

    q: np.ndarray
    tips: np.ndarray
    targets: np.ndarray
    residual: np.ndarray
    converged: np.ndarray
    within_limits: np.ndarray
    tol: float
    message: str
    hand: object = field(default=None, kw_only=True)
    status: np.ndarray = field(kw_only=True)

    @property
    def angles(self):
        """The states as anatomical (bone-to-bone) angles ``(..., 21)``, rad."""
        return self.hand.to_anatomical(self.q)


def _targets(hand: Hand, targets: object) -> np.ndarray:
    from ..hand.model import Hand  # lazy: hand: 24 more modules, loaded only when this runs

    if not isinstance(hand, Hand):
        raise CondyleError(f"Expected `hand` to be a Hand, got {type(hand).__name__}.")
    return as_finite_array(targets, "targets", last=(5, 3))


def _right(hand, targets):
    """Targets as the right hand's: a left hand's mirrored (:mod:`condyle.hand.side`)."""
    # lazy: hand.side: 24 more modules, loaded only when this runs
    from ..hand.side import mirror_points

    return targets if hand.side == "right" else mirror_points(targets)


def _records(hand):
    """The hand's kernel records (:class:`~condyle.hand.tree.HandRecords`), from its tree."""
    # lazy: the hand's tree: the hand model and more, loaded only when this runs
    from ..hand.tree import hand_records_of

    return hand_records_of(hand)


def _local(hand, rec, targets, d):
    """Targets of digit ``d`` in its base frame (``rec`` the hand's records)."""
    return (_right(hand, targets)[..., d, :] - rec.origins[d]) @ rec.rotations[d]


def _thumb(rec, local, ref):
    """The thumb's states ``(n, 5)`` for tip targets ``local (n, 3)`` in its base frame:
    near ``ref`` first, then the tip alone from there (the nearest exact solution); codes."""
    q, _ = _thumb_solve(rec, local, ref, ref, THUMB_REST_WEIGHT)
    return _thumb_solve(rec, local, q, ref, 0.0)


def _thumb_solve(rec, local, start, ref, weight):
    # lazy: kernels.hand_markers: 2 more modules, loaded only when this runs
    from ..kernels.hand_markers import solve_digit

    lim = rec.limits[:5]
    n = len(local)
    q, status, _ = solve_digit(rec.records[0], True, [_THUMB_TIP_FRAME], np.zeros((1, 3)),
                               local.reshape(n, 1, 3), np.ones((n, 1), dtype=bool), ref,
                               np.array(start, dtype=float), limits=lim,
                               penalised=np.ones(5, dtype=bool),
                               weights=(0.0, weight, THUMB_LIMIT_WEIGHT),
                               rules=(THUMB_MAX_ITER, *_THUMB_RULES))
    return np.clip(q, lim[:, 0], lim[:, 1]), status


#: The thumb's tip frame (condyle.hand.THUMB_FRAME_NAMES), and its solve's rules after
#: the bound (condyle.kernels.lm's order).
_THUMB_TIP_FRAME = 9
_THUMB_RULES = (1e-10, 1e-14, 1e-3, 3.0, 4.0, 1e-9, 1e9, 1e-9, 1e-30)


def _result(hand, rec, q, targets, tol, finger_ok, finger_within, finger_status, thumb_ended):
    tips = hand.fk(q)
    residual = np.linalg.norm(tips - targets, axis=-1)
    lim = rec.limits[:5]
    thumb_within = np.all((q[..., :5] >= lim[:, 0]) & (q[..., :5] <= lim[:, 1]), axis=-1)
    within = np.concatenate([thumb_within[..., None], finger_within], axis=-1)
    converged = np.concatenate([(residual[..., 0] <= tol)[..., None], finger_ok], axis=-1)
    converged &= within
    status = np.concatenate([target_status(residual[..., 0] <= tol, ended=thumb_ended)[..., None],
                             finger_status], axis=-1)
    n_bad = int((~converged).sum())
    message = ("every digit converged" if n_bad == 0 else
               f"{n_bad} of {converged.size} digit targets not reached within {tol:g} mm "
               f"(nearest in-limit poses returned)") + f"; status {status_counts(status)}"
    return HandIKResult(q=q, tips=tips, targets=targets, residual=residual,
                        converged=converged, within_limits=within, tol=tol, message=message,
                        hand=hand, status=status)


def solve_hand(hand: Hand, targets: ArrayLike, *, landmarks: Sequence[str] | None = None,
               mask: ArrayLike | None = None, q0: ArrayLike | None = None,
               tol: float = DEFAULT_TOL) -> HandIKResult:
    """States that put the five tips (or any named landmarks) on their targets.

    With ``landmarks`` (names, e.g. the 21 of MediaPipe Hands), ``targets`` are
    theirs, ``(..., k, 3)``, ``mask`` the ones seen: :func:`solve_hand_landmarks`.

    Parameters
    ----------
    hand : Hand
    targets : array_like, shape (..., 5, 3)
        Tip targets (thumb, index, middle, ring, little) in the hand frame, mm.
    q0 : array_like, shape (21,) or (..., 21), optional
        Known states (e.g. the previous frame's): each finger takes the
        converged solution nearest its part, the thumb the one nearest its
        part. Default: the fingers' first solutions, the thumb's middle of
        its limits.
    tol : float
        Residual tolerance of ``converged``, mm.

    Returns
    -------
    HandIKResult

    Examples
    --------
    >>> from condyle.hand import Hand
    >>> hand = Hand.from_anthropometry(190.0, 85.0)
    >>> q = np.radians([10, 10, 0, 20, 20] + [0, 30, 40, 40 / 1.5] * 4)
    >>> res = solve_hand(hand, hand.fk(q))
    >>> bool(res.success), float(res.residual.max()) < 1e-6
    (True, True)
    """
    if landmarks is not None:
        return solve_hand_landmarks(hand, targets, landmarks, mask=mask, q0=q0, tol=tol)
    targets = _targets(hand, targets)
    rec = _records(hand)
    batch = targets.shape[:-2]
    q0 = None if q0 is None else np.broadcast_to(as_finite_array(q0, "q0", last=(21,)),
                                                 (*batch, 21))
    q = np.zeros((*batch, 21))
    ok, within = np.zeros((2, *batch, 4), dtype=bool)
    status = np.zeros((*batch, 4), dtype=STATUS_DTYPE)
    for k, finger in enumerate(hand.fingers):
        cols = slice(5 + 4 * k, 9 + 4 * k)
        res = solve_newton(finger, _local(hand, rec, targets, k + 1),
                           theta0=None if q0 is None else q0[..., cols])
        q[..., cols], ok[..., k], within[..., k] = res.theta, res.converged, res.within_limits
        status[..., k] = np.asarray(res.status)
    _recoupled(hand, rec, q, targets, tol, ok, within, status)
    lim = rec.limits[:5]
    ref = (np.broadcast_to(lim.mean(axis=1), (*batch, 5)) if q0 is None else q0[..., :5])
    flat, ended = _thumb(rec, _local(hand, rec, targets, 0).reshape(-1, 3), ref.reshape(-1, 5))
    q[..., :5] = flat.reshape(*batch, 5)
    return _result(hand, rec, q, targets, tol, ok, within, status, ended.reshape(batch))


#: The anatomical coupling's weight when a finger's tip solve is moved onto it, mm/rad
#: (stiff: with the tip's three coordinates it fixes the finger's four angles).
RECOUPLE_WEIGHT = 1e3
#: A finger's tip frame (condyle.FRAME_NAMES).
_FINGER_TIP_FRAME = 8


def _recoupled(hand, rec, q, targets, tol, ok, within, status):
    """Move each finger's solution onto the hand's anatomical coupling, in place (and flags).

    The finger's Newton IK couples contact angles (the paper's form, :class:`Finger`);
    a hand coupling bone angles takes that solution as the start of a damped least
    squares on the tip and the anatomical coupling, which keeps its branch.
    """
    if hand.coupling == "contact":
        return
    # lazy: kernels.hand_markers: 2 more modules, loaded only when this runs
    from ..kernels.hand_markers import solve_digit

    batch = q.shape[:-1]
    for k, finger in enumerate(hand.fingers):
        cols = slice(5 + 4 * k, 9 + 4 * k)
        local = _local(hand, rec, targets, k + 1).reshape(-1, 1, 3)
        start = q[..., cols].reshape(-1, 4)
        lim = rec.limits[cols]
        x, ended, _ = solve_digit(
            rec.records[k + 1], False, [_FINGER_TIP_FRAME], np.zeros((1, 3)), local,
            np.ones((len(local), 1), dtype=bool), start, start, coupling=rec.couplings[k],
            limits=lim, penalised=np.ones(4, dtype=bool),
            weights=(RECOUPLE_WEIGHT, 0.0, THUMB_LIMIT_WEIGHT),
            rules=(THUMB_MAX_ITER, *_THUMB_RULES))
        x = np.clip(x, lim[:, 0], lim[:, 1])
        tip = finger.fk(x)
        q[..., cols] = x.reshape(*batch, 4)
        ok[..., k] = (np.linalg.norm(tip - local[:, 0], axis=-1) <= tol).reshape(batch)
        within[..., k] = finger.within_limits(x).reshape(batch)
        status[..., k] = target_status(ok[..., k], ended=ended.reshape(batch))


def solve_hand_path(hand: Hand, targets: ArrayLike, q0: ArrayLike | None = None, *,
                    landmarks: Sequence[str] | None = None, mask: ArrayLike | None = None,
                    tol: float = DEFAULT_TOL, max_jump: float | None = None) -> HandIKResult:
    """:func:`solve_hand` of a trajectory ``(n, 5, 3)`` whose states stay on one branch.

    With ``landmarks``: :func:`solve_hand_landmarks` with ``path=True``.

    The fingers by :func:`condyle.ik.path.solve_path`; the thumb solved once
    for every frame, then again with each frame's predecessor as its
    reference (a bounded number of passes), so that neighbouring states stay
    close. ``max_jump`` (rad) is :func:`~condyle.ik.path.solve_path`'s (its default
    when None).
    """
    if landmarks is not None:
        return solve_hand_landmarks(hand, targets, landmarks, mask=mask, q0=q0, path=True,
                                    tol=tol)
    targets = _targets(hand, targets)
    rec = _records(hand)
    if targets.ndim != 3:
        raise CondyleError(f"Expected `targets` to have shape (n, 5, 3), got {targets.shape}.")
    n = targets.shape[0]
    q0 = None if q0 is None else as_finite_array(q0, "q0", last=(21,))
    q = np.zeros((n, 21))
    ok, within = np.zeros((2, n, 4), dtype=bool)
    status = np.zeros((n, 4), dtype=STATUS_DTYPE)
    for k, finger in enumerate(hand.fingers):
        cols = slice(5 + 4 * k, 9 + 4 * k)
        res = solve_path(finger, _local(hand, rec, targets, k + 1),
                         theta0=None if q0 is None else q0[cols],
                         max_jump=MAX_JUMP if max_jump is None else max_jump)
        q[:, cols], ok[:, k], within[:, k] = res.theta, res.converged, res.within_limits
        status[:, k] = np.asarray(res.status)
    _recoupled(hand, rec, q, targets, tol, ok, within, status)
    local = _local(hand, rec, targets, 0)
    first = rec.limits[:5].mean(axis=1) if q0 is None else q0[:5]
    qt, ended = _thumb(rec, local, np.tile(first, (n, 1)))
    for _ in range(PATH_PASSES):
        ref = np.vstack([first, qt[:-1]])
        qt, ended = _thumb(rec, local, ref)
    q[:, :5] = qt
    return _result(hand, rec, q, targets, tol, ok, within, status, ended)


#: Passes of the thumb's path solve, each from the previous pass's predecessors.
PATH_PASSES = 3


# ---------------------------------------------------------------------- any landmarks
#: The pull of the landmark IK toward its reference pose (mm/rad: small, it only picks
#: among poses that fit equally), the coupling's weight (mm/rad), the limits' (mm/rad).
LANDMARK_REST_WEIGHT = 1e-3
LANDMARK_COUPLING_WEIGHT = 1.0
LANDMARK_LIMIT_WEIGHT = 1e3
#: Iteration bound of each digit's landmark solve.
LANDMARK_MAX_ITER = 200


@dataclass(frozen=True, eq=False)
class LandmarkIKResult(HandIKResult):
    """The result of :func:`solve_hand_landmarks`: :class:`HandIKResult`'s fields
    (``tips`` the five tips reached), with ``targets`` and ``residual`` per landmark.

    Attributes
    ----------
    targets : ndarray, shape (..., k, 3)
        The landmarks' targets, mm.
    residual : ndarray, shape (..., k)
        Distance from each landmark to its target, mm (NaN where not seen).
    converged : ndarray of bool, shape (..., 5)
        Per digit: every seen landmark of it within ``tol`` and the digit within
        its limits (a digit with no seen landmark: False).
    landmarks : tuple of str
        The landmarks' names (:data:`~condyle.hand.HAND_LANDMARK_NAMES`).
    points : ndarray, shape (..., k, 3)
        The landmarks the states reach, mm.
    seen : ndarray of bool, shape (..., k)
        The targets used (False: missing).
    """

    landmarks: tuple
    points: np.ndarray
    seen: np.ndarray


def _landmark_spec(names):
    """Per landmark its digit (None for the wrist) and its frame index within the digit."""
    # lazy: hand.model: 24 more modules, loaded only when this runs
    from ..hand.points import HAND_LANDMARK_NAMES, landmark_frame

    if isinstance(names, str) or not len(names):
        raise CondyleError("Expected `landmarks` to be a non-empty sequence of landmark names.")
    for n in names:
        if n not in HAND_LANDMARK_NAMES:
            raise CondyleError(f"Unknown landmark {n!r}; expected one of "
                               f"{', '.join(HAND_LANDMARK_NAMES)}.")
    if len(set(names)) != len(names):
        raise CondyleError("Expected `landmarks` to name each landmark once.")
    return [landmark_frame(n) for n in names]


def _landmark_passes(hand, rec, spec, targets, seen, ref, start):
    """Every digit's angles for landmark targets ``(n, k, 3)``, from ``start (n, 21)``
    (``rec`` the hand's records), and the codes ``(n, 5)`` (no landmark seen: MAX_ITER)."""
    # lazy: kernels.hand_markers: 2 more modules, loaded only when this runs
    from ..kernels.hand_markers import solve_digit

    q = start.copy()
    codes = np.full((len(q), 5), Status.MAX_ITER, dtype=STATUS_DTYPE)
    for d in range(5):
        idx = [k for k, (digit, _) in enumerate(spec) if digit == d]
        if not idx:
            continue
        cols = slice(0, 5) if d == 0 else slice(1 + 4 * d, 5 + 4 * d)
        lim = rec.limits[cols]
        local = (_right(hand, targets[:, idx]) - rec.origins[d]) @ rec.rotations[d]
        x = start[:, cols]
        # Near the reference first, then the landmarks alone from there: of poses that
        # fit equally, the one nearest the reference, unbiased by the pull.
        for weight in (LANDMARK_REST_WEIGHT, 0.0):
            x, ended, _ = solve_digit(
                rec.records[d], d == 0, [spec[k][1] for k in idx], np.zeros((len(idx), 3)), local,
                seen[:, idx], ref[:, cols], x,
                coupling=None if d == 0 else rec.couplings[d - 1], limits=lim,
                penalised=np.ones(lim.shape[0], dtype=bool),
                weights=(LANDMARK_COUPLING_WEIGHT, weight, LANDMARK_LIMIT_WEIGHT),
                rules=(LANDMARK_MAX_ITER, *_THUMB_RULES))
        q[:, cols] = np.clip(x, lim[:, 0], lim[:, 1])
        codes[:, d] = np.where(seen[:, idx].any(axis=1), ended, Status.MAX_ITER)
    return q, codes


def solve_hand_landmarks(hand: Hand, targets: ArrayLike, landmarks: Sequence[str], *,
                         mask: ArrayLike | None = None, q0: ArrayLike | None = None,
                         path: bool = False, tol: float = DEFAULT_TOL) -> LandmarkIKResult:
    """States that put any named set of the hand's landmarks on their targets.

    Parameters
    ----------
    hand : Hand
    targets : array_like, shape (..., k, 3)
        Targets in the hand frame, mm, of the landmarks ``landmarks`` (e.g. the
        21 of MediaPipe Hands, :data:`~condyle.hand.HAND_LANDMARK_NAMES`, or any
        subset); NaN where missing.
    landmarks : sequence of str, length k
    mask : array_like of bool, shape (..., k), optional
        The targets to use (default: the finite ones).
    q0 : array_like, shape (21,) or (..., 21), optional
        The reference pose and start (default the middle of the limits).
    path : bool
        ``targets (n, k, 3)`` a trajectory: after a first solve of every frame,
        each frame is solved again from and near its predecessor
        (:data:`PATH_PASSES` passes), so that it stays on one branch.
    tol : float
        Residual tolerance of ``converged``, mm.

    Each digit is solved from its own landmarks by a damped least squares
    (:func:`condyle.kernels.hand_markers.solve_digit`), the limits a stiff
    one-sided penalty, then clipped: a target out of reach gets the nearest
    in-limit pose. Landmarks fixed in the palm (the wrist, the MCPs, the thumb's
    CMC) take no angle; their residuals are reported.

    Returns
    -------
    LandmarkIKResult

    Examples
    --------
    >>> from condyle.hand import Hand, HAND_LANDMARK_NAMES
    >>> hand = Hand.from_anthropometry(190.0, 85.0)
    >>> q = np.radians([10, 10, 0, 20, 20] + [5, 30, 40, 40 / 1.5] * 4)
    >>> names = [n for n in HAND_LANDMARK_NAMES if n.endswith(("_dip", "_tip", "_ip"))]
    >>> res = solve_hand_landmarks(hand, hand.points(q, names), names)
    >>> bool(res.success), float(np.nanmax(res.residual)) < 1e-3
    (True, True)
    """
    from ..hand.model import Hand  # lazy: hand: 24 more modules, loaded only when this runs

    if not isinstance(hand, Hand):
        raise CondyleError(f"Expected `hand` to be a Hand, got {type(hand).__name__}.")
    landmarks = tuple(landmarks) if not isinstance(landmarks, str) else landmarks
    spec = _landmark_spec(landmarks)
    k = len(spec)
    targets = np.asarray(targets, dtype=float)
    if targets.ndim < 2 or targets.shape[-2:] != (k, 3):
        raise CondyleError(f"Expected `targets` to have shape (..., {k}, 3), got "
                           f"{targets.shape}.")
    if path and targets.ndim != 3:
        raise CondyleError(f"Expected `targets` to have shape (n, {k}, 3) with `path`, got "
                           f"{targets.shape}.")
    batch = targets.shape[:-2]
    finite = np.all(np.isfinite(targets), axis=-1)
    if mask is None:
        seen = finite
    else:
        seen = np.asarray(mask)
        if seen.dtype != bool or seen.shape != (*batch, k):
            raise CondyleError(f"Expected `mask` to be booleans of shape {(*batch, k)}, got "
                               f"{seen.dtype} {seen.shape}.")
        if np.any(seen & ~finite):
            raise CondyleError("Expected every target `mask` selects to be finite.")
    flat, seen_f = targets.reshape(-1, k, 3), seen.reshape(-1, k)
    n = flat.shape[0]
    rec = _records(hand)
    ref = (np.broadcast_to(rec.limits.mean(axis=1), (n, 21)) if q0 is None else
           np.broadcast_to(as_finite_array(q0, "q0", last=(21,)), (*batch, 21)).reshape(n, 21))
    ref = np.array(ref, dtype=float)
    q, ended = _landmark_passes(hand, rec, spec, flat, seen_f, ref, ref)
    if path:
        for _ in range(PATH_PASSES):
            prev = np.vstack([ref[:1], q[:-1]])
            q, ended = _landmark_passes(hand, rec, spec, flat, seen_f, prev, prev)
    q = q.reshape(*batch, 21)
    points = hand.points(q, list(landmarks))
    residual = np.where(seen, np.linalg.norm(points - np.nan_to_num(targets), axis=-1), np.nan)
    digit = np.array([5 if d is None else d for d, _ in spec])
    lim = rec.limits
    inside = (q >= lim[:, 0]) & (q <= lim[:, 1])
    within = np.stack([inside[..., :5].all(axis=-1)] + [
        inside[..., 1 + 4 * d:5 + 4 * d].all(axis=-1) for d in range(1, 5)], axis=-1)
    reached = np.stack([np.all(np.where(seen[..., digit == d], residual[..., digit == d] <= tol,
                                        True), axis=-1) & np.any(seen[..., digit == d], axis=-1)
                        for d in range(5)], axis=-1)
    ok = reached & within
    status = target_status(reached, ended=ended.reshape(*batch, 5))
    n_bad = int((~ok).sum())
    message = ("every digit converged" if n_bad == 0 else
               f"{n_bad} of {ok.size} digits not within {tol:g} mm of their landmarks or "
               f"without one seen (nearest in-limit poses returned)"
               ) + f"; status {status_counts(status)}"
    return LandmarkIKResult(q=q, tips=hand.fk(q), landmarks=tuple(landmarks), points=points,
                            targets=targets, seen=seen, residual=residual, converged=ok,
                            within_limits=within, tol=tol, message=message, hand=hand,
                            status=status)
