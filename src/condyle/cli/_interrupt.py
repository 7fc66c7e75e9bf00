"""Ctrl-C that always ends a command quickly, with nothing half written.

Python turns SIGINT into ``KeyboardInterrupt`` only between bytecodes of the
main thread, so a command inside one long compiled call (a LAPACK routine, a
big numpy operation) would not stop until the call returns. The guard below
asks the interpreter to also write every signal to a socket
(:func:`signal.set_wakeup_fd`, done by the C-level handler, so even while the
main thread is busy), and a watcher thread reading it gives the ordinary
``KeyboardInterrupt`` :data:`INTERRUPT_GRACE` seconds; if the command is still
running then, the watcher removes the temporary files being written
(:data:`condyle.tables.PENDING`), prints the one line and ends the process with
status 130.

Only where condyle owns the process (:func:`owns_process`: the ``condyle``
console script, ``python -m condyle``, ``python -m condyle.cli``): a program
that calls :func:`condyle.cli.main` as a function keeps its process, and gets
the ordinary ``KeyboardInterrupt`` path (the line, status 130 returned).
"""

from __future__ import annotations

import _thread
import contextlib
import os
import signal
import socket
import sys
import threading
import time

from ..tables import PENDING

__all__ = ["INTERRUPTED", "INTERRUPT_GRACE", "interrupt_guard", "own_process", "owns_process"]

#: Seconds a KeyboardInterrupt gets to end the command before the watcher does.
INTERRUPT_GRACE = 0.5
#: The exit status of an interrupted command (128 + SIGINT).
INTERRUPTED = 130
#: Seconds between the watcher's deliveries of a Ctrl-C the handler had to defer.
REDELIVER = 0.02
#: The modules ``python -m`` runs as condyle's command line.
MAIN_MODULES = ("condyle.__main__", "condyle.cli.__main__")
# Set by own_process(): the console script's entry point.
_OWNED = False
# Set by the handler when it could not raise (inside a ctypes callback).
_DEFERRED = threading.Event()


def own_process():
    """Declare that condyle is the program (the console script's entry point calls this)."""
    global _OWNED
    _OWNED = True


def owns_process():
    """Whether condyle is the program: :func:`own_process` was called, or the ``__main__``
    module is one of :data:`MAIN_MODULES` (``python -m condyle``)."""
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    return _OWNED or getattr(spec, "name", None) in MAIN_MODULES


def _raise_interrupt(signum, frame):
    # SIGINT's handler within the guard: KeyboardInterrupt, as Python's own, except inside
    # a callback that C code calls through ctypes (llvmlite's, while numba compiles or
    # loads a kernel), where ctypes would print the exception with its traceback and
    # swallow it: there the watcher delivers the signal again a moment later.
    if frame is not None and _in_callback(frame):
        _DEFERRED.set()
        return
    raise KeyboardInterrupt


def _in_callback(frame):
    # The code the signal interrupted runs within llvmlite's ctypes bindings: one of its
    # callbacks, or Python they call (numba's compile-event listeners, from the exit of
    # llvmlite's lock in a finalizer, ObjectRef.__del__, which prints an exception raised
    # there and swallows it too). The stack is walked: the innermost frame may be numba's.
    while frame is not None:
        if f"llvmlite{os.sep}binding" in frame.f_code.co_filename:
            return True
        frame = frame.f_back
    return False


def _watch(sock, done, say):
    while not done.is_set():
        try:
            data = sock.recv(64)
        except OSError:
            return
        if not data or done.is_set():
            return
        if signal.SIGINT not in data:
            continue
        deadline = time.monotonic() + INTERRUPT_GRACE
        while not done.wait(REDELIVER) and time.monotonic() < deadline:
            if _DEFERRED.is_set():  # the handler ran inside a callback: once more, outside
                _DEFERRED.clear()
                _thread.interrupt_main(signal.SIGINT)
        if done.is_set():
            return
        for tmp in list(PENDING):
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        with contextlib.suppress(Exception):
            say()
            sys.stderr.flush()
        os._exit(INTERRUPTED)


@contextlib.contextmanager
def interrupt_guard(say, *, hard_exit=None):
    """Within the block, Ctrl-C ends the process within a second (``say()`` prints the line).

    Only with ``hard_exit`` (default :func:`owns_process`): otherwise, and outside
    the main thread (a test runner's worker, say), it does nothing.
    """
    if hard_exit is None:
        hard_exit = owns_process()
    if not hard_exit or threading.current_thread() is not threading.main_thread():
        yield
        return
    reader, writer = socket.socketpair()
    writer.setblocking(False)
    try:
        previous = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
    except ValueError:  # not the main interpreter
        reader.close()
        writer.close()
        yield
        return
    done = threading.Event()
    watcher = threading.Thread(target=_watch, args=(reader, done, say), daemon=True)
    watcher.start()
    # Python's own handler is replaced by one that knows ctypes' callbacks; a handler the
    # program set itself is its own business.
    handler = signal.getsignal(signal.SIGINT)
    if handler is signal.default_int_handler:
        signal.signal(signal.SIGINT, _raise_interrupt)
    try:
        yield
    finally:
        done.set()
        signal.signal(signal.SIGINT, handler)
        signal.set_wakeup_fd(previous)
        writer.close()  # wakes the watcher, which then returns
        watcher.join(timeout=1.0)
        reader.close()
