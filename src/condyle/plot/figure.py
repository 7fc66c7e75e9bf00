"""Figure plumbing shared by the plot modules: matplotlib loaded lazily, Agg only.

No module of :mod:`condyle.plot` imports matplotlib at import time; each
figure function calls :func:`new_figure`, which builds a bare
:class:`matplotlib.figure.Figure` on an Agg canvas. Nothing goes through
``pyplot``, so no global state, no GUI backend and no figure left open.

Public so that what saves a figure (the report) imports :func:`save_figure` from here,
not through the package, which loads every figure module; the package re-exports it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import CondyleError
from ..tables import atomic_write

__all__ = ["DPI", "label_3d", "new_figure", "plane_axes", "save_figure", "set_equal_3d"]

#: Resolution of saved figures, dots per inch (modest: the report embeds them).
DPI = 100
#: Colours: condyle's elliptic finger, the circular one, targets, failures.
ELLIPTIC_COLOR = "#1f5fa8"
CIRCULAR_COLOR = "#d9731a"
TARGET_COLOR = "#444444"
BAD_COLOR = "#c0162c"
#: Formats :func:`save_figure` writes, by file suffix.
_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}


def new_figure(width, height, *, dpi=DPI, layout="constrained"):
    """A matplotlib figure of ``width`` x ``height`` inches on an Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=dpi, layout=layout, facecolor="white")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path, *, dpi=DPI):
    """Write ``fig`` to ``path`` (.png, .svg or .pdf) atomically; return the path.

    The image is ``figsize * dpi`` pixels exactly (no tight bounding box), so
    its size is known in advance.
    """
    path = Path(path)
    fmt = _FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise CondyleError(
            f"{path}: unknown figure format {path.suffix!r}; use one of {', '.join(_FORMATS)}."
        )
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format=fmt, dpi=dpi, facecolor="white")
    return path


def set_equal_3d(ax, points, *, margin=0.08):
    """Give a 3-D axes equal scales on x, y and z, framing ``points`` (..., 3) mm."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    half = max(float(np.max(hi - lo)) / 2 * (1 + margin), 1.0)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))


def label_3d(ax, unit="mm", nticks=5, fontsize=8):
    """Label a 3-D axes with frame 0's axes and their unit, with few ticks.

    ``fontsize`` (points) is the ticks'; the axis labels are a point larger.
    """
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(nticks))
    ax.tick_params(labelsize=fontsize)
    ax.set_xlabel(f"x ({unit})", fontsize=fontsize + 1)
    ax.set_ylabel(f"y, to palm ({unit})", fontsize=fontsize + 1)
    ax.set_zlabel(f"z, along metacarpal ({unit})", fontsize=fontsize + 1)


def plane_axes(points):
    """Two axes to draw a path ``(n, 3)`` mm on: the plane it lies in.

    A path in a coordinate plane (the paper's heart lies in y = 60, its circle
    in z = 40) is drawn on those two coordinates; any other on its two
    principal directions through its mean.

    Returns
    -------
    project : callable
        Maps points ``(m, 3)`` to ``(u, v)``, two arrays ``(m,)`` mm.
    labels : (str, str)
        Axis labels with units.

    Examples
    --------
    >>> t = np.linspace(0, 2 * np.pi, 50)
    >>> project, labels = plane_axes(np.stack([np.cos(t), 0 * t + 60, np.sin(t)], axis=1))
    >>> labels
    ('x (mm)', 'z (mm)')
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    spread = np.ptp(pts, axis=0) if len(pts) else np.ones(3)
    flat = np.flatnonzero(spread <= 1e-6 * max(float(spread.max()), 1e-12))
    if len(flat) >= 1:
        keep = [k for k in range(3) if k != flat[0]]

        def project(p):
            p = np.asarray(p, dtype=float).reshape(-1, 3)
            return p[:, keep[0]], p[:, keep[1]]

        return project, tuple(f"{'xyz'[k]} (mm)" for k in keep)
    mean = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - mean, full_matrices=False)
    basis = vt[:2]

    def project(p):
        q = (np.asarray(p, dtype=float).reshape(-1, 3) - mean) @ basis.T
        return q[:, 0], q[:, 1]

    return project, ("first principal direction (mm)", "second principal direction (mm)")

