"""Hand files: a readable TOML description of a :class:`~condyle.hand.Hand`, exact round trip.

Every number is written with Python's shortest round-tripping repr, so that
``Hand.from_file(h.to_file(path)) == h`` exactly. Units are in the key names.
A file looks like::

    format = "condyle-hand"
    version = 2
    side = "right"                      # or "left": the right hand's mirror image
    coupling = "contact"                # or "anatomical": the PIP-DIP coupling's angles

    [thumb]
    origin_mm = [-22.1, 11.9, 5.7]      # the first CMC axis, in the hand frame
    rotvec_rad = [...]                  # base frame to hand frame, axis * angle
    cmc_separation_mm = 4.6
    cmc_angle_rad = 1.5184...           # 87 deg
    cmc_pronation_coupling = 0.3026...  # conjunct pronation per CMC flexion, rad/rad
    across_mm = [...]                   # MCP Ad/Ab, MCP F/E, IP
    along_mm = [...]
    bones_mm = [47.69, 33.0, 26.9]      # metacarpal (CMC to MCP), proximal, distal
    limits_rad = [[-0.43, 0.78], ...]   # cmc_flexion .. ip_flexion

    [index]
    origin_mm = [...]                   # the MCP head's centre
    rotvec_rad = [...]
    alpha = 1.5                         # the PIP-DIP coupling's ratio
    across_mm = [a1, b2, b4, b5]
    along_mm = [c1, c2, c4, c5]
    bones_mm = [L0, L1, L2, L3]
    limits_rad = [[...], [...], [...], [...]]

A key the reader does not know is refused (with the nearest valid one), as
are magnitudes beyond what condyle accepts: lengths outside [1e-3, 1e4] mm,
origins beyond 1e4 mm of the wrist, angles (limits, rotation vectors, the CMC
angle) beyond :data:`~condyle._validation.MAX_ANGLE` rad, ``alpha`` outside
the finger file's range, and a ``version`` other than 1 or 2. Version 2 added
``coupling`` (default ``"contact"``, as :class:`~condyle.hand.Hand`); a version 1
file was written when the hand coupled contact angles, and is read so. The thumb's
``cmc_pronation_coupling`` (its metacarpal's conjunct pronation per radian of CMC
flexion, :class:`~condyle.hand.Thumb`) came later: a file without it, written
before, is read with the default coupling (:data:`~condyle.hand.thumb.CMC_PRONATION_COUPLING`),
the model condyle has since; its hand moves the thumb otherwise than it did then.
"""

from __future__ import annotations

import numpy as np

from .._validation import (
    MAX_ANGLE,
    CondyleError,
    DataFileError,
    as_positive,
)
from ..anatomy import COUPLING_FORMS
from ..fingerfile import check_alpha
from ..geometry import LENGTH_MAX, LENGTH_MIN
from ..joint import ABDUCTION, FLEXION, EllipticJoint
from ..tables import atomic_write_text
from ..tomlfile import check_keys, check_magnitude, key_line, read_toml
from .points import DIGIT_NAMES

__all__ = ["FORMAT_NAME", "format_hand", "hand_arguments", "scale_digit", "scale_hand",
           "write_hand"]

FORMAT_NAME = "condyle-hand"
FORMAT_VERSION = 2
#: The versions read: version 1 had no ``coupling`` key, and coupled contact angles (as
#: a version 2 file without one does).
READ_VERSIONS = (1, 2)
_VERSION_1_COUPLING = "contact"
_PLANES = (ABDUCTION, FLEXION, FLEXION, FLEXION)
#: Farthest a digit's origin may lie from the wrist, mm: the longest length a finger
#: may have (LENGTH_MAX); beyond it a simulator's arithmetic loses the hand.
MAX_ORIGIN = LENGTH_MAX
# The keys of each digit's table (the thumb's, a finger's).
_COMMON_KEYS = ("origin_mm", "rotvec_rad", "across_mm", "along_mm", "bones_mm", "limits_rad")
_THUMB_KEYS = (*_COMMON_KEYS, "cmc_separation_mm", "cmc_angle_rad", "cmc_pronation_coupling")
_FINGER_KEYS = (*_COMMON_KEYS, "alpha")
#: A digit's joints and lengths by field name (a finger's, then the thumb's own), mm:
#: what :func:`scale_digit` scales, either digit's by the fields it has.
_FINGER_JOINTS = ("abduction", "mcp", "pip", "dip")
_FINGER_BONES = ("metacarpal", "proximal", "intermediate", "distal")
_THUMB_JOINTS = ("mcp_abduction", "mcp", "ip")
_LENGTHS = (*_FINGER_BONES, "cmc_separation")


def _vec(values):
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def _digit_fields(hand, d):
    """(name, across, along, bones, limits, extra lines) of digit ``d``."""
    name = DIGIT_NAMES[d]
    if d == 0:
        t = hand.thumb
        joints = (t.mcp_abduction, t.mcp, t.ip)
        return (name, joints, (t.metacarpal, t.proximal, t.distal), t.limits,
                [f"cmc_separation_mm = {t.cmc_separation!r}",
                 f"cmc_angle_rad = {t.cmc_angle!r}  # {np.degrees(t.cmc_angle):.6g} deg",
                 f"cmc_pronation_coupling = {t.cmc_pronation_coupling!r}  # rad per rad of "
                 "CMC flexion"])
    f = hand.fingers[d - 1]
    return (name, (f.abduction, f.mcp, f.pip, f.dip),
            (f.metacarpal, f.proximal, f.intermediate, f.distal), f.limits,
            [f"alpha = {f.alpha!r}  # PIP over DIP, {hand.coupling} angles"])


def write_hand(hand, path):
    """Write ``hand`` to a TOML file (:func:`format_hand`), atomically."""
    atomic_write_text(path, format_hand(hand))


def format_hand(hand):
    """The text of ``hand``'s TOML file (what :func:`write_hand` writes)."""
    if not all(hasattr(hand, name) for name in ("side", "origins", "rotvecs", *DIGIT_NAMES)):
        raise CondyleError(f"Expected `hand` to be a Hand, got {type(hand).__name__}.")
    lines = ["# condyle hand: lengths in mm, angles in rad; the hand frame: origin at the wrist,",
             "# +z along the third metacarpal, +y palmar, x = y cross z",
             f'format = "{FORMAT_NAME}"', f"version = {FORMAT_VERSION}",
             f'side = "{hand.side}"',
             f'coupling = "{hand.coupling}"  # the PIP-DIP coupling\'s angles', ""]
    for d in range(5):
        name, joints, bones, limits, extra = _digit_fields(hand, d)
        lines += [f"[{name}]", f"origin_mm = {_vec(hand.origins[d])}",
                  f"rotvec_rad = {_vec(hand.rotvecs[d])}", *extra,
                  f"across_mm = {_vec(j.across for j in joints)}",
                  f"along_mm = {_vec(j.along for j in joints)}",
                  f"bones_mm = {_vec(bones)}",
                  "limits_rad = [" + ", ".join(_vec(row) for row in limits) + "]", ""]
    return "\n".join(lines)


def _numbers(table, key, where, section, shape):
    """The numbers at ``key``, of ``shape``, finite and within the bound of their unit."""
    path, text = where
    if key not in table:
        raise DataFileError(path, f"[{section}] is missing the key {key!r}")
    value = table[key]
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):  # OverflowError: an integer of 400 digits
        arr = None
    bad_type = arr is None or _has_bool(value)
    if bad_type or arr.shape != shape:
        raise DataFileError(path, f"[{section}] {key} = {value!r}: expected "
                            f"{'a number' if shape == () else f'numbers of shape {shape}'}",
                            line=key_line(text, section, key))
    if key == "origin_mm":
        check_magnitude(arr, MAX_ORIGIN, where, section, key, "mm")
    elif key.endswith("_mm"):
        check_magnitude(arr, LENGTH_MAX, where, section, key, "mm")
        if not np.all(arr >= LENGTH_MIN):
            raise DataFileError(path, f"[{section}] {key}: expected lengths of at least "
                                      f"{LENGTH_MIN:g} mm, got {arr.min():g}",
                                line=key_line(text, section, key))
    elif key.endswith("_rad"):
        check_magnitude(arr, MAX_ANGLE, where, section, key, "rad")
    else:
        check_magnitude(arr, np.inf, where, section, key, "")  # finite
    return arr


def _has_bool(value):
    if isinstance(value, list):
        return any(_has_bool(v) for v in value)
    return isinstance(value, bool | str)


def hand_arguments(path):
    """The keyword arguments of a :class:`~condyle.hand.Hand` read from a hand file.

    What :meth:`Hand.from_file <condyle.hand.Hand.from_file>` builds its hand from: a
    file written by :func:`write_hand`.

    Returns
    -------
    dict
        The five digits by name, each the keyword arguments of its digit (a
        :class:`~condyle.hand.Thumb`'s, four :class:`~condyle.finger.Finger`'s, with
        :class:`~condyle.joint.EllipticJoint` joints), which
        :meth:`Hand.from_file <condyle.hand.Hand.from_file>` builds; ``origins`` (5, 3) mm,
        ``rotvecs`` (5, 3) rad, ``side`` and ``coupling``. The file's format knows the
        digits' fields, not the digits: a value a digit rejects is the digit's to refuse.

    Raises
    ------
    DataFileError
        Unreadable TOML (with its line and column), an unknown key (with the
        nearest valid one), a missing section or key, a value of the wrong kind
        or shape, a magnitude beyond condyle's bounds (see the module), another
        ``version``, or a joint's semi-axis or a finger's ``alpha`` out of range, naming
        the digit.
    """
    data, text = read_toml(path, FORMAT_NAME, READ_VERSIONS)
    where = (path, text)
    version = data.get("version", READ_VERSIONS[0])
    top = ("format", "version", "side", *(("coupling",) if version >= 2 else ()))
    check_keys(data, (*top, *DIGIT_NAMES), where)
    side = data.get("side", "right")
    if side not in ("right", "left"):
        raise DataFileError(path, f"side = {side!r}: expected 'right' or 'left'")
    coupling = data.get("coupling", _VERSION_1_COUPLING)
    if coupling not in COUPLING_FORMS:
        raise DataFileError(path, f"coupling = {coupling!r}: expected "
                                  f"{' or '.join(map(repr, COUPLING_FORMS))}",
                            line=key_line(text, None, "coupling"))
    origins, rotvecs, digits = [], [], {}
    for d, name in enumerate(DIGIT_NAMES):
        table = data.get(name)
        if not isinstance(table, dict):
            raise DataFileError(path, f"missing section [{name}]")
        check_keys(table, _THUMB_KEYS if d == 0 else _FINGER_KEYS, where, name)
        k = 3 if d == 0 else 4
        get = lambda key, shape, t=table, n=name: _numbers(t, key, where, n, shape)  # noqa: E731
        origins.append(get("origin_mm", (3,)))
        rotvecs.append(get("rotvec_rad", (3,)))
        across, along = get("across_mm", (k,)), get("along_mm", (k,))
        bones = [float(v) for v in get("bones_mm", (k,))]
        limits = get("limits_rad", (k + 2 if d == 0 else 4, 2))
        planes = _PLANES[:3] if d == 0 else _PLANES
        try:
            joints = [EllipticJoint(p, float(a), float(b))
                      for p, a, b in zip(planes, across, along, strict=True)]
            if d == 0:
                digits[name] = dict(cmc_separation=float(get("cmc_separation_mm", ())),
                                    cmc_angle=float(get("cmc_angle_rad", ())),
                                    metacarpal=bones[0], mcp_abduction=joints[0],
                                    mcp=joints[1], ip=joints[2], proximal=bones[1],
                                    distal=bones[2], limits=limits)
                if "cmc_pronation_coupling" in table:  # else the Thumb's default
                    digits[name]["cmc_pronation_coupling"] = float(
                        get("cmc_pronation_coupling", ()))
            else:
                alpha = check_alpha(float(get("alpha", ())), where, name)
                digits[name] = dict(zip(_FINGER_JOINTS, joints, strict=True),
                                    **dict(zip(_FINGER_BONES, bones, strict=True)),
                                    alpha=alpha, limits=limits)
        except CondyleError as exc:
            if isinstance(exc, DataFileError):
                raise
            raise DataFileError(path, f"[{name}]: {exc}") from None
    return {**digits, "origins": np.array(origins), "rotvecs": np.array(rotvecs), "side": side,
            "coupling": coupling}


def scale_digit(digit, factor):
    """A thumb or finger with every length (bones, semi-axes, CMC separation) times ``factor``.

    Parameters
    ----------
    digit : Thumb or Finger
        Any digit with a ``replace``: its joints (:class:`~condyle.joint.EllipticJoint`
        fields) and lengths (``metacarpal``, ``proximal``, ``intermediate``, ``distal``,
        ``cmc_separation``, mm) are scaled, whichever of them it has.
    factor : float
        Positive.

    Returns
    -------
    Thumb or Finger
        The same kind of digit, scaled.
    """
    s = as_positive(factor, "factor")
    changes = {}
    for name in dict.fromkeys((*_FINGER_JOINTS, *_THUMB_JOINTS, *_LENGTHS)):
        value = getattr(digit, name, None)
        if isinstance(value, EllipticJoint):
            changes[name] = EllipticJoint(value.plane, value.across * s, value.along * s)
        elif value is not None and name in _LENGTHS:
            changes[name] = value * s
    return digit.replace(**changes)


def scale_hand(hand, factor, digits=None):
    """The hand with every length times ``factor``; with ``digits (5,)``, each digit's own
    lengths also times its factor (its placement on the palm only by ``factor``)."""
    k = np.ones(5) if digits is None else np.asarray(digits, dtype=float)
    parts = {name: scale_digit(getattr(hand, name), factor * k[d])
             for d, name in enumerate(DIGIT_NAMES)}
    return hand.replace(**parts, origins=hand.origins * factor)
