"""Circle and ellipse fits of a joint's planar trajectory.

A joint that turns in one plane moves a distal point (a marker on the next
bone) on a curve about the joint's centre of rotation: a circle for an ordinary
revolute joint, an ellipse for the paper's elliptic joint. This module fits
either curve to the points ``xy`` (n, 2) in mm, with the centre given (the
paper took it from the skin creases) or fitted, and the ellipse axis-aligned
(semi-axis ``a`` on x, ``b`` on y, the paper's) or rotated.

The paper's error measure, which scores every fit, and the ellipse geometry
(orthogonal distances, points at parametric angles) are in
:mod:`condyle.fit.measure`, with the notes on the measure: its bias (it is not
zero on the ellipse itself, so ``"metric"`` below does not recover a known
ellipse), its ``point="radial"`` variant and the paper's fold of the angle.
The residuals and Jacobians of the well-posed fits are in
:mod:`condyle.fit._residuals`, their starting guesses in
:mod:`condyle.fit._starts`, and the solvers of the paper's equation in
:mod:`condyle.fit._paper_solve`; this module holds the results and the drivers.

Three methods:

``"paper"``
    The authors' procedure as it was. Circle: the one radius that solves
    ``sum(x^2 + y^2) / r^2 = n``, i.e. the root mean square radius. Ellipse:
    one equation ``sum(x^2) / a^2 + sum(y^2) / b^2 = n`` for two unknowns,
    solved from ``(a, b) = (10, 5)``. The equation is underdetermined (every
    point of a curve in the (a, b) plane solves it) and the answer depends on
    the solver (``solver=``, see :data:`PAPER_SOLVERS`). MATLAB's ``fsolve``,
    given a non-square system, falls back from trust-region-dogleg to
    Levenberg-Marquardt; ``"levenberg-marquardt"`` emulates that and,
    like the minimum-norm Gauss-Newton step, reproduces the published ellipse
    MSE 0.0196 on the paper's data; scipy's ``"trf"`` lands elsewhere on the
    curve (0.0194). Needs the centre; axis-aligned only.
``"metric"``
    Minimises the paper's measure itself (well posed: as many residuals as
    points), the lowest MSE the model can reach on that measure.
``"geometric"`` (the default)
    Minimises the orthogonal (shortest) distance of the points from the curve,
    in mm: the consistent estimator, which recovers a known curve.

Every fit returns a frozen result (:class:`CircleFit`, :class:`EllipseFit`)
with the parameters, the per-point errors of the paper's measure, their MSE,
the signed geometric distances, ``success``/``converged`` and a one-line
``message``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from .._validation import CondyleError, as_finite_array
from ._paper_solve import _paper_ellipse
from ._residuals import (
    _geometric_circle,
    _geometric_ellipse,
    _metric_circle,
    _metric_ellipse,
    _unpack,
)
from ._starts import _ellipse_start, _kasa, _wrap_rotation
from .measure import (
    _check_xy,
    ellipse_distance,
    ellipse_points,
    paper_errors,
    paper_mse,
)

__all__ = [
    "METHODS",
    "PAPER_SOLVERS",
    "PAPER_START",
    "SCORES",
    "CircleFit",
    "EllipseFit",
    "ellipse_distance",
    "ellipse_points",
    "fit_circle",
    "fit_ellipse",
    "paper_errors",
    "paper_mse",
]

#: The fitting methods.
METHODS = ("paper", "metric", "geometric")
#: Per-point scores of a fit: the paper's measure, its radial variant (zero on the
#: curve), and the signed orthogonal distance in mm.
SCORES = ("paper", "radial", "distance")
#: Solvers for the paper's underdetermined ellipse equation.
PAPER_SOLVERS = ("levenberg-marquardt", "gauss-newton", "trf", "dogbox")
#: The paper's start for its ellipse equation, (a, b) mm.
PAPER_START = (10.0, 5.0)
#: Iteration bound of the paper-method solvers (MATLAB's fsolve default MaxIterations).
PAPER_MAX_ITER = 400
#: Initial damping of the Levenberg-Marquardt emulation (MATLAB's InitDamping).
PAPER_LM_DAMPING = 1e-2
#: The paper's equation counts as solved when |F| <= PAPER_RTOL * n.
PAPER_RTOL = 1e-12
#: Bound on residual evaluations of the well-posed fits (a free rotated ellipse on
#: a short arc converges slowly, in about 170).
MAX_NFEV = 500
#: ftol, xtol and gtol of scipy's least_squares for the well-posed fits.
LSQ_TOL = 1e-10
#: A fit whose semi-axes outgrow this multiple of the points' extent is stopped as
#: diverging: an arc too short or too flat to determine a free centre.
DIVERGENCE_FACTOR = 20.0
#: Points whose spread across their main direction is below this fraction of the
#: spread along it are collinear: no centre can be fitted.
COLLINEAR_RTOL = 1e-9


# --------------------------------------------------------------------------- results


def _frozen(a):
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


class _PlanarModel:
    """Evaluation shared by the circle and ellipse results."""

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
            "rms_distance": float(self.rms_distance),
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
    rms_distance : float
        Their root mean square, mm.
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
    errors: np.ndarray
    mse: float
    distances: np.ndarray
    rms_distance: float
    success: bool
    converged: bool
    nfev: int
    message: str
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
    errors : ndarray, shape (n,)
        The paper's per-point errors.
    mse : float
        The paper's MSE.
    distances : ndarray, shape (n,)
        Signed orthogonal distances from the ellipse, mm (outside positive).
    rms_distance : float
        mm.
    success, converged : bool
        Whether the fit found a valid ellipse / its solver met its tolerance.
    nfev : int
        Residual (or equation) evaluations.
    message : str
        One line.
    """

    centre: np.ndarray
    axes: np.ndarray
    rotation: float
    method: str
    solver: str | None
    centre_fitted: bool
    rotated: bool
    errors: np.ndarray
    mse: float
    distances: np.ndarray
    rms_distance: float
    success: bool
    converged: bool
    nfev: int
    message: str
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


# --------------------------------------------------------------------------- fits


def _parse_centre(centre):
    if centre is None or (isinstance(centre, str) and centre == "fit"):
        return None
    c = as_finite_array(centre, "centre", last=(2,))
    if c.ndim != 1:
        raise CondyleError(f"Expected `centre` to have shape (2,), got {c.shape}.")
    return c


def _check_spread(xy):
    """A fitted centre needs points that span the plane."""
    s = np.linalg.svd(xy - xy.mean(axis=0), compute_uv=False)
    if s[0] == 0 or s[-1] <= COLLINEAR_RTOL * s[0]:
        raise CondyleError("The points of `xy` are collinear or coincide; no centre can be "
                           "fitted (give the centre).")


def _check_method(method):
    if method not in METHODS:
        raise CondyleError(f"Unknown method {method!r}; expected one of {', '.join(METHODS)}.")


class _DivergedError(Exception):
    def __init__(self, p, nfev):
        self.p, self.nfev = p, nfev


def _run_lsq(fun, jac, p0, lower, max_nfev, xy, n_axes):
    """scipy's least_squares, stopped early when the semi-axes run away."""
    extent = float(np.max(np.hypot(*(xy - xy.mean(axis=0)).T)))
    limit = DIVERGENCE_FACTOR * max(extent, 1e-300)
    count = [0]

    def guarded(p):
        count[0] += 1
        if np.any(p[:n_axes] > limit):
            raise _DivergedError(p.copy(), count[0])
        return fun(p)

    try:
        res = least_squares(guarded, p0, jac=jac, bounds=(lower, np.inf), method="trf",
                            x_scale="jac", ftol=LSQ_TOL, xtol=LSQ_TOL, gtol=LSQ_TOL,
                            max_nfev=max_nfev)
    except _DivergedError as stop:
        return stop.p, False, stop.nfev, (
            f"diverged: a semi-axis outgrew {DIVERGENCE_FACTOR:g} times the points' extent "
            f"(the arc is too short or too flat to fix this model; give the centre or fit "
            f"fewer parameters)")
    note = f"{res.nfev} evaluations" if res.status > 0 else f"not converged: {res.message}"
    return res.x, res.status > 0, res.nfev, note


def _centre_words(centre_fitted):
    return "centre fitted" if centre_fitted else "centre given"


def fit_circle(xy, centre=None, method="geometric", *, max_nfev=MAX_NFEV):
    """Fit a circle to a joint's planar trajectory.

    Parameters
    ----------
    xy : array_like, shape (n, 2)
        Points of the trajectory, mm.
    centre : array_like, shape (2,), optional
        The centre of rotation, mm; None (or ``"fit"``) fits it.
    method : {"geometric", "metric", "paper"}
        ``"metric"`` minimises the paper's measure (closed form with the centre
        given: ``r = sum(rho^2) / sum(rho)``); ``"geometric"`` the radial
        distance (``r = mean(rho)`` with the centre given); ``"paper"`` solves
        ``sum(rho^2) / r^2 = n``, the analogue of the paper's ellipse equation,
        giving the root mean square radius (the published circle MSE 0.0244);
        it needs the centre.
    max_nfev : int
        Bound on residual evaluations when the centre is fitted.

    Returns
    -------
    CircleFit

    Raises
    ------
    CondyleError
        On bad points, an unknown method, too few points, or ``"paper"``
        without a centre.

    Examples
    --------
    >>> t = np.linspace(0.0, np.pi, 50)
    >>> xy = np.column_stack([3 + 2 * np.cos(t), -1 + 2 * np.sin(t)])
    >>> fit = fit_circle(xy)
    >>> round(fit.radius, 9), fit.centre.round(9), fit.mse < 1e-20
    (2.0, array([ 3., -1.]), True)
    """
    _check_method(method)
    centre = _parse_centre(centre)
    xy = _check_xy(xy, n_min=1 if centre is not None else 3)
    if method == "paper" and centre is None:
        raise CondyleError("method='paper' needs the centre (the paper took it from the skin "
                           "creases); pass centre=(x, y) or use 'metric' or 'geometric'.")
    nfev, converged, note = 0, True, "closed form"
    if centre is not None:
        rho = np.hypot(*(xy - centre).T)
        if not np.any(rho > 0):
            raise CondyleError("Every point of `xy` is at the centre; no radius to fit.")
        if method == "paper":
            r = float(np.sqrt(np.mean(rho * rho)))
        elif method == "metric":
            r = float(np.sum(rho * rho) / np.sum(rho))
        else:
            r = float(np.mean(rho))
        c = centre
    else:
        _check_spread(xy)
        c0, r0 = _kasa(xy)
        kind = _metric_circle if method == "metric" else _geometric_circle
        p, converged, nfev, note = _run_lsq(
            lambda q: kind(q, xy, None, False), lambda q: kind(q, xy, None, True),
            np.concatenate([[r0], c0]), [0.0, -np.inf, -np.inf], max_nfev, xy, 1)
        r, c = float(p[0]), p[1:3]
    errors = paper_errors(xy, (r, r), c) if r > 0 else np.full(len(xy), np.inf)
    dist = np.hypot(*(xy - c).T) - r
    mse = float(np.mean(errors**2))
    success = bool(converged and r > 0 and np.isfinite(mse))
    message = (f"circle ({method}, {_centre_words(centre is None)}): r = {r:.4g} mm, "
               f"centre ({c[0]:.4g}, {c[1]:.4g}) mm, MSE {mse:.4g}; {note}")
    return CircleFit(centre=_frozen(c), radius=r, method=method, centre_fitted=centre is None,
                     errors=_frozen(errors), mse=mse, distances=_frozen(dist),
                     rms_distance=float(np.sqrt(np.mean(dist**2))), success=success,
                     converged=bool(converged), nfev=int(nfev), message=message)


def fit_ellipse(xy, centre=None, method="geometric", *, rotated=False,
                solver="levenberg-marquardt",
                start=PAPER_START, max_nfev=MAX_NFEV):
    """Fit an ellipse to a joint's planar trajectory.

    Parameters
    ----------
    xy : array_like, shape (n, 2)
        Points of the trajectory, mm.
    centre : array_like, shape (2,), optional
        The centre of rotation, mm; None (or ``"fit"``) fits it.
    method : {"geometric", "metric", "paper"}
        ``"geometric"`` minimises the orthogonal distances (recovers a known
        ellipse), ``"metric"`` the paper's measure (biased: see
        :mod:`condyle.fit.measure`), ``"paper"`` solves the paper's one equation
        ``sum(x^2) / a^2 + sum(y^2) / b^2 = n`` (underdetermined; needs the
        centre, axis-aligned).
    rotated : bool
        Fit the ellipse's rotation too (default: axis-aligned, ``a`` on x and
        ``b`` on y as in the paper).
    solver : {"levenberg-marquardt", "gauss-newton", "trf", "dogbox"}
        For ``method="paper"`` only: ``"levenberg-marquardt"`` emulates
        MATLAB's fsolve on a non-square system; ``"gauss-newton"`` takes
        minimum-norm Gauss-Newton steps; ``"trf"`` and ``"dogbox"`` are
        scipy's ``least_squares``.
    start : (float, float)
        For ``method="paper"``: the start (a, b), mm (the paper's (10, 5)).
    max_nfev : int
        Bound on residual evaluations of the well-posed fits.

    Returns
    -------
    EllipseFit

    Raises
    ------
    CondyleError
        On bad points, an unknown method or solver, too few points, or
        ``"paper"`` without a centre or with ``rotated=True``.

    Examples
    --------
    >>> t = np.linspace(0.0, np.pi, 60)
    >>> xy = np.column_stack([40 * np.cos(t), 30 * np.sin(t)])
    >>> fit = fit_ellipse(xy, centre=(0, 0))
    >>> fit.axes.round(9), fit.rms_distance < 1e-9
    (array([40., 30.]), True)
    >>> fit_ellipse(xy, centre=(0, 0), method="metric").axes.round(2)  # the measure's bias
    array([37.41, 32.32])
    >>> fit_ellipse(xy, centre=(0, 0), method="paper").message  # doctest: +ELLIPSIS
    'ellipse (paper, levenberg-marquardt from (10, 5), centre given): a = ...'
    """
    _check_method(method)
    centre = _parse_centre(centre)
    rotated = bool(rotated)
    n_params = 2 + rotated + 2 * (centre is None)
    xy = _check_xy(xy, n_min=n_params)
    if method == "paper":
        if centre is None:
            raise CondyleError("method='paper' needs the centre (the paper took it from the skin "
                               "creases); pass centre=(x, y) or use 'metric' or 'geometric'.")
        if rotated:
            raise CondyleError("method='paper' fits an axis-aligned ellipse; drop rotated=True.")
        if solver not in PAPER_SOLVERS:
            raise CondyleError(f"Unknown solver {solver!r}; expected one of "
                               f"{', '.join(PAPER_SOLVERS)}.")
        start = as_finite_array(start, "start", last=(2,))
        if start.ndim != 1 or np.any(start <= 0):
            raise CondyleError(f"Expected `start` to be two positive semi-axes, got {start}.")
        u, v = (xy - centre).T
        if not (np.any(u != 0) and np.any(v != 0)):
            raise CondyleError("The paper's equation needs points off both axes through the "
                               "centre.")
        p, converged, nfev = _paper_ellipse(u, v, solver, start, max_iter=PAPER_MAX_ITER,
                                            damping=PAPER_LM_DAMPING, rtol=PAPER_RTOL,
                                            lsq_tol=LSQ_TOL)
        axes, c, rho = np.abs(p), centre, 0.0
        note = (f"solved in {nfev} evaluations" if converged
                else f"equation not solved after {nfev} evaluations")
        label = f"paper, {solver} from ({start[0]:.4g}, {start[1]:.4g})"
    else:
        if centre is None:
            _check_spread(xy)
        c0, axes0, rho0 = _ellipse_start(xy, centre, rotated)
        p0 = np.concatenate([axes0, [rho0] if rotated else [], c0 if centre is None else []])
        lower = np.r_[0.0, 0.0, [-np.inf] * (n_params - 2)]
        kind = _metric_ellipse if method == "metric" else _geometric_ellipse
        p, converged, nfev, note = _run_lsq(
            lambda q: kind(q, xy, centre, rotated, False),
            lambda q: kind(q, xy, centre, rotated, True), p0, lower, max_nfev, xy, 2)
        a, b, rho, c = _unpack(p, centre, rotated)
        axes, rho = np.array([a, b]), _wrap_rotation(rho)
        label = method
        solver = None
    valid = bool(np.all(np.isfinite(axes)) and np.all(axes > 0))
    if valid:
        errors = paper_errors(xy, axes, c, rho)
        dist = ellipse_distance(xy, axes, c, rho)
    else:
        errors = dist = np.full(len(xy), np.inf)
    mse = float(np.mean(errors**2))
    rot = f", rotation {np.degrees(rho):.3g} deg" if rotated else ""
    message = (f"ellipse ({label}, {_centre_words(centre is None)}): a = {axes[0]:.4g} mm, "
               f"b = {axes[1]:.4g} mm{rot}, centre ({c[0]:.4g}, {c[1]:.4g}) mm, MSE {mse:.4g}; "
               f"{note}")
    return EllipseFit(centre=_frozen(c), axes=_frozen(axes), rotation=float(rho), method=method,
                      solver=solver, centre_fitted=centre is None, rotated=rotated,
                      errors=_frozen(errors), mse=mse, distances=_frozen(dist),
                      rms_distance=float(np.sqrt(np.mean(dist**2))),
                      success=bool(converged and valid and np.isfinite(mse)),
                      converged=bool(converged), nfev=int(nfev), message=message)
