"""One elliptic joint against a circular one (paper Fig. 3).

On an ellipse the distal frame turns by phi, the direction of the ellipse's
normal at the contact point, not by the joint angle theta; the two agree only
on a circle (``across == along``), where tan(phi) = tan(theta). In general
``tan(phi) = (along / across)^2 tan(theta)`` (the documentation's page "The
model and its conventions"), so the bone turns faster than theta where the
ellipse is long along the bone and slower where it is long across it, and its
base slides along the ellipse as it turns.
"""

from __future__ import annotations

import numpy as np

from .._validation import CondyleError, as_positive
from ..joint import ellipse_contact
from .figure import CIRCULAR_COLOR, ELLIPTIC_COLOR, new_figure

__all__ = ["DEFAULT_RATIOS", "plot_joint_comparison"]

#: Axis ratios across / along drawn by default (the paper's elliptic set: 0.5 F/E, 2 Ad/Ab).
DEFAULT_RATIOS = (0.5, 0.75, 1.0, 1.5, 2.0)
#: Joint angles marked on the contact paths, degrees.
MARKED_DEG = (0.0, 30.0, 60.0, 90.0)


def plot_joint_comparison(ratios=DEFAULT_RATIOS, *, along=5.0, bone=15.0, theta_max_deg=90.0,
                          example_ratio=0.5):
    """Frame angle and contact path of elliptic joints of a few axis ratios.

    Three panels: (a) the frame angle phi against the joint angle theta for
    each ratio ``across / along`` (the diagonal is the circle); (b) the
    contact point's path on each ellipse as theta runs from 0 to
    ``theta_max_deg``, with the bone's direction (the normal) marked at a
    few angles; (c) one ellipse beside the circle of radius ``along``, with a
    bone of length ``bone`` drawn at the marked angles and the path of its end.

    Parameters
    ----------
    ratios : sequence of float
        Axis ratios ``across / along`` (1 is the circle).
    along : float
        Semi-axis along the bone, mm (the same for every ratio).
    bone : float
        Length of the distal bone drawn in panel (c), mm.
    theta_max_deg : float
        Largest joint angle drawn, degrees (at most 180).
    example_ratio : float
        The ratio drawn in panel (c).

    Returns
    -------
    matplotlib.figure.Figure
        1300 x 450 pixels at the default dpi.

    Examples
    --------
    >>> fig = plot_joint_comparison((0.5, 1.0, 2.0))
    >>> [ax.get_xlabel() for ax in fig.axes][:1]
    ['joint angle \u03b8 (degrees)']
    """
    ratios = [as_positive(r, "ratio") for r in np.atleast_1d(np.asarray(ratios, dtype=float))]
    if not ratios:
        raise CondyleError("Expected at least one axis ratio.")
    along = as_positive(along, "along")
    bone = as_positive(bone, "bone")
    example_ratio = as_positive(example_ratio, "example_ratio")
    theta_max_deg = as_positive(theta_max_deg, "theta_max_deg")
    if theta_max_deg > 180.0:
        raise CondyleError(f"Expected `theta_max_deg` to be at most 180, got {theta_max_deg!r}.")
    import matplotlib as mpl

    cmap = mpl.colormaps["viridis"]
    theta = np.radians(np.linspace(0.0, theta_max_deg, 181))
    marks = np.radians([m for m in MARKED_DEG if m <= theta_max_deg])
    fig = new_figure(13, 4.5)
    ax_phi, ax_path, ax_bone = fig.subplots(1, 3)

    colors = [cmap(0.9 * i / max(len(ratios) - 1, 1)) for i in range(len(ratios))]
    for ratio, color in zip(ratios, colors, strict=True):
        across = ratio * along
        u, z, phi = ellipse_contact(across, along, theta)
        circle = np.isclose(ratio, 1.0)
        style = {"color": "k", "ls": "--"} if circle else {"color": color}
        label = "circle (1)" if circle else f"across/along = {ratio:g}"
        ax_phi.plot(np.degrees(theta), np.degrees(phi), label=label, **style)
        ax_path.plot(z, u, lw=1.8, label=label, **style)
        # The bone leaves the contact point along the normal, direction phi.
        mu, mz, mphi = ellipse_contact(across, along, marks)
        tick = 0.35 * along
        for a, b, p in zip(mu, mz, mphi, strict=True):
            ax_path.plot([b, b + tick * np.cos(p)], [a, a + tick * np.sin(p)], lw=1.0, **style)
        ax_path.plot(mz, mu, ls="", marker="o", ms=3.5, color=style["color"])
    ax_phi.set_xlabel("joint angle \u03b8 (degrees)")
    ax_phi.set_ylabel("frame angle \u03c6 (degrees)")
    ax_phi.set_title("(a) the bone turns by \u03c6, not by \u03b8")
    ax_phi.grid(alpha=0.3)
    ax_phi.legend(fontsize=8)
    ax_path.set_xlabel("z, along the bone (mm)")
    ax_path.set_ylabel("u, across the bone (mm)")
    ax_path.set_title(f"(b) contact paths, along = {along:g} mm;\n"
                      f"ticks: bone direction at \u03b8 = "
                      + ", ".join(f"{m:g}" for m in np.degrees(marks)) + "\u00b0",
                      fontsize=10)
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.grid(alpha=0.3)

    # (c) one ellipse beside the circle: the same bone at the same joint angles.
    s = np.linspace(0.0, 2 * np.pi, 181)
    dense = np.radians(np.linspace(0.0, theta_max_deg, 91))
    for across, color, name in ((example_ratio * along, ELLIPTIC_COLOR, "ellipse"),
                                (along, CIRCULAR_COLOR, "circle")):
        ax_bone.plot(along * np.sin(s), across * np.cos(s), color=color, lw=1.0)
        mu, mz, mphi = ellipse_contact(across, along, marks)
        for k, (a, b, p) in enumerate(zip(mu, mz, mphi, strict=True)):
            ax_bone.plot([b, b + bone * np.cos(p)], [a, a + bone * np.sin(p)], color=color,
                         lw=3, alpha=0.8, solid_capstyle="round",
                         label=f"{name} {across:g} x {along:g} mm" if k == 0 else None)
        du, dz, dphi = ellipse_contact(across, along, dense)
        ax_bone.plot(dz + bone * np.cos(dphi), du + bone * np.sin(dphi), color=color, ls=":",
                     lw=1.5)
    ax_bone.plot([0], [0], marker="+", color="k", ms=8, ls="")
    ax_bone.set_aspect("equal", adjustable="datalim")
    ax_bone.set_xlabel("z, along the proximal bone (mm)")
    ax_bone.set_ylabel("u, across (mm)")
    ax_bone.set_title(f"(c) a {bone:g} mm bone at the same \u03b8; dotted: its end's path",
                      fontsize=10)
    ax_bone.grid(alpha=0.3)
    ax_bone.legend(fontsize=8, loc="lower left")
    fig.suptitle("elliptic against circular joint: tan \u03c6 = (along/across)\u00b2 tan \u03b8")
    return fig
