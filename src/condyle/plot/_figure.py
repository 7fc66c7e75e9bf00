"""Figure plumbing shared by the plot modules: matplotlib loaded lazily, Agg only.

No module of :mod:`condyle.plot` imports matplotlib at import time; each
figure function calls :func:`new_figure`, which builds a bare
:class:`matplotlib.figure.Figure` on an Agg canvas. Nothing goes through
``pyplot``, so no global state, no GUI backend and no figure left open.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._validation import CondyleError
from ..tables import atomic_write

__all__ = ["DPI", "new_figure", "save_figure", "set_equal_3d"]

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


def label_3d(ax, unit="mm", nticks=5):
    """Label a 3-D axes with frame 0's axes and their unit, with few ticks."""
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(nticks))
    ax.tick_params(labelsize=8)
    ax.set_xlabel(f"x ({unit})")
    ax.set_ylabel(f"y, to palm ({unit})")
    ax.set_zlabel(f"z, along metacarpal ({unit})")
