"""A recording's raw markers: their paths in 3-D and their coordinates over time."""

from __future__ import annotations

import numpy as np

from ..errors import CondyleError
from .figure import new_figure, set_equal_3d

__all__ = ["plot_recording"]

#: More markers than this share a colour map and leave the legend out (it would cover the plot).
LEGEND_MAX = 24


def _selected(rec, markers):
    if markers is None:
        return list(range(rec.n_markers))
    names = [markers] if isinstance(markers, str) else list(markers)
    if not names:
        raise CondyleError("Expected at least one marker name, got none.")
    return [rec.index(name) for name in names]


def plot_recording(rec, *, markers=None, title=None):
    """A recording's markers as recorded: each one's path in 3-D, and x, y, z over time.

    Nothing is fitted or filled in: a marker not seen in a frame leaves a gap
    in its line.

    Parameters
    ----------
    rec : Recording
        As :func:`condyle.io.read_recording` returns it (mm).
    markers : sequence of str, optional
        The markers to draw, by name (default all).
    title : str, optional
        The figure's title (default the file's name and format).

    Returns
    -------
    matplotlib.figure.Figure
        Left: the paths in 3-D (the file's own axes, mm, equal scales); right:
        x, y and z (mm) against time (s, where the file has a rate or times)
        or frame number.

    Raises
    ------
    CondyleError
        ``rec`` not a Recording, an unknown marker name, or no marker seen in
        any frame.
    """
    from ..io import Recording  # lazy: io: 14 more modules, loaded only when this runs

    if not isinstance(rec, Recording):
        raise CondyleError(f"Expected a Recording, got {type(rec).__name__}.")
    cols = _selected(rec, markers)
    xyz = rec.markers[:, cols]
    if not np.isfinite(xyz).any():
        raise CondyleError("No marker of the recording is seen in any frame: nothing to draw.")
    if rec.times is not None:
        t, t_label = rec.times, "time (s)"
    elif rec.rate:
        t, t_label = (rec.frame_numbers - rec.frame_numbers[0]) / rec.rate, "time (s)"
    else:
        t, t_label = rec.frame_numbers, "frame"
    fig = new_figure(12.0, 6.5)
    grid = fig.add_gridspec(3, 2, width_ratios=(1.1, 1.0))
    ax3 = fig.add_subplot(grid[:, 0], projection="3d")
    axes = [fig.add_subplot(grid[k, 1]) for k in range(3)]
    from matplotlib import colormaps

    cmap = colormaps["tab20" if len(cols) <= 20 else "viridis"]
    for i, col in enumerate(cols):
        colour = cmap(i % 20) if len(cols) <= 20 else cmap(i / max(len(cols) - 1, 1))
        path = xyz[:, i]
        ax3.plot(path[:, 0], path[:, 1], path[:, 2], lw=0.8, color=colour,
                 label=rec.names[col])
        for k, ax in enumerate(axes):
            ax.plot(t, path[:, k], lw=0.8, color=colour)
    set_equal_3d(ax3, xyz)
    ax3.set_xlabel("x (mm)")
    ax3.set_ylabel("y (mm)")
    ax3.set_zlabel("z (mm)")
    ax3.tick_params(labelsize=7)
    if len(cols) <= LEGEND_MAX:
        ax3.legend(fontsize=6, loc="upper left", ncol=2, frameon=False)
    for k, ax in enumerate(axes):
        ax.set_ylabel(f"{'xyz'[k]} (mm)", fontsize=8)
        ax.tick_params(labelsize=7)
        if k < 2:
            ax.tick_params(labelbottom=False)
    axes[-1].set_xlabel(t_label, fontsize=8)
    name = rec.path.rsplit("/", 1)[-1] if rec.path else "recording"
    seen = float(np.isfinite(xyz[..., 0]).mean())
    fig.suptitle(title or f"{name} ({rec.format or 'markers'}): {len(cols)} markers, "
                 f"{rec.n_frames} frames, {100 * seen:.1f}% of points seen", fontsize=10)
    return fig
