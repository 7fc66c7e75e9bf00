"""The kinds of job a study runs, declared: their names, options, checks and what each needs.

Each kind is a :class:`JobSpec` in :data:`JOB_SPECS`: its options with their defaults
and checks, the kind of job it needs first (``track`` needs the subject's
``fit-finger``) and a line of what it does; :func:`diverged` tells a job's rows that are
not a result. What a study file may say and which jobs a study makes
(:mod:`condyle.batch.study`, :mod:`condyle.batch.graph`) is read from here; what a
worker runs for a kind, its run function, is :mod:`condyle.batch.jobs`' (a
:class:`~condyle.batch.jobs.JobKind`, the declaration and its run function, in
:data:`~condyle.batch.jobs.JOB_KINDS`), which the study reader and the job graph do not
depend on (``import condyle.batch`` still loads both: the runner needs the run functions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import CondyleError
from ..fit.hand_data import BACK_MARKERS, DIGIT_MARKERS
from ..geometry import LANDMARK_NAMES
from ..hand.points import HAND_FRAME_NAMES
from ..io.selection import parse_frames

__all__ = ["JOB_SPECS", "MAX_COUNT", "JobSpec", "Option", "diverged"]


@dataclass(frozen=True)
class Option:
    """One option of a job kind: its default and a check returning the cleaned value.

    ``check(value)`` raises ``ValueError`` with the expectation ("expected ...")
    when the value is wrong.
    """

    name: str
    default: object
    check: object
    doc: str


def _choice(*allowed):
    def check(value):
        if value not in allowed:
            raise ValueError(f"expected one of {', '.join(map(repr, allowed))}")
        return value
    return check


def _fraction(value):
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 <= value < 1:
        raise ValueError("expected a fraction in [0, 1)")
    return float(value)


def _positive_or_none(value):
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise ValueError("expected a positive number")
    return float(value)


#: The largest whole-number option (a step, a bound on evaluations, folds): beyond any
#: recording's frames, and small enough for every integer type the fits use.
MAX_COUNT = 10**9


def _count(minimum):
    def check(value):
        if (isinstance(value, bool) or not isinstance(value, int)
                or not minimum <= value <= MAX_COUNT):
            raise ValueError(f"expected a whole number in [{minimum}, {MAX_COUNT}]")
        return int(value)
    return check


def _frames(value):
    if value is None:
        return None

    if not isinstance(value, str):
        raise ValueError('expected "A:B" (1-based, inclusive)')
    try:
        parse_frames(value, 10**12)
    except CondyleError:
        raise ValueError('expected "A:B" (1-based, inclusive)') from None
    return value


def _markers(n, *more):
    def check(value):
        if (not isinstance(value, list) or len(value) not in (n, *more)
                or not all(isinstance(v, str) and v for v in value)):
            raise ValueError(f"expected a list of {n} marker names"
                             + "".join(f" or of {m}" for m in more))
        return tuple(value)
    return check


def _weight(value):
    if isinstance(value, bool) or not isinstance(value, int | float) or value < 0:
        raise ValueError("expected a number >= 0")
    return float(value)


_FRAMES_DOC = 'frames "A:B" to use, 1-based and inclusive (default all)'
_STEP_DOC = "use every STEP-th of those frames (default 1)"
_COMMON = (
    Option("frames", None, _frames, _FRAMES_DOC),
    Option("step", 1, _count(1), _STEP_DOC),
)
_LANDMARKS = Option("landmarks", LANDMARK_NAMES, _markers(5),
                    "the recording's names of metacarpal base, MCP, PIP, DIP and tip")
_REGISTRATION = Option("registration", "per-frame-plane",
                       _choice("rigid", "per-frame", "per-frame-plane"),
                       "how the recording is put into the finger's frame")


def _hand_markers(value):
    if (not isinstance(value, dict) or not value
            or not all(isinstance(k, str) and k and v in HAND_FRAME_NAMES and v != "hand"
                       for k, v in value.items())):
        raise ValueError('expected a table of marker name = "digit:segment" '
                         '(e.g. index_tip = "index:distal")')
    return dict(value)


def _back_markers(value):
    if (not isinstance(value, list) or len(value) < 3 or len(set(value)) != len(value)
            or not all(isinstance(v, str) and v for v in value)):
        raise ValueError("expected a list of at least 3 distinct marker names")
    return tuple(value)


@dataclass(frozen=True)
class JobSpec:
    """A kind of job, declared: its options, the kind it needs first, what it does."""

    name: str
    options: tuple
    needs: str | None = None
    doc: str = ""

    def defaults(self):
        """The options' defaults by name."""
        return {o.name: o.default for o in self.options}


#: The job kinds' declarations by name, in the order a study lists them.
JOB_SPECS = {
    "fit-finger": JobSpec(
        "fit-finger",
        (_LANDMARKS, *_COMMON, _REGISTRATION,
         Option("model", "elliptic", _choice("elliptic", "circular", "both"),
                "joint model; 'both' fits (and tracks with) each"),
         Option("holdout", 0.2, _fraction, "fraction of frames held out, contiguous blocks"),
         Option("length_tolerance", None, _positive_or_none,
                "leave out frames whose bones are off the median by more than this fraction"),
         Option("prior_weight", 1.0, _weight, "weight of the shape priors, mm"),
         Option("max_nfev", 200, _count(1), "bound on residual evaluations")),
        doc="a finger fitted to each recording; the subject's calibration fit is its model",
    ),
    "track": JobSpec(
        "track",
        (_LANDMARKS, *_COMMON, _REGISTRATION),
        needs="fit-finger",
        doc="each recording's fingertip path solved with the subject's fitted finger",
    ),
    "fit-joint": JobSpec(
        "fit-joint",
        (*_COMMON,
         Option("markers", ("dip", "tip"), _markers(2, 3),
                "PROXIMAL and DISTAL markers: the joint's trajectory is DISTAL - PROXIMAL; "
                "or BONE, JOINT and DISTAL: DISTAL - JOINT in the frame of the bone "
                "BONE -> JOINT (a hand that moves)"),
         Option("plane", "fit", _choice("fit", "xy", "xz", "yz"),
                "the points' best-fit plane or two coordinates (two markers)"),
         Option("method", "geometric", _choice("geometric", "metric"),
                "fit method (the centre is fitted)"),
         Option("rotated", False, _choice(False, True), "fit the ellipse's rotation too"),
         Option("cv", 5, _count(2), "folds of the cross-validation (held-out rms)")),
        doc="circle and ellipse fits of one joint, cross-validated",
    ),
    "fit-hand": JobSpec(
        "fit-hand",
        (*_COMMON,
         Option("model", "elliptic", _choice("elliptic", "circular", "both"),
                "joint model of the starting hand; 'both' fits each"),
         Option("holdout", 0.2, _fraction, "fraction of frames held out, contiguous blocks"),
         Option("markers", DIGIT_MARKERS, _hand_markers,
                'the skin markers: a table of name = "digit:segment", the frame each is '
                "fixed in (default the fitter's: a nail and a middle marker per digit)"),
         Option("back", BACK_MARKERS, _back_markers,
                "at least three back-of-hand markers, rigid on the palm")),
        doc="a whole hand fitted to each recording's markers; its output the hand (TOML)",
    ),
}


def _has_holdout(kind, options):
    """Whether the kind's rows carry a held-out rms with these options (track: never)."""
    return kind == "fit-joint" or (kind != "track" and options.get("holdout", 0) > 0)


def diverged(kind, options, rows):
    """Why a job's rows are not a result (a number that must be finite is not), or "".

    Examples
    --------
    >>> diverged("fit-finger", {"holdout": 0.2}, [{"model": "circular", "rms_mm": 0.1,
    ...                                            "holdout_rms_mm": float("inf")}])
    'diverged: holdout_rms_mm is inf (circular)'
    >>> diverged("track", {}, [{"model": "", "rms_mm": 0.1, "holdout_rms_mm": float("nan")}])
    ''
    """
    for row in rows:
        for name in ("rms_mm", "holdout_rms_mm"):
            value = row.get(name)
            value = math.nan if value is None else float(value)
            if math.isinf(value) or (math.isnan(value) and (
                    name == "rms_mm" or _has_holdout(kind, options))):
                model = f" ({row['model']})" if row.get("model") else ""
                return f"diverged: {name} is {value}{model}"
    return ""
