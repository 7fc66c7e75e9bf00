"""Motions for the simulators: OpenSim ``.mot`` files, read and written, and MuJoCo keyframes.

A ``.mot`` written here holds one unit per file: every angle in radians,
every length in metres, ``inDegrees=no``. OpenSim's ``inDegrees=yes`` is no
safe alternative for these models: OpenSim converts only the coordinates it
calls rotational (hinges and circles) and leaves the elliptic joints'
(``Coupled``) as they are, so its own IK output of an elliptic finger mixes
degrees and radians under ``inDegrees=yes``. :func:`read_mot` reads either,
converting exactly the columns OpenSim converted.

For MuJoCo, a motion is ``qpos`` rows (:func:`condyle.export.mjcf_qpos`),
saved as a ``.npy`` or written into the model as ``<keyframe>`` s
(``to_mjcf(..., keyframes=qpos)``).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._validation import CondyleError, DataFileError, as_finite_array
from ..tables import atomic_write
from .base import OSIM_BASE_COORDINATES, base_osim_values
from .handskeleton import as_skeleton
from .units import is_rotational

if TYPE_CHECKING:
    from .._typing import ArrayLike
    from ..finger import Finger
    from ..fit.hand_result import HandFit
    from ..hand.model import Hand
    from .handskeleton import Model
    from .skeleton import Skeleton

__all__ = ["osim_coordinates", "read_mot", "write_mot"]

#: The sampling rate assumed when no times are given, Hz.
DEFAULT_RATE = 100.0


def osim_coordinates(model: Model, theta: ArrayLike,
                     base_pose: ArrayLike | None = None) -> dict[str, np.ndarray]:
    """OpenSim coordinate values by name from condyle's angles (the same numbers, rad).

    With ``base_pose`` (``(..., 4, 4)``, mm: the root frame in the ground, for a
    model exported with ``base="free"``) the free base's six coordinates come
    first (:func:`condyle.export.base.base_osim_values`).

    Examples
    --------
    >>> import condyle
    >>> osim_coordinates(condyle.Finger.paper(), [0.1, 0.2, 0.3, 0.4])["pip_flexion"]
    0.3
    """
    sk = as_skeleton(model)
    theta = sk.as_theta(theta)
    out = {}
    if base_pose is not None:
        values = base_osim_values(base_pose)
        out = {n: values[..., k].item() if values.ndim == 1 else values[..., k]
               for k, n in enumerate(OSIM_BASE_COORDINATES)}
    out.update({m.name: theta[..., m.finger, m.index].item() if theta.ndim == 2 else
                theta[..., m.finger, m.index] for m in sk.movements})
    return out


def _rotational_names(model):
    sk = as_skeleton(model)
    return {*OSIM_BASE_COORDINATES[:3], *(m.name for m in sk.movements if is_rotational(m))}


def write_mot(model: Finger | Hand | HandFit | Skeleton, theta: ArrayLike, path: str | Path, *,
              times: ArrayLike | None = None, rate: float = DEFAULT_RATE,
              base_pose: ArrayLike | None = None,
              name: str = "condyle") -> int:
    """Write states as an OpenSim motion (``.mot``): radians and metres, ``inDegrees=no``.

    Parameters
    ----------
    model : Finger, Hand or Skeleton
        What was exported (its coordinates name the columns).
    theta : array_like, shape (n_frames, ...)
        condyle's angles per frame, rad (``(n, 4)`` a finger, ``(n, 21)`` a hand).
        Frames with a NaN (a fit's frames without a hand frame) are left out.
    path : str or Path
        The ``.mot`` file, written whole or not at all.
    times : array_like, shape (n_frames,), optional
        Each frame's time, s, increasing; default ``k / rate``.
    rate : float
        Frames per second when ``times`` is not given.
    base_pose : array_like, shape (n_frames, 4, 4), optional
        For a model exported with ``base="free"``: the root frame's pose per
        frame in the ground, mm. Its turns are unwrapped over time (no jumps of
        2 pi between frames).
    name : str
        The motion's name (the file's first line).

    Returns
    -------
    int
        The frames written.

    Examples
    --------
    >>> import condyle, tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "m.mot"
    >>> write_mot(condyle.Finger.paper(), [[0.0, 0.1, 0.2, 0.03]] * 3, path)
    3
    >>> path.read_text().splitlines()[4]
    'inDegrees=no'
    """
    sk = as_skeleton(model)
    theta = np.asarray(theta, dtype=float)
    if theta.ndim < 2:
        raise CondyleError(f"Expected `theta` to have shape (n_frames, ...), got {theta.shape}.")
    n = theta.shape[0]
    keep = np.isfinite(theta.reshape(n, -1)).all(axis=1)
    if base_pose is not None:
        pose = np.asarray(base_pose, dtype=float)
        if pose.shape != (n, 4, 4):
            raise CondyleError(f"Expected `base_pose` to have shape ({n}, 4, 4), got "
                               f"{pose.shape}.")
        keep &= np.isfinite(pose.reshape(n, -1)).all(axis=1)
    if times is None:
        if not (np.isfinite(rate) and rate > 0):
            raise CondyleError(f"Expected `rate` to be a positive number, got {rate!r}.")
        times = np.arange(n) / float(rate)
    times = as_finite_array(times, "times")
    if times.shape != (n,):
        raise CondyleError(f"Expected `times` to have shape ({n},), got {times.shape}.")
    if np.any(np.diff(times) <= 0):
        raise CondyleError("Expected `times` to increase.")
    if not keep.any():
        raise CondyleError("No frame to write: every frame has a NaN.")
    columns = osim_coordinates(sk, theta[keep], None if base_pose is None else pose[keep])
    if base_pose is not None:
        for coordinate in OSIM_BASE_COORDINATES[:3]:  # the base's turns continuous in time
            columns[coordinate] = np.unwrap(columns[coordinate])
    names = list(columns)
    table = np.column_stack([times[keep], *columns.values()])
    with atomic_write(Path(path)) as fh:
        fh.write(f"{name}\nversion=1\nnRows={len(table)}\nnColumns={len(names) + 1}\n"
                 "inDegrees=no\nendheader\n")
        fh.write("\t".join(["time", *names]) + "\n")
        for row in table:
            fh.write("\t".join(repr(float(v)) for v in row) + "\n")
    return int(keep.sum())


def read_mot(path: str | Path, model: Finger | Hand | HandFit | Skeleton | None = None,
             ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Read an OpenSim ``.mot`` or ``.sto`` into radians and metres.

    Parameters
    ----------
    path : str or Path
    model : Finger, Hand or Skeleton, optional
        Needed when the file says ``inDegrees=yes``: OpenSim wrote its
        rotational coordinates in degrees and the others (the elliptic joints)
        in radians, and only the model tells which is which.

    Returns
    -------
    times : ndarray, shape (n_rows,)
        s.
    columns : dict of str to ndarray (n_rows,)
        Every column but time, angles in rad.
    """
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except OSError as error:
        raise DataFileError(path, f"cannot read it ({error.strerror})") from None
    try:
        end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    except StopIteration:
        raise DataFileError(path, "no 'endheader' line: not an OpenSim motion") from None
    header = {k.strip().lower(): v.strip().lower() for k, _, v in
              (line.partition("=") for line in lines[:end]) if _}
    degrees = header.get("indegrees", "no") == "yes"
    if end + 1 >= len(lines):
        raise DataFileError(path, "no column names after 'endheader'", line=end + 1)
    names = lines[end + 1].split()
    if not names or names[0].lower() != "time":
        raise DataFileError(path, "expected the first column to be 'time'", line=end + 2)
    rows = []
    for k, line in enumerate(lines[end + 2:], start=end + 3):
        if not line.strip():
            continue
        try:
            row = [float(v) for v in line.split()]
        except ValueError:
            raise DataFileError(path, "a cell is not a number", line=k) from None
        if len(row) != len(names):
            raise DataFileError(path, f"expected {len(names)} cells, got {len(row)}", line=k)
        rows.append(row)
    table = np.array(rows, dtype=float).reshape(-1, len(names))
    columns = dict(zip(names[1:], table[:, 1:].T, strict=True))
    if degrees:
        if model is None:
            raise CondyleError(f"{path}: inDegrees=yes: give the model, which says which "
                               "columns OpenSim wrote in degrees.")
        for name in _rotational_names(model) & set(columns):
            columns[name] = np.radians(columns[name])
    return table[:, 0], columns
