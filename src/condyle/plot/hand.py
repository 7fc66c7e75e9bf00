"""The hand in 3-D (bones, joint ellipses, markers, the fitted model) and its animation."""

from __future__ import annotations

import numpy as np

from .._validation import CondyleError, as_finite_array
from ..tables import atomic_path
from .animate import ANIMATION_DPI, ANIMATION_TICKS, DEFAULT_FPS, MAX_FRAMES, gif_frames
from .figure import (
    BAD_COLOR,
    ELLIPTIC_COLOR,
    TARGET_COLOR,
    label_3d,
    new_figure,
    save_figure,
    set_equal_3d,
)

__all__ = ["animate_hand", "hand_lines", "plot_hand"]

#: Points per joint ellipse drawn.
ELLIPSE_POINTS = 48
# The ellipses drawn: (frame of the ellipse's centre, joint attribute, plane) per digit.
_FINGER_ELLIPSES = (("mcp_centre", "mcp"), ("pip_centre", "pip"), ("dip_centre", "dip"))


def _digit_chains(hand, q):
    """Per digit, its landmarks from the wrist ``(..., 5, 3)`` (wrist, four joints to the tip)."""
    lm = hand.landmarks(q)
    return [np.concatenate([lm[..., :1, :], lm[..., 1 + 4 * d: 5 + 4 * d, :]], axis=-2)
            for d in range(5)]


def _ellipses(hand, q):
    """The flexion joints' ellipses ``(k, ELLIPSE_POINTS, 3)`` in the hand frame, one pose."""
    # lazy: hand loads numba's compiled kernels, scipy, only when this runs
    from ..hand.points import FINGER_NAMES, HAND_FRAME_NAMES

    t = np.linspace(0.0, 2 * np.pi, ELLIPSE_POINTS)
    F = hand.frames(q)
    out = []
    for name, finger in zip(FINGER_NAMES, hand.fingers, strict=True):
        for frame, attr in _FINGER_ELLIPSES:
            j = getattr(finger, attr)
            local = np.stack([0 * t, j.across * np.sin(t), j.along * np.cos(t), 1 + 0 * t], -1)
            T = F[HAND_FRAME_NAMES.index(f"{name}:{frame}")]
            out.append((local @ T.T)[:, :3])
    for frame, j in (("thumb:mcp_centre", hand.thumb.mcp), ("thumb:ip_centre", hand.thumb.ip)):
        local = np.stack([0 * t, j.across * np.sin(t), j.along * np.cos(t), 1 + 0 * t], -1)
        out.append((local @ F[HAND_FRAME_NAMES.index(frame)].T)[:, :3])
    return np.array(out)


def hand_lines(hand, q):
    """What :func:`plot_hand` draws for one state: ``{"bones": [(5, 3)...], "palm": (6, 3),
    "ellipses": (k, n, 3)}`` in the hand frame, mm."""
    q = as_finite_array(q, "q", last=(21,))
    if q.ndim != 1:
        raise CondyleError(f"Expected `q` to have shape (21,), got {q.shape}.")
    chains = _digit_chains(hand, q)
    palm = np.array([chains[d][1] for d in (0, 1, 2, 3, 4)] + [chains[0][0]])
    return {"bones": chains, "palm": palm, "ellipses": _ellipses(hand, q)}


def _draw(ax, hand, q, markers=None, model=None, color=ELLIPTIC_COLOR):
    lines = hand_lines(hand, q)
    artists = []
    for chain in lines["bones"]:
        artists += ax.plot(*chain.T, color=color, lw=2.0, marker="o", ms=3)
    artists += ax.plot(*lines["palm"].T, color=color, lw=0.8, alpha=0.5)
    for e in lines["ellipses"]:
        artists += ax.plot(*e.T, color=color, lw=0.6, alpha=0.7)
    if markers is not None:
        artists += ax.plot(*markers.T, ls="", marker="o", color=TARGET_COLOR, ms=5,
                           label="markers")
    if model is not None:
        artists += ax.plot(*model.T, ls="", marker="x", color=BAD_COLOR, ms=5,
                           label="model's markers")
    return lines, artists


def plot_hand(hand, q, *, markers=None, model=None, path=None, title=None, elev=20.0,
              azim=-60.0):
    """A 3-D figure of the hand: bones, the flexion joints' ellipses, markers and model.

    Parameters
    ----------
    hand : Hand
    q : array_like, shape (21,)
        The state, rad.
    markers, model : array_like, shape (k, 3), optional
        Recorded markers and the model's, in the hand frame, mm.
    path : str or Path, optional
        Write the figure there (.png, .svg or .pdf), atomically.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from condyle.hand import Hand
    >>> fig = plot_hand(Hand.from_anthropometry(190, 85), np.full(21, 0.3))
    >>> len(fig.axes)
    1
    """
    # lazy: hand loads numba's compiled kernels, scipy, only when this runs
    from ..hand.model import Hand

    if not isinstance(hand, Hand):
        raise CondyleError(f"Expected `hand` to be a Hand, got {type(hand).__name__}.")
    markers = None if markers is None else as_finite_array(markers, "markers", last=(3,))
    model = None if model is None else as_finite_array(model, "model", last=(3,))
    fig = new_figure(6.4, 6.0)
    ax = fig.add_subplot(projection="3d")
    lines, _ = _draw(ax, hand, q, markers, model)
    pts = [np.concatenate(lines["bones"]), lines["ellipses"].reshape(-1, 3)]
    pts += [p for p in (markers, model) if p is not None]
    set_equal_3d(ax, np.concatenate(pts))
    label_3d(ax)
    ax.view_init(elev=elev, azim=azim)
    ax.set_title(title or "hand (hand frame: +z along the middle metacarpal, +y palmar)")
    if markers is not None or model is not None:
        ax.legend(loc="upper left", fontsize=8)
    if path is not None:
        save_figure(fig, path)
    return fig


def animate_hand(hand, q, path, *, markers=None, model=None, fps=DEFAULT_FPS,
                 max_frames=MAX_FRAMES, dpi=ANIMATION_DPI, title=None):
    """Write a GIF of the hand through the states ``q (n, 21)``, written whole or not at all.

    ``markers`` and ``model`` ``(n, k, 3)`` mm (NaN where unseen) are drawn
    with each frame. Frames are subsampled evenly to at most ``max_frames``.
    """
    from matplotlib.animation import PillowWriter

    q = as_finite_array(q, "q", last=(21,))
    if q.ndim != 2 or q.shape[0] < 1:
        raise CondyleError(f"Expected `q` to have shape (n, 21), got {q.shape}.")
    n = q.shape[0]
    for name, arr in (("markers", markers), ("model", model)):
        if arr is not None and (np.ndim(arr) != 3 or np.shape(arr)[0] != n):
            raise CondyleError(f"Expected `{name}` to have shape ({n}, k, 3), got "
                               f"{np.shape(arr)}.")
    path, fps, frames = gif_frames(path, n, fps, max_frames)
    fig = new_figure(6.4, 6.0, dpi=dpi, layout=None)
    ax = fig.add_subplot(projection="3d")
    every = [hand.landmarks(q[frames]).reshape(-1, 3)]
    every += [np.asarray(a, float)[frames].reshape(-1, 3) for a in (markers, model)
              if a is not None]
    every = np.concatenate(every)
    bounds = every[np.all(np.isfinite(every), axis=1)]
    with atomic_path(path) as tmp:
        writer = PillowWriter(fps=fps)
        with writer.saving(fig, str(tmp), dpi):
            for i in frames:
                ax.cla()
                mk = None if markers is None else np.asarray(markers, float)[i]
                md = None if model is None else np.asarray(model, float)[i]
                _draw(ax, hand, q[i], mk, md)
                set_equal_3d(ax, bounds)
                label_3d(ax, nticks=ANIMATION_TICKS)
                ax.set_title(title or f"frame {i + 1} of {n}")
                writer.grab_frame()
    return path
