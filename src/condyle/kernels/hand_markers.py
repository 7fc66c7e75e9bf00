"""The hand's points fixed in its segments, compiled: markers, landmarks and their derivatives.

One digit at a time (a digit's points depend on its own angles only), for a
batch of frames, in the digit's base frame:

* :func:`digit_points` gives every point, its segment frame's origin and
  axes, and its derivatives by the digit's angles: what the whole-hand fit's
  shared problem is assembled from (:mod:`condyle.fit.hand`);
* :func:`solve_digit` solves each frame's angles by
  :func:`condyle.kernels.lm.make_solver` (the project's one compiled
  small-problem solver) against recorded points: the fit's per-frame stage
  and the hand's inverse kinematics (:mod:`condyle.ik.hand`);
* :func:`compile_ahead` has their two compiled loops (one for every digit)
  compiled in processes of their own (:mod:`condyle.kernels.ahead`), for a
  first fit to go on meanwhile.

The thumb is walked by :mod:`condyle.kernels.spatial`'s compiled walk (its
frames and, per angle, the joint's axis, pivot, slide and turn rate); a
finger by :mod:`condyle.kernels.chain`'s planar walk, read off for a point
``(x, y, z)`` fixed in any of its frames, ``x`` off the flexion plane: in the
plane, at ``(Y', Z') = (Y + y cos psi + z sin psi, Z - y sin psi + z cos psi)``
of a frame at ``(Y, Z)`` with heading psi; in frame 0,
``(u1 + Z' sin phi1 + x cos phi1, Y', z1 + Z' cos phi1 - x sin phi1)`` (the
frames of :func:`condyle.kernels.chain.frames`). Its derivative by an F/E
angle is the chain's (the contact slides, everything distal turns about it),
by the Ad/Ab angle the same turn out of the plane.

A frame's per-digit problem has the rows: each point's three coordinates
(zero where it is not seen), each finger's coupling ``wc (phi3 - ratio
phi4)`` (:func:`condyle.anatomy.coupling_terms`: phi the bone angle through the
coupling's semi-axes, the contact angle itself through a unit circle's), a
pull ``wp (q - prior)`` toward a prior state, and a one-sided limit penalty
``wl (q - limit)`` beyond each penalised limit.
"""

from __future__ import annotations

import numpy as np

from ..errors import CondyleError
from ..geometry import Geometry
from . import ahead, backend, chain, ellipse
from . import thumb as thumb_chain
from .backend import compiled, entry

__all__ = ["CHILD", "MAX_POINTS", "RULES", "compile_ahead", "compile_here",
           "digit_points", "solve_digit"]

#: Points per digit at most (a compiled problem's rows are fixed in size).
MAX_POINTS = 8
#: The per-frame solve's rules, in :mod:`condyle.kernels.lm`'s order: iteration bound,
#: step (rad) and relative cost decrease below which a frame is done, the damping's
#: start, its factors down and up, its bounds, the floor of Marquardt's scaling and the
#: smallest cost the relative test divides by.
RULES = (50, 1e-8, 1e-10, 1e-3, 3.0, 4.0, 1e-9, 1e9, 1e-9, 1e-12)
#: The first frame each of a finger's angles moves (its chain; the thumb's walk's joints:
#: :data:`condyle.kernels.thumb.THUMB_JOINT_MOVES`).
_FINGER_MOVES = (1, 3, 5, 7)
_THUMB_MOVES = thumb_chain.THUMB_JOINT_MOVES
#: The angle of each of the thumb's joints, as ``_thumb_point`` writes its columns out.
_THUMB_COLUMNS = (0, 1, 2, 3, 4, 0)
if thumb_chain.THUMB_JOINT_ANGLES != _THUMB_COLUMNS:  # pragma: no cover - a walk changed
    raise ImportError("hand_markers._thumb_point's columns no longer follow the thumb's walk")

_NB = compiled()

if _NB is not None:
    from .lm import make_solver

    # The walks built to call their turns, shifts, joints and contact jets, not inline
    # them: per frame that costs the solves nothing measurable (benchmarks/compare.py), and
    # the points' loop compiled in 3.0-4.3 s of CPU, not 7.2-9.0, both loops in 7.5-10.5 s,
    # not 13.6-15.8 (one process, an empty cache, a loaded machine).
    _HB = compiled(calls=True)
    _thumb_walk = _HB.get(thumb_chain.build)[0]
    _finger_walk = _HB.get(chain.build)[0]
    _contact_jet = _HB.get(ellipse.build)[2]
    _unpack = chain.unpack
    jit = _NB.jit
    # A digit's point and the residual are called, not inlined. numba inlines a callee
    # by compiling its code afresh and copying it at every call site, recursively: the
    # point (a whole chain walk) inlined into the residual, and the residual into the
    # solver's three call sites, made the first solve compile for ~30 s (a finger) and
    # ~55 s (the thumb), nearly all of it that inlining. Called, each is compiled once
    # per process and shared by the loops that use it (~3 s a solve); the warm solve is
    # as fast (a call costs nanoseconds against a residual's microsecond):
    # ``benchmarks/hand_fit.py --cold``.
    called = backend.called

    @jit
    def _planar(g, mcp, pip, dip, f):  # pragma: no cover - compiled
        # Frame f (1..8) of the finger in frame 1's flexion plane: (Y, Z, cos, sin psi).
        if f == 1:
            return 0.0, 0.0, 1.0, 0.0
        if f == 2:
            return 0.0, -g.mcp_along, 1.0, 0.0
        j = mcp if f <= 4 else (pip if f <= 6 else dip)
        if f % 2 == 1:
            return j[0], j[1], j[2], j[3]
        return j[4], j[5], j[2], j[3]

    @jit
    def _fe_column(j, Yp, Zp, s1, c1, moves):  # pragma: no cover - compiled
        # d p / d an F/E angle whose joint j is proximal to the point (moves), else 0.
        if not moves:
            return 0.0, 0.0, 0.0
        jY = j[6] + j[8] * (Zp - j[1])
        jZ = j[7] - j[8] * (Yp - j[0])
        return jZ * s1, jY, jZ * c1

    # The points take and return tuples, not arrays: every array argument of a called
    # function costs a reference count up and down per call, which numba does not prune
    # across the call (~14 atomic operations a point, most of the residual's extra time).
    @called
    def _finger_point(g, q, f, o):  # pragma: no cover - compiled
        # The point o (3,) fixed in frame f at the angles q (4,): the point p (3,), the
        # frame's origin P (3,) and axes R (3 rows) in frame 0, d p / d q (3 rows of 5,
        # the thumb's shape: the last 0).
        if f == 0:
            zero = (0.0, 0.0, 0.0, 0.0, 0.0)
            return ((o[0], o[1], o[2]), (0.0, 0.0, 0.0),
                    ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), (zero, zero, zero))
        mcp, pip, dip = _finger_walk(g, q[1], q[2], q[3])
        u1, z1, c1, s1, du1, dz1, dph1 = _contact_jet(g.abd_across, g.abd_along, q[0])
        Y, Z, ch, sh = _planar(g, mcp, pip, dip, f)
        Yp = Y + ch * o[1] + sh * o[2]
        Zp = Z - sh * o[1] + ch * o[2]
        P = (u1 + Z * s1, Y, z1 + Z * c1)
        R = ((c1, -s1 * sh, s1 * ch), (0.0, ch, sh), (-s1, -c1 * sh, c1 * ch))
        p = (u1 + Zp * s1 + o[0] * c1, Yp, z1 + Zp * c1 - o[0] * s1)
        a = (du1 + dph1 * (Zp * c1 - o[0] * s1), 0.0, dz1 - dph1 * (Zp * s1 + o[0] * c1))
        b = _fe_column(mcp, Yp, Zp, s1, c1, f >= _FINGER_MOVES[1])
        c = _fe_column(pip, Yp, Zp, s1, c1, f >= _FINGER_MOVES[2])
        d = _fe_column(dip, Yp, Zp, s1, c1, f >= _FINGER_MOVES[3])
        return p, P, R, ((a[0], b[0], c[0], d[0], 0.0), (a[1], b[1], c[1], d[1], 0.0),
                         (a[2], b[2], c[2], d[2], 0.0))

    @jit
    def _joint_column(acc, joint, p, moves):  # pragma: no cover - compiled
        # acc plus d p / d the joint's angle where the joint is proximal to p (moves).
        if not moves:
            return acc
        w, q, v, dphi = joint
        dx, dy, dz = p[0] - q[0], p[1] - q[1], p[2] - q[2]
        return (acc[0] + (v[0] + dphi * (w[1] * dz - w[2] * dy)),
                acc[1] + (v[1] + dphi * (w[2] * dx - w[0] * dz)),
                acc[2] + (v[2] + dphi * (w[0] * dy - w[1] * dx)))

    @called
    def _thumb_point(t, q, f, o):  # pragma: no cover - compiled
        # As _finger_point for the thumb's walk (frames of geometry.THUMB_FRAME_NAMES), at
        # q (5,): the five angles' joints, then the pronation coupled to the first angle's
        # (the columns below follow _THUMB_COLUMNS).
        frames, joints = _thumb_walk(t, q[0], q[1], q[2], q[3], q[4])
        R, P = frames[f]
        p = (P[0] + R[0][0] * o[0] + R[0][1] * o[1] + R[0][2] * o[2],
             P[1] + R[1][0] * o[0] + R[1][1] * o[1] + R[1][2] * o[2],
             P[2] + R[2][0] * o[0] + R[2][1] * o[1] + R[2][2] * o[2])
        zero = (0.0, 0.0, 0.0)
        c0 = _joint_column(zero, joints[0], p, f >= _THUMB_MOVES[0])
        c1 = _joint_column(zero, joints[1], p, f >= _THUMB_MOVES[1])
        c2 = _joint_column(zero, joints[2], p, f >= _THUMB_MOVES[2])
        c3 = _joint_column(zero, joints[3], p, f >= _THUMB_MOVES[3])
        c4 = _joint_column(zero, joints[4], p, f >= _THUMB_MOVES[4])
        c0 = _joint_column(c0, joints[5], p, f >= _THUMB_MOVES[5])
        return p, P, R, ((c0[0], c1[0], c2[0], c3[0], c4[0]), (c0[1], c1[1], c2[1], c3[1], c4[1]),
                         (c0[2], c1[2], c2[2], c3[2], c4[2]))

    @jit
    def _point(ga, x, f, o):  # pragma: no cover - compiled
        # A digit's point, the digit told by its angles' count (both return one type): the
        # thumb's packed record (THUMB_FIELDS, then the CMC angle's cos and sin) or a finger's.
        if x.shape[0] == 5:
            return _thumb_point((ga[0], ga[1], ga[2], ga[3], ga[4], ga[5], ga[6], ga[7], ga[8],
                                 ga[9], ga[10], ga[11], ga[12], ga[13]),
                                (x[0], x[1], x[2], x[3], x[4]), f, o)
        return _finger_point(_unpack(ga), (x[0], x[1], x[2], x[3]), f, o)

    @jit
    def _offset(off, i):  # pragma: no cover - compiled
        return off[i, 0], off[i, 1], off[i, 2]

    @jit
    def _penalties(params, data, x, r, J, row):  # pragma: no cover - compiled
        # Rows from `row` on: the coupling (a finger's), the prior's pull, the limits.
        # The coupling reads (ratio, pip across, along, dip across, along).
        cpl, lo, hi, pen, wc, wp, wl, k = params[1:]
        m = x.shape[0]
        for i in range(row, r.shape[0]):
            for c in range(m):
                J[i, c] = 0.0
        if m == 4:
            _, _, c3, s3, _, _, d3 = _contact_jet(cpl[1], cpl[2], x[2])
            _, _, c4, s4, _, _, d4 = _contact_jet(cpl[3], cpl[4], x[3])
            r[row] = wc * (np.arctan2(s3, c3) - cpl[0] * np.arctan2(s4, c4))
            J[row, 2], J[row, 3] = wc * d3, -wc * cpl[0] * d4
            row += 1
        prior = 4 * k
        for c in range(m):
            r[row + c] = wp * (x[c] - data[prior + c])
            J[row + c, c] = wp
            below, above = x[c] - lo[c], x[c] - hi[c]
            beyond = below if below < 0.0 else (above if above > 0.0 else 0.0)
            r[row + m + c] = wl * pen[c] * beyond
            J[row + m + c, c] = wl * pen[c] if beyond != 0.0 else 0.0

    @jit
    def _jac_row(J, row, seen, d):  # pragma: no cover - compiled
        # Row `row` of J (m = 4 or 5 columns) from d (5,): constant indices (a tuple indexed
        # in a loop is a switch per element to compile).
        J[row, 0], J[row, 1], J[row, 2], J[row, 3] = (seen * d[0], seen * d[1], seen * d[2],
                                                      seen * d[3])
        if J.shape[1] == 5:
            J[row, 4] = seen * d[4]

    @jit
    def _rows(point, seen, data, i, r, J):  # pragma: no cover - compiled
        # Point i's three residual rows and their Jacobian rows.
        p, D = point[0], point[3]
        a = 3 * i
        r[a], r[a + 1], r[a + 2] = (seen * (p[0] - data[a]), seen * (p[1] - data[a + 1]),
                                    seen * (p[2] - data[a + 2]))
        _jac_row(J, a, seen, D[0])
        _jac_row(J, a + 1, seen, D[1])
        _jac_row(J, a + 2, seen, D[2])

    @called
    def _resjac(params, data, x, r, J):  # pragma: no cover - compiled
        # data: the k points (3k), their seen flags (k), the prior state (m).
        ga, fr, off, k = params[0], params[1][0], params[1][1], params[-1]
        for i in range(k):
            _rows(_point(ga, x, fr[i], _offset(off, i)), data[3 * k + i], data, i, r, J)
        _penalties(params[1:], data, x, r, J, 3 * k)

    # One solve loop and one points loop for every digit, the digit told by its angles'
    # count: the solver, most of a solve loop's compile, is compiled once, not once for
    # the fingers and again for the thumb (the four loops of a first hand fit took 18-24 s
    # of CPU to compile on a loaded machine, the two 12-14 s, back to back; the solves'
    # results are the same to the bit: ``benchmarks/cold.py``). The solve's iteration is
    # called, not inlined into the loop (inlined, it is compiled twice): the same results
    # to the bit, the same warm speed.
    _solve = make_solver(_resjac, inline=False)

    # The compiled entries (module-level, so that they are cached on disk); ``ga`` is a
    # digit's packed record (:func:`_digit`), the digit told by its angles' count.
    @entry
    def _solve_loop(ga, fr, off, cpl, lo, hi, pen, wc, wp, wl, data, x, status, iters, rules,
                    start, stop):  # pragma: no cover - compiled
        # One bounded solve per frame, each with its own damping (its workspace reused).
        k, m = fr.shape[0], x.shape[1]
        rows = 3 * k + (1 if m == 4 else 0) + 2 * m
        params = (ga, (fr, off), cpl, lo, hi, pen, wc, wp, wl, k)
        r, rn = np.empty(rows), np.empty(rows)
        J = np.empty((rows, m))
        A = np.empty((m, m))
        step, trial = np.empty(m), np.empty(m)
        for n in range(start, stop):
            status[n], iters[n] = _solve(params, data[n], x[n], r, J, rn, A, step, trial, rules)

    @jit
    def _store(point, n, i, p, P, R, J):  # pragma: no cover - compiled
        # Point i of frame n into the points loop's outputs.
        pt, org, ax, D = point
        p[n, i, 0], p[n, i, 1], p[n, i, 2] = pt
        P[n, i, 0], P[n, i, 1], P[n, i, 2] = org
        R[n, i, 0, 0], R[n, i, 0, 1], R[n, i, 0, 2] = ax[0]
        R[n, i, 1, 0], R[n, i, 1, 1], R[n, i, 1, 2] = ax[1]
        R[n, i, 2, 0], R[n, i, 2, 1], R[n, i, 2, 2] = ax[2]
        Jn = J[n, i]
        _jac_row(Jn, 0, 1.0, D[0])  # (times 1.0: the value itself, to the bit)
        _jac_row(Jn, 1, 1.0, D[1])
        _jac_row(Jn, 2, 1.0, D[2])

    @entry
    def _points_loop(ga, fr, off, x, p, P, R, J, start, stop):  # pragma: no cover
        for n in range(start, stop):
            for i in range(fr.shape[0]):
                _store(_point(ga, x[n], fr[i], _offset(off, i)), n, i, p, P, R, J)

    _LOOPS = (_points_loop, _solve_loop)

def _digit(record, thumb, m):
    """A digit's record as the compiled loops take it, ``(n,)`` (read-only, as a finger's).

    The loops tell the digit by its angles' count ``m``: 5 the thumb's, 4 a finger's.
    """
    if _NB is None:
        raise CondyleError("The hand's marker kernels need numba (a dependency of condyle).")
    want = 5 if thumb else 4
    if m != want:
        raise CondyleError(f"Expected {'the thumb' if thumb else 'a finger'}'s states to "
                           f"have shape (n, {want}), got (n, {m}).")
    return chain.pack(thumb_chain.pack_thumb(record) if thumb else record)


def _own(a, dtype=float):
    """``a`` as the one layout the compiled loops are typed on: C-contiguous, writable.

    A read-only array (the hand's records, its couplings and limits, are) is another
    type to numba: the loop would compile again for it, as long as the first time (on the
    hand recording's first fit, 22 s of CPU). A copy only where needed.
    """
    a = np.ascontiguousarray(a, dtype=dtype)
    return a if a.flags.writeable else a.copy()


def _points_args(frames, offsets):
    fr = _own(frames, np.int64)
    off = _own(offsets).reshape(len(fr), 3)
    if len(fr) > MAX_POINTS:
        raise ValueError(f"at most {MAX_POINTS} points a digit")
    return fr, off


def digit_points(record, thumb, frames, offsets, q, workers=1):
    """Points fixed in a digit's frames, for states ``q (n, m)`` rad (compiled; no validation).

    Parameters
    ----------
    record : Geometry or tuple
        A finger's :class:`~condyle.geometry.Geometry`, or the thumb's record
        (:data:`condyle.kernels.thumb.THUMB_FIELDS`) with ``thumb=True``.
    frames : sequence of int, length k
        Each point's frame (:data:`condyle.FRAME_NAMES` or
        :data:`condyle.geometry.THUMB_FRAME_NAMES` indices).
    offsets : array_like, shape (k, 3)
        Each point in its frame, mm.
    q : ndarray, shape (n, m)
        The digit's angles (m = 4 a finger, 5 the thumb), rad.

    Returns
    -------
    p, origin : ndarray, shape (n, k, 3)
        The points and their frames' origins, mm, in the digit's base frame.
    axes : ndarray, shape (n, k, 3, 3)
        The frames' rotations (columns: the frame's axes).
    jac : ndarray, shape (n, k, 3, m)
        ``d p / d q``, mm/rad.
    """
    q = _own(q)
    g, loop = _digit(record, thumb, q.shape[1]), _points_loop
    fr, off = _points_args(frames, offsets)
    ahead.wait(loop)
    n, k = q.shape[0], len(fr)
    p, P = np.empty((n, k, 3)), np.empty((n, k, 3))
    R, J = np.empty((n, k, 3, 3)), np.empty((n, k, 3, q.shape[1]))
    backend.run_chunks(lambda a, z: loop(g, fr, off, q, p, P, R, J, a, z), n,
                       backend.resolve_workers(workers), chunk=4096)
    return p, P, R, J


def solve_digit(record, thumb, frames, offsets, targets, seen, prior, x0, *, coupling=None,
                limits, penalised, weights, rules=RULES, workers=1):
    """Each frame's angles of one digit putting its points on their targets (compiled).

    Parameters
    ----------
    record, thumb, frames, offsets
        As :func:`digit_points`.
    targets : ndarray, shape (n, k, 3)
        In the digit's base frame, mm (any value where not ``seen``).
    seen : ndarray of bool, shape (n, k)
    prior, x0 : ndarray, shape (n, m)
        The state each frame is pulled toward, and where its solve starts, rad.
    coupling : array_like, shape (5,), optional
        A finger's coupling: its ratio, then :func:`condyle.anatomy.coupling_axes`
        (mm); default the ratio 1 between contact angles. Not read for the thumb.
    limits : ndarray, shape (m, 2)
        rad; penalised beyond where ``penalised (m,)`` is True.
    weights : tuple of float
        The coupling's (mm/rad), the prior's (mm/rad) and the limits' (mm/rad).

    Returns
    -------
    x : ndarray, shape (n, m)
    status : ndarray of int, shape (n,)
        Each frame's :class:`~condyle.kernels.status.Status` code
        (``Status.MAX_ITER``, 0, where the iteration bound stopped it).
    iters : ndarray of int, shape (n,)
    """
    x = np.array(x0, dtype=float, order="C")
    g, loop = _digit(record, thumb, x.shape[1]), _solve_loop
    fr, off = _points_args(frames, offsets)
    ahead.wait(loop)
    n, k = len(targets), len(fr)
    data = np.concatenate([np.nan_to_num(np.asarray(targets, float)).reshape(n, 3 * k),
                           np.asarray(seen, float).reshape(n, k),
                           np.asarray(prior, float).reshape(n, -1)], axis=1)
    status, iters = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    lim = np.asarray(limits, dtype=float)
    lo, hi = _own(lim[:, 0]), _own(lim[:, 1])
    pen = _own(penalised)
    wc, wp, wl = (float(w) for w in weights)
    cpl = np.ones(5) if coupling is None else _own(coupling)
    rules = tuple(float(v) for v in rules)
    backend.run_chunks(lambda a, z: loop(g, fr, off, cpl, lo, hi, pen, wc, wp, wl,
                                         data, x, status, iters, rules, a, z),
                       n, backend.resolve_workers(workers), chunk=4096)
    return x, status, iters


def compile_ahead(finger, thumb):
    """Compile (or load) this module's two loops now, beside the caller
    (:func:`condyle.kernels.ahead.start`, :data:`CHILD`).

    On two cores or more each loop compiles in its process: the solve loop does not
    wait for the points' one.
    ``finger`` is a finger's :class:`~condyle.geometry.Geometry`, ``thumb`` the
    thumb's record (only their types matter). Returns the thread that watches the
    processes (it loads the loops here once they are done), or None where every
    loop is ready (:func:`condyle.kernels.backend.ready`) or numba is missing.
    """
    if _NB is None or all(backend.ready(loop) for loop in _LOOPS):
        return None
    from . import cache  # lazy: kernels.cache only with numba

    cache.announce(_points_loop)  # what compiles elsewhere is said here
    return ahead.start(_LOOPS, CHILD, lambda: compile_here(finger, thumb))


#: The process :func:`compile_ahead` starts for the loops named ``{loops}``: it compiles
#: them into the disk cache, saying each loop's name as it is there.
CHILD = ("from condyle.kernels.hand_markers import compile_here; "
         "compile_here(say=True, loops={loops!r})")


def compile_here(finger=None, thumb=None, say=False, loops=None):
    """Compile (or load) the two loops in this process, the points' first.

    On one frame of arguments typed as every caller's (one signature a loop);
    ``finger`` and ``thumb`` as :func:`compile_ahead`'s (default: records of ones).
    With ``say``, each loop's name is printed on stdout once it is ready;
    ``loops``, the names of the loops to compile (default both).
    """
    if finger is None:
        finger = Geometry(*(1.0,) * len(Geometry._fields))
    if thumb is None:
        thumb = (1.0,) * len(thumb_chain.THUMB_FIELDS)
    names = {loop.py_func.__name__ for loop in _LOOPS} if loops is None else set(loops)
    try:
        if _points_loop.py_func.__name__ in names:
            digit_points(finger, False, [1], np.zeros((1, 3)), np.zeros((1, 4)))
            if say:
                print(_points_loop.py_func.__name__, flush=True)
        if _solve_loop.py_func.__name__ in names:
            solve_digit(thumb, True, [1], np.zeros((1, 3)), np.zeros((1, 1, 3)),
                        np.ones((1, 1), bool), np.zeros((1, 5)), np.zeros((1, 5)),
                        limits=np.tile([-1.0, 1.0], (5, 1)), penalised=np.ones(5, bool),
                        weights=(1.0, 1.0, 1.0))
            if say:
                print(_solve_loop.py_func.__name__, flush=True)
    except Exception:  # pragma: no cover - the caller's own call compiles, or says why
        return
