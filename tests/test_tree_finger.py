"""The finger's solvers read its kernel record from its tree (tree.finger.finger_records_of)."""

from __future__ import annotations

import gc

import numpy as np
import pytest

import condyle
from condyle import CondyleError, Finger
from condyle.geometry import Geometry
from condyle.ik import solve_newton, solve_path, solve_pcl
from condyle.ik.hand import solve_hand
from condyle.ik.optimize import solve_optimize
from condyle.tree import finger as tree_finger
from condyle.tree.finger import finger_records_of, finger_tree

#: Fingers whose record the tree must give back to the bit.
FINGERS = {"paper": Finger.paper(), "paper_elliptic": Finger.paper_elliptic(),
           "odd": Finger.from_geometry(Geometry(4.1, 2.3, 9.7, 4.9, 2.2, 5.3, 4.7, 2.6, 88.8,
                                                36.1, 24.3, 19.9), alpha=1.37)}


@pytest.fixture
def builds(monkeypatch):
    """How many finger trees the bridge has built since the test began."""
    count = [0]
    real = tree_finger.finger_tree

    def counted(finger, name="finger"):
        count[0] += 1
        return real(finger, name)

    monkeypatch.setattr(tree_finger, "finger_tree", counted)
    return count


@pytest.mark.parametrize("name", FINGERS)
def test_the_record_is_the_fingers_to_the_bit(name):
    finger = FINGERS[name]
    record = finger_records_of(finger)
    assert isinstance(record, Geometry) and record == finger.geometry
    assert finger_records_of(finger_tree(finger)) == finger.geometry  # a tree as it is


def test_each_hand_finger_packs_its_own_record(hand):
    for finger in hand.fingers:
        assert finger_records_of(finger) == finger.geometry


def test_a_finger_is_packed_once_and_forgotten_with_it(builds):
    finger = Finger.paper_elliptic().replace(alpha=1.5)  # a new object: not packed yet
    first = finger_records_of(finger)
    assert finger_records_of(finger) is first and builds[0] == 1
    # An equal finger is another object: its own entry, not the other's (found by identity).
    twin = Finger.paper_elliptic().replace(alpha=1.5)
    assert twin == finger and finger_records_of(twin) == first and builds[0] == 2
    gone = len(tree_finger._records)
    del finger, twin
    gc.collect()
    assert len(tree_finger._records) == gone - 2


def test_the_solvers_build_the_tree_once_per_finger(builds):
    finger = Finger.paper().replace(alpha=1.5)
    targets = finger.fk(finger.couple([0.1, 0.2], [0.3, 0.5], [0.4, 0.8]))
    for _ in range(3):
        assert solve_newton(finger, targets).success
    solve_newton(finger, targets, alpha=2.0)  # an override keeps the caller's record
    solve_path(finger, targets)
    solve_pcl(finger, targets, n_samples=500, refine=True)
    solve_optimize(finger, targets)
    assert builds[0] == 1


def test_the_hand_ik_builds_each_fingers_tree_once(builds):
    hand = condyle.Hand.from_anthropometry(180.0, 80.0)
    q = np.radians([10, 10, 0, 20, 20] + [0, 30, 40, 40 / 1.5] * 4)
    for _ in range(2):
        assert solve_hand(hand, hand.fk(q)).success
    assert builds[0] == 4


def test_the_ik_reads_the_trees_record(monkeypatch):
    # The IK's geometry is the bridge's: another record gives the other finger's answer.
    finger, longer = Finger.paper(), Finger.paper().replace(distal=30.0)
    target = longer.fk(longer.couple(0.1, 0.3, 0.6))
    assert not solve_newton(finger, target).converged
    for module in ("newton", "path"):
        monkeypatch.setattr(f"condyle.ik.{module}.finger_records_of",
                            lambda model: longer.geometry)
    res = solve_newton(finger, target)
    assert res.converged and res.residual < 1e-9
    np.testing.assert_allclose(res.tip, target, atol=1e-9)  # the tips on the same record
    assert solve_path(finger, np.atleast_2d(target)).converged.all()


def test_the_finger_fit_starts_from_the_trees_record(monkeypatch):
    from condyle.fit import finger as fit_finger_module

    truth = Finger.paper().replace(alpha=1.5)
    rng = np.random.default_rng(4)
    theta = truth.couple(*rng.uniform([-0.3, 0.1, 0.2], [0.3, 1.2, 1.4], (60, 3)).T)
    seen = []
    real = fit_finger_module.finger_records_of

    def spy(model):
        seen.append(model)
        return real(model)

    monkeypatch.setattr(fit_finger_module, "finger_records_of", spy)
    start = Finger.paper()
    fit = condyle.fit.fit_finger(truth.landmarks(theta), "circular", start=start, quiet=True)
    assert len(seen) == 1 and seen[0] == start and fit.rms < 0.1  # its circular copy


def test_not_a_finger_is_refused():
    with pytest.raises(CondyleError, match=r"Expected `model` to be a Finger or a finger's "
                                           r"KinematicTree, got str\."):
        finger_records_of("index")
    hand_tree = condyle.tree.as_tree(condyle.Hand.from_anthropometry(190.0, 85.0))
    with pytest.raises(CondyleError, match="Unknown body 'abduction'"):
        finger_records_of(hand_tree)
