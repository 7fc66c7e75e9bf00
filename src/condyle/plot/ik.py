"""Inverse kinematics along a path: desired against achieved, error, joint angles (Figs. 7-8)."""

from __future__ import annotations

import numpy as np

from .._validation import CondyleError, as_angles, as_points
from .figure import BAD_COLOR, ELLIPTIC_COLOR, TARGET_COLOR, new_figure, plane_axes

__all__ = ["not_reached_runs", "plot_ik", "tip_errors"]

#: Errors below this (mm) are drawn on a log scale: a root finder's are ~1e-12.
LOG_SCALE_BELOW = 1e-3
#: Floor of the log scale, mm (an exact zero error has no logarithm).
ERROR_FLOOR = 1e-16
#: Opacity of the band behind the joint angles of targets not reached.
NOT_REACHED_ALPHA = 0.18
_ANGLE_NAMES = ("\u03b81 MCP Ad/Ab", "\u03b82 MCP F/E", "\u03b83 PIP F/E", "\u03b84 DIP F/E")


def tip_errors(targets, tips):
    """Distance of each achieved tip from its target, ``(n,)`` mm.

    Examples
    --------
    >>> tip_errors([[0, 0, 0], [1, 1, 1]], [[3, 4, 0], [1, 1, 1]])
    array([5., 0.])
    """
    targets = as_points(targets, "targets")
    tips = as_points(tips, "tips")
    if targets.shape != tips.shape:
        raise CondyleError(
            f"Expected `tips` to have the shape of `targets` {targets.shape}, got {tips.shape}."
        )
    return np.linalg.norm(tips - targets, axis=-1)


def _solution(value, n, label):
    if not isinstance(value, tuple | list) or len(value) not in (2, 3):
        raise CondyleError(
            f"Expected solution {label!r} to be (theta, tips) or (theta, tips, reached)."
        )
    theta = as_angles(value[0], f"{label}.theta")
    tips = as_points(value[1], f"{label}.tips")
    reached = (np.ones(n, dtype=bool) if len(value) == 2 or value[2] is None
               else np.asarray(value[2], dtype=bool))
    if theta.shape != (n, 4) or tips.shape != (n, 3) or reached.shape != (n,):
        raise CondyleError(
            f"Expected solution {label!r} to hold theta ({n}, 4), tips ({n}, 3) and reached "
            f"({n},), got {theta.shape}, {tips.shape} and {reached.shape}."
        )
    return theta, tips, reached


def not_reached_runs(reached):
    """First and last index of each run of consecutive targets not reached.

    Examples
    --------
    >>> not_reached_runs([True, False, False, True, False])
    [(1, 2), (4, 4)]
    """
    bad = ~np.asarray(reached, dtype=bool)
    edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


def _shade_not_reached(ax, reached):
    """One solid band per run of targets not reached, one legend entry for all."""
    runs = not_reached_runs(reached)
    count = int(np.count_nonzero(~np.asarray(reached)))
    for k, (first, last) in enumerate(runs):
        # Half a point either side, so that a single point is a visible band.
        ax.axvspan(first - 0.5, last + 0.5, color=BAD_COLOR, alpha=NOT_REACHED_ALPHA, lw=0,
                   label=f"not reached ({count})" if k == 0 else None)


def plot_ik(targets, solutions, *, title=None):
    """IK of a path by several methods, one column per method.

    Rows: (1) the desired path and the achieved fingertips, drawn in the
    path's plane, points not reached marked with a red cross; (2) each
    point's fingertip error (log scale when the errors are tiny, as a root
    finder's are); (3) the joint angles along the path, with a shaded band
    (and a legend entry) over the points not reached.

    Parameters
    ----------
    targets : array_like, shape (n, 3)
        Desired fingertip positions, mm.
    solutions : dict
        Method name -> ``(theta, tips)`` or ``(theta, tips, reached)``:
        joint angles (n, 4) rad, the fingertips they give (n, 3) mm, and
        whether the method reached each target (n,) bool.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        ``550 * len(solutions) + 50`` x 1000 pixels at the default dpi.

    Examples
    --------
    >>> from condyle import Finger
    >>> f = Finger.paper()
    >>> theta = f.couple(0.0, np.linspace(0.2, 0.8, 20), 0.7)
    >>> tips = f.fk(theta)
    >>> fig = plot_ik(tips, {"exact": (theta, tips)})
    >>> len(fig.axes)
    3
    """
    targets = as_points(targets, "targets")
    if targets.ndim != 2:
        raise CondyleError(f"Expected `targets` to have shape (n, 3), got {targets.shape}.")
    if not solutions:
        raise CondyleError("Expected at least one solution to plot.")
    n = targets.shape[0]
    sols = {label: _solution(value, n, label) for label, value in solutions.items()}
    project, (xlabel, ylabel) = plane_axes(targets)
    fig = new_figure(0.5 + 5.5 * len(sols), 10)
    axes = fig.subplots(3, len(sols), squeeze=False, height_ratios=(1.3, 1, 1))
    index = np.arange(n)
    for col, (label, (theta, tips, reached)) in enumerate(sols.items()):
        err = tip_errors(targets, tips)
        ax = axes[0, col]
        ax.plot(*project(targets), color=TARGET_COLOR, lw=2.5, alpha=0.5, label="desired")
        ax.plot(*project(tips), color=ELLIPTIC_COLOR, lw=1.0, marker=".", ms=2.5,
                label="achieved (FK of the IK)")
        if not reached.all():
            ax.plot(*project(targets[~reached]), ls="", marker="x", color=BAD_COLOR, ms=5,
                    label=f"not reached ({int((~reached).sum())})")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(f"{label}\nmax error {err.max():.3g} mm, mean {err.mean():.3g} mm",
                     fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")

        ax = axes[1, col]
        log = float(err.min()) < LOG_SCALE_BELOW
        shown = np.maximum(err, ERROR_FLOOR) if log else err
        ax.plot(index, shown, color=ELLIPTIC_COLOR, lw=1.0)
        if not reached.all():
            ax.plot(index[~reached], shown[~reached], ls="", marker="x", color=BAD_COLOR, ms=4,
                    label="not reached")
            ax.legend(fontsize=8)
        if log:
            ax.set_yscale("log")
        ax.set_xlabel("point along the path")
        ax.set_ylabel("fingertip error (mm)" + (", log scale" if log else ""))
        ax.grid(alpha=0.3)

        ax = axes[2, col]
        for k in range(4):
            ax.plot(index, np.degrees(theta[:, k]), lw=1.2, label=_ANGLE_NAMES[k])
        _shade_not_reached(ax, reached)
        ax.set_xlabel("point along the path")
        ax.set_ylabel("joint angle (degrees)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncols=2, loc="best")
    if title:
        fig.suptitle(title)
    return fig
