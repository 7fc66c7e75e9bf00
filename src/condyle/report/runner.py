"""The run: every experiment in its own ``try``, then the report written.

:data:`EXPERIMENTS` lists the report's sections in the paper's order, each from
its module (the simulations, the recordings, the hand); the experiments that stand on the
tracking, the IK experiment and the hand fit (Leap Motion, the paper's IK paths, the hand) are
run here, and their sections write what they give (``run_leap_circle``, ``run_leap_square``,
``run_ik_heart``, ``run_ik_circle``, ``run_hand``). :func:`reproduce` runs
them in order: one whose data is absent is
*skipped* with the reason, one that raises is *failed* with the reason, and
the others run regardless. An experiment with an ``aside`` (the hand: its fits, the
report's longest computing) is computed meanwhile in a second process, where a core is
free for it (:func:`reproduce`). It then writes ``report.md``, ``report.html``
(self-contained) and ``results.json`` beside the figures
(:mod:`condyle.report.writing`), and returns a
:class:`~condyle.report.results.ReproduceReport` whose ``success`` says
whether every experiment that could run did. The report's parts are in
:mod:`condyle.report.results`.
"""

from __future__ import annotations

import concurrent.futures as cf
import pickle
import signal
import sys
import time
import traceback
from pathlib import Path

from .._progress import progress_bar
from ..errors import CondyleError
from ..finger import Finger
from .hand import REPORT_FRAMES, hand_section
from .paper import (
    PCL_SEEDS,
    SEED,
    WORKSPACE_SAMPLES,
    ik_section,
    run_animation,
    run_model,
    run_workspace,
)
from .recordings import LEAP_FIT_STRIDE, leap_section, run_dip
from .results import (
    FAILED,
    OK,
    SKIPPED,
    Context,
    Experiment,
    Outcome,
    ReproduceReport,
    Result,
    Row,
)
from .writing import write_report

__all__ = [
    "EXPERIMENTS",
    "FAILED",
    "OK",
    "SKIPPED",
    "Context",
    "Experiment",
    "Interrupted",
    "Outcome",
    "ReproduceReport",
    "Result",
    "Row",
    "hand_fits",
    "reproduce",
    "run_experiment",
    "run_hand",
    "run_ik_circle",
    "run_ik_heart",
    "run_leap_circle",
    "run_leap_square",
]

#: Lines of a traceback kept in the report for an unexpected error.
TRACEBACK_LINES = 12
#: Cores this process must have for the experiments' asides to run in a second process
#: (on one core they run here, in turn: a second process would only take turns with this one).
ASIDE_MIN_CORES = 2


def _run_leap(ctx, name):
    """The Leap Motion experiment on the path ``name``, written by its section."""
    # lazy: experiments.leap: the tracking, numba's compiled kernels, only when this runs
    from ..experiments.leap import leap_experiment

    exp = leap_experiment(ctx.data_dir, trajectories=(name,), fit_stride=LEAP_FIT_STRIDE,
                          progress=ctx.progress)
    return leap_section(ctx, exp[name])


def run_leap_circle(ctx):
    """Leap Motion tracking of the circle (Circle.txt), the paper's way and condyle's."""
    return _run_leap(ctx, "circle")


def run_leap_square(ctx):
    """Leap Motion tracking of the square (rectangular.txt), the paper's way and condyle's."""
    return _run_leap(ctx, "square")


def _run_ik(ctx, name):
    """The paper's IK experiment on the path ``name``, written by its section."""
    # lazy: experiments.ik, ik load numba's compiled kernels, only when this runs
    from ..experiments.ik import trajectory_ik
    from ..ik.methods import solve_finger

    finger = Finger.paper()
    # The paper's cloud: Algorithm 1 draws all four angles at random, uncoupled.
    run = trajectory_ik(finger, name, methods=("pcl", "pcl_refine", "newton", "newton_free"),
                        n_samples=WORKSPACE_SAMPLES, seed=SEED, coupled_cloud=False)
    spread = [trajectory_ik(finger, name, methods=("pcl",), n_samples=WORKSPACE_SAMPLES,
                            seed=s, coupled_cloud=False).max_error("pcl")
              for s in range(PCL_SEEDS)]
    coupled = trajectory_ik(finger, name, methods=("pcl",), n_samples=WORKSPACE_SAMPLES,
                            seed=SEED, coupled_cloud=True).results["pcl"]
    t0 = time.perf_counter()
    solve_finger(finger, run.targets)
    newton_ms = 1e3 * (time.perf_counter() - t0)
    return ik_section(ctx, name, finger, run, spread, coupled, newton_ms)


def run_ik_heart(ctx):
    """IK of the paper's heart by the point cloud and by root finding (Fig. 7)."""
    return _run_ik(ctx, "heart")


def run_ik_circle(ctx):
    """IK of the paper's circle by the point cloud and by root finding (Fig. 8)."""
    return _run_ik(ctx, "circle")


def hand_fits(data_dir):
    """The hand recording fitted with elliptic and with circular joints, and validated.

    The hand experiment's computing, which writes nothing: the ``aside`` of its
    :class:`Experiment`, run beside the other experiments in a second process by
    :func:`reproduce` (the report's longest: its own kernels to compile, then the fits).

    Parameters
    ----------
    data_dir : str or Path
        The data folder holding the hand recording
        (:data:`condyle.experiments.hand.RECORDING`).

    Returns
    -------
    tuple of (HandExperiment, HandValidation)
        The recording's first :data:`~condyle.report.hand.REPORT_FRAMES` frames fitted
        (:func:`condyle.experiments.hand.run_hand_experiment`) and validated
        (:func:`condyle.fit.hand_validate.validate_hand`).
    """
    # lazy: experiments.hand, fit.hand_validate, io load numba's kernels, only when this runs
    from ..experiments.hand import RECORDING, run_hand_experiment
    from ..fit.hand_validate import validate_hand
    from ..io import read_recording

    frames = slice(0, REPORT_FRAMES)
    path = Path(data_dir) / RECORDING
    exp = run_hand_experiment(path, frames=frames)
    val = validate_hand(read_recording(path), frames=frames)
    return exp, val


def run_hand(ctx, fits=None):
    """Fit the hand recording with elliptic and with circular joints, and validate the fit.

    ``fits``: :func:`hand_fits` of the data folder, computed elsewhere (default: here).
    """
    exp, val = hand_fits(ctx.data_dir) if fits is None else fits
    return hand_section(ctx, exp, val)


#: The report's sections in the paper's order: the simulations (:mod:`condyle.report.paper`),
#: the experiments on recordings (:mod:`condyle.report.recordings`) and, beyond the paper,
#: the hand (:mod:`condyle.report.hand`).
EXPERIMENTS = (
    Experiment("model", "The elliptic joint and the finger (Figs. 2-4)", run_model,
               label="model"),
    Experiment("workspace", "The fingertip workspace (Fig. 6)", run_workspace,
               label="workspace"),
    Experiment("ik_heart", "Inverse kinematics of the heart (Fig. 7)", run_ik_heart,
               label="IK heart (Fig. 7)"),
    Experiment("ik_circle", "Inverse kinematics of the circle (Fig. 8)", run_ik_circle,
               label="IK circle (Fig. 8)"),
    Experiment("dip", "The DIP joint fitted by a circle and an ellipse (Fig. 10)", run_dip,
               needs=("Data1.mat",), label="DIP fit (Fig. 10)"),
    Experiment("leap_circle", "Leap Motion tracking of the circle (Fig. 12)", run_leap_circle,
               needs=("Circle.txt",), label="Leap circle (Fig. 12)"),
    Experiment("leap_square", "Leap Motion tracking of the square (Fig. 12)", run_leap_square,
               needs=("rectangular.txt",), label="Leap square (Fig. 12)"),
    Experiment("animation", "The finger drawing the heart (animation)", run_animation,
               label="animation"),
    # Beyond the paper: the whole hand (condyle.report.hand).
    Experiment("hand", "Beyond the paper: the hand", run_hand,
               needs=("hand/recording.tsv",), label="hand (beyond the paper)",
               aside=hand_fits),
)


def _missing(experiment, data_dir):
    if not experiment.needs:
        return None
    if data_dir is None:
        return f"needs {', '.join(experiment.needs)}: no data folder given (--data)"
    absent = [n for n in experiment.needs if not (Path(data_dir) / n).is_file()]
    if absent:
        return f"needs {', '.join(absent)}, not found in {data_dir}"
    return None


def _reason(exc, experiment, data_dir):
    """One line saying why an experiment failed.

    condyle's own errors say what is wrong, and for a bad file its path, line
    and column; anything else is named by its type. When the line does not
    name the experiment's data files, they are added, so that it always says
    where.
    """
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    if isinstance(exc, CondyleError):
        reason = text or type(exc).__name__
    else:
        reason = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    if experiment.needs and data_dir is not None and not any(
            n in reason for n in experiment.needs):
        files = ", ".join(str(Path(data_dir) / n) for n in experiment.needs)
        reason += f" (while reading {files})"
    return reason


def run_experiment(experiment, ctx, computed=None):
    """Run one experiment in its own ``try``; return its :class:`Outcome`.

    ``computed``: for an experiment with an ``aside``, the future of that aside run in
    another process (:func:`reproduce`'s), whose result or error is the experiment's
    own, and whose seconds count in its time; without it the aside runs here.
    """
    missing = _missing(experiment, ctx.data_dir)
    if missing:
        return Outcome(experiment, SKIPPED, missing)
    start = time.perf_counter()
    try:
        if experiment.aside is None:
            result = experiment.run(ctx)
        elif computed is None:
            result = experiment.run(ctx, experiment.aside(ctx.data_dir))
        else:
            value, seconds = computed.result()
            start = time.perf_counter() - seconds  # its time: the aside's, then the section's
            result = experiment.run(ctx, value)
        if not isinstance(result, Result):
            raise TypeError(f"experiment returned {type(result).__name__}, not Result")
    except Exception as exc:  # one experiment's failure must not stop the others
        details = "" if isinstance(exc, CondyleError) else "".join(
            traceback.format_exception(exc)[-TRACEBACK_LINES:])
        return Outcome(experiment, FAILED, _reason(exc, experiment, ctx.data_dir),
                       time.perf_counter() - start,
                       details=details)
    finally:
        _close_figures()
    return Outcome(experiment, OK, "", time.perf_counter() - start, result)


def _close_figures():
    # Figures are bare Figure objects (no pyplot), freed with their references;
    # clear pyplot's list too in case an experiment's library used it.
    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")


def reproduce(data_dir=None, out_dir="condyle-report", *, experiments=None, progress=False,
              log=None):
    """Run the paper's experiments and write the report.

    Parameters
    ----------
    data_dir : str or Path, optional
        Folder of the paper's recordings (``Data1.mat``, ``Circle.txt``,
        ``rectangular.txt``). Without it the experiments on recorded data are
        skipped and the simulations still run.
    out_dir : str or Path
        Output folder, created if needed: ``report.md``, ``report.html``,
        ``results.json`` and the figures (PNG).
    experiments : sequence of str or Experiment, optional
        Which experiments to run, by name (default all, in the paper's order).
    progress : bool
        Progress bars on stderr: one over the experiments and, inside, the
        long ones' own (the Leap Motion fits, the animation). For
        compatibility a callable is taken as ``log``.
    log : callable, optional
        Called with one line of text as each experiment starts and ends
        (the command line prints them on stderr).

    Returns
    -------
    ReproduceReport
        The outcomes and the files written; ``success`` is False when any
        experiment failed (the report is written all the same).

    Notes
    -----
    On two cores or more, the experiments with an ``aside`` (the hand's fits) are
    computed in a second process from the start, beside the others run here in order;
    each is written here in its turn, with the same numbers as run here (its kernels,
    its own, go through the same disk cache). On one core, or with nothing else to run,
    everything runs here.

    Raises
    ------
    CondyleError
        If ``data_dir`` is given but is not a folder, an experiment name is
        unknown, the list of experiments is empty, or the output folder cannot
        be created.
    Interrupted
        On Ctrl-C (a ``KeyboardInterrupt``), after writing the report of the
        experiments that finished (the others listed as not run).
    """
    start = time.perf_counter()
    if data_dir is not None:
        data_dir = Path(data_dir)
        if not data_dir.is_dir():
            raise CondyleError(f"--data {data_dir}: no such folder.")
    chosen = _choose(experiments, EXPERIMENTS)  # the module's at the call: tests narrow it
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CondyleError(f"-o {out_dir}: cannot create the folder ({exc.strerror}).") from None
    if callable(progress):  # the old meaning of `progress`: the lines
        progress, log = False, progress
    # The experiments' own bars (fits) at a terminal only; the run's bar (or log lines) below.
    ctx = Context(data_dir, out_dir, progress=progress is True)
    outcomes = []
    try:
        _run_all(chosen, ctx, outcomes, log, progress)
    except KeyboardInterrupt:
        # Keep what finished: the report lists the rest as not run, then the interrupt goes on.
        outcomes += [Outcome(e, SKIPPED, "not run: interrupted") for e in chosen[len(outcomes):]]
        report = _written(outcomes, out_dir, start, data_dir)
        raise Interrupted(report) from None
    return _written(outcomes, out_dir, start, data_dir)


def _run_all(chosen, ctx, outcomes, log, progress=False):
    """Run ``chosen`` in order into ``outcomes``: a line each (``log``), a bar over them.

    The asides are started first, in a second process (:func:`_start_asides`); each
    experiment's end is said in order, an aside's start as it starts.
    """
    with progress_bar(progress, len(chosen), desc="reproduce", unit="experiment") as bar:
        def say(line):
            if log is not None:
                with bar.external_write_mode(file=sys.stderr):  # the line above the bars
                    log(line)

        def tag(i):
            return f"[{i + 1}/{len(chosen)}] {chosen[i].name}"

        pool, beside = _start_asides(chosen, ctx)
        try:
            for i in beside:
                say(f"{tag(i)}: {chosen[i].title} ... (in a second process, beside the others)")
            for i, experiment in enumerate(chosen):
                bar.set_postfix_str(experiment.name)
                if i not in beside:
                    say(f"{tag(i)}: {experiment.title} ...")
                outcome = run_experiment(experiment, ctx, _alive(beside.get(i)))
                tail = f" ({outcome.reason})" if outcome.reason else ""
                say(f"{tag(i)}: {outcome.status} in {outcome.seconds:.1f} s{tail}")
                outcomes.append(outcome)
                bar.update(1)
        except BaseException:
            if pool is not None:
                pool.terminate()  # interrupted: the second process is killed, not waited for
            raise
        if pool is not None:
            pool.shutdown()


def _start_asides(chosen, ctx):
    """The asides of ``chosen`` started in a second process: ``(pool, {index: future})``.

    Only where that saves time: :data:`ASIDE_MIN_CORES` cores or more, and another
    experiment to run here meanwhile; one whose data is missing is not started (it is
    skipped). Otherwise, or if no process can start, ``(None, {})``: all run here.
    The process is :mod:`condyle.batch`'s pool's, which dies with this one; it compiles
    its own kernels into the disk cache this one uses (:mod:`condyle.kernels.cache`).
    """
    picks = [i for i, e in enumerate(chosen)
             if e.aside is not None and _missing(e, ctx.data_dir) is None]
    if not picks or len(picks) == len(chosen):
        return None, {}
    # lazy: condyle.batch's package loads its study runner; only for a run with an aside
    from ..batch.pool import WorkerPool, available_cores

    cores = available_cores()
    if cores < ASIDE_MIN_CORES:
        return None, {}
    pool = WorkerPool(max_workers=min(len(picks), cores - 1))
    try:
        beside = {i: pool.submit(_aside, chosen[i].aside, ctx.data_dir) for i in picks}
    except OSError:  # no process to be had: they run here
        pool.terminate()
        return None, {}
    return pool, beside


def _alive(computed):
    """``computed``, or None (run it here) when its process died before it was done.

    Killed, or never started: a script run as a file is imported again by a spawned
    process, and one without the ``if __name__ == "__main__":`` guard calls
    :func:`reproduce` there, which cannot start a process of its own then.
    """
    if computed is None or not isinstance(computed.exception(), cf.BrokenExecutor):
        return computed
    return None


def _aside(aside, data_dir):
    """In the second process: ``aside(data_dir)`` and its seconds.

    From then on Ctrl-C is the first process's to answer: at a terminal it reaches the
    whole process group, and the first process says the one line and kills this one,
    which must not answer it too (with a traceback, while it waits for work). A handler
    that does nothing, not ``SIG_IGN``: the processes this one starts (the hand fit's
    compiling beside it) do not inherit a handler, and still end at a Ctrl-C.
    An error that would not survive the way back (pickled: a
    :class:`~condyle.errors.DataFileError`'s arguments are not its message) comes back as
    a :class:`CondyleError` saying the same line.
    """
    signal.signal(signal.SIGINT, _unanswered)
    start = time.perf_counter()
    try:
        value = aside(data_dir)
    except Exception as exc:
        try:
            pickle.loads(pickle.dumps(exc))
        except Exception:
            text = str(exc) if isinstance(exc, CondyleError) else f"{type(exc).__name__}: {exc}"
            raise CondyleError(text) from None
        raise
    return value, time.perf_counter() - start


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`reproduce`; ``report`` holds the experiments that finished."""

    def __init__(self, report):
        super().__init__("interrupted")
        self.report = report


def _written(outcomes, out_dir, start, data_dir):
    report = ReproduceReport(tuple(outcomes), out_dir, {}, time.perf_counter() - start, data_dir)
    paths = write_report(report)
    return ReproduceReport(report.outcomes, out_dir, paths, time.perf_counter() - start,
                           data_dir)


def _choose(experiments, registry):
    if experiments is None:
        return list(registry)
    if isinstance(experiments, str | Experiment):
        experiments = [experiments]
    experiments = list(experiments)
    if not experiments:
        raise CondyleError("Expected at least one experiment; give none (None) to run them all.")
    by_name = {e.name: e for e in registry}
    chosen = []
    for item in experiments:
        if isinstance(item, Experiment):
            chosen.append(item)
        elif item in by_name:
            chosen.append(by_name[item])
        else:
            raise CondyleError(
                f"Unknown experiment {item!r}; expected one of {', '.join(by_name)}."
            )
    return chosen


def _unanswered(signum, frame):
    """The second process's SIGINT handler: the first process answers (see :func:`_aside`)."""
