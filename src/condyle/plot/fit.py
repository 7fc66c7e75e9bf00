"""A planar joint fit: the data, the fitted circle and ellipses, and their errors (Fig. 10)."""

from __future__ import annotations

import numpy as np

from .._validation import CondyleError, as_finite_array, as_positive
from ._figure import TARGET_COLOR, new_figure

__all__ = ["plot_joint_fit"]

_COLORS = ("#d9731a", "#1f5fa8", "#2a9d4b", "#8e44ad", "#7f7f7f")


def _model(value, label):
    try:
        a, b = value
    except (TypeError, ValueError):
        raise CondyleError(
            f"Expected model {label!r} to be its semi-axes (a, b) in mm."
        ) from None
    return as_positive(a, f"{label}.a"), as_positive(b, f"{label}.b")


def plot_joint_fit(points, models, errors=None, *, centre=(0.0, 0.0), title=None,
                   xlabel="x (mm)", ylabel="y (mm)"):
    """Planar data with fitted circles and ellipses, and each point's error.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        The data in the plane of the joint, mm, relative to ``centre``'s frame.
    models : dict
        Label -> semi-axes ``(a, b)`` mm (on x and y; a circle has a == b),
        each centred at ``centre``.
    errors : dict, optional
        Label -> each point's error ``(n,)`` (dimensionless, as the paper's:
        distance to the model point over the model point's radius). With
        errors the figure has a second panel of errors against the point's
        index, and the legend quotes each model's mean squared error.
    centre : (float, float)
        The centre of rotation, mm.
    title : str, optional
        Figure title.
    xlabel, ylabel : str
        Axis labels (with units).

    Returns
    -------
    matplotlib.figure.Figure
        1300 x 550 pixels (one panel: 650 x 550) at the default dpi.

    Examples
    --------
    >>> t = np.linspace(0.2, 2.5, 40)
    >>> pts = np.stack([10 * np.cos(t), 6 * np.sin(t)], axis=1)
    >>> fig = plot_joint_fit(pts, {"ellipse": (10, 6), "circle": (8, 8)})
    >>> len(fig.axes)
    1
    """
    points = as_finite_array(points, "points", last=(2,))
    if points.ndim != 2:
        raise CondyleError(f"Expected `points` to have shape (n, 2), got {points.shape}.")
    if not models:
        raise CondyleError("Expected at least one model to draw.")
    cx, cy = (float(v) for v in as_finite_array(centre, "centre", last=(2,)))
    models = {label: _model(v, label) for label, v in models.items()}
    errs = {}
    for label, e in (errors or {}).items():
        e = as_finite_array(e, f"errors[{label!r}]")
        if e.shape != (points.shape[0],):
            raise CondyleError(
                f"Expected `errors[{label!r}]` to have shape ({points.shape[0]},), got {e.shape}."
            )
        errs[label] = e
    fig = new_figure(13 if errs else 6.5, 5.5)
    axes = fig.subplots(1, 2 if errs else 1, squeeze=False)[0]
    ax = axes[0]
    ax.plot(points[:, 0], points[:, 1], ls="", marker=".", ms=2.5, color=TARGET_COLOR,
            alpha=0.6, label=f"data ({len(points)} points)")
    # The half plane of the data: the paper folds each point's angle into [0, pi).
    lower = np.median(points[:, 1]) < cy
    s = np.linspace(np.pi, 2 * np.pi, 181) if lower else np.linspace(0.0, np.pi, 181)
    colors = dict(zip(models, _COLORS * 2, strict=False))
    for label, (a, b) in models.items():
        size = f"r = {a:.2f} mm" if a == b else f"a = {a:.2f}, b = {b:.2f} mm"
        ax.plot(cx + a * np.cos(s), cy + b * np.sin(s), color=colors[label], lw=1.6,
                label=f"{label} ({size})")
    ax.plot([cx], [cy], marker="+", color="k", ms=10, ls="", label="centre of rotation")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title("(a) data and fits")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    if errs:
        ax = axes[1]
        for label, e in errs.items():
            ax.plot(np.arange(len(e)), e, lw=0.9, color=colors.get(label, "k"),
                    label=f"{label}: MSE {np.mean(e ** 2):.4f}")
        ax.set_xlabel("point")
        ax.set_ylabel("relative error (distance / model radius)")
        ax.set_title("(b) each point's error")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig
