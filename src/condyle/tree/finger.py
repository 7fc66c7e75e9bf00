"""A finger's chain as a :class:`~condyle.tree.model.KinematicTree`.

The chain (paper eqs. (6)-(9))::

    T = J_abd(theta1) Tz(-c2) J_fe(theta2) Tz(L1) J_fe(theta3) Tz(L2) J_fe(theta4) Tz(L3)

is nine bodies, one per frame of :data:`condyle.geometry.FRAME_NAMES`: the base
(frame 0, the root or placed on a hand's palm), a body after each joint (the
contact frames ``abduction``, ``proximal``, ``intermediate``, ``distal``) and a fixed
body at each shift (the ellipse centres and the tip). The DIP's joint carries the
PIP-DIP coupling (:class:`~condyle.tree.model.Coupling`), ratio the finger's ``alpha``.
:func:`finger_records_of` packs, from a finger's tree, the record the compiled finger
kernels take; the finger's solvers (its IK, its fit's start) read that.
"""

from __future__ import annotations

import weakref
from typing import Any

import numpy as np

from .. import anatomy
from ..errors import CondyleError
from ..finger import Finger
from ..geometry import FRAME_NAMES, JOINT_NAMES, LANDMARK_NAMES, Geometry
from .model import Body, Coupling, Dof, Joint, KinematicTree, Landmark, translation

__all__ = ["finger_geometry", "finger_parts", "finger_records_of", "finger_tree"]

#: Each moving body of the chain: (its frame, the finger's joint field, the movement).
_MOVING = (("abduction", "abduction", 0), ("proximal", "mcp", 1),
           ("intermediate", "pip", 2), ("distal", "dip", 3))
#: Each fixed body: (its frame, the finger's length field, the sign of its shift along z).
_FIXED = {"mcp_centre": ("mcp", -1.0), "pip_centre": ("proximal", 1.0),
          "dip_centre": ("intermediate", 1.0), "tip": ("distal", 1.0)}
#: The frame each of :data:`LANDMARK_NAMES` is the origin of (the metacarpal base lies
#: ``L0`` behind frame 0).
_LANDMARK_BODIES = dict(zip(LANDMARK_NAMES, ("base", "base", "pip_centre", "dip_centre", "tip"),
                            strict=True))


def finger_parts(finger: Any, *, body_prefix: str = "", dof_prefix: str = "",
                 parent: str | None = None, placement: np.ndarray | None = None,
                 abduction_sign: float = 1.0,
                 form: str = "contact") -> tuple[list[Body], list[Dof], list[Landmark]]:
    """A finger's bodies, degrees of freedom and landmarks, for a tree of one or more digits.

    Parameters
    ----------
    finger : Finger
    body_prefix, dof_prefix : str
        Before each body's name (``"index:"``) and each movement's and landmark's
        (``"index_"``).
    parent : str, optional
        The body the finger's base is placed on (None: the base is the root).
    placement : ndarray, shape (4, 4), optional
        The base's placement in ``parent``, mm; default the identity.
    abduction_sign : float
        The anatomical sign of the MCP abduction (:data:`condyle.anatomy.ABDUCTION_SIGN`).
    form : {"contact", "anatomical"}
        The PIP-DIP coupling's form.
    """
    fields: dict[str, Any] = {f: getattr(finger, f) for f in
                              ("abduction", "mcp", "pip", "dip", "proximal", "intermediate",
                               "distal")}
    names = {n: dof_prefix + n for n in JOINT_NAMES}
    coupling = Coupling(names["pip_flexion"], float(finger.alpha), form,
                        tuple(float(a) for a in anatomy.coupling_axes(finger, form)))
    moving = {frame: (field, k) for frame, field, k in _MOVING}
    bodies, up = [], parent
    for frame in FRAME_NAMES:
        if frame == "base":
            T, joint = (np.eye(4) if placement is None else placement), None
        elif frame in moving:
            field, k = moving[frame]
            T = np.eye(4)
            joint = Joint.of_ellipse(fields[field], names[JOINT_NAMES[k]],
                                     coupling if k == 3 else None)
        else:
            field, sign = _FIXED[frame]
            length = fields[field].along if field == "mcp" else fields[field]
            T, joint = translation(z=sign * length), None
        bodies.append(Body(body_prefix + frame, up, T, joint))
        up = body_prefix + frame
    signs = (abduction_sign, 1.0, 1.0, 1.0)
    dofs = [Dof(names[n], tuple(float(x) for x in finger.limits[k]), signs[k])
            for k, n in enumerate(JOINT_NAMES)]
    marks = [Landmark(dof_prefix + n, body_prefix + b,
                      np.array([0.0, 0.0, -finger.metacarpal if n == "metacarpal_base" else 0.0]))
             for n, b in _LANDMARK_BODIES.items()]
    return bodies, dofs, marks


def finger_tree(finger: Any, name: str = "finger") -> KinematicTree:
    """The tree of a finger on its own: its base frame the root, the contact coupling.

    Examples
    --------
    >>> import condyle
    >>> tree = finger_tree(condyle.Finger.paper_elliptic())
    >>> [b.joint.kind for b in tree.bodies if b.joint is not None]
    ['elliptic', 'elliptic', 'elliptic', 'elliptic']
    >>> tree.landmark_names
    ('metacarpal_base', 'mcp', 'pip', 'dip', 'tip')
    """
    bodies, dofs, marks = finger_parts(finger)
    return KinematicTree(name, tuple(bodies), tuple(dofs), tuple(marks))


def finger_geometry(tree: KinematicTree, body_prefix: str = "",
                    dof_prefix: str | None = None) -> Geometry:
    """The :class:`~condyle.geometry.Geometry` record the finger kernels take, read from the
    finger's bodies ``body_prefix + frame`` of ``tree`` (its landmarks ``dof_prefix + name``,
    default ``body_prefix``): what a kernel reading the tree would pack.

    Examples
    --------
    >>> import condyle
    >>> finger = condyle.Finger.paper_elliptic()
    >>> finger_geometry(finger_tree(finger)) == finger.geometry
    True
    """
    lp = body_prefix if dof_prefix is None else dof_prefix
    fields: dict[str, float] = {}
    for frame, field, _ in _MOVING:
        joint = tree.body(body_prefix + frame).joint
        shape = None if joint is None else joint.shape
        if shape is None:
            raise CondyleError(f"Expected body {body_prefix + frame!r} of `tree` to have "
                               f"an elliptic or circular joint.")
        prefix = "abd" if field == "abduction" else field
        fields[f"{prefix}_across"], fields[f"{prefix}_along"] = shape.across, shape.along
    for frame, (field, _) in _FIXED.items():
        if field != "mcp":
            fields[field] = float(tree.body(body_prefix + frame).placement[2, 3])
    fields["metacarpal"] = -float(tree.landmark(lp + "metacarpal_base").point[2])
    return Geometry(**{name: fields[name] for name in Geometry._fields})


#: The records :func:`finger_records_of` packed, by the identity of their model: its id ->
#: (a weak reference to it, its record). An entry goes with its model; a Finger and a tree
#: are immutable, so a model's record never changes.
_records: dict[int, tuple[weakref.ref, Geometry]] = {}


def finger_records_of(model: Finger | KinematicTree) -> Geometry:
    """The :class:`~condyle.geometry.Geometry` record the finger kernels take, packed from a
    Finger's tree (:func:`finger_tree`, what :func:`condyle.tree.build.as_tree` builds of
    it) or from a finger's tree as it is (:func:`finger_geometry`).

    What the finger's solvers read (:mod:`condyle.ik`'s methods and their results, the
    finger fit's start), as the hand's read :func:`condyle.hand.tree.hand_records_of`. A
    tree costs a millisecond or so to build: each model's record is kept while the model
    lives (found by identity, not by the Finger's value equality, whose hash packs its
    parameters and limits), so solves a call build a finger's tree once, and a hand's four
    fingers each once.

    Parameters
    ----------
    model : Finger or KinematicTree
        A finger, or a finger's tree (its bodies named as :data:`~condyle.FRAME_NAMES`).

    Returns
    -------
    Geometry
        The semi-axes and bones, mm.

    Raises
    ------
    CondyleError
        When ``model`` is neither, or a tree without a finger's elliptic joints.

    Examples
    --------
    >>> import condyle
    >>> finger = condyle.Finger.paper_elliptic()
    >>> finger_records_of(finger) == finger.geometry
    True
    >>> finger_records_of(finger) is finger_records_of(finger)   # packed once
    True
    >>> finger_records_of(finger_tree(finger)) == finger.geometry
    True
    """
    key = id(model)
    entry = _records.get(key)
    if entry is not None and entry[0]() is model:
        return entry[1]
    if isinstance(model, KinematicTree):
        record = finger_geometry(model)
    elif isinstance(model, Finger):
        record = finger_geometry(finger_tree(model))
    else:
        raise CondyleError(f"Expected `model` to be a Finger or a finger's KinematicTree, got "
                           f"{type(model).__name__}.")

    def forget(ref: weakref.ref, key: int = key) -> None:
        if _records.get(key, (None,))[0] is ref:  # not a later model's entry of the same id
            _records.pop(key, None)

    _records[key] = (weakref.ref(model, forget), record)
    return record
