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

Every fit returns a frozen result (:class:`CircleFit`, :class:`EllipseFit`, in
:mod:`condyle.fit.curves`) with the parameters, the per-point errors of the
paper's measure, their MSE, the signed geometric distances,
``success``/``converged`` and a one-line ``message``; ``success`` is never
True with a non-finite figure.

The well-posed fits run on the points shifted and scaled to a unit box, so
that coordinates of any magnitude (1e-300 or 1e200 mm) neither overflow nor
reach LAPACK as infinities; their iterations are bounded in evaluations
(``max_nfev``) and in time (:data:`FIT_TIME_LIMIT`). The ellipse starts from a
direct algebraic fit (Halir and Flusser's when the centre is free); where the
iteration diverges, the arc being too short to fix the model, that direct fit
is returned, flagged not converged.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import least_squares

from .._validation import CondyleError, as_finite_array
from ._paper_solve import paper_ellipse
from ._residuals import (
    _geometric_circle,
    _geometric_ellipse,
    _metric_circle,
    _metric_ellipse,
    _unpack,
)
from ._starts import ellipse_start, kasa, wrap_rotation
from .curves import SCORES, CircleFit, EllipseFit, frozen
from .measure import (
    as_xy,
    ellipse_distance,
    ellipse_points,
    paper_errors,
    paper_mse,
    unit_scale,
)

if TYPE_CHECKING:
    from .._typing import ArrayLike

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
#: Wall-clock bound of one iterative fit, seconds (a fit takes milliseconds).
FIT_TIME_LIMIT = 30.0
#: Points whose spread across their main direction is below this fraction of the
#: spread along it are collinear: no centre can be fitted.
COLLINEAR_RTOL = 1e-9


# --------------------------------------------------------------------------- fits


def _parse_centre(centre: object) -> np.ndarray | None:
    if centre is None or (isinstance(centre, str) and centre == "fit"):
        return None
    c = as_finite_array(centre, "centre", last=(2,))
    if c.ndim != 1:
        raise CondyleError(f"Expected `centre` to have shape (2,), got {c.shape}.")
    return c


def _normalise(xy, centre):
    """Points in a unit box about the centre (or their mean): ``(xy_n, shift, scale)``.

    The well-posed fits are invariant to a shift and a scale, so they run on
    numbers of order one, whatever the units: no square overflows or underflows
    and no LAPACK routine sees an infinity. ``xy = xy_n * scale + shift``.
    A power of two first brings the largest magnitude near one exactly.
    """
    top = float(np.max(np.abs(xy)))
    if centre is not None:
        top = max(top, float(np.max(np.abs(centre))))
    # 2**(e-1) <= top < 2**e; 2**(e-1) stays finite even for top near the largest float.
    unit = float(np.ldexp(1.0, int(np.frexp(top)[1]) - 1)) if top > 0 else 1.0
    x1 = xy / unit
    shift1 = x1.mean(axis=0) if centre is None else centre / unit
    d = x1 - shift1
    spread = float(np.max(np.abs(d)))
    spread = spread if spread > 0 else 1.0
    return d / spread, shift1 * unit, unit * spread


def _check_spread(xy):
    """A fitted centre needs points that span the plane."""
    s = np.linalg.svd(xy - xy.mean(axis=0), compute_uv=False)
    if s[0] == 0 or s[-1] <= COLLINEAR_RTOL * s[0]:
        raise CondyleError("The points of `xy` are collinear or coincide; no centre can be "
                           "fitted (give the centre).")


def _check_method(method):
    if method not in METHODS:
        raise CondyleError(f"Unknown method {method!r}; expected one of {', '.join(METHODS)}.")


def _check_paper_centre(method, centre):
    """The paper's method takes the centre as given (its authors had it from the skin creases)."""
    if method == "paper" and centre is None:
        raise CondyleError("method='paper' needs the centre (the paper took it from the skin "
                           "creases); pass centre=(x, y) or use 'metric' or 'geometric'.")


class _StopError(Exception):
    def __init__(self, p, nfev, note):
        self.p, self.nfev, self.note = p, nfev, note


def _run_lsq(fun, jac, p0, lower, max_nfev, xy, n_axes):
    """scipy's least_squares, stopped when the semi-axes run away or time runs out."""
    extent = float(np.max(np.hypot(*(xy - xy.mean(axis=0)).T)))
    limit = DIVERGENCE_FACTOR * max(extent, 1e-300)
    count = [0]
    deadline = time.monotonic() + FIT_TIME_LIMIT

    def guarded(p):
        count[0] += 1
        if np.any(p[:n_axes] > limit):
            raise _StopError(p.copy(), count[0], (
                f"diverged: a semi-axis outgrew {DIVERGENCE_FACTOR:g} times the points' extent "
                f"(the arc is too short or too flat to fix this model; give the centre or fit "
                f"fewer parameters)"))
        if time.monotonic() > deadline:
            raise _StopError(p.copy(), count[0], f"stopped after {FIT_TIME_LIMIT:g} s")
        return fun(p)

    try:
        with np.errstate(all="ignore"):  # a non-finite trial is judged below, not warned of
            res = least_squares(guarded, p0, jac=jac, bounds=(lower, np.inf), method="trf",
                                x_scale="jac", ftol=LSQ_TOL, xtol=LSQ_TOL, gtol=LSQ_TOL,
                                max_nfev=max_nfev)
    except _StopError as stop:
        return stop.p, False, stop.nfev, stop.note
    except (ValueError, np.linalg.LinAlgError) as exc:  # a degenerate start or Jacobian
        return p0, False, count[0], f"not converged: {exc}"
    note = f"{res.nfev} evaluations" if res.status > 0 else f"not converged: {res.message}"
    return res.x, res.status > 0, res.nfev, note


def _centre_words(centre_fitted):
    return "centre fitted" if centre_fitted else "centre given"


def _circle_in_unit(xy, centre_given, method, max_nfev):
    """(r, centre, converged, nfev, note) of a circle on normalised points."""
    if centre_given:
        rho = np.hypot(*xy.T)
        if not np.any(rho > 0):
            raise CondyleError("Every point of `xy` is at the centre; no radius to fit.")
        if method == "paper":
            r = float(np.sqrt(np.mean(rho * rho)))
        elif method == "metric":
            r = float(np.sum(rho * rho) / np.sum(rho))
        else:
            r = float(np.mean(rho))
        return r, np.zeros(2), True, 0, "closed form"
    _check_spread(xy)
    with np.errstate(all="ignore"):
        c0, r0 = kasa(xy)
    if not (np.all(np.isfinite(c0)) and np.isfinite(r0)):
        c0, r0 = xy.mean(axis=0), float(np.sqrt(np.mean(np.sum((xy - xy.mean(axis=0)) ** 2, 1))))
    kind = _metric_circle if method == "metric" else _geometric_circle
    p, converged, nfev, note = _run_lsq(
        lambda q: kind(q, xy, None, False), lambda q: kind(q, xy, None, True),
        np.concatenate([[max(r0, 1e-12)], c0]), [0.0, -np.inf, -np.inf], max_nfev, xy, 1)
    return float(p[0]), p[1:3], converged, nfev, note


def fit_circle(xy: ArrayLike, centre: ArrayLike | str | None = None, method: str = "geometric", *,
               max_nfev: int = MAX_NFEV) -> CircleFit:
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
    xy = as_xy(xy, n_min=1 if centre is not None else 3)
    _check_paper_centre(method, centre)
    xn, shift, scale = _normalise(xy, centre)
    rn, cn, converged, nfev, note = _circle_in_unit(xn, centre is not None, method, max_nfev)
    with np.errstate(over="ignore", invalid="ignore"):
        r, c = rn * scale, (cn * scale + shift) if centre is None else centre
    valid = bool(rn > 0 and np.isfinite(r) and r > 0 and np.all(np.isfinite(c)))
    errors, dist, rms = _scores(xy, np.array([r, r]), c, 0.0, valid)
    mse = float(np.mean(errors**2))
    success = bool(converged and valid and np.isfinite(mse) and np.isfinite(rms))
    message = (f"circle ({method}, {_centre_words(centre is None)}): r = {r:.4g} mm, "
               f"centre ({c[0]:.4g}, {c[1]:.4g}) mm, MSE {mse:.4g}; {note}")
    return CircleFit(centre=frozen(c), radius=float(r), method=method,
                     centre_fitted=centre is None, errors=frozen(errors), mse=mse,
                     distances=frozen(dist), rms=rms, success=success,
                     converged=bool(converged), nfev=int(nfev), message=message)


def fit_ellipse(xy: ArrayLike, centre: ArrayLike | str | None = None, method: str = "geometric", *,
                rotated: bool = False, solver: str = "levenberg-marquardt",
                start: tuple[float, float] = PAPER_START,
                max_nfev: int = MAX_NFEV) -> EllipseFit:
    """Fit an ellipse to a joint's planar trajectory.

    Parameters
    ----------
    xy, centre
        The trajectory's points and the centre of rotation, as in :func:`fit_circle`.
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
    >>> fit.axes.round(9), fit.rms < 1e-9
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
    xy = as_xy(xy, n_min=n_params)
    _check_paper_centre(method, centre)
    if method == "paper":
        axes, c, rho, converged, nfev, note, label = _paper_fit(xy, centre, rotated, solver,
                                                               start)
    else:
        xn, shift, scale = _normalise(xy, centre)
        if centre is None:
            _check_spread(xn)
        axn, rho, cn, converged, nfev, note = _ellipse_in_unit(xn, centre is not None, method,
                                                              rotated, max_nfev)
        with np.errstate(over="ignore", invalid="ignore"):
            axes, c = axn * scale, (cn * scale + shift) if centre is None else centre
        label = method
    valid = bool(np.all(np.isfinite(axes)) and np.all(axes > 0) and np.all(np.isfinite(c)))
    errors, dist, rms = _scores(xy, axes, c, rho, valid)
    mse = float(np.mean(errors**2))
    rot = f", rotation {np.degrees(rho):.3g} deg" if rotated else ""
    message = (f"ellipse ({label}, {_centre_words(centre is None)}): a = {axes[0]:.4g} mm, "
               f"b = {axes[1]:.4g} mm{rot}, centre ({c[0]:.4g}, {c[1]:.4g}) mm, MSE {mse:.4g}; "
               f"{note}")
    return EllipseFit(centre=frozen(c), axes=frozen(axes), rotation=float(rho), method=method,
                      solver=solver if method == "paper" else None, centre_fitted=centre is None,
                      rotated=rotated,
                      errors=frozen(errors), mse=mse, distances=frozen(dist), rms=rms,
                      success=bool(converged and valid and np.isfinite(mse) and np.isfinite(rms)),
                      converged=bool(converged), nfev=int(nfev), message=message)


def _distance(xy, axes, c, rho):
    if axes[0] == axes[1]:  # a circle: no closest-point search
        u, a, cu, scale = unit_scale(xy, axes, c)
        with np.errstate(over="ignore"):
            return (np.hypot(*(u - cu).T) - a[0]) * scale
    return ellipse_distance(xy, axes, c, rho)


def _rms(d):
    """Root mean square without overflow of the squares."""
    top = float(np.max(np.abs(d), initial=0.0))
    return top * float(np.sqrt(np.mean((d / top) ** 2))) if 0 < top < np.inf else top


def _scores(xy, axes, c, rho, valid):
    """(errors, distances, rms distance) in mm; infinite for an invalid fit."""
    if valid:
        try:
            errors, dist = paper_errors(xy, axes, c, rho), _distance(xy, axes, c, rho)
        except CondyleError:  # figures beyond the float range: the fit fails
            pass
        else:
            if np.all(np.isfinite(dist)):
                return errors, dist, _rms(dist)
    return np.full(len(xy), np.inf), np.full(len(xy), np.inf), np.inf


def _paper_fit(xy, centre, rotated, solver, start):
    """The paper's procedure, in mm as the authors ran it (its damping is not scale-free)."""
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
    with np.errstate(over="ignore", under="ignore"):
        sums = np.array([np.sum(u * u), np.sum(v * v)])
    if not np.all(np.isfinite(sums) & (sums > 0)):
        raise CondyleError("The points of `xy` are too far from (or too near) the centre for "
                           "the paper's equation in mm; use 'geometric' or 'metric'.")
    with np.errstate(all="ignore"):  # far from mm the steps overflow: judged below
        p, converged, nfev = paper_ellipse(u, v, solver, start, max_iter=PAPER_MAX_ITER,
                                            damping=PAPER_LM_DAMPING, rtol=PAPER_RTOL,
                                            lsq_tol=LSQ_TOL)
    converged = bool(converged and np.all(np.isfinite(p)))
    note = (f"solved in {nfev} evaluations" if converged
            else f"equation not solved after {nfev} evaluations")
    label = f"paper, {solver} from ({start[0]:.4g}, {start[1]:.4g})"
    return np.abs(p), centre, 0.0, converged, nfev, note, label


def _ellipse_in_unit(xy, centre_given, method, rotated, max_nfev):
    """(axes, rotation, centre, converged, nfev, note) of a well-posed fit on normalised points.

    It starts from a direct fit (Halir and Flusser's with the centre free). When
    the iteration diverges (a short arc whose best ellipse is unbounded), the
    direct fit is returned instead, flagged not converged.
    """
    centre = np.zeros(2) if centre_given else None
    with np.errstate(all="ignore"):  # a degenerate conic is caught just below
        c0, axes0, rho0 = ellipse_start(xy, centre, rotated)
    if not (np.all(np.isfinite(c0)) and np.all(np.isfinite(axes0)) and np.all(axes0 > 0)
            and np.isfinite(rho0)):
        c0 = np.zeros(2) if centre_given else xy.mean(axis=0)
        axes0, rho0 = np.full(2, max(float(np.sqrt(np.mean(np.sum((xy - c0) ** 2, 1)))),
                                     1e-12)), 0.0
    p0 = np.concatenate([axes0, [rho0] if rotated else [], c0 if centre is None else []])
    n_params = len(p0)
    lower = np.r_[0.0, 0.0, [-np.inf] * (n_params - 2)]
    kind = _metric_ellipse if method == "metric" else _geometric_ellipse
    p, converged, nfev, note = _run_lsq(
        lambda q: kind(q, xy, centre, rotated, False),
        lambda q: kind(q, xy, centre, rotated, True), p0, lower, max_nfev, xy, 2)
    if note.startswith("diverged") and np.all(np.isfinite(p0)) and np.all(axes0 > 0):
        p, note = p0, f"{note}; the direct (algebraic) fit returned instead"
    a, b, rho, c = _unpack(p, centre, rotated)
    return np.array([a, b]), wrap_rotation(rho), np.asarray(c, dtype=float), converged, nfev, \
        note


