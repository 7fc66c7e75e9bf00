"""The one back-end mechanism: numpy or numba, the compiled cache, chunks and workers.

Every kernel of :mod:`condyle.kernels` is written once, as a *factory*: a
function that takes a :class:`Backend` (the primitives that differ between
array and scalar code: ``jit``, ``call``, ``where``, ``any_``, ``not_``,
``clip``) and returns the kernel's functions built on them. :func:`Backend.get`
builds a factory once per back end:

* :data:`NUMPY`: the functions run on numpy arrays, vectorised over a batch
  (``where`` is :func:`numpy.where`); used where numba is missing, or asked for;
* :func:`compiled`: the very same source compiled for scalars (``where`` is a
  conditional expression) and inlined into per-pose loops, which the
  compiler vectorises (structure-of-arrays blocks, branch-free arithmetic);
* ``compiled(calls=True)``: the same, except that the functions a factory
  marks ``call`` (a Rodrigues turn, a joint of the chain: big, and used many
  times in one walk) are compiled once and called, not inlined at each use.
  numba inlines by copying the callee's code into the caller and typing the
  whole again: a walk with its eight turns inlined took most of the hand
  markers' compile. Called, the loop is not vectorised across poses (the
  calls stay calls), which costs nothing to a per-frame solve but would to
  the FK loop: so the FK and IK loops use the first, the hand markers' per-frame
  solves this one.

The per-pose loops themselves are decorated with :func:`entry`: compiled
once and cached on disk, under a key made from the hash of every source file
of this package (:data:`SOURCE_HASH`), so that an edit to any kernel, even one
a cached loop only calls, is never served from a stale cache
(:mod:`condyle.kernels.cache`: its numba versions, the notice said on stderr
the first time a loop compiles). :func:`ready` says whether a loop would
compile if called now: small first calls run on numpy rather than wait.

:func:`run_chunks` cuts a batch into chunks (bounded temporaries: memory stays
flat) and runs them on ``workers`` threads of one pool kept for the process;
the compiled loops release the GIL.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import threading
from concurrent.futures import ThreadPoolExecutor, wait
from pathlib import Path

import numpy as np

from ..errors import CondyleError

__all__ = [
    "CHUNK",
    "COLD_CALLS",
    "ENTRIES",
    "HAVE_NUMBA",
    "NUMPY",
    "SOURCE_HASH",
    "Backend",
    "called",
    "cold_calls_left",
    "compiled",
    "default_workers",
    "entry",
    "ready",
    "resolve_workers",
    "run_chunks",
    "source_hash",
]

#: Poses (or targets) per chunk of a batch: big enough to amortise a thread hand-off
#: (~50 us), small enough that a chunk's temporaries stay in cache.
CHUNK = 65536
#: Batches smaller than this many chunks run on the calling thread.
PARALLEL_MIN_CHUNKS = 2
#: The floating-point liberties of the compiled code. No ``reassoc``: the range
#: reduction of the sine and cosine (Cody-Waite) must be evaluated as written; no
#: ``nnan``/``ninf``: out-of-reach targets may produce infinities that are tested for.
FASTMATH = {"nsz", "arcp", "contract"}


def source_hash(folder=None):
    """A hash of every ``.py`` file in ``folder`` (default this package), names and contents."""
    digest = hashlib.sha256()
    for path in sorted(Path(folder or Path(__file__).parent).glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


#: Hash of every source file of :mod:`condyle.kernels`: the key of the compiled cache.
SOURCE_HASH = source_hash()

def _numba_wanted():
    # numba is a dependency, but keep condyle importable where it has no wheel
    if os.environ.get("CONDYLE_DISABLE_NUMBA"):
        return False
    return importlib.util.find_spec("numba") is not None


#: Whether the compiled back end is available (numba installed and not disabled by the
#: environment variable ``CONDYLE_DISABLE_NUMBA``). numba itself is imported only when
#: a compiled kernel is first needed (:func:`compiled`): it costs a few tenths of a
#: second, which ``import condyle`` does not pay.
HAVE_NUMBA = _numba_wanted()

#: Every compiled per-pose loop made by :func:`entry` so far (in the order of their
#: modules' imports), for ``benchmarks/cold.py`` to compile them one by one.
ENTRIES: list[object] = []


class Backend:
    """The primitives a kernel factory builds on, and the kernels built so far.

    Parameters
    ----------
    name : {"numpy", "numba"}
        The back end.
    jit : callable
        Applied to every function a factory builds (identity for numpy; an
        inlined ``njit`` for numba).
    call : callable, optional
        Applied instead to the functions a factory marks as big enough to compile
        once and call (default ``jit``: inlined as the others).
    where, any_, not_, clip : callable
        Select, any-true, logical not and clip, on arrays or on scalars.
    """

    def __init__(self, name, jit, where, any_, not_, clip, call=None):
        self.name = name
        self.jit = jit
        self.call = jit if call is None else call
        self.where = where
        self.any_ = any_
        self.not_ = not_
        self.clip = clip
        self._built = {}

    def get(self, factory):
        """The functions of ``factory`` built on this back end (built once, then reused)."""
        if factory not in self._built:
            self._built[factory] = factory(self)
        return self._built[factory]

    def __repr__(self):
        return f"Backend({self.name!r}{', calls' if self.call is not self.jit else ''})"


def _identity(func):
    return func


NUMPY = Backend("numpy", _identity, np.where, np.any, np.logical_not, np.clip)

@functools.cache
def _numba_parts():
    """numba, imported now, and the pieces built on it: ``(Backend, entry, called,
    Backend with calls)``."""
    import numba

    inline = numba.njit(inline="always", fastmath=FASTMATH, error_model="numpy", nogil=True)

    @inline
    def where_nb(cond, a, b):  # pragma: no cover - compiled
        return a if cond else b

    @inline
    def same_nb(x):  # pragma: no cover - compiled
        return x

    @inline
    def not_nb(x):  # pragma: no cover - compiled
        return not x

    @inline
    def clip_nb(x, lo, hi):  # pragma: no cover - compiled
        return min(max(x, lo), hi)

    from . import cache  # lazy: `import condyle` stays light: kernels.cache only when used

    hashed = cache.supported(numba.__version__)

    def entry(func):
        dispatcher = numba.njit(fastmath=FASTMATH, error_model="numpy", nogil=True)(func)
        ENTRIES.append(dispatcher)
        return cache.install(dispatcher, SOURCE_HASH, hashed)

    called = numba.njit(inline="never", fastmath=FASTMATH, error_model="numpy", nogil=True)
    parts = (where_nb, same_nb, not_nb, clip_nb)
    return (Backend("numba", inline, *parts), entry, called,
            Backend("numba", inline, *parts, call=called))


def compiled(calls=False):
    """The compiled back end (numba imported on the first call), or None without numba.

    With ``calls``, the one whose ``call`` functions are called, not inlined (see above).
    """
    return _numba_parts()[3 if calls else 0] if HAVE_NUMBA else None


def entry(func):
    """Compile ``func`` (a per-pose loop), cached on disk under :data:`SOURCE_HASH`.

    On a numba outside :data:`condyle.kernels.cache.TESTED_NUMBA`, numba's own
    cache instead (see :mod:`condyle.kernels.cache`). Without numba the loop is
    returned as it is, and never called (the numpy back end runs instead).
    """
    return _numba_parts()[1](func) if HAVE_NUMBA else func


def ready(loop):
    """Whether calling ``loop`` (made by :func:`entry`) costs no compile: compiled in
    this process, or in the disk cache. False without numba."""
    if not HAVE_NUMBA:
        return False
    from . import cache  # lazy: `import condyle` stays light: kernels.cache only when used

    return cache.ready(loop)


#: The back ends a call may name.
BACKEND_NAMES = ("auto", "numba", "numpy")


#: Small batches a loop not yet compiled leaves to numpy in one process; the next one
#: compiles it (into the disk cache, which later runs load). A first small call answers
#: sooner on numpy, but a job of many small batches runs faster once compiled: a finger
#: fit, thousands of them, took 1.4 times the CPU on numpy (``benchmarks/compare.py``).
COLD_CALLS = 16
_cold_calls: dict = {}  # loop -> the small batches numpy has answered for it here


def cold_calls_left(loop):
    """How many more small batches numpy answers for ``loop`` before it is compiled."""
    return max(COLD_CALLS - _cold_calls.get(loop, 0), 0)


def use_compiled(name, *, loop=None, n=None, cold_max=0, require=False):
    """Whether a call that names back end ``name`` runs compiled: the one rule.

    "numpy" never does; "numba" does where numba is installed (``require``: else a
    :class:`CondyleError`); "auto" does, except for a batch of ``n`` below ``cold_max``
    whose ``loop`` would compile first (:func:`ready`), which numpy answers sooner: the
    first :data:`COLD_CALLS` such batches of a process (:func:`cold_calls_left`).
    """
    if name not in BACKEND_NAMES:
        raise CondyleError(f"Expected `backend` to be one of {BACKEND_NAMES}, got {name!r}.")
    if name == "numba" and require and not HAVE_NUMBA:
        raise CondyleError("backend='numba' needs numba, which is not installed.")
    if (name == "auto" and HAVE_NUMBA and loop is not None and n is not None
            and n < cold_max and cold_calls_left(loop) and not ready(loop)):
        _cold_calls[loop] = _cold_calls.get(loop, 0) + 1
        return False
    return name != "numpy" and HAVE_NUMBA


def called(func):
    """Compile ``func`` as a called function (not inlined), with the kernels' flags.

    numba inlines an ``inline="always"`` function by compiling it afresh at every
    call site, recursively; a big function called from several places (a residual
    with a whole chain walk in it) is cheaper to compile once and call. Without
    numba, ``func`` itself.
    """
    return _numba_parts()[2](func) if HAVE_NUMBA else func


def default_workers():
    """The number of cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def resolve_workers(workers):
    """``workers`` checked: None for :func:`default_workers`, else a positive int."""
    if workers is None:
        return default_workers()
    if isinstance(workers, bool) or not isinstance(workers, int | np.integer) or workers < 1:
        raise CondyleError(f"Expected `workers` to be a positive integer or None, got {workers!r}.")
    return int(workers)


# The threads that share batches: one pool, started on first use and kept (a pool per
# call costs ~0.1 ms of thread start-up per thread, a few % of a 1e6-pose FK on two
# cores), grown when more workers are asked for, forgotten in a forked child (whose
# copy has no threads behind it).
_POOL, _POOL_SIZE = None, 0
_POOL_LOCK = threading.Lock()
# Set in the pool's threads: a batch started from inside one runs on that thread (its
# chunks would otherwise wait for the threads that wait for them).
_IN_POOL = threading.local()


def _pool(workers):
    global _POOL, _POOL_SIZE
    with _POOL_LOCK:
        if _POOL is None or workers > _POOL_SIZE:
            if _POOL is not None:
                _POOL.shutdown(wait=False)  # its threads end when their work is done
            _POOL = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="condyle")
            _POOL_SIZE = workers
        return _POOL


def _forget_pool():
    global _POOL, _POOL_SIZE, _POOL_LOCK
    _POOL, _POOL_SIZE, _POOL_LOCK = None, 0, threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def run_chunks(func, n, workers=1, chunk=CHUNK):
    """Call ``func(start, stop)`` over ``[0, n)`` in chunks, on up to ``workers`` threads.

    ``func`` writes its chunk's results into preallocated outputs; it must
    release the GIL (the compiled loops do) for the threads to help; the
    calling thread is one of the ``workers``. Batches
    of fewer than :data:`PARALLEL_MIN_CHUNKS` chunks, and batches started on
    one of the pool's threads, run on the calling thread. Each thread takes
    the next chunk when it is done with one; the first error is raised once
    every thread has stopped (each stops at its next chunk after an error or a
    Ctrl-C of the caller).
    """
    bounds = [(start, min(start + chunk, n)) for start in range(0, n, chunk)]
    if (workers <= 1 or len(bounds) < PARALLEL_MIN_CHUNKS
            or getattr(_IN_POOL, "active", False)):
        for start, stop in bounds:
            func(start, stop)
        return
    todo = iter(bounds)
    lock = threading.Lock()
    failed = threading.Event()

    def drain():
        _IN_POOL.active = True
        try:
            while not failed.is_set():
                with lock:
                    bound = next(todo, None)
                if bound is None:
                    return
                try:
                    func(*bound)
                except BaseException:
                    failed.set()  # the other threads stop at their next chunk
                    raise
        finally:
            _IN_POOL.active = False

    # The calling thread takes chunks too, beside workers - 1 of the pool's: one thread
    # fewer to wake and wait for (on 1e6 poses of the forward kinematics, 4 ms on two
    # threads, that hand-off was 5 % of the wall time).
    pool = _pool(workers)
    futures = [pool.submit(drain) for _ in range(min(workers, len(bounds)) - 1)]
    try:
        drain()
    except BaseException:  # its chunk failed, or Ctrl-C: the others stop at their next chunk
        failed.set()
        wait(futures)
        raise
    try:
        wait(futures)
    except BaseException:  # Ctrl-C while waiting: the threads stop at their next chunk
        failed.set()
        raise
    for future in futures:
        future.result()
