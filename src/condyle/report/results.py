"""What the report is made of: experiments, their results and outcomes, the table's rows.

An experiment is a function ``run(ctx) -> Result`` registered as an
:class:`Experiment` with the data files it needs; it gets a :class:`Context`
and returns a :class:`Result` (a paragraph, :class:`Row` s of the table of
published numbers, figures and numbers for ``results.json``). How it went is
an :class:`Outcome`; the whole run a :class:`ReproduceReport`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from .. import results as _protocol

__all__ = [
    "ROUND_OFF",
    "Context",
    "Experiment",
    "Outcome",
    "ReproduceReport",
    "Result",
    "Row",
]

#: Status words of an experiment.
OK, FAILED, SKIPPED = "ok", "failed", "skipped"


#: Numbers at most this large are round-off (a solver's exact zero), shown as "< 1e-09".
ROUND_OFF = 1e-9


@dataclass(frozen=True)
class Row:
    """One line of the table of published numbers.

    Parameters
    ----------
    quantity : str
        What is measured, e.g. "heart: largest fingertip error, PCL".
    paper : str
        The paper's number exactly as it prints it (or what it says instead).
    ours_paper : float or None
        condyle running the paper's procedure.
    ours_better : float or None
        condyle's better procedure.
    unit : str
        Unit of the two numbers ("mm", "", "%").
    procedure : str
        Short names of the two procedures, "paper's / better".
    fmt : str
        Format of the numbers (``".3g"``, ``".4f"``...); the difference is
        printed to the last digit the numbers show, "0" when it rounds away.
    lower_is_better : bool
        Whether a smaller number is the better result (an error), or a larger
        one (a count of points solved).
    note_if_worse : str
        Why condyle's better procedure can come out worse on this measure
        (e.g. it keeps the joint limits the paper ignores); shown beside the
        difference when it does.
    resolution : float
        Numbers at most this large are round-off, shown as "< resolution".

    Examples
    --------
    >>> Row("error", "0.5 mm", 3.71, 5.69, unit="mm", note_if_worse="limits").cells()
    ('0.5 mm', '3.71 mm', '5.69 mm', '+1.98 mm')
    >>> Row("error", "-", 3e-14, 1e-12, unit="mm").cells()[1:]
    ('< 1e-09 mm', '< 1e-09 mm', '0')
    >>> Row("n", "-", 361.0, 258.0, fmt=".0f", lower_is_better=False, note_if_worse="x").note
    'x'
    """

    quantity: str
    paper: str
    ours_paper: float | None
    ours_better: float | None
    unit: str = ""
    procedure: str = ""
    fmt: str = ".3g"
    lower_is_better: bool = True
    note_if_worse: str = ""
    resolution: float = ROUND_OFF

    def _missing(self, value):
        return value is None or (isinstance(value, float) and math.isnan(value))

    def _format(self, value):
        if self._missing(value):
            return "\u2014"
        if abs(value) <= self.resolution:
            text = f"< {self.resolution:g}"
        else:
            text = format(value, self.fmt)
        return f"{text} {self.unit}" if self.unit else text

    def _step(self):
        """The last digit the two numbers show: the difference's precision."""
        kind, digits = self.fmt[-1], int(self.fmt.strip(".")[:-1] or 6)
        if kind == "f":
            return 10.0 ** -digits
        big = max(abs(self.ours_paper), abs(self.ours_better), self.resolution)
        return 10.0 ** (math.floor(math.log10(big)) - digits + 1)

    def difference(self):
        """Better minus paper's procedure, rounded to the numbers' precision (None if unknown)."""
        a, b = self.ours_paper, self.ours_better
        if self._missing(a) or self._missing(b):
            return None
        if abs(a) <= self.resolution and abs(b) <= self.resolution:
            return 0.0  # both round-off: no difference to speak of
        step = self._step()
        return round((b - a) / step) * step

    @property
    def worse(self):
        """Whether condyle's better procedure comes out worse on this measure."""
        d = self.difference()
        return bool(d) and (d > 0) == self.lower_is_better

    @property
    def note(self):
        """Why the better procedure is worse here ("" when it is not)."""
        return self.note_if_worse if self.worse else ""

    def cells(self):
        """The row's formatted cells: paper, paper's procedure, better, difference."""
        d = self.difference()
        if d is None:
            diff = "\u2014"
        elif d == 0:
            diff = "0"
        else:
            # As many significant digits as reach the numbers' last digit.
            digits = math.floor(math.log10(abs(d))) - round(math.log10(self._step())) + 1
            text = f"{d:+.{max(digits, 1)}g}"
            diff = f"{text} {self.unit}" if self.unit else text
        return (self.paper, self._format(self.ours_paper), self._format(self.ours_better), diff)


@dataclass(frozen=True)
class Result(_protocol.Result):
    """What an experiment returns: table rows, a paragraph, figures and numbers.

    ``figures`` are ``(path, caption)`` pairs of files written into the output
    folder (use :meth:`Context.save`); ``numbers`` go to ``results.json``. An
    experiment that fails raises: a result is a ``success``, its ``message`` the
    paragraph.
    """

    paragraph: str
    rows: tuple = ()
    figures: tuple = ()
    numbers: dict = field(default_factory=dict)

    success = True

    @property
    def message(self):
        return self.paragraph


@dataclass(frozen=True)
class Experiment:
    """A registered experiment.

    Parameters
    ----------
    name : str
        Short identifier (``ik_heart``), used in file names and progress lines.
    title : str
        Heading in the report, with the paper's figure number.
    run : callable
        ``run(ctx) -> Result``.
    needs : tuple of str
        Data files it reads from the data folder (none: a simulation).
    label : str
        A few words for the table's first column (default: the title).
    aside : callable, optional
        The experiment's computing alone, ``aside(data_dir) -> computed``: a module-level
        function that writes nothing and returns something picklable, so that the runner
        may call it in a second process beside the other experiments
        (:func:`condyle.report.runner.reproduce`). With it, ``run(ctx, computed)`` writes
        the section from what it returned; without it (most), ``run(ctx)`` does both.
    """

    name: str
    title: str
    run: Callable
    needs: tuple = ()
    label: str = ""
    aside: Callable | None = None


@dataclass(frozen=True)
class Outcome(_protocol.Result):
    """How one experiment went: ``status`` is ok, failed or skipped, with the reason."""

    experiment: Experiment
    status: str
    reason: str = ""
    seconds: float = 0.0
    result: Result | None = None
    details: str = ""

    @property
    def name(self):
        return self.experiment.name

    @property
    def success(self):
        """True unless the experiment failed (a skipped one did not fail)."""
        return self.status != FAILED

    @property
    def message(self):
        return f"{self.name}: {self.status}" + (f" ({self.reason})" if self.reason else "")

    def to_dict(self):
        """The experiment's name, status, reason, seconds and numbers."""
        return {"name": self.name, "status": self.status, "reason": self.reason,
                "seconds": self.seconds,
                "numbers": None if self.result is None else self.result.numbers}


@dataclass(frozen=True)
class ReproduceReport(_protocol.Result):
    """The result of :func:`reproduce`.

    Attributes
    ----------
    outcomes : tuple of Outcome
        One per experiment, in order.
    out_dir : Path
        The folder holding the report and figures.
    paths : dict
        ``"md"``, ``"html"`` and ``"json"`` -> the files written.
    seconds : float
        Wall time of the whole run.
    data_dir : Path or None
        The data folder used.
    """

    outcomes: tuple
    out_dir: Path
    paths: dict
    seconds: float
    data_dir: Path | None

    @property
    def failed(self):
        return tuple(o for o in self.outcomes if o.status == FAILED)

    @property
    def skipped(self):
        return tuple(o for o in self.outcomes if o.status == SKIPPED)

    @property
    def success(self):
        """True when no experiment failed (skipped ones do not count against it)."""
        return not self.failed

    @property
    def message(self):
        n = len(self.outcomes)
        ok = n - len(self.failed) - len(self.skipped)
        parts = [f"{ok} of {n} experiments ran"]
        if self.failed:
            parts.append(f"{len(self.failed)} failed ({', '.join(o.name for o in self.failed)})")
        if self.skipped:
            parts.append(f"{len(self.skipped)} skipped "
                         f"({', '.join(o.name for o in self.skipped)})")
        return "; ".join(parts) + f", in {self.seconds:.1f} s."


@dataclass
class Context:
    """What an experiment gets: where the data is, where to write, and shared state.

    ``cache`` lets experiments share expensive intermediates (a workspace
    cloud) within one run.
    """

    data_dir: Path | None
    out_dir: Path
    cache: dict = field(default_factory=dict)
    #: Whether the long experiments draw their own progress bars (``reproduce(progress=)``).
    progress: bool = False

    def data(self, name):
        """Path of a data file (its presence was checked before the run)."""
        return Path(self.data_dir) / name

    def save(self, fig, name, caption):
        """Save a figure as ``name`` (.png) in the output folder; return ``(path, caption)``."""
        # lazy: the package condyle.plot (run first) loads its 10 figure modules
        from ..plot.figure import save_figure

        path = save_figure(fig, self.out_dir / name)
        return (path, caption)

    def cached(self, key, make):
        """``make()`` once per run, then the same object."""
        if key not in self.cache:
            self.cache[key] = make()
        return self.cache[key]
