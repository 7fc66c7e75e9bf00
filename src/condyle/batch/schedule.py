"""The loop that runs a study's jobs: a window submitted at a time, each recorded as it ends.

Finished jobs arrive through their futures' callbacks on a queue, so the
client's work per job does not grow with the jobs still pending (no scan of
every future after each one ends). A job is recorded (its outputs, then its
record) the moment its future ends, whatever the executor, so an interrupted
run keeps every finished job. A worker that dies breaks the process pool and
every job in it: the pool is renewed and those jobs run again, one at a
time, so that the one that kills its worker is found; it is recorded as
failed after :data:`MAX_WORKER_LOSSES` deaths, and costs no other job. An
executor that can tell it has lost its cluster (``lost()``, e.g.
:class:`condyle.dask.ClusterExecutor`) is asked every :data:`HEARTBEAT_S`
seconds; a lost cluster ends the run with one line, every finished job kept.

A job that runs longer than the study's ``timeout`` is recorded as failed
(not final: a re-run tries it again) and the run goes on. Its time counts
from when it can have started: once fewer jobs submitted before it are
unfinished than the executor runs at once (``slots``: a pool's workers
started, a Dask cluster's threads), else once its future says it runs. A
pool that can be renewed (:class:`~condyle.batch.pool.WorkerPool`) is,
which kills the job's worker; the other jobs it held are submitted again.
An executor that can end one job (``end(future)``: a Dask cluster's
:class:`~condyle.dask.ClusterExecutor` restarts the job's worker) does.
Elsewhere the job is cancelled where the executor can, else left to end on
its own, its result ignored; a job run in this process
(:class:`~condyle.batch.pool.SerialExecutor`) cannot be ended: ``condyle
batch --workers 1`` runs a pool of one forked worker instead.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import queue
import time
from collections import deque
from concurrent.futures.process import BrokenProcessPool

from ..errors import CondyleError
from .records import failed_upstream, lost, write_outputs

__all__ = ["DEFAULT_WINDOW", "HEARTBEAT_S", "MAX_WORKER_LOSSES", "ClusterLostError",
           "format_seconds", "schedule"]

#: Seconds the loop waits for a job before it looks at its cluster and its progress line.
HEARTBEAT_S = 1.0
#: Deaths of its worker, while it ran alone, after which a job is recorded as failed.
MAX_WORKER_LOSSES = 2
#: Jobs kept submitted at once to an executor that does not say (``window``): enough to
#: keep a cluster busy, few enough to keep the client's memory small.
DEFAULT_WINDOW = 256
#: Fewest seconds between two looks at the running jobs' time (a short timeout looks four
#: times within it, a long one every HEARTBEAT_S).
MIN_POLL_S = 0.05


def format_seconds(seconds):
    """A duration as people write it: ``"45 s"``, ``"10 min"``, ``"1 h 30 min"``.

    Examples
    --------
    >>> format_seconds(0.5), format_seconds(600), format_seconds(5400), format_seconds(90)
    ('0.5 s', '10 min', '1 h 30 min', '90 s')
    """
    if seconds < 60 or seconds % 60:
        return f"{seconds:g} s"
    hours, minutes = divmod(int(seconds // 60), 60)
    return " ".join([f"{hours} h"] * bool(hours) + [f"{minutes} min"] * bool(minutes))


def _slots(executor):
    """Jobs the executor runs at once, when it says (a pool's workers, a cluster's threads)."""
    n = getattr(executor, "slots", None)
    client = getattr(executor, "client", None)
    if n is None and client is not None:
        with contextlib.suppress(Exception):  # a cluster that does not answer: say nothing
            n = sum(client.nthreads().values())
    return n if isinstance(n, int) else None


class ClusterLostError(CondyleError):
    """The executor lost its cluster (scheduler or every worker): the run cannot go on."""


class _Loop:
    def __init__(self, jobs, records, executor, bar, timeout_s, execute):
        self.jobs, self.records, self.executor, self.bar = jobs, records, executor, bar
        self.execute = execute
        self.window = getattr(executor, "window", None) or DEFAULT_WINDOW
        self.ready, self.suspects = deque(), deque()
        self.waiting, self.flight, self.losses = {}, {}, {}
        self.done = queue.SimpleQueue()
        self.timeout_s = timeout_s
        self.poll = HEARTBEAT_S if timeout_s is None else min(HEARTBEAT_S,
                                                               max(timeout_s / 4, MIN_POLL_S))
        self.clock, self.next_look = {}, 0.0  # when each running job started, as seen here

    # ------------------------------------------------------------------ bookkeeping

    def record(self, job, outcome):
        self.records[job.id] = write_outputs(job, outcome)
        self.bar.update()
        self.ready.extend(self.waiting.pop(job.id, ()))

    def start(self, job, alone=False):
        upstream = None
        if job.needs:
            up = self.records[job.needs]
            if up["status"] != "ok":
                self.record(job, failed_upstream(job, up))
                return
            upstream = {"finger": up["finger"], "model": up["rows"][0]["model"]}
        generation = getattr(self.executor, "renewals", 0)
        try:
            future = self.executor.submit(self.execute, job.kind, str(job.recording),
                                          job.options, upstream)
        except BrokenProcessPool as exc:
            self.broken(job, alone, generation, exc)
            return
        except cf.BrokenExecutor as exc:  # its cluster is gone for good: the run stops
            self.lost_cluster(str(exc) or "the executor is broken")
        except Exception as exc:  # a closed executor: this job, not the run
            self.record(job, lost(exc))
            return
        self.flight[future] = (job, alone, generation)
        future.add_done_callback(self.done.put)

    def broken(self, job, alone, generation, exc):
        """The job's worker died (the pool is broken): renew the pool, run the job again."""
        renew = getattr(self.executor, "renew", None)
        if renew is None:  # a pool that cannot be renewed: its jobs are lost
            self.record(job, lost(exc))
            return
        if generation == self.executor.renewals:  # the first of this pool's broken jobs
            renew()
        if alone:
            self.losses[job.id] = self.losses.get(job.id, 0) + 1
            if self.losses[job.id] >= MAX_WORKER_LOSSES:
                self.record(job, {"status": "failed", "final": False, "time_s": 0.0,
                                  "error": f"its worker died {self.losses[job.id]} times while "
                                           "it ran alone (killed, or out of memory)"})
                return
        self.suspects.append(job)

    def finish(self, future):
        entry = self.flight.pop(future, None)
        if entry is None:  # a job given up (timed out, or run again after another's did)
            return
        self.clock.pop(future, None)
        job, alone, generation = entry
        try:
            outcome = future.result()
        except BrokenProcessPool as exc:
            self.broken(job, alone, generation, exc)
            return
        except cf.CancelledError:  # nobody here cancels: the cluster dropped it
            self.lost_cluster("the cluster cancelled a job (its scheduler is gone)")
        except Exception as exc:
            outcome = lost(exc)
        self.record(job, outcome)

    def lost_cluster(self, default):
        check = getattr(self.executor, "lost", None)
        reason = (check() if check is not None else None) or default
        left = len(self.jobs) - len(self.records)
        raise ClusterLostError(f"{reason}: {len(self.records)} of {len(self.jobs)} jobs done and "
                           f"recorded, {left} not; run the study again to resume.")

    # ------------------------------------------------------------------ timeouts

    def overdue(self):
        """End a job running past the timeout (at most one a look); whether one was."""
        now = time.monotonic()
        if self.timeout_s is None or not self.flight or now < self.next_look:
            return False
        self.next_look = now + self.poll
        slots = _slots(self.executor)
        running = 0
        for future in list(self.flight):  # in the order submitted: the order they start
            if future.done():
                continue
            if slots is not None:
                if running >= slots:
                    break
                running += 1
            elif not future.running():
                continue
            since = self.clock.setdefault(future, now)
            if now - since > self.timeout_s:
                self.timed_out(future, now - since)
                return True
        return False

    def timed_out(self, future, seconds):
        job = self.flight.pop(future)[0]
        self.clock.pop(future, None)
        self.record(job, {"status": "failed", "final": False, "time_s": seconds,
                          "error": f"timed out: {job.id} ran past the study's timeout of "
                                   f"{format_seconds(self.timeout_s)} and was ended (a re-run "
                                   "tries it again; raise `timeout` in the study file)"})
        end = getattr(self.executor, "end", None)
        if end is not None:  # an executor that ends one job where it runs (a cluster)
            end(future)
            return
        renew = getattr(self.executor, "renew", None)
        if renew is None:
            future.cancel()  # where the executor can; else it ends on its own, ignored
            return
        self.drain()  # the jobs that finished meanwhile are kept
        renew()  # the job's worker is killed, and the pool's others
        for other, (other_job, alone, _) in reversed(list(self.flight.items())):
            del self.flight[other]  # its worker was killed for another's fault: again, as it was
            self.clock.pop(other, None)
            (self.suspects if alone else self.ready).appendleft(other_job)

    # ------------------------------------------------------------------ the loop

    def fill(self):
        if self.suspects:  # after a worker died: its pool's jobs one at a time
            if not self.flight:
                self.start(self.suspects.popleft(), alone=True)
            return
        while self.ready and len(self.flight) < self.window:
            self.start(self.ready.popleft())
            self.drain()  # a job already done (a serial executor) is recorded now

    def wait(self):
        """Block until a job ends, looking at the cluster and the progress line meanwhile."""
        check = getattr(self.executor, "lost", None)
        while True:
            try:
                future = self.done.get(timeout=self.poll)
            except queue.Empty:
                self.bar.refresh()
                if check is not None and check():
                    self.lost_cluster("")
                if self.overdue():
                    return
                continue
            self.finish(future)
            self.overdue()
            return

    def drain(self):
        while True:
            try:
                future = self.done.get_nowait()
            except queue.Empty:
                return
            self.finish(future)

    def run(self):
        for job in self.jobs:
            if job.id in self.records:
                continue
            if job.needs and job.needs not in self.records:
                self.waiting.setdefault(job.needs, []).append(job)
            else:
                self.ready.append(job)
        try:
            while self.ready or self.flight or self.suspects:
                self.fill()
                if self.flight:
                    self.wait()
                    self.drain()
        except BaseException as exc:
            # Interrupted or lost: keep what has finished, so that a re-run does not repeat it.
            for future in list(self.flight):
                # Only what returned: a broken pool's jobs are not retried on the way out.
                if future.done() and not future.cancelled() and future.exception() is None:
                    with contextlib.suppress(Exception):
                        self.finish(future)
            terminate = getattr(self.executor, "terminate", None)
            if terminate is not None and not isinstance(exc, ClusterLostError):
                terminate()  # their jobs are abandoned: not waited for
            raise


def schedule(jobs, records, executor, bar, timeout_s=None, *, execute):
    """Run the jobs not in ``records`` on ``executor``; fill ``records`` with every job's record.

    Parameters
    ----------
    jobs : list of Job
        A job always after the one it needs.
    records : dict
        The records of the jobs already complete, by job id; filled in.
    executor : concurrent.futures.Executor
        Optionally with ``window`` (jobs to keep submitted), ``renew()`` and
        ``renewals`` (a pool replaced when a worker dies), ``end(future)``
        (stop one job past its timeout where it runs), ``terminate()``
        (kill the workers of an interrupted run) and ``lost()`` (a reason
        when the cluster is gone, else None).
    bar : progress bar
        Updated once per job recorded, refreshed every :data:`HEARTBEAT_S`.
    timeout_s : float, optional
        Seconds a job may run (see the module's notes); None: no limit.
    execute : callable
        What a worker runs for a job, ``execute(kind, path, options, upstream)``, a
        module-level function (:func:`condyle.batch.jobs.execute`, which the runner
        gives): the loop knows a job's kind and options, not what it runs.

    Raises
    ------
    ClusterLostError
        The cluster is gone: one line, the jobs finished until then recorded.
    """
    _Loop(jobs, records, executor, bar, timeout_s, execute).run()
