"""condyle.io.read_leap: Leap Motion text recordings."""

from __future__ import annotations

import numpy as np
import pytest

from condyle import DataFileError
from condyle.io import LEAP_NAMES, read_leap


def _write(path, rows):
    path.write_text("".join(" ".join(f"{v:.6g}" for v in row) + " \n" for row in rows))
    return path


@pytest.mark.parametrize(("name", "n_frames"), [("Circle.txt", 6073), ("rectangular.txt", 4578)])
def test_real_recordings(data_dir, name, n_frames):
    rec = read_leap(data_dir / name)
    assert rec.shape == (n_frames, 5, 3)
    assert rec.names == LEAP_NAMES == ("metacarpal_base", "mcp", "pip", "dip", "tip")
    assert rec.mask.all() and rec.format == "leap"
    bones = np.linalg.norm(np.diff(rec.markers, axis=1), axis=-1)  # (n_frames, 4)
    # Leap Motion's hand is a rigid skeleton: bone lengths nearly constant.
    spread = bones.std(axis=0) / bones.mean(axis=0)
    assert np.all(spread < (1e-4 if name == "Circle.txt" else 0.05))
    assert np.all((bones.mean(axis=0) > 10) & (bones.mean(axis=0) < 80))


def test_circle_first_row_matches_the_file(data_dir):
    rec = read_leap(data_dir / "Circle.txt")
    np.testing.assert_array_equal(rec[0, 0], [-15.7874, 163.935, 115.049])
    np.testing.assert_array_equal(rec[0, 4], [-3.96584, 169.538, -25.4783])
    assert rec.frame_numbers[[0, -1]].tolist() == [1, 6073]


def test_round_trip_of_a_written_file(tmp_path, rng):
    truth = rng.normal(scale=50.0, size=(20, 5, 3))
    rec = read_leap(_write(tmp_path / "leap.txt", truth.reshape(20, 15)))
    np.testing.assert_allclose(rec.markers, truth, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(rec[:, 4], truth[:, 4], rtol=1e-5, atol=1e-4)


def test_nan_and_all_zero_points_are_dropped(tmp_path):
    rows = np.ones((3, 15))
    rows[0, 3:6] = 0.0  # MCP untracked
    rows[1, 13] = np.nan  # tip y missing
    rows[2, 6] = 0.0  # one zero coordinate is a real number
    rec = read_leap(_write(tmp_path / "leap.txt", rows))
    assert rec.mask.tolist() == [[True, False, True, True, True],
                                 [True, True, True, True, False],
                                 [True] * 5]
    assert np.isnan(rec.markers[0, 1]).all() and np.isnan(rec.markers[1, 4]).all()
    assert rec.markers[2, 2, 0] == 0.0


def test_comments_and_blank_lines_are_skipped(tmp_path):
    f = tmp_path / "leap.txt"
    f.write_text("# recorded by hand\n\n" + " ".join(["2"] * 15) + "\n\n")
    assert read_leap(f).shape == (1, 5, 3)


def test_missing_file(tmp_path):
    with pytest.raises(DataFileError, match="nope.txt: no such file"):
        read_leap(tmp_path / "nope.txt")


def test_wrong_column_count_names_the_line(tmp_path):
    rows = [" ".join(["1"] * 15)] * 4 + [" ".join(["1"] * 14)]
    f = tmp_path / "leap.txt"
    f.write_text("\n".join(rows) + "\n")
    with pytest.raises(DataFileError, match=r"leap.txt, line 5, column 15: expected 15 columns, "
                                            r"found 14") as info:
        read_leap(f)
    assert (info.value.line, info.value.column) == (5, 15)


def test_every_row_short_is_reported_at_line_1(tmp_path):
    f = tmp_path / "leap.txt"
    f.write_text(("1 2 3\n") * 3)
    with pytest.raises(DataFileError, match="line 1, column 4: expected 15 columns, found 3"):
        read_leap(f)


def test_non_numeric_cell_names_line_and_column(tmp_path):
    rows = [["1"] * 15 for _ in range(3)]
    rows[2][7] = "abc"
    f = tmp_path / "leap.txt"
    f.write_text("\n".join(" ".join(r) for r in rows) + "\n")
    with pytest.raises(DataFileError, match="line 3, column 8: 'abc' is not a number"):
        read_leap(f)


def test_infinite_cell(tmp_path):
    rows = [["1"] * 15 for _ in range(2)]
    rows[1][0] = "inf"
    f = tmp_path / "leap.txt"
    f.write_text("\n".join(" ".join(r) for r in rows) + "\n")
    with pytest.raises(DataFileError, match="line 2, column 1: 'inf' is not finite"):
        read_leap(f)


def test_empty_file(tmp_path):
    f = tmp_path / "leap.txt"
    f.write_text("# nothing\n")
    with pytest.raises(DataFileError, match="no data rows"):
        read_leap(f)


def test_binary_file(tmp_path):
    f = tmp_path / "leap.txt"
    f.write_bytes(b"\x00\xff\xfe" * 10)
    with pytest.raises(DataFileError, match="not a text file"):
        read_leap(f)
