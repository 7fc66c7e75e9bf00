"""Figures of the paper and of condyle's results (matplotlib, Agg, loaded lazily).

Every function returns a :class:`matplotlib.figure.Figure`; write it with
:func:`save_figure`. matplotlib is imported inside the functions, never when
``condyle`` or ``condyle.plot`` is imported.
"""

from ._figure import DPI, new_figure, save_figure
from .finger import FingerDrawing, finger_geometry, plot_finger

__all__ = [
    "DPI",
    "FingerDrawing",
    "finger_geometry",
    "new_figure",
    "plot_finger",
    "save_figure",
]
