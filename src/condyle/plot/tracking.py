"""Tracking a recorded finger: recorded against simulated paths and errors (Fig. 12)."""

from __future__ import annotations

import numpy as np

from .._validation import CondyleError, as_finite_array, as_points
from .figure import ELLIPTIC_COLOR, TARGET_COLOR, new_figure, plane_axes

__all__ = ["plot_tracking"]

_ERROR_COLORS = {"tip": ELLIPTIC_COLOR, "pip": "#2a9d4b", "dip": "#8e44ad"}


def _run(name, run):
    if not isinstance(run, dict) or "recorded" not in run or "simulated" not in run:
        raise CondyleError(
            f"Expected run {name!r} to be a dict with 'recorded' and 'simulated' points."
        )
    rec = as_points(run["recorded"], f"{name}.recorded")
    sim = as_points(run["simulated"], f"{name}.simulated")
    if rec.ndim != 2 or rec.shape != sim.shape:
        raise CondyleError(
            f"Expected run {name!r} to hold recorded and simulated points of one shape (n, 3), "
            f"got {rec.shape} and {sim.shape}."
        )
    errors = {"tip": np.linalg.norm(sim - rec, axis=1)}
    for label, e in (run.get("errors") or {}).items():
        e = as_finite_array(e, f"{name}.errors[{label!r}]")
        if e.shape != (rec.shape[0],):
            raise CondyleError(
                f"Expected `{name}.errors[{label!r}]` to have shape ({rec.shape[0]},), "
                f"got {e.shape}."
            )
        errors[label] = e
    frame = run.get("frame")
    if frame is not None and not isinstance(frame, str):
        raise CondyleError(f"Expected `{name}.frame` to be a string naming the frame.")
    return rec, sim, errors, run.get("label", "simulated (FK of the IK)"), frame


def plot_tracking(runs, *, title=None):
    """Recorded fingertip paths against the model's, and the errors per frame.

    One row per run: (a) the recorded and the simulated fingertip path in
    the recorded path's best plane, titled with the run's frame when given;
    (b) the fingertip error per frame, with any other errors given (e.g. of
    the PIP and DIP landmarks).

    Parameters
    ----------
    runs : dict
        Run name -> dict with ``"recorded"`` (n, 3) and ``"simulated"``
        (n, 3) fingertips, mm, and optionally ``"errors"``: a dict of
        further per-frame errors (n,) mm by name (``"pip"``, ``"dip"``),
        ``"label"``: the legend label of the simulated path, and ``"frame"``:
        the frame the points are in (e.g. "the finger's frame 0, registered"),
        named in the path panel's title. Each path is drawn in its own
        best-fit plane (or coordinate plane), so runs in different frames
        should say which.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        1200 x ``450 * len(runs) + 50`` pixels at the default dpi.

    Examples
    --------
    >>> t = np.linspace(0, 2 * np.pi, 60)
    >>> rec = np.stack([10 * np.cos(t), 10 * np.sin(t), 0 * t + 40], axis=1)
    >>> fig = plot_tracking({"circle": {"recorded": rec, "simulated": rec + 0.1}})
    >>> len(fig.axes)
    2
    """
    if not runs:
        raise CondyleError("Expected at least one run to plot.")
    parsed = {name: _run(name, run) for name, run in runs.items()}
    fig = new_figure(12, 0.5 + 4.5 * len(parsed))
    axes = fig.subplots(len(parsed), 2, squeeze=False, width_ratios=(1, 1.4))
    for row, (name, (rec, sim, errors, label, frame)) in enumerate(parsed.items()):
        project, (xlabel, ylabel) = plane_axes(rec)
        where = f"\nin {frame}" if frame else ""
        ax = axes[row, 0]
        ax.plot(*project(rec), color=TARGET_COLOR, lw=2.2, alpha=0.55, label="recorded")
        ax.plot(*project(sim), color=ELLIPTIC_COLOR, lw=1.0, marker=".", ms=2.5, label=label)
        ax.plot(*project(rec[:1]), marker="o", color=TARGET_COLOR, ls="", ms=5,
                label="first frame")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(f"({'abcdefgh'[2 * row]}) {name}: fingertip paths{where}", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
        ax = axes[row, 1]
        frames = np.arange(len(rec))
        for key, e in errors.items():
            ax.plot(frames, e, lw=1.0, color=_ERROR_COLORS.get(key),
                    label=f"{key}: mean {e.mean():.3g}, max {e.max():.3g} mm")
        ax.set_xlabel("frame of the run")
        ax.set_ylabel("error (mm)")
        ax.set_ylim(bottom=0)
        ax.set_title(f"({'abcdefgh'[2 * row + 1]}) {name}: distance from the recording",
                     fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    if title:
        fig.suptitle(title)
    return fig
