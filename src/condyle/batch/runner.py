"""Run a study's jobs over any executor, resume an interrupted study, write the results.

:func:`run` submits every job whose record is not complete
(:func:`~condyle.batch.graph.is_complete`) to a
:class:`concurrent.futures.Executor`: by default a process pool over the
machine's cores (:class:`~condyle.batch.pool.WorkerPool`); a Dask cluster
through :class:`condyle.dask.ClusterExecutor` (or any
``distributed.Client(...).get_executor()``); or :class:`SerialExecutor`, in
this process. A job is submitted once the job it needs has finished; a job
whose needed job failed fails too, with the reason
(:mod:`condyle.batch.schedule`, which the runner gives what a worker runs for a
job, :func:`condyle.batch.jobs.execute`: the only module of the batch that
imports the fits and the tracking). Workers return numbers; this process writes
every file, atomically, each job's the moment it ends
(:mod:`condyle.batch.records`), then the results table and the HTML summary.
One run of a study at a time (:mod:`condyle.batch.lock`); unchanged files are
not hashed again (:mod:`condyle.batch.hashes`).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
from dataclasses import dataclass

from .._progress import progress_bar
from .._words import plural
from ..dask import ClusterExecutor, warm_up
from ..errors import CondyleError
from ..results import Result
from .graph import build_jobs, is_complete, read_record
from .hashes import CACHE_NAME, FileHashes
from .jobs import execute
from .lock import study_lock
from .pool import SerialExecutor, WorkerPool, available_cores, default_executor
from .records import rows_of
from .schedule import schedule
from .study import Study, load_study
from .table import write_results

__all__ = ["BatchResult", "SerialExecutor", "available_cores", "default_executor", "run"]


@dataclass(frozen=True)
class BatchResult(Result):
    """What a batch run did.

    Attributes
    ----------
    rows : list of dict
        The results table, one row per recording and job (and model), in the
        study's order of subjects and recordings, then by job
        (:data:`~condyle.batch.table.RESULT_COLUMNS`).
    n_jobs, n_run, n_skipped, n_failed : int
        Jobs in the study; run now; skipped as complete; failed or diverged
        (now or before).
    cpu_s : float
        CPU seconds the jobs run now took in their workers (with the wall time
        of the run, how many cores the run actually got on a shared machine).
    paths : dict
        The files written: ``csv``, ``parquet`` (when pyarrow is installed),
        ``html``.
    success : bool
        No job failed.
    message : str
        One line.
    """

    rows: list
    n_jobs: int
    n_run: int
    n_skipped: int
    n_failed: int
    cpu_s: float
    paths: dict
    success: bool
    message: str


def run(study, executor=None, *, progress=False, force=False, summary=True, quiet=None):
    """Run a study: every job not yet complete, then the results table and summary.

    Parameters
    ----------
    study : Study or str or Path
        A checked study or its TOML file (:func:`~condyle.batch.load_study`).
    executor : concurrent.futures.Executor, optional
        Where the jobs run: any executor whose workers can import condyle and
        read the recordings at the same paths, e.g.
        :class:`condyle.dask.ClusterExecutor` of a ``distributed.Client``
        (Dask's own ``client.get_executor()`` is made one: it could not tell
        a lost cluster). Default: a process
        pool over the available cores, shut down at the end (an executor
        passed in is left running). A :class:`~condyle.batch.pool.SerialExecutor` or
        :class:`~condyle.batch.pool.WorkerPool` built without a warm-up is given
        :func:`condyle.dask.warm_up` (the kernels the jobs call, compiled or loaded
        before the first job).
    progress : bool or "log"
        A progress bar over the jobs on stderr (tqdm), ending at 100 % when
        the last job finishes; ``"log"``: a plain line every few seconds
        (:data:`condyle._progress.LOG_INTERVAL_S`), for a log file.
    force : bool
        Run every job, complete or not.
    summary : bool
        Write the HTML summary (``summary.html``, with per-subject plots).
    quiet : bool, optional
        The older spelling: ``quiet=True`` is ``progress=False``, ``quiet=False``
        ``progress=True``.

    Returns
    -------
    BatchResult

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import numpy as np, condyle
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> finger = condyle.Finger.paper().replace(alpha=1.5)
    >>> t = np.linspace(0.1, 1.0, 30)
    >>> lm = finger.landmarks(finger.couple(0.1 * np.sin(5 * t), t, t))
    >>> np.savetxt(root / "s1.txt", (lm + 100).reshape(-1, 15))   # Leap Motion's layout
    >>> _ = (root / "study.toml").write_text(
    ...     'jobs = ["fit-finger"]\\n[fit-finger]\\nmodel = "circular"\\nholdout = 0\\n'
    ...     '[[subjects]]\\nname = "s1"\\nrecordings = ["*.txt"]\\n')
    >>> res = run(root / "study.toml", SerialExecutor(), summary=False)
    >>> res.message
    'batch: 1 job: 1 run, 0 skipped as complete, 0 failed'
    >>> round(res.rows[0]["alpha"], 6), res.rows[0]["status"]
    (1.5, 'ok')
    >>> run(root / "study.toml", SerialExecutor(), summary=False).n_run
    0
    """
    if quiet is not None:
        progress = not quiet

    if not isinstance(study, Study):
        study = load_study(study)
    if executor is not None and not isinstance(executor, cf.Executor):
        raise CondyleError(f"Expected `executor` to be a concurrent.futures.Executor, got "
                           f"{type(executor).__name__}.")
    with study_lock(study):
        return _run(study, _warmed(_adapted(executor)), progress, force, summary)


def _warmed(executor):
    """``executor``, given the kernels' warm-up if it is one of condyle's without one."""
    if isinstance(executor, SerialExecutor | WorkerPool) and executor.warm_up is None:
        executor.warm_up = warm_up
    return executor


def _adapted(executor):
    """Dask's own executor (``client.get_executor()``) as a :class:`~condyle.dask.ClusterExecutor`.

    Dask's cannot tell that its cluster is gone (its jobs then wait forever,
    or fail as an empty ``CancelledError``); the same client's ClusterExecutor can.
    """
    cls = type(executor)
    client = getattr(executor, "_client", None)
    if cls.__name__ == "ClientExecutor" and cls.__module__.startswith("distributed") \
            and client is not None:
        return ClusterExecutor(client)
    return executor


def _run(study, executor, progress, force, summary):
    hashes = FileHashes(study.output / CACHE_NAME)
    jobs = build_jobs(study, hashes)
    records = {}
    done_before = set()
    if not force:
        for job in jobs:
            record = read_record(job)
            if is_complete(job, record, hashes):
                records[job.id] = record
                done_before.add(job.id)
    hashes.save()
    n_skipped = len(records)
    own = None
    if executor is None and len(jobs) > n_skipped:
        executor = own = default_executor(warm_up=warm_up)
    # The jobs complete from an earlier run count as done from the start.
    bar = progress_bar(progress, len(jobs), desc="batch", unit="job", initial=n_skipped)
    try:
        schedule(jobs, records, executor, bar, study.timeout_s, execute=execute)
    finally:
        bar.close()
        if own is not None:
            own.shutdown(wait=True, cancel_futures=True)
    # Rows by subject, then recording, then job (the jobs run kind by kind).
    order = {(j.subject, j.name): k for k, j in reversed(list(enumerate(jobs)))}
    ranked = sorted(jobs, key=lambda j: order[j.subject, j.name])
    rows = [row for job in ranked for row in rows_of(job, records[job.id])]
    paths = write_results(rows, study.output, reuse=n_skipped == len(jobs))
    n_failed = sum(records[j.id]["status"] != "ok" for j in jobs)
    n_diverged = sum(records[j.id]["status"] == "diverged" for j in jobs)
    message = (f"batch: {plural(len(jobs), 'job')}: {len(jobs) - n_skipped} run, {n_skipped} "
               f"skipped as complete, {n_failed} failed"
               + (f" ({n_diverged} diverged)" if n_diverged else ""))
    html = study.output / "summary.html"
    if summary:
        # lazy: batch.summary: 22 more modules, loaded only when this runs
        from .summary import write_summary

        try:
            paths["html"] = write_summary(study, rows, html, reuse=n_skipped == len(jobs))
        except Exception as exc:  # the report of the table, not the table: never the run
            with contextlib.suppress(OSError):
                html.unlink()  # an older summary would describe another run
            message += (f"; summary.html not written: {type(exc).__name__}: {exc}"
                        .splitlines()[0])
    cpu = sum(records[j.id].get("cpu_s", 0.0) for j in jobs if j.id not in done_before)
    return BatchResult(rows, len(jobs), len(jobs) - n_skipped, n_skipped, n_failed, cpu, paths,
                       n_failed == 0, message)
