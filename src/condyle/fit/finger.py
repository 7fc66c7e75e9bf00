"""Whole-finger fit: a :class:`~condyle.Finger` from landmark recordings (e.g. Leap Motion).

The recording's five landmarks per frame (metacarpal base, MCP, PIP, DIP,
fingertip) are registered into the finger's frame 0
(:func:`~condyle.fit.register.register_finger`); then the finger's
parameters and every frame's joint angles are fitted together by nonlinear
least squares (:func:`scipy.optimize.least_squares`), minimising over all frames

* the distances of the model's PIP, DIP and fingertip (:meth:`Finger.landmarks`)
  from the recorded ones, mm;
* with ``refine_transform=True``, also the recorded metacarpal base's and
  MCP's distances from (0, 0, -L0) and the origin, while a rigid correction of
  the registration (rotation and translation, 6 parameters) is fitted;
* the PIP-DIP coupling as a soft residual, ``coupling_weight * (theta3 -
  alpha * theta4)`` (mm per rad; real fingers do not obey the coupling
  exactly, so it is a preference, not a constraint), which is what fits alpha.

plus the shape priors below. The Jacobian is block sparse: a frame's four
angles touch only that frame's residuals (analytic derivatives), the shared
parameters touch all of them (forward differences, one vectorised evaluation
per parameter). Two solvers use that structure (``solver=``):

* ``"projection"`` (default): every frame's angles are eliminated by a
  per-frame Levenberg-Marquardt (:func:`solve_angles`) and the outer least
  squares runs on the shared parameters only, with Kaufman's projected
  Jacobian assembled frame block by frame block (variable projection);
* ``"sparse"``: one least squares over all unknowns with the CSR Jacobian of
  that pattern (dogbox, lsmr). Same minimum; on ``Circle.txt`` every 8th frame
  it takes 4.9 s against 1.7 s (``benchmarks/fit_finger.py``), and plain
  ``jac_sparsity`` finite differences with trf do not converge in 200
  evaluations (11.9 s): the MCP's flat valley makes a single trust region
  over thousands of frames crawl.

What the landmarks can and cannot identify
------------------------------------------
A joint's contact point, followed by its bone along the ellipse's normal,
traces the ellipse's parallel curve, whose support function is
``sqrt(across^2 sin^2 phi + along^2 cos^2 phi) + L``. The data fix
``along + L`` (the straight finger) and ``across - along`` (the
eccentricity) well, but the split of ``along + L`` between the semi-axis and
the bone only through a second-order term, and for a circular joint not at
all. So the ``along`` semi-axes of the F/E joints (c2, c4, c5) are held at the
starting finger's values (the gauge), and the fit frees the others:

===========  ==========================================================
model        fitted (besides every frame's theta1..theta4)
===========  ==========================================================
elliptic     a1, c1 (Ad/Ab), b2, b4, b5 (F/E across), L1, L2, L3, alpha
circular     r1 = a1 = c1 (Ad/Ab), L1, L2, L3, alpha; b = c for each F/E joint
===========  ==========================================================

L0, the metacarpal, is the median distance from the metacarpal base to the
MCP. c1 is identifiable because the MCP F/E centre sits ``c1 - c2`` from the
MCP. Semi-axes, lengths and alpha are fitted as logarithms, so they stay
positive. Leap Motion's hand model is a revolute skeleton whose joints turn
about the landmarks themselves, which both models can represent (circles,
c1 = c2): its recordings cannot show an ellipse.

Where the data leave a direction flat (the MCP's a1, c1, b2 and L1 share a
valley: on ``Circle.txt`` without a prior the MCP ellipse collapses to a
segment, b2 -> 0.02 mm, for a 0.001 mm gain), a weak prior residual
``prior_weight * log(p_i / p_j)`` prefers circles centred at the landmarks:
a1 = c1, c1 = c2, b2 = c2, b4 = c4, b5 = c5 (:data:`PRIOR_WEIGHT`, 1 mm).

Held-out frames (contiguous blocks spread over the recording, because
neighbouring frames are alike) are left out of the fit; their angles are then
fitted with the finger held fixed, and their RMS is the fair score for
comparing the elliptic and the circular model.
"""

from __future__ import annotations

import numbers
import sys
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.optimize import least_squares
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from .._validation import CondyleError, as_markers, as_positive
from ..finger import Finger
from ..joint import ellipse_contact_derivative, ellipse_contact_frame
from .register import FingerRegistration, apply_transform, register_finger

__all__ = [
    "COUPLING_WEIGHT",
    "MODELS",
    "PRIOR_WEIGHT",
    "REGISTRATIONS",
    "SOLVERS",
    "FingerFit",
    "fit_finger",
    "holdout_frames",
    "landmark_distances",
    "model_landmarks",
    "solve_angles",
]

#: The finger models :func:`fit_finger` knows.
MODELS = ("elliptic", "circular")
#: Weight of the soft coupling residual, mm per rad of ``theta3 - alpha * theta4``:
#: a 0.1 rad (6 degree) departure costs as much as 0.1 mm of landmark error.
COUPLING_WEIGHT = 1.0
#: Weight of the shape priors, mm per unit of log(semi-axis ratio): it settles the
#: directions the landmarks leave flat (see the module notes), and is negligible
#: against thousands of frames wherever they do decide.
PRIOR_WEIGHT = 1.0
#: Bound on residual evaluations of one least-squares run.
MAX_NFEV = 200
#: Relative tolerances of the least-squares runs (cost, step, gradient).
FTOL = 1e-10
XTOL = 1e-10
GTOL = 1e-10
#: Tolerance of the inner sparse solver (lsmr); its default (1e-6) leaves the steps so
#: inexact that the outer iteration crawls (about 10x more evaluations).
LSMR_TOL = 1e-12
#: Bound on iterations, tolerances on step (rad) and relative cost decrease, of the
#: per-frame angle solver.
ANGLE_MAX_ITER = 100
ANGLE_XTOL = 1e-10
ANGLE_FTOL = 1e-12
#: How a recording is put into the finger's frame (see :func:`fit_finger`).
REGISTRATIONS = ("rigid", "per-frame", "per-frame-plane")
#: The solvers of the shared parameters (see :func:`fit_finger`).
SOLVERS = ("projection", "sparse")
#: Default fraction of frames held out.
HOLDOUT = 0.2
#: Number of contiguous blocks the held-out frames are drawn from.
HOLDOUT_BLOCKS = 20
#: Relative step of the forward differences in the shared parameters.
_FD_STEP = 1e-7
# Levenberg-Marquardt damping of the angle solver: start, factors, bounds.
_LM_LAMBDA0 = 1e-3
_LM_DOWN = 3.0
_LM_UP = 4.0
_LM_LAMBDA_MIN = 1e-12
_LM_LAMBDA_MAX = 1e10
_LM_DIAG_FLOOR = 1e-12
_TINY_COST = 1e-300
# A frame whose cost exceeds this many times the median (plus the floor, mm^2) is
# solved again from the geometric guess.
_LOST_FRAME_FACTOR = 100.0
_LOST_FRAME_FLOOR = 1.0
# Ridge on each frame's J^T J in the projected Jacobian, for a frame whose angles
# are not all determined.
_PROJECTION_RIDGE = 1e-9

# Index of each paper parameter in ``a1 c1 c2 b2 b4 c4 c5 b5 L0 L1 L2 L3``.
_A1, _C1, _C2, _B2, _B4, _C4, _C5, _B5, _L0, _L1, _L2, _L3 = range(12)
# Shared parameters of each model: name and the paper indices it sets.
_SHARED = {
    "elliptic": (
        ("a1", (_A1,)),
        ("c1", (_C1,)),
        ("b2", (_B2,)),
        ("b4", (_B4,)),
        ("b5", (_B5,)),
    ),
    "circular": (("r1", (_A1, _C1)),),
}
_LENGTHS = (("L1", (_L1,)), ("L2", (_L2,)), ("L3", (_L3,)))
# Shape priors of each model, as pairs of paper indices (i, j): a residual
# ``prior_weight * log(p_i / p_j)`` prefers a circle (across = along) centred at
# the landmark (c1 = c2) where the data cannot tell.
_PRIORS = {
    "elliptic": ((_A1, _C1), (_C1, _C2), (_B2, _C2), (_B4, _C4), (_B5, _C5)),
    "circular": ((_C1, _C2),),
}
_RIGID = ("rx", "ry", "rz", "tx", "ty", "tz")


def landmark_distances(landmarks):
    """Distances between consecutive landmarks: the bones as the recording sees them.

    Parameters
    ----------
    landmarks : array_like, shape (n_frames, 5, 3)
        Metacarpal base, MCP, PIP, DIP, tip, mm (NaN for dropped frames).

    Returns
    -------
    ndarray, shape (n_frames, 4)
        Base-MCP, MCP-PIP, PIP-DIP and DIP-tip distances, mm. A rigid
        skeleton (Leap Motion) gives constant columns; in the model,
        ``MCP-PIP = c1 + L1``, ``PIP-DIP = c4 + L2`` and ``DIP-tip = c5 + L3``
        for the straight finger.

    Examples
    --------
    >>> landmark_distances(Finger.paper().landmarks(np.zeros((1, 4))))
    array([[90., 38., 28., 23.]])
    """
    lm = as_markers(landmarks, "landmarks", n_markers=5)
    return np.linalg.norm(np.diff(lm, axis=1), axis=-1)


def holdout_frames(n_frames, fraction=HOLDOUT, n_blocks=HOLDOUT_BLOCKS):
    """Which frames to hold out: whole contiguous blocks, spread evenly over the recording.

    Parameters
    ----------
    n_frames : int
        Number of frames.
    fraction : float
        Fraction of the blocks held out, in [0, 1).
    n_blocks : int
        The recording is cut into this many blocks of consecutive frames.

    Returns
    -------
    ndarray of bool, shape (n_frames,)
        True for held-out frames.

    Examples
    --------
    >>> holdout_frames(10, 0.2, n_blocks=5).astype(int)
    array([0, 0, 0, 0, 1, 1, 0, 0, 0, 0])
    """
    if not 0 <= fraction < 1:
        raise CondyleError(f"Expected `holdout` to be in [0, 1), got {fraction!r}.")
    n_frames = int(n_frames)
    n_blocks = max(1, min(int(n_blocks), n_frames))
    block = np.arange(n_frames) * n_blocks // max(n_frames, 1)
    n_held = round(fraction * n_blocks)
    held = np.zeros(n_blocks, dtype=bool)
    if n_held:
        # The middle of each of n_held equal stretches: evenly spread, deterministic.
        held[((2 * np.arange(n_held) + 1) * n_blocks) // (2 * n_held)] = True
    return held[block]


# ---------------------------------------------------------------------- the model's landmarks


def model_landmarks(p, theta, *, jacobian=False):
    """PIP, DIP and tip of the model and, optionally, their derivatives by the angles.

    The same chain as :func:`condyle._kernels.landmarks` (MODEL.md), with the
    analytic derivatives: a joint's contact point slides along its ellipse
    and everything distal turns about it by ``dphi``.

    Parameters
    ----------
    p : array_like, shape (12,)
        The paper's parameters ``a1 c1 c2 b2 b4 c4 c5 b5 L0 L1 L2 L3``, mm.
    theta : array_like, shape (n, 4)
        Joint angles, rad.
    jacobian : bool
        Also return the derivatives.

    Returns
    -------
    points : ndarray, shape (n, 3, 3)
        PIP centre, DIP centre and fingertip in frame 0, mm.
    jac : ndarray, shape (n, 3, 3, 4)
        ``d points[:, k, i] / d theta_j``, mm/rad (only with ``jacobian=True``).

    Examples
    --------
    >>> p = Finger.paper().to_paper()
    >>> pts, jac = model_landmarks(p, np.zeros((1, 4)), jacobian=True)
    >>> pts[0, :, 2], jac[0, 2, 1]
    (array([38., 66., 89.]), array([ 0., 93., 51., 23.]))
    """
    p = np.asarray(p, dtype=float)
    theta = np.asarray(theta, dtype=float)
    t1, t2, t3, t4 = (theta[:, k] for k in range(4))
    n = theta.shape[0]
    # Planar chain in frame 1's y-z plane: (Y, Z) positions, (ch, sh) headings.
    Y = np.zeros(n)
    Z = np.full(n, -p[_C2])
    ch = np.ones(n)
    sh = np.zeros(n)
    joints = ((p[_B2], p[_C2], t2, p[_L1]), (p[_B4], p[_C4], t3, p[_L2]),
              (p[_B5], p[_C5], t4, p[_L3]))
    ends, pivots, slides = [], [], []
    for across, along, t, length in joints:
        u, z, cphi, sphi = ellipse_contact_frame(across, along, t)
        Yo = Y + u * ch + z * sh
        Zo = Z - u * sh + z * ch
        if jacobian:
            du, dz, dphi = ellipse_contact_derivative(across, along, t)
            slides.append((du * ch + dz * sh, -du * sh + dz * ch, dphi))
            pivots.append((Yo, Zo))
        ch, sh = ch * cphi - sh * sphi, sh * cphi + ch * sphi
        Y = Yo + length * sh
        Z = Zo + length * ch
        ends.append((Y, Z))
    u1, z1, c1, s1 = ellipse_contact_frame(p[_A1], p[_C1], t1)
    pts = np.empty((n, 3, 3))
    for k, (Yk, Zk) in enumerate(ends):
        pts[:, k, 0] = u1 + Zk * s1
        pts[:, k, 1] = Yk
        pts[:, k, 2] = z1 + Zk * c1
    if not jacobian:
        return pts
    jac = np.zeros((n, 3, 3, 4))
    du1, dz1, dph1 = ellipse_contact_derivative(p[_A1], p[_C1], t1)
    for k, (Yk, Zk) in enumerate(ends):
        jac[:, k, 0, 0] = du1 + Zk * c1 * dph1
        jac[:, k, 2, 0] = dz1 - Zk * s1 * dph1
        for j in range(k + 1):  # joint j (theta_{j+2}) moves landmarks k >= j
            (dY, dZ, dphi), (Yo, Zo) = slides[j], pivots[j]
            jY = dY + dphi * (Zk - Zo)
            jZ = dZ - dphi * (Yk - Yo)
            jac[:, k, 0, j + 1] = jZ * s1
            jac[:, k, 1, j + 1] = jY
            jac[:, k, 2, j + 1] = jZ * c1
    return pts, jac


def _initial_angles(points, p):
    """Angles from the registered PIP, DIP and tip by geometry, as if every joint were a circle.

    ``points`` is (n, 3, 3) in frame 0. theta1 is the direction of the
    finger's points in the x-z plane; the F/E angles are the turns between
    consecutive bones in the finger's own plane.
    """
    # The points lie (nearly) on a line through the origin in the x-z projection, at
    # theta1 from +z; its principal axis is robust where a flexed finger's z nears 0.
    x, z = points[..., 0], points[..., 2]
    t1 = 0.5 * np.arctan2(2 * np.sum(x * z, axis=1), np.sum(z * z - x * x, axis=1))
    # Planar coordinates: Y = y, Z along the abducted z (from the MCP F/E centre).
    Y = points[..., 1]
    Z = points[..., 0] * np.sin(t1)[:, None] + points[..., 2] * np.cos(t1)[:, None]
    Z = Z - (p[_C1] - p[_C2])
    Y0 = np.concatenate([np.zeros((len(Y), 1)), Y], axis=1)
    Z0 = np.concatenate([np.zeros((len(Z), 1)), Z], axis=1)
    heading = np.arctan2(np.diff(Y0, axis=1), np.diff(Z0, axis=1))
    rel = np.diff(np.concatenate([np.zeros((len(Y), 1)), heading], axis=1), axis=1)
    rel = (rel + np.pi) % (2 * np.pi) - np.pi
    return np.column_stack([t1, rel])


# ---------------------------------------------------------------------- residuals and solvers


def _frame_residuals(p, alpha, theta, data, w, rigid):
    """Residuals ``(n, rows)`` per frame: [base, MCP if rigid], PIP, DIP, tip, coupling."""
    n = theta.shape[0]
    lm = (model_landmarks(p, theta) - data[:, 2:5]).reshape(n, 9)
    if rigid:
        base = np.array([0.0, 0.0, -p[_L0]]) - data[:, 0]
        lm = np.concatenate([base, -data[:, 1], lm], axis=1)
    coupling = w * (theta[:, 2] - alpha * theta[:, 3])
    return np.concatenate([lm, coupling[:, None]], axis=1)


def _frame_jacobian(p, alpha, theta, w, rigid):
    """Analytic ``d residuals / d theta``, ``(n, rows, 4)``."""
    n = theta.shape[0]
    off = 6 if rigid else 0
    J = np.zeros((n, off + 10, 4))
    _, jac = model_landmarks(p, theta, jacobian=True)
    J[:, off:off + 9] = jac.reshape(n, 9, 4)
    J[:, off + 9, 2] = w
    J[:, off + 9, 3] = -w * alpha
    return J


def _frame_cost(p, alpha, theta, data, w):
    r = _frame_residuals(p, alpha, theta, data, w, False)
    return np.einsum("nr,nr->n", r, r)


def solve_angles(p, alpha, data, theta0, *, coupling_weight=COUPLING_WEIGHT,
                 max_iter=ANGLE_MAX_ITER):
    """Every frame's angles for a fixed finger: Levenberg-Marquardt, one damping per frame.

    Frames are independent once the finger is fixed, so each gets its own
    4 x 4 damped Gauss-Newton step and its own damping (a single trust region
    over all frames would let the worst frame set everyone's step).

    Parameters
    ----------
    p : array_like, shape (12,)
        The paper's parameters, mm.
    alpha : float
        Coupling ratio.
    data : ndarray, shape (n, 5, 3)
        Landmarks in the finger's frame, mm (only PIP, DIP and tip are used).
    theta0 : ndarray, shape (n, 4)
        Starting angles, rad.
    coupling_weight : float
        Weight of the soft coupling residual, mm/rad.
    max_iter : int
        Bound on iterations.

    Returns
    -------
    theta : ndarray, shape (n, 4)
        rad.
    converged : ndarray of bool, shape (n,)
        Frames whose step or cost change fell below tolerance.
    """
    theta = np.array(theta0, dtype=float)
    n = theta.shape[0]
    w = coupling_weight
    r = _frame_residuals(p, alpha, theta, data, w, False)
    cost = np.einsum("nr,nr->n", r, r)
    lam = np.full(n, _LM_LAMBDA0)
    done = np.zeros(n, dtype=bool)
    eye = np.eye(4)
    for _ in range(max_iter):
        act = ~done
        if not act.any():
            break
        J = _frame_jacobian(p, alpha, theta[act], w, False)
        JtJ = np.einsum("nri,nrj->nij", J, J)
        g = np.einsum("nri,nr->ni", J, r[act])
        # Marquardt's scaling (diag of J^T J) keeps the step invariant to angle units;
        # the floor keeps a frame whose DIP does not move the tip solvable.
        diag = np.maximum(np.einsum("nii->ni", JtJ), _LM_DIAG_FLOOR)
        A = JtJ + lam[act, None, None] * diag[:, :, None] * eye
        step = -np.linalg.solve(A, g[..., None])[..., 0]
        trial = theta[act] + step
        r_new = _frame_residuals(p, alpha, trial, data[act], w, False)
        c_new = np.einsum("nr,nr->n", r_new, r_new)
        better = c_new <= cost[act]
        idx = np.flatnonzero(act)
        acc = idx[better]
        small = (np.abs(step).max(axis=1) < ANGLE_XTOL) | (
            cost[act] - c_new <= ANGLE_FTOL * np.maximum(cost[act], _TINY_COST))
        theta[acc] = trial[better]
        r[acc] = r_new[better]
        cost[acc] = c_new[better]
        lam[acc] = np.maximum(lam[acc] / _LM_DOWN, _LM_LAMBDA_MIN)
        lam[idx[~better]] *= _LM_UP
        done[idx[small & better]] = True
        done[idx[lam[idx] > _LM_LAMBDA_MAX]] = True  # no descent left: a minimum
    return theta, done


def _angles_of_new_frames(p, alpha, data, ref_data, ref_theta, w):
    """Angles of frames not in the fit: the better of two starts per frame.

    One start is the geometric guess, the other the angles of the fitted frame
    whose PIP, DIP and tip are nearest (a k-d tree over the 9 coordinates).
    """
    guess, _ = solve_angles(p, alpha, data, _initial_angles(data[:, 2:5], p), coupling_weight=w)
    _, nearest = cKDTree(ref_data[:, 2:5].reshape(len(ref_data), 9)).query(
        data[:, 2:5].reshape(len(data), 9))
    warm, _ = solve_angles(p, alpha, data, ref_theta[nearest], coupling_weight=w)
    pick = _frame_cost(p, alpha, warm, data, w) < _frame_cost(p, alpha, guess, data, w)
    return np.where(pick[:, None], warm, guess)


class _Shared:
    """The shared parameters: which paper entries are free, their vector, the priors."""

    def __init__(self, p_base, alpha, spec, *, fit_alpha, rigid, priors=(), prior_weight=0.0):
        self.p_base = np.array(p_base, dtype=float)
        self.alpha = float(alpha)
        self.spec = spec  # tuple of (name, paper indices)
        self.fit_alpha = fit_alpha
        self.rigid = rigid
        self.priors = tuple(priors) if prior_weight > 0 and spec else ()
        self.prior_weight = prior_weight
        self.names = [name for name, _ in spec] + (["alpha"] if fit_alpha else [])
        self.names += list(_RIGID) if rigid else []
        self.m = len(self.names)

    def vector(self, p, alpha):
        """The shared vector of a finger: log semi-axes and lengths, log alpha, correction."""
        vals = [np.log(p[idx[0]]) for _, idx in self.spec]
        if self.fit_alpha:
            vals.append(np.log(alpha))
        if self.rigid:
            vals.extend([0.0] * 6)
        return np.array(vals, dtype=float)

    def unpack(self, s):
        """Paper parameters (12,), alpha and the rigid correction (6,) or None."""
        p = self.p_base.copy()
        for (_, idx), v in zip(self.spec, s, strict=False):
            p[list(idx)] = np.exp(v)
        j = len(self.spec)
        alpha = np.exp(s[j]) if self.fit_alpha else self.alpha
        j += int(self.fit_alpha)
        correction = s[j:j + 6] if self.rigid else None
        return p, alpha, correction

    def values(self, s):
        """The shared parameters by name, in their units (mm, alpha, rad and mm)."""
        k = len(self.spec) + int(self.fit_alpha)
        return dict(zip(self.names, np.concatenate([np.exp(s[:k]), s[k:]]), strict=True))

    def prior(self, p):
        return np.array([self.prior_weight * np.log(p[i] / p[j]) for i, j in self.priors])


def _corrected(data, correction):
    """Registered landmarks moved by the rigid correction (rotation vector, translation)."""
    if correction is None:
        return data
    R = Rotation.from_rotvec(correction[:3]).as_matrix()
    return data @ R.T + correction[3:]


class _Projected:
    """The fit with every frame's angles eliminated (variable projection).

    For shared parameters ``s`` the angles are solved frame by frame
    (:func:`solve_angles`, warm-started), and the residual is the landmark
    fit at those angles; its Jacobian is Kaufman's projection
    ``(I - J_t (J_t^T J_t)^-1 J_t^T) J_s`` of the block-sparse full Jacobian,
    computed one frame block at a time. The outer problem has only the shared
    unknowns (at most 15), so each least-squares step is exact.
    """

    def __init__(self, shared, data, theta0, w, progress):
        self.shared = shared
        self.data = data
        self.theta = np.array(theta0, dtype=float)
        self.w = w
        self.progress = progress
        self.nfev = 0
        self._cache = None
        self._best = np.inf

    def _angles(self, s):
        if self._cache is not None and np.array_equal(self._cache[0], s):
            return self._cache[1:]
        p, alpha, correction = self.shared.unpack(s)
        data = _corrected(self.data, correction)
        theta, _ = solve_angles(p, alpha, data, self.theta, coupling_weight=self.w)
        cost = _frame_cost(p, alpha, theta, data, self.w)
        # A frame far worse than the rest has lost its way from the warm start (a trial
        # step of the outer solver can be wild): start it again from the geometry.
        bad = cost > _LOST_FRAME_FACTOR * np.median(cost) + _LOST_FRAME_FLOOR
        if bad.any():
            again, _ = solve_angles(p, alpha, data[bad], _initial_angles(data[bad, 2:5], p),
                                    coupling_weight=self.w)
            better = _frame_cost(p, alpha, again, data[bad], self.w) < cost[bad]
            idx = np.flatnonzero(bad)[better]
            theta[idx] = again[better]
        total = float(_frame_cost(p, alpha, theta, data, self.w).sum())
        if total < self._best:  # warm-start from the best point seen, not a rejected trial
            self._best = total
            self.theta = theta
        self._cache = (s.copy(), theta, data, p, alpha)
        return theta, data, p, alpha

    def residuals(self, s):
        self.nfev += 1
        if self.progress is not None:
            self.progress.update(1)
        theta, data, p, alpha = self._angles(s)
        r = _frame_residuals(p, alpha, theta, data, self.w, self.shared.rigid)
        return np.concatenate([r.reshape(-1), self.shared.prior(p)])

    def jacobian(self, s):
        theta, _, p, alpha = self._angles(s)
        sh = self.shared
        f0 = _frame_residuals(p, alpha, theta, _corrected(self.data, sh.unpack(s)[2]), self.w,
                              sh.rigid)
        q0 = sh.prior(p)
        Js = np.empty((*f0.shape, sh.m))
        Jq = np.empty((q0.size, sh.m))
        for j in range(sh.m):
            h = _FD_STEP * max(1.0, abs(s[j]))
            sj = s.copy()
            sj[j] += h
            pj, aj, cj = sh.unpack(sj)
            Js[..., j] = (_frame_residuals(pj, aj, theta, _corrected(self.data, cj), self.w,
                                           sh.rigid) - f0) / h
            Jq[:, j] = (sh.prior(pj) - q0) / h
        Jt = _frame_jacobian(p, alpha, theta, self.w, sh.rigid)
        JtJ = np.einsum("nri,nrj->nij", Jt, Jt) + _PROJECTION_RIDGE * np.eye(4)
        coef = np.linalg.solve(JtJ, np.einsum("nri,nrj->nij", Jt, Js))
        Jp = Js - np.einsum("nri,nij->nrj", Jt, coef)
        return np.concatenate([Jp.reshape(-1, sh.m), Jq])

    def solve(self, s0, *, loss, f_scale, max_nfev):
        # MINPACK's Levenberg-Marquardt: dense, fine for at most 15 unknowns, and measured
        # to need half the evaluations of trf along the flat valleys of this problem.
        return least_squares(
            self.residuals, s0, jac=self.jacobian, method="lm", x_scale="jac", loss=loss,
            f_scale=f_scale, ftol=FTOL, xtol=XTOL, gtol=GTOL, max_nfev=max_nfev,
        )


class _Sparse:
    """The fit over every frame's angles and the shared parameters at once.

    The unknowns are ``[theta (n*4), shared (m)]``. The residual rows are, per
    frame, the landmark coordinates (9, or 15 with the rigid correction) and
    the coupling residual, then one row per shape prior. The Jacobian is a
    CSR matrix of fixed pattern: each frame's rows hold its four angles
    (analytic) and every shared column (forward differences).
    """

    def __init__(self, shared, data, w, progress):
        self.shared = shared
        self.data = data
        self.n = n = data.shape[0]
        self.w = w
        self.progress = progress
        self.nfev = 0
        m = shared.m
        self.rows = (15 if shared.rigid else 9) + 1
        width = 4 + m
        cols = np.empty((n, self.rows, width), dtype=np.int64)
        cols[..., :4] = (4 * np.arange(n))[:, None, None] + np.arange(4)
        cols[..., 4:] = 4 * n + np.arange(m)
        n_prior = len(shared.priors)
        self._indices = np.concatenate([cols.reshape(-1), np.tile(4 * n + np.arange(m), n_prior)])
        nnz = n * self.rows * width
        self._indptr = np.concatenate(
            [np.arange(0, nnz + 1, width), nnz + m * np.arange(1, n_prior + 1)]
        )
        self.shape = (n * self.rows + n_prior, 4 * n + m)

    def jac_sparsity(self):
        """The Jacobian's sparsity pattern (what ``jac_sparsity`` would be), CSR of ones."""
        return sparse.csr_matrix(
            (np.ones(self._indices.size), self._indices, self._indptr), shape=self.shape
        )

    def split(self, x):
        return x[: 4 * self.n].reshape(self.n, 4), x[4 * self.n:]

    def _parts(self, theta, s):
        p, alpha, correction = self.shared.unpack(s)
        f = _frame_residuals(p, alpha, theta, _corrected(self.data, correction), self.w,
                             self.shared.rigid)
        return f, self.shared.prior(p)

    def residuals(self, x):
        self.nfev += 1
        if self.progress is not None:
            self.progress.update(1)
        f, q = self._parts(*self.split(x))
        return np.concatenate([f.reshape(-1), q])

    def jacobian(self, x):
        theta, s = self.split(x)
        p, alpha, _ = self.shared.unpack(s)
        m = self.shared.m
        block = np.zeros((self.n, self.rows, 4 + m))
        qblock = np.zeros((len(self.shared.priors), m))
        block[:, :, :4] = _frame_jacobian(p, alpha, theta, self.w, self.shared.rigid)
        f0, q0 = self._parts(theta, s)
        for j in range(m):
            h = _FD_STEP * max(1.0, abs(s[j]))
            sj = s.copy()
            sj[j] += h
            f1, q1 = self._parts(theta, sj)
            block[:, :, 4 + j] = (f1 - f0) / h
            qblock[:, j] = (q1 - q0) / h
        vals = np.concatenate([block.reshape(-1), qblock.reshape(-1)])
        return sparse.csr_matrix((vals, self._indices, self._indptr), shape=self.shape)

    def solve(self, theta0, s0, *, loss, f_scale, max_nfev):
        x0 = np.concatenate([theta0.reshape(-1), s0])
        # dogbox: measured to converge where trf crawls along the flat valleys.
        return least_squares(
            self.residuals, x0, jac=self.jacobian, method="dogbox", tr_solver="lsmr",
            x_scale="jac", loss=loss, f_scale=f_scale, ftol=FTOL, xtol=XTOL, gtol=GTOL,
            max_nfev=max_nfev, tr_options={"atol": LSMR_TOL, "btol": LSMR_TOL},
        )


# ---------------------------------------------------------------------- the result


@dataclass(frozen=True, eq=False)
class FingerFit:
    """A finger fitted to a landmark recording.

    Attributes
    ----------
    finger : Finger
        The fitted finger, its ``alpha`` fitted (limits those of the start).
    model : str
        ``"elliptic"`` or ``"circular"``.
    theta : ndarray, shape (n_frames, 4)
        Joint angles of every frame, rad (held-out frames fitted with the
        finger fixed; NaN for frames without all landmarks).
    transform : ndarray, shape (4, 4) or (n_frames, 4, 4)
        Device -> finger frame (with ``refine_transform``, the registration
        corrected by the fit); one per frame with ``per_frame=True``.
    rms : float
        Root mean square distance of the model's PIP, DIP and tip from the
        recorded ones over the fitted frames, mm.
    landmark_rms : ndarray, shape (5,)
        The same per landmark (metacarpal base, MCP, PIP, DIP, tip) over the
        fitted frames, in the finger's frame, mm.
    holdout_rms : float
        ``rms`` over the held-out frames (NaN without any), mm.
    errors : ndarray, shape (n_frames, 5)
        Distance of each model landmark from the recorded one, mm.
    holdout : ndarray of bool, shape (n_frames,)
        Frames left out of the fit of the finger.
    coupling_rms : float
        RMS of ``theta3 - alpha * theta4`` over the fitted frames, rad: how far
        the recording is from obeying the coupling.
    parameters : dict
        The fitted shared parameters by name (mm, alpha, rotation vector rad
        and translation mm of the correction).
    registration : FingerRegistration
        The initial registration.
    converged : bool
        Whether the least-squares run met a tolerance (not just ``max_nfev``).
    nfev : int
        Residual evaluations, all runs.
    message : str
        One line.
    """

    finger: Finger
    model: str
    theta: np.ndarray
    transform: np.ndarray
    rms: float
    landmark_rms: np.ndarray
    holdout_rms: float
    errors: np.ndarray
    holdout: np.ndarray
    coupling_rms: float
    parameters: dict
    registration: FingerRegistration
    converged: bool
    nfev: int
    message: str

    @property
    def success(self):
        """Alias of ``converged``."""
        return self.converged

    def summary(self):
        """A few lines for people: the finger, the errors, the convergence."""
        f = self.finger
        lines = [
            f"{self.model} finger: {self.message}",
            f"  rms {self.rms:.3f} mm (fitted frames), held-out rms {self.holdout_rms:.3f} mm",
            "  per landmark (base, MCP, PIP, DIP, tip): "
            + ", ".join(f"{v:.3f}" for v in self.landmark_rms) + " mm",
            "  semi-axes a1 c1 c2 b2 b4 c4 c5 b5: "
            + " ".join(f"{v:.3f}" for v in f.to_paper()[:8]) + " mm",
            "  bones L0 L1 L2 L3: " + " ".join(f"{v:.3f}" for v in f.to_paper()[8:]) + " mm",
            f"  alpha {f.alpha:.4f} (coupling rms {np.degrees(self.coupling_rms):.2f} deg)",
        ]
        return "\n".join(lines)

    def to_dict(self):
        """The numbers as plain Python types (for JSON)."""
        return {
            "model": self.model,
            "paper_parameters_mm": [float(v) for v in self.finger.to_paper()],
            "alpha": float(self.finger.alpha),
            "rms_mm": float(self.rms),
            "holdout_rms_mm": None if np.isnan(self.holdout_rms) else float(self.holdout_rms),
            "landmark_rms_mm": dict(
                zip(("metacarpal_base", "mcp", "pip", "dip", "tip"),
                    (float(v) for v in self.landmark_rms), strict=True)
            ),
            "coupling_rms_rad": float(self.coupling_rms),
            "n_frames": int(self.theta.shape[0]),
            "n_holdout": int(self.holdout.sum()),
            "parameters": {k: float(v) for k, v in self.parameters.items()},
            "transform": np.asarray(self.transform).tolist() if self.transform.ndim == 2 else None,
            "converged": bool(self.converged),
            "nfev": int(self.nfev),
            "message": self.message,
        }


def _rms(err):
    err = err[np.isfinite(err)]
    return float(np.sqrt(np.mean(err**2))) if err.size else float("nan")


def fit_finger(
    landmarks,
    model="elliptic",
    *,
    mask=None,
    start=None,
    registration="rigid",
    refine_transform=True,
    fit_alpha=True,
    coupling_weight=COUPLING_WEIGHT,
    prior_weight=PRIOR_WEIGHT,
    holdout=HOLDOUT,
    length_tolerance=None,
    solver="projection",
    max_nfev=MAX_NFEV,
    quiet=False,
):
    """Fit a finger (semi-axes, bone lengths, coupling) and every frame's angles to landmarks.

    Parameters
    ----------
    landmarks : array_like, shape (n_frames, 5, 3)
        Metacarpal base, MCP, PIP, DIP and fingertip per frame in the capture
        device's frame, mm (e.g. ``condyle.io.read_leap(path).markers``); frames
        with NaN are left out.
    model : {"elliptic", "circular"}
        Which joints to fit (see the module's notes for the parameters).
    mask : array_like of bool, shape (n_frames,) or (n_frames, 5), optional
        True where valid (a reader's mask of dropped frames).
    start : Finger, optional
        Starting finger; its ``along`` semi-axes c2, c4, c5 are kept (they
        trade off against the bone lengths) and its limits are the result's.
        Default: :meth:`Finger.paper_elliptic` or :meth:`Finger.paper`.
    registration : {"rigid", "per-frame", "per-frame-plane"}
        How the recording is put into the finger's frame
        (:func:`~condyle.fit.register.register_finger`): one rigid transform
        (a hand that keeps still; ``transform`` is then 4 x 4); one per frame
        from that frame's MCP and metacarpal (a hand that moves); or, in
        addition, the roll about the metacarpal from each frame's own finger
        plane (a hand that also turns: the Leap Motion recordings).
    refine_transform : bool
        Fit a rigid correction of the registration (6 parameters) along with
        the finger, with the metacarpal base and MCP as residuals too.
    fit_alpha : bool
        Fit the coupling ratio; otherwise keep the start's.
    coupling_weight : float
        Weight of the soft coupling residual, mm/rad (0 turns it off, and
        alpha is then not fitted).
    prior_weight : float
        Weight of the shape priors (:data:`PRIOR_WEIGHT`), mm; 0 turns them off.
    holdout : float or array_like of bool, shape (n_frames,)
        Fraction of frames held out (contiguous blocks, :func:`holdout_frames`),
        or which frames to hold out (e.g. the frames a later test tracks).
    length_tolerance : float, optional
        Leave out frames whose landmark distances (:func:`landmark_distances`)
        differ from the recording's median by more than this fraction. Leap
        Motion now and then re-estimates the hand's size: the last 1846 frames
        of the paper's ``rectangular.txt`` are its whole skeleton scaled by
        0.95-0.99, which no finger of fixed bones fits. Default: keep all.
    solver : {"projection", "sparse"}
        ``"projection"`` (default): least squares in the shared parameters with
        every frame's angles solved inside (variable projection, the
        block-sparse Jacobian reduced frame by frame); ``"sparse"``: one least
        squares over the angles and the shared parameters together with a
        sparse Jacobian (lsmr). Both minimise the same cost; the first is
        faster and more robust on long recordings.
    max_nfev : int
        Bound on residual evaluations of the least-squares run.
    quiet : bool
        No progress bar (tqdm, on stderr).

    Returns
    -------
    FingerFit

    Raises
    ------
    CondyleError
        On a bad shape or option, too few valid frames, or bones too short
        for the start's semi-axes.

    Examples
    --------
    >>> truth = Finger.paper().replace(alpha=1.5)
    >>> rng = np.random.default_rng(0)
    >>> t4 = rng.uniform(0, 0.8, 40)
    >>> theta = np.column_stack([rng.uniform(-0.4, 0.4, 40), rng.uniform(0, 1.2, 40),
    ...                          1.5 * t4, t4])
    >>> fit = fit_finger(truth.landmarks(theta), model="circular", holdout=0, quiet=True)
    >>> fit.converged, round(fit.rms, 6), round(fit.finger.alpha, 6)
    (True, 0.0, 1.5)
    """
    lm = as_markers(landmarks, "landmarks", n_markers=5)
    if model not in MODELS:
        raise CondyleError(f"Expected `model` to be one of {', '.join(MODELS)}, got {model!r}.")
    if registration not in REGISTRATIONS:
        raise CondyleError(
            f"Expected `registration` to be one of {', '.join(REGISTRATIONS)}, "
            f"got {registration!r}."
        )
    if solver not in SOLVERS:
        raise CondyleError(f"Expected `solver` to be one of {', '.join(SOLVERS)}, got {solver!r}.")
    coupling_weight = as_positive(coupling_weight, "coupling_weight", allow_zero=True)
    prior_weight = as_positive(prior_weight, "prior_weight", allow_zero=True)
    if isinstance(max_nfev, bool) or not isinstance(max_nfev, numbers.Integral) or max_nfev < 1:
        raise CondyleError(f"Expected `max_nfev` to be a positive integer, got {max_nfev!r}.")
    fit_alpha = bool(fit_alpha) and coupling_weight > 0
    if start is None:
        start = Finger.paper_elliptic() if model == "elliptic" else Finger.paper()
    if not isinstance(start, Finger):
        raise CondyleError(f"Expected `start` to be a Finger, got {type(start).__name__}.")
    if model == "circular":
        start = start.circular()

    n_off_length = 0
    if length_tolerance is not None:
        length_tolerance = as_positive(length_tolerance, "length_tolerance")
        dist_all = landmark_distances(lm)
        ok = np.all(np.isfinite(dist_all), axis=1)
        if mask is not None:
            m = np.asarray(mask, dtype=bool)
            ok &= np.all(m, axis=1) if m.ndim == 2 else m
        if ok.any():
            ratio = dist_all / np.median(dist_all[ok], axis=0)
            near = np.all(np.abs(ratio - 1) <= length_tolerance, axis=1)
            n_off_length = int(np.count_nonzero(ok & ~near))
            mask = ok & near
    per_frame = registration != "rigid"
    reg = register_finger(lm, mask=mask, per_frame=per_frame,
                          plane="frame" if registration == "per-frame-plane" else "recording")
    valid = reg.valid
    if np.ndim(holdout) == 0:
        held = holdout_frames(lm.shape[0], holdout) & valid
    else:
        held = np.asarray(holdout)
        if held.dtype != bool or held.shape != (lm.shape[0],):
            raise CondyleError(
                f"Expected `holdout` to be a fraction or booleans of shape ({lm.shape[0]},), "
                f"got {held.dtype} of shape {held.shape}."
            )
        held = held & valid
    train = valid & ~held
    if train.sum() < 2:
        raise CondyleError(f"Expected at least 2 valid frames to fit, got {int(train.sum())}.")
    data = reg.apply(lm)
    dist = np.median(landmark_distances(data[valid]), axis=0)

    # Bones from the landmark distances of the straight finger: MCP-PIP = c1 + L1, ...
    p0 = start.to_paper().copy()
    p0[_L0] = dist[0]
    for li, along, d in ((_L1, _C1, dist[1]), (_L2, _C4, dist[2]), (_L3, _C5, dist[3])):
        p0[li] = d - p0[along]
        if p0[li] <= 0:
            raise CondyleError(
                f"A recorded bone ({d:.2f} mm) is shorter than the start finger's semi-axis "
                f"({p0[along]:.2f} mm); pass a `start` finger with smaller semi-axes."
            )
    shared = _Shared(p0, start.alpha, _SHARED[model] + _LENGTHS, fit_alpha=fit_alpha,
                     rigid=refine_transform, priors=_PRIORS[model], prior_weight=prior_weight)
    s0 = shared.vector(p0, start.alpha)

    progress = None
    if not quiet:
        from tqdm.auto import tqdm

        progress = tqdm(total=max_nfev, desc=f"fit-finger {model}", unit="eval",
                        file=sys.stderr, leave=False)
    try:
        # The angles of the start finger first: the geometric guess treats every joint
        # as a circle.
        theta0, _ = solve_angles(p0, start.alpha, data[train],
                                 _initial_angles(data[train, 2:5], p0),
                                 coupling_weight=coupling_weight)
        if solver == "projection":
            prob = _Projected(shared, data[train], theta0, coupling_weight, progress)
            sol = prob.solve(s0, loss="linear", f_scale=1.0, max_nfev=max_nfev)
            s = sol.x
            theta_train = prob._angles(s)[0]
        else:
            prob = _Sparse(shared, data[train], coupling_weight, progress)
            sol = prob.solve(theta0, s0, loss="linear", f_scale=1.0, max_nfev=max_nfev)
            theta_train, s = prob.split(sol.x)
    finally:
        if progress is not None:
            progress.close()
    p, alpha, correction = shared.unpack(s)
    converged = bool(sol.status > 0)

    D = np.eye(4)
    if correction is not None:
        D[:3, :3] = Rotation.from_rotvec(correction[:3]).as_matrix()
        D[:3, 3] = correction[3:]
    finger_data = np.full_like(lm, np.nan)
    finger_data[valid] = apply_transform(D, data[valid])
    theta = np.full((lm.shape[0], 4), np.nan)
    theta[train] = theta_train
    if held.any():
        # The held-out frames' angles with the finger (and the correction) held fixed.
        theta[held] = _angles_of_new_frames(p, alpha, finger_data[held], finger_data[train],
                                            theta_train, coupling_weight)

    finger = Finger.from_paper(p, alpha=alpha, limits=start.limits)
    errors = np.full((lm.shape[0], 5), np.nan)
    errors[valid] = np.linalg.norm(finger.landmarks(theta[valid]) - finger_data[valid], axis=-1)
    rms = _rms(errors[train, 2:])
    hold_rms = _rms(errors[held, 2:]) if held.any() else float("nan")
    coupling = theta[train, 2] - alpha * theta[train, 3]
    transform = np.einsum("ij,...jk->...ik", D, reg.transform)
    status = "converged" if converged else f"stopped after {prob.nfev} evaluations (not converged)"
    message = (
        f"{status}; {int(train.sum())} frames fitted, {int(held.sum())} held out, "
        f"registration {registration}; rms {rms:.3f} mm, held-out {hold_rms:.3f} mm"
    )
    if n_off_length:
        message += f"; {n_off_length} frames left out for bone lengths off the median"
    return FingerFit(
        finger=finger,
        model=model,
        theta=theta,
        transform=transform,
        rms=rms,
        landmark_rms=np.array([_rms(errors[train, k]) for k in range(5)]),
        holdout_rms=hold_rms,
        errors=errors,
        holdout=held,
        coupling_rms=float(np.sqrt(np.mean(coupling**2))),
        parameters=shared.values(s),
        registration=reg,
        converged=converged,
        nfev=prob.nfev,
        message=message,
    )
