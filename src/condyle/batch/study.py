"""The study file: subjects, their recordings, what to do with them, the options.

A study is a small TOML file::

    output = "results"                 # the output folder, relative to this file
    jobs = ["fit-finger", "track"]     # what to do with every recording
    timeout = "10m"                    # optional: a job running longer is ended, failed

    [fit-finger]                       # options of a job kind, for every subject
    frames = "1:3000"
    step = 4
    length_tolerance = 0.005

    [[subjects]]
    name = "s01"
    recordings = ["s01/*.txt"]         # globs, relative to this file
    calibration = "s01/Circle.txt"     # the recording the subject's finger is fitted to
    jobs = ["fit-finger", "track", "fit-joint"]   # optional: this subject's own list

    [subjects.fit-finger]              # optional: this subject's own options
    registration = "per-frame"

A whole-hand fit of marker recordings (``fit-hand``, its output the fitted
hand as TOML) names its markers, or takes the fitter's defaults::

    jobs = ["fit-hand"]

    [fit-hand]
    frames = "1:600"
    model = "both"                     # elliptic, circular or both
    holdout = 0.2
    back = ["hand_top", "hand_left", "hand_right"]

    [fit-hand.markers]                 # replaces the defaults: marker = the frame it is fixed in
    index_tip = "index:distal"
    index_middle = "index:intermediate"

The job kinds and their options are those of :data:`condyle.batch.JOB_KINDS`.
Every recording gets each of the subject's jobs; ``track`` uses the finger
fitted to the subject's calibration recording (by default its first
recording, in sorted order). :func:`load_study` checks everything at once and
raises one :class:`~condyle.CondyleError` whose lines each name the file and
the key at fault.

``timeout`` bounds each job's wall-clock time: seconds (``90``, ``2.5``) or
a string of hours, minutes and seconds (``"10m"``, ``"1h30m"``, ``"45s"``),
:data:`DEFAULT_TIMEOUT_S` by default, at most :data:`MAX_TIMEOUT_S`. A job
past it is ended and recorded as failed, naming the job and the limit; the
study goes on, and a re-run tries the job again
(:mod:`condyle.batch.schedule`).
"""

from __future__ import annotations

import contextlib
import difflib
import os
import re
import stat
import sys
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import CondyleError
from .kinds import JOB_SPECS
from .walk import glob_files

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["DEFAULT_JOBS", "DEFAULT_TIMEOUT_S", "FAULT_SEPARATOR", "MAX_RECORDINGS",
           "MAX_STUDY_BYTES", "MAX_TIMEOUT_S", "Study", "Subject", "load_study", "parse_timeout"]

#: What a study does when it names no ``jobs``.
DEFAULT_JOBS = ("fit-finger", "track")
_STUDY_KEYS = {"output", "jobs", "subjects", "timeout", *JOB_SPECS}
#: Seconds a job may run when the study names no ``timeout``: well past any fit of a
#: recording (seconds to minutes), short enough that a hung job does not hold a study a day.
DEFAULT_TIMEOUT_S = 3600.0
#: The longest ``timeout``, seconds (a week).
MAX_TIMEOUT_S = 7 * 24 * 3600.0
_DURATION = re.compile(r"(?:(\d+(?:\.\d+)?)h)?(?:(\d+(?:\.\d+)?)m)?(?:(\d+(?:\.\d+)?)s)?")
_SUBJECT_KEYS = {"name", "recordings", "calibration", "jobs", *JOB_SPECS}
#: Bytes a study file may have (a study of thousands of subjects is well under this).
MAX_STUDY_BYTES = 8 << 20
#: Recordings a study may name over all its subjects (see also graph.MAX_JOBS).
MAX_RECORDINGS = 100_000
_MAX_NAME = 200  # characters of a subject's name: a folder's name, with room for the files
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


@dataclass(frozen=True)
class Subject:
    """One subject: its recordings (absolute paths, sorted), its jobs and options.

    ``options`` maps each job kind to its checked options (the study's,
    overridden by the subject's own).
    """

    name: str
    recordings: tuple
    calibration: Path
    jobs: tuple
    options: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Study:
    """A checked study: its file, output folder and subjects."""

    path: Path
    output: Path
    subjects: tuple
    timeout_s: float = DEFAULT_TIMEOUT_S

    @property
    def n_recordings(self):
        """Recordings over all subjects."""
        return sum(len(s.recordings) for s in self.subjects)


#: Between the faults of a study file in its one-line error.
FAULT_SEPARATOR = "; "


class _Errors:
    """Collects every fault, each naming the file and the key.

    They are raised together as one line (errors are one line, see
    :class:`~condyle.CondyleError`), separated by ``"; "``.
    """

    def __init__(self, path):
        self.path = path
        self.lines = []

    def add(self, key, message):
        self.lines.append(f"{self.path}: {key}: {message}")

    def unknown(self, key, known, text, where=None):
        """An unknown key: its line in the file and the nearest known one."""
        name = key.rsplit(".", 1)[-1]
        line = _line_of(text, name)
        near = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.6)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        on = f" on line {line}" if line else ""
        self.add(where or key, f"unknown key{on}{hint} (known: {', '.join(sorted(known))})")

    def raise_any(self):
        if self.lines:
            raise CondyleError(FAULT_SEPARATOR.join(self.lines))


def _absolute(path):
    """An absolute, normalised path; symbolic links kept, so that names stay as written."""
    return Path(os.path.abspath(path))


def _file_in_the_way(folder):
    """The file (not a folder) at ``folder`` or at the nearest of its parents that exists."""
    for path in (folder, *folder.parents):
        with contextlib.suppress(OSError):
            if os.path.exists(path):
                return None if os.path.isdir(path) else path
    return None


def _line_of(text, key):
    """The first line (1-based) where ``key`` is written as a key or a table name, or None."""
    quoted = re.escape(key)
    pattern = re.compile(rf"^\s*(?:\[\[?\s*(?:[^\]]*\.)?)?[\"']?{quoted}[\"']?\s*(?:=|\]|\.)",
                         re.MULTILINE)
    match = pattern.search(text)
    return text.count("\n", 0, match.start()) + 1 if match else None


def _read_toml(path):
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise CondyleError(f"{path}: no such study file.") from None
    except OSError as exc:
        raise CondyleError(f"{path}: cannot read the study file ({exc.strerror}).") from None
    if not stat.S_ISREG(st.st_mode):  # a FIFO would wait for a writer, a device forever
        raise CondyleError(f"{path}: not a regular file (a folder, FIFO or device); expected "
                           "a study file (TOML).")
    if st.st_size > MAX_STUDY_BYTES:
        raise CondyleError(f"{path}: {st.st_size} bytes, more than a study file may have "
                           f"({MAX_STUDY_BYTES}).")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CondyleError(f"{path}: no such study file.") from None
    except UnicodeDecodeError:
        raise CondyleError(f"{path}: not a text (TOML) file.") from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        # Its position, also at the end: "(at end of document)" says no line and column.
        end = f"line {text.count(chr(10)) + 1}, column {len(text.rsplit(chr(10), 1)[-1]) + 1}"
        message = str(exc).replace("(at end of document)", f"(at end of document, {end})")
        raise CondyleError(f"{path}: not valid TOML: {message}") from None
    except RecursionError:  # arrays or tables nested thousands deep
        raise CondyleError(f"{path}: not valid TOML: nested too deeply.") from None


def _check_options(kind, table, base, errors, where, text=""):
    """The options of one job kind: ``base`` overridden by ``table``, checked."""
    spec = {o.name: o for o in JOB_SPECS[kind].options}
    out = dict(base)
    if not isinstance(table, dict):
        errors.add(where, f"expected a table of {kind} options")
        return out
    for key, value in table.items():
        if key not in spec:
            line = _line_of(text, key)
            near = difflib.get_close_matches(key, list(spec), n=1, cutoff=0.6)
            errors.add(f"{where}.{key}", "unknown option" + (f" on line {line}" if line else "")
                       + (f"; did you mean {near[0]!r}?" if near else "")
                       + f" (known: {', '.join(spec)})")
            continue
        try:
            out[key] = spec[key].check(value)
        except ValueError as exc:
            errors.add(f"{where}.{key}", f"{exc}, got {value!r}")
    return out


def parse_timeout(value):
    """A study's ``timeout`` in seconds: a number, or hours, minutes, seconds (``"1h30m"``).

    Raises
    ------
    ValueError
        The expectation, when ``value`` is no duration in (0, :data:`MAX_TIMEOUT_S`].

    Examples
    --------
    >>> parse_timeout("10m"), parse_timeout("1h30m"), parse_timeout(2.5), parse_timeout("45s")
    (600.0, 5400.0, 2.5, 45.0)
    """
    seconds = None
    if isinstance(value, int | float) and not isinstance(value, bool):
        # An int past the float range too: clipped into the range refused below.
        seconds = float(min(max(value, -1), 2 * MAX_TIMEOUT_S))
    elif isinstance(value, str):
        match = _DURATION.fullmatch(value.strip().replace(" ", ""))
        if match and any(match.groups()):
            h, m, s = (float(g or 0) for g in match.groups())
            seconds = 3600 * h + 60 * m + s
    if seconds is None or not 0 < seconds <= MAX_TIMEOUT_S:  # NaN fails too
        raise ValueError(f'expected seconds in (0, {MAX_TIMEOUT_S:g}] or a duration like "10m" '
                         'or "1h30m"')
    return seconds


def _check_jobs(value, errors, where):
    if (not isinstance(value, list) or not value
            or not all(isinstance(v, str) for v in value)):
        errors.add(where, f"expected a list of job kinds ({', '.join(JOB_SPECS)}), got {value!r}")
        return DEFAULT_JOBS
    unknown = [v for v in value if v not in JOB_SPECS]
    if unknown:
        errors.add(where, f"unknown job kind {unknown[0]!r} (known: {', '.join(JOB_SPECS)})")
    jobs = tuple(v for v in JOB_SPECS if v in value)  # the kinds' own order: fits first
    for kind in jobs:
        need = JOB_SPECS[kind].needs
        if need and need not in jobs:
            errors.add(where, f"{kind!r} needs {need!r} in the same list")
    return jobs


def _recordings(patterns, root, output, errors, where):
    if isinstance(patterns, str):
        patterns = [patterns]
    if not isinstance(patterns, list) or not patterns or not all(
            isinstance(p, str) and p for p in patterns):
        errors.add(where, f"expected a list of globs relative to the study file, got {patterns!r}")
        return ()
    found, seen = [], set()
    for k, pattern in enumerate(patterns):
        try:
            # The study's own outputs are never its recordings (a glob like **/*.csv).
            hits = [h for h in glob_files(pattern, root) if not h.is_relative_to(output)]
        except ValueError as exc:
            errors.add(f"{where}[{k}]", f"{pattern!r} {exc}")
            continue
        if not hits:
            errors.add(f"{where}[{k}]", f"{pattern!r} matches no file under {root}")
        found += [h for h in hits if h not in seen]
        seen.update(hits)
        if len(found) > MAX_RECORDINGS:
            break
    return tuple(found)


def _subject(k, table, root, output, study_jobs, study_options, names, errors, text=""):
    where = f"subjects[{k}]"
    if not isinstance(table, dict):
        errors.add(where, "expected a table ([[subjects]])")
        return None
    for key in sorted(set(table) - _SUBJECT_KEYS):
        errors.unknown(key, _SUBJECT_KEYS, text, f"{where}.{key}")
    name = table.get("name")
    if (not isinstance(name, str) or not name.strip() or "/" in name or name.startswith(".")
            or _CONTROL.search(name) or len(name) > _MAX_NAME):
        errors.add(f"{where}.name", "expected a name (no '/' or control characters, not "
                                    f"hidden, at most {_MAX_NAME} characters), got {name!r}")
        name = f"subject{k + 1}"
    elif name in names:
        errors.add(f"{where}.name", f"{name!r} is already a subject's name")
    names.add(name)
    if "recordings" not in table:
        errors.add(f"{where}.recordings", "missing: the subject's recordings (globs)")
    recordings = _recordings(table.get("recordings", []), root, output, errors,
                             f"{where}.recordings")
    jobs = (_check_jobs(table["jobs"], errors, f"{where}.jobs") if "jobs" in table
            else study_jobs)
    options = {kind: _check_options(kind, table.get(kind, {}), study_options[kind], errors,
                                    f"{where}.{kind}", text) for kind in JOB_SPECS}
    calibration = recordings[0] if recordings else None
    if "calibration" in table:
        value = table["calibration"]
        path = (_absolute(root / value) if isinstance(value, str) and "\0" not in value
                else None)
        if path is None or path not in recordings:
            errors.add(f"{where}.calibration",
                       f"expected one of the subject's recordings, got {value!r}")
        else:
            calibration = path
    return Subject(name, recordings, calibration, jobs, options)


def load_study(path):
    """Read and check a study file.

    Parameters
    ----------
    path : str or Path
        The TOML file; globs and the output folder are relative to it.

    Returns
    -------
    Study

    Raises
    ------
    CondyleError
        One line listing every fault (joined by :data:`FAULT_SEPARATOR`),
        each naming the file and the key, e.g.
        ``study.toml: subjects[0].recordings[0]: 's1/*.txt' matches no file under /data``.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (root / "a.txt").write_text("0 " * 15)
    >>> text = '[[subjects]]\\nname = "s1"\\nrecordings = ["*.txt"]\\n'
    >>> _ = (root / "study.toml").write_text(text)
    >>> study = load_study(root / "study.toml")
    >>> study.subjects[0].jobs, study.output.name
    (('fit-finger', 'track'), 'batch-output')
    >>> _ = (root / "bad.toml").write_text('jobs = ["fly"]\\n[fit-finger]\\nholdout = 2\\n')
    >>> try:
    ...     load_study(root / "bad.toml")
    ... except CondyleError as error:
    ...     for fault in str(error).split(FAULT_SEPARATOR + str(root)):
    ...         print(fault.split(": ", 1)[1])
    jobs: unknown job kind 'fly' (known: ...)
    fit-finger.holdout: expected a fraction in [0, 1), got 2
    subjects: missing: at least one [[subjects]] table
    """
    if isinstance(path, str) and "\0" in path:
        raise CondyleError(f"{path!r}: a NUL character in the study file's name.")
    path = _absolute(path)
    data, text = _read_toml(path)
    root = path.parent
    errors = _Errors(path)
    for key in sorted(set(data) - _STUDY_KEYS):
        errors.unknown(key, _STUDY_KEYS, text)
    jobs = _check_jobs(data["jobs"], errors, "jobs") if "jobs" in data else DEFAULT_JOBS
    options = {kind: _check_options(kind, data.get(kind, {}), JOB_SPECS[kind].defaults(),
                                    errors, kind, text) for kind in JOB_SPECS}
    output = data.get("output", "batch-output")
    if not isinstance(output, str) or not output.strip() or _CONTROL.search(output):
        errors.add("output", f"expected a folder name, got {output!r}")
        output = "batch-output"
    output = _absolute(root / output)
    blocked = _file_in_the_way(output)
    if blocked is not None:
        errors.add("output", f"{blocked} is a file, not a folder; name a folder for the "
                             "study's outputs")
    timeout = data.get("timeout", DEFAULT_TIMEOUT_S)
    try:
        timeout = parse_timeout(timeout)
    except ValueError as exc:
        errors.add("timeout", f"{exc}, got {timeout!r}")
        timeout = DEFAULT_TIMEOUT_S
    subjects, names = [], set()
    tables = data.get("subjects", [])
    if not isinstance(tables, list) or not tables:
        errors.add("subjects", "missing: at least one [[subjects]] table")
        tables = []
    n_recordings = 0
    for k, table in enumerate(tables):
        subject = _subject(k, table, root, output, jobs, options, names, errors, text)
        if subject is not None:
            subjects.append(subject)
            n_recordings += len(subject.recordings)
        if n_recordings > MAX_RECORDINGS:
            errors.add("subjects", f"more than {MAX_RECORDINGS} recordings; narrow the globs or "
                                   "split the study")
            break
    errors.raise_any()
    return Study(path, output, tuple(subjects), timeout)
