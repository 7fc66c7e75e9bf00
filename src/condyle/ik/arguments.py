"""What every IK method takes, checked: the finger (with the coupling and limits a call
overrides), the targets and a known pose.

The engine (:mod:`condyle.ik.engine`), like the kernels, works on a finger's
:class:`~condyle.geometry.Geometry` and arrays; the methods (``newton``, ``pcl``,
``path``, ``optimize``) take a :class:`~condyle.Finger` and their targets, and check
them here, once, and the method a caller names (:func:`check_method`): the finger's
dispatch (:func:`condyle.ik.methods.solve_finger`) and the tracking, which calls the
methods itself, refuse the same names the same way.
"""

from __future__ import annotations

import numpy as np

from .._validation import MAX_COORDINATE, as_angles, as_finite_array, as_points, as_positive
from ..errors import CondyleError
from ..finger import Finger
from ..kernels import backend

__all__ = ["METHODS", "as_theta0", "check_method", "check_targets", "resolve_finger"]

#: The methods of :func:`condyle.ik.solve` (a finger's).
METHODS = ("newton", "pcl", "optimize")


def check_method(method):
    """``method``, one of :data:`METHODS`.

    Raises
    ------
    CondyleError
        ``method`` is not one of them.

    Examples
    --------
    >>> check_method("pcl")
    'pcl'
    """
    if method not in METHODS:
        raise CondyleError(f"Expected `method` to be one of {METHODS}, got {method!r}.")
    return method


def resolve_finger(finger, alpha, limits):
    """``finger``, checked, with ``alpha`` (the PIP-DIP ratio) and ``limits`` ((4, 2) rad)
    replaced where they are not None.

    Raises
    ------
    CondyleError
        ``finger`` is not a :class:`~condyle.Finger`, or an override is invalid.
    """
    if not isinstance(finger, Finger):
        raise CondyleError(f"Expected `finger` to be a Finger, got {type(finger).__name__}.")
    changes = {}
    if alpha is not None:
        changes["alpha"] = as_positive(alpha, "alpha")
    if limits is not None:
        changes["limits"] = as_finite_array(limits, "limits")
    return finger.replace(**changes) if changes else finger


def check_targets(targets: object, name: str = "targets", workers: int | None = 1) -> np.ndarray:
    """Targets ``(..., 3)`` mm: finite, and within ``MAX_COORDINATE`` of the MCP on each axis.

    A target a kilometre away is a mistake (wrong units, a corrupt value); the
    solvers' arithmetic (squares of coordinates) would overflow on it. A large
    batch ``(n, 3)`` of floats is checked by chunks on ``workers`` threads (numpy's
    reductions release the GIL).

    Examples
    --------
    >>> check_targets([[1e155, 0.0, 0.0]])
    Traceback (most recent call last):
    ...
    condyle.errors.CondyleError: Expected `targets` to lie within 1e+06 mm of the MCP ...
    """
    workers = backend.resolve_workers(workers)
    try:
        # One check of finiteness and range (two reductions, no temporaries)...
        if (isinstance(targets, np.ndarray) and targets.dtype == np.float64
                and targets.ndim == 2 and targets.shape[1] == 3
                and targets.shape[0] >= backend.PARALLEL_MIN_CHUNKS * backend.CHUNK):
            backend.run_chunks(
                lambda start, stop: as_points(targets[start:stop], name, bound=MAX_COORDINATE),
                targets.shape[0], workers, backend.CHUNK)
            return targets
        return as_points(targets, name, bound=MAX_COORDINATE)
    except CondyleError:
        pass
    # ...and where it fails, the message: the one of as_points, or this one.
    targets = as_points(targets, name)
    far = np.abs(targets) > MAX_COORDINATE
    if far.any():
        index = tuple(int(i) for i in np.argwhere(far)[0])
        raise CondyleError(
            f"Expected `{name}` to lie within {MAX_COORDINATE:g} mm of the MCP on each axis, got "
            f"{targets[index]:g} at index {index}."
        )
    return targets


def as_theta0(theta0, batch):
    """``theta0`` checked and broadcast to ``(*batch, 4)``, rad."""
    theta0 = as_angles(theta0, "theta0")
    try:
        return np.broadcast_to(theta0, (*batch, 4))
    except ValueError:
        raise CondyleError(
            f"Expected `theta0` to have a shape broadcastable to {tuple((*batch, 4))} "
            f"(the targets' batch shape, 4 angles), got {tuple(theta0.shape)}."
        ) from None
