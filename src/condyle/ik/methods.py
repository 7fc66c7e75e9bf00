"""A finger's inverse kinematics by method name: the dispatch of :func:`condyle.ik.solve`.

:func:`solve_finger` is :func:`condyle.ik.solve` for a :class:`~condyle.Finger`; the
method modules (:mod:`~condyle.ik.newton`, :mod:`~condyle.ik.pcl`,
:mod:`~condyle.ik.optimize`) are the policies it chooses between. A module that only
solves fingers (the IK experiment, the report's IK sections) imports it from here,
beneath the hand's IK. The names of the methods and their check are
:mod:`condyle.ik.arguments`' (:data:`METHODS`, re-exported here).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .arguments import METHODS, check_method
from .newton import solve_newton
from .pcl import solve_pcl

if TYPE_CHECKING:
    from .._typing import ArrayLike
    from ..finger import Finger
    from ._result import IKResult

__all__ = ["METHODS", "solve_finger"]


def solve_finger(finger: Finger, targets: ArrayLike, method: str = "newton",
                 **options: Any) -> IKResult:
    """:func:`condyle.ik.solve` of a finger: the method ``method`` with ``options``.

    Parameters
    ----------
    finger : Finger
    targets : array_like, shape (..., 3)
        Fingertip targets in frame 0, mm (finite).
    method : {"newton", "pcl", "optimize"}
    **options
        The method's (see :func:`condyle.ik.solve`).

    Returns
    -------
    IKResult

    Examples
    --------
    >>> import numpy as np, condyle
    >>> finger = condyle.Finger.paper()
    >>> res = solve_finger(finger, finger.fk(np.radians([10, 20, 35, 5])))
    >>> np.round(np.degrees(res.theta), 9)
    array([10., 20., 35.,  5.])
    """
    check_method(method)
    if method == "newton":
        return solve_newton(finger, targets, **options)
    if method == "pcl":
        return solve_pcl(finger, targets, **options)
    from .optimize import solve_optimize  # lazy: optimize loads scipy, only when used

    return solve_optimize(finger, targets, **options)
