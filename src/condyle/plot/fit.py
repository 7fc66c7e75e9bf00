"""A planar joint fit: the data, the fitted circle and ellipses, and their errors (Fig. 10)."""

from __future__ import annotations

import numpy as np

from .._validation import CondyleError, as_finite_array, as_positive
from .figure import TARGET_COLOR, label_3d, new_figure, set_equal_3d

__all__ = ["plot_joint_fit"]

_COLORS = ("#d9731a", "#1f5fa8", "#2a9d4b", "#8e44ad", "#7f7f7f")
#: Extra sweep (rad) of a fitted model's arc beyond the data it spans.
ARC_MARGIN = np.radians(8.0)


def _model(value, label):
    try:
        a, b = value
    except (TypeError, ValueError):
        raise CondyleError(
            f"Expected model {label!r} to be its semi-axes (a, b) in mm."
        ) from None
    return as_positive(a, f"{label}.a"), as_positive(b, f"{label}.b")


def _fitted(value, label):
    """``(centre (2,), (a, b))`` of a model with its own centre: a pair or a fit result."""
    if hasattr(value, "centre") and hasattr(value, "axes"):
        centre, axes = value.centre, value.axes
    else:
        try:
            centre, axes = value
        except (TypeError, ValueError):
            raise CondyleError(
                f"Expected fitted model {label!r} to be (centre, (a, b)) in mm, or a fit "
                "with `centre` and `axes`."
            ) from None
    centre = as_finite_array(centre, f"{label}.centre", last=(2,))
    return tuple(float(v) for v in centre), _model(axes, label)


def _arc_about(points, centre, margin=ARC_MARGIN):
    """Angles (rad) that sweep the points as seen from ``centre``, with a margin."""
    ang = np.arctan2(points[:, 1] - centre[1], points[:, 0] - centre[0])
    mid = np.arctan2(np.mean(np.sin(ang)), np.mean(np.cos(ang)))
    rel = np.angle(np.exp(1j * (ang - mid)))
    return mid + np.linspace(rel.min() - margin, rel.max() + margin, 181)


def _draw_raw(ax, raw):
    """The motion in 3-D, with its shadow on the x-y plane the 2-D panel keeps."""
    set_equal_3d(ax, raw)
    floor = ax.get_zlim()[0]
    ax.plot(raw[:, 0], raw[:, 1], np.full(len(raw), floor), color="#aaaaaa", lw=0.6,
            label="its shadow on x-y (what the 2-D fit uses)")
    ax.plot(raw[:, 0], raw[:, 1], raw[:, 2], color=TARGET_COLOR, lw=0.7,
            label=f"recorded motion ({len(raw)} frames)")
    label_3d(ax)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.set_box_aspect((1, 1, 1), zoom=0.85)
    ax.legend(fontsize=8, loc="upper left")


def plot_joint_fit(points, models, errors=None, *, centre=(0.0, 0.0), fitted=None, raw=None,
                   title=None, xlabel="x (mm)", ylabel="y (mm)"):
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
        errors the figure has a panel of errors against the point's index,
        and the legend quotes each model's mean squared error.
    centre : (float, float)
        The centre of rotation, mm.
    fitted : dict, optional
        Label -> a model with its own centre: ``(centre, (a, b))`` mm, or a
        fit result with ``centre`` and ``axes`` (e.g. a circle fitted with
        ``centre=None``). Drawn dashed over the arc the data spans, with its
        centre marked.
    raw : array_like, shape (m, 3), optional
        The motion before it was flattened to the plane, mm: drawn in a 3-D
        panel with its shadow on the x-y plane.
    title : str, optional
        Figure title.
    xlabel, ylabel : str
        Axis labels (with units).

    Returns
    -------
    matplotlib.figure.Figure
        650 x 550 pixels per panel at the default dpi: (a) the data and fits,
        then (b) the errors and (c) the 3-D motion when given; with all
        three, a 2 x 2 grid (1300 x 1100) whose fourth cell is (a)'s legend.

    Examples
    --------
    >>> t = np.linspace(0.2, 2.5, 40)
    >>> pts = np.stack([10 * np.cos(t), 6 * np.sin(t)], axis=1)
    >>> fig = plot_joint_fit(pts, {"ellipse": (10, 6)}, fitted={"circle": ((0, -4), (9, 9))})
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
    fitted = {label: _fitted(v, label) for label, v in (fitted or {}).items()}
    errs = {label: _errors(e, label, len(points)) for label, e in (errors or {}).items()}
    if raw is not None:
        raw = as_finite_array(raw, "raw", last=(3,))
        if raw.ndim != 2:
            raise CondyleError(f"Expected `raw` to have shape (m, 3), got {raw.shape}.")
    n_panels = 1 + bool(errs) + (raw is not None)
    # Three panels go on a 2 x 2 grid, the fourth cell holding the fits' long legend.
    rows, cols = (2, 2) if n_panels == 3 else (1, n_panels)
    fig = new_figure(6.5 * cols, 5.5 * rows)
    spec = fig.add_gridspec(rows, cols)
    cells = [spec[k // cols, k % cols] for k in range(rows * cols)]
    colors = dict(zip([*models, *fitted], _COLORS * 2, strict=False))
    ax = fig.add_subplot(cells[0])
    _draw_fits(ax, points, (cx, cy), models, fitted, colors, xlabel, ylabel)
    if n_panels == 3:
        key = fig.add_subplot(cells[3])
        key.axis("off")
        key.legend(*ax.get_legend_handles_labels(), loc="center", fontsize=10,
                   title="(a) data and fits")
    else:
        ax.legend(fontsize=8, loc="best")
    if errs:
        _draw_errors(fig.add_subplot(cells[1]), errs, colors)
    if raw is not None:
        ax = fig.add_subplot(cells[n_panels - 1], projection="3d")
        _draw_raw(ax, raw)
        ax.set_title(f"({'abc'[n_panels - 1]}) the motion in 3-D")
    if title:
        fig.suptitle(title)
    return fig


def _errors(e, label, n):
    e = as_finite_array(e, f"errors[{label!r}]")
    if e.shape != (n,):
        raise CondyleError(f"Expected `errors[{label!r}]` to have shape ({n},), got {e.shape}.")
    return e


def _draw_fits(ax, points, centre, models, fitted, colors, xlabel, ylabel):
    cx, cy = centre
    ax.plot(points[:, 0], points[:, 1], ls="", marker=".", ms=2.5, color=TARGET_COLOR,
            alpha=0.6, label=f"data ({len(points)} points)")
    # The half plane of the data: the paper folds each point's angle into [0, pi).
    lower = np.median(points[:, 1]) < cy
    s = np.linspace(np.pi, 2 * np.pi, 181) if lower else np.linspace(0.0, np.pi, 181)
    for label, (a, b) in models.items():
        size = f"r = {a:.2f} mm" if a == b else f"a = {a:.2f}, b = {b:.2f} mm"
        ax.plot(cx + a * np.cos(s), cy + b * np.sin(s), color=colors[label], lw=1.6,
                label=f"{label} ({size})")
    ax.plot([cx], [cy], marker="+", color="k", ms=10, ls="", label="centre of rotation")
    for label, ((fx, fy), (a, b)) in fitted.items():
        arc = _arc_about(points, (fx, fy))
        size = f"r = {a:.2f} mm" if a == b else f"a = {a:.2f}, b = {b:.2f} mm"
        ax.plot(fx + a * np.cos(arc), fy + b * np.sin(arc), color=colors[label], lw=1.8,
                ls="--", label=f"{label} ({size}, centre ({fx:.1f}, {fy:.1f}) mm)")
        ax.plot([fx], [fy], marker="x", color=colors[label], ms=9, mew=2, ls="")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title("(a) data and fits")
    ax.grid(alpha=0.3)


def _draw_errors(ax, errs, colors):
    for label, e in errs.items():
        ax.plot(np.arange(len(e)), e, lw=0.9, color=colors.get(label, "k"),
                label=f"{label}: MSE {np.mean(e ** 2):.4f}")
    ax.set_xlabel("point")
    ax.set_ylabel("relative error (distance / model radius)")
    ax.set_title("(b) each point's error")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
