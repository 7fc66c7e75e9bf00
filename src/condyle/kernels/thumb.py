"""The thumb's spatial chain: its record, its walk, its frames.

The finger's chain (:mod:`condyle.kernels.chain`) is planar after its Ad/Ab
joint. The thumb is not: its carpometacarpal (CMC) joint turns about two
axes that are neither orthogonal nor intersecting. This module walks such a
chain with 3x3 rotations, in the thumb's base frame (z along the metacarpal
at rest, y toward which flexion moves it, x = y cross z)::

    T = Rx(-q1) Tz(d) Ra(q2) Rz(-k q1) Tz(L0 - d) J_abd(q3) Tz(-c2) J_fe(q4) Tz(L1) J_fe(q5) Tz(L2)

* ``Rx(-q1)``: CMC flexion, a revolute joint about the x axis through the origin;
* ``Tz(d)``: the common normal of the two CMC axes, of length ``d`` (their
  separation), along the metacarpal;
* ``Ra(q2)``: CMC abduction, a revolute joint about ``a = (cos g, sin g, 0)``,
  at the angle ``g`` to the first axis (at ``g = 90`` degrees it is the y axis);
  positive ``q2`` turns about ``-a``, swinging the metacarpal toward -x;
* ``Rz(-k q1)``: the metacarpal's conjunct pronation, coupled to CMC flexion
  (``k`` rad per rad, no degree of freedom of its own): a turn about the
  metacarpal's own long axis, after the two CMC axes (``k = 0``: none);
* then the MCP (elliptic Ad/Ab and F/E, as a finger's), the proximal
  phalanx, the elliptic IP and the distal phalanx to the tip.

The elliptic joints are :mod:`condyle.kernels.ellipse`'s. Every function is
written once as a factory (:mod:`condyle.kernels.backend`): on numpy arrays
for batches, and compiled for the per-pose loops. It stands on the joint's
kernels alone, not on the finger's chain: the thumb (:mod:`condyle.hand.thumb`)
and the hand's marker kernels (:mod:`condyle.kernels.hand_markers`) take it from
here, the whole hand's loops (:mod:`condyle.kernels.spatial`) place it beside the
fingers.

The thumb's record, ``(d, g, L0, a_abd, c_abd, b_mcp, c_mcp, b_ip, c_ip, L1,
L2, k)``, is :data:`THUMB_FIELDS` in order (mm, rad for ``g``, rad/rad for ``k``).
"""

from __future__ import annotations

import numpy as np

from . import ellipse
from .backend import NUMPY

__all__ = [
    "THUMB_FIELDS",
    "THUMB_JOINT_ANGLES",
    "THUMB_JOINT_MOVES",
    "build",
    "pack_thumb",
    "thumb_frames",
    "walk_frames",
    "walk_np",
]

#: The thumb's record fields, in the order the kernels take them.
THUMB_FIELDS = (
    "cmc_separation", "cmc_angle", "metacarpal", "abd_across", "abd_along",
    "mcp_across", "mcp_along", "ip_across", "ip_along", "proximal", "distal",
    "cmc_pronation_coupling",
)
#: Frames of the walk that move with each of the five angles (the first frame it moves),
#: then with the conjunct pronation (driven by the first angle, :data:`THUMB_JOINT_ANGLES`).
THUMB_JOINT_MOVES = (1, 2, 4, 6, 8, 2)
#: The angle each joint of the walk turns by (the sixth, the pronation, by CMC flexion's).
THUMB_JOINT_ANGLES = (0, 1, 2, 3, 4, 0)
#: Where :func:`pack_thumb` puts the cos and sin of the CMC angle.
_COS, _SIN = len(THUMB_FIELDS), len(THUMB_FIELDS) + 1


def build(b):
    """The thumb's functions on back end ``b``: ``walk``."""
    jit, call = b.jit, b.call
    sincos, contact_frame, contact_jet = b.get(ellipse.build)[:3]

    @jit
    def row(r, M):
        # One row of R M.
        return (r[0] * M[0][0] + r[1] * M[1][0] + r[2] * M[2][0],
                r[0] * M[0][1] + r[1] * M[1][1] + r[2] * M[2][1],
                r[0] * M[0][2] + r[1] * M[1][2] + r[2] * M[2][2])

    # The turn and the shift are the walk's big repeated pieces: called, not inlined,
    # where the back end calls (the hand markers' kernels: see kernels.backend).
    @call
    def turn(R, ax, ay, az, c, s):
        # R times the rotation by (c, s) about the unit axis (ax, ay, az) (Rodrigues).
        k = 1.0 - c
        M = ((c + ax * ax * k, ax * ay * k - az * s, ax * az * k + ay * s),
             (ay * ax * k + az * s, c + ay * ay * k, ay * az * k - ax * s),
             (az * ax * k - ay * s, az * ay * k + ax * s, c + az * az * k))
        return (row(R[0], M), row(R[1], M), row(R[2], M))

    @call
    def shift(R, p, x, y, z):
        # The point p + R (x, y, z).
        return (p[0] + R[0][0] * x + R[0][1] * y + R[0][2] * z,
                p[1] + R[1][0] * x + R[1][1] * y + R[1][2] * z,
                p[2] + R[2][0] * x + R[2][1] * y + R[2][2] * z)

    @jit
    def abducted(t, R1, q1, q2):
        # The metacarpal's turn from R1 (after CMC flexion): CMC abduction, then the
        # conjunct pronation k q1 about its own long axis (+z), the one place it is made.
        s2, c2 = sincos(q2)
        # Positive abduction turns about -a: toward -x (palmar in the default hand).
        R2 = turn(R1, t[_COS], t[_SIN], 0.0, c2, -s2)
        sk, ck = sincos(t[11] * q1)
        return turn(R2, 0.0, 0.0, 1.0, ck, -sk)

    @jit
    def walk(t, q1, q2, q3, q4, q5):
        # Every frame (R, p) of the thumb, and per joint its axis in the world w, the
        # pivot o, the slide v and the turn rate dphi (d/dq of a distal point is
        # v + dphi w x (point - o)): one joint per angle, then the conjunct pronation
        # (turning by CMC flexion's angle, THUMB_JOINT_ANGLES).
        zero = 0.0 * q1
        one = zero + 1.0
        R0 = ((one, zero, zero), (zero, one, zero), (zero, zero, one))
        p0 = (zero, zero, zero)
        s1, c1 = sincos(q1)
        R1 = turn(R0, 1.0, 0.0, 0.0, c1, -s1)
        p2 = shift(R1, p0, 0.0, 0.0, t[0])
        ga, gb = t[_COS], t[_SIN]  # cos and sin of the CMC angle (pack_thumb)
        R2 = abducted(t, R1, q1, q2)
        p3 = shift(R2, p2, 0.0, 0.0, t[2] - t[0])
        # MCP Ad/Ab (x-z plane, about +y by phi) then back to the F/E centre.
        u3, z3, cp3, sp3, du3, dz3, dph3 = contact_jet(t[3], t[4], q3)
        p4 = shift(R2, p3, u3, 0.0, z3)
        R4 = turn(R2, 0.0, 1.0, 0.0, cp3, sp3)
        p5 = shift(R4, p4, 0.0, 0.0, -t[6])
        # MCP and IP F/E (y-z plane, about x by -phi).
        u4, z4, cp4, sp4, du4, dz4, dph4 = contact_jet(t[5], t[6], q4)
        p6 = shift(R4, p5, 0.0, u4, z4)
        R6 = turn(R4, 1.0, 0.0, 0.0, cp4, -sp4)
        p7 = shift(R6, p6, 0.0, 0.0, t[9])
        u5, z5, cp5, sp5, du5, dz5, dph5 = contact_jet(t[7], t[8], q5)
        p8 = shift(R6, p7, 0.0, u5, z5)
        R8 = turn(R6, 1.0, 0.0, 0.0, cp5, -sp5)
        p9 = shift(R8, p8, 0.0, 0.0, t[10])
        frames = ((R0, p0), (R1, p0), (R2, p2), (R2, p3), (R4, p4), (R4, p5), (R6, p6),
                  (R6, p7), (R8, p8), (R8, p9))
        z3v = (zero, zero, zero)
        joints = (
            ((-R0[0][0], -R0[1][0], -R0[2][0]), p0, z3v, one),
            (shift(R1, z3v, -ga, -gb, 0.0), p2, z3v, one),
            ((R2[0][1], R2[1][1], R2[2][1]), p4, shift(R2, z3v, du3, 0.0, dz3), dph3),
            ((-R4[0][0], -R4[1][0], -R4[2][0]), p6, shift(R4, z3v, 0.0, du4, dz4), dph4),
            ((-R6[0][0], -R6[1][0], -R6[2][0]), p8, shift(R6, z3v, 0.0, du5, dz5), dph5),
            ((-R2[0][2], -R2[1][2], -R2[2][2]), p2, z3v, zero + t[11]),
        )
        return frames, joints

    @jit
    def cmc(t, q1, q2):
        # The MCP head's frame (R, p) after the two CMC turns, without the joints.
        s1, c1 = sincos(q1)
        R1 = ((1.0, 0.0 * q1, 0.0 * q1), (0.0 * q1, c1, s1), (0.0 * q1, -s1, c1))
        R2 = abducted(t, R1, q1, q2)
        L = t[2] - t[0]
        return R2, (R2[0][2] * L, s1 * t[0] + R2[1][2] * L, c1 * t[0] + R2[2][2] * L)

    @jit
    def tip(t, q1, q2, finger_tip):
        # The tip: the MCP-onward part, ``finger_tip`` (x, y, z) in the MCP head's
        # frame (the finger's chain with a null DIP, see hand_tips), carried by the CMC.
        R, p = cmc(t, q1, q2)
        return shift(R, p, finger_tip[0], finger_tip[1], finger_tip[2])

    return walk, tip, turn, shift, contact_frame


_walk_np = NUMPY.get(build)[0]


def pack_thumb(t):
    """The thumb's record as the kernels take it: its fields, then cos and sin of the CMC angle."""
    t = tuple(float(v) for v in t)
    return (*t, float(np.cos(t[1])), float(np.sin(t[1])))


def walk_np(t, q):
    """:func:`build`'s ``walk`` on numpy for record ``t`` at ``q (..., 5)`` rad: its frames
    and its joints, as the walk returns them (no validation)."""
    q = np.asarray(q, dtype=float)
    return _walk_np(pack_thumb(t), *(q[..., k] for k in range(5)))


def walk_frames(frames):
    """The walk's frames (``build``'s ``walk``, numpy) as an array ``(..., 10, 4, 4)``."""
    shape = np.broadcast(*[np.asarray(x) for x in frames[9][0][0]]).shape
    out = np.zeros((*shape, len(frames), 4, 4))
    out[..., :, 3, 3] = 1.0
    for k, (R, p) in enumerate(frames):
        for i in range(3):
            for j in range(3):
                out[..., k, i, j] = R[i][j]
            out[..., k, i, 3] = p[i]
    return out


def thumb_frames(t, q):
    """Every frame of the thumb in its base frame, ``(..., 10, 4, 4)`` (numpy, no validation).

    ``t`` is the record (:data:`THUMB_FIELDS`), ``q (..., 5)`` rad; frames in
    the order of :data:`~condyle.geometry.THUMB_FRAME_NAMES`.
    """
    return walk_frames(walk_np(t, q)[0])
