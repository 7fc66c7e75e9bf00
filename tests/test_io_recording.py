"""condyle.io.Recording: the readers' common result."""

from __future__ import annotations

import numpy as np
import pytest

from condyle import CondyleError
from condyle.io import Recording, units_scale


def _rec(n_frames=4, names=("mcp", "Hand:pip", "Hand:tip"), **kw):
    xyz = np.arange(n_frames * len(names) * 3, dtype=float).reshape(n_frames, len(names), 3)
    return Recording(xyz, names, **kw)


def test_mask_defaults_to_finite_points_and_nan_spreads_to_the_whole_point():
    xyz = np.ones((3, 2, 3))
    xyz[1, 0, 2] = np.nan
    rec = Recording(xyz, ["a", "b"])
    assert rec.mask.tolist() == [[True, True], [False, True], [True, True]]
    assert np.isnan(rec.markers[1, 0]).all()
    assert rec.n_dropped == 1
    assert rec.valid_frames.tolist() == [True, False, True]


def test_a_given_mask_turns_points_into_nan():
    xyz = np.ones((2, 2, 3))
    mask = np.array([[True, False], [True, True]])
    rec = Recording(xyz, ["a", "b"], mask=mask)
    assert np.isnan(rec.markers[0, 1]).all()
    assert np.isfinite(rec.markers[1]).all()


def test_behaves_like_its_array():
    rec = _rec()
    assert rec.shape == (4, 3, 3) and len(rec) == 4 and rec.ndim == 3
    np.testing.assert_array_equal(np.asarray(rec), rec.markers)
    np.testing.assert_array_equal(rec[:, 2], rec.markers[:, 2])
    np.testing.assert_array_equal(rec[1], rec.markers[1])
    np.testing.assert_array_equal(rec["tip"], rec.markers[:, 2])
    assert np.asarray(rec, dtype=np.float32).dtype == np.float32
    diff = rec[:, 2] - rec[:, 0]
    assert diff.shape == (4, 3) and np.all(diff == 6.0)


def test_arrays_are_read_only_and_copies_are_not():
    rec = _rec()
    with pytest.raises(ValueError, match="read-only"):
        rec.markers[0, 0, 0] = 1.0
    copy = np.array(rec)
    copy[0, 0, 0] = 1.0
    assert rec.markers[0, 0, 0] == 0.0


def test_default_frame_numbers_are_1_based_rows():
    rec = _rec()
    assert rec.frame_numbers.tolist() == [1, 2, 3, 4]
    assert rec.times is None and rec.rate is None and rec.units == "mm"


def test_index_exact_case_and_suffix():
    rec = _rec()
    assert rec.index("mcp") == 0
    assert rec.index("MCP") == 0
    assert rec.index("Hand:tip") == 2
    assert rec.index("tip") == 2
    assert rec.index("PIP") == 1


def test_index_errors():
    rec = _rec(names=("A:tip", "B:tip", "mcp"))
    with pytest.raises(CondyleError, match="ambiguous: A:tip, B:tip"):
        rec.index("tip")
    with pytest.raises(CondyleError, match="No marker 'dip'; the markers are A:tip, B:tip, mcp"):
        rec["dip"]


def test_select_markers_and_frames():
    rec = _rec(times=np.arange(4) * 0.1, rate=10.0)
    sub = rec.select(markers=["tip", 0], frames=slice(1, 3))
    assert sub.names == ("Hand:tip", "mcp")
    assert sub.frame_numbers.tolist() == [2, 3]
    np.testing.assert_allclose(sub.times, [0.1, 0.2])
    np.testing.assert_array_equal(sub.markers, rec.markers[1:3][:, [2, 0]])
    assert sub.rate == 10.0
    keep = np.array([True, False, False, True])
    assert rec.select(frames=keep).frame_numbers.tolist() == [1, 4]
    assert rec.select(frames=2).shape == (1, 3, 3)


def test_select_errors():
    rec = _rec()
    with pytest.raises(CondyleError, match="Marker index 5 is out of range for 3"):
        rec.select(markers=[5])
    with pytest.raises(CondyleError, match=r"boolean `frames` of shape \(4,\)"):
        rec.select(frames=np.array([True, False]))
    with pytest.raises(CondyleError, match="Bad `frames` index"):
        rec.select(frames=[10])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"markers": np.zeros((2, 3)), "names": ["a"]},
         r"Expected `markers` to have shape \(n_frames, n_markers, 3\), got \(2, 3\)"),
        ({"markers": np.zeros((2, 2, 3)), "names": ["a"]}, "Expected 2 marker names, got 1: a"),
        ({"markers": np.zeros((2, 2, 3)), "names": ["a", "a"]}, "unique marker names.*a"),
        ({"markers": np.zeros((2, 1, 3)), "names": ["a"], "mask": np.ones((2, 2), bool)},
         r"Expected `mask` to have shape \(2, 1\)"),
        ({"markers": np.zeros((2, 1, 3)), "names": ["a"], "mask": np.ones((2, 1))},
         "Expected `mask` to be boolean"),
        ({"markers": np.zeros((2, 1, 3)), "names": ["a"], "frame_numbers": [1]},
         "Expected `frame_numbers` to be 2 finite numbers"),
        ({"markers": np.zeros((2, 1, 3)), "names": ["a"], "times": [0.0]},
         r"Expected `times` to have shape \(2,\)"),
        ({"markers": np.full((2, 1, 3), np.inf), "names": ["a"]}, "no infinite values"),
    ],
)
def test_construction_errors(kwargs, message):
    with pytest.raises(CondyleError, match=message):
        Recording(**kwargs)


def test_repr_summarises():
    text = repr(_rec(path="x.csv"))
    assert text == ("Recording('x.csv', 4 frames x 3 markers (mcp, Hand:pip, Hand:tip), mm, "
                    "0 of 12 points dropped)")


def test_units_scale():
    assert units_scale("Centimeters") == 10.0
    assert units_scale(" m ") == 1000.0
    with pytest.raises(CondyleError, match="Expected `units` to be a length unit.*'furlong'"):
        units_scale("furlong")
