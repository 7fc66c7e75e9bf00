"""A whole hand fitted to skin markers: the hand frame, the sizes, the offsets, every state.

The model of a recording (:func:`fit_hand`):

* the back-of-hand markers are rigid: their mean shape, fitted to each frame
  (Kabsch, :func:`condyle.fit.fit_rigid`), gives a marker frame per frame;
  the hand frame sits in it by one fitted rigid transform;
* the hand is an anthropometric :class:`~condyle.hand.Hand` times a scale,
  each digit's lengths (bones and joint semi-axes) times its own correction;
* each skin marker is a point fixed in one segment's frame (the nail marker
  in the distal phalanx, the other in the phalanx before), at a fitted
  offset (markers sit mm off the bone);
* every frame has its own state ``(21,)`` rad; each finger's PIP-DIP
  coupling is a soft residual (weight :data:`COUPLING_WEIGHT`).

The shared parameters and the states of a subset of the frames not held out
(:data:`MAX_SHARED_FRAMES`) are one nonlinear least-squares problem, solved by
Levenberg-Marquardt with each frame's block eliminated (the Schur complement,
as in bundle adjustment): first joint steps, then variable projection (every
frame's states solved afresh for each step of the shared parameters). Then
every frame's state with the shared parameters fixed: each digit of each
frame a small problem of its own, compiled
(:func:`condyle.kernels.hand_markers.solve_digit` on
:func:`condyle.kernels.lm.make_solver`). Every derivative is in closed form.
The per-digit length corrections are pulled toward 1 (:data:`LENGTH_PRIOR`):
without that pull the palm's scale, the hand frame's position and the digits'
lengths trade off along a nearly flat direction (the markers sit on the digits
only), which the solve crawled along without end. A marker not seen in a
frame drops its three residuals only; a frame without every back-of-hand
marker has no hand frame, and no state (NaN). The held-out frames (whole
blocks, :func:`condyle.fit.holdout.holdout_frames`) never touch the shared
parameters: their rms is the fair score.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import CondyleError
from ..hand.model import Hand
from ..hand.points import DIGIT_NAMES
from ..hand.side import mirror_frames, mirror_points
from ..hand.tree import hand_records_of
from ..io.selection import frame_slice
from ..kernels import backend
from ..kernels.hand_markers import compile_ahead
from .hand_anatomy import hold_limits, model_side
from .hand_data import (
    BACK_MARKERS,
    DIGIT_MARKERS,
    START_SIZE,
    checked_markers,
    in_marker_frames,
    marker_data,
    marker_frames,
    segment_length,
    start_parameters,
)
from .hand_model import (
    MarkerModel,
    predict_markers,
    rotation,
)
from .hand_result import HandFit
from .hand_solve import (
    COUPLING_WEIGHT,
    LENGTH_PRIOR,
    LIMIT_WEIGHT,
    MAX_SHARED_FRAMES,
    OFFSET_PRIOR,
    SHARED_FTOL,
    SKIN_DEPTH_RANGE,
    SKIN_LATERAL,
    STATE_PRIOR,
    STATIC_POSE_WEIGHT,
    digit_costs,
    prior_information,
    solve_shared,
    solve_states,
    start_states,
    state_information,
)
from .hand_uncertainty import estimate_uncertainty
from .holdout import HOLDOUT, holdout_frames

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from .._typing import ArrayLike
    from ..io import Recording

__all__ = ["BACK_MARKERS", "COUPLING_WEIGHT", "DIGIT_MARKERS", "LENGTH_PRIOR", "LIMIT_WEIGHT",
           "OFFSET_PRIOR", "SKIN_DEPTH_RANGE", "SKIN_LATERAL", "START_LENGTHS", "STATE_PRIOR",
           "HandFit", "fit_hand", "hand_length", "marker_frames", "solve_states"]

_N_DOF = 21
#: The hand lengths the shared solve starts from (mm): small to large adult hands.
START_LENGTHS = (170.0, 190.0, 210.0)
#: The poses each frame's digits are first solved from (anatomical degrees: thumb CMC
#: flexion, abduction, MCP abduction, flexion, IP; each finger's MCP abduction, MCP, PIP,
#: DIP flexion), besides the relaxed start: straight, half and well flexed. With the
#: anatomical coupling, one more start of the shared solve (the hand of
#: :data:`POSE_START_LENGTH`) begins each digit of each frame from the one whose solution
#: costs least (:func:`~condyle.fit.hand_solve.start_states`).
START_POSES_DEG = ((0.0,) * 21,
                   (10.0, 10.0, 0.0, 30.0, 30.0) + (0.0, 30.0, 45.0, 30.0) * 4,
                   (20.0, 25.0, 0.0, 60.0, 60.0) + (0.0, 60.0, 80.0, 55.0) * 4)
#: The hand length (mm) of the start whose frames begin at their digits' least-cost poses.
#: The other starts begin every frame relaxed: on the hand recording that start reaches
#: the lowest cost, and on a synthetic truth with the anatomical coupling (every
#: relaxed start at a far minimum) this one does.
POSE_START_LENGTH = 190.0
#: The static trial's pose, anatomical degrees: the hand flat on a table, the fingers
#: straight and together, the thumb relaxed beside the index (its CMC angles about the
#: model's rest).
STATIC_POSE_DEG = (10.0, 10.0, 0.0, 10.0, 10.0) + (0.0,) * 16
#: Fewest static frames with a hand frame that calibrate a hand.
MIN_STATIC_FRAMES = 5
#: Moving frames the starts are compared on (evenly spaced over the shared problem's), where
#: it has at least twice as many: the least-cost start then goes on with every frame.
START_FRAMES = 200


def start_subset(m, total):
    """The shared problem's frames the starts are compared on, indices ``(k,)`` of its
    ``total`` frames: :data:`START_FRAMES` of its ``m`` moving ones, evenly spaced (every
    one where it has fewer than twice as many), and any static frames after them."""
    if m < 2 * START_FRAMES:
        return np.arange(total)
    return np.r_[np.linspace(0, m - 1, START_FRAMES).astype(int), np.arange(m, total)]


def _rms(res):
    d2 = np.sum(res**2, axis=-1)
    d2 = d2[np.isfinite(d2)]
    return float(np.sqrt(d2.mean())) if d2.size else float("nan")


def _static_frames(static, recording, back, names, back_all, skin_all, left, hand, pose):
    """The static trial's markers in their marker frames, which were seen, and its pose."""
    if hasattr(static, "markers"):
        sb, ss = marker_data(static, back, names)
    elif isinstance(static, slice) or np.ndim(static) == 1:
        sb, ss = back_all[static], skin_all[static]
    else:
        raise CondyleError("Expected `static` to be a Recording, a slice or an array of "
                           f"frame indices, got {type(static).__name__}.")
    if left:
        sb, ss = mirror_points(sb), mirror_points(ss)
    _, framed, local = in_marker_frames(sb, ss)
    valid = np.all(np.isfinite(local), axis=-1) & framed[:, None]
    keep = np.flatnonzero(framed & valid.any(axis=1))
    if len(keep) < MIN_STATIC_FRAMES:
        raise CondyleError(f"Expected at least {MIN_STATIC_FRAMES} static frames with a hand "
                           f"frame, got {len(keep)}.")
    keep = keep[np.linspace(0, len(keep) - 1, min(MAX_SHARED_FRAMES, len(keep))).astype(int)]
    angles = np.radians(STATIC_POSE_DEG) if pose is None else pose
    q = hand.from_anatomical(angles)
    return local[keep], valid[keep], np.tile(q, (len(keep), 1))


def each_start(solve, starts):
    """``[solve(start) for start in starts]``, the starts on threads of their own.

    The starts are independent (each its own model and arrays, the same arithmetic
    whatever thread runs it), so the results are those of the loop; numpy's products
    and the compiled solves release the GIL, and a machine's cores share the starts
    (one core: one after another).
    """
    starts = list(starts)
    out = [None] * len(starts)

    def run(first, stop):
        for k in range(first, stop):
            out[k] = solve(starts[k])

    workers = len(starts) if backend.default_workers() > 1 else 1
    backend.run_chunks(run, len(starts), workers, chunk=1)
    return out


def start_poses(hand):
    """The states each frame's digits are first solved from, ``(4, 21)`` rad: the relaxed
    one and :data:`START_POSES_DEG` in ``hand``'s angles."""
    return np.concatenate([_REST[None], hand.from_anatomical(np.radians(START_POSES_DEG))])


def hand_length(hand):
    """The straight hand's wrist-to-middle-fingertip distance, mm (the size the starts set)."""
    return float(np.linalg.norm(hand.fk(np.zeros(_N_DOF))[2]))


def fit_hand(recording: Recording, markers: Mapping[str, Any] | None = None, *,
             back: Sequence[str] = BACK_MARKERS, hand: Hand | None = None,
             elliptic: bool = True, holdout: float = HOLDOUT,
             frames: str | slice | Sequence[int] | np.ndarray | None = None,
             side: str | None = None,
             starts: Sequence[float] = START_LENGTHS, errors: bool = True,
             static: Recording | slice | Sequence[int] | np.ndarray | None = None,
             static_pose: ArrayLike | None = None) -> HandFit:
    """Fit a hand to a marker recording: hand frame, sizes, marker offsets, every state.

    Parameters
    ----------
    recording : condyle.io.Recording
        Markers in mm (NaN where unseen), e.g. ``condyle.io.read_recording(path)``.
    markers : dict, optional
        Skin marker name -> the hand frame it is fixed in
        (:data:`~condyle.hand.HAND_FRAME_NAMES`); default :data:`DIGIT_MARKERS`.
    back : sequence of str
        At least three back-of-hand markers (rigid on the palm).
    hand : Hand, optional
        The starting hand; default ``Hand.from_anthropometry(190, 85)``.
    elliptic : bool
        With the default hand: elliptic joints, or every joint a circle.
    holdout : float
        Fraction of the frames held out (whole blocks).
    frames : str, slice or array of int, optional
        Only these frames of the recording: ``"A:B"`` (1-based, inclusive, as
        ``--frames``: :func:`condyle.io.selection.parse_frames`) or a 0-based index.
    side : {"right", "left"}, optional
        The hand's side; default ``hand``'s, or (with the default hand) the side
        the recording's markers show (:func:`~condyle.fit.hand_anatomy.detect_side`).
        A recording whose markers show the other side is refused.
    starts : sequence of float
        The hand lengths (:func:`hand_length`, mm) the shared solve starts from, the
        starting hand scaled to each, every frame relaxed; with the anatomical
        coupling one more start, at :data:`POSE_START_LENGTH`, begins each frame's
        digits at their least-cost poses (:data:`START_POSES_DEG`). The starts are
        compared on :data:`START_FRAMES` of the shared problem's frames, evenly spaced
        (on every frame where it has fewer than twice as many), the shared priors
        weighted to the subset's share of the frames; the least-cost solve is kept (its
        cost is ``HandFit.nfev["start_costs"]``'s), every frame is solved from its
        nearest compared frame's state, the digits afresh from those poses, each kept
        where it costs less (:func:`~condyle.fit.hand_solve.start_states`), and it goes
        on from them with every frame, by projected steps alone. (On the hand
        recording's first 1000 frames the fit's CPU time fell from 25 to 14 s, the
        elliptic and the circular hand each ending nearer the best start's solve run to
        a relative decrease of 1e-10 than with the starts compared on every frame.
        Unscaled, the priors weigh four times as much on a quarter of the frames: the
        subset's minimum was another, 50 mm^2 above.)
    errors : bool
        Estimate the standard errors (:mod:`condyle.fit.hand_uncertainty`).
    static : Recording, or slice or array of int, optional
        A static calibration: a trial in a known pose (``static_pose``: the hand
        flat on a table, :data:`STATIC_POSE_DEG`), another recording of the same
        markers or frames of this one (indices before ``frames``). Its frames join
        the shared problem that calibrates the hand frame, the lengths and the
        marker offsets, each pulled to the pose
        (:data:`~condyle.fit.hand_solve.STATIC_POSE_WEIGHT`); every frame is then
        solved with them fixed, as after OpenSim's scaling. (A flat hand alone cannot
        tell a segment's length from its marker's place along it: the moving frames
        beside it can.)
    static_pose : array_like, shape (21,), optional
        The static trial's anatomical angles, rad.

    Returns
    -------
    HandFit

    Raises
    ------
    CondyleError
        On a missing marker, fewer than three back markers, too few frames, a
        recording of the other side.

    Every state is held within the hand's anatomical limits; ``HandFit.limits``
    reports how far the solve pressed beyond them, per frame and movement.
    """
    t_start = time.perf_counter()
    marker_map = checked_markers(markers)
    back = tuple(back)
    if len(back) < 3:
        raise CondyleError(f"Expected at least 3 back-of-hand markers, got {len(back)}.")
    if hand is not None and not isinstance(hand, Hand):
        raise CondyleError(f"Expected `hand` to be a Hand, got {type(hand).__name__}.")
    names = tuple(marker_map)
    back_all, skin_all = marker_data(recording, back, names)
    if isinstance(frames, str):
        frames = frame_slice(frames, back_all.shape[0])
    back_xyz, skin = ((back_all, skin_all) if frames is None else
                      (back_all[frames], skin_all[frames]))
    T, framed, local = in_marker_frames(back_xyz, skin)
    side, found = model_side(hand, side, local, tuple(marker_map.values()))
    if hand is None:
        hand = Hand.from_anthropometry(*START_SIZE, elliptic=elliptic)
    left = side == "left"
    if left:  # a left hand is fitted as the right hand of the mirrored recording
        hand = hand.replace(side="right")
        T, framed, local = in_marker_frames(mirror_points(back_xyz), mirror_points(skin))
    n = skin.shape[0]
    valid = np.all(np.isfinite(local), axis=-1) & framed[:, None]
    held = holdout_frames(n, holdout) & framed
    usable = framed & ~held & valid.any(axis=1)
    if usable.sum() < 10:
        raise CondyleError(f"Expected at least 10 frames with a hand frame to fit, got "
                           f"{int(usable.sum())}.")
    shared_idx = np.flatnonzero(usable)
    shared_idx = shared_idx[np.linspace(0, len(shared_idx) - 1,
                                        min(MAX_SHARED_FRAMES, len(shared_idx))).astype(int)]
    q_start = np.tile(_REST, (len(shared_idx), 1))
    obs, seen = local[shared_idx], valid[shared_idx]
    weight = STATE_PRIOR
    if static is not None:  # the static frames beside the others, pulled to their pose
        s_obs, s_seen, s_q = _static_frames(static, recording, back, names, back_all,
                                            skin_all, left, hand, static_pose)
        obs, seen = np.concatenate([obs, s_obs]), np.concatenate([seen, s_seen])
        q_start = np.concatenate([q_start, s_q])
        weight = np.r_[np.full(len(shared_idx), STATE_PRIOR), np.full(len(s_q),
                                                                      STATIC_POSE_WEIGHT)]
    # The input checked: a first fit compiles the marker kernels in a process of their own,
    # the solves' beside the shared solve's first (joint) steps, which need the points only.
    compile_ahead(hand.fingers[0].geometry, hand.thumb.record)  # only their types matter
    # A multi-start over fixed hand sizes (not over the starting hand's): the shared
    # solve has several minima (the hand frame, the scale and the flexions trade off),
    # and the least-cost one of the same starts is the same whatever hand started it.
    # The starts are compared on an evenly spaced subset of the frames
    # (:data:`START_FRAMES`); the best goes on with every frame.
    m = len(shared_idx)
    pick = start_subset(m, len(obs))

    def solve_from(start):
        length, posed = start
        factor = length / hand_length(hand)
        base = hand.scaled(factor)
        model = MarkerModel(base, tuple(marker_map.values()), hand_records_of)
        model.segment_lengths = np.array([segment_length(base, *f.split(":"))
                                          for f in model.frames])
        model.size_offset = float(np.log(factor))
        g0 = start_parameters(base, model.frames, local[framed], None)
        q0 = q_start[pick]
        moving = pick < m
        if posed:  # the moving frames (any static ones after them keep their pose)
            q0[moving] = start_states(model, g0, start_poses(base), obs[pick[moving]],
                                      seen[pick[moving]])
        g, q_sub, sol1 = solve_shared(model, g0, q0, obs[pick], seen[pick],
                                      state_weight=np.take(weight, pick) if np.ndim(weight)
                                      else weight,
                                      prior_weight=np.sqrt(len(pick) / len(obs)))
        return model, g, q_sub, sol1, g0, factor, q0

    # The posed start where it is needed: with the anatomical coupling every relaxed start
    # of a synthetic truth ended at a far minimum; with the contact coupling they reached
    # the near one on every truth tried and on the hand recording, and the posed start
    # would cost half as much again (12.2-12.9 against 18.2-19.2 s for 1000 frames).
    posed = [(POSE_START_LENGTH, True)] if hand.coupling == "anatomical" else []
    tried = each_start(solve_from, [(float(L), False) for L in starts] + posed)
    costs = [t[3][2] for t in tried]
    # the first of the least cost
    best = min(range(len(tried)), key=lambda k: tried[k][3][2])
    model, g, q_shared, sol1, g0, factor, q0 = tried[best]
    subset = len(pick) < len(obs)
    if subset:  # every frame from its nearest compared frame's state, at the best's g
        q0 = q_start.copy()
        if best >= len(starts):  # the posed start: every moving frame's least-cost poses
            q0[:m] = start_states(model, g0, start_poses(model.hand(g0)), obs[:m], seen[:m])
        near = np.abs(np.arange(len(obs))[:, None] - pick[None]).argmin(axis=1)
        q_shared, _ = solve_states(model, g, q_shared[near], obs, seen, q_prior=q0,
                                   state_weight=weight)
    # The best start's moving frames solved afresh from the starting poses with its shared
    # parameters, each digit of each frame kept where it costs less: a digit the solve
    # left on a far branch (on the hand recording, the circular hand's thumb in 6 of 1000
    # frames, which held the hand frame and the thumb's offsets in a minimum 89 mm^2 above
    # the near one, the thumb's angles 4 degrees rms off).
    before = digit_costs(model, g, q_shared[:m], obs[:m], seen[:m])
    q_shared[:m], after = start_states(model, g, start_poses(model.hand(g)), obs[:m],
                                       seen[:m], q=q_shared[:m], q_costs=before,
                                       return_costs=True)
    gain = float(before.sum() - after.sum())
    if subset or not sol1[0] or gain > SHARED_FTOL * sol1[2]:
        # the best start goes on (with every frame), to its criterion or a second bound
        g, q_shared, more = solve_shared(model, g0, q0, obs, seen, g_start=g,
                                         q_start=q_shared, state_weight=weight,
                                         **({"joint_iter": 0} if subset else {}))
        sol1 = (more[0], sol1[1] + more[1], more[2])
    t_shared = time.perf_counter() - t_start
    # Every frame with a hand frame, started from the nearest frame of the shared solve.
    idx = np.flatnonzero(framed)
    nearest = np.searchsorted(shared_idx, idx).clip(0, len(shared_idx) - 1)
    q_all, sol2 = solve_states(model, g, q_shared[nearest], local[idx], valid[idx])
    fitted = model.hand(g)
    q_all, limits = hold_limits(fitted, q_all)
    q = np.full((n, _N_DOF), np.nan)
    q[idx] = q_all
    pred = np.full(local.shape, np.nan)
    pred[idx] = predict_markers(model, g, q_all, jacobians=False)[0]
    A = rotation(g[0:3])
    # Residuals and the recorded markers in the hand frame (A^T x is x @ A).
    res = np.where(valid[..., None], pred - local, np.nan) @ A
    recorded = (local - g[3:6]) @ A
    hand_in_marker = np.eye(4)
    hand_in_marker[:3, :3], hand_in_marker[:3, 3] = A, g[3:6]
    w, b, s, k, off = model.unpack(g)
    del w, b
    s *= factor  # the scale of the hand the caller started from
    ok = bool(sol1[0] and sol2[0] == 0)
    fit_rms, hold_rms = _rms(res[framed & ~held]), _rms(res[held])
    seconds = time.perf_counter() - t_start
    status = ("converged" if ok else
              f"not converged (shared solve {'done' if sol1[0] else 'at its iteration bound'}, "
              f"{sol2[0]} per-frame digit problems at theirs)")
    cal = f"{len(shared_idx)} in the shared problem" + (
        f" with {len(obs) - len(shared_idx)} static frames" if static is not None else "")
    message = (f"{status}; {limits.summary()}; shared solve {sol1[1]} iterations; "
               f"{int((framed & ~held).sum())} frames fitted ({cal}), {int(held.sum())} held "
               f"out, {int((~framed).sum())} without a hand frame, "
               f"{int((~valid & framed[:, None]).sum())} unseen markers; rms "
               f"{fit_rms:.3f} mm, held-out {hold_rms:.3f} mm")
    if found is None:
        message += "; the markers do not show the hand's side (none checked)"
    uncertainty = None
    if errors:
        uncertainty = estimate_uncertainty(
            model, g, q_all, local[idx], valid[idx], np.where(valid[idx, :, None], (
                pred[idx] - local[idx]), np.nan), prior_information(model, g, g0),
            state_information(model.records(g)), fitted.anatomy, names,
            shared=np.searchsorted(idx, shared_idx))
        if uncertainty.warnings:
            message += f"; {len(uncertainty.warnings)} quantities poorly determined"
        # A size the frames cannot tell is the prior's, not a measurement: not a success.
        unknown = [d for d, se in zip(DIGIT_NAMES, uncertainty.lengths_data, strict=True)
                   if not np.isfinite(se)]
        if unknown:
            ok = False
            message = (f"the hand's size is not determined by these frames (the "
                       f"{', '.join(unknown)} lengths are the prior's alone: fit more frames of "
                       f"moving fingers, or add a static trial); " + message)
    hand_frames = T @ hand_in_marker
    if left:  # back to the recording's own side
        fitted, hand_frames = fitted.replace(side="left"), mirror_frames(hand_frames)
        recorded, res, off = mirror_points(recorded), mirror_points(res), mirror_points(off)
    return HandFit(hand=fitted, q=q, hand_frames=hand_frames, markers=names,
                   recorded=recorded,
                   frames=model.frames, offsets=off.copy(), residuals=res, holdout=held,
                   rms=fit_rms, holdout_rms=hold_rms, scale=s, corrections=k, success=ok,
                   message=message, seconds=seconds,
                   nfev={"shared": int(sol1[1]), "states": int(sol2[1]),
                         "start_costs": [round(float(c), 3) for c in costs],
                         "reseed_gain": round(gain, 3),
                         "states_not_converged": int(sol2[0]),
                         "shared_seconds": round(t_shared, 2)},
                   limits=limits, uncertainty=uncertainty)


#: The state the shared solve starts every frame from: a relaxed hand, rad.
_REST = np.radians([10.0, 10.0, 0.0, 10.0, 10.0] + [0.0, 20.0, 20.0, 13.0] * 4)
