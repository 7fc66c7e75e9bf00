"""A finger into OpenSim: an .osim model whose kinematics are condyle's.

Each joint is a ``CustomJoint`` with one coordinate, condyle's joint angle
theta itself: its ``SpatialTransform`` turns the distal body by the frame angle
phi(theta) and moves it to the contact point (u(theta), z(theta)), as
OpenSim's knee models move the tibia with the knee angle. The functions are
OpenSim's ``ExpressionBasedFunction`` (tested with OpenSim 4.6) holding the
closed forms of :func:`condyle.joint.ellipse_contact` (a circle's in OpenSim's
``Sine``), so the model is exact, not fitted: the only error is floating point.
OpenSim 4.6's ``ExpressionBasedFunction`` returns its first derivative where
the second is asked for, so an elliptic joint's velocity terms are wrong in a
forward simulation of these models (their kinematics, IK included, are
exact); ``functions="spline"``, whose splines' derivatives are right, is the
one to simulate elliptic joints with (``tests/test_export_physics.py``).
The coordinates' ranges are the finger's limits, the PIP-DIP coupling a
``CoordinateCouplerConstraint`` (``dip = pip / alpha``, linear in theta, hence
exact; so is the thumb metacarpal's conjunct pronation, a second coordinate of its
joint, on CMC flexion), markers sit at the
landmarks (and at any extra markers of the skeleton), and the bodies carry
the masses and inertias of :class:`~condyle.export.Skeleton`. Passive forces
make it simulate as a relaxed finger would: viscous damping at every joint
and soft stops past the ranges (a range alone only clamps assembly), their
numbers those of :mod:`condyle.export.physics`, shared with the MJCF, and
written in each coordinate's own unit (OpenSim reads a rotational
coordinate's stop in degrees). Metres, radians, kilograms; gravity along -y.

The exporter writes the XML itself; it needs no OpenSim to run.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .._version import __version__
from ..errors import CondyleError
from ..joint import ABDUCTION
from ..results import Result
from .base import BASE_NAME, OSIM_BASE_COORDINATES, base_osim_values, resolve_base
from .coupling import conjunct_function, coupler_function
from .handskeleton import Model, as_skeleton
from .motion import fit_joint_spline
from .physics import JOINT_DAMPING, gear, gravity_vector, limit_force_values
from .skeleton import VIRTUAL_INERTIA, VIRTUAL_MASS
from .units import MM, is_rotational
from .xmlfile import DOCUMENT_VERSION, write_xml, xml_numbers
from .xmlfile import setup_element as element

__all__ = ["OsimExport", "to_osim"]

#: The joints' function kinds :func:`to_osim` writes.
FUNCTIONS = ("expression", "spline")
#: Accuracy of OpenSim's assembly (the coupling), tighter than its default 1e-9.
ASSEMBLY_ACCURACY = 1e-12


@dataclass(frozen=True)
class OsimExport(Result):
    """What :func:`to_osim` wrote.

    Attributes
    ----------
    path : Path
    coordinate_names : list of str
        One coordinate per movement (condyle's theta, rad), after a free base's
        six (:data:`condyle.export.base.OSIM_BASE_COORDINATES`).
    marker_names : list of str
        The markers (the landmarks and any extra ones), finger by finger.
    functions : str
        ``"expression"`` or ``"spline"``.
    max_error : float
        Worst error of any marker by construction, mm: 0 for the closed forms,
        the splines' bound for splines.
    joint_errors, angle_errors : dict of str to float
        With splines: each joint's worst contact-point (mm) and frame-angle
        (rad) error.
    knots : dict of str to int
        With splines: each joint's number of knots.
    """

    path: Path
    coordinate_names: list
    marker_names: list
    functions: str = "expression"
    max_error: float = 0.0
    joint_errors: dict = dataclasses.field(default_factory=dict)
    angle_errors: dict = dataclasses.field(default_factory=dict)
    knots: dict = dataclasses.field(default_factory=dict)
    base: str = "fixed"

    success, message = True, property(lambda self: f"OpenSim model written to {self.path}.")


def _frame(parent, name, owner, translation, orientation=(0.0, 0.0, 0.0)):
    frame = element(parent, "PhysicalOffsetFrame", name=name)
    element(frame, "socket_parent", owner)
    element(frame, "translation", xml_numbers(translation))
    element(frame, "orientation", xml_numbers(orientation))


def _expressions(joint):
    """phi(q), u(q), z(q) as OpenSim expressions in q (rad) and metres.

    OpenSim's expression parser has no atan2; phi - theta's atan2 has a
    positive second argument, so a plain atan is the same.
    """
    a, b = joint.across * MM, joint.along * MM
    r = f"({a!r}*{b!r}/sqrt(({b!r}*sin(q))^2+({a!r}*cos(q))^2))"
    phi = (f"q+atan(({b * b - a * a!r})*sin(q)*cos(q)/"
           f"({a * a!r}*cos(q)^2+{b * b!r}*sin(q)^2))")
    return phi, f"{r}*sin(q)", f"{r}*cos(q)"


def _axis(transform, name, axis, coordinate=None, function=None):
    """One TransformAxis of ``function`` (:func:`_function`; None for a constant 0)."""
    ax = element(transform, "TransformAxis", name=name)
    element(ax, "coordinates", coordinate or "")
    element(ax, "axis", xml_numbers(axis))
    _function(ax, function or ("constant",))


def _function(parent, function):
    """An OpenSim function of one variable: ("expression", text in q), ("spline", x, y),
    ("sine", amplitude, phase), ("linear",) for the identity or ("linear", slope), or
    ("constant",) for 0."""
    kind = function[0]
    if kind == "constant":
        element(element(parent, "Constant", name="function"), "value", "0")
    elif kind == "linear":
        slope = function[1] if len(function) > 1 else 1.0
        element(element(parent, "LinearFunction", name="function"), "coefficients",
             xml_numbers([slope, 0.0]))
    elif kind == "sine":  # amplitude * sin(q + phase)
        fn = element(parent, "Sine", name="function")
        for tag, value in zip(("amplitude", "omega", "phase", "offset"),
                              (function[1], 1.0, function[2], 0.0), strict=True):
            element(fn, tag, repr(float(value)))
    elif kind == "expression":
        fn = element(parent, "ExpressionBasedFunction", name="function")
        element(fn, "expression", function[1])
        element(fn, "variables", "q")
    else:
        fn = element(parent, "SimmSpline", name="function")
        element(fn, "x", xml_numbers(function[1]))
        element(fn, "y", xml_numbers(function[2]))


def _joint_functions(movement, functions):
    """(phi, u, z) function specs of a movement, and its spline fit (None for expressions)."""
    if functions == "expression":
        if movement.joint.is_circle:  # OpenSim's Sine: exact, its derivatives too
            r = movement.joint.along * MM
            return (("linear",), ("sine", r, 0.0), ("sine", r, 0.5 * np.pi)), None
        phi, u, z = _expressions(movement.joint)
        return (("expression", phi), ("expression", u), ("expression", z)), None
    fit = fit_joint_spline(movement.joint, movement.limits)
    phi = ("linear",) if movement.joint.is_circle else ("spline", fit.knots, fit.phi)
    return (phi, ("spline", fit.knots, fit.u * MM), ("spline", fit.knots, fit.z * MM)), fit


def _custom_joint(joints, seg, parent, functions, mirror=False):
    m = seg.movement
    joint = element(joints, "CustomJoint", name=m.name)
    element(joint, "socket_parent_frame", f"{parent}_offset")
    element(joint, "socket_child_frame", f"{seg.name}_offset")
    coords = element(joint, "coordinates")
    c = element(coords, "Coordinate", name=m.name)
    element(c, "default_value", repr(m.default))
    element(c, "range", xml_numbers(m.limits))
    element(c, "clamped", "true")
    element(c, "locked", "false")
    if seg.twist is not None:  # the metacarpal's conjunct pronation, coupled (constraints)
        c = element(coords, "Coordinate", name=seg.twist.name)
        element(c, "default_value", repr(seg.twist.default))
        element(c, "range", xml_numbers(seg.twist.limits))
        element(c, "clamped", "true")
    frames = element(joint, "frames")
    if seg.placement is not None:  # a placed hinge (the thumb's CMC)
        T = seg.placement
        _frame(frames, f"{parent}_offset", f"/bodyset/{parent}", T[:3, 3] * MM,
               Rotation.from_matrix(T[:3, :3]).as_euler("XYZ"))
    else:
        _frame(frames, f"{parent}_offset", f"/bodyset/{parent}", [0.0, 0.0, seg.offset * MM])
    _frame(frames, f"{seg.name}_offset", f"/bodyset/{seg.name}", np.zeros(3))
    st = element(joint, "SpatialTransform")
    if m.joint is None:
        _hinge_axes(st, m, seg.twist)
        return None
    (phi, u, z), fit = _joint_functions(m, functions)
    slides = np.eye(3)
    if m.joint.plane == ABDUCTION:  # turn about +y, slide on x and z
        rotations = ((0, 1, 0), (1, 0, 0), (0, 0, 1))
        moves = (u, None, z)
        if mirror:  # a left hand's: turn about -y, slide on -x
            rotations, slides = ((0, -1, 0), (1, 0, 0), (0, 0, 1)), np.diag([-1.0, 1.0, 1.0])
    else:  # turn about -x (flexion toward the palm), slide on y and z
        rotations = ((-1, 0, 0), (0, 1, 0), (0, 0, 1))
        moves = (None, u, z)
    for k, axis in enumerate(rotations):
        _axis(st, f"rotation{k + 1}", axis, m.name if k == 0 else None, phi if k == 0 else None)
    for k, (axis, fn) in enumerate(zip(slides, moves, strict=True)):
        _axis(st, f"translation{k + 1}", axis, m.name if fn else None, fn)
    return fit


def _hinge_axes(transform, movement, twist=None):
    """A plain hinge's SpatialTransform: turn about its axis, two more independent
    axes (OpenSim wants three) held at zero (the second a ``twist`` hinge's, after the
    first, if given: orthogonal to it), no translation."""
    axis = np.array(movement.axis)
    other = np.eye(3)[np.argmin(np.abs(axis))]
    second = np.cross(axis, other) if twist is None else np.array(twist.axis)
    second /= np.linalg.norm(second)
    names = (movement.name, None if twist is None else twist.name, None)
    for k, ax in enumerate((axis, second, np.cross(axis, second))):
        _axis(transform, f"rotation{k + 1}", ax, names[k], ("linear",) if names[k] else None)
    for k, ax in enumerate(np.eye(3)):
        _axis(transform, f"translation{k + 1}", ax)


def _weld(joints, seg, root="ground"):
    """A fixed body on its parent (a root on ``root``: the ground or the free base)."""
    parent = seg.parent or root
    joint = element(joints, "WeldJoint", name=f"{seg.name}_weld")
    element(joint, "socket_parent_frame", f"{parent}_offset")
    element(joint, "socket_child_frame", f"{seg.name}_offset")
    frames = element(joint, "frames")
    T = seg.placement
    euler = Rotation.from_matrix(T[:3, :3]).as_euler("XYZ")  # OpenSim: body-fixed x-y-z
    owner = "/ground" if parent == "ground" else f"/bodyset/{parent}"
    _frame(frames, f"{parent}_offset", owner, T[:3, 3] * MM, euler)
    _frame(frames, f"{seg.name}_offset", f"/bodyset/{seg.name}", np.zeros(3))


#: The free base's coordinates' ranges: turns (rad, unwrapped motions may pass
#: +-pi) and positions (m, a laboratory).
BASE_ANGLE_RANGE = (-4.0 * np.pi, 4.0 * np.pi)
BASE_POSITION_RANGE = (-10.0, 10.0)


def _free_base(bodies, joints, pose=None):
    """A light body ``base`` on a six-coordinate CustomJoint to the ground, by default
    at ``pose`` (mm; a fit's first pose, where OpenSim's IK then starts)."""
    start = np.zeros(6) if pose is None else base_osim_values(pose)
    body = element(bodies, "Body", name=BASE_NAME)
    element(body, "mass", repr(VIRTUAL_MASS))
    element(body, "mass_center", "0 0 0")
    moment = VIRTUAL_INERTIA * MM * MM
    element(body, "inertia", xml_numbers([moment] * 3 + [0.0] * 3))
    joint = element(joints, "CustomJoint", name=BASE_NAME)
    element(joint, "socket_parent_frame", "ground_offset")
    element(joint, "socket_child_frame", f"{BASE_NAME}_offset")
    coords = element(joint, "coordinates")
    for k, name in enumerate(OSIM_BASE_COORDINATES):
        c = element(coords, "Coordinate", name=name)
        element(c, "default_value", repr(float(start[k])))
        element(c, "range", xml_numbers(BASE_ANGLE_RANGE if k < 3 else BASE_POSITION_RANGE))
        element(c, "clamped", "false")
        element(c, "locked", "false")
    frames = element(joint, "frames")
    _frame(frames, "ground_offset", "/ground", np.zeros(3))
    _frame(frames, f"{BASE_NAME}_offset", f"/bodyset/{BASE_NAME}", np.zeros(3))
    st = element(joint, "SpatialTransform")
    for k, axis in enumerate(np.eye(3)):
        _axis(st, f"rotation{k + 1}", axis, OSIM_BASE_COORDINATES[k], ("linear",))
    for k, axis in enumerate(np.eye(3)):
        _axis(st, f"translation{k + 1}", axis, OSIM_BASE_COORDINATES[3 + k], ("linear",))


#: The bones' colour in OpenSim's visualizer (MuJoCo's capsules' too).
BONE_COLOUR = "0.85 0.7 0.6"


def _visual(body, name, centre, kind, size):
    """Geometry on a frame of the body at ``centre`` (m): an Ellipsoid or a Brick."""
    frame = element(element(body, "components"), "PhysicalOffsetFrame", name=f"{name}_geometry")
    element(frame, "socket_parent", "..")
    element(frame, "translation", xml_numbers(centre))
    element(frame, "orientation", "0 0 0")
    geom = element(element(frame, "attached_geometry"), kind, name=name)
    element(element(geom, "Appearance"), "color", BONE_COLOUR)
    element(geom, "radii" if kind == "Ellipsoid" else "half_lengths", xml_numbers(size))


def _body(bodies, seg, palm_box=None):
    """A body: its mass, and its bone drawn (an ellipsoid over the bone's axis, the
    palm's box): OpenSim draws it, nothing collides."""
    body = element(bodies, "Body", name=seg.name)
    element(body, "mass", repr(seg.mass))
    element(body, "mass_center", xml_numbers(seg.com * MM))
    element(body, "inertia", xml_numbers(np.concatenate([seg.inertia * MM * MM, np.zeros(3)])))
    if seg.bone is not None:
        start, end = seg.bone
        half = 0.5 * float(np.linalg.norm(end - start)) + seg.radius  # the capsule's reach
        _visual(body, f"{seg.name}_bone", 0.5 * (start + end) * MM, "Ellipsoid",
                np.array([seg.radius, seg.radius, half]) * MM)
    elif seg.name == "palm" and palm_box is not None:
        _visual(body, "palm_box", palm_box[0] * MM, "Brick", palm_box[1] * MM)


def _forces(forces, sk):
    """Passive joint forces: viscous damping everywhere, soft stops past the limits.

    A coordinate's range only clamps assembly; without stops a falling finger
    swings through its limits and whips its light distal bones. The stops'
    numbers are in the coordinate's own unit (:func:`limit_force_values`).
    """
    for m in sk.movements:
        if m.joint is None or m.joint.is_circle:  # phi = theta: a plain damper
            damper = element(forces, "SpringGeneralizedForce", name=f"{m.name}_damping")
            element(damper, "coordinate", m.name)
            element(damper, "stiffness", "0")
            element(damper, "viscosity", repr(JOINT_DAMPING))
        else:  # damping of phi, in theta: c * gear(q)^2 * qdot
            k = (m.joint.along / m.joint.across) ** 2
            damper = element(forces, "ExpressionBasedCoordinateForce", name=f"{m.name}_damping")
            element(damper, "coordinate", m.name)
            element(damper, "expression", f"-{JOINT_DAMPING!r}*qdot*({k!r}/(cos(q)^2+"
                                       f"{k * k!r}*sin(q)^2))^2")
        stop = element(forces, "CoordinateLimitForce", name=f"{m.name}_limits")
        element(stop, "coordinate", m.name)
        values = limit_force_values(m.limits, is_rotational(m), gear(m.joint, m.limits))
        for side in ("upper", "lower"):
            element(stop, f"{side}_stiffness", repr(values[f"{side}_stiffness"]))
            element(stop, f"{side}_limit", repr(values[f"{side}_limit"]))
        element(stop, "damping", repr(values["damping"]))
        element(stop, "transition", repr(values["transition"]))


def _comment(sk, result):
    lines = [
        f" Written by condyle {__version__} (condyle.export.to_osim): metres, radians, kg. ",
        " Each joint is a CustomJoint whose coordinate is condyle's joint angle theta: it turns",
        " the distal body by the frame angle phi(theta) and moves it to the ellipse's contact",
        " point (u(theta), z(theta)),",
    ]
    if result.functions == "expression":
        lines += [" closed forms (a circle's in Sines, an ellipse's in ExpressionBasedFunctions):",
                  " exact; simulate ellipses with functions='spline' (OpenSim 4.6's expressions",
                  " return the first derivative for the second)."]
    else:
        lines.append(" cubic SimmSplines; worst contact-point (mm) and frame-angle (rad) errors:")
        lines += [f"   {k}: {v:.3g} mm, {result.angle_errors[k]:.3g} rad, "
                  f"{result.knots[k]} knots" for k, v in result.joint_errors.items()]
        lines.append(f" Any marker: within {result.max_error:.3g} mm.")
    lines.append(" The PIP-DIP coupling is a CoordinateCouplerConstraint, dip = pip / alpha.")
    lines += [f" {m.name} = {m.ratio!r} {m.driver} (a CoordinateCouplerConstraint): the "
              "metacarpal's conjunct pronation." for m in sk.derived_movements]
    lines += [f" {p or 'finger'}: {f!r}" for f, p in zip(sk.fingers, sk.prefixes, strict=True)]
    return "\n".join(lines) + "\n"


def to_osim(model: Model, path: str | Path, *,
            functions: str = "expression", base: str | None = None) -> OsimExport:
    """Write a finger (or a skeleton of several) as an OpenSim model (.osim).

    Parameters
    ----------
    model : Finger, Hand or Skeleton
        The finger; a :class:`~condyle.Hand` (palm, thumb and four fingers); a
        :class:`~condyle.export.Skeleton` for several on a root.
    path : str or Path
        The output file (``.osim``), written whole or not at all.
    functions : {"expression", "spline"}
        The joints' functions: closed forms in ``ExpressionBasedFunction``
        (OpenSim 4.5 and later; exact), or ``SimmSpline`` cubic splines with
        knots enough for 1e-6 mm and 1e-8 rad (any OpenSim 4), whose worst
        error is reported.
    base : {"fixed", "free"}, optional
        The root welded to the ground, or free on six coordinates
        (:mod:`condyle.export.base`); default fixed (free for a fitted hand).

    Returns
    -------
    OsimExport

    Examples
    --------
    >>> import condyle, tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     res = to_osim(condyle.Finger.paper_elliptic(), pathlib.Path(folder) / "finger.osim")
    >>> res.coordinate_names
    ['mcp_abduction', 'mcp_flexion', 'pip_flexion', 'dip_flexion']
    """
    base = resolve_base(model, base)
    sk = as_skeleton(model)
    if functions not in FUNCTIONS:
        raise CondyleError(f"Expected `functions` to be one of {FUNCTIONS}, got {functions!r}.")
    path = Path(path)
    doc = ET.Element("OpenSimDocument", Version=DOCUMENT_VERSION)
    root = element(doc, "Model", name=sk.name)
    element(root, "credits", f"condyle {__version__}")
    element(root, "gravity", xml_numbers(gravity_vector()))
    element(root, "assembly_accuracy", repr(ASSEMBLY_ACCURACY))
    element(root, "length_units", "meters")
    element(root, "force_units", "N")
    element(root, "Ground", name="ground")
    bodies = element(element(root, "BodySet", name="bodyset"), "objects")
    joints = element(element(root, "JointSet", name="jointset"), "objects")
    fits = {}
    if base == "free":
        _free_base(bodies, joints, getattr(sk, "base_pose", None))
    for seg in sk.segments:
        _body(bodies, seg, getattr(sk, "palm_box", None))
        if seg.movement is None:
            _weld(joints, seg, root=BASE_NAME if base == "free" else "ground")
        else:
            fits[seg.movement.name] = _custom_joint(joints, seg, seg.parent, functions,
                                                    getattr(sk, "mirrored", False))
    _forces(element(element(root, "ForceSet", name="forceset"), "objects"), sk)
    constraints = element(element(root, "ConstraintSet", name="constraintset"), "objects")
    ties = [(d.name, p.name, coupler_function(sk.fingers[d.finger], f))
            for d, p, f in sk.couplings]  # then the conjunct pronation's, linear
    ties += [(m.name, m.driver, conjunct_function(m)) for m in sk.derived_movements]
    for dependent, independent, function in ties:
        c = element(constraints, "CoordinateCouplerConstraint", name=f"{dependent}_coupling")
        element(c, "isEnforced", "true")
        _function(element(c, "coupled_coordinates_function"), function)
        element(c, "independent_coordinate_names", independent)
        element(c, "dependent_coordinate_name", dependent)
        element(c, "scale_factor", "1")
    markers = element(element(root, "MarkerSet", name="markerset"), "objects")
    for seg in sk.segments:
        for name, point in seg.sites:
            mk = element(markers, "Marker", name=name)
            element(mk, "socket_parent_frame", f"/bodyset/{seg.name}")
            element(mk, "location", xml_numbers(point * MM))
            element(mk, "fixed", "true")
    result = _result(sk, path, functions, fits)
    if base == "free":
        result = dataclasses.replace(result, base=base, coordinate_names=[
            *OSIM_BASE_COORDINATES, *result.coordinate_names])
    doc.insert(0, ET.Comment(_comment(sk, result)))
    write_xml(path, doc)
    return result


def _reach(sk, movement):
    """The farthest any site after a movement can be from its contact point, mm (a bound)."""
    chain = [s for s in sk.segments if s.finger == movement.finger]
    start = next(i for i, s in enumerate(chain) if s.movement is movement)
    reach, far = 0.0, 0.0
    for k, seg in enumerate(chain[start:]):
        if k:  # the next joint's contact point, from the previous frame
            reach += abs(seg.offset) + max(seg.movement.motion.across, seg.movement.motion.along)
        for _, point in seg.sites:
            far = max(far, reach + float(np.linalg.norm(point)))
    return far


def _result(sk, path, functions, fits):
    names = [m.name for m in sk.movements]
    if functions == "expression":
        return OsimExport(path, names, sk.site_names(), functions)
    # each joint's error moves everything after it rigidly: its contact point's
    # error, plus its angle's error times the lever to the farthest site
    per_site = [0.0] * len(sk.fingers)
    fits = {k: f for k, f in fits.items() if f is not None}  # hinges are exact
    for m in sk.movements:
        if m.name in fits:
            fit = fits[m.name]
            per_site[m.finger] += fit.max_error + fit.max_angle_error * _reach(sk, m)
    return OsimExport(path, names, sk.site_names(), functions, max(per_site),
                      {k: f.max_error for k, f in fits.items()},
                      {k: f.max_angle_error for k, f in fits.items()},
                      {k: len(f.knots) for k, f in fits.items()})
