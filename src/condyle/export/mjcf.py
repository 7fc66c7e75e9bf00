"""A finger into MuJoCo: an MJCF file whose kinematics are condyle's.

MuJoCo's joints are hinges and slides. An elliptic joint becomes a body with
two slides (the contact point's motion across and along the bone) and a hinge
(the frame angle phi, the turn of the distal bone), the slides tied to the
hinge by ``<equality><joint>`` quartics fitted over the joint's range (MuJoCo's
constraint reads ``y - y0 = a0 + a1 (x - x0) + ... + a4 (x - x0)^4`` with
``y`` the position of ``joint1``, ``x`` that of ``joint2``, and ``y0``, ``x0``
their reference positions, here 0: the straight finger). A circular joint is
written exactly as a hinge at the circle's centre. The PIP-DIP coupling is a
joint equality of the DIP hinge on the PIP hinge, and the thumb metacarpal's conjunct
pronation a second hinge on its body, tied to CMC flexion's hinge the same way.

The file is in metres and radians (``<compiler angle="radian">``), with
capsules for the bones, a site at each landmark, and contact exclusions
between adjacent bones. Each joint's worst polynomial error over its range
(mm) is computed, returned and written in the file's comments.
``mj_kinematics`` does not apply equality constraints, so
:func:`mjcf_qpos` fills a full ``qpos`` (slides included, exactly) from
condyle's angles.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from .._validation import CondyleError, as_finite_array
from .._version import __version__
from ..joint import ABDUCTION
from ..results import Result
from .actuators import actuated, servo_gains
from .base import BASE_NAME, base_mjcf_qpos, resolve_base
from .coupling import conjunct_polycoef
from .handskeleton import Model, as_skeleton
from .motion import theta_from_phi
from .physics import JOINT_DAMPING, MJCF_LIMIT_SOLREF, gravity_vector
from .skeleton import VIRTUAL_INERTIA, VIRTUAL_MASS
from .units import MM
from .xmlfile import write_xml, xml_numbers

if TYPE_CHECKING:
    from .._typing import ArrayLike

__all__ = ["MjcfExport", "as_skeleton", "mjcf_ctrl", "mjcf_joint_names", "mjcf_qpos", "mjcf_theta",
           "to_mjcf", "write_xml"]

#: Integration step written in the file, s: the equality constraints' time
#: constant must be at least two steps, and a stiff one keeps them tight.
TIMESTEP = 2.5e-4
#: MuJoCo's integrator: damping and the servos' velocity gains implicit (stable
#: with the light abduction bodies, where explicit Euler lets a servo ring).
INTEGRATOR = "implicitfast"
#: Solver reference of the joint equalities (time constant s, damping ratio).
EQUALITY_SOLREF = (5e-4, 1.0)
#: Solver impedance of the joint equalities (dmin, dmax, width m): MuJoCo's stiffest, 0.9999.
EQUALITY_SOLIMP = (0.9999, 0.9999, 1e-3)
#: Site radius, m.
SITE_SIZE = 1.5e-3


def _axes(movement, mirror=False):
    """(across axis, along axis, hinge axis) of a movement in its body frame.

    ``mirror``: a left hand's, every frame reflected in x (a turn's axis, a
    pseudovector, becomes ``-S a``; a slide's ``S d``).
    """
    if movement.joint is None:  # a plain hinge (the thumb's CMC), its axis mirrored already
        return None, None, movement.axis
    if movement.joint.plane == ABDUCTION:
        if mirror:
            return (-1, 0, 0), (0, 0, 1), (0, -1, 0)
        return (1, 0, 0), (0, 0, 1), (0, 1, 0)  # turns about +y
    return (0, 1, 0), (0, 0, 1), (-1, 0, 0)  # flexion turns about -x by phi


def mjcf_joint_names(model: Model, base: str = "fixed") -> list[str]:
    """MuJoCo joint names in ``qpos`` order (slides before their hinge).

    With ``base="free"`` the free joint ``base`` comes first (seven ``qpos``
    numbers, six degrees of freedom).

    Examples
    --------
    >>> import condyle
    >>> mjcf_joint_names(condyle.Finger.paper())   # circles: hinges only
    ['mcp_abduction', 'mcp_flexion', 'pip_flexion', 'dip_flexion']
    >>> mjcf_joint_names(condyle.Finger.paper_elliptic())[:3]
    ['mcp_abduction_across', 'mcp_abduction_along', 'mcp_abduction']
    """
    names = [BASE_NAME] if resolve_base(model, base) == "free" else []
    for m in as_skeleton(model).movements:
        if not m.motion.is_exact:
            names += [m.name + "_across", m.name + "_along"]
        names.append(m.name)
    return names


def mjcf_qpos(model: Model, theta: ArrayLike, *, exact: bool = True,
              base_pose: ArrayLike | None = None) -> np.ndarray:
    """MuJoCo ``qpos`` from condyle's joint angles, slides filled exactly.

    Parameters
    ----------
    model : Finger, Hand or Skeleton
        What was exported.
    theta : array_like, shape (..., 4) (or (..., n_fingers, 4) for a skeleton of several,
        (..., 21) for a hand)
        condyle's joint angles, rad.
    exact : bool
        True: the slides at the exact contact point. False: at the equality
        polynomials' values, the state the simulator's constraints hold (the
        hinges, DIP included, still from ``theta``).
    base_pose : array_like, shape (..., 4, 4), optional
        For a model exported with ``base="free"``: the root frame's pose in the
        world (mm), broadcast against ``theta``'s batch; its seven ``qpos``
        (position m, quaternion w, x, y, z) come first.

    Returns
    -------
    ndarray, shape (..., nq)
        The free base's seven numbers if ``base_pose`` is given, then per
        movement, in :func:`mjcf_joint_names` order: for an elliptic joint the
        slides (contact point across the bone, and along it less its straight
        value, m) and the hinge (the frame angle phi, rad); for a circular one
        the hinge alone.

    Examples
    --------
    >>> import condyle
    >>> mjcf_qpos(condyle.Finger.paper(), [0.1, 0.2, 0.3, 0.4])   # circles: phi == theta
    array([0.1, 0.2, 0.3, 0.4])
    """
    sk = as_skeleton(model)
    theta = sk.as_theta(theta)
    columns = []
    for m in sk.movements:
        phi, u, z = m.state(theta[..., m.finger, m.index])
        if not m.motion.is_exact:
            if not exact:
                u, dz = m.motion.evaluate(phi)
                z = dz + m.joint.along
            columns += [u * MM, (z - m.joint.along) * MM]
        columns.append(phi)
    out = np.stack(columns, axis=-1)
    if base_pose is None:
        return out
    free = base_mjcf_qpos(base_pose)
    batch = np.broadcast_shapes(out.shape[:-1], free.shape[:-1])
    return np.concatenate([np.broadcast_to(free, (*batch, 7)),
                           np.broadcast_to(out, (*batch, out.shape[-1]))], axis=-1)


def mjcf_theta(model: Model, qpos: ArrayLike) -> np.ndarray:
    """condyle's joint angles from a MuJoCo ``qpos`` (its hinges), rad: the inverse view.

    ``(..., 4)`` for a finger, ``(..., n_fingers, 4)`` for several, ``(..., 21)``
    (the hand's state) for a hand. A free base's seven numbers first, if there,
    are left out.
    """
    sk = as_skeleton(model)
    names = mjcf_joint_names(sk)
    qpos = np.asarray(qpos, dtype=float)
    if qpos.shape[-1:] == (len(names) + 7,):  # a free base first
        qpos = qpos[..., 7:]
    if qpos.shape[-1:] != (len(names),):
        raise CondyleError(f"Expected `qpos` to have shape (..., {len(names)}) (or "
                           f"{len(names) + 7} with a free base), got {qpos.shape}.")
    hand = getattr(sk, "hand", None)
    moves = sk.state_movements
    out = np.empty((*qpos.shape[:-1], len(moves) if hand else len(sk.fingers) * 4))
    for k, m in enumerate(moves):
        phi = qpos[..., names.index(m.name)]
        out[..., k] = phi if m.joint is None else theta_from_phi(m.joint.across,
                                                                 m.joint.along, phi)
    if hand is not None:
        return out  # the hand's state (..., 21), in its order
    out = out.reshape(*qpos.shape[:-1], len(sk.fingers), 4)
    return out[..., 0, :] if len(sk.fingers) == 1 else out


@dataclass(frozen=True)
class MjcfExport(Result):
    """What :func:`to_mjcf` wrote.

    Attributes
    ----------
    path : Path
    joint_names : list of str
        MuJoCo joints in ``qpos`` order.
    site_names : list of str
        The landmark sites, finger by finger (``condyle.LANDMARK_NAMES``).
    max_error : dict of str to float
        Each movement's worst contact-point error through its polynomials, mm.
    bound : float
        Worst error of any site through the polynomials, mm: the sum of a
        finger's joints' errors (each moves everything after it rigidly).
    coupling_error : dict of str to float
        Each finger's worst DIP frame-angle error through the coupling
        polynomial, rad, by DIP movement name.
    coupling_tip_error : dict of str to float
        ... and the fingertip displacement it causes, mm.
    base : str
        ``"fixed"`` or ``"free"`` (:mod:`condyle.export.base`).
    """

    path: Path
    joint_names: list
    site_names: list
    max_error: dict
    bound: float
    coupling_error: dict
    coupling_tip_error: dict
    base: str = "fixed"

    #: The file is written (:func:`to_mjcf` raises otherwise).
    success = True

    @property
    def message(self):
        return (f"MJCF written to {self.path}: {len(self.joint_names)} joints, "
                f"{len(self.site_names)} sites.")

    def summary(self):
        """A few lines: the errors, mm and rad."""
        lines = [self.message]
        lines += [f"  {k}: worst polynomial error {v:.3g} mm" for k, v in self.max_error.items()]
        lines.append(f"  any site through the polynomials: within {self.bound:.3g} mm")
        lines += [f"  coupling {k}: worst {v:.3g} rad, {self.coupling_tip_error[k]:.3g} mm at "
                  "the fingertip" for k, v in self.coupling_error.items()]
        return "\n".join(lines)


def mjcf_ctrl(model: Model, theta: ArrayLike) -> np.ndarray:
    """MuJoCo ``ctrl`` holding condyle's angles: each actuated hinge's frame angle, rad.

    Parameters
    ----------
    model : Finger, Hand, HandFit or Skeleton
        What was exported with ``actuators=True`` (its actuators,
        :mod:`condyle.export.actuators`).
    theta : array_like
        The angles, rad, as for :func:`condyle.export.mjcf_qpos`.

    Returns
    -------
    ndarray, shape (..., n_actuators)
        In the actuators' order (the movements', less the coupled DIPs).
    """
    sk = as_skeleton(model)
    th = sk.as_theta(theta)
    moves = actuated(sk)
    if not moves:
        raise CondyleError("The model has no movement to actuate.")
    return np.stack([m.state(th[..., m.finger, m.index])[0] for m in moves], axis=-1)


def _sub(parent, tag, **attrs):
    return ET.SubElement(parent, tag, {k: v for k, v in attrs.items() if v is not None})


def _body(parent, seg, mirror=False):
    pos = np.zeros(3)
    quat = None
    if seg.placement is not None:
        pos = seg.placement[:3, 3]
        x, y, z, w = Rotation.from_matrix(seg.placement[:3, :3]).as_quat()
        quat = xml_numbers([w, x, y, z])
    else:
        pos = np.array([0.0, 0.0, seg.offset + seg.movement.joint.along])
    body = _sub(parent, "body", name=seg.name, pos=xml_numbers(pos * MM), quat=quat)
    _sub(body, "inertial", pos=xml_numbers(seg.com * MM), mass=repr(seg.mass),
         diaginertia=xml_numbers(seg.inertia * MM * MM))
    m = seg.movement
    if m is not None:
        across, along, hinge = _axes(m, mirror)
        if not m.motion.is_exact:
            # the slides carry no motion of their own: undamped (the physics module)
            _sub(body, "joint", name=m.name + "_across", type="slide", axis=xml_numbers(across),
                 damping="0")
            _sub(body, "joint", name=m.name + "_along", type="slide", axis=xml_numbers(along),
                 damping="0")
            anchor = None
        else:
            # a circle: turn about its centre, a radius behind the contact point
            anchor = xml_numbers([0.0, 0.0, -m.motion.along * MM])
        _sub(body, "joint", name=m.name, type="hinge", axis=xml_numbers(hinge), pos=anchor,
             range=xml_numbers(m.phi_limits))
    if seg.twist is not None:  # a second hinge after the first, about the body's origin
        _sub(body, "joint", name=seg.twist.name, type="hinge", axis=xml_numbers(seg.twist.axis),
             range=xml_numbers(seg.twist.phi_limits))
    if seg.bone is not None:
        _sub(body, "geom", name=seg.name, type="capsule", size=repr(seg.radius * MM),
             fromto=xml_numbers(np.concatenate(seg.bone) * MM))
    for name, point in seg.sites:
        _sub(body, "site", name=name, pos=xml_numbers(point * MM), size=repr(SITE_SIZE))
    return body


def _comment(sk, result):
    lines = [
        f" Written by condyle {__version__} (condyle.export.to_mjcf): metres, radians, kg. ",
        " Each elliptic joint is a body with two slides (the contact point across and along the",
        " bone, relative to the straight joint) and a hinge whose angle is the frame angle phi",
        " (not condyle's joint angle theta; tan theta = (across/along)^2 tan phi), the slides",
        " tied to the hinge by quartic joint equalities fitted over the joint's range. A circular",
        " joint is an exact hinge at its centre. mj_kinematics ignores equalities: fill qpos",
        " with condyle.export.mjcf_qpos(finger, theta), slides exact.",
        " Worst contact-point error of the polynomials over each joint's range (mm):",
    ]
    lines += [f"   {k}: {v:.6g}" for k, v in result.max_error.items()]
    lines.append(f" Any site through the polynomials: within {result.bound:.6g} mm (their sum).")
    for k, v in result.coupling_error.items():
        lines.append(f" PIP-DIP coupling ({k} on the PIP hinge): worst {v:.6g} rad, "
                     f"{result.coupling_tip_error[k]:.6g} mm at the fingertip.")
    lines += [f" {m.name}: {m.ratio!r} times {m.driver} (a joint equality, exact): the "
              "metacarpal's conjunct pronation." for m in sk.derived_movements]
    for f, p in zip(sk.fingers, sk.prefixes, strict=True):
        lines.append(f" {p or 'finger'}: {f!r}")
    return "\n".join(lines) + "\n"


def _contact_exclusions(contact, sk, palm):
    """No contact between adjacent bones (past the bone-less abduction body), between
    metacarpals (side by side in the palm), or between the palm box and a metacarpal or
    a proximal phalanx."""
    bones = {s.name: s for s in sk.segments}
    for seg in sk.segments:
        parent = bones.get(seg.parent)
        while parent is not None and parent.bone is None:  # skip the bone-less abduction body
            parent = bones.get(parent.parent)
        if seg.bone is not None and parent is not None:
            _sub(contact, "exclude", body1=parent.name, body2=seg.name)
    metacarpals = [s.name for s in sk.segments if s.name.endswith("metacarpal")]
    for i, a in enumerate(metacarpals):
        for b in metacarpals[:i]:
            _sub(contact, "exclude", body1=b, body2=a)
    if palm:  # the proximal phalanges flex over the palm's soft edge, not into its box
        for seg in sk.segments:
            if seg.name.endswith(("metacarpal", "proximal")):
                _sub(contact, "exclude", body1="palm", body2=seg.name)


def _equalities(root, sk):
    eq = _sub(root, "equality")
    solref, solimp = xml_numbers(EQUALITY_SOLREF), xml_numbers(EQUALITY_SOLIMP)
    for m in sk.movements:
        if m.motion.is_exact:
            continue
        for side, coef in (("across", m.motion.coef_across), ("along", m.motion.coef_along)):
            _sub(eq, "joint", name=f"{m.name}_{side}", joint1=f"{m.name}_{side}",
                 joint2=m.name, polycoef=xml_numbers(np.pad(coef * MM, (0, 5 - len(coef)))),
                 solref=solref, solimp=solimp)
    for dip, pip, fit in sk.couplings:
        _sub(eq, "joint", name=f"{dip.name}_coupling", joint1=dip.name, joint2=pip.name,
             polycoef=xml_numbers(np.pad(fit.coef, (0, 5 - len(fit.coef)))), solref=solref,
             solimp=solimp)
    for m in sk.derived_movements:  # the thumb's conjunct pronation, k times CMC flexion
        _sub(eq, "joint", name=f"{m.name}_coupling", joint1=m.name, joint2=m.driver,
             polycoef=xml_numbers(conjunct_polycoef(m)), solref=solref, solimp=solimp)


#: Keyframe times when none are given: frames at this rate, Hz.
KEYFRAME_RATE = 100.0


def _keyframes(root, names, keyframes, times, actuated=()):
    """``<keyframe>``: one ``<key>`` per ``qpos`` row, the servos' controls at its hinges."""
    nq = sum(7 if n == BASE_NAME else 1 for n in names)
    qpos = as_finite_array(keyframes, "keyframes", last=(nq,))
    if qpos.ndim != 2:
        raise CondyleError(f"Expected `keyframes` to have shape (n_keys, {nq}), got "
                           f"{qpos.shape}.")
    times = (np.arange(len(qpos)) / KEYFRAME_RATE if times is None else
             as_finite_array(times, "times"))
    if times.shape != (len(qpos),):
        raise CondyleError(f"Expected `times` to have shape ({len(qpos)},), got {times.shape}.")
    address = np.cumsum([0] + [7 if n == BASE_NAME else 1 for n in names])
    columns = [address[names.index(n)] for n in actuated]
    keys = _sub(root, "keyframe")
    for k, (t, q) in enumerate(zip(times, qpos, strict=True)):
        _sub(keys, "key", name=f"frame{k}", time=repr(float(t)), qpos=xml_numbers(q),
             ctrl=xml_numbers(q[columns]) if columns else None)


def _actuators(root, sk):
    """A critically damped position servo on every actuated hinge (:mod:`.actuators`)."""
    gains = servo_gains(sk, lambda m: _axes(m, getattr(sk, "mirrored", False))[2])
    act = _sub(root, "actuator")
    for m in actuated(sk):
        kp, kv = gains[m.name]
        _sub(act, "position", name=m.name, joint=m.name, kp=repr(float(kp)), kv=repr(float(kv)),
             ctrlrange=xml_numbers(m.phi_limits))


def to_mjcf(model: Model, path: str | Path, *, base: str | None = None,
            keyframes: ArrayLike | None = None, times: ArrayLike | None = None,
            actuators: bool = False) -> MjcfExport:
    """Write a finger (or a skeleton of several) as an MJCF file for MuJoCo.

    Parameters
    ----------
    model : Finger, Hand or Skeleton
        The finger; a :class:`~condyle.Hand` (palm, thumb and four fingers); a
        :class:`~condyle.export.Skeleton` for several on a root.
    path : str or Path
        The output file (``.xml``), written whole or not at all.
    base : {"fixed", "free"}, optional
        The root welded to the world, or free (:mod:`condyle.export.base`);
        default fixed (free for a fitted hand).
    keyframes : array_like, shape (n_keys, nq), optional
        ``qpos`` rows (:func:`mjcf_qpos`, with the base's pose if free) written
        as ``<key>`` s ``frame0``, ``frame1``, ...
    times : array_like, shape (n_keys,), optional
        The keys' times, s; default ``k / KEYFRAME_RATE``.
    actuators : bool
        A position servo on every movement but the coupled DIPs, its control
        the hinge's angle (:mod:`condyle.export.actuators`, :func:`mjcf_ctrl`).

    Returns
    -------
    MjcfExport
        The path, the joint and site names and the polynomials' worst errors.

    Examples
    --------
    >>> import condyle, tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     res = to_mjcf(condyle.Finger.paper_elliptic(), pathlib.Path(folder) / "finger.xml")
    >>> res.joint_names[:3], round(res.max_error["mcp_flexion"], 3)
    (['mcp_abduction_across', 'mcp_abduction_along', 'mcp_abduction'], 0.072)
    """
    base = resolve_base(model, base)
    sk = as_skeleton(model)
    path = Path(path)
    result = MjcfExport(
        path=path,
        joint_names=mjcf_joint_names(sk, base),
        site_names=sk.site_names(),
        max_error=sk.max_error,
        bound=max(sum(m.motion.max_error for m in sk.movements if m.finger == k)
                  for k in range(len(sk.fingers))),
        coupling_error={d.name: f.max_error for d, _, f in sk.couplings},
        coupling_tip_error={d.name: f.max_tip_error for d, _, f in sk.couplings},
        base=base,
    )
    root = ET.Element("mujoco", model=sk.name)
    root.append(ET.Comment(_comment(sk, result)))
    _sub(root, "compiler", angle="radian", autolimits="true")
    _sub(root, "option", timestep=repr(TIMESTEP), gravity=xml_numbers(gravity_vector()),
         integrator=INTEGRATOR)
    default = _sub(root, "default")
    _sub(default, "joint", damping=repr(JOINT_DAMPING), solreflimit=xml_numbers(MJCF_LIMIT_SOLREF))
    _sub(default, "geom", rgba="0.85 0.7 0.6 1")
    world = _sub(root, "worldbody")
    bodies = {"": world}
    if base == "free":  # a light body at the root frame, free in the world
        pose = getattr(sk, "base_pose", None)  # a fit's first pose: qpos0 there
        start = base_mjcf_qpos(np.eye(4) if pose is None else pose)
        bodies[""] = _sub(world, "body", name=BASE_NAME, pos=xml_numbers(start[:3]),
                          quat=xml_numbers(start[3:]))
        _sub(bodies[""], "freejoint", name=BASE_NAME)
        _sub(bodies[""], "inertial", pos="0 0 0", mass=repr(VIRTUAL_MASS),
             diaginertia=xml_numbers(np.full(3, VIRTUAL_INERTIA * MM * MM)))
    for seg in sk.segments:
        bodies[seg.name] = _body(bodies[seg.parent], seg, getattr(sk, "mirrored", False))
    box = getattr(sk, "palm_box", None)
    if box is not None:  # the palm's box, in the hand frame (the palm's)
        _sub(bodies["palm"], "geom", name="palm", type="box", pos=xml_numbers(box[0] * MM),
             size=xml_numbers(box[1] * MM))
    _contact_exclusions(_sub(root, "contact"), sk, box is not None)
    _equalities(root, sk)
    if actuators:
        _actuators(root, sk)
    if keyframes is not None:
        _keyframes(root, result.joint_names, keyframes, times,
                   [m.name for m in actuated(sk)] if actuators else ())
    write_xml(path, root, declaration=False)
    return result
