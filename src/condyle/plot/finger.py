"""The finger drawn in 3-D: bones, each joint's ellipse and contact point (paper Figs. 2-4).

The drawing follows the chain of :meth:`condyle.Finger.frames`. Each joint's
ellipse is drawn in its proximal frame, centred at that frame's origin: the
Ad/Ab ellipse (a1 on x, c1 on z) in frame 0, the MCP, PIP and DIP flexion
ellipses (across on y, along on z) at the MCP, PIP and DIP centres. The
distal frame sits on the ellipse at the contact point, which is where the
next bone starts; the bones are drawn thick, the short offsets from the
ellipse centres to the contact points thin.
"""

from __future__ import annotations

import numpy as np

from .._validation import CondyleError, as_angles
from ..finger import Finger
from .figure import (
    CIRCULAR_COLOR,
    ELLIPTIC_COLOR,
    label_3d,
    new_figure,
    set_equal_3d,
)

__all__ = ["FingerDrawing", "finger_geometry", "plot_finger"]

#: Points per drawn ellipse.
ELLIPSE_POINTS = 73
#: Frame indices (into FRAME_NAMES) of each joint's ellipse centre and of its contact point.
_ELLIPSE_FRAME = {"abduction": 0, "mcp": 2, "pip": 4, "dip": 6}
_CONTACT_FRAME = {"abduction": 1, "mcp": 3, "pip": 5, "dip": 7}
#: Bones as (start frame, end frame); the metacarpal is drawn from (0, 0, -L0).
_BONES = ((3, 4), (5, 6), (7, 8))
#: Length of metacarpal the pose figures draw, mm (the whole bone would dwarf the joints).
METACARPAL_SHOWN = 20.0


def finger_geometry(finger, theta):
    """Everything drawn for one pose, in frame 0 (mm).

    Parameters
    ----------
    finger : Finger
        The finger.
    theta : array_like, shape (..., 4)
        Joint angles, rad.

    Returns
    -------
    dict
        ``"chain"`` (..., 9, 3): the origins of the nine frames of
        :data:`condyle.FRAME_NAMES`; ``"metacarpal"`` (2, 3): its base and head;
        ``"ellipses"``: joint name -> (..., ELLIPSE_POINTS, 3) points of that
        joint's ellipse; ``"contacts"`` (..., 4, 3): the four contact points.

    Examples
    --------
    >>> g = finger_geometry(Finger.paper(), np.zeros(4))
    >>> g["chain"][-1]
    array([ 0.,  0., 89.])
    >>> float(np.ptp(g["ellipses"]["mcp"][:, 2]))   # the MCP circle's diameter, 2 * c2
    14.0
    """
    if not isinstance(finger, Finger):
        raise CondyleError(f"Expected `finger` to be a Finger, got {type(finger).__name__}.")
    theta = as_angles(theta)
    frames = finger.frames(theta)
    s = np.linspace(0.0, 2.0 * np.pi, ELLIPSE_POINTS)
    ellipses = {}
    for name, k in _ELLIPSE_FRAME.items():
        joint = getattr(finger, name)
        local = np.zeros((ELLIPSE_POINTS, 3))
        axis = 0 if joint.plane == "abduction" else 1
        local[:, axis] = joint.across * np.cos(s)
        local[:, 2] = joint.along * np.sin(s)
        R = frames[..., k, :3, :3]
        t = frames[..., k, :3, 3]
        ellipses[name] = np.einsum("...ij,mj->...mi", R, local) + t[..., None, :]
    chain = frames[..., :3, 3]
    contacts = chain[..., [_CONTACT_FRAME[n] for n in _ELLIPSE_FRAME], :]
    metacarpal = np.array([[0.0, 0.0, -finger.metacarpal], [0.0, 0.0, 0.0]])
    return {"chain": chain, "metacarpal": metacarpal, "ellipses": ellipses,
            "contacts": contacts}


class FingerDrawing:
    """A finger drawn on a 3-D axes, redrawn in place for a new pose.

    Parameters
    ----------
    ax : mpl_toolkits.mplot3d.axes3d.Axes3D
        The axes.
    finger : Finger
        The finger.
    theta : array_like, shape (4,)
        The first pose, rad.
    color : str
        Colour of bones and ellipses.
    label : str, optional
        Legend label (set on the bones).
    ellipses : bool
        Draw each joint's ellipse and contact point.
    metacarpal : bool or float
        Draw the metacarpal from (0, 0, -L0) to the MCP centre (True), not at
        all (False), or only its last so many mm (a number), which keeps a
        3-D view on the finger.

    Examples
    --------
    >>> from condyle.plot.figure import new_figure
    >>> ax = new_figure(4, 4).add_subplot(projection="3d")
    >>> drawing = FingerDrawing(ax, Finger.paper(), np.zeros(4))
    >>> drawing.update(np.radians([0, 30, 40, 10]))
    >>> drawing.tip.round(3)
    array([ 0.   , 69.962, 45.944])
    """

    def __init__(self, ax, finger, theta, *, color=ELLIPTIC_COLOR, label=None, ellipses=True,
                 metacarpal=True):
        self.ax = ax
        self.finger = finger
        self._show_ellipses = ellipses
        kw = {"color": color, "solid_capstyle": "round"}
        self._bones = [ax.plot([], [], [], lw=5, alpha=0.85, label=label if i == 0 else None,
                               **kw)[0] for i in range(len(_BONES))]
        self._offsets = ax.plot([], [], [], lw=1.2, **kw)[0]
        self._metacarpal_length = (finger.metacarpal if metacarpal is True
                                   else float(metacarpal or 0.0))
        self._metacarpal = (ax.plot([], [], [], lw=5, alpha=0.35, **kw)[0]
                            if self._metacarpal_length > 0 else None)
        self._ellipses = ({n: ax.plot([], [], [], lw=1.0, color=color)[0] for n in _ELLIPSE_FRAME}
                          if ellipses else {})
        self._contacts = (ax.plot([], [], [], ls="", marker="o", ms=3.5, color=color)[0]
                          if ellipses else None)
        self._tip = ax.plot([], [], [], ls="", marker="o", ms=6, mfc="white", mec=color,
                            mew=1.5)[0]
        self.update(theta)

    def update(self, theta):
        """Redraw the finger at angles ``theta`` (4,) rad."""
        theta = as_angles(theta)
        if theta.shape != (4,):
            raise CondyleError(f"Expected `theta` to have shape (4,), got {theta.shape}.")
        g = finger_geometry(self.finger, theta)
        chain = g["chain"]
        self.geometry = g
        self.tip = chain[-1]
        for line, (a, b) in zip(self._bones, _BONES, strict=True):
            _set3d(line, chain[[a, b]])
        # The thin path through every frame origin shows the joints' offsets.
        _set3d(self._offsets, chain)
        if self._metacarpal is not None:
            _set3d(self._metacarpal, [[0.0, 0.0, -self._metacarpal_length], [0.0, 0.0, 0.0]])
        for name, line in self._ellipses.items():
            _set3d(line, g["ellipses"][name])
        if self._contacts is not None:
            _set3d(self._contacts, g["contacts"])
        _set3d(self._tip, chain[-1:])

    def artists(self):
        """The matplotlib artists of the drawing (for animation blitting)."""
        out = [*self._bones, self._offsets, self._tip, *self._ellipses.values()]
        if self._metacarpal is not None:
            out.append(self._metacarpal)
        if self._contacts is not None:
            out.append(self._contacts)
        return out

    def points(self):
        """Every drawn point ``(n, 3)`` mm, for framing the axes."""
        g = self.geometry
        parts = [g["chain"], [[0.0, 0.0, -self._metacarpal_length]]]
        parts += list(g["ellipses"].values())
        return np.concatenate(parts, axis=0)


def _set3d(line, pts):
    pts = np.asarray(pts)
    line.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])


def _side_view(ax, finger, theta, color, label):
    """The finger in its flexion plane (frame 1's y-z plane), where the ellipses show."""
    g = finger_geometry(finger, theta)
    T1 = finger.frames(theta)[1]
    inv = np.linalg.inv(T1)

    def to_plane(p):
        p = np.asarray(p).reshape(-1, 3)
        q = p @ inv[:3, :3].T + inv[:3, 3]
        return q[:, 2], q[:, 1]

    chain = g["chain"]
    for i, (a, b) in enumerate(_BONES):
        ax.plot(*to_plane(chain[[a, b]]), lw=5, color=color, alpha=0.85, solid_capstyle="round",
                label=label if i == 0 else None)
    ax.plot(*to_plane(chain[1:]), lw=1.2, color=color)
    for name in ("mcp", "pip", "dip"):
        ax.plot(*to_plane(g["ellipses"][name]), lw=1.0, color=color)
        centre = chain[_ELLIPSE_FRAME[name]]
        ax.plot(*to_plane(centre), marker="+", color=color, ms=7, ls="")
    ax.plot(*to_plane(g["contacts"][1:]), ls="", marker="o", ms=3.5, color=color)
    ax.plot(*to_plane(chain[-1]), ls="", marker="o", ms=7, mfc="white", mec=color, mew=1.5)
    # The metacarpal lies in the flexion plane only when theta1 = 0; this is its projection.
    ax.plot(*to_plane([[0.0, 0.0, -METACARPAL_SHOWN], [0.0, 0.0, 0.0]]), lw=5, color=color,
            alpha=0.35, solid_capstyle="round")


def plot_finger(finger, theta, *, compare_circular=True, degrees=False, title=None,
                elev=18.0, azim=-62.0, metacarpal=METACARPAL_SHOWN):
    """The finger at one pose in 3-D and in its flexion plane, elliptic beside circular.

    The top row draws the finger in 3-D (frame 0, equal scales): bones, each
    joint's ellipse and contact point. The bottom row is the flexion plane
    (frame 1's y-z plane, where MCP, PIP and DIP move), with the ellipses'
    centres marked ``+``; with ``compare_circular`` both fingers are overlaid
    there, so the shift of the tip that the elliptic joints cause shows.

    Parameters
    ----------
    finger : Finger
        The finger (typically elliptic).
    theta : array_like, shape (4,)
        The pose, rad (degrees with ``degrees=True``).
    compare_circular : bool
        Also draw :meth:`Finger.circular` at the same pose, beside it.
    degrees : bool
        ``theta`` is in degrees.
    title : str, optional
        Figure title.
    elev, azim : float
        3-D view angles, degrees.
    metacarpal : bool or float
        How much of the metacarpal the 3-D views draw (see :class:`FingerDrawing`);
        by default its last 20 mm, which keeps the views on the finger.

    Returns
    -------
    matplotlib.figure.Figure
        1100 x 900 pixels at the default dpi.

    Examples
    --------
    >>> fig = plot_finger(Finger.paper_elliptic(), [10, 30, 40, 20], degrees=True)
    >>> len(fig.axes)   # two 3-D views and the flexion plane
    3
    """
    theta = as_angles(theta)
    if theta.shape != (4,):
        raise CondyleError(f"Expected `theta` to have shape (4,), got {theta.shape}.")
    if degrees:
        theta = np.radians(theta)
    fingers = [(finger, ELLIPTIC_COLOR,
                "elliptic joints" if not finger.is_circular else "circular joints")]
    if compare_circular:
        fingers.append((finger.circular(), CIRCULAR_COLOR, "circular joints (same bones)"))
    fig = new_figure(11, 9)
    grid = fig.add_gridspec(2, len(fingers), height_ratios=(1.25, 1))
    drawings = []
    for col, (f, color, label) in enumerate(fingers):
        ax = fig.add_subplot(grid[0, col], projection="3d")
        drawings.append(FingerDrawing(ax, f, theta, color=color, label=label,
                                      metacarpal=metacarpal))
        ax.set_title(label)
        ax.view_init(elev=elev, azim=azim)
        label_3d(ax)
    # One frame for both 3-D views, so that they compare at the same scale.
    everything = np.concatenate([d.points() for d in drawings])
    for d in drawings:
        set_equal_3d(d.ax, everything)
        tip = d.tip
        d.ax.text(*tip, f"  tip ({tip[0]:.1f}, {tip[1]:.1f}, {tip[2]:.1f}) mm", fontsize=8,
                  color=d._tip.get_markeredgecolor())
    side = fig.add_subplot(grid[1, :])
    for f, color, label in fingers:
        _side_view(side, f, theta, color, label)
    side.set_aspect("equal", adjustable="box")
    side.set_xlabel("z\u2081, along the metacarpal (mm)")
    side.set_ylabel("y\u2081, toward the palm (mm)")
    side.set_title("flexion plane (frame 1): ellipse centres +, contact points \u2022, tip \u25cb")
    side.grid(alpha=0.3)
    side.legend(loc="best", fontsize=9)
    deg = np.degrees(theta)
    fig.suptitle(title or ("finger at \u03b8 = (" + ", ".join(f"{v:.0f}" for v in deg)
                           + ") degrees"))
    return fig
