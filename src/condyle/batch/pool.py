"""Where a study's jobs run: in this process, or a pool of worker processes that die with it.

:class:`SerialExecutor` runs each job at once, here. :class:`WorkerPool` is a
:class:`concurrent.futures.ProcessPoolExecutor` (spawned workers) that can be
renewed when one of its workers dies (the standard pool is then broken for
good: every job in it fails), and whose workers end when this process ends,
however it ends (SIGINT, SIGTERM, SIGKILL): each worker asks the kernel for a
signal at its parent's death (Linux, ``prctl(PR_SET_PDEATHSIG)``) and, on
every system, watches its parent's pid. The pool starts with its first job
(a run with nothing to do starts no process and loads no kernel). A pool given a
warm-up (``warm_up=``: what :func:`condyle.batch.run` gives every executor of this
module built without one, :func:`condyle.dask.warm_up`, which compiles or loads the
kernels a job calls) runs it here before the first worker starts, and in each worker
as it starts, so that the workers load the kernels from numba's disk cache instead of
each compiling them again; one built without a warm-up and used directly runs its jobs
all the same, each worker compiling (or loading) a kernel at its first call. The pool
is given the warm-up rather than importing it: the warm-up stands on the fits, the
tracking and the IK, the pool on none of them. A pool of forked workers
(``start_method="fork"``, what ``condyle batch --workers 1`` runs: one worker,
one job after another) starts in milliseconds with this process's modules
and kernels, and computes what this process would, bit for bit; its worker
is killed when a job passes the study's timeout, as a spawned one is.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
import signal
import sys

from .._validation import CondyleError
from ..lifeline import PARENT_POLL_S, die_with

__all__ = ["PARENT_POLL_S", "START_METHODS", "SerialExecutor", "WorkerPool", "available_cores",
           "default_executor", "die_with", "worker_start"]

#: How a :class:`WorkerPool`'s workers may start.
START_METHODS = ("spawn", "fork")


class SerialExecutor(cf.Executor):
    """Runs each job at once, in this process (the standard library has no such executor).

    For debugging, for a single job, and as the serial baseline of the benchmark.

    Parameters
    ----------
    warm_up : callable, optional
        Called once, before the first job: what compiles (or loads) the kernels as a
        pool's workers do. :func:`condyle.batch.run` gives an executor built without one
        :func:`condyle.dask.warm_up`: a small first call on a cold cache would otherwise
        run on numpy, and its results would differ from a pool's in the last digits.
        Without one (jobs submitted directly) each job runs as it would by itself.
    """

    def __init__(self, warm_up=None):
        self.warm_up = warm_up
        self._warm = False

    def submit(self, fn, /, *args, **kwargs):
        if not self._warm and self.warm_up is not None:
            self.warm_up()
            self._warm = True
        future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:
            future.set_exception(exc)
        return future


def available_cores():
    """Cores this process may use (its affinity mask where the system has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return os.cpu_count() or 1


def worker_start(parent, started=None, warm_up=None):
    """A pool worker's initializer: die with ``parent``, warm up, count itself started.

    ``started``: a shared ``multiprocessing.Value`` counting the workers ready for jobs;
    ``warm_up``: the pool's warm-up (a module-level function: the workers import it), if any.
    """
    with contextlib.suppress(ValueError, OSError):  # a forked worker: its parent's Ctrl-C
        signal.set_wakeup_fd(-1)                     # guard is its parent's, not its own
        signal.signal(signal.SIGINT, signal.default_int_handler)
    die_with(parent)
    if warm_up is not None:
        warm_up()
    if started is not None:
        with started.get_lock():
            started.value += 1


class WorkerPool(cf.Executor):
    """A process pool over ``max_workers`` spawned workers, renewed when a worker dies.

    Parameters
    ----------
    max_workers : int, optional
        Processes (default: the available cores). Each starts with
        :func:`worker_start`.
    start_method : {"spawn", "fork"}
        How the workers start (:mod:`multiprocessing`): ``"spawn"``, new
        interpreters that import condyle and load the kernels (seconds; no
        thread of this process copied); ``"fork"``, copies of this process
        made once its kernels are loaded (milliseconds). ``"spawn"`` on
        every system but Linux (macOS's libraries are not safe to fork,
        Windows cannot).
    warm_up : callable, optional
        A module-level function run here before the workers start and in each worker as
        it starts: what compiles (or loads) the kernels the jobs call.
        :func:`condyle.batch.run` gives a pool built without one
        :func:`condyle.dask.warm_up`. Without one, each worker compiles (or loads) a
        kernel at its first call.

    Notes
    -----
    ``window``, the jobs the runner keeps submitted at once, is twice the
    workers: enough to keep each busy, few enough that a dead worker breaks
    few jobs (the pool fails every job it holds). The processes (and the
    kernels this process loads for them) start with the first job.
    """

    def __init__(self, max_workers=None, start_method="spawn", warm_up=None):
        if start_method not in START_METHODS:
            raise CondyleError(f"Expected `start_method` to be one of {', '.join(START_METHODS)}, "
                               f"got {start_method!r}.")
        self.start_method = start_method if sys.platform.startswith("linux") else "spawn"
        self.max_workers = max_workers or available_cores()
        self.window = 2 * self.max_workers
        self.renewals = 0
        self.warm_up = warm_up
        self._pool = None

    def _new(self):
        import multiprocessing

        if self.warm_up is not None:
            self.warm_up()  # here first: workers load what this compiled from disk, or fork with it
        context = multiprocessing.get_context(self.start_method)
        self._started = context.Value("i", 0)
        return cf.ProcessPoolExecutor(max_workers=self.max_workers, mp_context=context,
                                      initializer=worker_start,
                                      initargs=(os.getpid(), self._started, self.warm_up))

    @property
    def slots(self):
        """Jobs the pool runs at once now: its workers started (imports and kernels loaded).

        A job's time (the study's ``timeout``) counts from when it can have
        a worker, not from a pool's start (:mod:`condyle.batch.schedule`).
        """
        if self._pool is None:
            return 0
        return min(self._started.value, self.max_workers)

    def submit(self, fn, /, *args, **kwargs):
        if self._pool is None:  # the first job, or terminated (an interrupted run): a pool
            self._pool = self._new()
        return self._pool.submit(fn, *args, **kwargs)

    def renew(self):
        """Replace a broken pool (a worker died) by a new one; the broken one's jobs are lost."""
        self.terminate()
        self._pool = self._new()
        self.renewals += 1

    def pids(self):
        """The worker processes' ids."""
        return [p.pid for p in list((getattr(self._pool, "_processes", None) or {}).values())]

    def terminate(self):
        """Kill the workers now (an interrupted run: their jobs are not waited for)."""
        if self._pool is None:
            return
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = None
        for process in processes:
            with contextlib.suppress(OSError, AttributeError, ValueError):
                process.kill()
        for process in processes:
            with contextlib.suppress(OSError, AttributeError, ValueError, AssertionError):
                process.join(5)

    def shutdown(self, wait=True, *, cancel_futures=False):
        if self._pool is not None:
            self._pool.shutdown(wait=wait, cancel_futures=cancel_futures)


def default_executor(max_workers=None, start_method="spawn", warm_up=None):
    """A :class:`WorkerPool` over the available cores (spawned workers: no forked threads).

    Each worker dies with this process and runs ``warm_up`` when it starts (what
    :func:`condyle.batch.run` gives it when it has none, :func:`condyle.dask.warm_up`:
    condyle's compiled kernels loaded then, not in its first job).
    """
    return WorkerPool(max_workers, start_method, warm_up)
