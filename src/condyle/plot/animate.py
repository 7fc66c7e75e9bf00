"""The finger following a path, as an animated GIF (matplotlib's animation and Pillow)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._progress import progress_bar
from .._validation import CondyleError, as_angles, as_points, as_positive
from ..finger import Finger
from ..tables import atomic_path
from .figure import BAD_COLOR, ELLIPTIC_COLOR, TARGET_COLOR, label_3d, new_figure, set_equal_3d
from .finger import METACARPAL_SHOWN, FingerDrawing, finger_geometry

__all__ = ["ANIMATION_DPI", "ANIMATION_TICKS", "DEFAULT_FPS", "MAX_FRAMES", "animate_finger",
           "gif_frames", "pose_label"]

#: Frames per second of the GIF by default.
DEFAULT_FPS = 20
#: Most frames written: longer paths are subsampled evenly (a GIF of 600 3-D frames is
#: slow to render and large, and adds nothing to the picture).
MAX_FRAMES = 120
#: Resolution of the animation's frames, dots per inch (kept small: a GIF holds every frame).
ANIMATION_DPI = 80
#: Font sizes of the animation, points: a GIF is small, and 8-point ticks at 64-80 dpi are
#: a few pixels high.
TICK_FONTSIZE = 11
TEXT_FONTSIZE = 12
#: Ticks per 3-D axis in the animation (fewer than a figure's: larger labels need room).
ANIMATION_TICKS = 4


def gif_frames(path, n, fps, max_frames):
    """An animation's GIF file, its rate and which of ``n`` poses it draws.

    Parameters
    ----------
    path : str or Path
        The output, which must be named ``*.gif``.
    n : int
        Poses of the motion.
    fps, max_frames : int
        Frames per second; at most this many frames, the poses subsampled evenly.

    Returns
    -------
    path : Path
    fps : int
    frames : ndarray of int, shape (m,)
        The poses drawn, ascending, the first and the last kept (``m <= max_frames``).

    Examples
    --------
    >>> path, fps, frames = gif_frames("flex.gif", 7, 20, 4)
    >>> path.name, fps, frames
    ('flex.gif', 20, array([0, 2, 4, 6]))
    """
    fps = int(as_positive(fps, "fps"))
    max_frames = int(as_positive(max_frames, "max_frames"))
    if fps < 1 or max_frames < 1:
        raise CondyleError("Expected `fps` and `max_frames` to be at least 1.")
    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise CondyleError(f"{path}: the animation is written as a GIF; name it *.gif.")
    return path, fps, np.unique(np.linspace(0, n - 1, min(n, max_frames)).round().astype(int))


def pose_label(theta):
    """The title's text for a pose ``(4,)`` rad: whole degrees, never "-0".

    Examples
    --------
    >>> pose_label(np.radians([-0.4, 10.2, -12.6, 3.0]))
    'θ = (0, 10, -13, 3)°'
    """
    # round() gives -0.0 for small negative angles; adding 0 turns it into 0.
    deg = np.round(np.degrees(np.asarray(theta, dtype=float))) + 0.0
    return "\u03b8 = (" + ", ".join(f"{v:.0f}" for v in deg) + ")\u00b0"


def animate_finger(finger, theta, path, *, targets=None, reached=None, fps=DEFAULT_FPS,
                   max_frames=MAX_FRAMES, title=None, elev=18.0, azim=-62.0,
                   dpi=ANIMATION_DPI, progress=False):
    """Write a GIF of the finger moving through the poses ``theta``.

    The finger is drawn as in :func:`~condyle.plot.plot_finger` (bones,
    ellipses, contact points); its fingertip leaves a trace, drawn over the
    desired path when ``targets`` are given. The file is written whole or not
    at all.

    Parameters
    ----------
    finger : Finger
        The finger.
    theta : array_like, shape (n, 4)
        Poses along the path, rad.
    path : str or Path
        The output ``.gif``.
    targets : array_like, shape (n, 3), optional
        The desired fingertip path, mm.
    reached : array_like of bool, shape (n,), optional
        Whether each pose reached its target; the others are marked.
    fps : int
        Frames per second.
    max_frames : int
        At most this many frames (poses are subsampled evenly, the last kept).
    title : str, optional
        Title over the axes.
    elev, azim : float
        View angles, degrees.
    dpi : int
        Resolution of each frame.
    progress : bool
        A progress bar on stderr (tqdm), one step per frame and one for
        writing the file, so it finishes when the GIF is written.

    Returns
    -------
    Path
        The GIF written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = Finger.paper()
    >>> theta = f.couple(0.0, np.linspace(0.0, 1.0, 6), 0.5)
    >>> out = animate_finger(f, theta, pathlib.Path(tempfile.mkdtemp()) / "flex.gif", fps=5)
    >>> from PIL import Image
    >>> Image.open(out).n_frames
    6
    """
    if not isinstance(finger, Finger):
        raise CondyleError(f"Expected `finger` to be a Finger, got {type(finger).__name__}.")
    theta = as_angles(theta)
    if theta.ndim != 2 or theta.shape[0] < 1:
        raise CondyleError(f"Expected `theta` to have shape (n, 4), got {theta.shape}.")
    n = theta.shape[0]
    if targets is not None:
        targets = as_points(targets, "targets")
        if targets.shape != (n, 3):
            raise CondyleError(f"Expected `targets` to have shape ({n}, 3), got {targets.shape}.")
    if reached is not None:
        reached = np.asarray(reached, dtype=bool)
        if reached.shape != (n,):
            raise CondyleError(f"Expected `reached` to have shape ({n},), got {reached.shape}.")
    path, fps, frames = gif_frames(path, n, fps, max_frames)
    from matplotlib.animation import PillowWriter

    tips = finger.fk(theta)
    # No layout engine: it would rerun on every frame, and the frame never changes.
    fig = new_figure(6.4, 6.0, dpi=dpi, layout=None)
    fig.subplots_adjust(left=0.02, right=0.95, bottom=0.04, top=0.93)
    ax = fig.add_subplot(projection="3d")
    if targets is not None:
        ax.plot(*targets.T, color=TARGET_COLOR, lw=2.0, alpha=0.4, label="desired path")
        if reached is not None and not reached.all():
            ax.plot(*targets[~reached].T, ls="", marker="x", color=BAD_COLOR, ms=4,
                    label="not reached")
    trace = ax.plot([], [], [], color=ELLIPTIC_COLOR, lw=1.2, label="fingertip")[0]
    drawing = FingerDrawing(ax, finger, theta[0], metacarpal=METACARPAL_SHOWN)
    # Frame the whole motion once, so the axes do not jump between frames.
    geometry = finger_geometry(finger, theta[frames])
    framing = [geometry["chain"].reshape(-1, 3), tips,
               np.array([[0.0, 0.0, -METACARPAL_SHOWN]])]
    framing += [e.reshape(-1, 3) for e in geometry["ellipses"].values()]
    if targets is not None:
        framing.append(targets)
    set_equal_3d(ax, np.concatenate(framing))
    ax.view_init(elev=elev, azim=azim)
    label_3d(ax, nticks=ANIMATION_TICKS, fontsize=TICK_FONTSIZE)
    ax.legend(loc="upper left", fontsize=TICK_FONTSIZE - 1)
    heading = ax.set_title(title or "", fontsize=TEXT_FONTSIZE)

    def draw(k):
        i = frames[k]
        drawing.update(theta[i])
        trace.set_data_3d(tips[: i + 1, 0], tips[: i + 1, 1], tips[: i + 1, 2])
        prefix = f"{title}: " if title else ""
        heading.set_text(f"{prefix}point {i + 1}/{n}, {pose_label(theta[i])}")

    # PillowWriter writes to a file name. Driving the writer directly (not
    # FuncAnimation) draws each frame once, not twice.
    # One step per frame and a last one for encoding and writing the GIF.
    with atomic_path(path) as tmp, progress_bar(progress, len(frames) + 1,
                                                desc=f"animate {path.name}",
                                                unit="frame") as bar:
        writer = PillowWriter(fps=fps)
        with writer.saving(fig, tmp, dpi):
            for k in range(len(frames)):
                draw(k)
                writer.grab_frame()
                bar.update(1)
        bar.update(1)
    return path

