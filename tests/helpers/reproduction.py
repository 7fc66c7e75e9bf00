"""The whole reproduction on the recordings, run once per test process for the tests that
check it.

The reproduce guide's ``condyle demo`` (run by tests/test_doc_commands.py, as every
command of the guides) and the test of the whole reproduction (tests/test_reproduce.py)
need the same run, of a minute or more: :func:`run_demo` runs the guide's command once,
as the guide runs it (in this process, in a folder laid out as the repository's), and
keeps what both check: its exit status and output, and the report
:func:`condyle.report.runner.reproduce` returned to it. tests/conftest.py's ``demo_run``
fixture holds it for the session, and puts both tests in one pytest-xdist group.

The guide's other whole reproduction (``condyle reproduce --data ../shared/data``) fits the
hand recording as the demo did, the report's longest computing (some 40 s of CPU):
:func:`remembering_hand_fits` lets it take the demo's fits (:func:`remembered_hand_fits`),
as :mod:`helpers.fit_memo` does for the guides' hand fit. The demo's own run computes them;
every other experiment, and the writing of every report, runs each time.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import os
import pickle
from dataclasses import dataclass
from pathlib import Path

import pytest

#: The guide's command (docs/guides/reproduce.rst) whose run the tests share.
DEMO_COMMAND = "condyle demo"
#: The environment variable naming the folder :func:`remembered_hand_fits` keeps its fits
#: in (inherited by the second process the hand's fits are computed in).
HAND_FITS = "CONDYLE_TEST_HAND_FITS"


@dataclass(frozen=True)
class DemoRun:
    """One run of :data:`DEMO_COMMAND`.

    Attributes
    ----------
    status : int
        Its exit status.
    stdout, stderr : str
        What it printed (the experiments' lines are on stderr).
    out : Path
        The folder it wrote (``demo-output`` in the folder it ran in).
    report : condyle.report.results.ReproduceReport
        What :func:`condyle.report.runner.reproduce` returned to it.
    fits : Path
        The folder its hand fits are kept in (:func:`remembered_hand_fits`).
    """

    status: int
    stdout: str
    stderr: str
    out: Path
    report: object
    fits: Path

    @property
    def lines(self):
        """The experiments' lines on stderr (``[i/n] name: ...``), in order."""
        return [line for line in self.stderr.splitlines() if line.startswith("[")]


def run_demo(data, folder):
    """Run :data:`DEMO_COMMAND` in ``folder/work``, the recordings ``data`` at
    ``folder/shared/data`` (its ``../shared/data``); return the :class:`DemoRun`."""
    import condyle.report.runner as runner
    from condyle.cli import main

    (folder / "shared").mkdir(parents=True)
    (folder / "shared" / "data").symlink_to(data, target_is_directory=True)
    work = folder / "work"
    work.mkdir()
    reports = []
    real = runner.reproduce

    def spy(*args, **kwargs):
        reports.append(real(*args, **kwargs))
        return reports[-1]

    out = io.TextIOWrapper(io.BytesIO(), encoding="utf-8")  # .buffer, as a real stdout has
    err = io.StringIO()
    fits = folder / "hand-fits"
    fits.mkdir()
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(work)
        patch.setattr(runner, "reproduce", spy)
        remembering_hand_fits(patch, fits)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main(DEMO_COMMAND.split()[1:])
        out.flush()
    assert len(reports) == 1, f"{DEMO_COMMAND} ran {len(reports)} reproductions"
    return DemoRun(status, out.buffer.getvalue().decode("utf-8"), err.getvalue(),
                   work / "demo-output", reports[0], fits)


def remembered_hand_fits(data_dir):
    """:func:`condyle.report.runner.hand_fits` of ``data_dir``, kept in the folder
    ``$CONDYLE_TEST_HAND_FITS`` by the recording's bytes: made by the first run that needs
    them, loaded by the later ones (in whichever process runs the experiment)."""
    import condyle.report.runner as runner
    from condyle.experiments.hand import RECORDING

    try:
        digest = hashlib.sha256((Path(data_dir) / RECORDING).read_bytes()).hexdigest()
    except OSError:  # the fits themselves say what is wrong
        return runner.hand_fits(data_dir)
    path = Path(os.environ[HAND_FITS]) / f"{digest}.pickle"
    if path.is_file():
        return pickle.loads(path.read_bytes())
    fits = runner.hand_fits(data_dir)
    part = path.with_suffix(".part")
    part.write_bytes(pickle.dumps(fits))
    os.replace(part, path)  # whole or absent, for a run beside this one
    return fits


def remembering_hand_fits(patch, folder):
    """Have :func:`condyle.report.runner.reproduce` take the hand's fits from
    :func:`remembered_hand_fits` in ``folder``, for as long as ``patch`` (a
    :class:`pytest.MonkeyPatch`) lasts."""
    import condyle.report.runner as runner

    patch.setenv(HAND_FITS, str(folder))
    patch.setattr(runner, "EXPERIMENTS", tuple(
        dataclasses.replace(e, aside=remembered_hand_fits) if e.aside is runner.hand_fits else e
        for e in runner.EXPERIMENTS))
