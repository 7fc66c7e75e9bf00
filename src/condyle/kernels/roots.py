"""The roots of paper eq. (10): theta1 from the target alone, one root or all of them.

The target must lie on the Ad/Ab ellipse's normal line at the contact point:
``g(theta1) = (fx - u) cos phi - (fz - z) sin phi = 0`` (see ``root_start``).
Written once, as a factory of :mod:`condyle.kernels.backend`: vectorised on
numpy, compiled per target, and, for the first stage of the IK
(:func:`condyle.kernels.ik.first_solve_loop`), stepped for a block of targets
in lock-step (:func:`roots_of_block`), where the compiler vectorises it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import ellipse
from .backend import NUMPY, compiled, entry

#: theta1's root is searched on (-pi/2, pi/2), where g(-pi/2) = fz and g(pi/2) = -fz.
HALF_PI = 0.5 * np.pi
#: Iteration bound of theta1's safeguarded Newton (bisection alone would reach 1e-17 rad).
ROOT_MAX_ITER = 60
#: ``abs(g)`` below this (mm: the target's distance from the Ad/Ab normal line) ends the
#: root search.
ROOT_TOL = 1e-12
#: The same for the solver's start: the bounded solve then polishes theta1 with the rest.
ROOT_TOL_START = 1e-7
#: The root's bracket narrower than this (rad) ends the search too.
ROOT_XTOL = 1e-15
#: Grid on (-pi/2, pi/2) scanned for the other roots of eq. (10), and the steps of
#: false position (Illinois) refining each critical point of its g. On 38,291 targets
#: near the paper's elliptic Ad/Ab evolute 33 points and 20 bisections found the same
#: roots (to 1e-9 rad) as 1025 points and 32 bisections, in 3.1 us a target instead of
#: 6.5 (129 and 32); on 31,657 such targets six Illinois steps find the same roots as
#: those 20 bisections (the same count, to 3e-12 rad) in 1.96 us instead of 2.33.
ROOT_SCAN = 33
CRIT_STEPS = 6
#: Most roots of eq. (10) (an ellipse has at most four normals through a point, at most
#: three of them on the forward half).
MAX_ROOTS = 3
#: Targets whose theta1 roots are stepped in lock-step, and the steps taken so
#: (:func:`roots_of_block`): four steps finish 95 % of the paper's elliptic set's
#: targets (a circular Ad/Ab's start is exact), and the rest go on one at a time.
BLOCK = 256
ROOT_BLOCK_STEPS = 4
class RootKernels(NamedTuple):
    """Eq. (10)'s root functions on one back end (see :func:`build_roots`)."""

    root_start: object
    root_step: object
    root_iterate: object
    root_in: object
    theta1_root: object
    all_roots: object


def build_root(b):
    """The root of eq. (10) from a start on back end ``b``: ``(root_start, root_step,
    root_iterate, root_in, theta1_root)``."""
    jit, where, any_, clip = b.jit, b.where, b.any_, b.clip
    _, _, contact_jet, _ = b.get(ellipse.build)
    sincos, atan2 = b.get(ellipse.build_trig)

    @jit
    def root_step(a, c, fx, fz, state, sgn, tol):
        # One step of safeguarded Newton for g(theta1) = 0 on the bracket [lo, hi],
        # where g(lo) has the sign sgn: a Newton step that leaves the bracket is
        # replaced by bisection, so every step shrinks it. ``state`` is (theta1, lo,
        # hi, active, Z), Z the in-plane coordinate at theta1; a target no longer
        # active keeps its theta1 (and so its Z).
        t, lo, hi, active, _ = state
        u, z, cp, sp, du, dzc, dph = contact_jet(a, c, t)
        dx = fx - u
        dz = fz - z
        g = dx * cp - dz * sp
        Z = dx * sp + dz * cp
        active = active & (np.abs(g) > tol)
        low_side = g * sgn > 0.0
        lo = where(low_side, t, lo)
        hi = where(low_side, hi, t)
        dg = -du * cp + dzc * sp - dph * Z
        tn = t - g / where(dg == 0.0, 1.0, dg)
        inside = (tn > lo) & (tn < hi) & (dg != 0.0)
        tn = where(inside, tn, 0.5 * (lo + hi))
        active = active & (hi - lo > ROOT_XTOL)
        return where(active, tn, t), lo, hi, active, Z

    @jit
    def root_iterate(a, c, fx, fz, state, sgn, tol, it):
        # root_step until no target is active or ROOT_MAX_ITER steps in all, ``it``
        # of them taken already (by a caller that steps blocks of targets in lock-step).
        # (no break: out of an inlined loop it keeps the compiler from pruning the
        # reference counts of the arrays its callers take, ~10 ns each per target)
        while it < ROOT_MAX_ITER and any_(state[3]):
            it += 1
            state = root_step(a, c, fx, fz, state, sgn, tol)
        return state

    @jit
    def root_in(a, c, fx, fz, t, lo, hi, sgn, tol):
        # The root on [lo, hi] from t: (theta1, Z).
        state = root_iterate(a, c, fx, fz, (t, lo, hi, t == t, 0.0 * t), sgn, tol, 0)
        return state[0], state[4]

    @jit
    def root_start(a, c, fx, fz):
        # Paper eq. (10), in a form that holds for every angle: with the Ad/Ab contact
        # (u, z) and normal (sin phi, cos phi), the target lies on the normal
        # line, g = (fx - u) cos phi - (fz - z) sin phi = 0, at the signed
        # distance Z = (fx - u) sin phi + (fz - z) cos phi along it. On
        # (-pi/2, pi/2) g runs from fz to -fz, so that bracket always holds a
        # root, and just one unless the target's (x, z) lies inside the
        # ellipse's evolute (then the solver tries the others). The start is
        # exact on a circle, where theta1 = phi is the target's azimuth: the
        # normal pointing at the target, phi0, then one Newton step in phi, where
        # g = fx cos - fz sin - h(phi) with h = (a^2 - c^2) sin cos / w the offset
        # of the ellipse's normal line. Returns the start and the sign of g(-pi/2).
        sgn = where(fz >= 0.0, 1.0, -1.0)
        rho = np.sqrt(fx * fx + fz * fz)
        inv = 1.0 / where(rho > 0.0, rho, 1.0)
        s0 = where(rho > 0.0, sgn * fx * inv, 0.0)
        c0 = where(rho > 0.0, sgn * fz * inv, 1.0)
        e = a * a - c * c
        w = np.sqrt(a * a * s0 * s0 + c * c * c0 * c0)
        h = e * s0 * c0 / w
        dh = e * ((c0 * c0 - s0 * s0) / w - e * s0 * s0 * c0 * c0 / (w * w * w))
        den = sgn * rho + dh
        delta = clip(h / where(np.abs(den) > ROOT_TOL, den, 1.0), -0.5, 0.5)
        delta = where(np.abs(den) > ROOT_TOL, delta, 0.0)
        sd, cd = sincos(delta)
        return atan2(a * a * (s0 * cd - c0 * sd), c * c * (c0 * cd + s0 * sd)), sgn

    @jit
    def theta1_root(a, c, fx, fz, tol):
        # The root of eq. (10) on (-pi/2, pi/2) (see root_start): (theta1, Z).
        t, sgn = root_start(a, c, fx, fz)
        return root_in(a, c, fx, fz, t, 0.0 * t - HALF_PI, 0.0 * t + HALF_PI, sgn, tol)

    return root_start, root_step, root_iterate, root_in, theta1_root


def build_roots(b):
    """Eq. (10)'s roots on back end ``b``, a :class:`RootKernels`: :func:`build_root`'s and
    ``all_roots``, every root by a scan of g's slope."""
    jit, where, any_, not_ = b.jit, b.where, b.any_, b.not_
    _, _, contact_jet, _ = b.get(ellipse.build)
    one = b.get(build_root)
    root_in = one[3]

    @jit
    def g_slope(a, c, fx, fz, t):
        # Eq. (10)'s g(theta1) and its slope (see theta1_root).
        u, z, cp, sp, du, dzc, dph = contact_jet(a, c, t)
        dx = fx - u
        dz = fz - z
        Z = dx * sp + dz * cp
        return dx * cp - dz * sp, -du * cp + dzc * sp - dph * Z

    @jit
    def critical(a, c, fx, fz, lo, hi, s_lo, s_hi):
        # The zero of g's slope between lo and hi (its signs differ there) by the
        # Illinois variant of false position: CRIT_STEPS steps, an end kept twice in a
        # row having its slope halved, so that both ends close in on a simple zero.
        x = 0.5 * (lo + hi)
        side = 0.0 * x
        for _ in range(CRIT_STEPS):
            den = s_hi - s_lo
            ok = den != 0.0
            x = where(ok, (lo * s_hi - hi * s_lo) / where(ok, den, 1.0), 0.5 * (lo + hi))
            s = g_slope(a, c, fx, fz, x)[1]
            low = np.signbit(s) == np.signbit(s_lo)
            s_hi = where(low & (side > 0.0), 0.5 * s_hi, s_hi)
            s_lo = where(not_(low) & (side < 0.0), 0.5 * s_lo, s_lo)
            lo, s_lo = where(low, x, lo), where(low, s, s_lo)
            hi, s_hi = where(low, hi, x), where(low, s_hi, s)
            side = where(low, 1.0, -1.0)
        return x

    @jit
    def all_roots(a, c, fx, fz):
        # Up to three roots of g on (-pi/2, pi/2), in order (NaN: none). g is monotone
        # between its critical points (the target crossing the evolute), so the
        # critical points, found on a grid of ROOT_SCAN and refined by CRIT_STEPS
        # steps of false position, cut the interval into pieces holding at most one root each: a
        # piece whose ends differ in sign gets the bracketed solve. One pass over the
        # grid; the work inside runs only where some target has a critical point.
        nan = 0.0 * fx + np.nan
        r0, r1, r2 = nan, nan, nan
        count = 0.0 * fx
        lo = 0.0 * fx - HALF_PI
        g_lo, s_prev = g_slope(a, c, fx, fz, lo)
        t_prev = lo
        for k in range(1, ROOT_SCAN + 1):
            last = k == ROOT_SCAN
            t = 0.0 * fx + (HALF_PI if last else k * (2.0 * HALF_PI) / (ROOT_SCAN - 1) - HALF_PI)
            _, s = g_slope(a, c, fx, fz, t)
            change = (fx == fx) if last else np.signbit(s) != np.signbit(s_prev)
            if any_(change):
                blo, bhi = t_prev, t
                end = t if last else critical(a, c, fx, fz, blo, bhi, s_prev, s)
                g_end, _ = g_slope(a, c, fx, fz, end)
                crossing = change & (np.signbit(g_lo) != np.signbit(g_end))
                if any_(crossing):
                    sgn = where(g_lo > 0.0, 1.0, -1.0)
                    root, _ = root_in(a, c, fx, fz, 0.5 * (lo + end), lo, end, sgn, ROOT_TOL)
                    r0 = where(crossing & (count == 0.0), root, r0)
                    r1 = where(crossing & (count == 1.0), root, r1)
                    r2 = where(crossing & (count == 2.0), root, r2)
                    count = count + where(crossing, 1.0, 0.0)
                lo = where(change, end, lo)
                g_lo = where(change, g_end, g_lo)
            t_prev = t
            s_prev = s
        return r0, r1, r2

    return RootKernels(*one, all_roots)


theta1_root_np, all_roots_np = NUMPY.get(build_roots)[4:]

_NB = compiled()
HAVE_NUMBA = _NB is not None

if HAVE_NUMBA:
    (_root_start_nb, _root_step_nb, _root_iterate_nb, _, _theta1_root_nb,
     _all_roots_nb) = _NB.get(build_roots)

    @_NB.jit
    def block_state():  # pragma: no cover - compiled
        # A block's state of theta1's root, structure of arrays (one array per field:
        # rows of one 2-D array vectorise less well): fx, fz, theta1, lo, hi, sgn, Z and
        # the active flags.
        return (np.empty(BLOCK), np.empty(BLOCK), np.empty(BLOCK), np.empty(BLOCK),
                np.empty(BLOCK), np.empty(BLOCK), np.empty(BLOCK),
                np.empty(BLOCK, dtype=np.bool_))

    @_NB.jit
    def roots_of_block(a, c, targets, first, m, blk):  # pragma: no cover - compiled
        # theta1's start and ROOT_BLOCK_STEPS steps of its root for targets first ..
        # first + m - 1, all in lock-step: the stepping loop vectorises (a target done
        # early keeps its root), where one target at a time runs at the latency of its
        # chain of divisions and square roots.
        fx, fz, t, lo, hi, sgn, Z, act = blk
        for j in range(m):
            fx[j], fz[j] = targets[first + j, 0], targets[first + j, 2]
            t[j], sgn[j] = _root_start_nb(a, c, fx[j], fz[j])
            lo[j], hi[j], Z[j], act[j] = -HALF_PI, HALF_PI, 0.0, True
        for _ in range(ROOT_BLOCK_STEPS):
            for j in range(m):
                t[j], lo[j], hi[j], act[j], Z[j] = _root_step_nb(
                    a, c, fx[j], fz[j], (t[j], lo[j], hi[j], act[j], Z[j]), sgn[j],
                    ROOT_TOL_START)

    @_NB.jit
    def root_of(a, c, blk, j):  # pragma: no cover - compiled
        # Target j of the block: its root's remaining steps, one target at a time.
        fx, fz, t, lo, hi, sgn, Z, act = blk
        state = _root_iterate_nb(a, c, fx[j], fz[j], (t[j], lo[j], hi[j], act[j], Z[j]),
                                 sgn[j], ROOT_TOL_START, ROOT_BLOCK_STEPS)
        return state[0], state[4]

    @entry
    def theta1_root_loop(a, c, targets, tol, t1, Z, first, last):  # pragma: no cover - compiled
        for i in range(first, last):
            t1[i], Z[i] = _theta1_root_nb(a, c, targets[i, 0], targets[i, 2], tol)

    @entry
    def all_roots_loop(a, c, targets, roots, first, last):  # pragma: no cover - compiled
        for i in range(first, last):
            r = _all_roots_nb(a, c, targets[i, 0], targets[i, 2])
            for j in range(MAX_ROOTS):
                roots[i, j] = r[j]
