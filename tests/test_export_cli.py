"""``condyle export`` and the two-line path from a recording to a simulator."""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

import condyle
import condyle.export
from condyle.cli import main
from helpers.optional import require

EXPORT_GUIDE = Path(__file__).resolve().parents[1] / "docs" / "guides" / "export.rst"


def test_export_writes_mjcf_and_prints_the_bounds(tmp_path, capsys):
    out = tmp_path / "finger.xml"
    assert main(["export", "paper-elliptic", "--format", "mjcf", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "mcp_flexion: worst polynomial error 0.0718 mm" in printed
    assert "<compiler angle=\"radian\"" in out.read_text()


def test_export_takes_the_format_from_the_extension(tmp_path, capsys):
    finger = condyle.Finger.paper_elliptic().replace(alpha=1.5)
    finger.to_file(tmp_path / "f.toml")
    assert main(["export", str(tmp_path / "f.toml"), "-o", str(tmp_path / "f.osim")]) == 0
    assert "4 coordinates, 5 markers" in capsys.readouterr().out
    assert "<CustomJoint name=\"pip_flexion\">" in (tmp_path / "f.osim").read_text()
    assert main(["export", str(tmp_path / "f.toml"), "-o", str(tmp_path / "s.osim"),
                 "--functions", "spline"]) == 0
    assert re.search(r"spline joint functions, any marker within [0-9.e-]+ mm",
                     capsys.readouterr().out)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["nofile.toml", "-o", "{d}/x.xml"], "FINGER nofile.toml: no such file"),
        (["paper", "-o", "{d}/x.txt"], "cannot tell the format from the extension"),
        (["paper", "-o", "{d}/missing/x.xml"], "does not exist"),
        (["paper", "-o", "-"], "give its name"),
        (["{d}/bad.toml", "-o", "{d}/x.xml"], r"bad\.toml, line 1"),
    ],
)
def test_bad_input_gets_one_line_and_exit_2(tmp_path, capsys, argv, message):
    (tmp_path / "bad.toml").write_text("alpha = = 2\n")
    argv = [a.format(d=tmp_path) for a in argv]
    assert main(["export", *argv]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert re.search(message, err), err
    assert not (tmp_path / "x.xml").exists()


def test_export_takes_a_hand_file(tmp_path, capsys):
    hand = condyle.Hand.from_anthropometry(181.0, 83.0)
    hand.to_file(tmp_path / "hand.toml")
    assert main(["export", str(tmp_path / "hand.toml"), "-o", str(tmp_path / "hand.osim")]) == 0
    assert "22 coordinates, 25 markers" in capsys.readouterr().out  # and the pronation
    assert main(["export", str(tmp_path / "hand.toml"), "-o", str(tmp_path / "hand.xml")]) == 0
    assert "thumb_ip_flexion: worst polynomial error" in capsys.readouterr().out
    assert '<joint name="thumb_cmc_abduction" type="hinge"' in (tmp_path / "hand.xml").read_text()
    # a damaged hand file: one line naming it, exit 2, nothing written
    text = (tmp_path / "hand.toml").read_text().replace("cmc_separation_mm = ",
                                                        "cmc_separation_mm = -", 1)
    (tmp_path / "bad.toml").write_text(text)
    assert main(["export", str(tmp_path / "bad.toml"), "-o", str(tmp_path / "bad.xml")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "bad.toml" in err, err
    assert not (tmp_path / "bad.xml").exists()


def test_from_a_recording_to_a_simulator_in_two_lines(data_dir, tmp_path, capsys):
    mujoco = require("mujoco")
    toml, xml = tmp_path / "finger.toml", tmp_path / "finger.xml"
    assert main(["fit-finger", str(data_dir / "Circle.txt"), "--frames", "3000:3400",
                 "-o", str(toml), "--quiet"]) == 0
    assert main(["export", str(toml), "--format", "mjcf", "-o", str(xml)]) == 0
    capsys.readouterr()
    finger = condyle.Finger.from_file(toml)
    model = mujoco.MjModel.from_xml_path(str(xml))
    data = mujoco.MjData(model)
    theta = finger.couple(0.1, 0.6, 0.5)
    data.qpos[:] = condyle.export.mjcf_qpos(finger, theta)
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.site("lm_tip").xpos * 1e3, finger.fk(theta), rtol=0, atol=1e-9)


#: The first line of a guide's code block that reads the recordings.
NEEDS_DATA = "# needs: data"


def guide_code(path=EXPORT_GUIDE, data=False):
    """The ``.. code-block:: python`` blocks of a docs page, dedented and joined: those
    that read the recordings (first line ``# needs: data``) with ``data``, the others
    without."""
    blocks = re.findall(r"^\.\. code-block:: python\n\n((?:   .*\n|\n)+)", path.read_text(),
                        re.M)
    blocks = [textwrap.dedent(b) for b in blocks]
    return "\n".join(b for b in blocks if b.startswith(NEEDS_DATA) == data)


def test_the_export_guide_s_mujoco_example_runs(tmp_path, monkeypatch, capsys):
    require("mujoco")
    code = guide_code()
    assert "condyle.trajectories.heart()" in code and "condyle.ik.solve" in code
    monkeypatch.chdir(tmp_path)
    namespace = {}
    exec(compile(code, str(EXPORT_GUIDE.name), "exec"), namespace)
    assert namespace["worst"] <= 1e-9


#: The guide's fitted-hand walkthrough: OpenSim's IK marker rms against condyle's fit
#: (relative: IK frees every frame but holds each DIP exactly on its coupling, which the
#: fit holds only nearly), and the replayed pose's drift under its servos (mm).
GUIDE_IK_RTOL = 0.1
GUIDE_HOLD_MM = 1.0
#: The issue's figure: OpenSim's IK on the scaled generic hand no worse than condyle's fit
#: by more than this (mm; it may do better: it frees each frame from the fit's priors), and
#: within the second of IK on the fitted hand exported directly (the scaling is exact: a
#: digit scaled whole is similar to itself; measured 3 micrometres apart on the guide's
#: frames, from the scaled model's static pose, before the thumb's conjunct pronation; 23
#: micrometres with it, on models whose landmarks agree to 1e-5 mm: OpenSim's IK ends
#: apart, which is not explained yet).
GUIDE_SCALED_MM = 0.05
GUIDE_SCALED_SAME_MM = 0.03
#: Frames on which the two IK runs may end further apart: OpenSim's IK is a local solve
#: from the frame before, and on one of the first ten frames it ended in another minimum
#: on the scaled hand (1.56 against 0.94 mm; the other nine within 15 micrometres). The
#: guide runs three (OpenSim's IK takes seconds a frame): all within 1 micrometre.
GUIDE_SCALED_OTHER_MINIMA = 1
#: The frames of the guide's OpenSim IK.
GUIDE_IK_FRAMES = 3


@pytest.mark.slow
def test_the_export_guide_s_fitted_hand_walkthrough_runs(data_dir, tmp_path, monkeypatch,
                                                          capsys):
    require("mujoco")
    require("opensim")
    (tmp_path / "shared").mkdir()
    (tmp_path / "shared" / "data").symlink_to(data_dir, target_is_directory=True)
    (tmp_path / "work").mkdir()
    monkeypatch.chdir(tmp_path / "work")
    code = guide_code(data=True)
    assert "InverseKinematicsTool" in code and "mjcf_ctrl" in code
    namespace = {}
    exec(compile(code, str(EXPORT_GUIDE.name), "exec"), namespace)
    assert namespace["ik_rms"] <= namespace["fit_rms"] * (1.0 + GUIDE_IK_RTOL)
    assert namespace["drift"] <= GUIDE_HOLD_MM
    assert namespace["scaled_rms"] - namespace["fit_rms"] <= GUIDE_SCALED_MM
    apart = np.abs(namespace["scaled_frames"] - namespace["ik_frames"])
    assert apart.shape == (GUIDE_IK_FRAMES,)
    assert np.sum(apart > GUIDE_SCALED_SAME_MM) <= GUIDE_SCALED_OTHER_MINIMA
    printed = capsys.readouterr().out
    assert "OpenSim's IK" in printed and "held within" in printed
    assert "on the scaled generic hand" in printed


def write_states(path, names, rows, time=None):
    header = ",".join((["time"] if time is not None else []) + list(names))
    lines = [header] + [",".join(repr(float(v)) for v in ([] if time is None else [time[k]]) +
                                 list(r)) for k, r in enumerate(rows)]
    path.write_text("\n".join(lines) + "\n")


def test_export_writes_a_motion_for_opensim_and_for_mujoco(tmp_path, capsys):
    theta = condyle.Finger.paper().couple(0.1, np.linspace(0.2, 1.0, 5), 0.4)
    write_states(tmp_path / "s.csv", condyle.JOINT_NAMES, theta, time=np.arange(5) * 0.1)
    assert main(["export", "paper", "-o", str(tmp_path / "f.osim"), "--states",
                 str(tmp_path / "s.csv"), "--motion", str(tmp_path / "f.mot")]) == 0
    assert "Motion written to" in capsys.readouterr().out
    t, cols = condyle.export.read_mot(tmp_path / "f.mot")
    np.testing.assert_allclose(t, np.arange(5) * 0.1)
    np.testing.assert_array_equal(cols["mcp_flexion"], theta[:, 1])
    assert main(["export", "paper", "-o", str(tmp_path / "f.xml"), "--states",
                 str(tmp_path / "s.csv"), "--motion", str(tmp_path / "q.npy"), "--keyframes",
                 "--base", "free", "--actuators"]) == 0
    assert "5 frames" in capsys.readouterr().out
    qpos = np.load(tmp_path / "q.npy")
    assert qpos.shape == (5, 11)  # the free base's seven, then the four hinges
    np.testing.assert_array_equal(qpos[:, 7:], theta)
    mujoco = require("mujoco")
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "f.xml"))
    np.testing.assert_array_equal(model.key_qpos, qpos)
    np.testing.assert_allclose(model.key_time, np.arange(5) * 0.1)
    assert model.nu == 3  # servos on all but the coupled DIP
    np.testing.assert_array_equal(model.key_ctrl, theta[:, :3])


def test_export_reads_states_in_degrees_and_frees_the_base(tmp_path, capsys):
    theta = np.degrees(condyle.Finger.paper().couple(0.0, 0.5, 0.7))[None]
    write_states(tmp_path / "s.csv", condyle.JOINT_NAMES, theta)
    assert main(["export", "paper", "-o", str(tmp_path / "f.osim"), "--states",
                 str(tmp_path / "s.csv"), "--degrees", "--base", "free", "--rate", "50",
                 "--motion", str(tmp_path / "f.mot")]) == 0
    assert "10 coordinates" in capsys.readouterr().out
    _, cols = condyle.export.read_mot(tmp_path / "f.mot")
    assert cols["base_tx"] == [0.0] and cols["pip_flexion"] == pytest.approx(np.radians(
        theta[0, 2]))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["-o", "{d}/x.xml", "--functions", "spline"], "--functions applies to OpenSim"),
        (["-o", "{d}/x.mjcf", "--functions", "expression"], "--functions applies to OpenSim"),
        (["-o", "{d}/x.osim", "--format", "mjcf", "--functions", "spline"],
         "--functions applies to OpenSim"),
        (["-o", "{d}/x.xml", "--rate", "50"], "--rate applies to --states"),
        (["-o", "{d}/x.osim", "--contact-angles"], "--contact-angles applies to a hand's"),
        (["-o", "{d}/x.osim", "--states", "{d}/s.csv", "--motion", "{d}/m.mot",
          "--contact-angles"], "a finger's are its joints' own angles"),
        (["-o", "{d}/x.osim", "--keyframes", "--states", "{d}/s.csv"],
         "--keyframes applies to MuJoCo"),
        (["-o", "{d}/x.osim", "--motion", "{d}/m.mot"], "need --states"),
        (["-o", "{d}/x.osim", "--actuators"], "--actuators applies to MuJoCo"),
        (["-o", "{d}/x.osim", "--states", "{d}/s.csv"], "--states needs --motion"),
        (["-o", "{d}/x.osim", "--degrees"], "--degrees applies to --states"),
        (["-o", "{d}/x.osim", "--states", "{d}/s.csv", "--motion", "{d}/m.npy"],
         r"osim motion is written as \.mot"),
        (["-o", "{d}/x.xml", "--states", "{d}/s.csv", "--motion", "{d}/m.mot"],
         r"mjcf motion is written as \.npy"),
        (["-o", "{d}/x.xml", "--states", "{d}/s.csv", "--motion", "{d}/x.xml"],
         "its own file"),
        (["-o", "{d}/x.osim", "--states", "{d}/s.csv", "--motion", "{d}/no/m.mot"],
         "does not exist"),
        (["-o", "{d}/x.osim", "--states", "{d}/s.csv", "--motion", "{d}/m.mot",
          "--rate", "0"], "--rate 0.0: expected a positive"),
        (["-o", "{d}/x.osim", "--states", "{d}/bad.csv", "--motion", "{d}/m.mot"],
         "bad.csv"),
    ],
)
def test_options_that_do_not_apply_are_refused(tmp_path, capsys, argv, message):
    write_states(tmp_path / "s.csv", condyle.JOINT_NAMES, np.zeros((2, 4)))
    (tmp_path / "bad.csv").write_text("mcp_abduction,mcp_flexion\n0,0\n")
    argv = [a.format(d=tmp_path) for a in argv]
    assert main(["export", "paper", *argv]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert re.search(message, err), err
    assert not any(p.suffix in (".xml", ".osim", ".mot", ".npy") for p in tmp_path.iterdir())
