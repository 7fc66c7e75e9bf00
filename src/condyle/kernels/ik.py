"""The Newton IK's per-target maths, written once, run by numpy or numba.

Every function here is built by :func:`build` on a back end of
:mod:`condyle.kernels.backend`, so the same source runs vectorised over numpy
arrays (``where`` is :func:`numpy.where`, ``any_`` is :func:`numpy.any`) and,
compiled by numba, per target on scalars (``where`` is a conditional
expression, ``any_`` the identity). Bounded loops stop early once ``any_``
reports no target active; a target that is done is never changed again, so
both back ends take the same steps. theta1's root (eq. (10)) comes from
:mod:`condyle.kernels.roots`, the fingertip and its Jacobian from
:mod:`condyle.kernels.chain`; the geometry is a
:class:`~condyle.geometry.Geometry` record. The compiled first stage
(:func:`first_solve_loop`) works a block of targets at a time: their roots and
the fingertips and Jacobians at their starts in lock-step, which the compiler
vectorises, then each target's solve.

The unknowns are the coupled angles ``(theta1, theta2, theta3)`` with
``theta4 = theta3 / alpha``; ``lo*``/``hi*`` are their bounds (rad).
"""

from __future__ import annotations

import numpy as np

from . import chain, ellipse, roots
from .backend import CHUNK, NUMPY, called, compiled, entry, resolve_workers, run_chunks
from .lm import Rules, make_solver

# (the roots' names the IK's callers read here too)
from .roots import (  # noqa: F401
    BLOCK,
    MAX_ROOTS,
    ROOT_TOL,
    ROOT_TOL_START,
    all_roots_np,
    build_roots,
    theta1_root_np,
)

#: Smallest ``abs(theta3)`` of a start (rad), away from the straight finger's singularity.
SEED_MIN_FLEXION = 0.001
#: Iteration bound of the box-constrained Levenberg-Marquardt solve from the first start
#: (two or three steps suffice there), and from the further starts tried for the rest
#: (near-singular poses, such as an almost straight finger, converge only linearly).
LM_MAX_ITER = 50
LM_MAX_ITER_RETRY = 200
#: Roots of eq. (10) closer than this (rad) are the same root.
SAME_ROOT = 1e-6
#: Fingertip error (mm) at which a target is solved; far below any reported tolerance.
STOP_TOL = 1e-11
#: The bounded solve's rules (:class:`condyle.kernels.lm.Rules`): a step shorter than
#: 1e-14 rad (max norm) or an accepted one lowering the squared error by less than 1e-10
#: of it means a stall (out of reach: a local minimum); the damping starts nearly
#: Gauss-Newton (1e-9 of Marquardt's scaling, floored at 1e-12 mm^2/rad^2 so that a zero
#: Jacobian column still gives a solvable system), falls and rises tenfold; the fingertip
#: error STOP_TOL solves a target; no angle changes by more than 0.5 rad in one step (a
#: trust region against wild Newton steps).
RULES = Rules(max_iter=LM_MAX_ITER, xtol=1e-14, ftol=1e-10, lam0=1e-9, down=10.0, up=10.0,
              lam_min=1e-15, lam_max=1e10, diag_floor=1e-12, tiny=1e-300,
              cost_tol=STOP_TOL * STOP_TOL, max_step=0.5)
#: The same from the further starts.
RULES_RETRY = RULES._replace(max_iter=LM_MAX_ITER_RETRY)


def build_seed(b):
    """The flexion angles' tabulated start on back end ``b``: ``seed``."""
    jit, clip = b.jit, b.clip
    _, atan2 = b.get(ellipse.build_trig)

    @jit
    def stencil(x, inv_h, n):
        # The first of the four nodes of a cubic on the uniform grid 0, 1/inv_h, ...,
        # (n - 1)/inv_h around x (clamped), and x's offset from it in steps.
        k = clip(x * inv_h, 0.0, n - 1.0)
        j = np.minimum(np.maximum(np.int64(k) - 1, 0), n - 4)
        return j, k - j

    @jit
    def weights(t):
        # Lagrange's cubic weights of the nodes 0, 1, 2, 3 at t.
        a, b, c = t - 1.0, t - 2.0, t - 3.0
        return -a * b * c / 6.0, t * b * c / 2.0, -t * a * c / 2.0, t * a * b / 6.0

    @jit
    def lookup(x, inv_dx, fp):
        # Cubic interpolation on a uniform grid (error ~h^4: exact nodes give starts
        # that need no step on a circular MCP).
        j, t = stencil(x, inv_dx, fp.shape[0])
        w0, w1, w2, w3 = weights(t)
        return w0 * fp[j] + w1 * fp[j + 1] + w2 * fp[j + 2] + w3 * fp[j + 3]

    @jit
    def lookup2(x, y, inv_hx, inv_hy, grid):
        # Bicubic interpolation of both planes of grid (nx, ny, 2) on the uniform grid
        # (x, y) = (0, 0), (1/inv_hx, 1/inv_hy), ...: the planes interleaved, so that each
        # node's two values share a cache line (the table is too big for the cache).
        nx, ny, _ = grid.shape
        i, tx = stencil(x, inv_hx, nx)
        j, ty = stencil(y, inv_hy, ny)
        u0, u1, u2, u3 = weights(tx)
        v0, v1, v2, v3 = weights(ty)
        p, q = 0.0 * tx, 0.0 * tx
        for a, u in ((0, u0), (1, u1), (2, u2), (3, u3)):
            row = i + a
            p = p + u * (v0 * grid[row, j, 0] + v1 * grid[row, j + 1, 0]
                         + v2 * grid[row, j + 2, 0] + v3 * grid[row, j + 3, 0])
            q = q + u * (v0 * grid[row, j, 1] + v1 * grid[row, j + 1, 1]
                         + v2 * grid[row, j + 2, 1] + v3 * grid[row, j + 3, 1])
        return p, q

    @jit
    def seed(g, fy, Z, branch, tab, tabp, corr, corrp):
        # A start for the flexion angles. The target's distance d and
        # direction from the MCP F/E centre, (0, -c2) in frame 1's y-z plane,
        # give theta3 from the tabulated distance d(theta3) at theta2 = 0, and
        # theta2 turns the tabulated direction onto the target's: exact up to
        # the table's interpolation when the MCP F/E joint is a circle, where
        # theta2 is a rigid rotation about the centre. d is even in theta3,
        # so ``branch`` (+1 or -1) picks the sign of theta3 (the chain is
        # symmetric under theta -> -theta, y -> -y). The table is indexed by
        # s = sqrt(d_max - d), smooth in theta3. An elliptic MCP's table is
        # indexed the same way by the target's direction (see below).
        w = Z + g.mcp_along
        d = np.sqrt(fy * fy + w * w)
        if corrp[3] > 0.0:
            # An elliptic MCP slides as it turns: the angles by the target's
            # direction phi and s = sqrt(d_s(phi) - d), d_s the straight
            # finger's reach that way (smooth up to the straight finger).
            phi = atan2(branch * fy, w)
            x = phi - corrp[0]
            y = np.sqrt(np.maximum(lookup(x, corrp[1], corrp[4:]) - d, 0.0))
            turn, t3 = lookup2(x, y, corrp[1], corrp[2], corr)
            t2 = branch * (phi + turn)
            t3 = branch * t3
        else:
            sd = np.sqrt(np.maximum(tabp[0] - d, 0.0))
            t3 = branch * lookup(sd, tabp[1], tab[0])
            t2 = atan2(fy, w) - branch * lookup(sd, tabp[1], tab[1])
        # Keep clear of theta3 = 0, the straight finger's singularity, where
        # theta2 and theta3 move the tip the same way and a bounded solve
        # started there can stall on the bound.
        t3 = branch * np.maximum(branch * t3, SEED_MIN_FLEXION)
        return t2, t3

    return seed


def build_lm(b):
    """The bounded coupled solve on back end ``b``: ``(resjac, coupled, solve, solve_primed)``.

    The problem of :func:`condyle.kernels.lm.make_solver`: ``params = (geometry,
    alpha)``, ``data`` the target ``(3,)`` mm, ``x`` the coupled angles; the
    residual is the fingertip's error, the Jacobian the coupled one (its third
    column carries d/dtheta4 / alpha). The paper's eqs. (13)-(14) take the
    plain pseudo-inverse step; the damping and the box make it safe at
    singularities and at the limits.
    """
    jit = b.jit
    tipjac = b.get(chain.build)[2]

    # The tip and its Jacobian are called, not inlined: inlined, the chain walk was
    # compiled afresh at each of the solver's three call sites and in the first stage's
    # block, for ~45 s of the first IK's ~60 s (benchmarks/cold.py); called, once (~2 s).
    # The first stage's block no longer vectorises: the IK stays faster than before the
    # one-model layout (benchmarks/compare.py).
    once = jit if b.name == "numpy" else called

    @once
    def coupled(g, alpha, t1, t2, t3):
        # The tip and its coupled Jacobian (rows x, y, z; columns theta1..theta3).
        (x0, y0, z0), (jx, jy, jz) = tipjac(g, t1, t2, t3, t3 / alpha)
        return (x0, y0, z0), ((jx[0], jx[1], jx[2] + jx[3] / alpha),
                              (jy[0], jy[1], jy[2] + jy[3] / alpha),
                              (jz[0], jz[1], jz[2] + jz[3] / alpha))

    @jit
    def resjac(params, data, x, r, J):
        g, alpha = params
        (x0, y0, z0), (jx, jy, jz) = coupled(g, alpha, x[0], x[1], x[2])
        r[0] = x0 - data[0]
        r[1] = y0 - data[1]
        r[2] = z0 - data[2]
        # (unrolled: a tuple indexed in a loop is spilled to memory when compiled)
        J[0, 0], J[0, 1], J[0, 2] = jx
        J[1, 0], J[1, 1], J[1, 2] = jy
        J[2, 0], J[2, 1], J[2, 2] = jz

    return (resjac, coupled, make_solver(resjac, 3, rows=3, bounded=True, backend=b),
            make_solver(resjac, 3, rows=3, bounded=True, primed=True, backend=b))


def build(b):
    """``(root_in, theta1_root, seed, solve, first_start, all_roots)`` built on back end ``b``."""
    jit = b.jit
    roots = b.get(build_roots)
    root_in, theta1_root, all_roots = roots.root_in, roots.theta1_root, roots.all_roots
    seed = b.get(build_seed)
    solve = b.get(build_lm)[2]

    @jit
    def first_start(g, fx, fy, fz, tab, tabp, corr, corrp):
        # theta1 from the target alone, then the flexion angles from the tabulated
        # start; the bounded solve follows (theta1 stays free there: its Jacobian
        # column is normal to the flexion plane, so it moves only if the root lies
        # outside its limits or the target is out of reach).
        t1, Z = theta1_root(g.abd_across, g.abd_along, fx, fz, ROOT_TOL_START)
        t2, t3 = seed(g, fy, Z, 1.0, tab, tabp, corr, corrp)
        return t1, t2, t3

    return root_in, theta1_root, seed, solve, first_start, all_roots


def build_starts(b):
    """A further start from a root of eq. (10) on back end ``b``: ``start_at_root``."""
    jit, where, not_ = b.jit, b.where, b.not_
    contact_frame = b.get(ellipse.build)[1]
    seed = b.get(build_seed)

    @jit
    def start_at_root(g, fx, fy, fz, t1, branch, skip, tab, tabp, corr, corrp):
        # The start (theta1, theta2, theta3) from the root t1 on the branch of theta3's
        # sign: the target's in-plane Z for that theta1, then the tabulated start. NaN
        # where there is no root (t1 NaN), or where the root is ``skip`` (already tried)
        # on the positive branch (skip NaN: none).
        ok = t1 == t1
        t = where(ok, t1, 0.0)
        u, z, c, s = contact_frame(g.abd_across, g.abd_along, t)
        Z = (fx - u) * s + (fz - z) * c
        t2, t3 = seed(g, fy, Z, branch, tab, tabp, corr, corrp)
        bad = not_(ok) | ((branch > 0.0) & (np.abs(t - skip) < SAME_ROOT))
        nan = 0.0 * t + np.nan
        return where(bad, nan, t), where(bad, nan, t2), where(bad, nan, t3)

    return start_at_root


_, _, seed_np, _solve_np, _first_start_np, _ = NUMPY.get(build)
start_at_root_np = NUMPY.get(build_starts)


def _work_np(n):
    return tuple(np.empty(s) for s in ((3, n), (3, 3, n), (3, n), (3, 3, n), (3, n), (3, n)))


def _finish_np(x, work, iters, n):
    r = work[0]
    return (np.ascontiguousarray(x.T), np.sqrt(r[0] ** 2 + r[1] ** 2 + r[2] ** 2),
            np.broadcast_to(iters, (n,)).astype(np.int64))


def first_solve_np(g, alpha, targets, box, tables, rules=RULES):
    """The first solve for targets ``(n, 3)`` mm, vectorised: eq. (10)'s root, the table's
    start, the bounded solve. Angles ``(n, 3)`` rad, errors ``(n,)`` mm, iterations ``(n,)``."""
    start = np.stack(_first_start_np(g, *targets.T, *tables), axis=-1)
    return lm_np(g, alpha, targets, start, box, rules)


def lm_np(g, alpha, targets, start, box, rules=RULES_RETRY):
    """The bounded solve from ``start (n, 3)`` rad, vectorised; as :func:`first_solve_np`."""
    n = targets.shape[0]
    x, work = np.array(start.T, dtype=float), _work_np(n)
    with np.errstate(all="ignore"):
        _, iters = _solve_np((g, alpha), targets.T, x, *work, tuple(rules), box[:, 0], box[:, 1])
    return _finish_np(x, work, iters, n)


_NB = compiled()
HAVE_NUMBA = _NB is not None

if HAVE_NUMBA:
    _, _, _seed_nb, _solve_nb, _, _ = _NB.get(build)
    all_roots_loop = roots.all_roots_loop
    unpack = chain.unpack

    @_NB.jit
    def _work_nb():  # pragma: no cover - compiled
        # One target's arrays, made once per chunk (a view of a row per target costs
        # reference counting): r, J, rn, A, step, trial, then x and the target.
        return (np.empty(3), np.empty((3, 3)), np.empty(3), np.empty((3, 3)), np.empty(3),
                np.empty(3)), np.empty(3), np.empty(3)

    @_NB.jit
    def _store(theta, err, iters, i, x, r, it):  # pragma: no cover - compiled
        theta[i, 0] = x[0]
        theta[i, 1] = x[1]
        theta[i, 2] = x[2]
        err[i] = np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        iters[i] = it

    _, _coupled_nb, _, _solve_primed_nb = _NB.get(build_lm)

    @_NB.jit
    def _prime_block(g, alpha, targets, begin, m, x0, lo, hi, rj):  # pragma: no cover - compiled
        # The starts x0 (3, m) clipped into the box, and the residual and coupled Jacobian
        # there, for the whole block: rj (15, m) holds the start, the residual and the
        # Jacobian by rows. This loop vectorises.
        for j in range(m):
            t1 = min(max(x0[0, j], lo[0]), hi[0])
            t2 = min(max(x0[1, j], lo[1]), hi[1])
            t3 = min(max(x0[2, j], lo[2]), hi[2])
            (p0, p1, p2), (jx, jy, jz) = _coupled_nb(g, alpha, t1, t2, t3)
            rj[0, j], rj[1, j], rj[2, j] = t1, t2, t3
            rj[3, j] = p0
            rj[4, j] = p1
            rj[5, j] = p2
            rj[6, j], rj[7, j], rj[8, j] = jx
            rj[9, j], rj[10, j], rj[11, j] = jy
            rj[12, j], rj[13, j], rj[14, j] = jz

    @entry
    def first_solve_loop(ga, alpha, targets, box, tab, tabp, corr, corrp, rules, theta, err,
                         iters, first, last):  # pragma: no cover - compiled
        # first_start and the bounded solve per target; theta1's root a block at a time.
        g = unpack(ga)
        a, c = g.abd_across, g.abd_along
        (r, J, rn, A, step, trial), x, target = _work_nb()
        blk = roots.block_state()
        x0 = np.empty((3, BLOCK))
        rj = np.empty((15, BLOCK))
        lo = np.ascontiguousarray(box[:, 0])
        hi = np.ascontiguousarray(box[:, 1])
        for begin in range(first, last, BLOCK):
            m = min(BLOCK, last - begin)
            roots.roots_of_block(a, c, targets, begin, m, blk)
            for j in range(m):
                x0[0, j], Z = roots.root_of(a, c, blk, j)
                x0[1, j], x0[2, j] = _seed_nb(g, targets[begin + j, 1], Z, 1.0, tab, tabp,
                                              corr, corrp)
            _prime_block(g, alpha, targets, begin, m, x0, lo, hi, rj)
            for j in range(m):
                i = begin + j
                target[0], target[1], target[2] = targets[i, 0], targets[i, 1], targets[i, 2]
                x[0], x[1], x[2] = rj[0, j], rj[1, j], rj[2, j]
                r[0], r[1], r[2] = rj[3, j] - target[0], rj[4, j] - target[1], rj[5, j] - target[2]
                J[0, 0], J[0, 1], J[0, 2] = rj[6, j], rj[7, j], rj[8, j]
                J[1, 0], J[1, 1], J[1, 2] = rj[9, j], rj[10, j], rj[11, j]
                J[2, 0], J[2, 1], J[2, 2] = rj[12, j], rj[13, j], rj[14, j]
                _, it = _solve_primed_nb((g, alpha), target, x, r, J, rn, A, step, trial, rules,
                                         lo, hi)
                _store(theta, err, iters, i, x, r, it)

    _start_at_root_nb = _NB.get(build_starts)

    @entry
    def starts_loop(ga, targets, roots, skip, tab, tabp, corr, corrp, out, first,
                    last):  # pragma: no cover - compiled
        # start_at_root for every root (NaN: none) with theta3 > 0, then < 0, into
        # out[i, :2 * roots.shape[1]].
        g = unpack(ga)
        k = roots.shape[1]
        for i in range(first, last):
            fx, fy, fz = targets[i, 0], targets[i, 1], targets[i, 2]
            for half in range(2):
                branch = 1.0 - 2.0 * half
                for j in range(k):
                    out[i, half * k + j, 0], out[i, half * k + j, 1], out[i, half * k + j, 2] = (
                        _start_at_root_nb(g, fx, fy, fz, roots[i, j], branch, skip[i], tab,
                                          tabp, corr, corrp))

    @entry
    def lm_loop(ga, alpha, targets, start, box, rules, theta, err, iters, first,
                last):  # pragma: no cover - compiled
        g = unpack(ga)
        (r, J, rn, A, step, trial), x, target = _work_nb()
        lo = np.ascontiguousarray(box[:, 0])
        hi = np.ascontiguousarray(box[:, 1])
        for i in range(first, last):
            target[0], target[1], target[2] = targets[i, 0], targets[i, 1], targets[i, 2]
            x[0], x[1], x[2] = start[i, 0], start[i, 1], start[i, 2]
            _, it = _solve_nb((g, alpha), target, x, r, J, rn, A, step, trial, rules, lo, hi)
            _store(theta, err, iters, i, x, r, it)


# ---------------------------------------------------------------------- a batch's call
def run_batch(loop, func_np, geom, alpha, targets, extra, numba, workers, chunk=CHUNK):
    """Run a per-target kernel over ``targets (n, 3)`` mm: compiled, ``loop`` in chunks of
    ``chunk`` on ``workers`` threads, or vectorised, ``func_np``. Returns angles ``(n, 3)``
    rad, errors ``(n,)`` mm, iterations ``(n,)``."""
    n = targets.shape[0]
    if not numba:
        return func_np(geom, alpha, targets, *extra)
    targets = np.ascontiguousarray(targets)
    outs = (np.empty((n, 3)), np.empty(n), np.empty(n, dtype=np.int64))
    ga = chain.pack(geom)
    run_chunks(lambda start, stop: loop(ga, alpha, targets, *extra, *outs, start, stop),
               n, resolve_workers(workers), chunk)
    return outs


def solve_lm(geom, alpha, targets, start, box, numba, max_iter=LM_MAX_ITER_RETRY,
             workers=1, chunk=CHUNK):
    """The bounded Levenberg-Marquardt from ``start (n, 3)`` rad for every target
    ``(n, 3)`` mm, within ``box (3, 2)`` rad (:func:`run_batch`'s returns)."""
    start = np.ascontiguousarray(start, dtype=float)
    rules = tuple(RULES._replace(max_iter=float(max_iter)))
    return run_batch(lm_loop if numba else None, lm_np, geom, alpha, targets,
                     (start, box, rules), numba, workers, chunk)
