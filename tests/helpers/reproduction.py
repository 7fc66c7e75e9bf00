"""The whole reproduction on the recordings, run once per test process for the tests that
check it.

The reproduce guide's ``condyle demo`` (run by tests/test_doc_commands.py, as every
command of the guides) and the test of the whole reproduction (tests/test_reproduce.py)
need the same run, of a minute or more: :func:`run_demo` runs the guide's command once,
as the guide runs it (in this process, in a folder laid out as the repository's), and
keeps what both check: its exit status and output, and the report
:func:`condyle.report.runner.reproduce` returned to it. tests/conftest.py's ``demo_run``
fixture holds it for the session, and puts both tests in one pytest-xdist group.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from pathlib import Path

import pytest

#: The guide's command (docs/guides/reproduce.rst) whose run the tests share.
DEMO_COMMAND = "condyle demo"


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
    """

    status: int
    stdout: str
    stderr: str
    out: Path
    report: object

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
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(work)
        patch.setattr(runner, "reproduce", spy)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main(DEMO_COMMAND.split()[1:])
        out.flush()
    assert len(reports) == 1, f"{DEMO_COMMAND} ran {len(reports)} reproductions"
    return DemoRun(status, out.buffer.getvalue().decode("utf-8"), err.getvalue(),
                   work / "demo-output", reports[0])
