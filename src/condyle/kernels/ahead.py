"""Compiled loops made ready ahead, in processes of their own, while the caller goes on.

For a caller with work of its own to do before it needs its loops (the hand
fit: its data first, then the points, the solves later). numba's compiler is
Python, holding the interpreter's lock most of the time it runs: on a thread
it would take turns with the caller's own work. So :func:`start` has the
loops compiled into the disk cache (:mod:`condyle.kernels.cache`) by child
processes: on a machine of two cores or more one process a loop, side by side;
on one core one process, the loops in the order given. Each process says a
loop's name on its standard output once the loop is on disk. A call of such a
loop first :func:`wait`\\ s until its process has said so (at most
:data:`AHEAD_TIMEOUT`), then loads it; should a process fail, the waiting call
compiles the loop itself.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading

from . import backend

__all__ = ["AHEAD_TIMEOUT", "start", "wait", "waiting"]

#: Seconds a call waits at most for a process to have its loop on disk (then it compiles
#: the loop itself: a process that hangs does not hang the caller).
AHEAD_TIMEOUT = 600.0
# The loops whose process has not put them on disk yet: their calls wait. A forked child
# has no thread watching those processes: its calls do not wait.
_PENDING: dict[object, threading.Event] = {}
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_PENDING.clear)


def start(loops, child, then=None):
    """Have ``loops`` compiled into the disk cache by processes of their own, now.

    Parameters
    ----------
    loops : sequence of numba dispatchers
        Loops made by :func:`condyle.kernels.backend.entry`, in the order the caller
        will need them.
    child : str
        Python code with the placeholder ``{loops}``: given the names of some of the
        loops (a tuple of str), it compiles them and prints each name (a line) once
        that loop is on disk.
    then : callable, optional
        Called on the watching thread once the processes are done (say, to load the
        loops into this process from the disk cache).

    Returns
    -------
    threading.Thread
        The thread that watches the processes.
    """
    loops = tuple(loops)
    for loop in loops:
        _PENDING[loop] = threading.Event()
    groups = [(loop,) for loop in loops] if backend.default_workers() > 1 else [loops]
    thread = threading.Thread(target=_watch, args=(loops, groups, child, then), daemon=True,
                              name="condyle-compile")
    thread.start()
    return thread


def wait(loop):
    """Wait, at most :data:`AHEAD_TIMEOUT` s, until ``loop``'s process has it on disk
    (at once where no process compiles it)."""
    event = _PENDING.get(loop)
    if event is not None:
        event.wait(AHEAD_TIMEOUT)


def waiting():
    """The loops whose process has not put them on disk yet (a tuple)."""
    return tuple(_PENDING)


def _watch(loops, groups, child, then):
    env = {**os.environ, "CONDYLE_COMPILE_NOTICE": "0",
           "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    by_name = {loop.py_func.__name__: loop for loop in loops}
    children = []
    try:
        for group in groups:
            names = tuple(loop.py_func.__name__ for loop in group)
            children.append(subprocess.Popen(
                [sys.executable, "-c", child.format(loops=names)], env=env, text=True,
                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL))
        # Read in the order the caller needs the loops: a loop done sooner waits in its pipe.
        for proc in children:
            with proc:
                for line in proc.stdout:
                    event = _PENDING.pop(by_name.get(line.strip()), None)
                    if event is not None:
                        event.set()
    except OSError:  # pragma: no cover - no process: the calls compile here
        pass
    finally:  # (a process started before an OSError goes on alone: it only fills the cache)
        for loop in loops:
            event = _PENDING.pop(loop, None)
            if event is not None:
                event.set()
    if then is not None:
        then()
