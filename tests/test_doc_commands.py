"""Every shell command of the README and the guides runs as written, as doctests run the ``>>>``.

Each page's ``sh`` blocks run line by line, in order (a later command may read
what an earlier one wrote), in a fresh folder laid out as the repository's:
``docs/examples`` (the sample files the commands read) and ``studies`` copied
in, the recordings at ``../shared/data``. A plain ``condyle ...`` command (no
shell syntax but a trailing comment) runs in this process, through
:func:`condyle.cli.main` as ``python -m condyle`` calls it: a process of its
own would spend a second or more starting and loading the compiled loops again
(the entry points themselves are tests/test_cli_bad_input.py's). Every other
command runs with ``bash``, where ``condyle`` and ``python`` are this
interpreter's. Every command must exit 0, and write nothing outside
``demo-output/``: the examples never litter the repository's folder.

One command shares its run with another test: the reproduce guide's ``condyle demo``, the
whole reproduction, which tests/test_reproduce.py checks (:mod:`helpers.reproduction`: run
once, as written, in a folder laid out as this one; its exit status, output and
``demo-output`` are this page's); the page's other whole reproduction takes that run's hand
fits (:func:`helpers.reproduction.remembering_hand_fits`). The export and hand guides' pages
fit the same frames of the hand recording: that fit is made once (:mod:`helpers.fit_memo`;
both pages run in one group).

A command in :data:`KNOWN_FAILING` (a fault of the code, not of the page)
must fail, and says why. Not run: ``make`` (it builds the environment and runs this suite: what CI
does itself), ``pip`` (it installs into the environment), and a command that
needs an optional extra which is not installed (:data:`EXTRAS`).
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import os
import re
import shutil
import stat
import subprocess
import sys

import pytest

from condyle.cli import main
from helpers.fit_memo import memoised
from helpers.paths import REPO
from helpers.reproduction import DEMO_COMMAND, remembering_hand_fits

DOCS = REPO / "docs"
EXAMPLES = DOCS / "examples"
#: The pages whose shell commands are run: the README, getting started and every guide.
PAGES = [REPO / "README.md", DOCS / "getting-started.rst",
         *sorted((DOCS / "guides").glob("*.rst"))]
#: Pages whose commands take minutes (whole reproductions and studies): still run.
SLOW = {"reproduce.rst", "batch.rst", "hand.rst"}
#: Pages whose commands repeat a hand fit, made once (:func:`helpers.fit_memo.memoised`).
SHARED_FIT = {"export.rst", "hand.rst"}
#: Commands not run, by their start: set-up, not examples.
SET_UP = ("make ", "pip ", "python -m pip ")
#: A flag that needs an optional extra, and the module the extra installs.
EXTRAS = {"--dask": "distributed"}
#: Commands that fail as written for a reason outside the documentation, by their start, and
#: why: each still runs and must still fail (once it passes, remove it here).
KNOWN_FAILING = {}
#: What a page's commands may leave in the folder they run in.
ALLOWED = {"docs", "studies", "demo-output"}
#: Seconds a command may take (a whole reproduction on a slow machine).
TIMEOUT = 1800
#: Characters that make a command need the shell (redirections, pipes, lists, expansions,
#: globs, quotes and escapes): a ``condyle`` command with any runs with ``bash`` too.
SHELL_SYNTAX = set("|&;<>()$`\\*?[]{}~!'\"")


def shell_commands(path):
    """The commands of a page's ``sh`` blocks, in order (continuation lines joined)."""
    text = path.read_text(encoding="utf-8")
    if path.suffix == ".md":
        blocks = re.findall(r"^```(?:sh|bash|console)\n(.*?)^```$", text, re.S | re.M)
    else:
        blocks = [m.group(1) for m in re.finditer(
            r"^\.\. code-block:: (?:sh|bash|console)\n\n((?:(?:   .*)?\n)+)", text, re.M)]
    commands = []
    for block in blocks:
        joined = re.sub(r"\s*\\\n\s*", " ", block)
        commands += [line.strip() for line in joined.splitlines() if line.strip()]
    return commands


def _skip_reason(command):
    if command.startswith(SET_UP):
        return "set-up (it builds or installs an environment)"
    for flag, module in EXTRAS.items():
        if flag in command.split() and importlib.util.find_spec(module) is None:
            return f"{flag} needs an extra whose module {module} is not installed"
    return None


def _shims(folder):
    """``condyle`` and ``python`` on PATH, both this interpreter."""
    folder.mkdir()
    for name, line in (("condyle", f'exec "{sys.executable}" -m condyle "$@"'),
                       ("python", f'exec "{sys.executable}" "$@"')):
        path = folder / name
        path.write_text(f"#!/bin/sh\n{line}\n")
        path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return folder


def in_process_argv(command):
    """The arguments of a plain ``condyle`` command (its comment dropped), to run in this
    process; None for any other command, which runs with ``bash``."""
    words = command.split(" #", 1)[0].split()
    if not words or words[0] != "condyle" or SHELL_SYNTAX & set("".join(words)):
        return None
    return words[1:]


def run_in_process(argv, cwd, monkeypatch):
    """``condyle ARGV`` run in this process in ``cwd``: (exit status, stdout, stderr)."""
    out = io.TextIOWrapper(io.BytesIO(), encoding="utf-8")  # .buffer, as a real stdout has
    err = io.StringIO()
    with monkeypatch.context() as patch:
        patch.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                status = main(argv)
            except SystemExit as exc:  # argparse's --help and usage errors
                status = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
        out.flush()
    return status, out.buffer.getvalue().decode("utf-8"), err.getvalue()


def _is_demo(command):
    """Whether ``command`` is :data:`~helpers.reproduction.DEMO_COMMAND` (its comment dropped)."""
    return command.split(" #", 1)[0].strip() == DEMO_COMMAND


def shared_demo(run, work):
    """:data:`~helpers.reproduction.DEMO_COMMAND` as run once for the session (``run``, a
    :class:`~helpers.reproduction.DemoRun`): its ``demo-output`` copied into ``work``'s."""
    shutil.copytree(run.out, work / "demo-output", dirs_exist_ok=True)
    return subprocess.CompletedProcess(DEMO_COMMAND.split(), run.status, run.stdout, run.stderr)


@pytest.fixture(scope="session")
def hand_fits():
    """The hand fits of :data:`SHARED_FIT`'s pages, by what they were made from."""
    return {}


def _name(page):
    return page.name


@pytest.mark.parametrize(
    "page", [pytest.param(p, marks=pytest.mark.slow) if p.name in SLOW else p for p in PAGES],
    ids=_name)
def test_every_shell_command_runs(page, tmp_path, request, monkeypatch):
    commands = shell_commands(page)
    assert commands, f"{page.name} has no shell command"
    if any("../shared/data" in c or "studies/" in c for c in commands):  # studies read it too
        data = request.getfixturevalue("data_dir")
        (tmp_path / "shared").mkdir()
        (tmp_path / "shared" / "data").symlink_to(data, target_is_directory=True)
    work = tmp_path / "work"
    work.mkdir()
    shutil.copytree(EXAMPLES, work / "docs" / "examples")
    shutil.copytree(REPO / "studies", work / "studies")
    env = {**os.environ, "PATH": f"{_shims(tmp_path / 'bin')}{os.pathsep}{os.environ['PATH']}"}
    if any(_is_demo(c) for c in commands):
        # The demo's run first: the page's other whole reproduction takes its hand fits.
        remembering_hand_fits(monkeypatch, request.getfixturevalue("demo_run").fits)
    if page.name in SHARED_FIT:  # in this process: the fits of the in-process commands
        import condyle.fit.hand as hand_fit

        monkeypatch.setattr(hand_fit, "fit_hand",
                            memoised(hand_fit.fit_hand, request.getfixturevalue("hand_fits")))
    ran = 0
    for command in commands:
        if _skip_reason(command):
            continue
        argv = in_process_argv(command)
        if _is_demo(command):
            out = shared_demo(request.getfixturevalue("demo_run"), work)
        elif argv is None:
            out = subprocess.run(["bash", "-c", command], cwd=work, env=env, text=True,
                                 capture_output=True, timeout=TIMEOUT)
        else:
            out = subprocess.CompletedProcess(argv, *run_in_process(argv, work, monkeypatch))
        known = next((why for start, why in KNOWN_FAILING.items() if command.startswith(start)),
                     None)
        if known:
            assert out.returncode != 0, (f"{page.name}: `{command}` runs now: remove it from "
                                         "KNOWN_FAILING")
        else:
            assert out.returncode == 0, (f"{page.name}: `{command}` exited {out.returncode}:\n"
                                         f"{out.stdout[-2000:]}\n{out.stderr[-2000:]}")
        ran += 1
        stray = sorted(p.name for p in work.iterdir() if p.name not in ALLOWED)
        assert not stray, f"{page.name}: `{command}` wrote {stray} outside demo-output/"
    if page.name != "README.md":  # the README's two commands are both set-up
        assert ran


def test_the_skip_rules():
    assert _skip_reason("make demo")
    assert _skip_reason('python -m pip install ".[dask]"')
    assert _skip_reason("condyle fk --theta 1,2,3,4") is None
    found = importlib.util.find_spec("distributed") is not None
    assert (_skip_reason("condyle batch s.toml --dask local") is None) == found


def test_plain_condyle_commands_run_in_this_process_and_the_rest_in_bash():
    assert in_process_argv("condyle finger fk --theta 10,-10,20,30 --degrees   # a note") == [
        "finger", "fk", "--theta", "10,-10,20,30", "--degrees"]
    assert in_process_argv("condyle info ../shared/data/hand/recording.tsv") == [
        "info", "../shared/data/hand/recording.tsv"]
    for command in ("mkdir -p demo-output", "python -m condyle demo",
                    "condyle info a.c3d > demo-output/info.txt", "condyle info *.c3d",
                    "condyle info a.c3d && ls", 'condyle info "a b.c3d"', "condylex info"):
        assert in_process_argv(command) is None, command


def test_an_in_process_command_gives_its_status_and_output(tmp_path, monkeypatch):
    status, out, err = run_in_process(["finger", "fk", "--theta", "0,0,0,0"], tmp_path,
                                      monkeypatch)
    assert status == 0 and out.strip() and not err
    status, out, err = run_in_process(["finger", "fk", "--no-such-flag"], tmp_path,
                                      monkeypatch)
    assert status == 2 and len(err.strip().splitlines()) == 1, err
    status, out, _ = run_in_process(["--help"], tmp_path, monkeypatch)
    assert status == 0 and "usage:" in out


def test_shell_commands_reads_both_kinds_of_page(tmp_path):
    md = tmp_path / "a.md"
    md.write_text("x\n```sh\nmake demo   # c\ncondyle fk \\\n  --theta 1,2,3,4\n```\n")
    assert shell_commands(md) == ["make demo   # c", "condyle fk --theta 1,2,3,4"]
    rst = tmp_path / "a.rst"
    rst.write_text("x\n\n.. code-block:: sh\n\n   condyle info f.c3d\n\n   mkdir -p d\n\nText\n")
    assert shell_commands(rst) == ["condyle info f.c3d", "mkdir -p d"]


def test_no_command_uses_a_placeholder():
    for page in PAGES:
        for command in shell_commands(page):
            assert "..." not in command.split("#")[0], f"{page.name}: `{command}`"


def test_the_sample_files_are_what_their_script_makes(tmp_path):
    spec = importlib.util.spec_from_file_location("make_examples", EXAMPLES / "make_examples.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for path in module.make(tmp_path):
        committed = EXAMPLES / path.name
        assert committed.read_text(encoding="utf-8") == path.read_text(encoding="utf-8"), (
            f"docs/examples/{path.name} is stale: run python docs/examples/make_examples.py")


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_make_docs_reuses_the_demo_results_and_says_so(tmp_path):
    def dry(*args):
        out = subprocess.run(["make", "-n", "docs", *args], cwd=REPO, capture_output=True,
                             text=True, check=True, env={**os.environ, "CONDYLE_RESULTS": ""})
        return out.stdout

    (tmp_path / "results.json").write_text("{}")
    plan = dry(f"OUT={tmp_path}")
    assert f"CONDYLE_RESULTS={tmp_path}/results.json " in plan
    assert "the reproduced page from" in plan
    fresh = dry(f"OUT={tmp_path / 'none'}")
    assert "CONDYLE_RESULTS= " in fresh and "runs its own reproduction" in fresh
    assert "CONDYLE_RESULTS= " in dry(f"OUT={tmp_path}", "RESULTS=")
