"""The fingertip's workspace: the cloud and the tip against each joint angle (paper Fig. 6)."""

from __future__ import annotations

import numpy as np

from .._validation import CondyleError, as_angles, as_points
from .figure import CIRCULAR_COLOR, ELLIPTIC_COLOR, label_3d, new_figure, set_equal_3d

__all__ = ["plot_workspace"]

#: Largest number of samples drawn per cloud (more only slows the figure down).
MAX_DRAWN = 8000
#: Opacity of each sample.
CLOUD_ALPHA = 0.35
#: Seed of the order the two clouds' samples are drawn in.
DRAW_SEED = 0
_ANGLE_LABELS = ("\u03b81 MCP Ad/Ab", "\u03b82 MCP F/E", "\u03b83 PIP F/E", "\u03b84 DIP F/E")


def _as_cloud(cloud, name):
    theta, tips = (cloud.theta, cloud.tips) if hasattr(cloud, "tips") else cloud
    theta = as_angles(theta, f"{name}.theta")
    tips = as_points(tips, f"{name}.tips")
    if theta.ndim != 2 or tips.shape != (theta.shape[0], 3):
        raise CondyleError(
            f"Expected `{name}` to hold theta (n, 4) and tips (n, 3), "
            f"got {theta.shape} and {tips.shape}."
        )
    if theta.shape[0] > MAX_DRAWN:
        keep = np.linspace(0, theta.shape[0] - 1, MAX_DRAWN).astype(int)
        theta, tips = theta[keep], tips[keep]
    return theta, tips


def _interleave(clouds):
    """All clouds' samples in one random order, with each sample's colour.

    Drawn cloud after cloud, the last would hide the first wherever they
    overlap; drawn interleaved, each shows through the other.
    """
    theta = np.concatenate([t for (t, _), _, _ in clouds])
    tips = np.concatenate([p for (_, p), _, _ in clouds])
    colors = np.concatenate([np.full(len(p), color) for (_, p), color, _ in clouds])
    order = np.random.default_rng(DRAW_SEED).permutation(len(tips))
    return theta[order], tips[order], colors[order]


def plot_workspace(workspace, *, compare=None, labels=("elliptic", "circular"), title=None,
                   elev=20.0, azim=-55.0):
    """The workspace cloud in 3-D and each tip coordinate against each joint angle.

    Parameters
    ----------
    workspace : Workspace or (theta, tips)
        Samples: ``theta`` (n, 4) rad and ``tips`` (n, 3) mm, e.g. from
        :func:`condyle.workspace.sample_workspace`.
    compare : Workspace or (theta, tips), optional
        A second cloud (e.g. the circular finger's), drawn interleaved with
        the first in a random order so that neither hides the other.
    labels : (str, str)
        Legend labels of the two clouds.
    title : str, optional
        Figure title.
    elev, azim : float
        3-D view angles, degrees.

    Returns
    -------
    matplotlib.figure.Figure
        1400 x 650 pixels at the default dpi: the cloud on the left, a 3 x 4
        grid of tip x, y, z (rows) against theta1..theta4 (columns) on the right.

    Examples
    --------
    >>> from condyle import Finger
    >>> rng = np.random.default_rng(0)
    >>> f = Finger.paper()
    >>> theta = rng.uniform(f.limits[:, 0], f.limits[:, 1], size=(500, 4))
    >>> fig = plot_workspace((theta, f.fk(theta)))
    >>> len(fig.axes)
    13
    """
    clouds = [(_as_cloud(workspace, "workspace"), ELLIPTIC_COLOR, labels[0])]
    if compare is not None:
        clouds.append((_as_cloud(compare, "compare"), CIRCULAR_COLOR, labels[1]))
    theta, tips, colors = _interleave(clouds)
    fig = new_figure(14, 6.5)
    outer = fig.add_gridspec(1, 2, width_ratios=(1.0, 1.3))
    ax3 = fig.add_subplot(outer[0], projection="3d")
    size = 2.0 if compare is None else 1.2
    ax3.scatter(tips[:, 0], tips[:, 1], tips[:, 2], s=size, c=colors, alpha=CLOUD_ALPHA,
                depthshade=False, rasterized=True)
    # The clouds are one interleaved scatter: the legend needs a handle for each.
    for (_, c_tips), color, label in clouds:
        ax3.scatter([], [], [], s=size, color=color, label=f"{label} ({len(c_tips)} samples)")
    ax3.scatter([0], [0], [0], color="k", marker="+", s=15, label="MCP centre (origin)")
    set_equal_3d(ax3, np.concatenate([tips, np.zeros((1, 3))]))
    ax3.view_init(elev=elev, azim=azim)
    label_3d(ax3)
    # Constrained layout ignores 3-D axis labels: shrink the box to leave them room.
    ax3.set_box_aspect((1, 1, 1), zoom=0.88)
    ax3.set_title("(a) fingertip workspace")
    ax3.legend(loc="upper left", fontsize=8, markerscale=4)

    inner = outer[1].subgridspec(3, 4)
    for row, coord in enumerate("xyz"):
        for col in range(4):
            ax = fig.add_subplot(inner[row, col])
            ax.scatter(np.degrees(theta[:, col]), tips[:, row], s=0.6, c=colors,
                       alpha=CLOUD_ALPHA, rasterized=True)
            if row == 2:
                ax.set_xlabel(f"{_ANGLE_LABELS[col]} (\u00b0)", fontsize=8)
            else:
                ax.tick_params(labelbottom=False)
            if col == 0:
                ax.set_ylabel(f"tip {coord} (mm)", fontsize=9)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
            if row == 0 and col == 0:
                ax.set_title("(b)-(d) tip coordinates against each joint angle", loc="left",
                             fontsize=10)
    fig.suptitle(title or "workspace of the fingertip (random joint angles within the limits)")
    return fig
