"""The whole-finger fit's compiled pieces: frame angles, normal equations, projection.

:func:`frame_angles` is the batch of small problems the fit solves for a fixed
finger, each frame's four joint angles, on the one solver of
:mod:`condyle.kernels.lm`; :func:`normal_equations` and :func:`project_out`
are the outer solve's products over all frames (see
:mod:`condyle.fit.finger_solvers`).
"""

from __future__ import annotations

import numpy as np

from . import backend, chain
from .backend import compiled, entry
from .lm import build_linear, make_solver

__all__ = ["FRAME_ROWS", "build_frame", "frame_angles", "normal_equations", "project_out"]

#: Residual rows of one frame: PIP, DIP and tip coordinates, then the coupling.
FRAME_ROWS = 10


def build_frame(b):
    """The per-frame problem of the whole-finger fit on back end ``b``: ``(resjac, solve)``.

    ``resjac(params, data, x, r, J)`` with ``params = (geometry, alpha, w)``,
    ``data`` a frame's landmarks ``(5, 3)`` mm and ``x`` its four angles: the
    PIP, DIP and tip against the recorded ones (rows 2-4 of ``data``), then
    the soft coupling ``w (theta3 - alpha theta4)``.
    """
    jit = b.jit
    points = b.get(chain.build)[3]

    @jit
    def resjac(params, data, x, r, J):
        g, alpha, w = params
        lms = points(g, x[0], x[1], x[2], x[3])
        for k in range(3):
            p, d = lms[k]
            for c in range(3):
                r[3 * k + c] = p[c] - data[2 + k, c]
                for j in range(4):
                    J[3 * k + c, j] = d[c][j]
        r[9] = w * (x[2] - alpha * x[3])
        J[9, 0] = 0.0 * w
        J[9, 1] = 0.0 * w
        J[9, 2] = w + 0.0 * x[2]
        J[9, 3] = -w * alpha + 0.0 * x[3]

    return resjac, make_solver(resjac, 4, rows=FRAME_ROWS, backend=b)


_NB = compiled()

if _NB is not None:
    _cholesky, _cho_solve, _ = _NB.get(build_linear)
    # Inlined throughout, not built on compiled(calls=True): calling the chain's points,
    # joints and contact jets compiled the loop in 6-8 s of CPU, not 26 s, but the fit ran
    # 1.07-1.28 times as long (benchmarks/compare.py, six rounds), a cost every fit pays.
    _, _solve_frame = _NB.get(build_frame)
    unpack = chain.unpack

    @entry
    def _frames_loop(ga, alpha, w, data, theta, status, rules, first, last):  # pragma: no cover
        params = (unpack(ga), alpha, w)
        r = np.empty(FRAME_ROWS)
        rn = np.empty(FRAME_ROWS)
        J = np.empty((FRAME_ROWS, 4))
        A = np.empty((4, 4))
        step = np.empty(4)
        trial = np.empty(4)
        for i in range(first, last):
            code, _ = _solve_frame(params, data[i], theta[i], r, J, rn, A, step, trial, rules)
            status[i] = code


def frame_angles(g, alpha, w, data, theta0, rules, workers=1, backend_name="auto"):
    """Every frame's angles ``(n, 4)`` rad and how each frame's solve ended.

    Parameters
    ----------
    g : Geometry
        The finger, mm.
    alpha, w : float
        Coupling ratio and the coupling residual's weight (mm/rad).
    data : ndarray, shape (n, 5, 3)
        Landmarks in the finger's frame, mm (PIP, DIP and tip are used).
    theta0 : ndarray, shape (n, 4)
        Starting angles, rad.
    rules : Rules
        The solver's rules.
    workers : int, optional
        Threads of the compiled solve (None: every core).
    backend_name : {"auto", "numpy"}
        Compiled where numba is there (``"auto"``), or numpy's batch solve.

    Returns
    -------
    theta : ndarray, shape (n, 4)
        rad.
    status : ndarray of int, shape (n,)
        Each frame's :class:`~condyle.kernels.status.Status` code (0,
        ``MAX_ITER``: the frame is not done).
    """
    data = np.ascontiguousarray(data, dtype=float)
    theta = np.array(theta0, dtype=float, order="C")
    n = theta.shape[0]
    rules = tuple(float(v) for v in rules)
    if _NB is None or backend_name == "numpy":
        _, solve = backend.NUMPY.get(build_frame)
        x = np.ascontiguousarray(theta.T)
        work = [np.empty(s) for s in ((FRAME_ROWS, n), (FRAME_ROWS, 4, n), (FRAME_ROWS, n),
                                      (4, 4, n), (4, n), (4, n))]
        with np.errstate(all="ignore"):  # (frames already done keep computing, unused)
            status, _ = solve((g, alpha, w), np.moveaxis(data, 0, -1), x, *work, rules)
        return np.ascontiguousarray(x.T), np.broadcast_to(status, (n,)).astype(np.int64)
    status = np.zeros(n, dtype=np.int64)
    ga = chain.pack(g)
    backend.run_chunks(lambda a, z: _frames_loop(ga, alpha, w, data, theta, status, rules, a, z),
                       n, backend.resolve_workers(workers), chunk=4096)
    return theta, status


if _NB is not None:
    @entry
    def _normal_loop(J, r, A, g):  # pragma: no cover - compiled
        # One pass over the rows into the whole square (a fixed-length inner loop that
        # vectorises: measured 25 % faster than the upper triangle alone).
        m = J.shape[1]
        row = np.empty(m)
        for k in range(J.shape[0]):
            for a in range(m):
                row[a] = J[k, a]
            for a in range(m):
                ja = row[a]
                g[a] += ja * r[k]
                for b in range(m):
                    A[a, b] += ja * row[b]


def normal_equations(J, r):
    """``J^T J`` and ``J^T r`` of a tall least-squares problem, in one pass.

    Compiled and single-threaded when numba is there: a threaded BLAS product
    of the same size was measured to cost the whole-finger fit half its speed
    on a busy two-core machine (its threads spin while the per-frame solves run).

    Parameters
    ----------
    J : ndarray, shape (k, m)
        Jacobian.
    r : ndarray, shape (k,)
        Residuals.

    Returns
    -------
    A : ndarray, shape (m, m)
    g : ndarray, shape (m,)

    Examples
    --------
    >>> import numpy as np
    >>> J = np.arange(6.0).reshape(3, 2)
    >>> A, g = normal_equations(J, np.ones(3))
    >>> A.tolist(), g.tolist()
    ([[20.0, 26.0], [26.0, 35.0]], [6.0, 9.0])
    """
    J = np.ascontiguousarray(J, dtype=float)
    r = np.ascontiguousarray(r, dtype=float)
    if _NB is None:
        return J.T @ J, J.T @ r
    m = J.shape[1]
    A = np.zeros((m, m))
    g = np.zeros(m)
    _normal_loop(J, r, A, g)
    return A, g


if _NB is not None:
    @entry
    def _project_loop(Jt, Js, ridge, out):  # pragma: no cover - compiled
        # Per block: coef = (Jt^T Jt + ridge I)^-1 Jt^T Js by a 4 x 4 Cholesky, then
        # out = Js - Jt coef.
        n, rows, k = Jt.shape
        m = Js.shape[2]
        L = np.empty((k, k))
        B = np.empty((m, k))  # Jt^T Js, one shared column per row
        for f in range(n):
            for a in range(k):
                for b in range(a + 1):
                    s = ridge if a == b else 0.0
                    for r in range(rows):
                        s += Jt[f, r, a] * Jt[f, r, b]
                    L[a, b] = s
                for c in range(m):
                    s = 0.0
                    for r in range(rows):
                        s += Jt[f, r, a] * Js[f, r, c]
                    B[c, a] = s
            _cholesky(L, k)
            for c in range(m):
                _cho_solve(L, B[c], k)
            for r in range(rows):
                for c in range(m):
                    s = Js[f, r, c]
                    for a in range(k):
                        s -= Jt[f, r, a] * B[c, a]
                    out[f, r, c] = s


def project_out(Jt, Js, ridge):
    """Each block's ``Js`` with its part in the span of ``Jt`` removed (Kaufman's projection).

    ``Js - Jt (Jt^T Jt + ridge I)^-1 Jt^T Js`` block by block, compiled when
    numba is there (numpy's batched solve and matmul on these small blocks
    were measured at about a fifth of a 6073-frame fit's time).

    Parameters
    ----------
    Jt : ndarray, shape (n, rows, k)
        Each block's Jacobian by its own unknowns.
    Js : ndarray, shape (n, rows, m)
        Each block's Jacobian by the shared unknowns.
    ridge : float
        Added to the diagonal of each ``Jt^T Jt`` (positive).

    Returns
    -------
    ndarray, shape (n, rows, m)

    Examples
    --------
    >>> import numpy as np
    >>> Jt = np.array([[[1.0], [0.0]]])
    >>> project_out(Jt, np.array([[[2.0], [3.0]]]), 0.0).ravel().tolist()
    [0.0, 3.0]
    """
    Jt = np.ascontiguousarray(Jt, dtype=float)
    Js = np.ascontiguousarray(Js, dtype=float)
    if _NB is None:
        JtT = Jt.transpose(0, 2, 1)
        coef = np.linalg.solve(JtT @ Jt + ridge * np.eye(Jt.shape[2]), JtT @ Js)
        return Js - Jt @ coef
    out = np.empty(Js.shape)
    _project_loop(Jt, Js, float(ridge), out)
    return out
