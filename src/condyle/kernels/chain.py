"""The finger's chain, written once: fingertip, landmarks, frames and their derivatives.

The chain (paper eqs. (6)-(9))::

    T = J_abd(theta1) Tz(-c2) J_fe(theta2) Tz(L1) J_fe(theta3) Tz(L2) J_fe(theta4) Tz(L3)

Ad/Ab is the only movement out of the flexion plane and every F/E axis is
parallel to frame 1's x axis, so after theta1 the rest is a planar chain in
frame 1's y-z plane. :func:`build`'s ``walk`` follows it once, carrying each
frame's heading as a cosine and sine (one sine and cosine per joint, no
inverse trigonometry), and keeps, per F/E joint, its contact point, its
heading, its bone's end and the derivatives by its angle. Everything else is
read off that walk: the tip, the landmarks (the PIP and DIP ellipse centres
and the tip), every frame, and the derivatives by the angles. In compiled
loops the parts a caller does not use are removed by the compiler, so the
forward kinematics pays nothing for the derivatives.

A chain with non-parallel axes (a thumb's skew CMC) would be a second walk
beside this one, built on the same :mod:`condyle.kernels.ellipse` joint and
the same back end, feeding the same read-offs of frames and points.

The geometry is a :class:`condyle.geometry.Geometry` (named fields, mm);
angles are rad.
"""

from __future__ import annotations

import functools

import numpy as np

from ..geometry import Geometry
from . import backend, ellipse
from .backend import NUMPY, compiled, entry

__all__ = [
    "BLOCK",
    "build",
    "fingertip",
    "fingertip_and_jacobian",
    "frames",
    "landmarks",
    "landmarks_and_jacobian",
    "landmarks_geometry_jacobian",
    "pack",
    "planar_tip",
]

#: Poses per structure-of-arrays block of the compiled forward kinematics: the loop
#: over a block's poses is what the compiler vectorises.
BLOCK = 256
#: Batches below this run on the calling thread whatever ``workers`` says.
PARALLEL_MIN = 2 * backend.CHUNK


def build(b):
    """The chain's functions on back end ``b``: ``walk``, ``tip``, ``tip_jac``, ``points``."""
    jit, call = b.jit, b.call
    _, _, contact_jet, _ = b.get(ellipse.build)

    @call  # called where the back end calls (the hand markers' kernels), else inlined
    def joint(Y, Z, ch, sh, across, along, theta, length):
        # One F/E joint and its bone, from the proximal frame's origin (Y, Z) and
        # heading (ch, sh). Returns the contact point (Yo, Zo), the new heading, the
        # bone's end, and the contact's slide (dY, dZ) and turn dphi per rad.
        u, z, cp, sp, du, dz, dphi = contact_jet(across, along, theta)
        Yo = Y + u * ch + z * sh
        Zo = Z - u * sh + z * ch
        ch2 = ch * cp - sh * sp
        sh2 = sh * cp + ch * sp
        return (Yo, Zo, ch2, sh2, Yo + length * sh2, Zo + length * ch2,
                du * ch + dz * sh, -du * sh + dz * ch, dphi)

    @jit
    def walk(g, t2, t3, t4):
        # The planar chain from the MCP F/E centre, (0, -c2) in frame 1, heading 0.
        mcp = joint(0.0, -g.mcp_along, 1.0, 0.0, g.mcp_across, g.mcp_along, t2, g.proximal)
        pip = joint(mcp[4], mcp[5], mcp[2], mcp[3], g.pip_across, g.pip_along, t3,
                    g.intermediate)
        dip = joint(pip[4], pip[5], pip[2], pip[3], g.dip_across, g.dip_along, t4, g.distal)
        return mcp, pip, dip

    @jit
    def tip(g, t1, t2, t3, t4):
        # Ad/Ab last: a planar point (Y, Z) is (u1 + Z sin phi1, Y, z1 + Z cos phi1).
        _, _, dip = walk(g, t2, t3, t4)
        u1, z1, c1, s1, _, _, _ = contact_jet(g.abd_across, g.abd_along, t1)
        return u1 + dip[5] * s1, dip[4], z1 + dip[5] * c1

    @jit
    def moved(j, Y, Z, s1, c1):
        # d point / d theta of F/E joint j, for a point (Y, Z) distal to it: the
        # contact slides, and everything distal turns about it by dphi.
        jY = j[6] + j[8] * (Z - j[1])
        jZ = j[7] - j[8] * (Y - j[0])
        return jZ * s1, jY, jZ * c1

    @jit
    def turned(abd, Z):
        # d point / d theta1 of a planar point at Z: the Ad/Ab contact slides and turns.
        _, _, c1, s1, du1, dz1, dph1 = abd
        return du1 + Z * c1 * dph1, 0.0 * Z, dz1 - Z * s1 * dph1

    @jit
    def point(abd, Y, Z, d2, d3, d4):
        # A planar point (Y, Z) in frame 0, and its derivatives by theta1..theta4
        # given those by the F/E angles: ((x, y, z), (d x, d y, d z)).
        d1 = turned(abd, Z)
        return ((abd[0] + Z * abd[3], Y, abd[1] + Z * abd[2]),
                ((d1[0], d2[0], d3[0], d4[0]), (d1[1], d2[1], d3[1], d4[1]),
                 (d1[2], d2[2], d3[2], d4[2])))

    @jit
    def points(g, t1, t2, t3, t4):
        # PIP centre, DIP centre and tip, each as point() gives it.
        mcp, pip, dip = walk(g, t2, t3, t4)
        abd = contact_jet(g.abd_across, g.abd_along, t1)
        c1, s1 = abd[2], abd[3]
        zero = (0.0 * t1, 0.0 * t1, 0.0 * t1)
        Y, Z = mcp[4], mcp[5]
        at_pip = point(abd, Y, Z, moved(mcp, Y, Z, s1, c1), zero, zero)
        Y, Z = pip[4], pip[5]
        at_dip = point(abd, Y, Z, moved(mcp, Y, Z, s1, c1), moved(pip, Y, Z, s1, c1), zero)
        Y, Z = dip[4], dip[5]
        at_tip = point(abd, Y, Z, moved(mcp, Y, Z, s1, c1), moved(pip, Y, Z, s1, c1),
                       moved(dip, Y, Z, s1, c1))
        return at_pip, at_dip, at_tip

    @jit
    def tip_jac(g, t1, t2, t3, t4):
        # The tip and its Jacobian (3, 4): rows x, y, z, columns theta1..theta4.
        return points(g, t1, t2, t3, t4)[2]

    return walk, tip, tip_jac, points


_walk_np, _tip_np, _tip_jac_np, _points_np = NUMPY.get(build)


@functools.lru_cache(maxsize=64)
def pack(g):
    """The record as the compiled loops take it: its fields in order, ``(12,)`` mm.

    Compiled code gets an array (a named tuple costs microseconds per call to
    type) and makes the record again from it (``unpack``, in the loops).
    """
    out = np.array(g, dtype=float)
    out.setflags(write=False)
    return out

_NB = compiled()

if _NB is not None:
    _walk_nb, _tip_nb, _tip_jac_nb, _points_nb = _NB.get(build)

    @_NB.jit
    def unpack(ga):  # pragma: no cover - compiled
        return Geometry(ga[0], ga[1], ga[2], ga[3], ga[4], ga[5], ga[6], ga[7], ga[8], ga[9],
                        ga[10], ga[11])

    @_NB.jit
    def gather(rows, first, stop, block):  # pragma: no cover - compiled
        # The next block: rows first.. (before stop) of rows (n, k) into the columns of
        # block (k, BLOCK); returns how many it took, m (the columns 0..m-1).
        m = min(block.shape[1], stop - first)
        for j in range(m):
            for k in range(block.shape[0]):
                block[k, j] = rows[first + j, k]
        return m

    @_NB.jit
    def scatter(block, first, m, rows):  # pragma: no cover - compiled
        # Columns 0..m-1 of block (k, BLOCK) back into rows first..first+m-1 of rows (n, k).
        for j in range(m):
            for k in range(block.shape[0]):
                rows[first + j, k] = block[k, j]

    @entry
    def _fk_loop(ga, theta, out, start, stop):  # pragma: no cover - compiled
        g = unpack(ga)
        # Structure-of-arrays blocks: gather a block's angles, run the chain over the
        # block (this loop vectorises), scatter the tips.
        t = np.empty((4, BLOCK))
        o = np.empty((3, BLOCK))
        for first in range(start, stop, BLOCK):
            m = gather(theta, first, stop, t)
            for j in range(m):
                x, y, z = _tip_nb(g, t[0, j], t[1, j], t[2, j], t[3, j])
                o[0, j] = x
                o[1, j] = y
                o[2, j] = z
            scatter(o, first, m, out)

    @entry
    def _jac_loop(ga, theta, tip, jac, start, stop):  # pragma: no cover - compiled
        g = unpack(ga)
        for i in range(start, stop):
            p, d = _tip_jac_nb(g, theta[i, 0], theta[i, 1], theta[i, 2], theta[i, 3])
            for r in range(3):
                tip[i, r] = p[r]
                for c in range(4):
                    jac[i, r, c] = d[r][c]

    @entry
    def _points_loop(ga, theta, pts, jac, start, stop):  # pragma: no cover - compiled
        g = unpack(ga)
        for i in range(start, stop):
            lms = _points_nb(g, theta[i, 0], theta[i, 1], theta[i, 2], theta[i, 3])
            for k in range(3):
                p, d = lms[k]
                for r in range(3):
                    pts[i, k, r] = p[r]
                    for c in range(4):
                        jac[i, k, r, c] = d[r][c]


#: Poses below which an "auto" call whose loop would compile first (neither compiled in this
#: process nor in the disk cache) runs on numpy instead: 1e5 poses take ~15 ms there, the
#: compile ~1.4 s (benchmarks/cold.py).
COLD_NUMPY_MAX = 100_000


def _compiled(backend_name, loop=None, n=0):
    return backend.use_compiled(backend_name, loop=loop, n=n, cold_max=COLD_NUMPY_MAX)


def _run(loop, g, flat, outs, workers):
    """Run a compiled loop over ``flat (n, 4)``: on this thread, or chunked on ``workers``."""
    n = flat.shape[0]
    if not flat.flags.c_contiguous:
        flat = np.ascontiguousarray(flat)
    if n < PARALLEL_MIN:
        loop(pack(g), flat, *outs, 0, n)
    else:
        ga = pack(g)
        backend.run_chunks(lambda a, z: loop(ga, flat, *outs, a, z), n,
                           backend.resolve_workers(workers))


def _columns(theta):
    return theta[:, 0], theta[:, 1], theta[:, 2], theta[:, 3]


def _stack(rows):
    """Nested tuples of ``(n,)`` arrays (or scalars) into one array ``(n, *shape)``."""
    if isinstance(rows, tuple | list):
        return np.stack(np.broadcast_arrays(*[_stack(r) for r in rows]), axis=1)
    return np.asarray(rows)


def fingertip(g, theta, backend="auto", workers=1):
    """Fingertips ``(..., 3)`` mm for angles ``(..., 4)`` rad (no validation).

    ``backend`` is ``"auto"`` (compiled where numba is installed), ``"numba"``
    or ``"numpy"``; ``workers`` threads share a large batch (None: every core).
    """
    theta = np.asarray(theta, dtype=float)
    if (theta.ndim == 1 and backend == "auto" and _NB is not None and theta.flags.c_contiguous
            and (_fk_loop.overloads or _compiled(backend, _fk_loop))):
        # One pose: the shortest way to the compiled loop (each step costs a fraction of
        # a microsecond, and a call of one pose is a few).
        out = np.empty((1, 3))
        _fk_loop(pack(g), theta.reshape(1, 4), out, 0, 1)
        return out[0]
    batch = theta.shape[:-1]
    flat = theta if theta.ndim == 2 else theta.reshape(-1, 4)
    if _compiled(backend, _NB and _fk_loop, flat.shape[0]):
        out = np.empty((flat.shape[0], 3))
        _run(_fk_loop, g, flat, (out,), workers)
    else:
        out = _stack(_tip_np(g, *_columns(flat)))
    return out if theta.ndim == 2 else out.reshape(*batch, 3)


def fingertip_and_jacobian(g, theta, backend="auto", workers=1):
    """Fingertips ``(..., 3)`` mm and Jacobians ``(..., 3, 4)`` mm/rad (no validation)."""
    theta = np.asarray(theta, dtype=float)
    batch = theta.shape[:-1]
    flat = theta.reshape(-1, 4)
    n = flat.shape[0]
    if _compiled(backend, _NB and _jac_loop, n):
        tip, jac = np.empty((n, 3)), np.empty((n, 3, 4))
        _run(_jac_loop, g, flat, (tip, jac), workers)
    else:
        p, d = _tip_jac_np(g, *_columns(flat))
        tip, jac = _stack(p).reshape(n, 3), _stack(d).reshape(n, 3, 4)
    return tip.reshape(*batch, 3), jac.reshape(*batch, 3, 4)


def landmarks_and_jacobian(g, theta, backend="auto", workers=1):
    """PIP centre, DIP centre and tip ``(..., 3, 3)`` mm, and ``d / d theta`` ``(..., 3, 3, 4)``.

    ``jac[..., k, i, j]`` is the derivative of landmark k's coordinate i by
    theta_(j+1), mm/rad.
    """
    theta = np.asarray(theta, dtype=float)
    batch = theta.shape[:-1]
    flat = theta.reshape(-1, 4)
    n = flat.shape[0]
    if _compiled(backend, _NB and _points_loop, n):
        pts, jac = np.empty((n, 3, 3)), np.empty((n, 3, 3, 4))
        _run(_points_loop, g, flat, (pts, jac), workers)
    else:
        lms = _points_np(g, *_columns(flat))
        pts = _stack([lm[0] for lm in lms]).reshape(n, 3, 3)
        jac = _stack([lm[1] for lm in lms]).reshape(n, 3, 3, 4)
    return pts.reshape(*batch, 3, 3), jac.reshape(*batch, 3, 3, 4)


def landmarks(g, theta, backend="auto", workers=1):
    """PIP centre, DIP centre and tip ``(..., 3, 3)`` mm for angles ``(..., 4)`` rad."""
    return landmarks_and_jacobian(g, theta, backend, workers)[0]


def planar_tip(g, t2, t3, t4):
    """The tip ``(Y, Z)`` in frame 1's flexion plane and its heading ``(cos, sin)`` (numpy)."""
    _, _, dip = _walk_np(g, t2, t3, t4)
    return dip[4], dip[5], dip[2], dip[3]


def frames(g, theta):
    """Every frame of the chain as transforms to frame 0, ``(..., 9, 4, 4)``.

    In order: frame 0, the Ad/Ab contact, the MCP F/E centre, the proximal
    phalanx's base, the PIP centre, the intermediate's base, the DIP centre,
    the distal's base, the fingertip. A frame of the flexion plane at
    ``(Y, Z)`` with heading psi is, in frame 0, the rotation ``R_y(phi1)
    R_x(-psi)`` and the point ``(u1 + Z sin phi1, Y, z1 + Z cos phi1)``.
    """
    theta = np.asarray(theta, dtype=float)
    t1, t2, t3, t4 = (theta[..., k] for k in range(4))
    mcp, pip, dip = _walk_np(g, t2, t3, t4)
    u1, z1, c1, s1, _, _, _ = _tip_abd(g, t1)
    one, zero = np.ones_like(t1), np.zeros_like(t1)
    # (Y, Z, cos psi, sin psi) of frames 1..8 in frame 1's flexion plane.
    planar = [(zero, zero, one, zero), (zero, zero - g.mcp_along, one, zero)]
    for j in (mcp, pip, dip):
        planar += [(j[0], j[1], j[2], j[3]), (j[4], j[5], j[2], j[3])]
    out = np.zeros((*t1.shape, 9, 4, 4))
    out[..., :, 3, 3] = 1.0
    out[..., 0, :3, :3] = np.eye(3)
    for k, (Y, Z, ch, sh) in enumerate(planar, start=1):
        R = out[..., k, :3, :3]
        R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = c1, -s1 * sh, s1 * ch
        R[..., 1, 1], R[..., 1, 2] = ch, sh
        R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = -s1, -c1 * sh, c1 * ch
        out[..., k, 0, 3] = u1 + Z * s1
        out[..., k, 1, 3] = Y
        out[..., k, 2, 3] = z1 + Z * c1
    return out


def _tip_abd(g, t1):
    _, _, contact_jet, _ = NUMPY.get(ellipse.build)
    return contact_jet(g.abd_across, g.abd_along, t1)


# The F/E joints in the order of the walk: the record's prefix of their semi-axes, their
# bone.
_FE = (("mcp", "proximal"), ("pip", "intermediate"), ("dip", "distal"))


def landmarks_geometry_jacobian(g, theta):
    """``d landmarks / d geometry``: PIP centre, DIP centre and tip by every field of ``g``.

    Returns ``(..., 3, 3, 12)``: landmark, coordinate, field in the order of
    :class:`~condyle.geometry.Geometry` (mm/mm; the metacarpal's column is 0).
    The same read-off of the walk as the derivatives by the angles: a change of
    a joint's semi-axes slides its contact point and turns everything distal
    about it; a bone's length moves everything distal along the bone; the MCP
    F/E ``along`` also shifts the chain's start, (0, -c2) in frame 1.
    """
    theta = np.asarray(theta, dtype=float)
    t1 = theta[..., 0]
    walk = _walk_np(g, theta[..., 1], theta[..., 2], theta[..., 3])
    _, _, c1, s1, _, _, _ = _tip_abd(g, t1)
    _, _, _, shape = NUMPY.get(ellipse.build)
    fields = {name: k for k, name in enumerate(Geometry._fields)}
    out = np.zeros((*t1.shape, 3, 3, len(fields)))

    def put(k, field, dY, dZ):
        # A planar derivative (dY, dZ) of landmark k into frame 0 (after Ad/Ab).
        out[..., k, 0, fields[field]] += dZ * s1
        out[..., k, 1, fields[field]] += dY
        out[..., k, 2, fields[field]] += dZ * c1

    da1 = shape(g.abd_across, g.abd_along, t1)
    heading = (1.0, 0.0)
    for j, ((prefix, bone), joint) in enumerate(zip(_FE, walk, strict=True)):
        ch, sh = heading
        partial = shape(getattr(g, f"{prefix}_across"), getattr(g, f"{prefix}_along"),
                        theta[..., j + 1])
        for k in range(j, 3):
            Y, Z = walk[k][4], walk[k][5]
            for axis, (du, dz, dphi) in (("across", partial[:3]), ("along", partial[3:])):
                put(k, f"{prefix}_{axis}", du * ch + dz * sh + dphi * (Z - joint[1]),
                    -du * sh + dz * ch - dphi * (Y - joint[0]))
            put(k, bone, joint[3], joint[2])
        heading = (joint[2], joint[3])
    for k in range(3):
        Z = walk[k][5]
        put(k, "mcp_along", 0.0, -1.0)
        for axis, (du, dz, dphi) in (("across", da1[:3]), ("along", da1[3:])):
            out[..., k, 0, fields[f"abd_{axis}"]] += du + Z * c1 * dphi
            out[..., k, 2, fields[f"abd_{axis}"]] += dz - Z * s1 * dphi
    return out
