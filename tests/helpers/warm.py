"""The compiled kernels, compiled (or loaded) once before pytest-xdist starts its workers.

On an empty numba cache (CI's) each worker would otherwise compile the same loops, at the
same time, on the two cores. The warm-ups are the code's own, which the batch pools run in
their workers (:func:`condyle.dask.warm_up`: a finger's forward and inverse kinematics,
circular and elliptic) and the hand fit runs beside its data
(:func:`condyle.kernels.hand_markers.compile_here`: the hand markers' loops), each in a
process of its own, side by side: they fill the disk cache the workers then load from.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

#: The warm-ups, as ``python -c`` code.
WARM_UPS = ("from condyle.dask import warm_up; warm_up()",
            "from condyle.kernels.hand_markers import compile_here; compile_here()")
#: Seconds a warm-up may take (a compile on a loaded machine); then the tests compile.
WARM_UP_TIMEOUT = 600.0


def warm_kernels():
    """Run :data:`WARM_UPS` side by side; return the wall seconds, or None without numba.

    A warm-up that fails or times out is left alone: the tests then compile what it did not.
    """
    from condyle.kernels.backend import HAVE_NUMBA

    if not HAVE_NUMBA:
        return None
    env = {**os.environ, "CONDYLE_COMPILE_NOTICE": "0",
           "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    start = time.perf_counter()
    children = [subprocess.Popen([sys.executable, "-c", code], env=env,
                                 stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL) for code in WARM_UPS]
    for child in children:
        try:
            child.wait(timeout=max(WARM_UP_TIMEOUT - (time.perf_counter() - start), 0.0))
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
    return time.perf_counter() - start
