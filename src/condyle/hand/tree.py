"""The hand as one :class:`~condyle.tree.model.KinematicTree` (:func:`condyle.tree.build.as_tree`).

The root is the hand frame; the thumb's bodies and each finger's nine hang from it,
named as the hand's frames (:data:`condyle.hand.points.HAND_FRAME_NAMES`), the degrees of
freedom as the state (:data:`condyle.hand.points.DOF_NAMES`). The thumb's chain
(:mod:`condyle.kernels.thumb`)::

    T = Rx(-q1) Tz(d) Ra(q2) Rz(-k q1) Tz(L0 - d) J_abd(q3) Tz(-c2) J_fe(q4) Tz(L1) J_fe(q5) Tz(L2)

is two skew joints (the CMC's axes: ``-x``, and ``-a`` at the CMC angle to it, placed
``d`` further along the metacarpal), the metacarpal's conjunct pronation ``Rz(-k q1)`` (a
coupled skew joint: no degree of freedom, its angle a
:class:`~condyle.tree.model.Coupling` of CMC flexion's, on one more body,
:data:`PRONATION_BODY`; none when ``k = 0``), then elliptic ones as a finger's. A left
hand is the right one's tree, ``reflected``. The landmarks are the hand's 21
(:data:`~condyle.hand.points.HAND_LANDMARK_NAMES`), then each digit's metacarpal base (the
thumb's fixed in its metacarpal, ``L0`` behind its head). :func:`hand_records` packs, from
a hand's tree, every record the compiled hand kernels take; the solvers read those.
"""

from __future__ import annotations

import weakref
from typing import Any, NamedTuple

import numpy as np

from .. import anatomy
from ..errors import CondyleError
from ..geometry import FRAME_NAMES, THUMB_DOF_NAMES, THUMB_FRAME_NAMES
from ..kernels.spatial import THUMB_FIELDS
from ..tree.finger import finger_geometry, finger_parts
from ..tree.model import Body, Coupling, Dof, Joint, KinematicTree, Landmark, translation
from .points import DIGIT_NAMES, FINGER_NAMES, HAND_LANDMARK_NAMES, landmark_frame

__all__ = ["PRONATION_BODY", "HandRecords", "hand_records", "hand_records_of",
           "hand_tips_arguments", "hand_tree", "pronation_coupling", "thumb_parts",
           "thumb_record"]

#: The thumb metacarpal's body between its CMC abduction hinge and its conjunct pronation
#: (a tree's only body not named as a hand frame; :func:`thumb_parts`).
PRONATION_BODY = "thumb:cmc_abduction_hinge"


def _placement(R, p):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def thumb_parts(thumb: Any, parent: str = "hand",
                placement: np.ndarray | None = None) -> tuple[list[Body], list[Dof]]:
    """The thumb's bodies (``"thumb:" + THUMB_FRAME_NAMES``, and :data:`PRONATION_BODY`
    when it pronates) and five degrees of freedom.

    ``placement`` ``(4, 4)`` puts its base frame on ``parent`` (default the identity).
    With a conjunct pronation (``k = thumb.cmc_pronation_coupling`` non-zero), the
    metacarpal is two bodies: :data:`PRONATION_BODY` turns on the CMC abduction hinge,
    and ``"thumb:cmc_abduction"``, its child at the same origin, on a coupled skew joint
    (no degree of freedom) about ``(0, 0, -sign k)`` by ``|k|`` times CMC flexion
    (kernels.thumb.build's walk, ``Rz(-k q1)``): every body named as a hand frame is that frame
    (:meth:`condyle.hand.Hand.frames`, the pronation included). With ``k = 0`` the thumb
    is the ten bodies, ``"thumb:cmc_abduction"`` on the abduction hinge.
    """
    names = [f"thumb_{n}" for n in THUMB_DOF_NAMES]
    _, _, _, a2 = thumb.cmc_axes()
    d, L0 = thumb.cmc_separation, thumb.metacarpal
    # each frame: its placement in the previous one and its joint
    chain = (
        (np.eye(4) if placement is None else placement, None),
        (np.eye(4), Joint("skew", names[0], axis=(-1.0, 0.0, 0.0))),
        (translation(z=d), Joint("skew", names[1], axis=tuple(-a2))),
        (translation(z=L0 - d), None),
        (np.eye(4), Joint.of_ellipse(thumb.mcp_abduction, names[2])),
        (translation(z=-thumb.mcp.along), None),
        (np.eye(4), Joint.of_ellipse(thumb.mcp, names[3])),
        (translation(z=thumb.proximal), None),
        (np.eye(4), Joint.of_ellipse(thumb.ip, names[4])),
        (translation(z=thumb.distal), None),
    )
    bodies, up, k = [], parent, thumb.cmc_pronation_coupling
    for frame, (T, joint) in zip(THUMB_FRAME_NAMES, chain, strict=True):
        if frame == "cmc_abduction" and k != 0.0:  # the hinge, then the pronation
            bodies.append(Body(PRONATION_BODY, up, T, joint))
            up, T = PRONATION_BODY, np.eye(4)
            joint = Joint("skew", None, axis=(0.0, 0.0, -float(np.sign(k))),
                          coupling=Coupling(names[0], 1.0 / abs(k)))
        bodies.append(Body(f"thumb:{frame}", up, T, joint))
        up = f"thumb:{frame}"
    dofs = [Dof(n, tuple(float(x) for x in thumb.limits[j])) for j, n in enumerate(names)]
    return bodies, dofs


def hand_tree(hand: Any, name: str = "hand") -> KinematicTree:
    """The tree of a :class:`~condyle.Hand`: its state, frames, limits and couplings.

    Examples
    --------
    >>> import condyle
    >>> tree = hand_tree(condyle.Hand.from_anthropometry(190.0, 85.0))
    >>> len(tree.bodies), tree.n_dof, tree.body("thumb:cmc_abduction").joint.kind
    (48, 21, 'skew')
    """
    R, o = hand.rotations, hand.origins
    bodies, dofs = thumb_parts(hand.thumb, "hand", _placement(R[0], o[0]))
    bodies.insert(0, Body("hand", None, np.eye(4)))
    bases = [Landmark("thumb_metacarpal_base", "thumb:mcp_head",
                      np.array([0.0, 0.0, -hand.thumb.metacarpal]))]
    for d, f in enumerate(FINGER_NAMES, start=1):
        b, q, marks = finger_parts(getattr(hand, f), body_prefix=f"{f}:", dof_prefix=f"{f}_",
                                   parent="hand", placement=_placement(R[d], o[d]),
                                   abduction_sign=anatomy.ABDUCTION_SIGN[f], form=hand.coupling)
        bodies += b
        dofs += q
        bases += [m for m in marks if m.name.endswith("_metacarpal_base")]
    marks = []
    for n in HAND_LANDMARK_NAMES:
        digit, k = landmark_frame(n)
        frames = THUMB_FRAME_NAMES if digit == 0 else FRAME_NAMES
        body = "hand" if digit is None else f"{DIGIT_NAMES[digit]}:{frames[k]}"
        marks.append(Landmark(n, body, np.zeros(3)))
    return KinematicTree(name, tuple(bodies), tuple(dofs), tuple(marks + bases),
                         reflected=hand.side == "left")


def pronation_coupling(tree: KinematicTree) -> float:
    """The thumb metacarpal's conjunct pronation per CMC flexion ``k`` (rad/rad) of a hand's
    ``tree``: read from the coupled joint of ``"thumb:cmc_abduction"`` (about
    ``(0, 0, -sign k)`` by ``|k|`` times CMC flexion, :func:`thumb_parts`), 0 without one.

    Examples
    --------
    >>> import condyle
    >>> hand = condyle.Hand.from_anthropometry(190.0, 85.0)
    >>> round(pronation_coupling(hand_tree(hand)) * 76, 9)
    23.0
    """
    joint = tree.body("thumb:cmc_abduction").joint
    if joint is None or joint.axis is None or joint.coupling is None or joint.dof is not None:
        return 0.0  # the abduction hinge itself
    return float(-joint.axis[2] / joint.coupling.ratio)


def thumb_record(tree: KinematicTree) -> tuple[float, ...]:
    """The thumb's kernel record (:data:`~condyle.kernels.spatial.THUMB_FIELDS`), read from
    the bodies ``"thumb:" + frame`` of ``tree`` (the metacarpal its base landmark's distance
    behind the head; the CMC angle the second axis's direction and the pronation the
    coupling's, to rounding, exact for the anthropometric thumb's): what a kernel reading
    the tree would pack.

    Examples
    --------
    >>> import condyle
    >>> hand = condyle.Hand.from_anthropometry(190.0, 85.0)
    >>> np.allclose(thumb_record(hand_tree(hand)), hand.thumb.record, rtol=0, atol=1e-12)
    True
    """
    def body(frame):
        return tree.body(f"thumb:{frame}")

    k = pronation_coupling(tree)
    hinge = body(PRONATION_BODY.removeprefix("thumb:") if k else "cmc_abduction")
    axis = -np.array(hinge.joint.axis)  # the second axis, (cos g, sin g, 0)
    d = hinge.placement[2, 3]
    values = {"cmc_separation": d, "cmc_angle": np.arctan2(axis[1], axis[0]),
              "metacarpal": -tree.landmark("thumb_metacarpal_base").point[2],
              "proximal": body("ip_centre").placement[2, 3],
              "distal": body("tip").placement[2, 3], "cmc_pronation_coupling": k}
    for prefix, frame in (("abd", "mcp_abduction"), ("mcp", "proximal"), ("ip", "distal")):
        shape = body(frame).joint.shape
        values[f"{prefix}_across"], values[f"{prefix}_along"] = shape.across, shape.along
    return tuple(float(values[name]) for name in THUMB_FIELDS)


class HandRecords(NamedTuple):
    """The parameters the compiled hand kernels take, packed from a right hand's tree
    (:func:`hand_records`; a left hand's tree packs its right hand's).

    Attributes
    ----------
    records : tuple
        Each digit's kernel record, thumb first: the thumb's
        (:data:`~condyle.kernels.spatial.THUMB_FIELDS`, mm and rad), then each finger's
        :class:`~condyle.geometry.Geometry` (mm).
    rotations : ndarray, shape (5, 3, 3)
        Each digit's base-frame rotation to the hand frame.
    origins : ndarray, shape (5, 3)
        Each digit's base-frame origin in the hand frame, mm.
    limits : ndarray, shape (21, 2)
        Each degree of freedom's ``[min, max]``, rad.
    couplings : ndarray, shape (4, 5)
        Each finger's PIP-DIP coupling: its ratio, then the four semi-axes of its form, mm
        (:attr:`condyle.Hand.coupling_records`).
    """

    records: tuple
    rotations: np.ndarray
    origins: np.ndarray
    limits: np.ndarray
    couplings: np.ndarray


def hand_records(tree: KinematicTree) -> HandRecords:
    """Every record the compiled hand kernels take, packed from a hand's ``tree``.

    Examples
    --------
    >>> import condyle
    >>> hand = condyle.Hand.from_anthropometry(190.0, 85.0)
    >>> rec = hand_records(hand_tree(hand))
    >>> rec.records[0] == hand.thumb.record, rec.records[1] == hand.index.geometry
    (True, True)
    >>> bool(np.array_equal(rec.couplings, hand.coupling_records))
    True
    """
    bases = [tree.body(f"{d}:base").placement for d in DIGIT_NAMES]
    couplings = []
    for f in FINGER_NAMES:
        joint = tree.body(f"{f}:distal").joint
        if joint is None or joint.coupling is None:
            raise CondyleError(f"Expected body '{f}:distal' of `tree` to have a coupled joint "
                               f"(the PIP-DIP coupling).")
        couplings.append(joint.coupling)
    arrays = (np.array([T[:3, :3] for T in bases]), np.array([T[:3, 3] for T in bases]),
              tree.limits, np.array([[c.ratio, *c.axes] for c in couplings]))
    for a in arrays:
        a.setflags(write=False)  # read-only, as the hand's own: records may be shared
    return HandRecords(
        (thumb_record(tree), *(finger_geometry(tree, f"{f}:", f"{f}_") for f in FINGER_NAMES)),
        *arrays)


#: The last Hand :func:`hand_records_of` packed (a weak reference) and its records: a Hand
#: is immutable, and a solve a frame of the same hand builds its tree once.
_last: tuple = (None, None)


def hand_records_of(model: Any) -> HandRecords:
    """:func:`hand_records` of a Hand's tree (:func:`hand_tree`, what
    :func:`condyle.tree.build.as_tree` builds of it) or of a hand's tree as it is.

    What the hand's solvers read, here rather than over :mod:`condyle.tree.build`: the
    fit and the IK stand on this module's floor, and the entry's one floor higher would
    add a floor under them. A tree costs milliseconds to build: the last Hand's records
    are kept (the same object: a Hand is immutable), so a solve a frame builds it once.

    Examples
    --------
    >>> import condyle
    >>> hand = condyle.Hand.from_anthropometry(190.0, 85.0)
    >>> hand_records_of(hand).records[2] == hand.middle.geometry
    True
    """
    global _last
    if isinstance(model, KinematicTree):
        return hand_records(model)
    ref, records = _last
    if ref is None or ref() is not model:
        records = hand_records(hand_tree(model))
        _last = (weakref.ref(model), records)
    return records


def hand_tips_arguments(tree: KinematicTree) -> tuple:
    """The records and placements :func:`condyle.kernels.spatial.hand_tips` takes (all but
    the states), packed from a right hand's tree (:func:`hand_records`): the four fingers'
    :class:`~condyle.geometry.Geometry` records, their bases' rotations ``(4, 3, 3)`` and
    origins ``(4, 3)`` mm, the thumb's record, its base's rotation ``(3, 3)`` and origin
    ``(3,)`` mm.

    Examples
    --------
    >>> import condyle
    >>> from condyle.kernels.spatial import hand_tips
    >>> hand = condyle.Hand.from_anthropometry(190.0, 85.0)
    >>> q = np.full((3, 21), 0.2)
    >>> tips = hand_tips(*hand_tips_arguments(hand_tree(hand)), q)
    >>> bool(np.abs(tips - hand.fk(q)).max() < 1e-9)
    True
    """
    rec = hand_records(tree)
    return (list(rec.records[1:]), rec.rotations[1:], rec.origins[1:], rec.records[0],
            rec.rotations[0], rec.origins[0])
