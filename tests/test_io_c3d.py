"""condyle.io.read_c3d: C3D files written here with the same library's Writer."""

from __future__ import annotations

import warnings

import c3d
import numpy as np
import pytest

from condyle import DataFileError
from condyle.io import read_c3d


def write_c3d(path, markers, labels, *, rate=100.0, units="mm", scale=-1.0, residual=0.0,
              first_frame=1):
    """Write ``markers`` (n_frames, n_points, 3); NaN points get a negative residual."""
    w = c3d.Writer(point_rate=rate, point_scale=scale, point_units=units.ljust(4))
    frames = []
    for frame in markers:
        pts = np.zeros((len(frame), 5), np.float32)
        ok = np.all(np.isfinite(frame), axis=1)
        pts[ok, :3] = frame[ok]
        pts[:, 3] = np.where(ok, residual, -1.0)
        frames.append((pts, np.zeros((0, 0))))
    w.add_frames(frames)
    w.set_point_labels(labels)
    if first_frame != 1:
        w.set_start_frame(first_frame)
    with open(path, "wb") as fh, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the writer warns that there is no analog data
        w.write(fh)
    return path


@pytest.fixture
def truth(rng):
    xyz = rng.normal(scale=100.0, size=(30, 3, 3))
    xyz[5, 1] = np.nan  # not seen: residual -1
    return xyz


def test_round_trip_of_float_points(tmp_path, truth):
    rec = read_c3d(write_c3d(tmp_path / "t.c3d", truth, ["MCP", "PIP", "tip"]))
    assert rec.names == ("MCP", "PIP", "tip") and rec.format == "c3d"
    np.testing.assert_allclose(rec.markers, truth.astype(np.float32), rtol=1e-6,
                               equal_nan=True)
    assert rec.mask.sum() == 30 * 3 - 1 and not rec.mask[5, 1]
    assert rec.rate == 100.0 and rec.source_units == "mm"
    assert rec.frame_numbers.tolist() == list(range(1, 31))
    np.testing.assert_allclose(rec.times, np.arange(30) / 100.0)
    np.testing.assert_allclose(rec["tip"], truth[:, 2].astype(np.float32), rtol=1e-6)


def test_all_zero_point_is_dropped_and_positive_residual_is_kept(tmp_path, truth):
    truth[2, 0] = 0.0
    rec = read_c3d(write_c3d(tmp_path / "t.c3d", truth, ["a", "b", "c"], residual=3.0))
    assert not rec.mask[2, 0] and np.isnan(rec.markers[2, 0]).all()
    assert rec.mask.sum() == 30 * 3 - 2


def test_integer_points_with_a_scale(tmp_path, truth):
    rec = read_c3d(write_c3d(tmp_path / "t.c3d", truth, ["a", "b", "c"], scale=0.05))
    # The Writer truncates to the scale step (it does not round).
    np.testing.assert_allclose(rec.markers, truth, atol=0.05 + 1e-4, equal_nan=True)


@pytest.mark.parametrize(("units", "factor"), [("m", 1000.0), ("cm", 10.0), ("", 1.0)])
def test_units_are_converted_to_mm(tmp_path, truth, units, factor):
    rec = read_c3d(write_c3d(tmp_path / "t.c3d", truth / factor, ["a", "b", "c"], units=units))
    np.testing.assert_allclose(rec.markers, truth, rtol=1e-6, equal_nan=True)
    assert rec.source_units == (units or "mm")


def test_start_frame_and_repeated_labels(tmp_path, truth):
    rec = read_c3d(write_c3d(tmp_path / "t.c3d", truth, ["m", "m", ""], first_frame=40))
    assert rec.names == ("m#1", "m#2", "point#3")
    assert rec.frame_numbers[[0, -1]].tolist() == [40, 69]
    assert rec.times[0] == 0.0


def test_missing_file(tmp_path):
    with pytest.raises(DataFileError, match="t.c3d: no such file"):
        read_c3d(tmp_path / "t.c3d")


def test_not_a_c3d_file(tmp_path):
    f = tmp_path / "t.c3d"
    f.write_bytes(b"definitely not a C3D file\n" * 3)
    with pytest.raises(DataFileError, match="t.c3d: not a readable C3D file"):
        read_c3d(f)


def test_truncated_data(tmp_path, truth):
    f = write_c3d(tmp_path / "t.c3d", truth, ["a", "b", "c"])
    data = f.read_bytes()
    f.write_bytes(data[: len(data) - 512])  # 30 frames of 48 bytes: the last ~10 go
    with pytest.raises(DataFileError, match=r"truncated C3D file: read \d+ of the 30 frames its "
                                            r"header declares \(end of file\)"):
        read_c3d(f)


def test_truncated_header(tmp_path, truth):
    f = write_c3d(tmp_path / "t.c3d", truth, ["a", "b", "c"])
    f.write_bytes(f.read_bytes()[:700])
    with pytest.raises(DataFileError, match="not a readable C3D file .*unpack requires"):
        read_c3d(f)


def test_unknown_units(tmp_path, truth):
    f = write_c3d(tmp_path / "t.c3d", truth, ["a", "b", "c"], units="ft")
    with pytest.raises(DataFileError, match="unknown POINT:UNITS 'ft'"):
        read_c3d(f)


def test_no_points(tmp_path):
    w = c3d.Writer(point_rate=50.0, analog_rate=50.0)
    w.add_frames([(np.zeros((0, 5), np.float32), np.zeros((1, 1)))] * 3)
    w.set_analog_labels(["force"])
    f = tmp_path / "t.c3d"
    with open(f, "wb") as fh, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        w.write(fh)
    with pytest.raises(DataFileError, match=r"has no 3-D points \(POINT:USED is 0\)"):
        read_c3d(f)
