"""The finger's chain, written once, run by numpy or compiled by numba.

The finger's structure makes its forward kinematics cheap: Ad/Ab is the only
movement out of the flexion plane and every F/E axis is parallel to frame 1's
x axis, so once theta1 is applied the rest is a planar chain in frame 1's y-z
plane (MODEL.md, "Structure worth using"). The functions here walk that chain
with scalar-or-array arithmetic only, so the same source serves two back ends:

* numpy: called with arrays of angles, used for small batches and whenever
  numba is not installed;
* numba: the same functions compiled (``fastmath``, ``cache``) and called in
  one loop over poses; about three times faster than numpy on large batches
  because it needs no temporaries.

The parameter vector ``p`` is the paper's 12-vector,
``a1 c1 c2 b2 b4 c4 c5 b5 L0 L1 L2 L3`` (mm).
"""

from __future__ import annotations

import os

import numpy as np

from .joint import ellipse_contact_frame, ellipse_contact_jet

__all__ = ["HAVE_NUMBA", "fingertip", "fingertip_and_jacobian", "landmarks", "planar_tip"]

#: Batches smaller than this run on numpy; larger ones on the compiled kernel.
COMPILED_MIN_BATCH = 256

try:  # numba is a dependency, but keep condyle importable where it has no wheel
    if os.environ.get("CONDYLE_DISABLE_NUMBA"):
        raise ImportError("disabled by CONDYLE_DISABLE_NUMBA")
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None
    HAVE_NUMBA = False


def _identity(func):
    return func


def _build(contact, contact_jet, jit=_identity):
    """Return the chain functions built on the given joint functions.

    ``contact`` is :func:`~condyle.joint.ellipse_contact_frame` and
    ``contact_jet`` :func:`~condyle.joint.ellipse_contact_jet` (the same with
    derivatives), as they are (numpy) or compiled; ``jit`` compiles each
    function built here.
    The heading of each frame is carried as its cosine and sine, so that the
    chain needs one sine and cosine per joint and no inverse trigonometry.
    """

    @jit
    def advance(Y, Z, ch, sh, u, z, cphi, sphi, length):
        # One F/E joint's contact (u, z) and turn (cphi, sphi), then its bone,
        # in frame 1's y-z plane. (Y, Z) is the proximal frame's origin and
        # (ch, sh) the cosine and sine of its heading, from +z toward +y.
        Yo = Y + u * ch + z * sh
        Zo = Z - u * sh + z * ch
        ch2 = ch * cphi - sh * sphi
        sh2 = sh * cphi + ch * sphi
        return Yo + length * sh2, Zo + length * ch2, ch2, sh2, Yo, Zo

    @jit
    def step(Y, Z, ch, sh, across, along, theta, length):
        u, z, cphi, sphi = contact(across, along, theta)
        return advance(Y, Z, ch, sh, u, z, cphi, sphi, length)

    @jit
    def planar_tip(p, t2, t3, t4):
        # The tip in frame 1's y-z plane and its heading, from the MCP F/E centre.
        Y, Z, ch, sh, _, _ = step(0.0, -p[2], 1.0, 0.0, p[3], p[2], t2, p[9])
        Y, Z, ch, sh, _, _ = step(Y, Z, ch, sh, p[4], p[5], t3, p[10])
        Y, Z, ch, sh, _, _ = step(Y, Z, ch, sh, p[7], p[6], t4, p[11])
        return Y, Z, ch, sh

    @jit
    def fingertip(p, t1, t2, t3, t4):
        # Ad/Ab last: tip = (u1 + Z sin ph1, Y, z1 + Z cos ph1).
        u1, z1, c1, s1 = contact(p[0], p[1], t1)
        Y, Z, _, _ = planar_tip(p, t2, t3, t4)
        return u1 + Z * s1, Y, z1 + Z * c1

    @jit
    def fingertip_and_jacobian(p, t1, t2, t3, t4):
        # Forward pass, keeping each F/E joint's distal origin and heading.
        u, z, cp, sp, du2, dz2, dph2 = contact_jet(p[3], p[2], t2)
        Y1, Z1, ch1, sh1, Yo2, Zo2 = advance(0.0, -p[2], 1.0, 0.0, u, z, cp, sp, p[9])
        u, z, cp, sp, du3, dz3, dph3 = contact_jet(p[4], p[5], t3)
        Y2, Z2, ch2, sh2, Yo3, Zo3 = advance(Y1, Z1, ch1, sh1, u, z, cp, sp, p[10])
        u, z, cp, sp, du4, dz4, dph4 = contact_jet(p[7], p[6], t4)
        Y, Z, _, _, Yo4, Zo4 = advance(Y2, Z2, ch2, sh2, u, z, cp, sp, p[11])
        # d tip / d theta_k = R(psi_{k-1}) (du, dz) + dphi * perp(tip - O_k):
        # the contact point slides, and everything distal turns about O_k.
        jY2 = du2 + dph2 * (Z - Zo2)
        jZ2 = dz2 - dph2 * (Y - Yo2)
        jY3 = du3 * ch1 + dz3 * sh1 + dph3 * (Z - Zo3)
        jZ3 = -du3 * sh1 + dz3 * ch1 - dph3 * (Y - Yo3)
        jY4 = du4 * ch2 + dz4 * sh2 + dph4 * (Z - Zo4)
        jZ4 = -du4 * sh2 + dz4 * ch2 - dph4 * (Y - Yo4)
        u1, z1, c1, s1, du1, dz1, dph1 = contact_jet(p[0], p[1], t1)
        tip = (u1 + Z * s1, Y, z1 + Z * c1)
        jac = (
            (du1 + Z * c1 * dph1, jZ2 * s1, jZ3 * s1, jZ4 * s1),
            (0.0 * t1, jY2, jY3, jY4),
            (dz1 - Z * s1 * dph1, jZ2 * c1, jZ3 * c1, jZ4 * c1),
        )
        return tip, jac

    @jit
    def landmarks(p, t1, t2, t3, t4):
        # PIP and DIP ellipse centres and the tip, as (x, y, z) triples.
        Y1, Z1, ch, sh, _, _ = step(0.0, -p[2], 1.0, 0.0, p[3], p[2], t2, p[9])
        Y2, Z2, ch, sh, _, _ = step(Y1, Z1, ch, sh, p[4], p[5], t3, p[10])
        Y3, Z3, _, _, _, _ = step(Y2, Z2, ch, sh, p[7], p[6], t4, p[11])
        u1, z1, c1, s1 = contact(p[0], p[1], t1)
        return (
            (u1 + Z1 * s1, Y1, z1 + Z1 * c1),
            (u1 + Z2 * s1, Y2, z1 + Z2 * c1),
            (u1 + Z3 * s1, Y3, z1 + Z3 * c1),
        )

    return planar_tip, fingertip, fingertip_and_jacobian, landmarks


planar_tip, _fingertip_np, _fingertip_and_jacobian_np, _landmarks_np = _build(
    ellipse_contact_frame, ellipse_contact_jet
)

if HAVE_NUMBA:
    _jit = numba.njit(cache=True, fastmath=True, nogil=True)
    _planar_tip_nb, _tip_nb, _tipjac_nb, _landmarks_nb = _build(
        _jit(ellipse_contact_frame), _jit(ellipse_contact_jet), _jit
    )

    @numba.njit(cache=True, fastmath=True, nogil=True)
    def _fk_loop(p, theta, out):  # pragma: no cover - compiled
        for i in range(theta.shape[0]):
            x, y, z = _tip_nb(p, theta[i, 0], theta[i, 1], theta[i, 2], theta[i, 3])
            out[i, 0] = x
            out[i, 1] = y
            out[i, 2] = z

    @numba.njit(cache=True, fastmath=True, nogil=True)
    def _jac_loop(p, theta, out_tip, out_jac):  # pragma: no cover - compiled
        for i in range(theta.shape[0]):
            tip, jac = _tipjac_nb(p, theta[i, 0], theta[i, 1], theta[i, 2], theta[i, 3])
            for r in range(3):
                out_tip[i, r] = tip[r]
                for c in range(4):
                    out_jac[i, r, c] = jac[r][c]


def _use_compiled(n, backend):
    if backend == "numpy" or not HAVE_NUMBA:
        return False
    return backend == "numba" or n >= COMPILED_MIN_BATCH


def fingertip(p, theta, backend="auto"):
    """Fingertips ``(..., 3)`` mm for angles ``(..., 4)`` rad (no validation).

    ``backend`` is ``"auto"`` (numba for large batches), ``"numba"`` or ``"numpy"``.
    """
    theta = np.asarray(theta, dtype=float)
    batch = theta.shape[:-1]
    flat = theta.reshape(-1, 4)
    if _use_compiled(flat.shape[0], backend):
        out = np.empty((flat.shape[0], 3))
        _fk_loop(p, np.ascontiguousarray(flat), out)
        return out.reshape(*batch, 3)
    x, y, z = _fingertip_np(p, flat[:, 0], flat[:, 1], flat[:, 2], flat[:, 3])
    return np.stack([x, y, z], axis=-1).reshape(*batch, 3)


def fingertip_and_jacobian(p, theta, backend="auto"):
    """Fingertips ``(..., 3)`` and Jacobians ``(..., 3, 4)`` (no validation)."""
    theta = np.asarray(theta, dtype=float)
    batch = theta.shape[:-1]
    flat = theta.reshape(-1, 4)
    n = flat.shape[0]
    if _use_compiled(n, backend):
        tip = np.empty((n, 3))
        jac = np.empty((n, 3, 4))
        _jac_loop(p, np.ascontiguousarray(flat), tip, jac)
    else:
        t, j = _fingertip_and_jacobian_np(p, flat[:, 0], flat[:, 1], flat[:, 2], flat[:, 3])
        tip = np.stack(t, axis=-1)
        jac = np.stack([np.stack(row, axis=-1) for row in j], axis=-2)
    return tip.reshape(*batch, 3), jac.reshape(*batch, 3, 4)


def landmarks(p, theta):
    """PIP centre, DIP centre and tip ``(..., 3, 3)`` mm for angles ``(..., 4)`` rad.

    Numpy only: used by fits over many frames, where it is not the bottleneck.
    """
    theta = np.asarray(theta, dtype=float)
    t = [theta[..., k] for k in range(4)]
    pts = _landmarks_np(p, *t)
    return np.stack([np.stack(np.broadcast_arrays(*pt), axis=-1) for pt in pts], axis=-2)
