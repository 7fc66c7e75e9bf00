"""The hand fit as a measurement: limits held, the side, start independence, errors."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import condyle
from condyle.fit.hand import DIGIT_MARKERS, START_LENGTHS, fit_hand, hand_length
from condyle.fit.hand_anatomy import LimitReport, detect_side, hold_limits
from condyle.hand import Hand
from helpers.hand import synthetic

MIRROR_TOL = 1e-6  # rad: a mirrored recording fitted as a left hand
START_ANGLE_TOL = np.radians(3.0)  # rms over frames, each angle, between starting hands
START_LENGTH_TOL = 0.02  # relative
#: Frames of the hand recording the starts are compared on.
RECORDING_FRAMES = 2000
#: A fit whose starts are compared on a subset of the frames against one comparing them on
#: every frame (the same problem, each solve ended by its own tolerance): relative length
#: and rms, rms over frames of each finger's angle, rad (the thumb's, less determined, within
#: START_ANGLE_TOL: on this truth 2.5 degrees of its MCP flexion, at the same rms to 1e-4).
SUBSET_LENGTH_TOL = 0.005
SUBSET_ANGLE_TOL = np.radians(0.5)
#: How much worse (rad) the worst angle of a static-calibrated fit may be than a plain one's.
STATIC_ANGLE_MARGIN = np.radians(0.25)
# rms over frames and the fingers' flexions under skin sliding; and the worst single
# flexion's (a PIP: with no marker on the proximal phalanx, MCP and PIP flexion share the
# intermediate marker's path).
TRUTH_ANGLE_TOL = np.radians(3.0)
TRUTH_WORST_ANGLE_TOL = np.radians(5.0)
# The hand's length, relative; each digit's (the length prior pulls the digits toward
# the anthropometric proportions, which this truth leaves by up to 5 %).
TRUTH_LENGTH_TOL = 0.03
TRUTH_DIGIT_LENGTH_TOL = 0.04
FLEXIONS = [6, 7, 10, 11, 14, 15, 18, 19]


def mirrored(rec):
    return dataclasses.replace(rec, markers=rec.markers * [-1.0, 1.0, 1.0])


@pytest.fixture(scope="module")
def hand_recording():
    return synthetic(np.random.default_rng(3), n=200)


@pytest.fixture(scope="module")
def fit(hand_recording):
    return fit_hand(hand_recording[0])


def test_every_frame_within_the_anatomical_limits(fit):
    a, lim = fit.angles, fit.hand.anatomical_limits
    assert np.all((a >= lim[:, 0] - 1e-12) & (a <= lim[:, 1] + 1e-12))
    assert fit.limits.n_within == fit.limits.n_frames == len(a)
    assert "frames within the anatomical limits" in fit.message


def test_hold_limits_reports_each_excess():
    hand = Hand.from_anthropometry(190.0, 85.0)
    q = np.zeros((3, 21))
    q[1, 7] = hand.limits[7, 1] + 0.2  # index PIP flexed beyond its range
    q[2] = np.nan
    held, report = hold_limits(hand, q)
    assert held[1, 7] == hand.limits[7, 1] and np.isnan(held[2]).all()
    assert report.n_frames == 2 and report.n_within == 1
    (name, frames, excess), = report.worst()
    assert (name, frames) == ("index_pip_flexion", 1) and excess > 0
    assert isinstance(report, LimitReport)
    json.dumps(report.to_dict())


def test_a_left_hand_is_the_mirror_of_a_right_one(hand_recording, fit):
    left = fit_hand(mirrored(hand_recording[0]))
    assert left.hand.side == "left" and fit.hand.side == "right"
    np.testing.assert_allclose(left.angles, fit.angles, atol=MIRROR_TOL)
    np.testing.assert_allclose(left.rms, fit.rms, rtol=1e-9)
    flip = np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(left.model_markers(slice(0, 5)),
                               fit.model_markers(slice(0, 5)) * flip, atol=1e-6)


def test_a_model_of_the_other_side_is_refused(hand_recording):
    rec = mirrored(hand_recording[0])
    with pytest.raises(condyle.CondyleError, match=r"markers are of a left hand.*side='left'"):
        fit_hand(rec, side="right")
    with pytest.raises(condyle.CondyleError, match=r"markers are of a left hand"):
        fit_hand(rec, hand=Hand.from_anthropometry(190.0, 85.0))
    with pytest.raises(condyle.CondyleError, match=r"`side` \('left'\) to be the side of"):
        fit_hand(rec, hand=Hand.from_anthropometry(190.0, 85.0), side="left")


def test_side_undetermined_without_a_thumb_marker(hand_recording):
    rec = hand_recording[0]
    markers = {k: v for k, v in DIGIT_MARKERS.items() if not k.startswith("thumb")}
    local = np.zeros((3, len(markers), 3))
    assert detect_side(local, list(markers.values()))[0] is None
    fit = fit_hand(rec, markers, frames=slice(0, 60))
    assert "do not show the hand's side" in fit.message


@pytest.mark.slow
@pytest.mark.parametrize("elliptic", [True, False], ids=["elliptic", "circular"])
def test_the_start_does_not_decide(hand_recording, elliptic):
    rec = hand_recording[0]
    fits = [fit_hand(rec, hand=Hand.from_anthropometry(L, L * 85 / 190, elliptic=elliptic))
            for L in (170, 190, 210)]
    assert_agree(fits)


@pytest.mark.slow
@pytest.mark.parametrize("elliptic", [True, False], ids=["elliptic", "circular"])
def test_the_start_does_not_decide_on_the_hand_recording(data_dir, elliptic):
    # With circular joints the 170-mm start had left the thumb on a far branch in a few
    # frames, its angles 4 degrees rms off the others' (the MCP flexion's), until the best
    # start's frames were solved afresh from the starting poses.
    rec = condyle.io.read_recording(data_dir / "hand" / "recording.tsv")
    fits = [fit_hand(rec, hand=Hand.from_anthropometry(L, L * 85 / 190, elliptic=elliptic),
                     frames=slice(0, RECORDING_FRAMES), errors=False) for L in (170, 210)]
    assert_agree(fits)


@pytest.mark.slow
def test_starts_compared_on_a_subset_reach_the_same_minimum(monkeypatch, hand_recording, fit):
    # 160 moving frames in the shared problem: every one by default (fewer than twice
    # START_FRAMES); with 40 the starts are compared on a quarter of them, their priors
    # weighted as a quarter's, and the best goes on with every frame.
    import condyle.fit.hand as fit_module

    monkeypatch.setattr(fit_module, "START_FRAMES", 40)
    sub = fit_hand(hand_recording[0], errors=False)
    assert sub.success and sub.nfev["shared"] > 0
    rms = np.sqrt(np.nanmean((sub.angles - fit.angles) ** 2, axis=0))
    assert rms[5:].max() < SUBSET_ANGLE_TOL, np.degrees(rms)
    assert rms[:5].max() < START_ANGLE_TOL, np.degrees(rms)
    assert hand_length(sub.hand) == pytest.approx(hand_length(fit.hand), rel=SUBSET_LENGTH_TOL)
    assert sub.rms == pytest.approx(fit.rms, rel=SUBSET_LENGTH_TOL)


def assert_agree(fits):
    """Every fit's angles within START_ANGLE_TOL rms of the first's, its length within
    START_LENGTH_TOL."""
    a0 = fits[0].angles
    for other in fits[1:]:
        rms = np.sqrt(np.nanmean((other.angles - a0) ** 2, axis=0))
        assert rms.max() < START_ANGLE_TOL, np.degrees(rms)
        assert hand_length(other.hand) == pytest.approx(hand_length(fits[0].hand),
                                                        rel=START_LENGTH_TOL)


def test_uncertainty_reported(fit):
    u = fit.uncertainty
    # Of the order of the skin markers' noise (0.2 mm a coordinate), with the back
    # markers' noise levered out to the digits.
    assert 0.1 < u.sigma < 0.5
    assert np.all(u.lengths > 0) and np.all(np.isfinite(u.lengths))
    assert u.angles.shape == fit.q.shape and np.all(np.isfinite(u.angles))
    d = u.to_dict()
    json.dumps(d)
    assert set(d["length_se"]) == {"thumb", "index", "middle", "ring", "little"}
    assert u.success == (not u.warnings) and u.summary().startswith("marker noise")


@pytest.mark.slow
def test_truth_recovered_under_soft_tissue_artefact():
    # Skin sliding +-2 mm along each segment with the joint it crosses, plus noise.
    rec, truth, factors, _, q = synthetic(np.random.default_rng(11), n=300, slide=2.0)
    fit = fit_hand(rec)
    a_true = truth.to_anatomical(q)
    err = np.sqrt(np.mean((fit.angles[:, FLEXIONS] - a_true[:, FLEXIONS]) ** 2, axis=0))
    assert np.sqrt(np.mean(err**2)) < TRUTH_ANGLE_TOL, np.degrees(err)
    assert err.max() < TRUTH_WORST_ANGLE_TOL, np.degrees(err)
    # Every anatomical angle, thumb, abductions and DIPs included: rms over the 21.
    every = np.sqrt(np.mean((fit.angles - a_true) ** 2, axis=0))
    assert np.sqrt(np.mean(every**2)) < TRUTH_ANGLE_TOL, np.degrees(every)
    assert hand_length(fit.hand) == pytest.approx(hand_length(truth), rel=TRUTH_LENGTH_TOL)
    np.testing.assert_allclose(fit.scale * fit.corrections[1:], factors[1:],
                               rtol=TRUTH_DIGIT_LENGTH_TOL)


@pytest.mark.slow
def test_the_posed_start_finds_the_near_minimum_with_the_anatomical_coupling():
    # A truth whose coupling is the anatomical form, fitted in that form: every start
    # whose frames begin relaxed ends at a far minimum (about 20 times the cost, the
    # little finger 28-31 degrees off, its markers slid along it); the start whose
    # digits begin at their least-cost poses reaches the near one, and is kept.
    rec, truth, _, _, q = synthetic(np.random.default_rng(7), n=300, coupling="anatomical")
    fit = fit_hand(rec, hand=Hand.from_anthropometry(190.0, 85.0).replace(coupling="anatomical"))
    costs = fit.nfev["start_costs"]
    assert len(costs) == len(START_LENGTHS) + 1 and costs[-1] == min(costs), costs
    err = np.sqrt(np.mean((fit.angles - truth.to_anatomical(q))[:, FLEXIONS] ** 2, axis=0))
    assert err.max() < TRUTH_WORST_ANGLE_TOL, np.degrees(err)


@pytest.mark.slow
def test_the_posed_start_compared_on_a_subset_goes_on_from_its_poses(monkeypatch):
    # As above, the starts compared on 60 of the 240 moving frames: the posed one is still
    # the least-cost, and every frame of it goes on from its digits' least-cost poses.
    import condyle.fit.hand as fit_module

    monkeypatch.setattr(fit_module, "START_FRAMES", 60)
    rec, truth, _, _, q = synthetic(np.random.default_rng(7), n=300, coupling="anatomical")
    fit = fit_hand(rec, hand=Hand.from_anthropometry(190.0, 85.0).replace(coupling="anatomical"),
                   errors=False)
    costs = fit.nfev["start_costs"]
    assert len(costs) == len(START_LENGTHS) + 1 and costs[-1] == min(costs), costs
    err = np.sqrt(np.mean((fit.angles - truth.to_anatomical(q))[:, FLEXIONS] ** 2, axis=0))
    assert err.max() < TRUTH_WORST_ANGLE_TOL, np.degrees(err)


@pytest.mark.slow
def test_a_static_trial_calibrates():
    from condyle.fit.hand import STATIC_POSE_DEG
    from helpers.hand import static_trial

    rng = np.random.default_rng(5)
    rec, truth, _, offsets, q = synthetic(rng, n=300)
    static = static_trial(rng, truth, offsets, truth.from_anatomical(np.radians(STATIC_POSE_DEG)))
    truth_angles = truth.to_anatomical(q)

    def worst(fit):
        return np.sqrt(np.mean((fit.angles[:, FLEXIONS] - truth_angles[:, FLEXIONS]) ** 2,
                               axis=0)).max()

    plain, calibrated = fit_hand(rec), fit_hand(rec, static=static)
    assert calibrated.success and "with 50 static frames" in calibrated.message
    # The angles as well as without it (the multi-pose start already finds them here),
    # within a fraction of a degree; the lengths from the static frames.
    assert worst(calibrated) < worst(plain) + STATIC_ANGLE_MARGIN
    assert worst(calibrated) < TRUTH_ANGLE_TOL
    assert hand_length(calibrated.hand) == pytest.approx(hand_length(truth),
                                                         rel=TRUTH_LENGTH_TOL)
    # Static frames of the same recording, by index.
    both = condyle.io.Recording(np.concatenate([static.markers, rec.markers]), rec.names)
    by_index = fit_hand(both, frames=slice(50, None), static=slice(0, 50))
    assert worst(by_index) < TRUTH_ANGLE_TOL


def test_static_input_checked(hand_recording):
    rec = hand_recording[0]
    with pytest.raises(condyle.CondyleError, match=r"at least 5 static frames"):
        fit_hand(rec, static=slice(0, 3))
    with pytest.raises(condyle.CondyleError, match=r"`static` to be a Recording, a slice"):
        fit_hand(rec, static="flat")
