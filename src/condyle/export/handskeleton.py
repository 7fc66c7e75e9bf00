"""The hand as a skeleton: a palm, four placed fingers and a thumb of two skew CMC hinges.

:meth:`HandSkeleton.from_hand` lays a :class:`~condyle.Hand` out for the
exporters: a palm root body (the hand frame, a site at the wrist), each
finger's chain of :meth:`Skeleton.from_fingers` placed on it by the hand's
origin and rotation for that digit (the palm carries their metacarpals, no bone of its
own), and the thumb: two bodies turning on plain hinges about the CMC's two axes (the
second body on the second axis, offset along the first body's z by the axes'
separation, with a second hinge about its own axis for the metacarpal's conjunct
pronation, a :class:`ConjunctMovement` driven by CMC flexion), then the MCP's two
elliptic movements and the IP, written like a finger's joints. The state is the
hand's ``(..., 21)``; every body's frame is one of the hand's frames
(:data:`condyle.hand.model.HAND_FRAME_NAMES`), so a site is where condyle puts it.

A left hand (``hand.side == "left"``) is the right hand's skeleton reflected
in the hand frame's y-z plane (every transform conjugated by the reflection).

Masses: the hand weighs :data:`HAND_MASS_FRACTION` of the body's mass (de Leva
1996, Table 4: 0.61 % for men; 0.56 % for women), ``body_mass`` kg (default
:data:`DEFAULT_BODY_MASS`), shared among the bodies by volume: the palm a box
(:attr:`HandSkeleton.palm_box`), the bones capsules' cylinders.

Radii: the bones' capsules are an adult index finger's
(:data:`~condyle.export.skeleton.BONE_RADIUS_MM`), scaled down for a small
hand until no two bones that may collide come closer than
:data:`REST_CLEARANCE_MM` at the rest pose (the skeleton's default state), so
a simulation never starts in contact. The metacarpals lie in the palm's soft
tissue, side by side (the thumb's against the index's): they, and the palm
box, do not collide with one another, nor the box with the proximal phalanges,
which flex over the palm's soft edge.

de Leva P. (1996) Adjustments to Zatsiorsky-Seluyanov's segment inertia
parameters. J. Biomech. 29(9):1223-1230, doi:10.1016/0021-9290(95)00178-6.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeAlias

import numpy as np

from .._validation import CondyleError, as_finite_array
from ..finger import Finger
from ..fit.hand_result import HandFit
from ..hand.model import Hand
from ..hand.points import DIGIT_NAMES, FINGER_NAMES, HAND_FRAME_NAMES
from ..hand.tree import PRONATION_BODY, hand_tree, pronation_coupling
from ..tree.kinematics import fk
from .motion import JointMotionFit, fit_coupling, fit_joint_motion
from .skeleton import (
    BONE_RADIUS_MM,
    LANDMARK_PREFIX,
    TISSUE_DENSITY,
    VIRTUAL_INERTIA,
    VIRTUAL_MASS,
    Movement,
    Segment,
    Skeleton,
    bone_segment,
    checked_markers,
    finger_movements,
    finger_segments,
    shift,
    site,
)

if TYPE_CHECKING:
    from .._typing import ArrayLike

__all__ = ["PRONATION_NAME", "ConjunctMovement", "HandSkeleton", "HingeMovement", "Model",
           "as_skeleton"]

#: What the exporters take (:func:`as_skeleton`), for annotations (a string: free at run time).
Model: TypeAlias = "Finger | Hand | HandFit | Skeleton"

#: The palm's capsule radius, mm (a flat palm's half thickness).
PALM_RADIUS_MM = 12.0
#: The hand's mass as a fraction of the body's: de Leva (1996), Table 4, men.
HAND_MASS_FRACTION = 0.0061
#: The body mass assumed, kg: de Leva's (and Zatsiorsky's) male sample's mean.
DEFAULT_BODY_MASS = 73.0
#: A fitted hand's exported limits reach this far past its states' range, rad
#: (a degree): the export carries what the fit found.
FIT_LIMIT_MARGIN = float(np.radians(1.0))
#: The least distance between any two bones that may collide at rest, mm.
REST_CLEARANCE_MM = 1.0
#: The palm box ends this far short of the nearest MCP head (z), mm: the
#: proximal phalanges' capsules begin there.
PALM_SHORT_MM = 12.0
#: Rows of :meth:`HandSkeleton.as_theta`: one per digit, wide enough for the thumb's five
#: angles and its conjunct pronation.
_ROW = 6
#: The thumb metacarpal's conjunct pronation: its movement's name and row index.
PRONATION_NAME, _PRONATION_INDEX = "thumb_cmc_pronation", 5


@dataclass(frozen=True)
class HingeMovement(Movement):
    """A plain hinge (a CMC axis): the frame angle is the joint angle, no contact point.

    ``joint`` is None; ``axis`` is the unit hinge axis in the body's frame.
    """

    axis: tuple = (1.0, 0.0, 0.0)

    def state(self, theta):
        """Frame angle (theta itself) and a null contact point."""
        theta = np.asarray(theta, dtype=float)
        zero = np.zeros_like(theta)
        return theta, zero, zero


@dataclass(frozen=True)
class ConjunctMovement(HingeMovement):
    """A plain hinge driven by another movement: its angle is ``ratio`` times the
    ``driver``'s (the thumb metacarpal's conjunct pronation, ``ratio`` its
    :attr:`~condyle.hand.Thumb.cmc_pronation_coupling`): no angle of the state, no
    servo; the exporters tie it to its driver (:mod:`condyle.export.coupling`)."""

    driver: str = ""
    ratio: float = 0.0
    derived = True


def _hinge(name, index, axis, limits, cls=HingeMovement, **more):
    limits = np.array(limits, dtype=float)
    zero = np.zeros(1)
    motion = JointMotionFit(0.0, 0.0, limits.copy(), zero, zero, 0.0)  # a circle of radius 0
    default = float(np.clip(0.0, *limits))
    return cls(name, 0, index, None, limits, motion, default, tuple(float(a) for a in axis),
               **more)


def _virtual(name, parent, movement, offset, frame, sites=(), placement=None):
    inertia = np.full(3, VIRTUAL_INERTIA)
    return Segment(name, parent, movement, offset, placement, None, 0.0, VIRTUAL_MASS,
                   np.zeros(3), inertia, sites, 0, frame)


def _resized(seg, length, radius):
    """A bone segment with another radius: its cylinder's mass and inertia anew."""
    mass = TISSUE_DENSITY * np.pi * radius * radius * length
    side = mass * (3.0 * radius * radius + length * length) / 12.0
    return dataclasses.replace(seg, radius=radius, mass=mass,
                               inertia=np.array([side, side, 0.5 * mass * radius * radius]))


def _palm_box(tree):
    """The palm's box (centre, half sizes) in the hand frame, mm: across the four
    metacarpals (their radius beyond the outer two), from the wrist to short of
    the nearest MCP head, the palm's thickness (the heads: the hand tree's finger bases)."""
    heads = np.array([tree.body(f"{f}:base").placement[:3, 3] for f in FINGER_NAMES])
    r = BONE_RADIUS_MM["metacarpal"]
    lo = np.array([heads[:, 0].min() - r, heads[:, 1].min() - PALM_RADIUS_MM, 0.0])
    hi = np.array([heads[:, 0].max() + r, heads[:, 1].max() + PALM_RADIUS_MM,
                   heads[:, 2].min() - PALM_SHORT_MM])
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


def _segment_distance(p0, p1, q0, q1):
    """Least distance between segments p0-p1 and q0-q1 (mm), by sampling one and
    projecting onto the other: exact enough for a clearance of a millimetre."""
    t = np.linspace(0.0, 1.0, 65)[:, None]
    p = p0 + t * (p1 - p0)
    d = q1 - q0
    s = np.clip(((p - q0) @ d) / max(float(d @ d), 1e-300), 0.0, 1.0)[:, None]
    return float(np.linalg.norm(p - (q0 + s * d), axis=1).min())


def may_collide(a, b):
    """Whether two bone segments of the hand get a contact pair: not parent and
    child, not two metacarpals (side by side in the palm)."""
    if a.parent == b.name or b.parent == a.name:
        return False
    return not (a.name.endswith("metacarpal") and b.name.endswith("metacarpal"))


def _radius_scale(sk):
    """The largest factor on every capsule's radius that leaves REST_CLEARANCE_MM
    between any two bones that may collide at the rest pose."""
    q = np.array([m.default for m in sk.state_movements])
    frames = fk(sk.tree, q)
    bones = [s for s in sk.segments if s.bone is not None]
    ends = []
    for seg in bones:
        T = frames[sk.tree.body_index(sk.frame_name(seg))]
        ends.append([T[:3, :3] @ e + T[:3, 3] for e in seg.bone])
    # the bone-less abduction bodies sit between a metacarpal and its proximal phalanx
    parent = {s.name: s.parent for s in sk.segments}
    scale = np.inf
    for i, a in enumerate(bones):
        for j in range(i):
            b = bones[j]
            if parent.get(parent[a.name]) == b.name or parent.get(parent[b.name]) == a.name:
                continue
            if not may_collide(a, b):
                continue
            gap = _segment_distance(*ends[i], *ends[j]) - REST_CLEARANCE_MM
            scale = min(scale, max(gap, 0.0) / (a.radius + b.radius))
    return scale


def _thumb(tree):
    """The thumb's movements and segments, on the palm, read from the hand's tree. The
    metacarpal turns on two hinges at the second CMC axis: CMC abduction, then (with a
    coupling ``k``, the tree's) its conjunct pronation about its own -z by ``k`` q1
    (kernels.thumb.build's walk, ``Rz(-k q1)``), a :class:`ConjunctMovement`."""
    lim, rest = tree.limits, tree.rest
    names = [m for m in tree.dof_names if m.startswith("thumb_")]
    # the kernels turn by -q about x and about the second axis (kernels.thumb.build's
    # walk): the tree's skew joints' axes
    moves = [_hinge(names[k], k, tree.joint_of(names[k]).axis, lim[k]) for k in (0, 1)]
    k = pronation_coupling(tree)
    twist = None if k == 0.0 else _hinge(
        PRONATION_NAME, _PRONATION_INDEX, (0.0, 0.0, -1.0), np.sort(k * lim[0]),
        ConjunctMovement, driver=names[0], ratio=k)
    for index in (2, 3, 4):
        joint = tree.joint_of(names[index]).shape
        moves.append(Movement(names[index], 0, index, joint, lim[index].copy(),
                              fit_joint_motion(joint, lim[index]), float(rest[index])))
    segs = [_virtual("thumb_cmc_flexion", "palm", moves[0], 0.0, "cmc_flexion",
                     ((LANDMARK_PREFIX + "thumb_cmc", site(tree, "thumb_cmc", "thumb:base")),),
                     np.array(tree.body("thumb:base").placement))]
    hinge = tree.body("thumb:cmc_abduction" if twist is None else PRONATION_BODY)
    meta = bone_segment("thumb_metacarpal", "thumb_cmc_flexion", moves[1],
                        float(hinge.placement[2, 3]), shift(tree, "thumb:mcp_head"),
                        BONE_RADIUS_MM["metacarpal"],
                        ((LANDMARK_PREFIX + "thumb_mcp",
                          site(tree, "thumb_mcp", "thumb:cmc_abduction")),))
    segs.append(dataclasses.replace(meta, placement=np.array(hinge.placement),
                                    frame="cmc_abduction", twist=twist))
    segs.append(_virtual("thumb_abduction", "thumb_metacarpal", moves[2],
                         shift(tree, "thumb:mcp_head"), "mcp_abduction"))
    for name, parent, move, before, end, radius, lm, frame in (
            ("thumb_proximal", "thumb_abduction", moves[3], "mcp_centre", "ip_centre",
             BONE_RADIUS_MM["proximal"], "thumb_ip", "proximal"),
            ("thumb_distal", "thumb_proximal", moves[4], "ip_centre", "tip",
             BONE_RADIUS_MM["distal"], "thumb_tip", "distal")):
        seg = bone_segment(name, parent, move, shift(tree, f"thumb:{before}"),
                           shift(tree, f"thumb:{end}"), radius,
                           ((LANDMARK_PREFIX + lm, site(tree, lm, f"thumb:{frame}")),))
        segs.append(dataclasses.replace(seg, frame=frame))
    if twist is not None:  # in qpos order: after the metacarpal's first hinge
        moves.insert(2, twist)
    return moves, segs


@dataclass(frozen=True)
class HandSkeleton(Skeleton, hand=True):
    """A :class:`~condyle.Hand` as bodies, joints and sites (see the module).

    ``fingers`` holds the five digits (the thumb first), each movement's
    ``finger`` its digit's index in :data:`condyle.hand.model.DIGIT_NAMES`.

    Examples
    --------
    >>> import condyle
    >>> sk = HandSkeleton.from_hand(condyle.Hand.from_anthropometry(190.0, 85.0))
    >>> [m.name for m in sk.state_movements] == list(sk.hand.dof_names)
    True
    >>> [m.name for m in sk.movements if m.derived]   # the metacarpal's conjunct pronation
    ['thumb_cmc_pronation']
    >>> sk.segments[0].name, sk.segments[2].name
    ('palm', 'thumb_metacarpal')
    >>> np.round(sk.segments[2].movement.axis, 4) + 0.0   # the second CMC axis, 87 deg from x
    array([-0.0523, -0.9986,  0.    ])
    """

    hand: Hand | None = None
    #: The palm's box in the hand frame: centre and half sizes, mm.
    palm_box: tuple | None = None
    #: A free base's default pose (the hand frame in the world, mm), or None (identity).
    base_pose: np.ndarray | None = None
    #: A left hand: the right hand's skeleton with every frame reflected in x.
    mirrored: bool = False

    def _mirrored(self, hand):
        """The skeleton reflected in the hand frame's y-z plane, for the left ``hand``.

        A reflection is no rigid transform, but conjugating every transform by it
        (``S T S``, S = diag(-1, 1, 1)) is: points go to ``S p``, rotations to
        ``S R S``, a hinge's axis (a pseudovector) to ``-S a``; diagonal inertias
        stay. The joints' angles, and so ``qpos``, are the right hand's.
        """
        S = np.diag([-1.0, 1.0, 1.0])
        T4 = np.diag([-1.0, 1.0, 1.0, 1.0])
        new = {}
        for m in self.movements:
            new[id(m)] = (dataclasses.replace(m, axis=tuple(-S @ np.array(m.axis)))
                          if isinstance(m, HingeMovement) else m)
        segments = []
        for seg in self.segments:
            segments.append(dataclasses.replace(
                seg, movement=None if seg.movement is None else new[id(seg.movement)],
                placement=None if seg.placement is None else T4 @ seg.placement @ T4,
                twist=None if seg.twist is None else new[id(seg.twist)],
                bone=None if seg.bone is None else tuple(S @ e for e in seg.bone),
                com=S @ seg.com, sites=tuple((n, S @ p) for n, p in seg.sites)))
        box = None if self.palm_box is None else (S @ self.palm_box[0], self.palm_box[1])
        return dataclasses.replace(
            self, hand=hand, tree=hand_tree(hand), segments=tuple(segments), palm_box=box,
            mirrored=True,
            movements=tuple(new[id(m)] for m in self.movements),
            couplings=tuple((new[id(d)], new[id(p)], f) for d, p, f in self.couplings))

    @classmethod
    def from_fit(cls, fit, name="condyle_hand", body_mass=DEFAULT_BODY_MASS):
        """A fitted hand (:class:`condyle.fit.hand.HandFit`) with its skin markers.

        The markers keep the recording's names (the landmarks are ``lm_*``),
        each on the body rigid with the hand frame it was fitted in, at its
        fitted offset. Its motion is ``fit.q`` with the hand frame's pose
        ``fit.hand_frames`` (a free base).
        """
        markers = {m: (f, o) for m, f, o in zip(fit.markers, fit.frames, fit.offsets,
                                                strict=True)}
        seen = np.isfinite(fit.q).all(axis=1) & np.isfinite(
            fit.hand_frames.reshape(len(fit.q), -1)).all(axis=1)
        if not seen.any():
            raise CondyleError("The fit has no frame with a state and a hand frame.")
        q = fit.q[seen]
        lim = fit.hand.limits
        limits = np.column_stack([np.minimum(lim[:, 0], q.min(axis=0) - FIT_LIMIT_MARGIN),
                                  np.maximum(lim[:, 1], q.max(axis=0) + FIT_LIMIT_MARGIN)])
        hand = fit.hand.replace(
            thumb=fit.hand.thumb.replace(limits=limits[:5]),
            **{f: getattr(fit.hand, f).replace(limits=limits[1 + 4 * d: 5 + 4 * d])
               for d, f in enumerate(FINGER_NAMES, start=1)})
        sk = cls.from_hand(hand, name=name, body_mass=body_mass, markers=markers)
        return sk._posed(q[0], fit.hand_frames[seen][0])

    def _posed(self, q, pose):
        """The skeleton with its default pose at state ``q`` and the base at ``pose``."""
        rows = self.as_theta(q)
        new = {id(m): dataclasses.replace(m, default=float(rows[m.finger, m.index]))
               for m in self.movements}
        segments = tuple(s if s.movement is None else dataclasses.replace(
            s, movement=new[id(s.movement)],
            twist=None if s.twist is None else new[id(s.twist)]) for s in self.segments)
        couplings = tuple((new[id(d)], new[id(p)], f) for d, p, f in self.couplings)
        return dataclasses.replace(self, segments=segments, couplings=couplings,
                                   movements=tuple(new[id(m)] for m in self.movements),
                                   base_pose=np.array(pose, dtype=float))

    @classmethod
    def from_hand(cls, hand, name="condyle_hand", body_mass=DEFAULT_BODY_MASS, markers=None):
        """The hand's skeleton: palm, thumb, then the four fingers (index to little).

        Parameters
        ----------
        hand : Hand
        name : str
            The model's name.
        body_mass : float
            The body's mass, kg: the hand weighs :data:`HAND_MASS_FRACTION` of it.
        markers : dict of str to (str, array_like (3,)), optional
            Skin markers: name to (a hand frame of
            :data:`condyle.hand.model.HAND_FRAME_NAMES`, the point in it, mm).
        """
        if not isinstance(hand, Hand):
            raise CondyleError(f"Expected `hand` to be a Hand, got {type(hand).__name__}.")
        if getattr(hand, "side", "right") != "right":  # the right hand's, reflected
            right = cls.from_hand(hand.replace(side="right"), name=name, body_mass=body_mass)
            sk = right._mirrored(hand)
            return sk if markers is None else sk._with_markers(markers)
        if not (isinstance(body_mass, int | float) and 0 < body_mass < np.inf):
            raise CondyleError(f"Expected `body_mass` to be a positive number of kg, got "
                               f"{body_mass!r}.")
        tree = hand_tree(hand)
        palm_end = tree.body("middle:base").placement[:3, 3]  # the middle finger's MCP head
        palm = bone_segment("palm", "", None, 0.0, float(np.linalg.norm(palm_end)),
                            PALM_RADIUS_MM, ((LANDMARK_PREFIX + "wrist", np.zeros(3)),))
        # no capsule of its own: the metacarpals are the palm's bones, and a capsule
        # to the MCP heads would collide with the proximal phalanges
        palm = dataclasses.replace(palm, placement=np.eye(4), frame="hand", bone=None)
        movements, segments = _thumb(tree)
        segments.insert(0, palm)
        couplings = []
        for d, f in enumerate(FINGER_NAMES, start=1):
            moves = finger_movements(tree, f + "_", d)
            segs = finger_segments(tree, f + "_", moves, d, body_prefix=f + ":")
            segments += [dataclasses.replace(segs[0], parent="palm"), *segs[1:]]
            movements += moves
            couplings.append((moves[3], moves[2], fit_coupling(getattr(hand, f),
                                                               form=hand.coupling)))
        sk = cls(name, (hand.thumb, *hand.fingers), tuple(f + "_" for f in DIGIT_NAMES),
                 tuple(segments), tuple(movements), tuple(couplings), tree, hand=hand)
        if markers is not None:
            sk = sk._with_markers(markers)
        return sk._sized(float(body_mass))

    def _with_markers(self, markers):
        """The skeleton with skin markers on the bodies rigid with their frames."""
        checked = checked_markers(markers, "frame", HAND_FRAME_NAMES,
                                  "condyle.hand.model.HAND_FRAME_NAMES", "hand",
                                  set(self.site_names()))
        # two unrelated states: a frame is rigid with a body when their relative
        # pose is the same in both
        lim = self.tree.limits
        states = [lim[:, 0] + f * (lim[:, 1] - lim[:, 0]) for f in (0.31, 0.77)]
        frames = [fk(self.tree, q) for q in states]
        extra = {s.name: list(s.sites) for s in self.segments}
        for name, frame, point in checked:
            seg, rel = self._rigid_body(frame, frames)
            extra[seg.name].append((name, rel[:3, :3] @ point + rel[:3, 3]))
        return dataclasses.replace(self, segments=tuple(
            dataclasses.replace(s, sites=tuple(extra[s.name])) for s in self.segments))

    def _rigid_body(self, frame, frames):
        """The segment rigid with a hand frame (its own first), and the frame in its frame."""
        k = self.tree.body_index(frame)
        order = sorted(self.segments, key=lambda s: self.frame_name(s) != frame)
        for seg in order:
            j = self.tree.body_index(self.frame_name(seg))
            rel = [np.linalg.inv(f[j]) @ f[k] for f in frames]
            if np.allclose(rel[0], rel[1], rtol=0, atol=1e-9):
                return seg, rel[0]
        raise CondyleError(f"No body of the hand is rigid with frame {frame!r}.")

    def _sized(self, body_mass):
        """The capsules clear at rest, the palm a box, the masses de Leva's by volume."""
        scale = min(1.0, _radius_scale(self))
        box = _palm_box(self.tree)
        segments = []
        for seg in self.segments:
            if seg.name == "palm":
                size = 2.0 * box[1]
                mass = TISSUE_DENSITY * float(np.prod(size))
                inertia = mass / 12.0 * (np.sum(size**2) - size**2)
                seg = dataclasses.replace(seg, mass=mass, com=box[0].copy(), inertia=inertia)
            elif seg.bone is not None:
                length = float(np.linalg.norm(seg.bone[1] - seg.bone[0]))
                seg = _resized(seg, length, seg.radius * scale)
            segments.append(seg)
        virtual = [s.bone is None and s.name != "palm" for s in segments]
        fixed = sum(s.mass for s, v in zip(segments, virtual, strict=True) if v)
        factor = (HAND_MASS_FRACTION * body_mass - fixed) / sum(
            s.mass for s, v in zip(segments, virtual, strict=True) if not v)
        segments = [s if v else
                    dataclasses.replace(s, mass=s.mass * factor, inertia=s.inertia * factor)
                    for s, v in zip(segments, virtual, strict=True)]
        return dataclasses.replace(self, segments=tuple(segments), palm_box=box)

    @property
    def mass(self):
        """The hand's mass, kg."""
        return float(sum(s.mass for s in self.segments))

    def as_theta(self, theta: ArrayLike) -> np.ndarray:
        """Validate a hand state ``(..., 21)`` rad; rows per digit ``(..., 5, 6)`` (padded),
        the thumb's ending with its conjunct pronation (its coupling times CMC flexion)."""
        q = as_finite_array(theta, "theta", last=(21,))
        out = np.zeros((*q.shape[:-1], len(DIGIT_NAMES), _ROW))
        out[..., 0, :5] = q[..., :5]
        k = 0.0 if self.tree is None else pronation_coupling(self.tree)
        out[..., 0, _PRONATION_INDEX] = k * q[..., 0]
        for d in range(1, len(DIGIT_NAMES)):
            out[..., d, :4] = q[..., 1 + 4 * d: 5 + 4 * d]
        return out

    def frame_name(self, seg):
        """The hand frame (:data:`condyle.hand.model.HAND_FRAME_NAMES`) a segment's frame is."""
        return "hand" if seg.frame == "hand" else f"{DIGIT_NAMES[seg.finger]}:{seg.frame}"

    def site_positions(self, theta):
        """Every site where condyle puts it, in the hand frame, mm: ``(..., n_sites, 3)``."""
        q = as_finite_array(theta, "theta", last=(21,))
        frames = fk(self.tree, q)
        out = []
        for seg in self.segments:
            T = frames[..., self.tree.body_index(self.frame_name(seg)), :, :]
            for _, point in seg.sites:
                out.append(T[..., :3, :3] @ point + T[..., :3, 3])
        return np.stack(out, axis=-2)


@functools.lru_cache(maxsize=32)
def _finger_skeleton(finger):
    # the fits take tens of ms; qpos fills of one finger in a loop should not redo them
    return Skeleton.from_finger(finger)


def as_skeleton(model: Model) -> Skeleton:
    """A :class:`Skeleton` from a Finger, a Hand, a fitted hand (``HandFit``) or a Skeleton."""
    if isinstance(model, Skeleton):
        return model
    if isinstance(model, Finger):
        return _finger_skeleton(model)
    if isinstance(model, Hand):
        return HandSkeleton.from_hand(model)
    if isinstance(model, HandFit):
        return HandSkeleton.from_fit(model)
    raise CondyleError(
        f"Expected `model` to be a Finger, a Hand or a Skeleton, got {type(model).__name__}."
    )
