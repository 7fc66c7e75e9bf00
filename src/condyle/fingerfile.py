"""Finger files: a readable TOML description of a :class:`~condyle.finger.Finger`.

The file names its units in its keys (``_mm``, ``_rad``, ``_deg``) and writes
every number with Python's shortest round-tripping repr, so that
``Finger.from_file(f.to_file(path)) == f`` exactly. A file looks like::

    # condyle finger: lengths in mm, angles in rad (degrees in the comments)
    format = "condyle-finger"
    version = 1
    alpha = 7.0  # PIP-DIP coupling: theta3 = alpha * theta4

    [abduction]  # MCP Ad/Ab, x-z plane: a1 across (x), c1 along (z)
    across_mm = 3.0
    along_mm = 3.0
    min_rad = -0.8726646259971648  # -50 deg
    max_rad = 0.8726646259971648  # 50 deg
    ...
    [bones]
    metacarpal_mm = 90.0  # L0
    ...

Limits may instead be written in degrees (``min_deg``, ``max_deg``), which is
easier by hand; the writer uses radians because that round-trips exactly. A
key the reader does not know is refused (with the nearest valid one), as are
magnitudes beyond what condyle accepts: lengths outside [1e-3, 1e4] mm, limits
beyond :data:`~condyle._validation.MAX_ANGLE` rad, ``alpha`` outside
[:data:`MIN_ALPHA`, :data:`MAX_ALPHA`], and a ``version`` other than 1.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._validation import MAX_ANGLE, CondyleError, DataFileError, as_finite_array
from .geometry import JOINT_NAMES, Geometry, check_length
from .tables import atomic_write_text
from .tomlfile import check_keys, check_magnitude, key_line, read_toml

__all__ = ["MAX_ALPHA", "MIN_ALPHA", "check_alpha", "finger_arguments", "format_finger",
           "write_finger"]

FORMAT_NAME = "condyle-finger"
FORMAT_VERSION = 1
#: Range of the PIP-DIP coupling ``alpha`` a file may give: the literature's are 1.1 to
#: 7; beyond this range one joint of the pair is frozen, which is a typo, not a finger.
MIN_ALPHA, MAX_ALPHA = 1e-3, 1e3

# A finger's joints: the file's section, the prefix of its semi-axes' fields in a
# :class:`~condyle.geometry.Geometry`, the section's comment.
_JOINTS = (
    ("abduction", "abd", "MCP Ad/Ab, x-z plane: a1 across (x), c1 along (z)"),
    ("mcp", "mcp", "MCP F/E, y-z plane: b2 across (y), c2 along (z)"),
    ("pip", "pip", "PIP F/E, y-z plane: b4 across (y), c4 along (z)"),
    ("dip", "dip", "DIP F/E, y-z plane: b5 across (y), c5 along (z)"),
)
_BONES = (
    ("metacarpal", "L0, drawn only"),
    ("proximal", "L1"),
    ("intermediate", "L2"),
    ("distal", "L3, to the fingertip"),
)
# A finger's joints and bones by name, what a finger file writes.
_FIELDS = (*(name for name, _, _ in _JOINTS), *(name for name, _ in _BONES))


def write_finger(finger, path):
    """Write ``finger`` (a :class:`~condyle.finger.Finger`) to the TOML file ``path``, atomically.

    ``path`` is a str or Path (``.toml`` by convention); the text is :func:`format_finger`'s.
    """
    atomic_write_text(path, format_finger(finger))


def format_finger(finger):
    """The text of ``finger``'s TOML file (what :func:`write_finger` writes)."""
    if not all(hasattr(finger, name) for name in ("alpha", "limits", *_FIELDS)):
        raise CondyleError(f"Expected `finger` to be a Finger, got {type(finger).__name__}.")
    lines = [
        "# condyle finger: lengths in mm, angles in rad (degrees in the comments)",
        f'format = "{FORMAT_NAME}"',
        f"version = {FORMAT_VERSION}",
        f"alpha = {finger.alpha!r}  # PIP-DIP coupling: theta3 = alpha * theta4",
        "",
    ]
    for k, (name, _, comment) in enumerate(_JOINTS):
        joint = getattr(finger, name)
        lo, hi = (float(v) for v in finger.limits[k])
        lines += [
            f"[{name}]  # {comment}",
            f"across_mm = {joint.across!r}",
            f"along_mm = {joint.along!r}",
            f"min_rad = {lo!r}  # {np.degrees(lo):.6g} deg",
            f"max_rad = {hi!r}  # {np.degrees(hi):.6g} deg",
            "",
        ]
    lines.append("[bones]")
    for name, comment in _BONES:
        lines.append(f"{name}_mm = {getattr(finger, name)!r}  # {comment}")
    return "\n".join(lines) + "\n"


# The keys a finger file may hold, per table.
_TOP_KEYS = ("format", "version", "alpha", *(name for name, _, _ in _JOINTS), "bones")
_JOINT_KEYS = ("across_mm", "along_mm", "min_rad", "max_rad", "min_deg", "max_deg")
_BONE_KEYS = tuple(f"{name}_mm" for name, _ in _BONES)


def _number(table, key, where, section, *, length=False):
    """The float at ``key``; ``where`` is (path, text). ``length``: a length in mm, bounded."""
    path, text = where
    if key not in table:
        raise DataFileError(path, f"[{section}] is missing the key {key!r}")
    value = table[key]
    line = key_line(text, None if section == "top level" else section, key)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DataFileError(path, f"[{section}] {key} = {value!r} is not a number", line=line)
    try:
        number = float(value)
    except OverflowError:  # an integer of hundreds of digits
        raise DataFileError(path, f"[{section}] {key}: an integer of {len(str(value))} digits "
                                  "is too large for a number", line=line) from None
    try:
        if length:
            return check_length(number, key)
        return float(as_finite_array(number, key))
    except CondyleError as exc:
        raise DataFileError(path, f"[{section}] {exc}", line=line) from None


def _limit(table, bound, where, section):
    rad, deg = f"{bound}_rad", f"{bound}_deg"
    if rad in table and deg in table:
        raise DataFileError(where[0], f"[{section}] gives both {rad} and {deg}; keep one")
    if deg in table:
        value = _number(table, deg, where, section)
        check_magnitude(value, np.degrees(MAX_ANGLE), where, section, deg, "deg")
        return float(np.radians(value))
    value = _number(table, rad, where, section)
    check_magnitude(value, MAX_ANGLE, where, section, rad, "rad")
    return value


def check_alpha(value, where, section, key="alpha"):
    """``value`` if within [:data:`MIN_ALPHA`, :data:`MAX_ALPHA`], else a located error."""
    if not MIN_ALPHA <= value <= MAX_ALPHA:
        path, text = where
        prefix = "" if section is None else f"[{section}] "
        raise DataFileError(path, f"{prefix}{key} = {value:g} is outside [{MIN_ALPHA:g}, "
                                  f"{MAX_ALPHA:g}]", line=key_line(text, section, key))
    return value


def finger_arguments(path):
    """The keyword arguments of :meth:`Finger.from_geometry` read from a finger file.

    What :meth:`Finger.from_file <condyle.finger.Finger.from_file>` builds its finger
    from: a file written by :func:`write_finger` (or by hand in the same layout). The
    file's numbers come back as data, the joints' semi-axes and the bones in a
    :class:`~condyle.geometry.Geometry` record: reading a file builds no joint.

    Parameters
    ----------
    path : str or Path
        The TOML file.

    Returns
    -------
    dict
        ``geometry`` (the :class:`~condyle.geometry.Geometry` of the four joints'
        semi-axes and the four bones, mm), ``alpha`` and ``limits`` (4, 2) rad.

    Raises
    ------
    DataFileError
        Unreadable TOML (with its line and column), an unknown key (with the
        nearest valid one), a missing section or key, a value that is not a
        finite number (also one too large for a float), a length outside
        [1e-3, 1e4] mm, a limit beyond 100 rad, an ``alpha`` outside
        [1e-3, 1e3] or another ``version``, naming the key and, where it can, the line.
    """
    path = Path(path)
    data, text = read_toml(path, FORMAT_NAME, FORMAT_VERSION)
    where = (path, text)
    check_keys(data, _TOP_KEYS, where)
    fields, limits = {}, []
    for k, (name, prefix, _) in enumerate(_JOINTS):
        table = data.get(name)
        if not isinstance(table, dict):
            raise DataFileError(path, f"missing section [{name}] ({JOINT_NAMES[k]})")
        check_keys(table, _JOINT_KEYS, where, name)
        fields[f"{prefix}_across"] = _number(table, "across_mm", where, name, length=True)
        fields[f"{prefix}_along"] = _number(table, "along_mm", where, name, length=True)
        limits.append((_limit(table, "min", where, name), _limit(table, "max", where, name)))
    bones = data.get("bones")
    if not isinstance(bones, dict):
        raise DataFileError(path, "missing section [bones]")
    check_keys(bones, _BONE_KEYS, where, "bones")
    fields.update({name: _number(bones, f"{name}_mm", where, "bones", length=True)
                   for name, _ in _BONES})
    alpha = (check_alpha(_number(data, "alpha", where, "top level"), where, None)
             if "alpha" in data else 7.0)
    try:
        geometry = Geometry.checked(**fields)
    except CondyleError as exc:
        raise DataFileError(path, str(exc)) from None
    return {"geometry": geometry, "alpha": alpha, "limits": np.array(limits)}
