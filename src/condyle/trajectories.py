"""Fingertip trajectories of the paper's simulation experiments, as its authors defined them.

Each function returns the points ``(n, 3)`` mm in frame 0 (origin at the
MCP head's centre, +z along the metacarpal, +y toward the palm), with the
shape's parameters as keyword arguments. The heart, circle and line follow
the documentation's model page (``docs/model``, "The paper's experiments, as
its authors ran them"); the paper's text counts 628 heart points and 360
circle points, but the authors' definitions (heart: t from
-pi to pi in steps of 0.01; circle: 0 to 360 degrees in 1-degree steps, both
ends included) give 629 and 361, which is what these return.

:func:`square` is not defined by the paper (its square is a recorded Leap
Motion path); it is a square in the circle's plane, of the circle's size,
traced like the circle from angle 0 counter-clockwise in the x-y plane.
"""

from __future__ import annotations

import numpy as np

from ._validation import CondyleError, as_positive

__all__ = ["TRAJECTORIES", "circle", "heart", "line", "square", "trajectory"]


def _count(n, name="n"):
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2:
        raise CondyleError(f"Expected `{name}` to be an integer >= 2, got {n!r}.")
    return int(n)


def _number(value, name):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise CondyleError(f"Expected `{name}` to be a number, got {value!r}.") from None
    if not np.isfinite(value):
        raise CondyleError(f"Expected `{name}` to be finite, got {value!r}.")
    return value


def heart(*, step=0.01, scale=1.0, y=60.0, z=50.0):
    """The paper's heart, in a plane parallel to x-z.

    ``t`` runs from -pi to pi (exclusive) in steps of ``step``::

        x = scale * 16 sin^3 t
        y = y
        z = scale * (13 cos t - 5 cos 2t - 2 cos 3t - cos 4t) + z

    Parameters
    ----------
    step : float
        Step of the parameter t, rad (the authors': 0.01, giving 629 points).
    scale : float
        Size factor (the authors': 1, about 32 mm wide and 29 mm tall).
    y, z : float
        The plane's y and the heart's vertical offset, mm (the authors': 60, 50).

    Returns
    -------
    ndarray, shape (n, 3)
        The points, mm.

    Examples
    --------
    >>> pts = heart()
    >>> pts.shape
    (629, 3)
    >>> np.round(pts[0], 6)    # t = -pi: the heart's notch at the bottom
    array([-0.,  60.,  33.])
    """
    step = as_positive(step, "step")
    scale = as_positive(scale, "scale")
    y, z = _number(y, "y"), _number(z, "z")
    t = np.arange(-np.pi, np.pi, step)
    x = 16.0 * np.sin(t) ** 3
    h = 13.0 * np.cos(t) - 5.0 * np.cos(2 * t) - 2.0 * np.cos(3 * t) - np.cos(4 * t)
    return np.stack([scale * x, np.full_like(t, y), scale * h + z], axis=-1)


def circle(*, radius=15.0, center=(0.0, 60.0), z=40.0, step_deg=1.0):
    """The paper's circle, in a plane parallel to x-y.

    ``t`` runs from 0 to 360 degrees inclusive in steps of ``step_deg``::

        x = radius cos t + center[0],  y = radius sin t + center[1],  z = z

    Parameters
    ----------
    radius : float
        mm (the authors': 15).
    center : (float, float)
        Centre (x, y), mm (the authors': (0, 60)).
    z : float
        The plane's z, mm (the authors': 40).
    step_deg : float
        Angular step, degrees (the authors': 1, giving 361 points).

    Returns
    -------
    ndarray, shape (n, 3)
        The points, mm; the first and last coincide.

    Examples
    --------
    >>> pts = circle()
    >>> pts.shape, np.round(pts[90], 6)
    ((361, 3), array([ 0., 75., 40.]))
    """
    radius = as_positive(radius, "radius")
    step_deg = as_positive(step_deg, "step_deg")
    cx, cy = _center(center)
    z = _number(z, "z")
    n = int(np.floor(360.0 / step_deg + 1e-9)) + 1
    t = np.radians(np.arange(n) * step_deg)
    return np.stack([radius * np.cos(t) + cx, radius * np.sin(t) + cy, np.full_like(t, z)],
                    axis=-1)


def line(*, start=-20.0, stop=20.0, n=41, y=50.0, z=50.0):
    """The paper's straight line along x: ``y = 50, z = 50, x from -20 to 20``.

    Parameters
    ----------
    start, stop : float
        The ends' x, mm (both included).
    n : int
        Number of points (default 41: 1 mm apart).
    y, z : float
        mm (the authors': 50, 50).

    Returns
    -------
    ndarray, shape (n, 3)
        The points from ``start`` to ``stop``, mm.

    Examples
    --------
    >>> line(n=3)
    array([[-20.,  50.,  50.],
           [  0.,  50.,  50.],
           [ 20.,  50.,  50.]])
    """
    start, stop = _number(start, "start"), _number(stop, "stop")
    n = _count(n)
    y, z = _number(y, "y"), _number(z, "z")
    x = np.linspace(start, stop, n)
    return np.stack([x, np.full(n, y), np.full(n, z)], axis=-1)


def square(*, side=30.0, center=(0.0, 60.0), z=40.0, n_per_side=90):
    """A square in the circle's plane (not the paper's: see the module's notes).

    It starts at the middle of the +x side and runs counter-clockwise in the
    x-y plane (as :func:`circle` does), ``n_per_side`` points per side, and
    closes on its first point.

    Parameters
    ----------
    side : float
        Side length, mm (default 30, the circle's diameter).
    center : (float, float)
        Centre (x, y), mm.
    z : float
        The plane's z, mm.
    n_per_side : int
        Points per side (default 90: 4 * 90 + 1 = 361 points, as the circle).

    Returns
    -------
    ndarray, shape (4 * n_per_side + 1, 3)
        The points, mm.

    Examples
    --------
    >>> pts = square(side=2.0, center=(0.0, 0.0), z=0.0, n_per_side=2)
    >>> pts[:, :2]
    array([[ 1.,  0.],
           [ 1.,  1.],
           [ 0.,  1.],
           [-1.,  1.],
           [-1.,  0.],
           [-1., -1.],
           [ 0., -1.],
           [ 1., -1.],
           [ 1.,  0.]])
    """
    side = as_positive(side, "side")
    cx, cy = _center(center)
    z = _number(z, "z")
    m = _count(n_per_side, "n_per_side")
    # Arc length along the perimeter from the middle of the +x side.
    s = np.arange(4 * m + 1) * (4.0 * side / (4 * m))
    h = side / 2.0
    corners = np.array([[h, 0.0], [h, h], [-h, h], [-h, -h], [h, -h], [h, 0.0]])
    lengths = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(corners, axis=0), axis=1))]
    xy = np.stack([np.interp(s, lengths, corners[:, 0]), np.interp(s, lengths, corners[:, 1])],
                  axis=-1)
    return np.column_stack([xy[:, 0] + cx, xy[:, 1] + cy, np.full(len(s), z)])


def _center(center):
    try:
        c = np.asarray(center, dtype=float)
    except (TypeError, ValueError):
        raise CondyleError(f"Expected `center` to be two numbers (x, y), got {center!r}.") from None
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise CondyleError(f"Expected `center` to be two finite numbers (x, y), got {center!r}.")
    return float(c[0]), float(c[1])


#: The trajectories by name, as the command line's ``--trajectory`` takes them.
TRAJECTORIES = {"heart": heart, "circle": circle, "line": line, "square": square}


def trajectory(name, **params):
    """A trajectory by name (one of :data:`TRAJECTORIES`) with its keyword parameters.

    Examples
    --------
    >>> trajectory("circle", radius=10.0).shape
    (361, 3)
    """
    if name not in TRAJECTORIES:
        raise CondyleError(
            f"Expected a trajectory name in {tuple(TRAJECTORIES)}, got {name!r}."
        )
    return TRAJECTORIES[name](**params)
