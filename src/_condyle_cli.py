"""Entry point of the ``condyle`` command, outside the package on purpose.

Importing :mod:`condyle.cli` loads numpy, scipy and numba (about half a
second); a Ctrl-C in that time would otherwise print a traceback from inside
an import. This module imports nothing first, so it can catch it. It also
tells the command line that condyle owns this process, so that a Ctrl-C the
command does not answer in time ends it (:mod:`condyle.cli._interrupt`).
"""

import contextlib
import os
import sys

#: The exit status of an interrupted command (128 + SIGINT).
INTERRUPTED = 130


def main():
    """Run ``condyle``; a Ctrl-C during start-up is one line and status 130."""
    try:
        from condyle.cli import main as run
        from condyle.cli._interrupt import own_process

        own_process()
        status = run()
    except KeyboardInterrupt:  # during the imports, or before the command's own handling
        sys.stderr.write("condyle: interrupted\n")
        status = INTERRUPTED
    if status == INTERRUPTED:
        # A Ctrl-C in the middle of compiling a kernel leaves the compiler's half-made
        # objects, whose finalizers fail noisily at exit ("Exception ignored in ..."): end
        # without them, as `python -m condyle` does (the command has cleaned up already).
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):  # a closed or broken stream
                stream.flush()
        os._exit(status)
    return status
