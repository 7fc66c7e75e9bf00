"""Input checks at the API edge: one helper per kind of input.

Every public function validates its arguments with these helpers, so that a
wrong input fails early with a message that names the argument and what was
expected, e.g. ``Expected `theta` to have shape (..., 4), got (3,).``
"""

from __future__ import annotations

import numbers
from pathlib import Path

import numpy as np

__all__ = [
    "CondyleError",
    "DataFileError",
    "as_angles",
    "as_finite_array",
    "as_markers",
    "as_points",
    "as_positive",
]


class CondyleError(ValueError):
    """A user-facing error: bad argument, bad file or bad option.

    The command line prints its message as one line and exits non-zero.
    """


class DataFileError(CondyleError):
    """A malformed input file, located by path and, where known, line and column.

    Parameters
    ----------
    path : str or Path
        The file.
    message : str
        What is wrong.
    line, column : int, optional
        1-based line (row) and column of the fault.
    """

    def __init__(self, path, message, *, line=None, column=None):
        self.path = str(path)
        self.line = line
        self.column = column
        self.reason = message
        where = self.path
        if line is not None:
            where += f", line {line}"
        if column is not None:
            where += f", column {column}"
        super().__init__(f"{where}: {message}")


def _shape_str(shape):
    return "(" + ", ".join(str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"


def as_finite_array(value, name, *, ndim_min=0, last=None, dtype=float):
    """Return `value` as a float array, checking its trailing shape and finiteness.

    Parameters
    ----------
    value : array_like
        The input.
    name : str
        The argument's name, for messages.
    ndim_min : int
        Minimum number of dimensions.
    last : tuple of int, optional
        Required trailing dimensions, e.g. ``(4,)`` or ``(5, 3)``.

    Raises
    ------
    CondyleError
        On a non-numeric value, a wrong shape, or a NaN or infinite entry.
    """
    try:
        arr = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise CondyleError(f"Expected `{name}` to be numeric, got {type(value).__name__}.") from exc
    if last is not None:
        expected = "(..., " + ", ".join(str(d) for d in last) + ")"
        if arr.ndim < len(last) or tuple(arr.shape[arr.ndim - len(last):]) != tuple(last):
            raise CondyleError(
                f"Expected `{name}` to have shape {expected}, got {_shape_str(arr.shape)}."
            )
    if arr.ndim < ndim_min:
        raise CondyleError(
            f"Expected `{name}` to have at least {ndim_min} dimension(s), "
            f"got shape {_shape_str(arr.shape)}."
        )
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        index = tuple(int(i) for i in bad)
        raise CondyleError(f"Expected `{name}` to be finite, got {arr[index]} at index {index}.")
    return arr


def as_angles(theta, name="theta", n=4):
    """Joint angles ``(..., n)`` in radians, finite."""
    return as_finite_array(theta, name, last=(n,))


def as_points(points, name="points"):
    """Points ``(..., 3)`` in millimetres, finite."""
    return as_finite_array(points, name, last=(3,))


def as_markers(markers, name="markers", n_markers=None):
    """Marker data ``(n_frames, n_markers, 3)`` mm; NaN allowed (dropped frames)."""
    arr = np.asarray(markers, dtype=float)
    if arr.ndim != 3 or arr.shape[-1] != 3:
        raise CondyleError(
            f"Expected `{name}` to have shape (n_frames, n_markers, 3), "
            f"got {_shape_str(arr.shape)}."
        )
    if n_markers is not None and arr.shape[1] != n_markers:
        raise CondyleError(
            f"Expected `{name}` to have {n_markers} markers, got {arr.shape[1]}."
        )
    if np.any(np.isinf(arr)):
        raise CondyleError(f"Expected `{name}` to hold no infinite values.")
    return arr


def as_positive(value, name, *, allow_zero=False):
    """A finite positive real scalar, returned as float."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real | np.generic):
        raise CondyleError(f"Expected `{name}` to be a number, got {value!r}.")
    value = float(value)
    if not np.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        kind = "non-negative" if allow_zero else "positive"
        raise CondyleError(f"Expected `{name}` to be finite and {kind}, got {value!r}.")
    return value


def as_path(path, name="path", *, must_exist=True):
    """A filesystem path; optionally check that it exists."""
    p = Path(path)
    if must_exist and not p.is_file():
        raise CondyleError(f"{p}: no such file (`{name}`).")
    return p
