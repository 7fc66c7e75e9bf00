"""kernels.ahead: loops compiled ahead by processes of their own, and bounded waits."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

import pytest

from condyle.kernels import ahead, backend

JOIN = 120.0  # s: at most, for a child that only prints
PROMPT = 1.0  # s: a wait with nothing pending, or timed out, returns well within this


class _Loop:
    # What ahead reads of a loop: its function's name (and that it is hashable).
    def __init__(self, name):
        self.py_func = SimpleNamespace(__name__=name)


def _loops(*names):
    return tuple(_Loop(n) for n in names)


def _child(log):
    # Notes the names it was given, then says each one.
    return ("import sys; names = {loops!r}; "
            f"open({str(log)!r}, 'a').write(' '.join(names) + '\\n'); "
            "[print(n, flush=True) for n in names]")


@pytest.mark.parametrize(("workers", "processes"), [(2, ["a", "b"]), (1, ["a b"])])
def test_one_process_a_loop_on_several_cores(tmp_path, monkeypatch, workers, processes):
    monkeypatch.setattr(backend, "default_workers", lambda: workers)
    log, done = tmp_path / "log.txt", []
    loops = _loops("a", "b")
    thread = ahead.start(loops, _child(log), lambda: done.append(True))
    thread.join(JOIN)
    assert not thread.is_alive() and done == [True]
    assert not set(ahead.waiting()) & set(loops)
    assert sorted(log.read_text().splitlines()) == processes


def test_a_failed_process_leaves_no_call_waiting(monkeypatch):
    monkeypatch.setattr(backend, "default_workers", lambda: 2)
    loops, done = _loops("a", "b"), []
    thread = ahead.start(loops, "raise SystemExit(3)", lambda: done.append(True))
    for loop in loops:
        ahead.wait(loop)  # released: returns (well before AHEAD_TIMEOUT)
    thread.join(JOIN)
    assert not set(ahead.waiting()) & set(loops) and done == [True]


def test_a_wait_is_bounded(monkeypatch):
    (loop,) = _loops("never")
    monkeypatch.setattr(ahead, "AHEAD_TIMEOUT", 0.01)
    monkeypatch.setitem(ahead._PENDING, loop, threading.Event())  # a process never done
    t0 = time.perf_counter()
    ahead.wait(loop)
    assert time.perf_counter() - t0 < PROMPT
    assert loop in ahead.waiting()


def test_a_loop_no_process_compiles_does_not_wait():
    (loop,) = _loops("free")
    t0 = time.perf_counter()
    ahead.wait(loop)
    assert time.perf_counter() - t0 < PROMPT
