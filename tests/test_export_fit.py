"""A fitted hand leaves condyle intact: its skin markers, its free base, OpenSim IK on them."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import condyle
from condyle.export import mjcf_qpos, osim_coordinates, read_mot, to_mjcf, to_osim, write_mot
from condyle.export.handskeleton import HandSkeleton
from condyle.export.opensim_ik import IK_ACCURACY, write_ik_setup
from helpers.hand import HAND
from helpers.hand_fit import FULL_MARKERS, N_FIT, lab_markers, synthetic_fit
from helpers.mjcf import sites_mm
from helpers.opensim import IK_ANGLE_DEG, IK_FRAMES, IK_RMS_MM, load_osim, markers_mm, run_tool
from helpers.optional import require

#: Skin markers against the fit's own model markers, mm (exact kinematics).
EXACT_TOL_MM = 1e-9


def test_the_skin_markers_are_markers_and_sites_apart_from_the_landmarks(tmp_path):
    fit = synthetic_fit()
    sk = HandSkeleton.from_fit(fit)
    names = sk.site_names()
    assert set(fit.markers) <= set(names) and "index_tip" in names and "lm_index_tip" in names
    res = to_osim(fit, tmp_path / "fit.osim")
    assert res.base == "free"  # the default for a fitted hand
    _, model, state, log = load_osim(res.path)
    assert log == ""
    coords = osim_coordinates(fit, fit.q, base_pose=fit.hand_frames)
    values = np.column_stack([coords[n] for n in res.coordinate_names])
    markers = markers_mm(model, state, res.marker_names, values, res.coordinate_names)
    idx = [res.marker_names.index(m) for m in fit.markers]
    assert np.abs(markers[:, idx] - lab_markers(fit)).max() <= EXACT_TOL_MM
    mujoco = require("mujoco")
    mres = to_mjcf(fit, tmp_path / "fit.xml")
    assert mres.base == "free"
    mj = mujoco.MjModel.from_xml_path(str(mres.path))
    qpos = mjcf_qpos(fit, fit.q, base_pose=fit.hand_frames)
    sites = sites_mm(mujoco, mj, mujoco.MjData(mj), list(fit.markers), qpos)
    assert np.abs(sites - lab_markers(fit)).max() <= EXACT_TOL_MM


def run_ik(osim, folder, fit, accuracy):
    """OpenSim's InverseKinematicsTool on the fit's lab markers: (angles rad, base, rms mm)."""
    from condyle.io import Recording, write_trc

    res = to_osim(fit, folder / "fit.osim")
    rate = 100.0
    write_trc(folder / "fit.trc", Recording(lab_markers(fit), fit.markers, rate=rate), units="m")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a loose accuracy warns; tested below
        write_ik_setup(folder / "ik.xml", res.path, folder / "fit.trc", folder / "ik.mot",
                       model=fit, accuracy=accuracy, time_range=(0.0, (len(fit.q) - 1) / rate))
    assert run_tool(osim, "InverseKinematicsTool", folder / "ik.xml")
    _, cols = read_mot(folder / "ik.mot", model=fit)
    q = np.column_stack([cols[n] for n in HAND.dof_names])
    _, model, state, _ = load_osim(res.path)
    values = np.column_stack([cols[n] for n in res.coordinate_names])
    markers = markers_mm(model, state, list(fit.markers), values, res.coordinate_names)
    rms = float(np.sqrt(np.mean(np.sum((markers - lab_markers(fit)) ** 2, axis=-1))))
    return q, rms


def test_opensim_ik_on_the_fits_markers_gives_the_fits_angles(tmp_path):
    osim = require("opensim")
    fit = synthetic_fit(IK_FRAMES, markers=FULL_MARKERS)
    q, rms = run_ik(osim, tmp_path, fit, IK_ACCURACY)
    assert rms <= IK_RMS_MM
    assert np.degrees(np.abs(q - fit.q)).max() <= IK_ANGLE_DEG


def test_a_loose_ik_accuracy_warns_and_bad_setups_are_refused(tmp_path):
    with pytest.warns(UserWarning, match="stops short on these small models"):
        write_ik_setup(tmp_path / "ik.xml", "m.osim", "m.trc", "m.mot", markers=["a"],
                       accuracy=1e-5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write_ik_setup(tmp_path / "ik.xml", "m.osim", "m.trc", "m.mot", markers=["a"])
    assert "<accuracy>1e-10</accuracy>" in (tmp_path / "ik.xml").read_text()
    for kwargs, message in [({"accuracy": 0.0}, "positive number"),
                            ({}, "Give `markers` or the `model`"),
                            ({"markers": []}, "at least one marker"),
                            ({"markers": ["a"], "time_range": (2.0, 1.0)}, "time_range"),
                            ({"markers": ["a"], "time_range": (0.0, 1.0, 2.0)}, "time_range")]:
        with pytest.raises(condyle.CondyleError, match=message):
            write_ik_setup(tmp_path / "bad.xml", "m.osim", "m.trc", "m.mot", **kwargs)
    assert not (tmp_path / "bad.xml").exists()


def test_bad_skin_markers_are_refused():
    for markers, message in [([("a", "hand")], "Expected `markers` to be a dict"),
                             ({"a": "hand"}, r"to be \(frame, point\)"),
                             ({"a": ("index:nowhere", [0, 0, 0])}, "HAND_FRAME_NAMES"),
                             ({"lm_wrist": ("hand", [0, 0, 0])}, "already a site"),
                             ({"a": ("hand", [0, 0])}, r"Expected `markers\['a'\]`")]:
        with pytest.raises(condyle.CondyleError, match=message):
            HandSkeleton.from_hand(HAND, markers=markers)


def test_a_fits_motion_with_its_hand_frames(tmp_path):
    fit = synthetic_fit()
    fit.q[2] = np.nan  # a frame without a hand frame
    assert write_mot(fit, fit.q, tmp_path / "fit.mot", base_pose=fit.hand_frames) == N_FIT - 1
    _, cols = read_mot(tmp_path / "fit.mot")
    assert len(cols["base_tx"]) == N_FIT - 1
    np.testing.assert_allclose(cols["base_tx"], np.delete(fit.hand_frames[:, 0, 3], 2) * 1e-3)


def test_the_export_carries_what_the_fit_found(tmp_path):
    """States past the hand's limits widen the exported ranges; the default pose is the
    fit's first frame, free base included, so OpenSim (and its IK) starts there."""
    fit = synthetic_fit()
    fit.q[1, 7] = HAND.limits[7, 1] + 0.2  # index PIP past its limit
    fit.q[1] = HAND.couple(fit.q[1])  # its DIP by the coupling
    fit.q[0] = np.nan  # the first frame without a state: the next one is the start
    res = to_osim(fit, tmp_path / "fit.osim")
    _, model, state, _ = load_osim(res.path)
    pip = model.getCoordinateSet().get("index_pip_flexion")
    assert pip.getRangeMax() == pytest.approx(fit.q[1, 7] + np.radians(1.0))
    assert pip.getRangeMin() == HAND.limits[7, 0]
    markers = np.array([model.getMarkerSet().get(m).getLocationInGround(state).to_numpy()
                        for m in fit.markers]) * 1e3
    np.testing.assert_allclose(markers, lab_markers(fit)[1], rtol=0, atol=1e-6)
    mujoco = require("mujoco")
    mj = mujoco.MjModel.from_xml_path(str(to_mjcf(fit, tmp_path / "fit.xml").path))
    np.testing.assert_allclose(mj.qpos0[:7], mjcf_qpos(fit, fit.q[1],
                                                       base_pose=fit.hand_frames[1])[:7])
    empty = synthetic_fit()
    empty.q[:] = np.nan
    with pytest.raises(condyle.CondyleError, match="no frame with a state"):
        to_osim(empty, tmp_path / "none.osim")
