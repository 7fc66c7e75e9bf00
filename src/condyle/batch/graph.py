"""The job graph of a study: one job per recording and kind (and model), keyed by content.

Each job's key is a hash of what decides its result: the kind, the options,
the recording's bytes (SHA-256), condyle's version and the key of the job it
needs (a tracking job's key changes when its subject's fit does). A job whose record in the
output folder carries the same key, and whose output files are there with
the hashes the record lists, is complete: a re-run skips it.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

from .._version import __version__
from ..errors import CondyleError
from .hashes import file_hash
from .kinds import JOB_SPECS

__all__ = ["MAX_JOBS", "RECORD_VERSION", "Job", "build_jobs", "file_hash", "is_complete",
           "read_record"]

#: Bumped when the records or the meaning of a job's numbers change: every job runs again.
RECORD_VERSION = 2  # 2: the status "diverged"
#: Jobs a study may have: past this, a study is refused before any file is read (a glob
#: gone wrong, not a lab's study; split a larger one).
MAX_JOBS = 200_000


@dataclass(frozen=True)
class Job:
    """One job of a study.

    Attributes
    ----------
    id : str
        ``subject/recording/kind`` (and ``.model`` for finger and hand jobs), unique.
    kind, subject : str
        The job kind (:data:`~condyle.batch.JOB_KINDS`) and the subject's name.
    recording : Path
        The recording, absolute.
    name : str
        The recording as the table names it: relative to the study file.
    model : str
        The joint model of a finger or hand job (``elliptic``, ``circular``), else "".
    options : dict
        The kind's checked options (a finger job's ``model`` one model).
    needs : str or None
        The id of the job that must finish first.
    key : str
        Hash of kind, options, the recording's bytes and the needed job's key.
    record : Path
        Where the job's record (JSON) goes.
    outputs : dict
        Output files by role (``finger``, ``hand``, ``table``), paths.
    """

    id: str
    kind: str
    subject: str
    recording: Path
    name: str
    model: str
    options: dict
    needs: str | None
    key: str
    record: Path
    outputs: dict


def _plain(value):
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    return value


def _key(kind, options, digest, upstream):
    text = json.dumps({"version": RECORD_VERSION, "condyle": __version__, "kind": kind,
                       "options": _plain(options), "input": digest, "needs": upstream},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _relative(path, root):
    """The path relative to the study's folder (with ``..`` where it lies outside)."""
    text, base = os.fspath(path), os.fspath(root).rstrip(os.sep) + os.sep
    if os.sep == "/" and text.startswith(base):  # the usual case, without relpath's work
        return text[len(base):]
    try:
        return Path(os.path.relpath(path, root)).as_posix()
    except ValueError:  # pragma: no cover - another drive (Windows)
        return path.as_posix()


def _models(kind, options):
    if "model" not in options:
        return [None]
    return ["elliptic", "circular"] if options["model"] == "both" else [options["model"]]


def count_jobs(study):
    """The jobs a study has, without reading a file."""
    n = 0
    for subject in study.subjects:
        for kind in subject.jobs:
            spec = JOB_SPECS[kind]
            models = _models(kind, subject.options.get(spec.needs, subject.options[kind]))
            n += len(subject.recordings) * len(models)
    return n


def build_jobs(study, hash=file_hash):
    """Every job of a study, a job always after the one it needs.

    Parameters
    ----------
    study : Study
    hash : callable, optional
        ``hash(path)``: a file's SHA-256, hex (default :func:`file_hash`; the
        runner's remembers unchanged files, :class:`~condyle.batch.hashes.FileHashes`).

    Returns
    -------
    list of Job

    Raises
    ------
    CondyleError
        More than :data:`MAX_JOBS` jobs.
    """
    n = count_jobs(study)
    if n > MAX_JOBS:
        raise CondyleError(f"{study.path}: {n} jobs, more than the {MAX_JOBS} a study may have; "
                           "narrow its globs or split it into several studies.")
    root = study.path.parent
    digests, jobs, ids, taken, names = {}, [], {}, {}, {}
    for k, subject in enumerate(study.subjects):
        folder = study.output / "subjects" / subject.name
        cal = _relative(subject.calibration, root) if subject.calibration else None
        for kind in subject.jobs:  # the kinds' order: what a kind needs comes first
            spec = JOB_SPECS[kind]
            for recording in subject.recordings:
                if recording not in digests:
                    digests[recording] = hash(recording)
                    names[recording] = _relative(recording, root)
                name = names[recording]
                stem = "_".join(p for p in name.split("/") if p not in ("", ".", ".."))
                base = subject.options[kind]
                models = _models(kind, subject.options.get(spec.needs, base))
                for model in models:
                    options = dict(base)
                    suffix = f".{model}" if model else ""
                    if model and "model" in options:
                        options["model"] = model
                    upstream = None
                    if spec.needs:
                        upstream = f"{subject.name}/{cal}/{spec.needs}{suffix}"
                    job_id = f"{subject.name}/{name}/{kind}{suffix}"
                    record = folder / f"{stem}.{kind}{suffix}.json"
                    if record in taken:
                        raise CondyleError(
                            f"{study.path}: subjects[{k}] ({subject.name}): the recordings "
                            f"{taken[record]} and {name} would share the output name {stem}; "
                            "rename one.")
                    taken[record] = name
                    outputs = {}
                    if kind == "fit-finger":
                        outputs["finger"] = folder / f"{stem}{suffix}.finger.toml"
                    elif kind == "fit-hand":
                        outputs["hand"] = folder / f"{stem}{suffix}.hand.toml"
                    elif kind == "track":
                        outputs["table"] = folder / f"{stem}{suffix}.track.csv"
                    key = _key(kind, options, digests[recording],
                               ids[upstream].key if upstream else None)
                    job = Job(job_id, kind, subject.name, recording, name, model or "",
                              options, upstream, key, record, outputs)
                    ids[job_id] = job
                    jobs.append(job)
    return jobs


def read_record(job):
    """The job's record as written by the runner, or None when absent or unreadable."""
    try:
        return json.loads(job.record.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def is_complete(job, record, hash=file_hash):
    """Whether ``record`` is this job's, final, with its outputs there and unchanged."""
    if not record or record.get("key") != job.key or not record.get("final"):
        return False
    for role, digest in record.get("outputs", {}).items():
        path = job.outputs.get(role)
        if path is None or not path.is_file() or hash(path) != digest:
            return False
    return True
