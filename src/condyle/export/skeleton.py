"""The simulator-neutral description of a finger: bodies, joints, sites, masses.

Both exporters write the same description. A finger becomes five bodies in a
chain: the metacarpal (fixed to its parent), a small body for the MCP's
abduction/adduction, and the three phalanges. Every moving body's frame is
condyle's frame after its joint (the contact point, turned by the frame angle
phi), so a site placed on it is where condyle puts the landmark; the joint's
ellipse is centred ``offset`` mm along the parent body's z axis.

A skeleton holds any number of fingers, each under its own name prefix and
placed by a rigid transform on a common root body, so that a hand (digits on a
palm) is written by the same exporters: only the root and the placements
change.

The bodies, joints, limits and sites are read from the model's
:class:`~condyle.tree.model.KinematicTree` (:attr:`Skeleton.tree`), not from the
finger: a moving segment is a body of the tree with a joint, its ``offset`` the
fixed shift before it, its bone the fixed shift after it, its sites the tree's
landmarks there. The masses, capsules and motion fits are the skeleton's own.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._validation import CondyleError, as_finite_array
from ..finger import JOINT_NAMES, Finger
from ..joint import EllipticJoint, ellipse_contact
from ..tree.finger import finger_parts
from ..tree.kinematics import fk
from ..tree.model import Body, KinematicTree
from .motion import JointMotionFit, fit_coupling, fit_joint_motion

if TYPE_CHECKING:
    from .._typing import ArrayLike

__all__ = ["BODY_FRAMES", "BONE_RADIUS_MM", "LANDMARK_PREFIX", "TISSUE_DENSITY", "Movement",
           "Segment", "Skeleton", "checked_markers"]

#: Before every landmark's site and marker name (``lm_tip``, ``lm_index_tip``): apart from
#: a recording's skin markers, which often share the landmarks' names (``index_tip``).
LANDMARK_PREFIX = "lm_"

#: Bones' radii for the capsules and the masses, mm (an adult index finger's).
BONE_RADIUS_MM = {"metacarpal": 9.0, "proximal": 8.5, "intermediate": 7.5, "distal": 6.5}
#: Density of a finger segment (bone and soft tissue), kg/mm^3 (1100 kg/m^3).
TISSUE_DENSITY = 1.1e-6
#: The abduction body carries no bone; a small mass keeps its joints well posed, kg.
VIRTUAL_MASS = 1e-4
#: ... spread as a sphere of this radius, mm.
VIRTUAL_RADIUS_MM = 1.0
#: ... whose moment of inertia about any axis through its centre is this, kg mm^2 (a solid
#: sphere's 2/5 m r^2).
VIRTUAL_INERTIA = 0.4 * VIRTUAL_MASS * VIRTUAL_RADIUS_MM**2
#: The body and joint order of one finger: (body, movement index, bone, landmark).
_CHAIN = (
    ("abduction", 0, None, None),
    ("proximal", 1, "proximal", "pip"),
    ("intermediate", 2, "intermediate", "dip"),
    ("distal", 3, "distal", "tip"),
)
#: Each body's frame: the condyle frame (:data:`condyle.FRAME_NAMES`) it is.
BODY_FRAMES = {"metacarpal": "base", "abduction": "abduction", "proximal": "proximal",
               "intermediate": "intermediate", "distal": "distal"}


@dataclass(frozen=True)
class Movement:
    """One movement (one joint angle) of a finger.

    Attributes
    ----------
    name : str
        Unique name, ``prefix + condyle.JOINT_NAMES[index]``.
    finger : int
        Which finger of the skeleton.
    index : int
        Which angle of that finger's ``theta`` (0..3).
    joint : EllipticJoint
        The joint.
    limits : ndarray, shape (2,)
        The joint angle's range, rad.
    motion : JointMotionFit
        The contact point as polynomials of the frame angle.
    default : float
        The joint angle of the skeleton's default pose, rad: the straight
        finger, or the nearest pose within the limits and the coupling.
    """

    name: str
    finger: int
    index: int
    joint: EllipticJoint
    limits: np.ndarray
    motion: JointMotionFit
    default: float = 0.0

    #: Whether the movement is driven by another (a conjunct turn, no angle of the state).
    derived = False

    @property
    def phi_limits(self):
        """The frame angle's range, rad, shape (2,)."""
        return self.motion.phi_range

    def state(self, theta):
        """Frame angle phi (rad) and the contact point ``(u, z)`` (mm) at joint angles theta."""
        u, z, phi = ellipse_contact(self.joint.across, self.joint.along, theta)
        return phi, u, z


@dataclass(frozen=True)
class Segment:
    """One rigid body.

    Attributes
    ----------
    name, parent : str
        The body and its parent (``""`` for the skeleton's root).
    movement : Movement or None
        The joint that moves it relative to its parent (None: fixed to it).
    offset : float
        The joint's ellipse centre, mm along the parent's z axis.
    placement : ndarray, shape (4, 4) or None
        For a fixed body: its frame in the parent's, mm.
    bone : tuple of two (3,) arrays, or None
        The bone's axis from one end to the other in the body frame, mm.
    radius : float
        The bone's radius, mm.
    mass : float
        kg.
    com : ndarray, shape (3,)
        Centre of mass in the body frame, mm.
    inertia : ndarray, shape (3,)
        Principal moments about the centre of mass along the body's axes, kg mm^2.
    sites : tuple of (str, ndarray (3,))
        Named points in the body frame, mm.
    finger : int
        Which finger of the skeleton it belongs to.
    frame : str
        The condyle frame (:data:`condyle.FRAME_NAMES`) its frame is.
    twist : Movement or None
        A second hinge after ``movement``, about the same origin (the thumb
        metacarpal's conjunct pronation, :mod:`condyle.export.handskeleton`).
    """

    name: str
    parent: str
    movement: Movement | None
    offset: float
    placement: np.ndarray | None
    bone: tuple | None
    radius: float
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    sites: tuple
    finger: int = 0
    frame: str = "base"
    twist: Movement | None = None


def _cylinder(length, radius):
    """Mass (kg) and principal moments (kg mm^2) of a solid cylinder along z."""
    mass = TISSUE_DENSITY * np.pi * radius * radius * length
    side = mass * (3.0 * radius * radius + length * length) / 12.0
    return mass, np.array([side, side, 0.5 * mass * radius * radius])


def bone_segment(name, parent, movement, offset, length, radius, sites, start=0.0):
    mass, inertia = _cylinder(length, radius)
    ends = (np.array([0.0, 0.0, start]), np.array([0.0, 0.0, start + length]))
    com = np.array([0.0, 0.0, start + 0.5 * length])
    return Segment(name, parent, movement, offset, None, ends, radius, mass, com, inertia, sites)


@dataclass(frozen=True)
class Skeleton:
    """Fingers as bodies, joints and sites, ready for a simulator.

    Build it with :meth:`from_finger` (or :meth:`from_fingers` for several on
    one root body). Lengths in mm, masses in kg; the exporters convert to
    their simulators' units.

    Attributes
    ----------
    name : str
        The model's name.
    fingers : tuple of Finger
    prefixes : tuple of str
        Each finger's name prefix.
    segments : tuple of Segment
        Parents before children.
    movements : tuple of Movement
        Every joint angle, finger by finger in ``theta``'s order.
    couplings : tuple of (Movement, Movement, CouplingFit)
        ``(dip, pip, fit)`` per finger: the DIP follows the PIP.
    tree : KinematicTree
        The kinematic description the segments, movements and sites are read from:
        a root body (``"root"``), then each finger's bodies, named its prefix and its
        frame (:data:`condyle.FRAME_NAMES`), its state the movements'.

    Examples
    --------
    >>> import condyle
    >>> sk = Skeleton.from_finger(condyle.Finger.paper())
    >>> [s.name for s in sk.segments]
    ['metacarpal', 'abduction', 'proximal', 'intermediate', 'distal']
    >>> [m.name for m in sk.movements]
    ['mcp_abduction', 'mcp_flexion', 'pip_flexion', 'dip_flexion']
    >>> sk.site_names()
    ['lm_metacarpal_base', 'lm_mcp', 'lm_pip', 'lm_dip', 'lm_tip']
    """

    name: str
    fingers: tuple
    prefixes: tuple
    segments: tuple
    movements: tuple
    couplings: tuple
    tree: KinematicTree | None = None

    #: The skeleton of a whole hand, what :meth:`from_hand` builds: the subclass
    #: declared with ``hand=True`` (:class:`~condyle.export.handskeleton.HandSkeleton`,
    #: which ``condyle.export`` loads), so that the base needs no import of it.
    hand_type = None

    def __init_subclass__(cls, *, hand=False, **kwargs):
        super().__init_subclass__(**kwargs)
        if hand:
            Skeleton.hand_type = cls

    @classmethod
    def from_finger(cls, finger, name="condyle_finger", markers=None):
        """One finger, its frame 0 (the MCP head's centre) at the root's origin.

        Parameters
        ----------
        finger : Finger
        name : str
            The model's name.
        markers : dict of str to (str, array_like (3,)), optional
            More sites or markers beyond the landmarks, e.g. a fit's marker
            offsets: name to (body, point in that body's frame, mm). The bodies
            are :data:`BODY_FRAMES`' keys; a body's frame is the condyle frame
            it names.
        """
        return cls.from_fingers({"": (finger, np.eye(4), markers)}, name=name)

    @classmethod
    def from_fingers(cls, fingers, name="condyle_hand"):
        """Several fingers on one root body.

        Parameters
        ----------
        fingers : dict of str to (Finger, array_like (4, 4)[, markers])
            Name prefix (e.g. ``"index_"``) to the finger, the placement of
            its frame 0 in the root's frame (rotation and translation in mm)
            and optionally its extra markers (as in :meth:`from_finger`).
        name : str
            The model's name.
        """
        if not isinstance(fingers, dict) or not fingers:
            raise CondyleError("Expected `fingers` to be a non-empty dict of prefix to "
                               "(Finger, placement).")
        segments, movements, couplings = [], [], []
        bodies, dofs, marks = [Body("root", None, np.eye(4))], [], []
        for prefix, item in fingers.items():
            finger, placement, _ = (*item, None)[:3]
            if not isinstance(finger, Finger):
                raise CondyleError(
                    f"Expected a Finger for {prefix!r}, got {type(finger).__name__}."
                )
            placement = as_finite_array(placement, "placement", last=(4, 4))
            if placement.shape != (4, 4) or not np.allclose(
                placement[:3, :3] @ placement[:3, :3].T, np.eye(3), atol=1e-9
            ):
                raise CondyleError(f"Expected the placement of {prefix!r} to be a rigid (4, 4) "
                                   "transform.")
            parts = finger_parts(finger, body_prefix=prefix, dof_prefix=prefix, parent="root",
                                 placement=placement)
            bodies, dofs, marks = bodies + parts[0], dofs + parts[1], marks + parts[2]
        tree = KinematicTree(name, tuple(bodies), tuple(dofs), tuple(marks))
        for k, (prefix, item) in enumerate(fingers.items()):
            moves = finger_movements(tree, prefix, k)
            segments += add_markers(finger_segments(tree, prefix, moves, k), prefix,
                                    (*item, None)[2])
            movements += moves
            couplings.append((moves[3], moves[2], fit_coupling(item[0])))
        return cls(name, tuple(item[0] for item in fingers.values()), tuple(fingers),
                   tuple(segments), tuple(movements), tuple(couplings), tree)

    @classmethod
    def from_hand(cls, hand, name="condyle_hand", body_mass=None):
        """A :class:`~condyle.Hand`: palm, thumb (two CMC hinges) and four fingers.

        See :class:`condyle.export.handskeleton.HandSkeleton` (:attr:`hand_type`); its
        state is the hand's ``(..., 21)``, its mass a fraction of ``body_mass`` kg
        (default :data:`~condyle.export.handskeleton.DEFAULT_BODY_MASS`).
        """
        body = {} if body_mass is None else {"body_mass": body_mass}
        return Skeleton.hand_type.from_hand(hand, name=name, **body)

    @property
    def state_movements(self):
        """The movements of the state, in its order: all but the derived ones."""
        return tuple(m for m in self.movements if not m.derived)

    @property
    def derived_movements(self):
        """The movements tied to another (a coupled joint, no state of its own), in order."""
        return tuple(m for m in self.movements if m.derived)

    @property
    def max_error(self):
        """Worst contact-point error of each movement's polynomials, mm, by movement name."""
        return {m.name: m.motion.max_error for m in self.movements}

    def as_theta(self, theta: ArrayLike) -> np.ndarray:
        """Validate angles: ``(..., 4)`` for one finger, ``(..., n_fingers, 4)`` for several."""
        n = len(self.fingers)
        shape = (4,) if n == 1 else (n, 4)
        theta = as_finite_array(theta, "theta", last=shape)
        return theta[..., None, :] if n == 1 else theta

    def site_positions(self, theta):
        """Every site where condyle puts it, in the root frame, mm: ``(..., n_sites, 3)``.

        In :meth:`site_names` order, from the tree's frames
        (:func:`condyle.tree.kinematics.fk`; each body's frame is the condyle frame
        :data:`BODY_FRAMES` names).
        """
        theta = self.as_theta(theta)
        frames = fk(self.tree, theta.reshape(*theta.shape[:-2], -1))
        out = []
        for seg in self.segments:
            body = self.tree.body_index(self.prefixes[seg.finger] + seg.frame)
            T = frames[..., body, :, :]
            for _, point in seg.sites:
                out.append(T[..., :3, :3] @ point + T[..., :3, 3])
        return np.stack(out, axis=-2)

    def site_names(self):
        """Every site's name, body by body (a finger's landmarks in
        :data:`condyle.LANDMARK_NAMES` order, each after :data:`LANDMARK_PREFIX`,
        its extra markers on their bodies)."""
        return [name for seg in self.segments for name, _ in seg.sites]


def checked_markers(markers, word, places, shown, owner, taken, prefix=""):
    """Extra markers checked: each one's name, place and point.

    Parameters
    ----------
    markers : dict
        Name to ``(place, point)``: where the point is fixed (a body or a frame,
        one of ``places``) and the point there, shape (3,), mm.
    word : str
        What a place is (``"body"``, ``"frame"``), for the messages.
    places : collection of str
        The places a marker may be fixed in.
    shown : str
        How the messages name ``places``.
    owner : str
        What is exported (``"finger"``, ``"hand"``), for the messages.
    taken : set of str
        The site names already used; the markers' (``prefix + name``) are added.
    prefix : str
        Before each marker's name in ``taken``.

    Returns
    -------
    list of (str, str, ndarray)
        Each marker's name, place and point, shape (3,), mm, in ``markers``' order.

    Raises
    ------
    CondyleError
        If ``markers`` is not such a dict, a place is not in ``places``, or a name is taken.
    """
    if not isinstance(markers, dict):
        raise CondyleError(f"Expected `markers` to be a dict of name to ({word}, point).")
    out = []
    for name, spec in markers.items():
        try:
            place, point = spec
        except (TypeError, ValueError):
            raise CondyleError(f"Expected marker {name!r} to be ({word}, point).") from None
        if place not in places:
            raise CondyleError(f"Expected the {word} of marker {name!r} to be one of "
                               f"{shown}, got {place!r}.")
        if prefix + name in taken:
            raise CondyleError(f"Marker {name!r} is already a site of the {owner}.")
        taken.add(prefix + name)
        out.append((name, place, as_finite_array(point, f"markers[{name!r}]", last=(3,))))
    return out


def add_markers(segments, prefix, markers):
    """The finger's segments with extra named points added to their bodies."""
    if markers is None:
        return segments
    taken = {n for s in segments for n, _ in s.sites}
    extra = {s.name: list(s.sites) for s in segments}
    for name, body, point in checked_markers(markers, "body", BODY_FRAMES,
                                             str(tuple(BODY_FRAMES)), "finger", taken, prefix):
        extra[prefix + body].append((prefix + name, point.copy()))
    return [dataclasses.replace(s, sites=tuple(extra[s.name])) for s in segments]


def finger_movements(tree, prefix, k):
    """A finger's four movements, read from ``tree`` (its movements named ``prefix`` +
    :data:`condyle.JOINT_NAMES`), the ``k``-th finger of the skeleton; the default pose the
    tree's rest state."""
    rest, limits = tree.rest, tree.limits
    moves = []
    for index, name in enumerate(JOINT_NAMES):
        dof = tree.dof_index(prefix + name)
        joint = tree.joint_of(prefix + name).shape
        lim = limits[dof].copy()
        moves.append(Movement(prefix + name, k, index, joint, lim, fit_joint_motion(joint, lim),
                              float(rest[dof])))
    return moves


def shift(tree, name):
    """The fixed shift along z (mm) of body ``name`` of ``tree`` in its parent's frame."""
    return float(tree.body(name).placement[2, 3])


def site(tree, landmark, body):
    """A landmark of ``tree`` as a site of segment ``body``: its point in that body's frame,
    mm (the landmark is fixed in the body or in a fixed child of it)."""
    lm = tree.landmark(landmark)
    if lm.body == body:
        return np.array(lm.point, dtype=float)
    T = tree.body(lm.body).placement
    return T[:3, :3] @ lm.point + T[:3, 3]


def finger_segments(tree, prefix, moves, k, body_prefix=None):
    """A finger's five segments, read from ``tree``: its bodies ``body_prefix + frame``
    (default ``prefix``), its landmarks ``prefix + name``, the base placed on the root."""
    zero = np.zeros(3)
    bp = prefix if body_prefix is None else body_prefix
    name = bp + "base"
    L0 = -float(tree.landmark(prefix + "metacarpal_base").point[2])
    base = bone_segment(prefix + "metacarpal", "", None, 0.0, L0, BONE_RADIUS_MM["metacarpal"],
                        tuple((LANDMARK_PREFIX + prefix + n, site(tree, prefix + n, name))
                              for n in ("metacarpal_base", "mcp")), start=-L0)
    base = dataclasses.replace(base, placement=np.array(tree.body(name).placement), finger=k)
    out = [base]
    parent = base.name
    for body, index, bone, landmark in _CHAIN:
        # the joint's ellipse centre: the fixed shift before the moving body (none after the
        # base: the Ad/Ab ellipse is centred on frame 0)
        before = tree.body(bp + body).parent
        offset = 0.0 if before == name else shift(tree, before)
        if bone is None:
            inertia = np.full(3, VIRTUAL_INERTIA)
            seg = Segment(prefix + body, parent, moves[index], offset, None, None, 0.0,
                          VIRTUAL_MASS, zero, inertia, ())
        else:
            end = next(b.name for b in tree.bodies if b.parent == bp + body)
            seg = bone_segment(prefix + body, parent, moves[index], offset, shift(tree, end),
                               BONE_RADIUS_MM[body],
                               ((LANDMARK_PREFIX + prefix + landmark,
                                 site(tree, prefix + landmark, bp + body)),))
        seg = dataclasses.replace(seg, finger=k, frame=BODY_FRAMES[body])
        out.append(seg)
        parent = seg.name
    return out
