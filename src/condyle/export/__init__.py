"""Into the simulators: a finger (or several, or a whole hand) as MuJoCo and OpenSim models.

:func:`to_mjcf` writes MJCF for MuJoCo, :func:`to_osim` an OpenSim model; both
reproduce condyle's kinematics, the elliptic joints included, and report how
closely (:mod:`condyle.export.motion` fits each joint's motion and bounds the
error). :class:`Skeleton` is the simulator-neutral description both write;
:mod:`condyle.export.physics` the passive forces both carry, alike;
:mod:`condyle.export.base` the base, fixed or free; :func:`write_mot` and
:func:`read_mot` the motions (radians, one unit per file).
"""

from .handskeleton import HandSkeleton, HingeMovement
from .mjcf import MjcfExport, mjcf_ctrl, mjcf_joint_names, mjcf_qpos, mjcf_theta, to_mjcf
from .motion import (
    CouplingFit,
    JointMotionFit,
    JointSplineFit,
    contact_from_phi,
    fit_coupling,
    fit_joint_motion,
    fit_joint_spline,
    fmm_spline,
    theta_from_phi,
)
from .motionfile import osim_coordinates, read_mot, write_mot
from .opensim_ik import IK_ACCURACY, write_ik_setup
from .osim import OsimExport, to_osim
from .skeleton import Movement, Segment, Skeleton

__all__ = [
    "IK_ACCURACY",
    "CouplingFit",
    "HandSkeleton",
    "HingeMovement",
    "JointMotionFit",
    "JointSplineFit",
    "MjcfExport",
    "Movement",
    "OsimExport",
    "Segment",
    "Skeleton",
    "contact_from_phi",
    "fit_coupling",
    "fit_joint_motion",
    "fit_joint_spline",
    "fmm_spline",
    "mjcf_ctrl",
    "mjcf_joint_names",
    "mjcf_qpos",
    "mjcf_theta",
    "osim_coordinates",
    "read_mot",
    "theta_from_phi",
    "to_mjcf",
    "to_osim",
    "write_ik_setup",
    "write_mot",
]
