"""Hostile study files and globs: one line each, never a hang, a traceback or a FIFO read."""

from __future__ import annotations

import os
import threading

import pytest

from condyle import CondyleError
from condyle.batch import MAX_JOBS, build_jobs, load_study, walk
from condyle.batch import study as study_module
from condyle.batch.walk import glob_files
from condyle.cli import main
from helpers.optional import require


def _files(root, *names):
    for name in names:
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("1 " * 15 + "\n")


def _study(root, text, name="study.toml"):
    path = root / name
    path.write_text(text)
    return path


SUBJECT = '[[subjects]]\nname = "s"\nrecordings = ["a.txt"]\n'


@pytest.mark.parametrize(("text", "match"), [
    ('outptu = "x"\n' + SUBJECT,
     r"study\.toml: outptu: unknown key on line 1; did you mean 'output'\? \(known: "),
    ("[fit-finger]\nstpe = 2\n" + SUBJECT,
     r"fit-finger\.stpe: unknown option on line 2; did you mean 'step'\?"),
    (SUBJECT + "recordigns = 1\n",
     r"subjects\[0\]\.recordigns: unknown key on line 4; did you mean 'recordings'\?"),
    ('[[subjects]]\nname = "a\\u0000b"\nrecordings = ["a.txt"]\n',
     r"subjects\[0\]\.name: expected a name \(no '/' or control characters"),
    ('[[subjects]]\nname = "s"\nrecordings = ["a\\u0000.txt"]\n',
     r"subjects\[0\]\.recordings\[0\]: 'a\\x00\.txt' a NUL character in it"),
    ('[[subjects]]\nname = "s"\nrecordings = ["a.txt"]\ncalibration = "a\\u0000"\n',
     r"subjects\[0\]\.calibration: expected one of the subject's recordings"),
    ('output = "o\\u0000"\n' + SUBJECT, r"output: expected a folder name"),
    ("[fit-finger]\nstep = 99999999999999999999999999\n" + SUBJECT,
     r"fit-finger\.step: expected a whole number in \[1, 1000000000\]"),
    ("x = " + "[" * 5000 + "]" * 5000 + "\n" + SUBJECT, r"not valid TOML: nested too deeply"),
    ('[[subjects]]\nname = "s"\nrecordings = ["/**/*.txt"]\n',
     r"recordings\[0\]: '/\*\*/\*\.txt' searches the whole file system from /"),
    ('[[subjects]]\nname = "s"\nrecordings = ["/*/a.txt"]\n',
     r"searches the whole file system from /"),
])
def test_hostile_study_files_are_one_line(tmp_path, text, match):
    _files(tmp_path, "a.txt")
    with pytest.raises(CondyleError, match=match) as info:
        load_study(_study(tmp_path, text))
    assert "\n" not in str(info.value)


def test_a_glob_up_to_the_root_is_refused(tmp_path):
    ups = "/".join([".."] * (len(tmp_path.parts) + 2))
    with pytest.raises(ValueError, match="searches the whole file system from /"):
        glob_files(f"{ups}/**/*.txt", tmp_path)


def test_a_symlink_loop_is_walked_once_and_a_fifo_is_no_recording(tmp_path):
    _files(tmp_path, "s1/a.txt", "s1/deep/b.txt", ".hidden/c.txt")
    (tmp_path / "s1" / "deep" / "loop").symlink_to(tmp_path / "s1")
    (tmp_path / "s1" / "up").symlink_to(tmp_path)
    (tmp_path / "s1" / "self").symlink_to("self")  # a link to itself
    os.mkfifo(tmp_path / "s1" / "pipe.txt")
    found = glob_files("**/*.txt", tmp_path)
    assert [p.relative_to(tmp_path).as_posix() for p in found] == ["s1/a.txt", "s1/deep/b.txt"]
    assert [p.name for p in glob_files("s1/*.txt", tmp_path)] == ["a.txt"]
    assert [p.name for p in glob_files(".hidden/*.txt", tmp_path)] == ["c.txt"]
    # From inside the loop: each real folder once, under the first name it is reached by.
    study = load_study(_study(tmp_path, '[[subjects]]\nname = "s"\n'
                                        'recordings = ["s1/deep/**"]\n'))
    assert [p.relative_to(tmp_path).as_posix() for p in study.subjects[0].recordings] == [
        "s1/deep/b.txt", "s1/deep/loop/a.txt", "s1/deep/loop/up/study.toml"]
    # A FIFO named outright is no recording either (its read would wait for a writer).
    with pytest.raises(CondyleError, match=r"'s1/pipe\.txt' matches no file"):
        load_study(_study(tmp_path, '[[subjects]]\nname = "s"\nrecordings = ["s1/pipe.txt"]\n'))


def test_a_glob_that_looks_at_too_much_is_refused(tmp_path, monkeypatch):
    _files(tmp_path, *(f"d{k}/x.txt" for k in range(5)))
    monkeypatch.setattr(walk, "MAX_SCANNED", 6)
    with pytest.raises(ValueError, match="looks at more than 6 files and folders"):
        glob_files("**/*.txt", tmp_path)


def test_a_study_file_that_is_a_fifo_is_refused_at_once(tmp_path):
    fifo = tmp_path / "study.toml"
    os.mkfifo(fifo)
    outcome = {}

    def load():
        try:
            load_study(fifo)
        except CondyleError as exc:
            outcome["error"] = str(exc)

    thread = threading.Thread(target=load, daemon=True)
    thread.start()
    thread.join(10)
    assert not thread.is_alive(), "reading a FIFO study file hangs"
    assert "study.toml: not a regular file (a folder, FIFO or device)" in outcome["error"]
    with pytest.raises(CondyleError, match="not a regular file"):
        load_study(tmp_path)


def test_bounds_on_study_size_recordings_and_jobs(tmp_path, monkeypatch):
    _files(tmp_path, "a.txt", "b.txt", "c.txt")
    big = _study(tmp_path, "# " + "x" * 64 + "\n" + SUBJECT, "big.toml")
    monkeypatch.setattr(study_module, "MAX_STUDY_BYTES", 32)
    with pytest.raises(CondyleError, match=r"big\.toml: \d+ bytes, more than a study file"):
        load_study(big)
    monkeypatch.undo()
    monkeypatch.setattr(study_module, "MAX_RECORDINGS", 2)
    path = _study(tmp_path, '[[subjects]]\nname = "s"\nrecordings = ["*.txt"]\n')
    with pytest.raises(CondyleError, match="subjects: more than 2 recordings; narrow the globs"):
        load_study(path)
    monkeypatch.undo()
    study = load_study(path)
    import condyle.batch.graph as graph

    monkeypatch.setattr(graph, "MAX_JOBS", 5)
    with pytest.raises(CondyleError, match=r"6 jobs, more than the 5 a study may have"):
        build_jobs(study)
    assert MAX_JOBS >= 10_000  # a 10,000-job study is a study


def test_cli_hostile_inputs_are_one_line(tmp_path, capsys):
    require("distributed")  # the address is checked by Dask's own parser
    _files(tmp_path, "a.txt")
    path = _study(tmp_path, SUBJECT)
    assert main(["batch", str(path), "--dask", "not a url"]) == 2
    err = capsys.readouterr().err
    assert err == ("condyle batch: error: --dask 'not a url': not a scheduler's address "
                   "(missing port number in address 'not a url'); expected local, local:N or "
                   "tcp://HOST:PORT.\n")
    assert main(["batch", str(path), "--dask", "foo://host:1"]) == 2
    assert "unknown scheme 'foo'" in capsys.readouterr().err
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    assert main(["batch", str(fifo)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a regular file" in err


def test_workspace_too_large_for_memory_is_refused_even_with_force(capsys):
    # Issue 22's reproducer beside the study ones: killed for memory, before.
    assert main(["workspace", "-n", "1000000000", "--grid", "--force"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "-n 1000000000: about 400 GB, more than this machine" in err
