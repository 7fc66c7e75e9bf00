"""The paper's error measure and the ellipse geometry behind the planar joint fits.

The paper's error measure (section III-C): a point's error is its distance from
the model point at its angle ``t``, ``(a cos t, b sin t)``, over that model
point's distance from the centre; the MSE is the mean of the squared errors.
The paper takes ``t = atan(y / x)`` folded into [0, pi); condyle takes the
polar angle ``atan2(y, x)``, which is the same angle for every point with
``y >= 0`` (all of the paper's data) and, unlike the fold, does not compare a
point below the centre with the model point on the opposite side
(:func:`paper_errors` offers the fold, ``fold=True``).

The measure takes the polar angle of the point as the *parametric* angle of
the model point, so it is not zero on the ellipse itself: a point
``(a cos s, b sin s)`` of the ellipse has polar angle ``atan(b tan s / a)``,
not ``s``. Minimising it (the fits' ``"metric"`` method, see
:mod:`condyle.fit.planar`) therefore does not recover an ellipse that the
points lie on exactly (a 40 x 30 mm ellipse comes back as about 37.4 x 32.3),
and it penalises eccentric ellipses; ``"geometric"`` recovers it.
``paper_errors(..., point="radial")`` scores against the ellipse's point on the
ray through the data point instead (the contact point of the joint model at
that joint angle), ``|sqrt((u/a)^2 + (v/b)^2) - 1|``, which is zero on the
curve; on a circle the two agree.

The geometry: points of an ellipse at parametric angles
(:func:`ellipse_points`) and the signed orthogonal distance of points from it
(:func:`ellipse_distance`), the residual of the ``"geometric"`` fits.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._validation import CondyleError, as_finite_array

if TYPE_CHECKING:
    from .._typing import ArrayLike

__all__ = [
    "ellipse_distance",
    "ellipse_points",
    "paper_errors",
    "paper_mse",
]

#: Fixed-point iterations, then Newton steps, of the closest-point search.
FOOT_ITERATIONS = 4
FOOT_NEWTON_STEPS = 3
#: Largest ratio of an ellipse's semi-axes accepted: flatter is a line segment, and the
#: closest-point search's evolute terms (of order the ratio) must stay far from overflow.
MAX_AXIS_RATIO = 1e12


def local_coordinates(xy, centre, rotation):
    """Coordinates (u, v) of ``xy`` in the ellipse's own frame."""
    d = xy - centre
    c, s = np.cos(rotation), np.sin(rotation)
    return c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]


def _check_model(axes: object, centre: object,
                 rotation: object) -> tuple[np.ndarray, np.ndarray, float]:
    axes = as_finite_array(axes, "axes", last=(2,))
    if axes.ndim != 1 or np.any(axes <= 0):
        raise CondyleError(f"Expected `axes` to be two positive semi-axes (a, b), got {axes}.")
    if axes.max() / MAX_AXIS_RATIO > axes.min():  # divided: the product could overflow
        raise CondyleError(f"Expected `axes` within a ratio of {MAX_AXIS_RATIO:g}, got {axes}.")
    centre = np.zeros(2) if centre is None else as_finite_array(centre, "centre", last=(2,))
    if centre.ndim != 1:
        raise CondyleError(f"Expected `centre` to have shape (2,), got {centre.shape}.")
    rotation = float(as_finite_array(rotation, "rotation"))
    return axes, centre, rotation


def unit_scale(xy: np.ndarray, axes: np.ndarray,
               centre: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """``(xy, axes, centre, s)``: the three divided by a power of two ``s`` bringing them within 2.

    The measures are exact under such a scaling (it only moves exponents), so
    points and ellipses of any magnitude give the numbers that units near one
    would, without overflow; ``s`` is 1 for sizes already below 1 (so that small
    numbers keep every digit, never pushed into the subnormal range).
    """
    top = max(float(np.max(np.abs(xy), initial=0.0)), float(np.max(axes)),
              float(np.max(np.abs(centre))))
    # 2**(e-1) <= top < 2**e, and 2**(e-1) is finite even for the largest floats.
    s = float(np.ldexp(1.0, int(np.frexp(top)[1]) - 1)) if top > 1 else 1.0
    axes = axes / s
    if np.any(axes == 0):
        raise CondyleError(f"Expected `axes` within the float range of the points: semi-axes "
                           f"{axes * s} beside coordinates up to {top:g}.")
    return xy / s, axes, centre / s, s


def as_xy(xy: object, name: str = "xy", n_min: int = 1) -> np.ndarray:
    """Planar points ``(n, 2)`` mm, finite, at least ``n_min`` of them (the fits' input check)."""
    xy = as_finite_array(xy, name, last=(2,))
    if xy.ndim != 2:
        raise CondyleError(f"Expected `{name}` to have shape (n, 2), got {xy.shape}.")
    if len(xy) < n_min:
        raise CondyleError(f"Expected `{name}` to hold at least {n_min} points, got {len(xy)}.")
    return xy


def paper_errors(xy: ArrayLike, axes: ArrayLike, centre: ArrayLike | None = None,
                 rotation: float = 0.0, *, fold: bool = False,
                 point: str = "parametric") -> np.ndarray:
    """Each point's error in the paper's measure (section III-C).

    The point's angle ``t`` about the centre picks the model point
    ``(a cos t, b sin t)``; the error is the distance between the point and the
    model point over the model point's distance from the centre.

    Parameters
    ----------
    xy : array_like, shape (..., 2)
        Points, mm.
    axes : array_like, shape (2,)
        Semi-axes ``(a, b)``, mm, on the ellipse's x and y (a circle: ``(r, r)``).
    centre : array_like, shape (2,), optional
        The centre of rotation, mm (default: the origin).
    rotation : float
        The ellipse's rotation, rad (0: ``a`` on x).
    fold : bool
        Take the paper's ``t = atan(y / x)`` folded into [0, pi) instead of the
        polar angle ``atan2(y, x)``; the two agree for points with ``y >= 0``.
    point : {"parametric", "radial"}
        The model point at angle ``t``: the paper's ``(a cos t, b sin t)``, or
        the ellipse's point on the ray at polar angle ``t`` (zero error on the
        curve; the same on a circle).

    Returns
    -------
    errors : ndarray, shape (...)
        Dimensionless errors.

    Examples
    --------
    >>> paper_errors([[3.0, 0.0], [0.0, 1.5]], axes=(2.0, 1.0))
    array([0.5, 0.5])
    >>> s = np.pi / 3                          # a point on the ellipse itself
    >>> on = [2 * np.cos(s), np.sin(s)]
    >>> round(float(paper_errors(on, (2.0, 1.0))), 4)
    0.3361
    >>> float(paper_errors(on, (2.0, 1.0), point="radial"))
    0.0
    """
    if point not in ("parametric", "radial"):
        raise CondyleError(f"Unknown model point {point!r}; expected 'parametric' or 'radial'.")
    xy = as_finite_array(xy, "xy", last=(2,))
    axes, centre, rotation = _check_model(axes, centre, rotation)
    xy, axes, centre, _ = unit_scale(xy, axes, centre)  # the errors are scale-free
    u, v = local_coordinates(xy, centre, rotation)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # checked below
        errors = _errors(u, v, axes, fold, point)
    if not np.all(np.isfinite(errors)):
        raise CondyleError("The errors of `xy` exceed the float range: points some 1e308 "
                           "times farther from the centre than the ellipse's size.")
    return errors


def _errors(u, v, axes, fold, point):
    t = np.arctan2(v, u)
    if fold:
        t = np.mod(t, np.pi)
    c, s = np.cos(t), np.sin(t)
    if point == "parametric":
        mu, mv = axes[0] * c, axes[1] * s
    else:
        # The ellipse's radius at polar angle t.
        r = axes[0] * axes[1] / np.hypot(axes[1] * c, axes[0] * s)
        mu, mv = r * c, r * s
    return np.hypot(u - mu, v - mv) / np.hypot(mu, mv)


def paper_mse(xy: ArrayLike, axes: ArrayLike, centre: ArrayLike | None = None,
              rotation: float = 0.0, *, fold: bool = False, point: str = "parametric") -> float:
    """The paper's MSE: the mean of the squared :func:`paper_errors`.

    Examples
    --------
    >>> paper_mse([[3.0, 0.0], [0.0, 1.0]], axes=(2.0, 1.0))
    0.125
    """
    return float(np.mean(paper_errors(xy, axes, centre, rotation, fold=fold, point=point) ** 2))


def ellipse_points(t: ArrayLike, axes: ArrayLike, centre: ArrayLike | None = None,
                   rotation: float = 0.0) -> np.ndarray:
    """Points of the ellipse at parametric angles ``t``.

    Parameters
    ----------
    t : array_like, shape (...)
        Parametric angles, rad: the point is ``(a cos t, b sin t)`` in the
        ellipse's frame.
    axes : array_like, shape (2,)
        Semi-axes ``(a, b)``, mm.
    centre : array_like, shape (2,), optional
        Centre, mm (default: the origin).
    rotation : float
        Rotation of the ellipse's x axis, rad.

    Returns
    -------
    xy : ndarray, shape (..., 2)
        mm.

    Examples
    --------
    >>> ellipse_points([0.0, np.pi / 2], axes=(2.0, 1.0), centre=(1.0, 1.0)).round(12)
    array([[3., 1.],
           [1., 2.]])
    """
    t = as_finite_array(t, "t")
    axes, centre, rotation = _check_model(axes, centre, rotation)
    mu, mv = axes[0] * np.cos(t), axes[1] * np.sin(t)
    c, s = np.cos(rotation), np.sin(rotation)
    return np.stack([c * mu - s * mv, s * mu + c * mv], axis=-1) + centre


def _foot(u, v, a, b):
    """Closest point of the ellipse ``(a cos tau, b sin tau)`` to each (u, v).

    Returns cos(tau), sin(tau) of the foot point. A few fixed-point steps that
    move along the ellipse's evolute (robust everywhere, including inside the
    ellipse near the centre), then guarded Newton steps on the stationarity
    condition for full precision. Works in the first quadrant by symmetry.
    """
    pu, pv = np.abs(u), np.abs(v)
    d2 = a * a - b * b
    tx = np.full(np.shape(pu), np.sqrt(0.5))
    ty = tx.copy()
    for _ in range(FOOT_ITERATIONS):
        ex = d2 * tx**3 / a
        ey = -d2 * ty**3 / b
        r = np.hypot(a * tx - ex, b * ty - ey)
        qx, qy = pu - ex, pv - ey
        q = np.maximum(np.hypot(qx, qy), 1e-300)
        tx = np.clip((qx * r / q + ex) / a, 0.0, 1.0)
        ty = np.clip((qy * r / q + ey) / b, 0.0, 1.0)
        h = np.hypot(tx, ty)
        # h = 0 only for the centre of a circle, where every point is the foot.
        ok = h > 0
        safe = np.where(ok, h, 1.0)
        tx, ty = np.where(ok, tx / safe, 1.0), np.where(ok, ty / safe, 0.0)
    tau = np.arctan2(ty, tx)
    for _ in range(FOOT_NEWTON_STEPS):
        s, c = np.sin(tau), np.cos(tau)
        # g = (P - X(tau)) . X'(tau): zero at the foot, where g' < 0 (a minimum).
        g = d2 * s * c - a * pu * s + b * pv * c
        dg = d2 * (c * c - s * s) - a * pu * c - b * pv * s
        ok = dg < 0
        step = np.where(ok, g / np.where(ok, dg, -1.0), 0.0)
        tau = np.clip(tau - step, 0.0, np.pi / 2)
    return np.copysign(np.cos(tau), u), np.copysign(np.sin(tau), v)


def ellipse_signed_distance(u, v, a, b):
    """Signed distance (outside positive) and the foot's cos, sin and unit normal."""
    ct, st = _foot(u, v, a, b)
    # The normal (cos/a, sin/b), scaled by a*b: no division, so no overflow for tiny axes.
    nx, ny = ct * b, st * a
    h = np.maximum(np.hypot(nx, ny), np.finfo(float).tiny)
    nx, ny = nx / h, ny / h
    return nx * (u - a * ct) + ny * (v - b * st), ct, st, nx, ny


def ellipse_distance(xy: ArrayLike, axes: ArrayLike, centre: ArrayLike | None = None,
                     rotation: float = 0.0) -> np.ndarray:
    """Signed orthogonal distance of points from an ellipse (outside positive).

    Parameters
    ----------
    xy : array_like, shape (..., 2)
        Points, mm.
    axes, centre, rotation
        The ellipse, as in :func:`ellipse_points`.

    Returns
    -------
    distance : ndarray, shape (...)
        mm; negative inside the ellipse.

    Examples
    --------
    >>> ellipse_distance([[3.0, 0.0], [0.0, 0.0], [0.0, 1.0]], axes=(2.0, 1.0)).round(12)
    array([ 1., -1.,  0.])
    """
    xy = as_finite_array(xy, "xy", last=(2,))
    axes, centre, rotation = _check_model(axes, centre, rotation)
    xy, axes, centre, scale = unit_scale(xy, axes, centre)
    u, v = local_coordinates(xy, centre, rotation)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # checked below
        d = ellipse_signed_distance(u, v, axes[0], axes[1])[0] * scale
    if not np.all(np.isfinite(d)):
        raise CondyleError("The distances of `xy` from the ellipse exceed the float range.")
    return d
