"""OpenSim inverse kinematics of an exported model: the setup file, at an accuracy that works.

OpenSim's ``InverseKinematicsTool`` stops its solve at ``accuracy`` (default
1e-5), a tolerance on the optimizer's convergence that does not scale with the
model: on a hand with a marker on every moving bone, three frames of perfect
synthetic markers, it leaves the markers 1.21 mm rms off and an angle 17 deg
from the truth, where at :data:`IK_ACCURACY` (1e-10) they are 0.0004 mm and
0.007 deg off (``tests/test_export_fit.py``'s setting, OpenSim 4.6).
:func:`write_ik_setup` writes that accuracy, and warns when asked for a
looser one.
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import CondyleError
from .handskeleton import as_skeleton
from .skeleton import LANDMARK_PREFIX
from .xmlfile import DOCUMENT_VERSION, setup_element, write_xml

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from .handskeleton import Model

__all__ = ["DOCUMENT_VERSION", "IK_ACCURACY", "setup_element", "time_range_text",
           "write_ik_setup"]

#: The accuracy condyle's IK setups use (the default 1e-5 is wrong on these models).
IK_ACCURACY = 1e-10

_sub = setup_element


def time_range_text(time_range: tuple[float, float]) -> str:
    """The text of an OpenSim tool's ``<time_range>``, checked.

    Parameters
    ----------
    time_range : (float, float)
        Start and end, s, ``start <= end``.

    Returns
    -------
    str
        ``"start end"``, each number's ``repr``.

    Examples
    --------
    >>> time_range_text((0, 0.5))
    '0.0 0.5'
    """
    try:
        lo, hi = (float(t) for t in time_range)
    except (TypeError, ValueError):  # not two numbers: refused below
        lo = hi = math.nan
    if not lo <= hi:
        raise CondyleError(f"Expected `time_range` to be (start, end), got {time_range!r}.")
    return f"{lo!r} {hi!r}"


def write_ik_setup(path: str | Path, model_file: str | Path, marker_file: str | Path,
                   output_motion: str | Path, *, markers: Sequence[str] | None = None,
                   time_range: tuple[float, float] | None = None,
                   accuracy: float = IK_ACCURACY, weights: Mapping[str, float] | None = None,
                   model: Model | None = None) -> list[str]:
    """Write an ``InverseKinematicsTool`` setup for an exported model and a TRC.

    Parameters
    ----------
    path : str or Path
        The setup file (``.xml``), written whole or not at all.
    model_file, marker_file, output_motion : str or Path
        The ``.osim``, the ``.trc`` and the ``.mot`` OpenSim will write (its
        coordinates in OpenSim's mixed units: read it with
        :func:`condyle.export.read_mot` and the model).
    markers : sequence of str, optional
        The markers to track (default: every skin marker of ``model``, the
        markers that are not landmarks).
    time_range : (float, float), optional
        Seconds; default OpenSim's (the whole file).
    accuracy : float
        The solver's accuracy; a looser one than :data:`IK_ACCURACY` warns.
    weights : dict of str to float, optional
        Per marker weights (default 1).
    model : Finger, Hand, HandFit or Skeleton, optional
        What was exported, for the default ``markers``.

    Returns
    -------
    list of str
        The markers tracked.
    """
    if not (isinstance(accuracy, int | float) and 0 < accuracy < np.inf):
        raise CondyleError(f"Expected `accuracy` to be a positive number, got {accuracy!r}.")
    if accuracy > IK_ACCURACY:
        warnings.warn(f"OpenSim IK at accuracy {accuracy:g} stops short on these small models "
                      f"(at 1e-5: millimetres and tens of degrees off); condyle uses "
                      f"{IK_ACCURACY:g}.", UserWarning, stacklevel=2)
    if markers is None:
        if model is None:
            raise CondyleError("Give `markers` or the `model` whose skin markers to track.")

        markers = [n for n in as_skeleton(model).site_names()
                   if not n.startswith(LANDMARK_PREFIX)]
    markers = list(markers)
    if not markers:
        raise CondyleError("Expected at least one marker to track.")
    weights = weights or {}
    doc = ET.Element("OpenSimDocument", Version=DOCUMENT_VERSION)
    tool = ET.SubElement(doc, "InverseKinematicsTool", name="condyle_ik")
    _sub(tool, "model_file", str(model_file))
    _sub(tool, "constraint_weight", "Inf")
    _sub(tool, "accuracy", repr(float(accuracy)))
    tasks = _sub(_sub(tool, "IKTaskSet", None), "objects")
    for name in markers:
        task = ET.SubElement(tasks, "IKMarkerTask", name=name)
        _sub(task, "apply", "true")
        _sub(task, "weight", repr(float(weights.get(name, 1.0))))
    _sub(tool, "marker_file", str(marker_file))
    _sub(tool, "coordinate_file", "Unassigned")
    if time_range is not None:
        _sub(tool, "time_range", time_range_text(time_range))
    _sub(tool, "report_errors", "true")
    _sub(tool, "output_motion_file", str(output_motion))
    _sub(tool, "report_marker_locations", "false")
    write_xml(path, doc)
    return markers
