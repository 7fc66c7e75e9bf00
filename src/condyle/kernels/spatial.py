"""The whole hand's fingertips in one loop, and points fixed in a digit and their derivatives.

The thumb's spatial chain (its record, its walk and frames) is
:mod:`condyle.kernels.thumb`'s, the fingers' planar one :mod:`condyle.kernels.chain`'s;
this module puts them together. :func:`hand_tips` is the whole hand's forward kinematics
in one compiled loop: the four fingers by the planar chain's ``tip`` and the thumb by its
walk, each placed on the palm by a rotation and an origin.
:func:`finger_points_and_jacobian` and :func:`thumb_points_and_jacobian` give any point
fixed in a digit's frames and its derivatives by the digit's angles (numpy). The thumb's
names (:data:`THUMB_FIELDS`, :func:`build`, :func:`pack_thumb`, :func:`thumb_frames`, ...)
are re-exported from :mod:`condyle.kernels.thumb`.
"""

from __future__ import annotations

import numpy as np

from . import backend, chain, ellipse
from .backend import NUMPY, compiled, entry
from .chain import BLOCK
from .thumb import (
    THUMB_FIELDS,
    THUMB_JOINT_ANGLES,
    THUMB_JOINT_MOVES,
    build,
    pack_thumb,
    thumb_frames,
    walk_frames,
    walk_np,
)

__all__ = [
    "THUMB_FIELDS",
    "THUMB_JOINT_ANGLES",
    "THUMB_JOINT_MOVES",
    "build",
    "finger_points_and_jacobian",
    "hand_tips",
    "hand_tips_compiled",
    "pack_thumb",
    "thumb_frames",
    "thumb_points_and_jacobian",
]

def thumb_points_and_jacobian(t, q, local):
    """Points fixed in the thumb's frames and their derivatives by the five angles.

    Parameters
    ----------
    t : sequence of float
        The thumb's record (:data:`THUMB_FIELDS`).
    q : ndarray, shape (..., 5)
        Angles, rad.
    local : sequence of (int, ndarray (3,))
        Per point, the index of the frame it is fixed in
        (:data:`~condyle.geometry.THUMB_FRAME_NAMES`) and its coordinates there, mm.

    Returns
    -------
    points : ndarray, shape (..., k, 3)
        In the base frame, mm.
    jac : ndarray, shape (..., k, 3, 5)
        ``d point / d q``, mm/rad.
    """
    frames, joints = walk_np(t, q)
    F = walk_frames(frames)
    shape = F.shape[:-3]
    joints = [tuple(np.broadcast_to(np.stack(np.broadcast_arrays(*x), axis=-1)
                                    if isinstance(x, tuple) else np.asarray(x), (*shape, 3)
                                    if isinstance(x, tuple) else shape) for x in joint)
              for joint in joints]
    return _attached(F, joints, local, THUMB_JOINT_MOVES, THUMB_JOINT_ANGLES)


_NB = compiled()

if _NB is not None:
    _tip_nb = _NB.get(build)[1]
    _finger_tip_nb = _NB.get(chain.build)[1]
    _unpack, _gather, _scatter = chain.unpack, chain.gather, chain.scatter

    @_NB.jit
    def _placed(o, row, R, P, x, y, z, j):  # pragma: no cover - compiled
        # Tip (x, y, z) of a digit's base frame into rows row..row+2 of o, in the hand frame.
        o[row, j] = P[0] + R[0, 0] * x + R[0, 1] * y + R[0, 2] * z
        o[row + 1, j] = P[1] + R[1, 0] * x + R[1, 1] * y + R[1, 2] * z
        o[row + 2, j] = P[2] + R[2, 0] * x + R[2, 1] * y + R[2, 2] * z

    # Called, not inlined: inlined, the loop compiled a finger's chain four times (12.5 s
    # of CPU against 7 s); a call per finger and block of poses costs nothing measurable.
    @backend.called
    def _finger_block(g, R, P, t, o, col, row, m):  # pragma: no cover - compiled
        for j in range(m):
            x, y, z = _finger_tip_nb(g, t[col, j], t[col + 1, j], t[col + 2, j], t[col + 3, j])
            _placed(o, row, R, P, x, y, z, j)

    @entry
    def _hand_loop(fg, fR, fo, tg, tR, to, q, out, start, stop):  # pragma: no cover
        # q (n, 21): thumb q0..q4, then 4 angles per finger; out (n, 15): the five tips'
        # x, y, z, digit after digit. As the finger's loop: structure-of-arrays blocks,
        # one digit at a time over a block (these loops vectorise), then the tips scattered.
        fingers = (_unpack(fg[0]), _unpack(fg[1]), _unpack(fg[2]), _unpack(fg[3]))
        gt = _unpack(fg[4])
        th = (tg[0], tg[1], tg[2], tg[3], tg[4], tg[5], tg[6], tg[7], tg[8], tg[9], tg[10],
              tg[11], tg[12], tg[13])
        t = np.empty((21, BLOCK))
        o = np.empty((15, BLOCK))
        for first in range(start, stop, BLOCK):
            m = _gather(q, first, stop, t)
            for j in range(m):
                x, y, z = _tip_nb(th, t[0, j], t[1, j],
                                  _finger_tip_nb(gt, t[2, j], t[3, j], t[4, j], 0.0))
                _placed(o, 0, tR, to, x, y, z, j)
            for k in range(4):  # (a loop, not four calls: constants would compile four)
                _finger_block(fingers[k], fR[k], fo[k], t, o, 5 + 4 * k, 3 + 3 * k, m)
            _scatter(o, first, m, out)


def thumb_as_finger(t):
    """The thumb from its MCP head as a finger record ``(12,)`` with a null DIP.

    The thumb's MCP (Ad/Ab and F/E) and IP are a finger's MCP and PIP; its DIP
    is given semi-axes (1, 0) mm and no bones, so that at ``theta4 = 0`` it
    adds nothing (contact at 0, no turn) and the finger's compiled chain
    gives the thumb's tip in its MCP head's frame: the same arithmetic, not a
    copy of it. (A record for the kernels only: a checked Geometry refuses zeros.)
    """
    d = dict(zip(THUMB_FIELDS, t, strict=True))
    return np.array([d["abd_across"], d["abd_along"], d["mcp_across"], d["mcp_along"],
                     d["ip_across"], d["ip_along"], 1.0, 0.0, d["metacarpal"], d["proximal"],
                     d["distal"], 0.0])


#: Hands below which an "auto" call whose loop would compile first (neither compiled in
#: this process nor in the disk cache) runs on numpy instead (:meth:`condyle.hand.Hand.fk`
#: by its landmarks): 2e4 hands take ~0.25 s there, the compile ~6 s (``benchmarks/cold.py``).
COLD_NUMPY_MAX = 20_000


def hand_tips_compiled(n):
    """Whether :func:`hand_tips` of ``n`` hands should run compiled, or numpy answer sooner
    (:func:`condyle.kernels.backend.use_compiled`'s rule, "auto")."""
    loop = _hand_loop if _NB is not None else None
    return backend.use_compiled("auto", loop=loop, n=n, cold_max=COLD_NUMPY_MAX)


def hand_tips(finger_geometries, finger_R, finger_o, thumb, thumb_R, thumb_o, q, workers=1):
    """The five tips ``(n, 5, 3)`` mm of hands ``q (n, 21)`` rad (compiled; no validation).

    ``finger_geometries`` are four :class:`~condyle.geometry.Geometry`
    records, ``finger_R (4, 3, 3)`` and ``finger_o (4, 3)`` place each finger's
    frame 0 in the hand frame; ``thumb`` is the thumb's record, ``thumb_R``
    ``(3, 3)`` and ``thumb_o (3,)`` place its base frame. Tips in the order
    thumb, index, middle, ring, little.
    """
    q = np.ascontiguousarray(q, dtype=float)
    n = q.shape[0]
    out = np.empty((n, 15))
    fg = np.array([*(chain.pack(g) for g in finger_geometries), thumb_as_finger(thumb)])
    args = (fg, np.ascontiguousarray(finger_R, float), np.ascontiguousarray(finger_o, float),
            np.array(pack_thumb(thumb)), np.ascontiguousarray(thumb_R, float),
            np.asarray(thumb_o, float))
    if n < chain.PARALLEL_MIN:
        _hand_loop(*args, q, out, 0, n)
    else:
        backend.run_chunks(lambda a, z: _hand_loop(*args, q, out, a, z), n,
                           backend.resolve_workers(workers))
    return out.reshape(n, 5, 3)


def _finger_joints(g, theta, F):
    """The finger's four joints as ``(w, o, v, dphi)`` from its frames ``F (..., 9, 4, 4)``."""
    contact_jet = NUMPY.get(ellipse.build)[2]
    semi = ((g.abd_across, g.abd_along), (g.mcp_across, g.mcp_along),
            (g.pip_across, g.pip_along), (g.dip_across, g.dip_along))
    joints = []
    # Each joint's proximal frame (the ellipse's centre) and its contact frame.
    for j, (prox, contact) in enumerate(((0, 1), (2, 3), (4, 5), (6, 7))):
        _, _, _, _, du, dz, dphi = contact_jet(*semi[j], theta[..., j])
        R = F[..., prox, :3, :3]
        if j == 0:  # Ad/Ab: x-z plane, about +y
            w, v = R[..., :, 1], R[..., :, 0] * du[..., None] + R[..., :, 2] * dz[..., None]
        else:  # F/E: y-z plane, about -x
            w, v = -R[..., :, 0], R[..., :, 1] * du[..., None] + R[..., :, 2] * dz[..., None]
        joints.append((w, F[..., contact, :3, 3], v, dphi))
    return joints


#: The first frame of the finger's chain each of its four angles moves.
_FINGER_MOVES = (1, 3, 5, 7)


def finger_points_and_jacobian(g, theta, local):
    """Points fixed in a finger's frames, and their derivatives by its four angles (numpy).

    :mod:`condyle.kernels.chain` differentiates the points of the flexion
    plane only (the PIP and DIP centres and the tip); a skin marker sits off
    that plane, so this takes any point ``x`` fixed in frame ``f`` (of
    :data:`condyle.FRAME_NAMES`): ``d p / d theta_j = v_j + dphi_j w_j x (p - o_j)``
    with joint j's slide ``v``, turn rate ``dphi``, axis ``w`` and contact ``o``.

    Returns points ``(..., k, 3)`` mm in frame 0 and ``jac (..., k, 3, 4)`` mm/rad.
    """
    theta = np.asarray(theta, dtype=float)
    F = chain.frames(g, theta)
    joints = _finger_joints(g, theta, F)
    return _attached(F, joints, local, _FINGER_MOVES)


def _attached(F, joints, local, moves, columns=None):
    # Joint j moves the frames from moves[j] on, by angle columns[j] (default j).
    columns = range(len(joints)) if columns is None else columns
    pts = np.stack([F[..., f, :3, :3] @ np.asarray(x, float) + F[..., f, :3, 3]
                    for f, x in local], axis=-2)
    jac = np.zeros((*pts.shape, max(columns) + 1))
    for k, (f, _) in enumerate(local):
        for j, (w, o, v, dphi) in enumerate(joints):
            if f >= moves[j]:
                jac[..., k, :, columns[j]] += v + np.asarray(dphi)[..., None] * np.cross(
                    w, pts[..., k, :] - o)
    return pts, jac
