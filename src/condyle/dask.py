"""Large batches of poses and targets on Dask arrays: forward and inverse kinematics by chunk.

Needs the ``dask`` extra (``pip install '.[dask]'`` in condyle's source tree)::

    import dask.array as da
    import condyle, condyle.dask as cdask

    finger = condyle.Finger.paper_elliptic()
    theta = da.random.uniform(0, 1, size=(10_000_000, 4), chunks=(250_000, 4))
    tips = cdask.fk(finger, theta)                 # dask array (10_000_000, 3), lazy
    sol = cdask.ik_solve(finger, tips)             # theta, tip, residual, converged: lazy
    theta_back, ok = dask.compute(sol.theta, sol.converged)

    client = distributed.Client(cluster)
    cdask.setup_workers(client)                    # compile (or load) the kernels once a worker

Every chunk is computed by :meth:`Finger.fk` or :func:`condyle.ik.solve` on
that chunk, so the result equals the numpy one chunk by chunk (to rounding: a
chunk of fewer than 256 poses runs the numpy back end instead of the compiled
loop). Chunk along the batch axes; the last axis (4 angles, 3 coordinates) is
made one chunk. Tasks are module-level functions called with plain parameters
(the finger's 12 numbers, alpha and limits, the method's options), so nothing
compiled is pickled; numba compiles the kernels once per process (``cache``:
a new process loads them from disk), and :func:`setup_workers` does it when a
worker starts rather than in its first task. :func:`compilations` counts the
compilations and cache loads in this process, to check that a computation
caused none.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
import threading
import time
from typing import NamedTuple

import numpy as np

from .errors import CondyleError
from .finger import Finger
from .kernels.backend import HAVE_NUMBA
from .lifeline import PARENT_POLL_S, die_with

__all__ = ["CLUSTER_TIMEOUT_S", "PARENT_POLL_S", "ClusterExecutor", "DaskIK", "compilations",
           "die_with", "fk", "ik_solve", "landmarks", "setup_workers", "warm_up"]

_INSTALL = "condyle.dask needs dask: pip install '.[dask]' in condyle's source tree"
#: Poses per warm-up call: enough to take the compiled path of every kernel.
WARM_UP_BATCH = 512
#: IK methods whose answer for a target does not depend on the other targets.
_POINTWISE = ("newton", "pcl")
_IK_COLUMNS = 9  # theta (4), tip (3), residual, converged
_OUT_OF_REACH = (0.0, 0.0, 500.0)  # mm: a target no finger reaches, for the warm-up
#: Seconds a cluster may be without its scheduler, or without a worker, before a batch run
#: gives up (its finished jobs recorded: a re-run resumes). A worker restarted by its nanny
#: is back in a few seconds; a scheduler gone for a minute is not coming back soon.
CLUSTER_TIMEOUT_S = 60.0
#: Seconds a Dask worker told to end (a job past its timeout) waits first: time to answer.
EXIT_DELAY_S = 0.2


def _dask_array():
    try:
        import dask.array as da
    except ImportError:
        raise CondyleError(_INSTALL) from None
    return da


def _finger_spec(finger):
    """The finger as plain numbers: what a task receives instead of an object."""
    if not isinstance(finger, Finger):
        raise CondyleError(f"Expected `finger` to be a Finger, got {type(finger).__name__}.")
    return (tuple(float(v) for v in finger.to_paper()), float(finger.alpha),
            tuple(tuple(float(v) for v in row) for row in np.asarray(finger.limits)))


def _finger(spec):
    paper, alpha, limits = spec
    return Finger.from_paper(paper, alpha=alpha, limits=limits)


def _batch(array, n, name):
    """``array`` as a dask array of shape (..., n), the last axis one chunk."""
    da = _dask_array()
    arr = da.asarray(array)
    if arr.ndim < 1 or arr.shape[-1] != n:
        raise CondyleError(f"Expected `{name}` to have shape (..., {n}), got {arr.shape}.")
    if arr.dtype.kind not in "fiu":
        raise CondyleError(f"Expected `{name}` to hold numbers, got dtype {arr.dtype}.")
    return arr.astype(float).rechunk({arr.ndim - 1: -1})


def _meta(ndim):
    """An empty array of the output's kind, so that dask need not call a task to learn it."""
    return np.empty((0,) * ndim)


# ---------------------------------------------------------------------- chunk functions


def _fk_chunk(theta, spec):
    return _finger(spec).fk(theta)


def _landmarks_chunk(theta, spec):
    return _finger(spec).landmarks(theta)


def _ik_chunk(targets, spec, method, options):
    # A finger's chunk: condyle.ik.solve of a finger is its method dispatch, solve_finger.
    # lazy: ik loads numba's compiled kernels, scipy, only when this runs
    from .ik.methods import solve_finger

    shape = targets.shape[:-1]
    res = solve_finger(_finger(spec), targets.reshape(-1, 3), method=method, **dict(options))
    packed = np.column_stack([res.theta, res.tip, res.residual, res.converged])
    return packed.reshape(*shape, _IK_COLUMNS)


# ---------------------------------------------------------------------- public


def fk(finger, theta):
    """Fingertips of a dask array of poses, chunk by chunk (:meth:`Finger.fk`).

    Parameters
    ----------
    finger : Finger
    theta : dask.array.Array or array_like, shape (..., 4)
        Joint angles, rad, chunked along the batch axes.

    Returns
    -------
    dask.array.Array, shape (..., 3)
        Fingertips, mm, chunked as ``theta``; lazy.
    """
    spec = _finger_spec(finger)
    theta = _batch(theta, 4, "theta")
    return theta.map_blocks(_fk_chunk, spec, dtype=float, meta=_meta(theta.ndim),
                            chunks=(*theta.chunks[:-1], (3,)))


def landmarks(finger, theta):
    """Landmarks of a dask array of poses (:meth:`Finger.landmarks`).

    Returns
    -------
    dask.array.Array, shape (..., 5, 3)
        Metacarpal base, MCP, PIP, DIP, tip, mm; lazy.
    """
    spec = _finger_spec(finger)
    theta = _batch(theta, 4, "theta")
    return theta.map_blocks(_landmarks_chunk, spec, dtype=float, meta=_meta(theta.ndim + 1),
                            chunks=(*theta.chunks[:-1], (5,), (3,)), new_axis=theta.ndim)


class DaskIK(NamedTuple):
    """The IK of a dask array of targets: lazy arrays of one computation.

    Compute them together (``dask.compute(sol.theta, sol.converged)``) to
    solve each chunk once.
    """

    theta: object  #: (..., 4) rad
    tip: object  #: (..., 3) mm
    residual: object  #: (...,) mm
    converged: object  #: (...,) bool


def ik_solve(finger, targets, method="newton", **options):
    """Inverse kinematics of a dask array of fingertip targets, chunk by chunk.

    Parameters
    ----------
    finger : Finger
    targets : dask.array.Array or array_like, shape (..., 3)
        Fingertip targets, mm, chunked along the batch axes.
    method : {"newton", "pcl"}
        As :func:`condyle.ik.solve`; ``"optimize"`` solves a whole path at
        once, so its answer would depend on the chunks, and is refused.
    **options
        Plain options of :func:`condyle.ik.solve` (numbers, strings, booleans),
        e.g. ``respect_limits=False``, ``tol=1e-9``; ``"pcl"`` takes
        ``n_samples`` and ``seed`` (each chunk builds the same cloud).

    Returns
    -------
    DaskIK
        ``theta``, ``tip``, ``residual`` and ``converged``, lazy.
    """
    if method not in _POINTWISE:
        raise CondyleError(f"Expected `method` to be one of {', '.join(_POINTWISE)} for "
                           f"chunked targets, got {method!r}.")
    for key, value in options.items():
        if not isinstance(value, int | float | str | bool | None):
            raise CondyleError(f"Expected option `{key}` to be a number, string or bool for "
                               f"chunked targets, got {type(value).__name__}.")
    spec = _finger_spec(finger)
    targets = _batch(targets, 3, "targets")
    packed = targets.map_blocks(_ik_chunk, spec, method, tuple(sorted(options.items())),
                                dtype=float, meta=_meta(targets.ndim),
                                chunks=(*targets.chunks[:-1], (_IK_COLUMNS,)))
    return DaskIK(theta=packed[..., 0:4], tip=packed[..., 4:7], residual=packed[..., 7],
                  converged=packed[..., 8] > 0.5)


# ---------------------------------------------------------------------- workers


class _CompileCounter:
    """Counts the times numba takes its compiler lock: every compilation and cache load does."""

    count = 0
    installed = False

    @classmethod
    def install(cls):
        if cls.installed:
            return
        from numba.core import event

        class Listener(event.Listener):
            def on_start(self, ev):
                cls.count += 1

            def on_end(self, ev):
                pass

        event.register("numba:compiler_lock", Listener())
        cls.installed = True


def compilations():
    """Kernel compilations and loads from numba's disk cache in this process.

    Counted from the first :func:`warm_up` on (numba takes its compiler lock
    for each; calling a kernel already loaded takes none), so that a
    computation after the warm-up can be checked to have caused none.
    """
    return _CompileCounter.count


def warm_up():
    """Import what condyle's tasks use and compile (or load) its kernels; return seconds.

    Imports the fits, tracking and readers, and runs :meth:`Finger.fk`,
    :meth:`Finger.landmarks` and :func:`condyle.ik.solve` (a finger's:
    :func:`condyle.ik.methods.solve_finger`) once on a batch large enough for
    the compiled paths, with a circular and an elliptic finger. Idempotent: a
    second call compiles nothing.
    """
    # The fits' modules the package condyle.fit loads (crossval, finger, planar, plane,
    # register: importing one runs the package), the tracking, the readers; imported once,
    # here, not in a task.
    # lazy: fit, ik, io, track load numba's compiled kernels, scipy, only when this runs
    from . import io, track  # noqa: F401
    from .fit import crossval, planar, plane, register  # noqa: F401
    from .fit import finger as finger_fit  # noqa: F401
    from .ik.methods import solve_finger

    _CompileCounter.install()
    start = time.perf_counter()
    for finger in (Finger.paper(), Finger.paper_elliptic()):
        # Poses over the whole range (a fixed seed), so that the IK takes its retries for
        # hard targets too, and a target out of reach.
        lo, hi = np.asarray(finger.limits).T
        theta = np.random.default_rng(0).uniform(lo, hi, (WARM_UP_BATCH, 4))
        tips = finger.fk(theta)
        finger.landmarks(theta)
        finger.jacobian(theta)
        # Compiled by name: a small first "auto" solve would run on numpy and leave the
        # compiled IK for the first task (and its results to another back end).
        solve_finger(finger, np.vstack([tips, _OUT_OF_REACH]),
                     backend="numba" if HAVE_NUMBA else "numpy")
    return time.perf_counter() - start


def _die_with(parent):
    """On a worker: end with the process ``parent`` when it is this worker's parent."""
    if parent is not None and os.getppid() == parent:
        die_with(parent)


def setup_workers(client, die_with=None):
    """Warm up every worker of a Dask cluster, now and when a worker joins later.

    Parameters
    ----------
    client : distributed.Client
    die_with : int, optional
        A pid: each worker whose parent it is dies with it (a LocalCluster's
        workers with the client that started them, however it ends; a
        worker restarted by its nanny too). Workers of other parents (a
        ``dask worker`` of its own) are left alone.

    Returns
    -------
    dict
        Seconds each current worker spent, by address.
    """
    try:
        from distributed.diagnostics.plugin import WorkerPlugin
    except ImportError:
        raise CondyleError(_INSTALL.replace("dask:", "distributed:")) from None

    class WarmUp(WorkerPlugin):
        name = "condyle-warm-up"

        def __init__(self, parent):
            self.parent = parent

        def setup(self, worker):
            _die_with(self.parent)
            warm_up()

    client.register_plugin(WarmUp(die_with), name=WarmUp.name)
    return client.run(warm_up)


# ---------------------------------------------------------------------- batch executor


def _exit_soon():
    """On a Dask worker: end its process in a moment (its nanny starts a new one)."""
    threading.Timer(EXIT_DELAY_S, os._exit, args=(1,)).start()


class ClusterExecutor(cf.Executor):
    """A :class:`concurrent.futures.Executor` on a Dask cluster that says when the cluster is gone.

    What :func:`condyle.batch.run` runs a study on (``condyle batch --dask``).
    Each job is one task (``pure=False``: a job run again is run again); its
    result is released on the cluster as soon as it has arrived. A worker
    that dies costs only its tasks, which the scheduler runs again elsewhere.
    A job past the study's timeout is ended by :meth:`end`: its worker
    restarted by its nanny (Dask cannot stop a running task otherwise).

    Parameters
    ----------
    client : distributed.Client
    timeout : float
        Seconds without a scheduler, or without any worker, before
        :meth:`lost` reports the cluster gone (:data:`CLUSTER_TIMEOUT_S`).
    """

    def __init__(self, client, timeout=CLUSTER_TIMEOUT_S):
        self.client = client
        address = getattr(client.scheduler, "address", None)
        self.address = f" {address}" if address else ""
        self.timeout = float(timeout)
        self._futures = set()
        self._tasks = {}  # the Dask future of each future handed out, until it is done
        self._lock = threading.Lock()
        self._since = None
        self._shutdown = False

    def submit(self, fn, /, *args, **kwargs):
        if self._shutdown:
            raise RuntimeError("cannot schedule new futures after shutdown")
        if self.client.status in ("closing", "closed", "failed"):  # not coming back
            raise cf.BrokenExecutor(self.lost(now=True))
        task = self.client.submit(fn, *args, pure=False, **kwargs)
        future = cf.Future()
        future.set_running_or_notify_cancel()
        with self._lock:
            self._futures.add(task)
            self._tasks[future] = task

        def done(task):  # on the client's thread
            with self._lock:
                self._futures.discard(task)
                self._tasks.pop(future, None)
            try:
                if task.status == "cancelled":
                    raise cf.CancelledError("the cluster cancelled the task")
                future.set_result(task.result())
            except BaseException as exc:  # the job's own exception, or the cluster's
                future.set_exception(exc if isinstance(exc, Exception)
                                     else cf.CancelledError(str(exc)))

        task.add_done_callback(done)
        return future

    def lost(self, now=False):
        """Why the cluster is gone, once it has been for ``timeout`` seconds (or ``now``)."""
        client = self.client
        if client.status != "running":
            reason = f"the Dask scheduler{self.address} does not answer"
        else:
            info = client.scheduler_info(n_workers=0)
            reason = None if info.get("n_workers", 1) else "the Dask cluster has no worker left"
        clock = time.monotonic()
        if reason is None:
            self._since = None
            return None
        if self._since is None:
            self._since = clock
        if now:
            return reason
        if clock - self._since < self.timeout:
            return None
        return f"{reason} (for {self.timeout:g} s)"

    def end(self, future):
        """Stop the job of ``future`` (past its timeout): cancel its task, end its worker.

        Cancelling alone only makes the scheduler forget a running task: its
        worker's thread runs on, busy, until the job ends (a hung job: never).
        So the worker that runs it ends its process, which its nanny starts
        again. The cost: the worker's other running tasks, which the
        scheduler runs again, and a new worker's start (its imports and
        kernels, :func:`setup_workers`: a few seconds). A worker without a
        nanny (``dask worker --no-nanny``) would not come back: its task is
        only cancelled, and left to end on its own.

        Returns
        -------
        list of str
            The addresses of the workers ended (none: the task was not
            running, its worker has no nanny, or the cluster does not answer).
        """
        with self._lock:
            task = self._tasks.pop(future, None)
        if task is None or self.client.status != "running":
            return []
        where = []
        with contextlib.suppress(Exception):  # a cluster that does not answer: cancel only
            running = self.client.processing()
            workers = self.client.scheduler_info(n_workers=-1)["workers"]
            where = [w for w, keys in running.items()
                     if task.key in keys and workers.get(w, {}).get("nanny")]
        with contextlib.suppress(Exception):
            self.client.cancel([task])
        if where:
            with contextlib.suppress(Exception):
                self.client.run(_exit_soon, workers=where)
        return where

    def terminate(self):
        """Cancel every task not finished (an interrupted run: the cluster stops them)."""
        with self._lock:
            tasks = list(self._futures)
        if tasks and self.client.status == "running":
            self.client.cancel(tasks)

    def shutdown(self, wait=True, *, cancel_futures=False):
        self._shutdown = True
        if cancel_futures:
            self.terminate()
