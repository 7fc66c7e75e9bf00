"""Whole-finger fit: a :class:`~condyle.Finger` from landmark recordings (e.g. Leap Motion).

The recording's five landmarks per frame (metacarpal base, MCP, PIP, DIP,
fingertip) are registered into the finger's frame 0
(:func:`~condyle.fit.register.register_finger`); then the finger's
parameters and every frame's joint angles are fitted together by nonlinear
least squares (:func:`scipy.optimize.least_squares`), minimising over all frames

* the distances of the model's PIP, DIP and fingertip
  (:func:`~condyle.fit.finger_model.model_landmarks`) from the recorded ones, mm;
* with ``refine_transform=True``, also the recorded metacarpal base's and
  MCP's distances from (0, 0, -L0) and the origin, while a rigid correction of
  the registration (rotation and translation, 6 parameters) is fitted;
* the PIP-DIP coupling as a soft residual, ``coupling_weight * (theta3 -
  alpha * theta4)`` (mm per rad; real fingers do not obey the coupling
  exactly, so it is a preference, not a constraint), which is what fits alpha;

plus the shape priors. Which of the finger's parameters are fitted and why
(what the landmarks can identify, the gauge, the priors), and the residuals
themselves, are in :mod:`condyle.fit.finger_model`; the per-frame angle solve
is in :mod:`condyle.fit.frame_angles`. The Jacobian is block sparse: a frame's
four angles touch only that frame's residuals, the shared parameters all of
them; both are analytic (the chain's derivatives by the angles and by the
geometry), only the rigid correction's columns are forward differences of the
moved data. The two solvers (``solver=``, :mod:`condyle.fit.finger_solvers`):

* ``"projection"`` (default): every frame's angles are eliminated by a
  per-frame Levenberg-Marquardt (:func:`~condyle.fit.frame_angles.solve_angles`,
  compiled) and the outer least squares runs on the shared parameters only,
  with Kaufman's projected Jacobian (variable projection);
* ``"sparse"``: one least squares over all unknowns with the CSR Jacobian of
  that pattern (dogbox, lsmr). Same minimum, slower (``benchmarks/fit_finger.py``);
  plain ``jac_sparsity`` finite differences with trf do not converge in 200
  evaluations: the MCP's flat valley makes one trust region over thousands of
  frames crawl.

Held-out frames (contiguous blocks spread over the recording, because
neighbouring frames are alike) are left out of the fit; their angles are then
fitted with the finger held fixed, and their RMS is the fair score for
comparing the elliptic and the circular model.
"""

from __future__ import annotations

import numbers
import sys
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from .._progress import finish
from .._validation import MAX_COORDINATE, CondyleError, as_markers, as_positive
from ..finger import Finger
from ..io import Recording
from ..io.selection import frame_slice
from ..landmarks import select_landmarks
from ..tree.finger import finger_records_of
from .finger_model import (
    BONE_BESIDE,
    COUPLING_WEIGHT,
    LENGTHS,
    MODELS,
    PRIOR_WEIGHT,
    PRIORS,
    SHARED,
    SharedParameters,
    landmark_distances,
    model_landmarks,
)
from .finger_result import FingerFit
from .finger_solvers import MAX_NFEV, ProjectedFit, SparseFit
from .frame_angles import ANGLE_FTOL as ANGLE_FTOL
from .frame_angles import ANGLE_MAX_ITER as ANGLE_MAX_ITER
from .frame_angles import ANGLE_XTOL as ANGLE_XTOL
from .frame_angles import angles_of_new_frames, initial_angles, solve_angles
from .holdout import HOLDOUT, holdout_frames
from .holdout import HOLDOUT_BLOCKS as HOLDOUT_BLOCKS
from .register import apply_transform, register_finger

if TYPE_CHECKING:
    from collections.abc import Sequence

    from .._typing import ArrayLike

__all__ = [
    "COUPLING_WEIGHT",
    "MODELS",
    "PRIOR_WEIGHT",
    "REGISTRATIONS",
    "SOLVERS",
    "FingerFit",
    "fit_finger",
    "holdout_frames",
    "landmark_distances",
    "model_landmarks",
    "solve_angles",
]

#: Fewest frames a fit accepts. Each frame adds 9 landmark coordinates for 4 angles,
#: but a handful of poses is matched exactly by many fingers (an rms of 0.000 mm that
#: determines nothing): the shared parameters (up to 15) need poses that differ.
MIN_FIT_FRAMES = 10
#: How a recording is put into the finger's frame (see :func:`fit_finger`).
REGISTRATIONS = ("rigid", "per-frame", "per-frame-plane")
#: The solvers of the shared parameters (see :func:`fit_finger`).
SOLVERS = ("projection", "sparse")


def _rms(err):
    err = err[np.isfinite(err)]
    return float(np.sqrt(np.mean(err**2))) if err.size else float("nan")


def fit_finger(
    landmarks: Recording | ArrayLike,
    model: str = "elliptic",
    *,
    markers: Sequence[str] | None = None,
    frames: str | slice | Sequence[int] | np.ndarray | None = None,
    mask: ArrayLike | None = None,
    start: Finger | None = None,
    registration: str = "rigid",
    refine_transform: bool = True,
    fit_alpha: bool = True,
    coupling_weight: float = COUPLING_WEIGHT,
    prior_weight: float = PRIOR_WEIGHT,
    holdout: float | ArrayLike = HOLDOUT,
    length_tolerance: float | None = None,
    solver: str = "projection",
    max_nfev: int = MAX_NFEV,
    quiet: bool = False,
) -> FingerFit:
    """Fit a finger (semi-axes, bone lengths, coupling) and every frame's angles to landmarks.

    Parameters
    ----------
    landmarks : Recording or array_like, shape (n_frames, 5, 3)
        A recording (e.g. ``condyle.io.read_recording(path)``), its five landmarks
        picked by name (``markers``), or their positions: metacarpal base, MCP,
        PIP, DIP and fingertip per frame in the capture device's frame, mm; frames
        with NaN are left out.
    model : {"elliptic", "circular"}
        Which joints to fit (the parameters: :mod:`condyle.fit.finger_model`).
    markers : sequence of 5 str, optional
        With a recording: its names of the five landmarks, base to tip
        (:func:`condyle.landmarks.select_landmarks`; default
        :data:`~condyle.LANDMARK_NAMES`, or a five-marker recording in its order).
    frames : str, slice or array of int, optional
        Only these frames: ``"A:B"`` (1-based, inclusive, as ``--frames``:
        :func:`condyle.io.selection.parse_frames`) or a 0-based index. ``mask`` and
        a ``holdout`` mask are of the frames kept.
    mask : array_like of bool, shape (n_frames,) or (n_frames, 5), optional
        True where valid (a reader's mask of dropped frames; with a recording,
        default its own).
    start : Finger, optional
        Starting finger; its ``along`` semi-axes c2, c4, c5 are kept (they
        trade off against the bone lengths) and its limits are the result's.
        Default: :meth:`Finger.paper_elliptic` or :meth:`Finger.paper`.
    registration : {"rigid", "per-frame", "per-frame-plane"}
        How the recording is put into the finger's frame
        (:func:`~condyle.fit.register.register_finger`): one rigid transform
        (a hand that keeps still; ``transform`` is then 4 x 4); one per frame
        from that frame's MCP and metacarpal (a hand that moves); or, in
        addition, the roll about the metacarpal from each frame's own finger
        plane (a hand that also turns: the Leap Motion recordings).
    refine_transform : bool
        Fit a rigid correction of the registration (6 parameters) along with
        the finger, with the metacarpal base and MCP as residuals too.
    fit_alpha : bool
        Fit the coupling ratio; otherwise keep the start's.
    coupling_weight : float
        Weight of the soft coupling residual, mm/rad (0 turns it off, and
        alpha is then not fitted).
    prior_weight : float
        Weight of the shape priors (:data:`PRIOR_WEIGHT`), mm; 0 turns them off.
    holdout : float or array_like of bool, shape (n_frames,)
        Fraction of frames held out (contiguous blocks, :func:`holdout_frames`),
        or which frames to hold out (e.g. the frames a later test tracks).
    length_tolerance : float, optional
        Leave out frames whose landmark distances (:func:`landmark_distances`)
        differ from the recording's median by more than this fraction. Leap
        Motion now and then re-estimates the hand's size: the last 1846 frames
        of the paper's ``rectangular.txt`` are its whole skeleton scaled by
        0.95-0.99, which no finger of fixed bones fits. Default: keep all.
    solver : {"projection", "sparse"}
        ``"projection"`` (default): least squares in the shared parameters with
        every frame's angles solved inside (variable projection, the
        block-sparse Jacobian reduced frame by frame); ``"sparse"``: one least
        squares over the angles and the shared parameters together with a
        sparse Jacobian (lsmr). Both minimise the same cost; the first is
        faster and more robust on long recordings.
    max_nfev : int
        Bound on residual evaluations of the least-squares run.
    quiet : bool
        No progress bar (tqdm, on stderr).

    Returns
    -------
    FingerFit

    Raises
    ------
    CondyleError
        On a bad shape or option, too few valid frames, or bones too short
        for the start's semi-axes.

    Examples
    --------
    >>> truth = Finger.paper().replace(alpha=1.5)
    >>> rng = np.random.default_rng(0)
    >>> t4 = rng.uniform(0, 0.8, 40)
    >>> theta = np.column_stack([rng.uniform(-0.4, 0.4, 40), rng.uniform(0, 1.2, 40),
    ...                          1.5 * t4, t4])
    >>> fit = fit_finger(truth.landmarks(theta), model="circular", holdout=0, quiet=True)
    >>> fit.converged, round(fit.rms, 6), round(fit.finger.alpha, 6)
    (True, 0.0, 1.5)
    """
    lm, mask = _landmarks_of(landmarks, markers, frames, mask)
    start, coupling_weight, prior_weight = _checked_options(
        model, registration, solver, start, coupling_weight, prior_weight, max_nfev)
    fit_alpha = bool(fit_alpha) and coupling_weight > 0

    mask, n_off_length = _length_mask(lm, mask, length_tolerance)
    per_frame = registration != "rigid"
    reg = register_finger(lm, mask=mask, per_frame=per_frame,
                          plane="frame" if registration == "per-frame-plane" else "recording")
    valid = reg.valid
    held, train = _split_frames(holdout, valid, n_off_length)
    data = reg.apply(lm)
    dist = np.median(landmark_distances(data[valid]), axis=0)

    p0 = _start_geometry(finger_records_of(start), dist)  # the start's kernel record, its tree's
    shared = SharedParameters(p0, start.alpha, SHARED[model] + LENGTHS, fit_alpha=fit_alpha,
                              rigid=refine_transform, priors=PRIORS[model],
                              prior_weight=prior_weight)
    s0 = shared.vector(p0, start.alpha)

    prob, sol, s, theta_train = _solve(shared, s0, (p0, start.alpha), data[train],
                                       coupling_weight, solver, max_nfev,
                                       None if quiet else model)
    p, alpha, correction = shared.unpack(s)
    converged = bool(sol.status > 0)

    D, finger_data, theta = _every_frame(data, (valid, train, held), (p, alpha, correction),
                                         theta_train, coupling_weight)

    finger = Finger.from_geometry(p, alpha=alpha, limits=start.limits)
    errors = np.full((lm.shape[0], 5), np.nan)
    errors[valid] = np.linalg.norm(finger.landmarks(theta[valid]) - finger_data[valid], axis=-1)
    rms = _rms(errors[train, 2:])
    hold_rms = _rms(errors[held, 2:]) if held.any() else float("nan")
    coupling = theta[train, 2] - alpha * theta[train, 3]
    status = "converged" if converged else f"stopped after {prob.nfev} evaluations (not converged)"
    message = (
        f"{status}; {int(train.sum())} frames fitted, {int(held.sum())} held out, "
        f"registration {registration}; rms {rms:.3f} mm, held-out {hold_rms:.3f} mm"
    )
    if n_off_length:
        message += f"; {n_off_length} frames left out for bone lengths off the median"
    return FingerFit(
        finger=finger, model=model, theta=theta,
        transform=np.einsum("ij,...jk->...ik", D, reg.transform), rms=rms,
        landmark_rms=np.array([_rms(errors[train, k]) for k in range(5)]),
        holdout_rms=hold_rms, errors=errors, holdout=held,
        coupling_rms=float(np.sqrt(np.mean(coupling**2))), parameters=shared.values(s),
        registration=reg, converged=converged, nfev=prob.nfev, message=message,
    )


def _landmarks_of(landmarks, markers, frames, mask):
    """The five landmarks ``(n, 5, 3)`` mm and their mask: a recording's by name, or the
    array's, of the frames asked for (the one place a recording becomes arrays)."""
    recording = isinstance(landmarks, Recording)
    if not recording:
        if markers is not None:
            raise CondyleError("Expected `markers` (the landmarks' names) only with a "
                               "Recording, got an array.")
        landmarks = as_markers(landmarks, "landmarks", n_markers=5, bound=MAX_COORDINATE)
    n = landmarks.n_frames if recording else landmarks.shape[0]
    rows = (frame_slice(frames, n) if isinstance(frames, str) else
            frames if frames is None or isinstance(frames, slice) else np.asarray(frames))
    if recording:
        lm, own = select_landmarks(landmarks, markers, frames=rows)
        lm = as_markers(lm, "landmarks", n_markers=5, bound=MAX_COORDINATE)
        return lm, own if mask is None else mask
    if rows is None:
        return landmarks, mask
    try:
        return landmarks[rows], None if mask is None else np.asarray(mask)[rows]
    except IndexError as exc:
        raise CondyleError(f"Bad `frames` index: {exc}.") from None


def _checked_options(model, registration, solver, start, coupling_weight, prior_weight,
                     max_nfev):
    """:func:`fit_finger`'s options checked: ``(start finger, coupling_weight, prior_weight)``."""
    if model not in MODELS:
        raise CondyleError(f"Expected `model` to be one of {', '.join(MODELS)}, got {model!r}.")
    if registration not in REGISTRATIONS:
        raise CondyleError(
            f"Expected `registration` to be one of {', '.join(REGISTRATIONS)}, "
            f"got {registration!r}."
        )
    if solver not in SOLVERS:
        raise CondyleError(f"Expected `solver` to be one of {', '.join(SOLVERS)}, got {solver!r}.")
    coupling_weight = as_positive(coupling_weight, "coupling_weight", allow_zero=True)
    prior_weight = as_positive(prior_weight, "prior_weight", allow_zero=True)
    if isinstance(max_nfev, bool) or not isinstance(max_nfev, numbers.Integral) or max_nfev < 1:
        raise CondyleError(f"Expected `max_nfev` to be a positive integer, got {max_nfev!r}.")
    if start is None:
        start = Finger.paper_elliptic() if model == "elliptic" else Finger.paper()
    if not isinstance(start, Finger):
        raise CondyleError(f"Expected `start` to be a Finger, got {type(start).__name__}.")
    if model == "circular":
        start = start.circular()
    return start, coupling_weight, prior_weight


def _every_frame(data, frames, fitted, theta_train, coupling_weight):
    """The registered ``data`` after the fitted correction, and every frame's angles.

    ``frames`` is ``(valid, train, held)``, ``fitted`` ``(geometry, alpha,
    correction)``. Returns the correction ``D (4, 4)``, the data in the finger's
    frame (NaN where not valid) and the angles ``(n_frames, 4)`` rad (NaN where
    not valid; the held-out frames' fitted with the finger held fixed).
    """
    valid, train, held = frames
    p, alpha, correction = fitted
    D = np.eye(4)
    if correction is not None:
        D[:3, :3] = Rotation.from_rotvec(correction[:3]).as_matrix()
        D[:3, 3] = correction[3:]
    finger_data = np.full_like(data, np.nan)
    finger_data[valid] = apply_transform(D, data[valid])
    theta = np.full((data.shape[0], 4), np.nan)
    theta[train] = theta_train
    if held.any():
        # The held-out frames' angles with the finger (and the correction) held fixed.
        theta[held] = angles_of_new_frames(p, alpha, finger_data[held], finger_data[train],
                                            theta_train, coupling_weight)
    return D, finger_data, theta


def _length_mask(lm, mask, length_tolerance):
    """The frames whose bones are within ``length_tolerance`` of the median, and how many not."""
    if length_tolerance is None:
        return mask, 0
    length_tolerance = as_positive(length_tolerance, "length_tolerance")
    dist_all = landmark_distances(lm)
    ok = np.all(np.isfinite(dist_all), axis=1)
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        ok &= np.all(m, axis=1) if m.ndim == 2 else m
    if not ok.any():
        return mask, 0
    ratio = dist_all / np.median(dist_all[ok], axis=0)
    near = np.all(np.abs(ratio - 1) <= length_tolerance, axis=1)
    if not np.any(ok & near):
        raise CondyleError(
            f"No frame of `landmarks` has every bone within `length_tolerance` = "
            f"{length_tolerance:g} of the recording's median: all {int(ok.sum())} complete "
            "frames were left out for their lengths; raise the tolerance or leave it out."
        )
    return ok & near, int(np.count_nonzero(ok & ~near))


def _split_frames(holdout, valid, n_off_length=0):
    """Held-out and fitted frames ``(n,)`` from ``holdout`` (a fraction or a mask).

    ``n_off_length`` frames were left out for their lengths: a message of too few
    frames says so.
    """
    n = valid.shape[0]
    if np.ndim(holdout) == 0:
        held = holdout_frames(n, holdout) & valid
    else:
        held = np.asarray(holdout)
        if held.dtype != bool or held.shape != (n,):
            raise CondyleError(
                f"Expected `holdout` to be a fraction or booleans of shape ({n},), "
                f"got {held.dtype} of shape {held.shape}."
            )
        held = held & valid
    train = valid & ~held
    off = (f" ({n_off_length} frames were left out for bone lengths off the median, "
           "`length_tolerance`)") if n_off_length else ""
    if train.sum() < 2:
        raise CondyleError(f"Expected at least 2 valid frames to fit, got {int(train.sum())}"
                           f"{off}.")
    if train.sum() < MIN_FIT_FRAMES:
        raise CondyleError(
            f"Expected at least {MIN_FIT_FRAMES} valid frames to fit (not held out), got "
            f"{int(train.sum())}{off}: a few poses fit the shared parameters exactly without "
            "determining them."
        )
    return held, train


def _start_geometry(g, dist):
    """The start finger with the bones the landmark distances give (MCP-PIP = c1 + L1, ...)."""
    bones = {"metacarpal": float(dist[0])}
    for (bone, along), d in zip(BONE_BESIDE, dist[1:], strict=True):
        bones[bone] = float(d - getattr(g, along))
        if bones[bone] <= 0:
            raise CondyleError(
                f"A recorded bone ({d:.2f} mm) is shorter than the start finger's semi-axis "
                f"({getattr(g, along):.2f} mm); pass a `start` finger with smaller semi-axes."
            )
    return g._replace(**bones)


def _solve(shared, s0, start, data, w, solver, max_nfev, progress_label):
    """Run the chosen solver from ``s0``: ``(problem, scipy result, s, fitted frames' angles)``.

    ``start`` is the start's ``(geometry, alpha)``; a tqdm bar on stderr counts
    the evaluations unless ``progress_label`` is None.
    """
    progress = None
    if progress_label is not None:
        from tqdm.auto import tqdm

        # leave=None: a bar of its own stays at 100 %; one inside another's run goes.
        progress = tqdm(total=max_nfev, desc=f"fit-finger {progress_label}", unit="eval",
                        file=sys.stderr, leave=None)
    try:
        # The angles of the start finger first: the geometric guess treats every joint
        # as a circle.
        p0, alpha0 = start
        theta0, _ = solve_angles(p0, alpha0, data, initial_angles(data[:, 2:5], p0),
                                 coupling_weight=w)
        if solver == "projection":
            prob = ProjectedFit(shared, data, theta0, w, progress)
            sol = prob.solve(s0, loss="linear", f_scale=1.0, max_nfev=max_nfev)
            return prob, sol, sol.x, prob.angles(sol.x)[0]
        prob = SparseFit(shared, data, w, progress)
        sol = prob.solve(theta0, s0, loss="linear", f_scale=1.0, max_nfev=max_nfev)
        theta, s = prob.split(sol.x)
        return prob, sol, s, theta
    finally:
        if progress is not None:
            finish(progress)  # converged before max_nfev: the bar ends at 100 %, not 10-47 %
