"""condyle: kinematics of human fingers whose joints move on ellipses.

Lengths in millimetres, angles in radians (degrees only at the edges, when
asked for explicitly).
"""

from . import fit, ik, io, track, trajectories, workspace
from ._validation import CondyleError, DataFileError
from .finger import FRAME_NAMES, JOINT_NAMES, LANDMARK_NAMES, Finger
from .joint import EllipticJoint, ellipse_contact, ellipse_contact_derivative
from .workspace import Workspace, sample_workspace

__version__ = "0.1.0"

__all__ = [
    "FRAME_NAMES",
    "JOINT_NAMES",
    "LANDMARK_NAMES",
    "CondyleError",
    "DataFileError",
    "EllipticJoint",
    "Finger",
    "Workspace",
    "__version__",
    "ellipse_contact",
    "ellipse_contact_derivative",
    "fit",
    "ik",
    "io",
    "sample_workspace",
    "track",
    "trajectories",
    "workspace",
]
