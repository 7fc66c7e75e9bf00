"""The compiled loops' disk cache: condyle's key on numba's cache, its guard, the notice.

numba's own cache (``cache=True``) is keyed on the modification time of the one
file a function is defined in, so an edit to a kernel that a cached loop only
calls (inlined from another file) would be served stale. condyle keys it on
:data:`~condyle.kernels.backend.SOURCE_HASH` instead, by subclassing
numba's cache classes (``numba.core.caching``, internals, not public API):
only on the numba versions in :data:`TESTED_NUMBA`; outside them, or if those
internals are not there, every loop falls back to numba's own cache
(:func:`supported`).

Either way the cache's folder is numba's choice: ``NUMBA_CACHE_DIR`` where it
is set, else ``__pycache__`` beside the sources (or a user-wide folder where
that is not writable).

On condyle's key, processes that start on an empty cache together (a process
pool's workers, two commands at once) compile each loop once: a loop not on
disk is compiled under a lock file beside its cache index
(:func:`compile_lock`), and a process that finds the lock held waits for it
(at most :data:`LOCK_TIMEOUT` s), then loads what the other one saved. numba's
own cache writes safely side by side but has every process compile.

The first time a loop compiles (not when it loads from the cache) a process
says so, once, on stderr (:data:`NOTICE`), with an estimate from
:data:`COMPILE_SECONDS` and :data:`GROUPS`; the environment variable ``CONDYLE_COMPILE_NOTICE=0``
silences it (the test suite does, whose captured stderr is checked).
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import time

__all__ = ["COMPILE_SECONDS", "LOCK_TIMEOUT", "NOTICE", "TESTED_NUMBA", "announce",
           "compile_lock", "install", "on_disk", "ready", "supported", "version_tuple"]

#: The numba versions (major, minor), both ends included, on which condyle's key on the
#: cache was run: the attributes it uses (``CompileResultCacheImpl._locator_classes``,
#: ``FunctionCache._impl_class``, ``get_source_stamp``, ``_cache_file._load_index``) are
#: those of 0.58 (the dependency's floor) through 0.68 (tested here, 0.68.1).
TESTED_NUMBA = ((0, 58), (0, 68))

#: The line said once per process when a loop compiles (``{seconds}``: the estimate).
NOTICE = ("condyle: compiling its kernels once (about {seconds:.0f} s); later runs load them "
          "from the cache")

#: CPU seconds to compile each loop on an empty cache, by ``module.name``: as the first
#: command that needs it compiles it (``benchmarks/cold.py``, two cores of an AMD EPYC; the
#: finger fit's and the hand FK's loops alone, timed the same way by numba's compile events); the
#: hand markers' two loops each alone, as each compiles in a process of its own
#: (:func:`condyle.kernels.hand_markers.compile_ahead`; side by side on two cores).
COMPILE_SECONDS = {
    "chain._fk_loop": 2.0,
    "finger_fit._frames_loop": 29.2,
    "ik.first_solve_loop": 18.1,
    "ik.lm_loop": 4.7,
    "ik.starts_loop": 5.7,
    "roots.all_roots_loop": 6.0,
    "roots.theta1_root_loop": 4.2,
    "spatial._hand_loop": 7.1,
    "hand_markers._solve_loop": 6.2,
    "hand_markers._points_loop": 3.4,
}
#: Seconds a process waits at most for another one compiling a loop (then it compiles the
#: loop itself: a process that hangs does not hang the others).
LOCK_TIMEOUT = 600.0
#: Seconds between two looks at a held lock.
LOCK_POLL = 0.05
#: The estimate for a loop not in :data:`COMPILE_SECONDS`.
DEFAULT_COMPILE_SECONDS = 5.0
#: Loops one call compiles together (the IK's first stage and its retries; the hand fit's
#: points and solves): the notice's estimate adds those of its group not yet compiled.
GROUPS = (
    ("ik.first_solve_loop", "ik.lm_loop", "ik.starts_loop", "roots.all_roots_loop",
     "roots.theta1_root_loop"),
    ("hand_markers._solve_loop", "hand_markers._points_loop"),
)


def version_tuple(text):
    """``"0.68.1"`` -> ``(0, 68)``; None where the text does not start so."""
    match = re.match(r"(\d+)\.(\d+)", text)
    return (int(match[1]), int(match[2])) if match else None


def supported(version=None):
    """Whether condyle's key on numba's cache applies to this numba (or ``version``)."""
    if version is None:
        import numba

        version = numba.__version__
    found = version_tuple(version)
    if found is None or not TESTED_NUMBA[0] <= found <= TESTED_NUMBA[1]:
        return False
    from numba.core import caching

    return (isinstance(getattr(caching.CompileResultCacheImpl, "_locator_classes", None), list
                       | tuple)
            and hasattr(caching.FunctionCache, "_impl_class"))


def _hashed_cache(stamp):
    """A ``numba.core.caching.FunctionCache`` whose validity stamp is ``stamp``."""
    from numba.core import caching

    def stamped(base):
        class Locator(base):
            # The package's source hash, not the modification time of the one file the
            # function is defined in.
            def get_source_stamp(self):
                return stamp

        Locator.__name__ = f"Hashed{base.__name__}"
        return Locator

    class HashedImpl(caching.CompileResultCacheImpl):
        _locator_classes = tuple(stamped(c)
                                 for c in caching.CompileResultCacheImpl._locator_classes)

    class HashedCache(caching.FunctionCache):
        _impl_class = HashedImpl
        _held = None

        def load_overload(self, sig, target_context):
            found = super().load_overload(sig, target_context)
            if found is not None or self._held is not None:
                return found
            # Not on disk: another process may be compiling it; once it is not (the lock
            # had), look again. Held until saved (or the compile fails: _listen).
            lock = compile_lock(self._cache_file._index_path + ".lock")
            if lock is None:
                return None
            found = super().load_overload(sig, target_context)
            if found is not None:
                lock.close()
                return found
            self._held = lock
            return None

        def save_overload(self, sig, data):
            try:
                super().save_overload(sig, data)
            finally:
                self.release()

        def release(self):
            held, self._held = self._held, None
            if held is not None:
                held.close()

    return HashedCache


def compile_lock(path, timeout=LOCK_TIMEOUT):
    """The lock file ``path`` taken (an open file whose closing releases it), or None.

    Waits while another process holds it, at most ``timeout`` s. None where locks
    cannot be had (no ``fcntl``, or the folder cannot be written): the caller goes on
    without one, as after the timeout.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return None
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        handle = open(path, "a")  # noqa: SIM115 - held past this function, closed by the caller
    except OSError:
        return None
    deadline = time.monotonic() + timeout
    while True:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return handle
        except BlockingIOError:
            if time.monotonic() >= deadline:
                handle.close()
                return None
            time.sleep(LOCK_POLL)
        except OSError:  # a file system without locks
            handle.close()
            return None


_CACHE_CLASS: dict[str, type] = {}
# Loops found (or not) in the disk cache, by id: looked up once a process.
_ON_DISK: dict[int, bool] = {}
# The loops whose compiling the notice speaks for, by id, and whether it was said.
_LOOPS: dict[int, object] = {}
_SAID: list[bool] = []


def install(dispatcher, stamp, supported_here):
    """Give ``dispatcher`` its disk cache: keyed on ``stamp``, or numba's own."""
    if supported_here:
        if stamp not in _CACHE_CLASS:
            _CACHE_CLASS[stamp] = _hashed_cache(stamp)
        dispatcher._cache = _CACHE_CLASS[stamp](dispatcher.py_func)
    else:
        dispatcher.enable_caching()
    if not _LOOPS:
        _listen()
    _LOOPS[id(dispatcher)] = dispatcher
    return dispatcher


def on_disk(dispatcher):
    """Whether the disk cache holds a compiled ``dispatcher`` (any signature, fresh)."""
    key = id(dispatcher)
    if key not in _ON_DISK:
        try:
            _ON_DISK[key] = bool(dispatcher._cache._cache_file._load_index())
        except Exception:  # no cache, or other internals: take it as not there
            _ON_DISK[key] = False
    return _ON_DISK[key]


def ready(dispatcher):
    """Whether calling ``dispatcher`` costs no compile (compiled here, or on disk)."""
    return bool(dispatcher.overloads) or on_disk(dispatcher)


def _short(dispatcher):
    return f"{dispatcher.py_func.__module__.rsplit('.', 1)[-1]}.{dispatcher.py_func.__name__}"


def estimate(dispatcher):
    """Seconds to compile ``dispatcher`` and the loops of its group (:data:`GROUPS`) not ready.

    A loop of the group whose module is not imported yet counts as not ready.
    """
    name = _short(dispatcher)
    group = next((g for g in GROUPS if name in g), (name,))
    known = {_short(d): d for d in _LOOPS.values()}
    return sum(COMPILE_SECONDS.get(n, DEFAULT_COMPILE_SECONDS) for n in group
               if n == name or n not in known or not ready(known[n]))


def announce(dispatcher):
    """Say :data:`NOTICE` for ``dispatcher`` (a loop of :func:`install`), once a process.

    Called as a loop starts compiling here, or by a caller having it compiled elsewhere
    (:func:`condyle.kernels.hand_markers.compile_ahead`, in processes of their own).
    """
    if (not _SAID and id(dispatcher) in _LOOPS
            and os.environ.get("CONDYLE_COMPILE_NOTICE", "1") != "0"):
        _SAID.append(True)
        print(NOTICE.format(seconds=max(1.0, estimate(dispatcher))), file=sys.stderr,
              flush=True)


def _listen():
    # numba's event for a compile (not a load from the cache): public API.
    from numba.core import event

    class Notice(event.Listener):
        def on_start(self, ev):
            announce(ev.data.get("dispatcher"))

        def on_end(self, ev):
            # A compile that failed saves nothing: its lock goes now (one that succeeded
            # keeps it until it is saved, just after this). (Event.is_failed is the
            # inverse of its name on numba 0.68: the exception itself is looked at.)
            if getattr(ev, "_exc_details", None) is not None:
                with contextlib.suppress(AttributeError):
                    ev.data.get("dispatcher")._cache.release()

    event.register("numba:compile", Notice())
