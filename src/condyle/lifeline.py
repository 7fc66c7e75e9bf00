"""A worker process's lifeline: it ends when the process that started it ends.

What the batch's pool (:mod:`condyle.batch.pool`) and a Dask cluster's workers
(:func:`condyle.dask.setup_workers`) call in each worker, so that no worker outlives the
run that started it, however that run ends (SIGINT, SIGTERM, SIGKILL). Its own module,
on the standard library alone: the pool and the Dask executors both stand on it, and on
nothing of each other for it.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time

__all__ = ["PARENT_POLL_S", "die_with"]

#: Seconds between a worker's checks that its parent is alive (where the kernel cannot tell it).
PARENT_POLL_S = 1.0
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with(parent):
    """In a worker: end this process when ``parent`` ends, however it ends.

    Parameters
    ----------
    parent : int
        The pid of the process that started this one. On Linux the kernel is asked for
        a SIGKILL at the parent's death (``prctl(PR_SET_PDEATHSIG)``); on every system a
        daemon thread checks every :data:`PARENT_POLL_S` seconds that the parent is still
        this process's parent. A parent already gone ends this process at once.
    """
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the request: nobody would send it
        os._exit(1)

    def watch():  # the other systems, and a parent that re-parented us
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="condyle-parent-watch", daemon=True).start()
