"""The results of the planar joint fits: :class:`CircleFit` and :class:`EllipseFit`.

Frozen records of a fitted circle or ellipse (parameters, the per-point errors
of the paper's measure and their MSE, the signed orthogonal distances,
``success``/``converged`` and a one-line message), made by
:func:`condyle.fit.planar.fit_circle` and :func:`condyle.fit.planar.fit_ellipse`,
with methods that score new points under the fitted curve.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import CondyleError
from ..results import Result, deprecated_alias
from .measure import ellipse_distance, ellipse_points, paper_errors

__all__ = ["SCORES", "CircleFit", "EllipseFit", "frozen"]

#: Per-point scores of a fit: the paper's measure, its radial variant (zero on the
#: curve), and the signed orthogonal distance in mm.
SCORES = ("paper", "radial", "distance")


def frozen(a, dtype=float):
    """A read-only copy of `a` (the fit results' arrays), of ``dtype``."""
    a = np.array(a, dtype=dtype)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, repr=False)
class _PlanarModel(Result):
    """The scores and status shared by the circle and ellipse results, and their evaluation."""

    errors: np.ndarray
    mse: float
    distances: np.ndarray
    rms: float
    success: bool
    converged: bool
    nfev: int
    message: str

    rms_distance = deprecated_alias("rms", "rms_distance")

    def error(self, xy, *, point="parametric"):
        """The paper's per-point errors of new points ``xy`` (n, 2) under this fit."""
        return paper_errors(xy, self.axes, self.centre, self.rotation, point=point)

    def mse_of(self, xy, *, point="parametric"):
        """The paper's MSE of new points ``xy`` (n, 2) under this fit."""
        return float(np.mean(self.error(xy, point=point) ** 2))

    def distance(self, xy):
        """Signed orthogonal distances (mm) of new points ``xy`` (n, 2) from the curve."""
        return ellipse_distance(xy, self.axes, self.centre, self.rotation)

    def score(self, xy, kind="paper"):
        """Per-point scores of new points ``xy`` (n, 2): see :data:`SCORES`."""
        if kind == "paper":
            return self.error(xy)
        if kind == "radial":
            return self.error(xy, point="radial")
        if kind == "distance":
            return self.distance(xy)
        raise CondyleError(f"Unknown score {kind!r}; expected one of {', '.join(SCORES)}.")

    def points(self, t):
        """Model points ``(..., 2)`` mm at parametric angles ``t`` (rad)."""
        return ellipse_points(t, self.axes, self.centre, self.rotation)

    @property
    def n_points(self):
        return len(self.errors)

    def _common_dict(self):
        return {
            "method": self.method,
            "centre": [float(c) for c in self.centre],
            "centre_fitted": bool(self.centre_fitted),
            "mse": float(self.mse),
            "rms_distance": float(self.rms),
            "rms": float(self.rms),
            "n_points": int(self.n_points),
            "success": bool(self.success),
            "converged": bool(self.converged),
            "nfev": int(self.nfev),
            "message": self.message,
        }


@dataclass(frozen=True, repr=False)
class CircleFit(_PlanarModel):
    """A circle fitted to a planar trajectory.

    Attributes
    ----------
    centre : ndarray, shape (2,)
        Centre of rotation, mm (given or fitted, see ``centre_fitted``).
    radius : float
        mm.
    method : str
        ``"paper"``, ``"metric"`` or ``"geometric"``.
    centre_fitted : bool
        Whether the centre was fitted.
    errors : ndarray, shape (n,)
        The paper's per-point errors.
    mse : float
        The paper's MSE, the mean of ``errors**2``.
    distances : ndarray, shape (n,)
        Signed orthogonal distances from the circle, mm (outside positive).
    rms : float
        Their root mean square, mm (``rms_distance`` its deprecated name).
    success, converged : bool
        Whether the fit found a valid circle / its solver met its tolerance.
    nfev : int
        Residual evaluations (0 for a closed form).
    message : str
        One line.
    """

    centre: np.ndarray
    radius: float
    method: str
    centre_fitted: bool
    model: str = field(default="circle", init=False)

    @property
    def axes(self):
        """``(radius, radius)``, for code that handles circles and ellipses alike."""
        return np.array([self.radius, self.radius])

    @property
    def rotation(self):
        return 0.0

    @property
    def n_params(self):
        return 1 + 2 * self.centre_fitted

    def to_dict(self):
        """The numbers as plain Python types (for JSON)."""
        return {"model": "circle", "radius": float(self.radius), **self._common_dict()}

    def __repr__(self):
        return f"CircleFit({self.message})"


@dataclass(frozen=True, repr=False)
class EllipseFit(_PlanarModel):
    """An ellipse fitted to a planar trajectory.

    Attributes
    ----------
    centre : ndarray, shape (2,)
        Centre, mm (given or fitted, see ``centre_fitted``).
    axes : ndarray, shape (2,)
        Semi-axes ``(a, b)``, mm: ``a`` on the ellipse's x axis, ``b`` on its y.
    rotation : float
        Angle of the ellipse's x axis from the data's x axis, rad, in
        (-pi/2, pi/2]; 0 for an axis-aligned fit.
    method : str
        ``"paper"``, ``"metric"`` or ``"geometric"``.
    solver : str or None
        For ``method="paper"``, the solver of the underdetermined equation.
    centre_fitted, rotated : bool
        Whether the centre / the rotation were fitted.
    errors, mse, distances, rms, success, converged, nfev, message
        The scores and the status, as in :class:`CircleFit` (of the ellipse;
        ``nfev`` counts the equation's evaluations for ``method="paper"``).
    """

    centre: np.ndarray
    axes: np.ndarray
    rotation: float
    method: str
    solver: str | None
    centre_fitted: bool
    rotated: bool
    model: str = field(default="ellipse", init=False)

    @property
    def n_params(self):
        return 2 + self.rotated + 2 * self.centre_fitted

    @property
    def axis_ratio(self):
        """``a / b``."""
        return float(self.axes[0] / self.axes[1])

    def to_dict(self):
        """The numbers as plain Python types (for JSON)."""
        return {
            "model": "ellipse",
            "axes": [float(a) for a in self.axes],
            "rotation_rad": float(self.rotation),
            "rotated": bool(self.rotated),
            "solver": self.solver,
            **self._common_dict(),
        }

    def __repr__(self):
        return f"EllipseFit({self.message})"
