"""One elliptic joint's maths, and a sine, cosine and arctangent the compiler can vectorise.

The joint (the conventions of :mod:`condyle.joint`): for the joint angle
theta, the contact point on the ellipse of semi-axes ``across`` and ``along``
is ``r (sin theta, cos theta)`` with
``r = across along / sqrt((along sin)^2 + (across cos)^2)``, and the distal
frame turns by phi, the direction of the ellipse's normal
``(across^2 cos theta, along^2 sin theta)`` (paper eqs. (1)-(4) in forms that
hold for every theta). The chain needs only phi's cosine and sine, which come
straight from that normal: no inverse trigonometry.

:func:`build` is the factory (see :mod:`condyle.kernels.backend`). On the
numpy back end its ``sincos`` is numpy's; compiled, it is :func:`poly_sincos`,
pure arithmetic (a Cody-Waite reduction by pi/2 and fdlibm's minimax
polynomials, the quadrant chosen by exact multiplications by 0 or 1), so that
a loop over poses vectorises instead of calling libm per element; it agrees
with :func:`numpy.sin` and :func:`numpy.cos` to 1 ulp for ``|x| < 1e5`` rad.
"""

from __future__ import annotations

import numpy as np

__all__ = ["build", "build_trig", "make_atan2", "poly_atan2", "poly_sincos"]

# pi/2 in two parts (the first with 33 significant bits, so that k * PIO2_HI is exact
# for |k| < 2^20), and 2/pi.
PIO2_HI = 1.57079632673412561417e00
PIO2_LO = 6.07710050650619224932e-11
TWO_OVER_PI = 6.36619772367581382433e-01
# fdlibm's kernel polynomials of sin and cos on [-pi/4, pi/4].
_S = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
      2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_C = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
      -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)
S1, S2, S3, S4, S5, S6 = _S
C1, C2, C3, C4, C5, C6 = _C


def poly_sincos(x):
    """sin and cos of ``x`` (rad) by arithmetic alone: vectorisable when compiled.

    Works on scalars and on numpy arrays; within 1 ulp of libm for ``|x| < 1e5``.
    """
    # x = k pi/2 + r, |r| <= pi/4; then the quadrant q = k mod 4 picks
    # (+-sin r, +-cos r). Every select is a multiplication by exactly 0 or 1.
    k = np.floor(x * TWO_OVER_PI + 0.5)
    r = (x - k * PIO2_HI) - k * PIO2_LO
    z = r * r
    s = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))))
    c = 1.0 - 0.5 * z + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))))
    q = k - 4.0 * np.floor(k * 0.25)
    half = np.floor(q * 0.5)
    odd = q - 2.0 * half
    even = 1.0 - odd
    q1 = q + 1.0
    cos_neg = np.floor((q1 - 4.0 * np.floor(q1 * 0.25)) * 0.5)
    sin_x = (1.0 - 2.0 * half) * (odd * c + even * s)
    cos_x = (1.0 - 2.0 * cos_neg) * (odd * s + even * c)
    return sin_x, cos_x


# Cephes' rational approximation of atan on [0, 0.66] (atan x = x + x z P(z) / Q(z),
# z = x^2), and tan(pi/8)'s neighbourhood split at 0.66 as Cephes does.
_AP = (-8.750608600031904122785e-01, -1.615753718733365076637e01, -7.500855792314704667340e01,
       -1.228866684490136173410e02, -6.485021904942025371773e01)
_AQ = (2.485846490142306297962e01, 1.650270098316988542046e02, 4.328810604912902668951e02,
       4.853903996359136964868e02, 1.945506571482613964425e02)
AP0, AP1, AP2, AP3, AP4 = _AP
AQ0, AQ1, AQ2, AQ3, AQ4 = _AQ
ATAN_SPLIT = 0.66
#: pi/4's rounding error, added back where the reduction subtracted pi/4.
PIO4_LO = 3.061616997868382943065e-17


def make_atan2(where):
    """``atan2(y, x)`` built on the select ``where`` (:func:`numpy.where` for arrays,
    a conditional expression when compiled), by arithmetic alone (see :data:`poly_atan2`)."""

    def atan2(y, x):
        ay, ax = np.abs(y), np.abs(x)
        big = np.maximum(ay, ax)
        # The octant: atan of t = min/max in [0, 1], then t above 0.66 moved by pi/4.
        t = np.minimum(ay, ax) / where(big > 0.0, big, 1.0)
        upper = t > ATAN_SPLIT
        u = where(upper, (t - 1.0) / (t + 1.0), t)
        z = u * u
        p = (((AP0 * z + AP1) * z + AP2) * z + AP3) * z + AP4
        q = ((((z + AQ0) * z + AQ1) * z + AQ2) * z + AQ3) * z + AQ4
        a = u + u * (z * p / q) + where(upper, 0.25 * np.pi + PIO4_LO, 0.0)
        a = where(ay > ax, 0.5 * np.pi - a, a)
        a = where(np.signbit(x), np.pi - a, a)
        return where(np.signbit(y), -a, a)

    return atan2


#: ``arctan2(y, x)`` (rad, in [-pi, pi]) of numpy arrays or scalars by arithmetic alone,
#: what the compiled loops use: within 2 ulp of :func:`numpy.arctan2` for finite
#: arguments (``poly_atan2(0, 0)`` is 0, as there).
poly_atan2 = make_atan2(np.where)


def _libm_sincos(x):
    return np.sin(x), np.cos(x)


def build_trig(b):
    """``(sincos, atan2)`` on back end ``b``: numpy's own on numpy (vectorised already),
    compiled :func:`poly_sincos` and :func:`poly_atan2`, which the compiler can vectorise
    where a libm call per element it cannot (and which are shorter in latency)."""
    if b.name == "numpy":
        return _libm_sincos, np.arctan2
    return b.jit(poly_sincos), b.jit(make_atan2(b.where))


def build(b):
    """The joint's functions on back end ``b``.

    ``sincos``, ``contact_frame`` (contact and the frame angle's cosine and
    sine), ``contact_jet`` (the same and their derivatives by theta) and
    ``contact_shape`` (the derivatives by the semi-axes).
    """
    jit = b.jit
    sincos, _ = b.get(build_trig)

    @jit
    def parts(across, along, theta):
        # What every form shares: sin, cos, the radius's squared denominator d2, the
        # radius r, the normal (normal_u across, normal_z along) and its squared length.
        s, c = sincos(theta)
        along_s = along * s
        across_c = across * c
        d2 = along_s * along_s + across_c * across_c
        normal_u = along * along_s
        normal_z = across * across_c
        return (s, c, d2, across * along / np.sqrt(d2), normal_u, normal_z,
                normal_u * normal_u + normal_z * normal_z)

    @jit
    def contact_frame(across, along, theta):
        # Contact point (u across, z along) and the frame angle's cosine and sine.
        s, c, _, r, normal_u, normal_z, h2 = parts(across, along, theta)
        inv_h = 1.0 / np.sqrt(h2)
        return r * s, r * c, normal_z * inv_h, normal_u * inv_h

    @b.call  # called where the back end calls (the hand markers' kernels), else inlined
    def contact_jet(across, along, theta):
        # contact_frame and the derivatives (du, dz, dphi) by theta, sharing the work.
        s, c, d2, r, normal_u, normal_z, h2 = parts(across, along, theta)
        inv_h = 1.0 / np.sqrt(h2)
        dr = -r * (along * along - across * across) * s * c / d2
        return (r * s, r * c, normal_z * inv_h, normal_u * inv_h,
                dr * s + r * c, dr * c - r * s, across * across * along * along / h2)

    @jit
    def contact_shape(across, along, theta):
        # Derivatives of the contact (u, z) and of phi by the semi-axes:
        # (du, dz, dphi) / d across, then / d along. With D = (along s)^2 + (across c)^2,
        # dr/d across = r (along s)^2 / (across D), dr/d along = r (across c)^2 / (along D);
        # phi = atan2(along^2 s, across^2 c), so dphi/d across = -2 across along^2 s c / H2
        # and dphi/d along = 2 across^2 along s c / H2, H2 the normal's squared length.
        s, c, d2, r, _, _, h2 = parts(across, along, theta)
        dr_a = r * (along * s) ** 2 / (across * d2)
        dr_b = r * (across * c) ** 2 / (along * d2)
        sc2 = 2.0 * across * along * s * c / h2
        return dr_a * s, dr_a * c, -along * sc2, dr_b * s, dr_b * c, across * sc2

    return sincos, contact_frame, contact_jet, contact_shape
