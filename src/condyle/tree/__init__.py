"""One kinematic description of a finger and a hand, and the algorithms over it.

* :mod:`~condyle.tree.model`: :class:`KinematicTree`, its bodies, joints, degrees of
  freedom, couplings and landmarks;
* :mod:`~condyle.tree.kinematics`: ``fk``, ``points``, ``landmarks``, ``jacobian`` over a
  tree (loaded on first use: it loads the thumb's kernels);
* :mod:`~condyle.tree.finger`: a finger's tree, and its kernel record (``finger_records_of``);
  the hand's are :mod:`condyle.hand.tree`;
* :mod:`~condyle.tree.build`: ``as_tree(model)``, either model's tree (loaded on first
  use: it loads the hand).
"""

import importlib

from .model import Body, Coupling, Dof, Joint, KinematicTree, Landmark

_LAZY = {"fk": "kinematics", "jacobian": "kinematics", "landmarks": "kinematics",
         "points": "kinematics", "as_tree": "build"}


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["Body", "Coupling", "Dof", "Joint", "KinematicTree", "Landmark", "as_tree", "fk",
           "jacobian", "landmarks", "points"]
