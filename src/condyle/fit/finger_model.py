"""The fitted finger's model: its free parameters, its landmarks, its residuals.

What :func:`~condyle.fit.finger.fit_finger` fits. A frame's residuals
(:func:`_frame_residuals`, their analytic derivatives by the frame's four
angles :func:`_frame_jacobian`) are

* the distances of the model's PIP, DIP and fingertip (:func:`model_landmarks`,
  the chain of :meth:`Finger.landmarks <condyle.Finger.landmarks>` with its
  analytic Jacobian) from the recorded ones, mm;
* with the rigid correction of the registration, also the recorded metacarpal
  base's and MCP's distances from (0, 0, -L0) and the origin;
* the PIP-DIP coupling, ``coupling_weight * (theta3 - alpha * theta4)``
  (:data:`COUPLING_WEIGHT`).

The parameters all frames share (:class:`_Shared`) are the finger's free
semi-axes and bone lengths, alpha and the rigid correction, packed into one
vector; the shape priors are residuals of their own. :func:`landmark_distances`
gives the bones as a recording sees them, which start the fit.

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
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .._validation import as_markers
from ..joint import ellipse_contact_derivative, ellipse_contact_frame

__all__ = [
    "COUPLING_WEIGHT",
    "MODELS",
    "PRIOR_WEIGHT",
    "landmark_distances",
    "model_landmarks",
]

#: The finger models :func:`~condyle.fit.finger.fit_finger` knows.
MODELS = ("elliptic", "circular")
#: Weight of the soft coupling residual, mm per rad of ``theta3 - alpha * theta4``:
#: a 0.1 rad (6 degree) departure costs as much as 0.1 mm of landmark error.
COUPLING_WEIGHT = 1.0
#: Weight of the shape priors, mm per unit of log(semi-axis ratio): it settles the
#: directions the landmarks leave flat (see the module notes), and is negligible
#: against thousands of frames wherever they do decide.
PRIOR_WEIGHT = 1.0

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
    >>> from condyle import Finger
    >>> landmark_distances(Finger.paper().landmarks(np.zeros((1, 4))))
    array([[90., 38., 28., 23.]])
    """
    lm = as_markers(landmarks, "landmarks", n_markers=5)
    return np.linalg.norm(np.diff(lm, axis=1), axis=-1)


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
    >>> from condyle import Finger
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


# ---------------------------------------------------------------------- a frame's residuals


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

# ---------------------------------------------------------------------- the shared parameters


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

