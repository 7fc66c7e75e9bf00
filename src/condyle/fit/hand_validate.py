"""Validation that predicts: calibrated hands scored on markers they were not given.

A fit's marker rms on frames it did not calibrate on still fits each of those
frames' 21 angles to every marker of the frame: with 2 markers a digit (6
coordinates for 4 or 5 angles) that is close to interpolation, not
prediction. :func:`validate_hand` calibrates each joint model
(:func:`condyle.fit.hand.fit_hand`: sizes, marker offsets, the hand frame in
the back markers), fixes the calibration, and in frames it did not see hides
each skin marker in turn, solves the frame's angles from the markers left
(the hand frame from the back markers) and scores the hidden marker's
distance from where the hand puts it (:func:`condyle.fit.hand_predict.leave_markers_out`:
the marker hidden in gaps of ``gap`` frames, each gap started from the frame
before it, seen with every marker, which picks between the mirror solutions
one marker on a finger leaves).

Protocols (which frames calibrate, which are predicted):

* ``"held-out frames"`` (default): one fit of ``frames``; its held-out blocks
  (:func:`condyle.fit.holdout.holdout_frames`) are predicted;
* ``"later frames"`` (``calibrate_frames``): calibrated on those frames alone,
  the rest of ``frames`` predicted;
* ``"other recording"`` (``other``): calibrated on ``recording``
  (``calibrate_frames``, default ``frames``), every frame of ``other``
  predicted: a trial the calibration never saw. Its back-of-hand markers must
  sit where they sat (the calibrated shape is fitted to them).

A marker whose digit keeps too few markers to determine its angles (the
thumb: one marker left, 3 coordinates, for its 5 angles) is reported, but
pooled nowhere: its prediction is mostly the frame before's state
(:func:`condyle.fit.hand_predict.determined_markers`).

Two models (elliptic and circular joints by default) are compared on the same
frames and markers: per frame, the mean of its determined hidden markers' errors; their
difference's paired moving-block bootstrap interval
(:func:`condyle.fit.block_bootstrap.paired_block_bootstrap`, blocks of
:data:`BLOCK_FRAMES`) and a verdict that names a better model only when the
interval excludes 0. Both models fit the same parameters (the joints'
shapes come from anthropometry, not from the markers): the counts are reported
all the same.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import CondyleError
from ..hand.model import Hand
from ..io.selection import frame_slice
from .block_bootstrap import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, paired_block_bootstrap
from .hand import fit_hand
from .hand_data import BACK_MARKERS, DIGIT_MARKERS, pick_markers
from .hand_predict import (
    GAP_FRAMES,
    calibration_of,
    determined_markers,
    leave_markers_out,
    marker_rounds,
    skin_in_hand,
)
from .hand_validation import HandValidation, ModelScore
from .holdout import HOLDOUT

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from ..io import Recording

__all__ = ["BLOCK_FRAMES", "JOINT_MODELS", "PROTOCOLS", "validate_hand"]

#: The joint models condyle's hand has: name -> elliptic.
JOINT_MODELS = {"elliptic": True, "circular": False}
#: The protocols (see the module's docstring).
PROTOCOLS = ("held-out frames", "later frames", "other recording")
#: The bootstrap's block, frames (1 s at 100 Hz). On recording.tsv the per-frame
#: difference of the elliptic and circular errors decorrelates (autocorrelation below
#: 1/e) after 7-46 frames over the 1200 held-out frames, depending on the fit's version
#: (18-46 with the anatomical limits held, 31 before), and the interval widens with the
#: block up to about 100 frames and hardly beyond (0.17 mm wide for single frames, 0.48
#: for 10, 0.71 for 30, 0.98 for 100, 1.05 for 150): 100 frames hold the correlation, and
#: still give 12 blocks a resample from 1200 frames. The result reports the lag measured,
#: and names no winner when the block is shorter than
#: :data:`~condyle.fit.block_bootstrap.BLOCK_LAGS` lags.
BLOCK_FRAMES = 100


def _indices(frames, n, name):
    """``frames`` (``"A:B"``, slice, array of int or None) as sorted indices into ``n`` frames."""
    if frames is None:
        return np.arange(n)
    if isinstance(frames, str):
        frames = frame_slice(frames, n, name=name)
    if isinstance(frames, slice):
        return np.arange(n)[frames]
    idx = np.asarray(frames)
    if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer):
        raise CondyleError(f"Expected `{name}` to be a slice or a 1-D array of frame "
                           f"indices, got {idx.dtype} of shape {idx.shape}.")
    if idx.size and (idx.min() < 0 or idx.max() >= n):
        raise CondyleError(f"Expected `{name}` in 0 .. {n - 1}, got {idx.min()} .. "
                           f"{idx.max()}.")
    return np.unique(idx)


def _positive_int(value, name):
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise CondyleError(f"Expected `{name}` to be an integer >= 1, got {value!r}.")
    return int(value)


def _model_hands(models):
    if isinstance(models, dict):
        bad = [k for k, v in models.items() if not isinstance(v, Hand)]
        if bad:
            raise CondyleError(f"Expected `models` to map names to Hands, got "
                               f"{type(models[bad[0]]).__name__} for {bad[0]!r}.")
        out = {str(k): {"hand": v} for k, v in models.items()}
    else:
        names = [models] if isinstance(models, str) else list(models)
        unknown = [m for m in names if m not in JOINT_MODELS]
        if unknown:
            raise CondyleError(f"Unknown joint model {unknown[0]!r}; expected "
                               f"{', '.join(JOINT_MODELS)} (or a dict of name -> Hand).")
        twice = [m for m in names if names.count(m) > 1]
        if twice:
            raise CondyleError(f"Expected distinct joint models, got {twice[0]!r} twice.")
        out = {m: {"elliptic": JOINT_MODELS[m]} for m in names}
    if not 1 <= len(out) <= 2:
        raise CondyleError(f"Expected 1 or 2 joint models to validate, got {len(out)}.")
    return out


def _n_frames(recording, name):
    data = getattr(recording, "markers", None)
    if data is None or np.ndim(data) != 3:
        raise CondyleError(f"Expected `{name}` to be a condyle.io Recording with markers "
                           f"(n_frames, n_markers, 3).")
    return int(np.shape(data)[0])


def _plan(recording, other, frames, calibrate_frames, holdout):
    """The protocol, the calibration's frames and holdout, the predicted frames."""
    n = _n_frames(recording, "recording")
    sel = _indices(frames, n, "frames")
    if other is not None:
        n_other = _n_frames(other, "other")
        cal = sel if calibrate_frames is None else _indices(calibrate_frames, n,
                                                            "calibrate_frames")
        return "other recording", cal, 0.0, np.arange(n_other)
    if calibrate_frames is not None:
        cal = _indices(calibrate_frames, n, "calibrate_frames")
        target = np.setdiff1d(sel, cal)
        if not target.size:
            raise CondyleError("Expected frames to predict beyond `calibrate_frames`, got "
                               "none (every frame selected calibrates).")
        return "later frames", cal, 0.0, target
    if not 0 < holdout < 1:
        raise CondyleError(f"Expected `holdout` in (0, 1) to predict held-out frames, got "
                           f"{holdout!r}.")
    return "held-out frames", sel, holdout, None


def _score(name, fit, calibration, target_rec, target, frame_numbers, gap):
    obs = skin_in_hand(calibration, target_rec, target)
    errors, refit, stuck = leave_markers_out(calibration, obs, frame_numbers, gap)
    determined = determined_markers(calibration.frames)
    scored = np.isfinite(errors) & determined
    with np.errstate(invalid="ignore"):  # a frame with no marker scored: NaN
        per_frame = np.where(scored, errors, 0.0).sum(axis=1) / scored.sum(axis=1)
    fitted = int((np.isfinite(fit.q).all(axis=1) & ~fit.holdout).sum())
    n_digits = len(set(calibration.model()[0].digits))
    solves = int(np.isfinite(obs).all(axis=-1).any(axis=1).sum()) * n_digits * (
        1 + len(marker_rounds(calibration.frames)))
    return ModelScore(name=name, errors=errors, refit=refit, per_frame=per_frame,
                      n_shared=calibration.n_shared, n_per_frame=calibration.n_per_frame,
                      n_fitted=calibration.n_shared + calibration.n_per_frame * fitted,
                      calibration_rms=fit.rms, fit_message=fit.message, success=fit.success,
                      at_bound=stuck, solves=solves,
                      frames=calibration.frames, markers=calibration.markers,
                      determined=determined)


def validate_hand(recording: Recording, *, other: Recording | None = None,
                  frames: slice | Sequence[int] | np.ndarray | None = None,
                  calibrate_frames: slice | Sequence[int] | np.ndarray | None = None,
                  models: Sequence[str] | Mapping[str, Hand] = ("elliptic", "circular"),
                  markers: Mapping[str, Any] | None = None, back: Sequence[str] = BACK_MARKERS,
                  holdout: float = HOLDOUT, block: int = BLOCK_FRAMES,
                  resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED,
                  gap: int = GAP_FRAMES, side: str | None = None) -> HandValidation:
    """Calibrate each joint model, then predict markers it was not given.

    Parameters
    ----------
    recording : condyle.io.Recording
        The calibration's recording (markers in mm, NaN unseen).
    other : condyle.io.Recording, optional
        A recording to predict (protocol ``"other recording"``), same markers.
    frames : str, slice or array of int, optional
        The frames of ``recording`` used: ``"A:B"`` (1-based, inclusive:
        :func:`condyle.io.selection.parse_frames`) or 0-based indices; default all.
    calibrate_frames : str, slice or array of int, optional
        Calibrate on these frames of ``recording`` alone (as ``frames``); without ``other``,
        the rest of ``frames`` is predicted (protocol ``"later frames"``).
    models : sequence of str, or dict of str to Hand
        One or two of :data:`JOINT_MODELS`, or named starting hands; the first two are
        compared (the first's error minus the second's).
    markers, back
        As :func:`condyle.fit.hand.fit_hand`.
    holdout : float
        Fraction of ``frames`` held out and predicted (protocol ``"held-out frames"``).
    block, resamples, seed : int
        The bootstrap's block (frames), resamples and seed.
    gap : int
        Frames a marker stays hidden at most
        (:data:`~condyle.fit.hand_predict.GAP_FRAMES`).
    side : {"right", "left"}, optional
        As :func:`~condyle.fit.hand.fit_hand` (default: the side the markers show).

    Returns
    -------
    HandValidation

    Raises
    ------
    CondyleError
        On an unknown model, a bad frame selection, nothing to predict, a holdout not in
        (0, 1) where held-out frames are predicted, a gap, block or resamples not an
        integer >= 1 (all before any fit), and as ``fit_hand`` does.
    """
    t0 = time.perf_counter()
    hands = _model_hands(models)
    gap, block, resamples = (_positive_int(v, k) for v, k in
                             ((gap, "gap"), (block, "block"), (resamples, "resamples")))
    protocol, cal, held, target = _plan(recording, other, frames, calibrate_frames, holdout)
    target_rec = recording if other is None else other
    if other is not None:  # before any fit: the markers to predict are there
        names = [*back, *(DIGIT_MARKERS if markers is None else markers)]
        xyz = pick_markers(other, names)
        if not np.all(np.isfinite(xyz[:, :len(back)]), axis=(1, 2)).any():
            raise CondyleError("No frame of `other` sees every back-of-hand marker: no hand "
                               "frame to predict in.")
    scores = {}
    for name, kwargs in hands.items():
        fit = fit_hand(recording, markers, back=back, holdout=held, frames=cal, errors=False,
                       side=side, **kwargs)
        calibration = calibration_of(fit, recording, cal, back)
        rows = cal[fit.holdout] if target is None else target
        # The held-out frames depend on the back markers only: the same for every model.
        predicted = rows
        scores[name] = _score(name, fit, calibration, target_rec, rows, rows, gap)
    names = list(scores)
    comparison, verdict = None, f"one model ({names[0]}): nothing to compare"
    if len(names) == 2:
        a, b = (scores[k].per_frame for k in names)
        if (np.isfinite(a) & np.isfinite(b)).sum() < 2:
            verdict = "no difference shown: fewer than 2 frames scored by both models"
        else:
            comparison = paired_block_bootstrap(a, b, block, resamples=resamples, seed=seed)
            verdict = comparison.verdict(*names)
    first = next(iter(scores.values()))
    n_pred = first.errors.shape[0]
    ok = all(s.success for s in scores.values())
    hidden = first.table["all"]["n"]
    if hidden == 0:
        raise CondyleError(f"No hidden marker could be scored in the {n_pred} frames "
                           f"predicted: none saw every marker of a digit with its hand frame "
                           f"(a digit of 2 markers at least, the thumb 3).")
    failed = " and ".join(s.name for s in scores.values() if not s.success)
    head = "" if ok else f"NOT CONVERGED (the {failed} calibration): "
    message = (f"{head}leave-one-marker-out (gaps of {gap} frame{'s' if gap != 1 else ''}) "
               f"on {n_pred} {protocol} ({hidden} hidden markers scored a model), calibrated "
               f"on {len(cal)} frames{' less the held-out ones' if target is None else ''}")
    stalled = [f"{s.name} {s.at_bound} of {s.solves}" for s in scores.values() if s.at_bound]
    if stalled:
        message += (f"; prediction solves (a digit of a frame) stopped at their iteration "
                    f"bound: {', '.join(stalled)}")
    return HandValidation(
        success=ok, message=message, protocol=protocol, markers=first.markers,
        frame_numbers=np.asarray(predicted) + 1, models=scores, comparison=comparison,
        verdict=verdict, seconds=time.perf_counter() - t0, calibration_frames=len(cal),
        sources={"recording": getattr(recording, "path", None),
                 "other": None if other is None else getattr(other, "path", None)})
