"""fit_hand: a synthetic hand with a known truth, the real recording, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import condyle
from condyle.fit.hand import fit_hand
from helpers.hand import synthetic

# What the fit recovers from 300 noisy frames (240 fitted), for the four fingers: each
# has two markers (6 coordinates a frame) for its 4 angles, and the markers pin its
# offsets and length. The thumb has 5 angles for its 6 coordinates, and its offsets
# trade off with its CMC and MCP angles: only its length and its markers' paths are
# recovered (its angles and offsets are not).
SEEDS = (12345, 1, 2, 7)
LENGTH_TOL = 0.05  # relative, each digit's length factor times the scale (all five)
OFFSET_TOL = 5.0  # mm, each finger marker's offset
STATE_TOL = 0.1  # rad, rms over frames of each finger's MCP and PIP flexion
RMS_TOL = 0.6  # mm, fitted and held-out marker rms (the truth's is ~0.36)
THUMB_PATH_TOL = 1.2  # mm, rms of the thumb's two markers, fitted frames
FINGER_MARKERS = slice(2, 10)
FINGER_FLEXIONS = [6, 7, 10, 11, 14, 15, 18, 19]


@pytest.fixture(scope="module", params=SEEDS)
def synthetic_fit(request):
    rec, _, factors, offsets, q = synthetic(np.random.default_rng(request.param))
    return fit_hand(rec), factors, offsets, q


@pytest.mark.slow
def test_synthetic_hand_recovered(synthetic_fit):
    fit, factors, offsets, q = synthetic_fit
    assert fit.success, fit.message
    assert fit.rms < RMS_TOL and fit.holdout_rms < RMS_TOL, fit.message
    np.testing.assert_allclose(fit.scale * fit.corrections, factors, rtol=LENGTH_TOL)
    np.testing.assert_allclose(fit.offsets[FINGER_MARKERS], offsets[FINGER_MARKERS],
                               atol=OFFSET_TOL)
    err = np.sqrt(np.mean((fit.q[:, FINGER_FLEXIONS] - q[:, FINGER_FLEXIONS]) ** 2, axis=0))
    assert np.all(err < STATE_TOL), err
    assert np.all(np.isfinite(fit.q))  # frames with an unseen marker kept
    assert np.isnan(fit.residuals[5, 0]).all() and np.isfinite(fit.residuals[5, 1]).all()


@pytest.mark.slow
def test_synthetic_thumb_path_recovered(synthetic_fit):
    # The thumb's markers follow the recorded paths (not its angles: see above).
    fit, *_ = synthetic_fit
    thumb = fit.residuals[~fit.holdout, :2]
    assert np.sqrt(np.nanmean(np.sum(thumb**2, axis=-1))) < THUMB_PATH_TOL


@pytest.mark.slow
def test_real_recording(data_dir):
    rec = condyle.io.read_recording(data_dir / "hand" / "recording.tsv")
    fit = fit_hand(rec, frames=slice(0, 1500))
    assert fit.rms < 2.0 and fit.holdout_rms < 3.0, fit.message
    assert np.isfinite(fit.q).all()


def test_bad_input(rng):
    rec, *_ = synthetic(rng, n=20)
    with pytest.raises(condyle.CondyleError, match=r"no marker 'wrist_x'"):
        fit_hand(rec, {"wrist_x": "index:distal"})
    with pytest.raises(condyle.CondyleError, match=r"frame of marker 'index_tip'"):
        fit_hand(rec, {"index_tip": "index:nail"})
    with pytest.raises(condyle.CondyleError, match=r"at least 3 back-of-hand markers"):
        fit_hand(rec, back=("hand_top", "hand_left"))
    with pytest.raises(condyle.CondyleError, match=r"at least 10 frames"):
        fit_hand(rec, frames=slice(0, 5))
    with pytest.raises(condyle.CondyleError, match=r"Recording with markers"):
        fit_hand(np.zeros(3))


def test_report_registers_the_hand_section():
    from condyle.report import EXPERIMENTS

    hand = next(e for e in EXPERIMENTS if e.name == "hand")
    assert hand.needs == ("hand/recording.tsv",) and "Beyond the paper" in hand.title


@pytest.mark.slow
def test_hand_experiment_on_part_of_the_recording(data_dir):
    from condyle.experiments.hand import RECORDING, run_hand_experiment

    exp = run_hand_experiment(data_dir / RECORDING, frames=slice(0, 600))
    numbers = exp.to_dict()
    assert set(numbers) == {"elliptic", "circular"}
    assert numbers["elliptic"]["rms_mm"] < 3.0 and numbers["circular"]["rms_mm"] < 3.0


def test_iteration_bounds_reported(rng, monkeypatch):
    import condyle.fit.hand_solve as fit_module

    rec, *_ = synthetic(rng, n=40)
    monkeypatch.setattr(fit_module, "SHARED_MAX_ITER", 2)
    monkeypatch.setattr(fit_module, "LM_MAX_ITER", 1)
    fit = fit_hand(rec)
    assert not fit.success
    assert "shared solve at its iteration bound" in fit.message
    # The best start's bound, then the bound of its going on.
    assert fit.nfev["shared"] == 4 and fit.nfev["states_not_converged"] > 0


def test_a_short_fit_says_the_size_is_not_measured(data_dir):
    """Twenty frames of a hand holding a pillow do not tell its size: not a success."""
    from condyle.io import read_recording

    rec = read_recording(data_dir / "hand" / "recording.tsv")
    fit = fit_hand(rec, frames=slice(0, 20))
    assert not fit.success
    assert fit.message.startswith("the hand's size is not determined by these frames")
    assert not np.isfinite(fit.uncertainty.lengths_data).any()


def test_each_start_runs_the_starts_on_threads_in_order(monkeypatch):
    import threading

    from condyle.fit.hand import each_start
    from condyle.kernels import backend

    monkeypatch.setattr(backend, "default_workers", lambda: 2)
    # Three starts that wait for each other finish only if they run at once.
    barrier = threading.Barrier(3, timeout=10)

    def solve(length):
        barrier.wait()
        return length / 10

    assert each_start(solve, (170.0, 190.0, 210.0)) == [17.0, 19.0, 21.0]
    # One core: one after another (a barrier of one), the same results.
    monkeypatch.setattr(backend, "default_workers", lambda: 1)
    barrier = threading.Barrier(1)
    assert each_start(solve, (210.0, 170.0)) == [21.0, 17.0]

    def fails(length):
        raise condyle.CondyleError(f"no fit from {length:.0f} mm")

    with pytest.raises(condyle.CondyleError, match="no fit from 170 mm"):
        each_start(fails, (170.0,))


def test_start_subset_spreads_the_compared_frames():
    from condyle.fit.hand import START_FRAMES, start_subset

    # Fewer than twice START_FRAMES moving frames: every frame, static ones included.
    np.testing.assert_array_equal(start_subset(2 * START_FRAMES - 1, 2 * START_FRAMES + 4),
                                  np.arange(2 * START_FRAMES + 4))
    pick = start_subset(1000, 1010)
    assert len(pick) == START_FRAMES + 10
    assert pick[0] == 0 and pick[START_FRAMES - 1] == 999  # the first and last moving frames
    assert np.all(np.diff(pick[:START_FRAMES]) >= 4)  # evenly spread, not the first 200
    np.testing.assert_array_equal(pick[START_FRAMES:], np.arange(1000, 1010))  # every static
