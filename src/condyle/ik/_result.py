"""The result of an inverse-kinematics solve, the same for every method.

Every IK result (a finger's :class:`IKResult`, the hand's
:class:`~condyle.ik.hand.HandIKResult`) says per target how its solve ended, in the
kernels' :class:`~condyle.kernels.status.Status` codes (:func:`target_status`, the one
rule): ``COST`` the target reached (residual within ``tol``), ``MAX_ITER`` not reached
with the solve at its iteration bound (or no solve: a look-up), otherwise the code of a
solve that came to rest short of it (``FTOL`` where the method does not say which: the
cost no longer decreases, the nearest pose it can reach). ``converged`` is ``COST``
within the limits.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._words import plural
from ..kernels import backend, chain
from ..kernels.status import Status
from ..results import SolveResult

# Four True booleans (one byte each) read as one 32-bit word, whatever the byte order.
_ALL_FOUR = 0x01010101
#: The dtype of the per-target status codes.
STATUS_DTYPE = np.int8
#: The code of a solve that came to rest short of its target where the method does not
#: say which (a bounded solve's minimum of the residual: the cost no longer decreases).
SHORT = Status.FTOL
# The codes as plain ints, and the names, for the per-target arrays and the messages.
_COST, _MAX_ITER, _SHORT = int(Status.COST), int(Status.MAX_ITER), int(SHORT)
_NAMES = tuple(s.name for s in Status)

__all__ = ["SHORT", "STATUS_DTYPE", "IKResult", "status_counts", "target_status"]


def target_status(reached, stopped=None, ended=None, out=None):
    """Each target's :class:`~condyle.kernels.status.Status` code, the one rule of every
    IK result.

    Parameters
    ----------
    reached : array_like of bool, shape (...)
        The residual within the result's ``tol``.
    stopped : array_like of bool, shape (...), optional
        The solve ran to its iteration bound (None: not traced).
    ended : array_like of int, broadcastable to (...), optional
        The code of each target's solve where the method knows it (a look-up, no solve:
        ``MAX_ITER``); default ``MAX_ITER`` where ``stopped``, else :data:`SHORT`.
    out : ndarray of int8, shape (...), optional
        Written in place (a chunk of a result's array).

    Returns
    -------
    ndarray of int8, shape (...)
        ``COST`` where ``reached``; elsewhere ``ended`` (:data:`SHORT` where that is a
        ``COST`` of the solve's own tolerance, not the result's), or its default.

    Examples
    --------
    >>> target_status([True, False, False], stopped=[False, True, False]).tolist()
    [5, 0, 2]
    """
    # Boolean-index assignments: the cheapest numpy writes, for one target as for a chunk.
    reached = np.asarray(reached, dtype=bool)
    if out is None:
        out = np.empty(reached.shape, dtype=STATUS_DTYPE)
    if ended is None:
        out.fill(_SHORT)
        if stopped is not None:
            out[np.asarray(stopped, dtype=bool)] = _MAX_ITER
    else:
        out[...] = ended
        out[out == _COST] = _SHORT
    out[reached] = _COST
    return out


def status_counts(status):
    """``"COST 3, FTOL 1"``: how many targets ended with each code (those present, in the
    codes' order); ``""`` for none."""
    counts = np.bincount(np.asarray(status).ravel().astype(np.intp), minlength=len(_NAMES))
    return ", ".join(f"{name} {k}" for name, k in zip(_NAMES, counts.tolist(), strict=True)
                     if k)


def _fmt(x):
    return f"{x:.3g}"


class _Inputs(NamedTuple):
    # The per-target inputs of IKResult.build, flat: theta (n, 4), target (n, 3),
    # iterations (n,), reachable and stopped (n,) or None, the solves' codes (n,) or None.
    theta: np.ndarray
    target: np.ndarray
    iterations: np.ndarray
    reachable: np.ndarray | None
    stopped: np.ndarray | None
    ended: np.ndarray | None


class _Outputs(NamedTuple):
    # IKResult's per-target arrays, flat, filled chunk by chunk by _fill.
    tip: np.ndarray
    residual: np.ndarray
    converged: np.ndarray
    within: np.ndarray
    iterations: np.ndarray
    reachable: np.ndarray | None
    stopped: np.ndarray | None
    status: np.ndarray

    @classmethod
    def empty(cls, n, reachable, stopped):
        # Uninitialised: each chunk's pages are first touched by the thread filling it.
        flag = functools.partial(np.empty, n, dtype=bool)
        return cls(np.empty((n, 3)), np.empty(n), flag(), flag(), np.empty(n, dtype=np.int64),
                   flag() if reachable else None, flag() if stopped else None,
                   np.empty(n, dtype=STATUS_DTYPE))


def _flat(flags, batch):
    """Per-target flags ``batch`` as bool ``(n,)``, or None."""
    return None if flags is None else np.asarray(flags, dtype=bool).reshape(batch).reshape(-1)


def _fill(g, ins, outs, lo, hi, tol, a, b):
    """Rows ``[a, b)`` of ``outs`` from ``ins``: tips, residuals, limits and flags."""
    theta, tip = ins.theta[a:b], outs.tip[a:b]
    tip[:] = chain.fingertip(g, theta, "auto", 1)
    d = tip - ins.target[a:b]
    # einsum and the word view below, not norm and all(axis=-1): on 1e5 targets
    # measured 24 -> 11 and 23 -> 10 ns per target (a tenth of the whole Newton IK).
    residual = outs.residual[a:b]
    np.sqrt(np.einsum("ij,ij->i", d, d), out=residual)
    inside = (theta >= lo) & (theta <= hi)
    within = outs.within[a:b]
    np.equal(inside.view(np.uint32)[:, 0], _ALL_FOUR, out=within)
    converged = outs.converged[a:b]
    reached = residual <= tol
    np.logical_and(reached, within, out=converged)
    target_status(reached, None if ins.stopped is None else ins.stopped[a:b],
                  None if ins.ended is None else ins.ended[a:b], out=outs.status[a:b])
    outs.iterations[a:b] = ins.iterations[a:b]
    if outs.reachable is not None:
        np.logical_or(ins.reachable[a:b], converged, out=outs.reachable[a:b])
    if outs.stopped is not None:
        np.logical_and(ins.stopped[a:b], ~converged, out=outs.stopped[a:b])


@dataclass(frozen=True, eq=False)
class IKResult(SolveResult):
    """Joint angles for fingertip targets, with their errors and flags.

    Attributes
    ----------
    theta : ndarray, shape (..., 4)
        Joint angles theta1..theta4, rad.
    tip : ndarray, shape (..., 3)
        Fingertip of ``theta`` (forward kinematics), mm.
    target : ndarray, shape (..., 3)
        The targets, mm.
    residual : ndarray, shape (...)
        Distance between ``tip`` and ``target``, mm (``rms`` their root mean
        square over the targets).
    converged : ndarray of bool, shape (...)
        ``residual <= tol`` and ``theta`` within the joint limits: the target
        is solved.
    within_limits : ndarray of bool, shape (...)
        ``theta`` lies within the joint limits used by the solve.
    reachable : ndarray of bool, shape (...), or None
        Whether the target can be reached exactly at all with the coupling,
        the limits ignored (each angle in ``condyle.ik.newton.EXTENDED_LIMITS``).
        ``reachable & ~converged`` marks targets reachable only outside the
        limits (for instance with a hyperextended MCP, theta2 < 0). None when
        the method does not find out (``pcl`` without ``refine``,
        ``optimize``).
    iterations : ndarray of int, shape (...)
        Iterations spent on each target (0 for a plain look-up).
    method : str
        ``"newton"``, ``"pcl"`` or ``"optimize"``.
    tol : float
        The residual tolerance of ``converged``, mm.
    message : str
        A one-line summary; it counts the targets not converged whose solve
        stopped at its iteration bound.
    stopped : ndarray of bool, shape (...), or None
        The solve that gave the returned angles ran to its iteration bound
        without reaching the target (None where the method does not say).
    status : ndarray of int8, shape (...)
        How each target's solve ended, a :class:`~condyle.kernels.status.Status`
        code (:func:`target_status`): ``COST`` (5) the residual within ``tol``,
        ``MAX_ITER`` (0) not reached with the solve at its iteration bound (``stopped``;
        ``pcl`` without ``refine``: a look-up, no solve), else the code of a solve that
        came to rest short of the target (``optimize``: its trajectory's; the others
        ``FTOL`` (2), the nearest pose they reach, ``reachable`` saying whether the
        target is reachable outside the limits). ``converged`` is ``status == COST``
        within the limits, and ``success`` every target converged. Computed from the
        other fields when not given.
    """

    theta: np.ndarray
    tip: np.ndarray
    target: np.ndarray
    residual: np.ndarray
    converged: np.ndarray
    within_limits: np.ndarray
    reachable: np.ndarray | None
    iterations: np.ndarray
    method: str
    tol: float
    message: str = ""
    stopped: np.ndarray | None = None
    status: np.ndarray | None = None

    def __post_init__(self):
        if self.status is None:
            object.__setattr__(self, "status", target_status(
                np.asarray(self.residual) <= self.tol, self.stopped))
        if not self.message:
            object.__setattr__(self, "message", self._message())

    @classmethod
    def build(cls, finger, theta, target, *, limits, method, tol, iterations, reachable=None,
              stopped=None, ended=None, geometry=None, workers=None):
        """Assemble a result from angles: computes tips, residuals and flags.

        Parameters
        ----------
        finger : Finger
            The finger (coupling and limits as the solve used them).
        theta : ndarray, shape (..., 4)
            Joint angles, rad (a solver's: not checked again).
        target : ndarray, shape (..., 3)
            Targets, mm.
        limits : ndarray, shape (4, 2)
            Joint limits, rad.
        iterations, reachable, stopped : array_like, shape (...)
            Per target: iterations (int), reachable and stopped (bool, or None).
        ended : array_like of int, broadcastable to (...), optional
            The :class:`~condyle.kernels.status.Status` code of each target's solve,
            where the method knows it (:func:`target_status`).
        geometry : Geometry, optional
            The finger's kernel record, as the solve read it from the finger's tree
            (:func:`condyle.tree.finger.finger_records_of`); default ``finger.geometry``.
        workers : int, optional
            Threads sharing a large batch (chunks of ``backend.CHUNK`` targets);
            default every core this process may use.
        """
        theta = np.asarray(theta, dtype=float)
        target = np.asarray(target, dtype=float)
        batch = theta.shape[:-1]
        n = int(np.prod(batch, dtype=np.int64))
        outs = _Outputs.empty(n, reachable is not None, stopped is not None)
        ins = _Inputs(np.ascontiguousarray(theta.reshape(n, 4)),
                      np.broadcast_to(target, (*batch, 3)).reshape(n, 3),
                      np.broadcast_to(np.asarray(iterations, dtype=np.int64), batch).reshape(n),
                      _flat(reachable, batch), _flat(stopped, batch),
                      None if ended is None else np.broadcast_to(
                          np.asarray(ended, dtype=STATUS_DTYPE), batch).reshape(n))
        lo, hi = np.ascontiguousarray(limits[:, 0]), np.ascontiguousarray(limits[:, 1])
        g = finger.geometry if geometry is None else geometry
        # One pass per chunk, on the workers: the chunk's tips, residuals and flags while
        # its rows are in cache (each a pure function of its row: the same bits whatever
        # the chunks or the threads).
        backend.run_chunks(lambda a, b: _fill(g, ins, outs, lo, hi, tol, a, b), n,
                           backend.resolve_workers(workers))
        # One target (batch ()): the flags and the residual as numpy scalars, as the
        # elementwise operations on its 0-d arrays give them; the iterations a 0-d array.
        scalar = () if not batch else slice(None)
        flags = [None if x is None else x.reshape(batch)[scalar]
                 for x in (outs.residual, outs.converged, outs.within, outs.reachable,
                           outs.stopped)]
        residual, converged, within, reachable, stopped = flags
        return cls(theta, outs.tip.reshape(*batch, 3), target, residual, converged, within,
                   reachable, outs.iterations.reshape(batch), method, float(tol),
                   stopped=stopped, status=outs.status.reshape(batch))

    # ------------------------------------------------------------------ summaries
    # success, rms and to_dict() are SolveResult's.
    @property
    def n_converged(self):
        """How many targets converged."""
        return int(np.count_nonzero(self.converged))

    @property
    def outside_limits(self):
        """Targets ``(...)`` reachable only outside the limits (False where unknown)."""
        if self.reachable is None:
            return np.zeros(self.converged.shape, dtype=bool)
        return self.reachable & ~self.converged

    def _message(self):
        n = self.converged.size
        if n == 0:
            return f"{self.method}: no targets."
        # The mean as np.mean computes it (the same sum, then / n), without its wrapper's
        # few microseconds: a result of one target is some 100 us, its message a quarter.
        mean = float(np.add.reduce(self.residual, axis=None)) / n
        text = (f"{self.method}: {self.n_converged} of {n} targets converged "
                f"(residual max {_fmt(float(self.residual.max()))} mm, "
                f"mean {_fmt(mean)} mm")
        if self.reachable is not None:
            out = int(np.count_nonzero(self.outside_limits))
            never = int(np.count_nonzero(~self.reachable))
            text += f"; {out} reachable only outside the limits, {never} out of reach"
        bad = int(np.count_nonzero(~self.within_limits))
        if bad:
            text += f"; {bad} poses outside the limits"
        if self.stopped is not None and self.stopped.any():
            text += f"; {int(np.count_nonzero(self.stopped))} stopped at an iteration bound"
        return text + f"; status {status_counts(self.status)})."

    def summary(self):
        """A paragraph for people: counts, residuals and the limits.

        Examples
        --------
        >>> import condyle
        >>> res = condyle.ik.solve(condyle.Finger.paper(), [[0.0, 40.0, 60.0], [0.0, 0.0, 150.0]])
        >>> print(res.summary())  # doctest: +ELLIPSIS
        0 of 2 targets solved by newton within 1e-06 mm and the joint limits.
        Fingertip residual: max 61 mm, mean 33.1 mm. 1 target is reachable only
        outside the joint limits and 1 is out of reach altogether.
        """
        n = self.converged.size
        lines = [f"{self.n_converged} of {n} targets solved by {self.method} within "
                 f"{self.tol:g} mm and the joint limits."]
        if n:
            lines.append(f"Fingertip residual: max {_fmt(float(self.residual.max()))} mm, "
                         f"mean {_fmt(float(self.residual.mean()))} mm.")
        if self.reachable is not None:
            out = int(np.count_nonzero(self.outside_limits))
            never = int(np.count_nonzero(~self.reachable))
            lines.append(f"{plural(out, 'target is', 'targets are')} reachable only outside "
                         f"the joint limits and {plural(never, 'is', 'are')} out of reach "
                         "altogether.")
        else:
            lines.append("Reachability outside the limits was not checked.")
        bad = int(np.count_nonzero(~self.within_limits))
        if bad:
            lines.append(f"{plural(bad, 'returned pose lies', 'returned poses lie')} outside "
                         "the joint limits.")
        return " ".join(lines)
