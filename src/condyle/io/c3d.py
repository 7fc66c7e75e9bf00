"""C3D files (the biomechanics standard), read with the ``c3d`` package.

Marker names come from ``POINT:LABELS`` (continued in ``LABELS2``, ... past
255 points), the unit from ``POINT:UNITS``, the rate from ``POINT:RATE``. A
point whose residual is negative (the C3D flag for "not seen") or whose
coordinates are all zero is dropped.
"""

from __future__ import annotations

import struct
import warnings
from pathlib import Path

import numpy as np

from .._validation import DataFileError
from ._recording import UNITS_TO_MM, Recording, zero_is_dropped

__all__ = ["read_c3d"]

# Exceptions the c3d package raises on a damaged file (it parses with struct
# and checks its metadata with assert).
_C3D_ERRORS = (struct.error, ValueError, KeyError, IndexError, AssertionError, EOFError,
               UnicodeDecodeError, AttributeError, TypeError, OverflowError)


def _labels(reader, n_points):
    labels = []
    for key in ["POINT:LABELS"] + [f"POINT:LABELS{k}" for k in range(2, 100)]:
        param = reader.get(key)
        if param is None:
            break
        labels += [str(s).strip() for s in np.ravel(param.string_array)]
        if len(labels) >= n_points:
            break
    labels = labels[:n_points]
    labels += [f"point{k + 1}" for k in range(len(labels), n_points)]
    # Unnamed or repeated labels get their 1-based position, to stay unique.
    repeated = {name for name in labels if labels.count(name) > 1}
    return [f"{name or 'point'}#{k + 1}" if not name or name in repeated else name
            for k, name in enumerate(labels)]


def read_c3d(path):
    """Read the 3-D points of a C3D file.

    Parameters
    ----------
    path : str or Path
        The ``.c3d`` file (Intel, DEC or MIPS; integer or float points).

    Returns
    -------
    Recording
        ``markers`` (n_frames, n_points, 3) converted to mm from
        ``POINT:UNITS`` (mm when it is empty); names from ``POINT:LABELS``;
        ``frame_numbers`` the file's, ``times`` from the first frame at
        ``rate`` = ``POINT:RATE`` Hz. Points with a negative residual or all
        coordinates zero are dropped (NaN, masked).

    Raises
    ------
    DataFileError
        A missing, damaged or truncated file (fewer frames than its header
        declares), no 3-D points, or an unknown ``POINT:UNITS``.

    Examples
    --------
    >>> import tempfile, pathlib, warnings, numpy as np, c3d
    >>> w = c3d.Writer(point_rate=100.0)
    >>> w.set_point_labels(["MCP", "tip"])
    >>> pts = np.zeros((2, 5), np.float32)
    >>> pts[1, :3] = 1.0, 2.0, 3.0
    >>> w.add_frames([(pts, np.zeros((0, 0)))] * 3)
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "t.c3d"
    >>> with open(f, "wb") as fh, warnings.catch_warnings():
    ...     warnings.simplefilter("ignore")  # the writer warns: no analog data
    ...     w.write(fh)
    >>> rec = read_c3d(f)
    >>> rec.names, rec.rate, rec.mask[0]    # MCP is all zeros: dropped
    (('MCP', 'tip'), 100.0, array([False,  True]))
    """
    import c3d

    path = Path(path)
    if not path.is_file():
        raise DataFileError(path, "no such file")
    with open(path, "rb") as handle, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            reader = c3d.Reader(handle)
            n_points = int(reader.point_used)
            first, last = int(reader.first_frame), int(reader.last_frame)
            units = reader.get("POINT:UNITS")
            units = units.string_value.strip() if units is not None else ""
            rate = float(reader.point_rate)
            labels = _labels(reader, n_points)
        except _C3D_ERRORS as exc:
            raise DataFileError(path, f"not a readable C3D file ({_why(exc)})") from None
        if n_points == 0:
            raise DataFileError(path, "the C3D file has no 3-D points (POINT:USED is 0)")
        expected = last - first + 1
        if expected <= 0:
            raise DataFileError(path, f"the C3D header declares no frames ({first} to {last})")
        key = (units or "mm").lower()
        if key not in UNITS_TO_MM:
            raise DataFileError(path, f"unknown POINT:UNITS {units!r} (expected mm, cm or m)")
        data = np.empty((expected, n_points, 4))
        frames = np.empty(expected, dtype=np.int64)
        count = 0
        try:
            for frame_no, points, _ in reader.read_frames(copy=False):
                if count == expected:
                    break
                data[count] = points[:, :4]
                frames[count] = frame_no
                count += 1
        except _C3D_ERRORS as exc:
            raise DataFileError(
                path, f"damaged C3D data at frame {first + count} ({_why(exc)})"
            ) from None
    if count < expected:
        eof = any("end of file" in str(w.message) for w in caught)
        raise DataFileError(
            path, f"truncated C3D file: read {count} of the {expected} frames its header "
            f"declares{' (end of file)' if eof else ''}",
        )
    markers = data[..., :3] * UNITS_TO_MM[key]
    mask = (data[..., 3] >= 0) & np.all(np.isfinite(markers), axis=-1) & ~zero_is_dropped(
        data[..., :3]
    )
    times = (frames - first) / rate if rate > 0 else None
    return Recording(markers, labels, mask=mask, path=str(path), frame_numbers=frames,
                     times=times, rate=rate if rate > 0 else None,
                     source_units=units or "mm", format="c3d")


def _why(exc):
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
