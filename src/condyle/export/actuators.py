"""Position actuators for the MJCF: a servo on every movement that drives one.

``to_mjcf(..., actuators=True)`` writes a ``<position>`` actuator named after
each movement on its hinge (the frame angle phi, so its control is the
hinge's ``qpos``: :func:`condyle.export.mjcf.mjcf_ctrl`), except each finger's DIP, which follows
its PIP through the coupling equality (a servo there would fight it). Each
servo is a critically damped spring of :data:`SERVO_HZ` on the inertia it moves
at the rest pose: ``kp = (2 pi f)^2 I``, ``kv = 2 (2 pi f) I``, stiff enough that
a hand's weight bends no pose by more than a fraction of a millimetre
(``tests/test_export_actuators.py`` replays poses for a second).
"""

from __future__ import annotations

import numpy as np

from ..geometry import FRAME_NAMES
from ..hand.points import HAND_FRAME_NAMES

__all__ = ["SERVO_HZ", "actuated", "servo_gains"]

#: The servos' natural frequency, Hz: well above a finger's fall (a few Hz),
#: well below MuJoCo's step (2 pi f dt = 0.06 at 2.5e-4 s).
SERVO_HZ = 40.0
MM = 1e-3


def actuated(sk):
    """The movements that get a servo: all but each coupling's dependent DIP and the
    derived ones (the thumb metacarpal's conjunct pronation)."""
    dependent = {id(dip) for dip, _, _ in sk.couplings}
    return [m for m in sk.state_movements if id(m) not in dependent]


def _transforms(sk, theta):
    """Every segment's frame in the root frame at one state, mm: name to (4, 4)."""
    if getattr(sk, "hand", None) is not None:
        frames = sk.hand.frames(theta)
        return {s.name: frames[HAND_FRAME_NAMES.index(sk.frame_name(s))] for s in sk.segments}
    rows = sk.as_theta(theta)
    bases = [s.placement for s in sk.segments if s.placement is not None]
    out = {}
    for s in sk.segments:
        f = sk.fingers[s.finger].frames(rows[s.finger])
        out[s.name] = bases[s.finger] @ f[FRAME_NAMES.index(s.frame)]
    return out


def _rest(sk):
    q = np.array([m.default for m in sk.state_movements])
    if getattr(sk, "hand", None) is not None:
        return q
    return q.reshape(len(sk.fingers), 4)[0] if len(sk.fingers) == 1 else \
        q.reshape(len(sk.fingers), 4)


def servo_gains(sk, axes):
    """``(kp N m/rad, kv N m s/rad)`` per actuated movement name, from its inertia at rest.

    ``axes`` maps a movement to its hinge axis in its body's frame. The
    inertia is about the hinge through the body's origin, of every body it
    carries (each a solid cylinder's, by :class:`~condyle.export.Segment`).
    """
    T = _transforms(sk, _rest(sk))
    children = {}
    for s in sk.segments:
        children.setdefault(s.parent, []).append(s)
    omega = 2.0 * np.pi * SERVO_HZ
    gains = {}
    for m in actuated(sk):
        body = next(s for s in sk.segments if s.movement is m)
        axis = T[body.name][:3, :3] @ np.asarray(axes(m), dtype=float)
        origin = T[body.name][:3, 3]
        inertia, stack = 0.0, [body]
        while stack:
            s = stack.pop()
            stack += children.get(s.name, [])
            R = T[s.name][:3, :3]
            r = T[s.name][:3, :3] @ s.com + T[s.name][:3, 3] - origin
            lever = r - (r @ axis) * axis
            own = axis @ (R @ np.diag(s.inertia) @ R.T) @ axis
            inertia += (own + s.mass * (lever @ lever)) * MM * MM  # kg m^2
        gains[m.name] = (omega * omega * inertia, 2.0 * omega * inertia)
    return gains
