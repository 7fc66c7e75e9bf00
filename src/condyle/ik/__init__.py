"""Inverse kinematics: fingertip targets to joint angles, by the paper's three methods.

:func:`solve` is the entry point, for a :class:`~condyle.Finger` or a
:class:`~condyle.Hand` (its five tips, or any named landmarks: :mod:`condyle.ik.hand`);
:func:`solve_path` the same for a trajectory kept on one branch. A finger's methods
(:mod:`condyle.ik.methods` chooses) each live in their own module:

* ``"newton"`` (:mod:`condyle.ik.newton`): theta1 from the target alone (eq.
  (10)), then the coupled flexion angles by damped Newton with the analytic
  Jacobian (eqs. (12)-(14)); exact where the target is reachable, honest
  where it is not.
* ``"pcl"`` (:mod:`condyle.ik.pcl`): the nearest sample of a workspace point
  cloud (Algorithm 3), found with a KD-tree; ``refine=True`` polishes it with
  the Newton step.
* ``"optimize"`` (:mod:`condyle.ik.optimize`): eq. (15) over a whole
  trajectory at once, with a soft coupling and smooth joint paths.

A finger's all return an :class:`IKResult` (a hand's a :class:`HandIKResult`). A target
can have several exact in-limit solutions (near the MCP of an elliptic Ad/Ab joint):
``theta0=`` (a known pose) makes ``newton`` (and ``pcl`` with ``refine=True``) return the one
nearest it, and :func:`solve_path` (:mod:`condyle.ik.path`; a hand's
:func:`~condyle.ik.hand.solve_hand_path`) solves a trajectory whose consecutive solutions
stay on one branch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, cast

from ..errors import CondyleError
from ..finger import Finger
from . import path, pcl
from ._result import IKResult
from .hand import HandIKResult, solve_hand, solve_hand_path
from .methods import METHODS, solve_finger
from .newton import DEFAULT_TOL, EXTENDED_LIMITS, solve_newton, theta1_from_target
from .pcl import PointCloud, solve_pcl

if TYPE_CHECKING:
    from .._typing import ArrayLike
    from ..hand.model import Hand

__all__ = [
    "DEFAULT_TOL",
    "EXTENDED_LIMITS",
    "METHODS",
    "HandIKResult",
    "IKResult",
    "PointCloud",
    "experiment",
    "model_kind",
    "optimize",
    "path",
    "pcl",
    "solve",
    "solve_newton",
    "solve_path",
    "solve_pcl",
    "theta1_from_target",
]


def model_kind(model: object) -> str:
    """``"finger"`` or ``"hand"``: which of the two models ``model`` is.

    Raises
    ------
    CondyleError
        When it is neither.

    Examples
    --------
    >>> import condyle
    >>> model_kind(condyle.Finger.paper())
    'finger'
    >>> model_kind(3)
    Traceback (most recent call last):
    ...
    condyle.errors.CondyleError: Expected `model` to be a Finger or a Hand, got int.
    """
    if isinstance(model, Finger):
        return "finger"
    # lazy: hand: 24 more modules, loaded only for a model that is not a finger
    from ..hand.model import Hand

    if isinstance(model, Hand):
        return "hand"
    raise CondyleError(f"Expected `model` to be a Finger or a Hand, got {type(model).__name__}.")


def _hand_options(method: str, theta0: Any, options: dict[str, Any]) -> dict[str, Any]:
    """A hand's options of :func:`solve` / :func:`solve_path`: ``theta0`` as its ``q0``."""
    if method != "newton":
        raise CondyleError(f"Expected `method` to be 'newton' for a Hand (its fingers' "
                           f"Newton IK), got {method!r}.")
    if theta0 is not None:
        if options.get("q0") is not None:
            raise CondyleError("Expected one of `theta0` and `q0` (a hand's start), got both.")
        options["q0"] = theta0
    return options


def solve(model: Finger | Hand, targets: ArrayLike, method: str = "newton",
          **options: Any) -> IKResult | HandIKResult:
    """Joint angles that put the fingertip (a hand: its five tips) on the targets.

    Parameters
    ----------
    model : Finger or Hand
        A finger: its coupling ``alpha`` and ``limits`` are used unless the
        options ``alpha=`` / ``limits=`` override them. A hand: each finger by
        its Newton IK, the thumb by a damped least squares
        (:func:`~condyle.ik.hand.solve_hand`).
    targets : array_like, shape (..., 3); a hand's (..., 5, 3)
        Fingertip targets in frame 0, mm (finite); a hand's five tips (thumb,
        index, middle, ring, little) in the hand frame, or with ``landmarks=``
        any named landmarks ``(..., k, 3)``.
    method : {"newton", "pcl", "optimize"}
        The solver (see the module's notes); a hand's is ``"newton"``.
    **options
        Passed to the method: :func:`~condyle.ik.newton.solve_newton`
        (``theta0``, ``alpha``, ``limits``, ``tol``, ``respect_limits``,
        ``backend``), :func:`~condyle.ik.pcl.solve_pcl` (``n_samples``,
        ``cloud``, ``refine``, ``seed``, ``theta0`` with ``refine=True``, ...) or
        :func:`~condyle.ik.optimize.solve_optimize` (``r``, ``smooth``, ...); a
        hand's to :func:`~condyle.ik.hand.solve_hand` (``landmarks``, ``mask``,
        ``tol``, and its known states ``(21,)`` as ``theta0`` or ``q0``).

    Returns
    -------
    IKResult or HandIKResult
        A finger's: ``theta (..., 4)`` rad, ``tip (..., 3)`` mm, ``residual (...)`` mm,
        ``converged``, ``within_limits``, ``reachable``, ``iterations``, ``status`` (how
        each target's solve ended, :class:`~condyle.kernels.status.Status` codes) and a
        one-line ``message``. A hand's: ``q (..., 21)`` rad, ``tips (..., 5, 3)`` mm,
        ``residual (..., 5)`` mm and the flags and codes per digit.

    Raises
    ------
    CondyleError
        On a model that is neither a Finger nor a Hand, an unknown method (a
        hand's not ``"newton"``), or the method's own bad input.

    Examples
    --------
    >>> import numpy as np, condyle
    >>> finger = condyle.Finger.paper()
    >>> res = condyle.ik.solve(finger, finger.fk(np.radians([10, 20, 35, 5])))
    >>> np.round(np.degrees(res.theta), 9)
    array([10., 20., 35.,  5.])
    >>> res.message  # doctest: +ELLIPSIS
    'newton: 1 of 1 targets converged (residual max ... mm, mean ... mm; 0 reachable only ...'

    A hand, the same entry:

    >>> hand = condyle.Hand.from_anthropometry(190.0, 85.0)
    >>> q = np.radians([10, 10, 0, 20, 20] + [0, 30, 40, 40 / 1.5] * 4)
    >>> res = condyle.ik.solve(hand, hand.fk(q))
    >>> bool(res.success), res.q.shape
    (True, (21,))
    """
    # model_kind has checked the type: the casts only tell the type checker which it is
    if model_kind(model) == "hand":
        theta0 = options.pop("theta0", None)
        return solve_hand(cast("Hand", model), targets,
                          **_hand_options(method, theta0, options))
    return solve_finger(cast("Finger", model), targets, method, **options)


def solve_path(model: Finger | Hand, targets: ArrayLike, theta0: ArrayLike | None = None,
               **options: Any) -> IKResult | HandIKResult:
    """The IK of a trajectory whose consecutive solutions stay on one branch.

    Parameters
    ----------
    model : Finger or Hand
        A finger: :func:`condyle.ik.path.solve_path`; a hand:
        :func:`condyle.ik.hand.solve_hand_path`.
    targets : array_like, shape (n, 3); a hand's (n, 5, 3)
        The path's fingertip targets in order, mm; a hand's five tips per frame
        (or with ``landmarks=`` its named landmarks ``(n, k, 3)``).
    theta0 : array_like, shape (4,); a hand's (21,), optional
        A known pose near the first point, rad (a hand's ``q0``).
    **options
        The path solver's: a finger's ``max_jump``, ``max_passes``, ``alpha``,
        ``limits``, ``tol``, ``respect_limits``, ``backend``; a hand's
        ``landmarks``, ``mask``, ``tol``, ``max_jump``.

    Returns
    -------
    IKResult or HandIKResult

    Raises
    ------
    CondyleError
        On a model that is neither a Finger nor a Hand, or the solver's own bad
        input.

    Examples
    --------
    >>> import numpy as np, condyle
    >>> finger = condyle.Finger.paper()
    >>> theta = finger.couple([0.0, 0.1], [0.2, 0.4], [0.3, 0.6])
    >>> res = condyle.ik.solve_path(finger, finger.fk(theta))
    >>> bool(np.abs(res.theta - theta).max() < 1e-9)
    True
    """
    if model_kind(model) == "hand":
        return solve_hand_path(cast("Hand", model), targets,
                               **_hand_options("newton", theta0, options))
    return path.solve_path(cast("Finger", model), targets, theta0, **options)


# The experiment and `optimize` on first use (they load scipy.optimize and the fits).
_LAZY = ("experiment", "optimize")


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
