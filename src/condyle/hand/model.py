"""The hand: a thumb and four condyle fingers placed on the palm.

The hand frame: the origin at the wrist, on the long axis of the third
(middle) metacarpal at the distal wrist crease; +z along that metacarpal,
distally; +y toward the palm; x = y cross z (toward the little finger of a
right hand, the hand condyle builds). Each digit has a base frame placed in
it by a rotation and an origin:

* a finger's base frame is its frame 0 (:class:`~condyle.Finger`): the
  origin at the MCP head's centre, +z along the metacarpal, +y palmar; the
  finger's chain runs from there;
* the thumb's base frame sits on its first CMC axis (:class:`Thumb`).

A hand's state is ``(..., 21)`` rad, named by :data:`DOF_NAMES`: the thumb's
five movements, then each finger's four (index, middle, ring, little). The state
holds each joint's own parameter (the paper's contact angle); the angles a person
reads are the anatomical, bone-to-bone ones (:meth:`Hand.to_anatomical`,
:mod:`condyle.anatomy`), and the limits are set in those. A left hand is the
mirror image of a right one (:mod:`condyle.hand.side`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from .. import anatomy
from .._typing import ArrayLike, Bones, PointSpec
from .._validation import CondyleError, DataFileError, as_angles, as_finite_array
from ..finger import Finger, in_limits
from ..kernels import chain, spatial
from . import anthropometry as anth
from . import handfile
from .points import (
    DIGIT_NAMES,
    DOF_NAMES,
    FINGER_NAMES,
    HAND_FRAME_NAMES,
    HAND_LANDMARK_NAMES,
    landmark_frame,
    resolve_points,
)
from .side import check_side, mirror_frames, mirror_points
from .thumb import Thumb

__all__ = ["DIGIT_NAMES", "DOF_NAMES", "FINGER_NAMES", "HAND_FRAME_NAMES",
           "HAND_LANDMARK_NAMES", "HAND_LIMITS_DEG", "Hand", "landmark_frame"]

#: Default finger limits, degrees, anatomical (bone to bone): MCP Ad/Ab, MCP, PIP and
#: DIP flexion (:data:`condyle.anatomy.FINGER_LIMITS_DEG`, where their sources are).
HAND_LIMITS_DEG = anatomy.FINGER_LIMITS_DEG
#: The fingers' PIP-DIP coupling ratio: the literature's, for unloaded flexion.
HAND_ALPHA = anatomy.PIP_DIP_RATIO
# Paper's elliptic set, (a1, c1, b2, c2, b4, c4, b5, c5) over its proximal segment (c1 + L1).
_ELLIPTIC_SHAPE = np.array([5.0, 2.5, 5.0, 10.0, 2.5, 5.0, 2.5, 5.0]) / 37.5


def _rotation(rotvec):
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(np.array(rotvec, dtype=float)).as_matrix()


def _rotvec(matrix):
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(np.array(matrix, dtype=float)).as_rotvec()


@dataclass(frozen=True, eq=False)
class Hand:
    """A thumb and four fingers on a palm, of a right or a left hand.

    Parameters
    ----------
    thumb : Thumb
    index, middle, ring, little : Finger
        Each with its own limits and PIP-DIP coupling ``alpha``.
    origins : array_like, shape (5, 3)
        Each digit's base frame origin in the hand frame, mm (thumb first).
    rotvecs : array_like, shape (5, 3)
        Each base frame's rotation to the hand frame, as a rotation vector
        (axis times angle, rad).
    side : {"right", "left"}
        The hand's side: a left hand is the right hand's mirror image in the hand
        frame's y-z plane (:mod:`condyle.hand.side`); its state means the same
        movements.
    coupling : {"anatomical", "contact"}
        The form of each finger's PIP-DIP coupling (ratio its ``alpha``): between the
        bone-to-bone angles, where the literature measured the ratio, or between the
        contact angles, the paper's form and the default
        (:data:`condyle.anatomy.COUPLING_FORMS`, which says why).

    Examples
    --------
    >>> hand = Hand.from_anthropometry(190.0, 85.0)
    >>> hand.n_dof, hand.dof_names[5]
    (21, 'index_mcp_abduction')
    >>> tips = hand.fk(np.zeros(21))
    >>> round(float(tips[2, 2]), 6)     # the straight middle fingertip: its MCP + 0.544 L
    188.1
    """

    thumb: Thumb
    index: Finger
    middle: Finger
    ring: Finger
    little: Finger
    origins: np.ndarray
    rotvecs: np.ndarray
    side: str = "right"
    coupling: str = "contact"

    def __post_init__(self) -> None:
        check_side(self.side)
        anatomy.check_coupling(self.coupling)
        if not isinstance(self.thumb, Thumb):
            raise CondyleError(f"Expected `thumb` to be a Thumb, got {type(self.thumb).__name__}.")
        for name in FINGER_NAMES:
            if not isinstance(getattr(self, name), Finger):
                raise CondyleError(f"Expected `{name}` to be a Finger, got "
                                   f"{type(getattr(self, name)).__name__}.")
        for name in ("origins", "rotvecs"):
            arr = as_finite_array(getattr(self, name), name).copy()
            if arr.shape != (5, 3):
                raise CondyleError(f"Expected `{name}` to have shape (5, 3), got {arr.shape}.")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        R = _rotation(self.rotvecs)
        R.setflags(write=False)
        self._R: np.ndarray  # not a field: set here (the hand is frozen)
        object.__setattr__(self, "_R", R)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_anthropometry(cls, hand_length: float, hand_breadth: float, *, elliptic: bool = True,
                           side: str = "right") -> Hand:
        """A hand from its length and breadth, mm (Buchholz et al. 1992 segment ratios).

        Parameters
        ----------
        hand_length : float
            Distal wrist crease to the middle fingertip, mm.
        hand_breadth : float
            Across the MCP heads of the index to little finger, mm.
        elliptic : bool
            Elliptic joints (the paper's elliptic proportions, scaled to each
            finger) or circles.
        side : {"right", "left"}

        See :mod:`condyle.hand.anthropometry` for the source and the layout.
        """
        L, B = anth.check_size(hand_length, hand_breadth)
        return cls._built(L, B, anth.segment_lengths(L), elliptic, check_side(side))

    @classmethod
    def from_bones(cls, *, thumb: Bones, index: Bones, middle: Bones, ring: Bones,
                   little: Bones, hand_breadth: float | None = None,
                   elliptic: bool = True, side: str = "right") -> Hand:
        """A hand from measured bone lengths, joint centre to joint centre, mm.

        Parameters
        ----------
        thumb : mapping or sequence
            ``metacarpal``, ``proximal``, ``distal`` (the metacarpal from the CMC
            to the MCP centre, the distal to the tip), by name or in that order.
        index, middle, ring, little : mapping or sequence
            ``metacarpal``, ``proximal``, ``middle``, ``distal``, likewise.
        hand_breadth : float, optional
            Across the MCP heads, mm, for the palm's layout; default the hand
            length (from the middle finger's bones) times
            :data:`~condyle.hand.anthropometry.BREADTH_PER_LENGTH`.
        elliptic : bool
            As :meth:`from_anthropometry`.
        side : {"right", "left"}

        The palm's layout is :meth:`from_anthropometry`'s for the hand length
        the middle finger's bones give (:func:`~condyle.hand.anthropometry.length_from_bones`).

        Examples
        --------
        >>> hand = Hand.from_bones(thumb=(46, 37, 30), index=(71, 47, 27, 18),
        ...                        middle=(71, 51, 32, 21), ring=(64, 46, 31, 20),
        ...                        little=(56, 39, 22, 18))
        >>> round(hand.index.proximal + hand.index.abduction.along, 6)   # centre to centre
        47.0
        >>> Hand.from_bones(thumb=(46, 37, 30), index=(71, -47, 27, 18), middle=(71, 51, 32, 21),
        ...                 ring=(64, 46, 31, 20), little=(56, 39, 22, 18))
        Traceback (most recent call last):
        ...
        condyle.errors.CondyleError: Expected `index.proximal` to be finite and positive, ...
        """
        seg = {name: anth.checked_bones(name, value) for name, value in
               (("thumb", thumb), ("index", index), ("middle", middle), ("ring", ring),
                ("little", little))}
        L = anth.length_from_bones(seg["middle"])
        B = L * anth.BREADTH_PER_LENGTH if hand_breadth is None else hand_breadth
        L, B = anth.check_size(L, B)
        return cls._built(L, B, seg, elliptic, check_side(side))

    @classmethod
    def _built(cls, L, B, seg, elliptic, side):
        """The hand of segment lengths ``seg`` (mm, joint centre to centre) on the palm of a
        hand ``L`` long and ``B`` broad, its limits the anatomical ones."""
        fingers = {}
        for f in FINGER_NAMES:
            meta, prox, mid, dist = seg[f]
            a1, c1, b2, c2, b4, c4, b5, c5 = _ELLIPTIC_SHAPE * prox
            if not elliptic:
                a1, b2, b4, b5 = c1, c2, c4, c5
            # Buchholz's segments run joint centre to joint centre: the chain's bones
            # are them less the contact offsets (c1, c4, c5).
            finger = Finger.from_paper(
                [a1, c1, c2, b2, b4, c4, c5, b5, meta, prox - c1, mid - c4, dist - c5],
                alpha=HAND_ALPHA)
            fingers[f] = finger.replace(limits=anatomy.finger_map(
                finger, anatomy.ABDUCTION_SIGN[f]).limits_from_anatomical(
                np.radians(HAND_LIMITS_DEG)))
        meta, prox, _, dist = seg["thumb"]
        thumb = Thumb.default(meta, prox, dist, elliptic=elliptic)
        thumb = thumb.replace(proximal=prox - thumb.mcp_abduction.along,
                              distal=dist - thumb.ip.along,
                              limits=anatomy.thumb_map(thumb).limits_from_anatomical(
                                  np.radians(anatomy.THUMB_LIMITS_DEG)))
        mcp, direction = anth.finger_layout(L, B)
        t_origin, t_R = anth.thumb_layout(L, B)
        rot = [t_R] + [anth.frame_from(d, np.array([0.0, 1.0, 0.0])) for d in direction]
        return cls(thumb=thumb, **fingers, origins=np.vstack([t_origin, mcp]),
                   rotvecs=_rotvec(np.array(rot)), side=side)

    @property
    def fingers(self) -> tuple[Finger, ...]:
        """The four fingers, index to little."""
        return tuple(getattr(self, f) for f in FINGER_NAMES)

    @property
    def rotations(self) -> np.ndarray:
        """Each digit's base-frame rotation to the hand frame, ``(5, 3, 3)``."""
        return self._R

    def replace(self, **changes: Any) -> Hand:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def circular(self) -> Hand:
        """The same hand with every elliptic joint made a circle, its anatomical limits kept.

        On a circle the contact angle is the bone angle, so each limit becomes the
        anatomical limit it stood for.
        """
        anat = self.anatomical_limits
        thumb = self.thumb.circular()
        thumb = thumb.replace(limits=anat[:5])
        fingers = {f: getattr(self, f).circular().replace(limits=anat[5 + 4 * k: 9 + 4 * k])
                   for k, f in enumerate(FINGER_NAMES)}
        return self.replace(thumb=thumb, **fingers)

    def mirrored(self) -> Hand:
        """The same hand of the other side (its mirror image)."""
        return self.replace(side="left" if self.side == "right" else "right")

    def scaled(self, factor: float) -> Hand:
        """The hand with every length (bones, semi-axes, placements) times ``factor``."""
        return handfile.scale_hand(self, factor)

    def __eq__(self, other):
        if not isinstance(other, Hand):
            return NotImplemented
        return (self.thumb == other.thumb and self.fingers == other.fingers
                and np.array_equal(self.origins, other.origins)
                and np.array_equal(self.rotvecs, other.rotvecs) and self.side == other.side
                and self.coupling == other.coupling)

    __hash__ = None  # type: ignore[assignment]  # equal by value, so unhashable

    # ------------------------------------------------------------------ files
    @classmethod
    def from_file(cls, path: str | Path) -> Hand:
        """Read a hand from a TOML file (:mod:`condyle.hand.handfile`).

        Raises
        ------
        DataFileError
            What :func:`~condyle.hand.handfile.hand_arguments` refuses.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "hand.toml"
        >>> hand = Hand.from_anthropometry(181.0, 83.0)
        >>> Hand.from_file(hand.to_file(path)) == hand
        True
        """
        args = handfile.hand_arguments(path)
        for name in DIGIT_NAMES:
            try:
                args[name] = (Thumb if name == "thumb" else Finger)(**args[name])
            except CondyleError as exc:
                raise DataFileError(path, f"[{name}]: {exc}") from None
        return Hand(**args)

    def to_file(self, path: str | Path) -> Path:
        """Write the hand to a TOML file; :meth:`from_file` reads it back exactly."""
        handfile.write_hand(self, path)
        return Path(path)

    # ------------------------------------------------------------------ state
    @property
    def dof_names(self) -> tuple[str, ...]:
        """The names of the state's 21 movements (:data:`DOF_NAMES`)."""
        return DOF_NAMES

    @property
    def n_dof(self) -> int:
        return len(DOF_NAMES)

    @property
    def limits(self) -> np.ndarray:
        """``(21, 2)`` rad: each movement's ``[min, max]``."""
        return np.vstack([self.thumb.limits] + [f.limits for f in self.fingers])

    @property
    def anatomy(self) -> anatomy.AnatomicalMap:
        """The :class:`~condyle.anatomy.AnatomicalMap` of the 21 movements."""
        return anatomy.AnatomicalMap.concatenate(
            [anatomy.thumb_map(self.thumb)] + [anatomy.finger_map(f, anatomy.ABDUCTION_SIGN[n])
                                               for n, f in zip(FINGER_NAMES, self.fingers,
                                                               strict=True)])

    @property
    def anatomical_limits(self) -> np.ndarray:
        """``(21, 2)`` rad: each movement's ``[min, max]`` as a bone-to-bone angle."""
        return self.anatomy.limits_to_anatomical(self.limits)

    def to_anatomical(self, q: ArrayLike, *, degrees: bool = False) -> np.ndarray:
        """The anatomical (bone-to-bone) angles ``(..., 21)`` of states ``(..., 21)`` rad.

        Exact (:mod:`condyle.anatomy`), in rad or, with ``degrees``, degrees.

        Examples
        --------
        >>> hand = Hand.from_anthropometry(190.0, 85.0)
        >>> q = hand.from_anatomical(np.full(21, 20.0), degrees=True)
        >>> np.allclose(hand.to_anatomical(q, degrees=True), 20.0, rtol=0, atol=1e-12)
        True
        """
        out = self.anatomy.to_anatomical(_state(q))
        return np.degrees(out) if degrees else out

    def from_anatomical(self, angles: ArrayLike, *, degrees: bool = False) -> np.ndarray:
        """States ``(..., 21)`` rad (contact angles) from anatomical angles ``(..., 21)``."""
        angles = as_angles(angles, "angles", n=21, degrees=degrees)
        return self.anatomy.from_anatomical(np.radians(angles) if degrees else angles)

    def within_limits(self, q: ArrayLike, tol: float = 0.0) -> np.ndarray:
        """Whether states ``(..., 21)`` lie within every limit (``tol`` rad of slack)."""
        return in_limits(_state(q), self.limits, tol)

    def clip(self, q: ArrayLike) -> np.ndarray:
        """States ``(..., 21)`` clipped into the limits, rad."""
        lim = self.limits
        return np.clip(_state(q), lim[:, 0], lim[:, 1])

    @property
    def coupling_records(self) -> np.ndarray:
        """Each finger's coupling, ``(4, 5)``: its ratio ``alpha``, then the semi-axes
        :func:`~condyle.anatomy.coupling_axes` gives for the hand's :attr:`coupling`."""
        return np.array([[f.alpha, *anatomy.coupling_axes(f, self.coupling)]
                         for f in self.fingers])

    def couple(self, q: ArrayLike) -> np.ndarray:
        """States with each finger's DIP set by its coupling (:attr:`coupling`).

        Examples
        --------
        >>> hand = Hand.from_anthropometry(190.0, 85.0).replace(coupling="anatomical")
        >>> a = hand.to_anatomical(hand.couple(np.full(21, 0.6)), degrees=True)
        >>> round(float(a[7] / a[8]), 12)             # index PIP over DIP, bone to bone
        1.5
        """
        out = _state(q).copy()
        for k, rec in enumerate(self.coupling_records):
            out[..., 8 + 4 * k] = anatomy.coupled_dip(rec[1:], rec[0], out[..., 7 + 4 * k])
        return out

    # ------------------------------------------------------------------ kinematics
    def fk(self, q: ArrayLike, *, degrees: bool = False, workers: int | None = None) -> np.ndarray:
        """The five tips (thumb, index, middle, ring, little) in the hand frame.

        Parameters
        ----------
        q : array_like, shape (..., 21)
            The state (:data:`DOF_NAMES`), rad (degrees with ``degrees=True``).
        workers : int, optional
            Threads sharing a large batch; default every core.

        Returns
        -------
        ndarray, shape (..., 5, 3)
            mm.
        """
        q = _state(q)
        if degrees:
            q = np.radians(q)
        flat = q.reshape(-1, 21)
        if not spatial.hand_tips_compiled(flat.shape[0]):  # no numba, or a small first call
            return self.landmarks(q)[..., [4, 8, 12, 16, 20], :]
        out = spatial.hand_tips([f.geometry for f in self.fingers], self._R[1:],
                                self.origins[1:], self.thumb.record, self._R[0],
                                self.origins[0], flat, workers=workers)
        out = out.reshape(*q.shape[:-1], 5, 3)
        return out if self.side == "right" else mirror_points(out)

    def frames(self, q: ArrayLike) -> np.ndarray:
        """Every frame in the hand frame, ``(..., 47, 4, 4)`` (:data:`HAND_FRAME_NAMES`)."""
        q = _state(q)
        parts = [spatial.thumb_frames(self.thumb.record, q[..., :5])]
        parts += [chain.frames(f.geometry, q[..., 5 + 4 * k: 9 + 4 * k])
                  for k, f in enumerate(self.fingers)]
        out = np.empty((*q.shape[:-1], len(HAND_FRAME_NAMES), 4, 4))
        out[..., 0, :, :] = np.eye(4)
        start = 1
        for d, part in enumerate(parts):
            P = np.eye(4)
            P[:3, :3], P[:3, 3] = self._R[d], self.origins[d]
            out[..., start:start + part.shape[-3], :, :] = P @ part
            start += part.shape[-3]
        return out if self.side == "right" else mirror_frames(out)

    def landmarks(self, q: ArrayLike) -> np.ndarray:
        """The 21 landmarks ``(..., 21, 3)`` mm in the hand frame (:data:`HAND_LANDMARK_NAMES`).

        In MediaPipe Hands' order: the wrist, then per digit (thumb first) its
        four joints to the tip. A finger's PIP and DIP are its ellipses'
        centres (as :meth:`Finger.landmarks`).
        """
        return self.points(q, HAND_LANDMARK_NAMES)

    def points(self, q: ArrayLike, points: PointSpec) -> np.ndarray:
        """Points fixed in the hand's frames, in the hand frame ``(..., k, 3)`` mm.

        ``points`` are landmark names (:data:`HAND_LANDMARK_NAMES`) or pairs
        ``(frame name, (x, y, z) mm in that frame)`` (:data:`HAND_FRAME_NAMES`).
        """
        return cast(np.ndarray, self.point_jacobian(q, points, jacobian=False))

    def jacobian(self, q: ArrayLike, points: PointSpec | None = None) -> np.ndarray:
        """The derivatives of points by the state, ``(..., k, 3, 21)`` mm/rad.

        ``points`` as in :meth:`points`; default the five tips.
        """
        if points is None:
            points = [f"{d}_tip" for d in DIGIT_NAMES]
        return self.point_jacobian(q, points)[1]

    def point_jacobian(self, q: ArrayLike, points: PointSpec, *,
                       jacobian: bool = True) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Points ``(..., k, 3)`` and, with ``jacobian``, their derivatives ``(..., k, 3, 21)``."""
        q = _state(q)
        spec = resolve_points(points)
        left = self.side == "left"
        if left:  # a left hand's point is the right hand's mirrored point, mirrored back
            spec = [(d, k, mirror_points(x)) for d, k, x in spec]
        batch = q.shape[:-1]
        pts = np.zeros((*batch, len(spec), 3))
        jac: Any = np.zeros((*batch, len(spec), 3, 21)) if jacobian else None
        for d in range(5):
            idx = [k for k, (digit, _, _) in enumerate(spec) if digit == d]
            if not idx:
                continue
            local = [(spec[k][1], spec[k][2]) for k in idx]
            if d == 0:
                p, J = spatial.thumb_points_and_jacobian(self.thumb.record, q[..., :5], local)
                cols = slice(0, 5)
            else:
                cols = slice(1 + 4 * d, 5 + 4 * d)
                p, J = spatial.finger_points_and_jacobian(self.fingers[d - 1].geometry,
                                                          q[..., cols], local)
            pts[..., idx, :] = p @ self._R[d].T + self.origins[d]
            if jacobian:
                jac[..., idx, :, cols] = np.einsum("ij,...kjc->...kic", self._R[d], J)
        for k, (digit, _, x) in enumerate(spec):
            if digit is None:
                pts[..., k, :] = x
        if left:
            pts = mirror_points(pts)
            if jacobian:
                jac[..., 0, :] *= -1.0
        return (pts, jac) if jacobian else pts


def _state(q: object) -> np.ndarray:
    # Bounded as a finger's angles are (Finger.fk): the unit is not known here (fk turns
    # degrees into radians after), so the looser bound, MAX_ANGLE in degrees, applies.
    return as_angles(q, "q", n=21)
