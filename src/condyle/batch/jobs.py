"""The function a worker calls for each kind of job a study runs, and the kinds with them.

A job is one kind of work on one recording: ``fit-finger`` (a finger fitted
to the recording's landmarks), ``track`` (the recording's fingertip path
solved with the subject's fitted finger, checked at the PIP and DIP) and
``fit-joint`` (circle and ellipse fits of one joint's planar trajectory) and
``fit-hand`` (a whole hand fitted to a marker recording's back-of-hand and
digit markers, :func:`condyle.fit.hand.fit_hand`; its output the fitted hand,
a TOML file). Each kind is declared in :mod:`condyle.batch.kinds` (its options with
their defaults and checks, the kind of job it needs first: ``track`` needs the
subject's ``fit-finger``), which the study reader and the job graph read; here it is a
:class:`JobKind` in :data:`JOB_KINDS`, the declaration and the module-level function
run on a worker (:data:`RUNS`), which :func:`execute` calls. A new kind is a
declaration there and a function of the same signature here (and, for an output
file, its role in :func:`condyle.batch.graph.build_jobs` and its writer in the runner).

Workers get plain parameters only (a path, a dict of options, the upstream
job's numbers) and return plain Python values (and ``fit-hand`` the fitted
:class:`~condyle.Hand`, a frozen record of numbers), so that any
:class:`concurrent.futures.Executor` can run them, a process pool or a Dask
cluster, without pickling anything compiled.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import CondyleError
from ..finger import Finger
from ..fit.crossval import compare_models
from ..fit.finger import fit_finger
from ..fit.hand import fit_hand
from ..fit.planar import fit_circle, fit_ellipse
from ..fit.plane import fit_plane
from ..fit.register import register_finger
from ..io import read_recording
from ..io.selection import parse_frames, select_markers
from ..landmarks import select_landmarks
from ..track import track
from .kinds import JOB_SPECS, JobSpec, Option, diverged

__all__ = ["JOB_KINDS", "RUNS", "JobKind", "Option", "diverged", "execute", "in_bone_frame"]


# ---------------------------------------------------------------------- helpers


def _selected(rec, options):
    """0-based indices of the frames named by ``frames`` and ``step``."""
    n = rec.n_frames
    first, last = (1, n) if options["frames"] is None else parse_frames(options["frames"], n)
    return np.arange(first - 1, last, options["step"])


def _landmarks(path, options):
    """Landmarks (n, 5, 3) mm, mask (n, 5) and 1-based frames (n,) of the selected frames."""
    rec = read_recording(path)
    frames = _selected(rec, options)
    try:
        landmarks, mask = select_landmarks(rec, options["landmarks"], frames=frames)
    except CondyleError as exc:
        raise CondyleError(f"{exc} Name them with `landmarks` in the study file.") from None
    return landmarks, mask, frames + 1


# ---------------------------------------------------------------------- fit-finger


def run_fit_finger(path, options, upstream):
    """Fit a finger to one recording; the finger's numbers go to the jobs that need it."""
    landmarks, mask, _ = _landmarks(path, options)
    fit = fit_finger(landmarks, options["model"], mask=mask,
                     registration=options["registration"], holdout=options["holdout"],
                     length_tolerance=options["length_tolerance"],
                     prior_weight=options["prior_weight"], max_nfev=options["max_nfev"],
                     quiet=True)
    finger = fit.finger
    row = {"model": fit.model, "n_frames": int(np.count_nonzero(fit.registration.valid)),
           "rms_mm": fit.rms, "holdout_rms_mm": fit.holdout_rms, "alpha": finger.alpha,
           "converged": fit.converged, "message": fit.message}
    return {
        "rows": [row],
        "finger": {"paper": [float(v) for v in finger.to_paper()], "alpha": float(finger.alpha),
                   "limits": np.asarray(finger.limits, dtype=float).tolist()},
        "details": fit.to_dict(),
    }


# ---------------------------------------------------------------------- track


def run_track(path, options, upstream):
    """Track a recording's fingertip with the subject's fitted finger (``upstream``)."""
    spec = upstream["finger"]
    finger = Finger.from_paper(spec["paper"], alpha=spec["alpha"], limits=spec["limits"])
    landmarks, mask, frames = _landmarks(path, options)
    complete = np.all(np.isfinite(landmarks), axis=(1, 2))
    if mask is not None:
        complete &= np.all(mask, axis=1)
    if not complete.any():
        raise CondyleError(f"{path}: no frame has all five landmarks to track.")
    # Frames with a dropped landmark cannot be tracked (track refuses them): left out.
    landmarks = landmarks[complete]
    reg = register_finger(landmarks, per_frame=options["registration"] != "rigid",
                          plane="frame" if options["registration"] == "per-frame-plane"
                          else "recording")
    res = track(finger, landmarks, mapping=reg.transform)
    columns, values = res.table()
    values[:, 0] = frames[complete]  # the recording's frames, not positions in the selection
    err = res.landmark_error[:, 2:4]
    row = {"model": upstream["model"], "n_frames": len(res.frames),
           "rms_mm": float(np.sqrt(np.mean(err**2))), "holdout_rms_mm": float("nan"),
           "alpha": finger.alpha, "converged": bool(np.all(res.converged)),
           "message": res.message}
    return {"rows": [row], "table": {"columns": list(columns), "values": values.tolist()},
            "details": res.to_dict()}


# ---------------------------------------------------------------------- fit-joint


def in_bone_frame(bone, joint, distal):
    """A joint's planar trajectory in the frame of the bone before it.

    Parameters
    ----------
    bone, joint, distal : ndarray, shape (n, 3)
        mm: the proximal end of the bone before the joint, the joint, a point
        beyond it.

    Returns
    -------
    xy : ndarray, shape (n, 2)
        mm: ``distal - joint`` along the bone (x) and away from its axis (y >= 0),
        the joint at the origin; whatever the bone does in the recording's
        frame (a hand that moves). Flexion and extension are not told apart.
    """
    axis = joint - bone
    with np.errstate(invalid="ignore", divide="ignore"):  # a bone of length 0: NaN, dropped
        axis = axis / np.linalg.norm(axis, axis=1, keepdims=True)
    v = distal - joint
    return np.column_stack([np.sum(v * axis, axis=1), np.linalg.norm(np.cross(axis, v), axis=1)])


def run_fit_joint(path, options, upstream):
    """Circle and ellipse fits of a joint's trajectory, cross-validated.

    Two ``markers`` (PROXIMAL, DISTAL): DISTAL - PROXIMAL in the recording's
    frame, on ``plane`` (the bone before the joint held still); three (BONE,
    JOINT, DISTAL): DISTAL - JOINT in the frame of the bone BONE -> JOINT
    (:func:`in_bone_frame`), planar by construction (``plane`` unused).
    """
    rec = read_recording(path)
    chosen = list(options["markers"])
    rec = select_markers(rec, chosen, frames=_selected(rec, options),
                         hint="set fit-joint.markers in the study file")
    markers = np.asarray(rec.markers, dtype=float)
    if len(chosen) == 3:
        points = in_bone_frame(markers[:, 0], markers[:, 1], markers[:, 2])
    else:
        points = markers[:, 1] - markers[:, 0]
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) < max(options["cv"], 5):
        raise CondyleError(f"{path}: only {len(points)} frames have all of "
                           f"{', '.join(chosen)}; too few for a joint fit.")
    if len(chosen) == 3:
        xy = points
    elif options["plane"] == "fit":
        xy = fit_plane(points, up=(0.0, 0.0, 1.0), x_hint=(1.0, 0.0, 0.0)).project(points)
    else:
        xy = points[:, ["xyz".index(c) for c in options["plane"]]]
    method = options["method"]
    fits = {"circle": fit_circle(xy, None, method),
            "ellipse": fit_ellipse(xy, None, method, rotated=options["rotated"])}
    cv = compare_models(xy, options["cv"], method=method, score="distance",
                        ellipse_options={"rotated": options["rotated"]})
    held = {"circle": cv.circle.cv_mse, "ellipse": cv.ellipse.cv_mse}
    rows = [{"model": name, "n_frames": len(xy), "rms_mm": fit.rms,
             "holdout_rms_mm": math.sqrt(held[name]), "alpha": float("nan"),
             "converged": bool(fit.success), "message": fit.message}
            for name, fit in fits.items()]
    return {"rows": rows,
            "details": {"fits": {n: f.to_dict() for n, f in fits.items()}, "cv": cv.to_dict()}}


# ---------------------------------------------------------------------- fit-hand


def run_fit_hand(path, options, upstream):
    """Fit a hand to one recording's back-of-hand and digit markers; the hand is the output."""
    rec = read_recording(path)
    select_markers(rec, (*options["back"], *options["markers"]),
                   hint="name the markers with fit-hand.markers and fit-hand.back in the "
                        "study file")
    frames = _selected(rec, options)
    try:
        fit = fit_hand(rec, dict(options["markers"]), back=options["back"],
                       elliptic=options["model"] == "elliptic", holdout=options["holdout"],
                       frames=frames)
    except CondyleError as exc:  # the fitter does not know the file's name
        raise CondyleError(f"{path}: {str(exc).splitlines()[0]}") from None
    n_fitted = int(np.count_nonzero(np.isfinite(fit.q[:, 0]) & ~fit.holdout))
    row = {"model": options["model"], "n_frames": n_fitted, "rms_mm": fit.rms,
           "holdout_rms_mm": fit.holdout_rms, "alpha": float("nan"),
           "converged": fit.success, "message": fit.message}
    details = {"message": fit.message, "scale": float(fit.scale),
               "corrections": np.asarray(fit.corrections, dtype=float).tolist(),
               "markers": list(fit.markers), "frames": list(fit.frames),
               "offsets_mm": np.asarray(fit.offsets, dtype=float).tolist(),
               "nfev": dict(fit.nfev), "seconds": float(fit.seconds)}
    # The Hand itself (a frozen record of numbers): the runner writes it with Hand.to_file.
    return {"rows": [row], "hand": fit.hand, "details": details}


@dataclass(frozen=True)
class JobKind(JobSpec):
    """A kind of job: its declaration (:class:`~condyle.batch.kinds.JobSpec`) and the
    module-level function a worker runs for it, ``run(path, options, upstream)``."""

    run: object = None


#: The function a worker runs for each kind of job.
RUNS = {"fit-finger": run_fit_finger, "track": run_track, "fit-joint": run_fit_joint,
        "fit-hand": run_fit_hand}

#: The job kinds by name, in the order a study lists them: the declarations of
#: :data:`~condyle.batch.kinds.JOB_SPECS`, each with its run function.
JOB_KINDS = {name: JobKind(spec.name, spec.options, spec.needs, spec.doc, run=RUNS[name])
             for name, spec in JOB_SPECS.items()}


def execute(kind, path, options, upstream=None):
    """Run one job on a worker; never raises for the job's own failure.

    Parameters
    ----------
    kind : str
        A key of :data:`JOB_KINDS`.
    path : str
        The recording.
    options : dict
        The kind's options, checked.
    upstream : dict, optional
        What the job it needs returned (``track``: the fitted finger).

    Returns
    -------
    dict
        ``status`` ("ok" or "failed"), ``error`` (one line, or ""), ``final``
        (whether a re-run with the same inputs would fail the same way: the
        input's or an option's fault, a :class:`~condyle.CondyleError`),
        ``status`` "diverged" when a number the job must give is not finite
        (:func:`diverged`),
        ``time_s`` (wall) and ``cpu_s`` (this process's CPU), and the kind's
        ``rows`` and outputs.
    """
    start, cpu = time.perf_counter(), time.process_time()
    try:
        out = JOB_KINDS[kind].run(str(path), options, upstream)
        reason = diverged(kind, options, out["rows"])
        out.update(status="diverged" if reason else "ok", error=reason, final=True)
    except CondyleError as exc:
        out = {"status": "failed", "error": str(exc).splitlines()[0], "final": True}
    except Exception as exc:  # a bug or the machine: kept, and tried again on a re-run
        where = traceback.extract_tb(exc.__traceback__)[-1]
        out = {"status": "failed", "final": False,
               "error": f"{type(exc).__name__}: {exc} ({Path(where.filename).name}:"
                        f"{where.lineno})".splitlines()[0]}
    out["time_s"] = time.perf_counter() - start
    out["cpu_s"] = time.process_time() - cpu
    return out
