"""OpenSim's ScaleTool takes the generic exported hand to the fitted one; IK on it as on the fit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import condyle
from condyle.export import osim_coordinates, read_mot, to_osim, write_ik_setup
from condyle.export.handskeleton import HandSkeleton
from condyle.export.opensim_scale import (
    digit_scales,
    generic_fit,
    scale_measurements,
    static_markers,
    write_scale_setup,
)
from condyle.hand.handfile import scale_hand
from condyle.io import Recording, write_trc
from helpers.hand import HAND
from helpers.hand_fit import FULL_MARKERS, lab_markers
from helpers.hand_fit import synthetic_fit as generic_synthetic_fit
from helpers.opensim import IK_ANGLE_DEG, IK_FRAMES, IK_RMS_MM, load_osim, markers_mm, run_tool
from helpers.optional import require

#: The fit's palm scale and digit factors (thumb first), as fit_hand finds them.
PALM, CORRECTIONS = 1.07, np.array([0.95, 1.05, 1.1, 0.9, 1.02])
#: The scaled model's landmarks against the fitted hand's, mm: the scaling is exact
#: (a digit scaled whole is similar to itself), so only the static TRC's printing
#: (1e-9 m a coordinate) is left, times lengths of ~100 mm over distances of ~20 mm.
SCALED_TOL_MM = 1e-5
#: The TRC's printing of the static frame, m.
STATIC_FMT = "%.9f"
#: The generic hand's segments differ from the fit's by more than this, mm (the
#: scaling does something to check).
GENERIC_OFF_MM = 1.0
RATE = 100.0
#: The fingers' DIP columns, and how far off its coupling a state's DIP is put, rad.
DIPS = [8, 12, 16, 20]
UNCOUPLED_RAD = 0.05


def scaled_fit():
    """A HandFit whose hand is the generic one scaled by palm and digit, as fit_hand's."""
    fit = generic_synthetic_fit(IK_FRAMES, markers=FULL_MARKERS)
    return dataclasses.replace(fit, hand=scale_hand(HAND, PALM, CORRECTIONS))


def landmark_names(hand):
    return [n for n in HandSkeleton.from_hand(hand).site_names() if n.startswith("lm_")]


def segment_lengths(points, names, hand):
    """Each digit's landmark-to-landmark distances ``(..., n)`` mm, and the palm's."""
    pairs = [p for pairs, _ in scale_measurements(hand).values() for p in pairs]
    idx = [(names.index(a), names.index(b)) for a, b in pairs]
    return np.stack([np.linalg.norm(points[..., a, :] - points[..., b, :], axis=-1)
                     for a, b in idx], axis=-1)


def run_scale(osim, folder, fit):
    """Export the generic hand, scale it in OpenSim to the fit's first frame: the scaled
    model's path."""
    rec = Recording(lab_markers(fit), fit.markers, rate=RATE)
    to_osim(generic_fit(fit, HAND), folder / "generic.osim")
    write_trc(folder / "static.trc", static_markers(fit, rec, slice(0, 1)), units="m",
              fmt=STATIC_FMT)
    write_scale_setup(folder / "scale.xml", "generic.osim", "static.trc", "scaled.osim",
                      (0.0, 0.0), measurements=scale_measurements(HAND))
    # "critical": it logs the placement it was not asked for
    assert run_tool(osim, "ScaleTool", folder / "scale.xml", level="critical")
    return folder / "scaled.osim"


def test_opensim_scales_the_generic_hand_to_the_fit_and_ik_on_it_is_the_fits(tmp_path):
    osim = require("opensim")
    fit = scaled_fit()
    # scaled on states whose DIPs are off their coupling, as a fit's are (slightly):
    # OpenSim's model holds the coupling, so the static pose must too
    uncoupled = dataclasses.replace(fit, q=fit.q.copy())
    uncoupled.q[:, DIPS] += UNCOUPLED_RAD
    path = run_scale(osim, tmp_path, uncoupled)
    res = to_osim(fit, tmp_path / "fit.osim")  # the fitted hand exported directly
    names = landmark_names(fit.hand)
    coords = osim_coordinates(fit, fit.q, base_pose=fit.hand_frames)
    values = np.column_stack([coords[n] for n in res.coordinate_names])
    _, model, state, _ = load_osim(path)
    scaled = markers_mm(model, state, names, values, res.coordinate_names)
    _, fmodel, fstate, _ = load_osim(res.path)
    fitted = markers_mm(fmodel, fstate, names, values, res.coordinate_names)
    assert np.abs(scaled - fitted).max() <= SCALED_TOL_MM  # every landmark, every frame
    lengths = segment_lengths(scaled, names, fit.hand)
    truth = segment_lengths(HandSkeleton.from_hand(fit.hand).site_positions(fit.q),
                            names, fit.hand)
    assert np.abs(lengths - truth).max() <= SCALED_TOL_MM
    generic = segment_lengths(HandSkeleton.from_hand(HAND).site_positions(fit.q), names, HAND)
    assert np.abs(generic - truth).max() > GENERIC_OFF_MM
    skin = markers_mm(model, state, list(fit.markers), values, res.coordinate_names)
    assert np.abs(skin - lab_markers(fit)).max() <= SCALED_TOL_MM
    # IK on the scaled model, every frame: the fit's markers and angles
    write_trc(tmp_path / "fit.trc", Recording(lab_markers(fit), fit.markers, rate=RATE),
              units="m")
    write_ik_setup(tmp_path / "ik.xml", path, tmp_path / "fit.trc", tmp_path / "ik.mot",
                   markers=list(fit.markers), time_range=(0.0, (IK_FRAMES - 1) / RATE))
    assert run_tool(osim, "InverseKinematicsTool", tmp_path / "ik.xml")
    _, cols = read_mot(tmp_path / "ik.mot", model=fit)
    q = np.column_stack([cols[n] for n in HAND.dof_names])
    angles = fit.hand.to_anatomical(q)
    assert np.degrees(np.abs(angles - fit.angles)).max() <= IK_ANGLE_DEG
    ik = np.column_stack([cols[n] for n in res.coordinate_names])
    markers = markers_mm(model, state, list(fit.markers), ik, res.coordinate_names)
    rms = float(np.sqrt(np.mean(np.sum((markers - lab_markers(fit)) ** 2, axis=-1))))
    assert rms <= fit.rms + IK_RMS_MM


def test_the_scales_are_the_fits_and_a_hand_scaled_otherwise_is_refused():
    palm, digits = digit_scales(scale_hand(HAND, PALM, CORRECTIONS), HAND)
    assert palm == pytest.approx(PALM, rel=1e-12)
    np.testing.assert_allclose(digits, PALM * CORRECTIONS, rtol=1e-12)
    fitted = scale_hand(HAND, PALM, CORRECTIONS)
    bent = fitted.replace(index=fitted.index.replace(distal=fitted.index.distal + 0.5))
    with pytest.raises(condyle.CondyleError, match="scaled \\(as fit_hand fits one\\)"):
        digit_scales(bent, HAND)
    with pytest.raises(condyle.CondyleError, match="scaled"):
        digit_scales(fitted.mirrored(), HAND)
    with pytest.raises(condyle.CondyleError, match="Expected `generic` to be a Hand"):
        digit_scales(fitted, "hand")
    fit = scaled_fit()
    moved = generic_fit(fit, HAND)
    assert moved.hand is HAND
    # each skin marker the point of the generic bone that scales to the fit's
    digit = [condyle.hand.model.DIGIT_NAMES.index(f.split(":")[0]) for f in fit.frames]
    np.testing.assert_allclose(moved.offsets * (PALM * CORRECTIONS[digit])[:, None],
                               fit.offsets, rtol=1e-12)
    with pytest.raises(condyle.CondyleError, match="Expected `fit` to be a HandFit"):
        generic_fit(HAND, HAND)


def test_the_static_frames_and_bad_setups_are_refused(tmp_path):
    fit = scaled_fit()
    rec = Recording(lab_markers(fit), fit.markers, rate=RATE)
    static = static_markers(fit, rec, [0, 2])
    names = landmark_names(fit.hand)
    assert list(static.names) == [*fit.markers, *names] and static.n_frames == 2
    local = HandSkeleton.from_hand(fit.hand).site_positions(fit.q[[0, 2]])
    T = fit.hand_frames[[0, 2]]
    k = len(fit.markers)
    back = np.einsum("nji,nkj->nki", T[:, :3, :3], static.markers[:, k:] - T[:, None, :3, 3])
    sk = HandSkeleton.from_hand(fit.hand)
    np.testing.assert_allclose(back, local[:, [sk.site_names().index(n) for n in names]],
                               atol=1e-9)
    with pytest.raises(condyle.CondyleError, match="at least one static frame"):
        static_markers(fit, rec, slice(0, 0))
    fit.q[1] = np.nan
    with pytest.raises(condyle.CondyleError, match="every static frame to have a state"):
        static_markers(fit, rec, slice(0, 2))
    good = scale_measurements(HAND)
    assert set(good) == {"palm", "thumb", "index", "middle", "ring", "little"}
    assert "index_distal" in good["index"][1] and good["palm"][1] == ["palm"]
    for kwargs, message in [({"measurements": good, "time_range": (1.0, 0.0)}, "time_range"),
                            ({"measurements": good, "time_range": "0 1"}, "time_range"),
                            ({"measurements": {}}, "dict of name"),
                            ({"measurements": {"a": 3}}, "measurement 'a' to be"),
                            ({"measurements": {"a": ([("x",)], ["palm"])}}, "marker pairs"),
                            ({"measurements": {"a": ([], ["palm"])}}, "marker pairs")]:
        kwargs.setdefault("time_range", (0.0, 0.0))
        with pytest.raises(condyle.CondyleError, match=message):
            write_scale_setup(tmp_path / "bad.xml", "g.osim", "s.trc", "o.osim", **kwargs)
    assert not (tmp_path / "bad.xml").exists()
    with pytest.raises(condyle.CondyleError, match="Expected `hand` to be a Hand"):
        scale_measurements(fit)
