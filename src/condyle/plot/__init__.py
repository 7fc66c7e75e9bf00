"""Figures of the paper and of condyle's results (matplotlib, Agg, loaded lazily).

Every figure function returns a :class:`matplotlib.figure.Figure`; write it
with :func:`save_figure`. matplotlib is imported inside the functions, never
when ``condyle`` or ``condyle.plot`` is imported.

========================  ==========================================  ============
function                  what it draws                               paper
========================  ==========================================  ============
plot_finger               the finger in 3-D, bones and ellipses       Figs. 2-4
plot_joint_comparison     phi against theta, contact paths            Fig. 3
plot_workspace            the tip cloud, tip against each angle       Fig. 6
plot_ik                   desired/achieved path, error, angles        Figs. 7-8
plot_joint_fit            data, circle and ellipse, errors            Fig. 10
plot_tracking             recorded/simulated paths, errors            Fig. 12
plot_recording            a recording's raw markers, 3-D and time
animate_finger            a GIF of the finger following a path
========================  ==========================================  ============
"""

from .animate import animate_finger
from .figure import DPI, new_figure, save_figure
from .finger import FingerDrawing, finger_geometry, plot_finger
from .fit import plot_joint_fit
from .ik import plot_ik, tip_errors
from .joint import plot_joint_comparison
from .recording import plot_recording
from .tracking import plot_tracking
from .workspace import plot_workspace

__all__ = [
    "DPI",
    "FingerDrawing",
    "animate_finger",
    "finger_geometry",
    "new_figure",
    "plot_finger",
    "plot_ik",
    "plot_joint_comparison",
    "plot_joint_fit",
    "plot_recording",
    "plot_tracking",
    "plot_workspace",
    "save_figure",
    "tip_errors",
]
