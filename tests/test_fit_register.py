"""Registration of landmark recordings into the finger's frame, and Kabsch/Umeyama fits."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from condyle import CondyleError, Finger
from condyle.fit.register import (
    apply_transform,
    fit_rigid,
    flexion_plane,
    register_finger,
)


def _poses(rng, n, abduction=0.5):
    t4 = rng.uniform(0, 0.9, n)
    return np.column_stack(
        [rng.uniform(-abduction, abduction, n), rng.uniform(0, 1.4, n), 1.5 * t4, t4]
    )


def _device(landmarks, seed):
    rng = np.random.default_rng(seed)
    R = Rotation.random(random_state=rng).as_matrix()
    t = rng.uniform(-200, 200, 3)
    return landmarks @ R.T + t, R, t


# ---------------------------------------------------------------------- fit_rigid


def test_fit_rigid_recovers_a_known_transform(rng):
    src = rng.normal(size=(20, 3)) * 30
    R = Rotation.from_rotvec([0.3, -1.2, 0.5]).as_matrix()
    t = np.array([5.0, -7.0, 120.0])
    fit = fit_rigid(src, src @ R.T + t)
    np.testing.assert_allclose(fit.rotation, R, atol=1e-12)
    np.testing.assert_allclose(fit.translation, t, atol=1e-10)
    np.testing.assert_allclose(fit.scale, 1.0)
    assert fit.rms < 1e-10
    np.testing.assert_allclose(apply_transform(fit.matrix, src), src @ R.T + t, atol=1e-10)


def test_fit_rigid_umeyama_scale_and_noise(rng):
    src = rng.normal(size=(200, 3)) * 20
    R = Rotation.from_rotvec([1.0, 0.2, -0.4]).as_matrix()
    dst = 1.7 * src @ R.T + [1.0, 2.0, 3.0] + rng.normal(0, 0.05, (200, 3))
    fit = fit_rigid(src, dst, scale=True)
    assert abs(float(fit.scale) - 1.7) < 1e-3
    assert np.degrees(Rotation.from_matrix(fit.rotation @ R.T).magnitude()) < 0.05
    assert 0.05 < float(fit.rms) < 0.12  # noise 0.05 mm per axis: 3-D rms about 0.087


def test_fit_rigid_never_returns_a_reflection(rng):
    src = rng.normal(size=(10, 3))
    mirrored = src * [1.0, 1.0, -1.0]
    fit = fit_rigid(src, mirrored)
    assert np.isclose(np.linalg.det(fit.rotation), 1.0)
    assert fit.rms > 0.1  # a rotation cannot mirror


def test_fit_rigid_batches_match_single(rng):
    src = rng.normal(size=(4, 6, 3))
    R = Rotation.random(4, random_state=1).as_matrix()
    dst = np.einsum("bij,bnj->bni", R, src) + rng.normal(size=(4, 1, 3))
    batch = fit_rigid(src, dst)
    for k in range(4):
        one = fit_rigid(src[k], dst[k])
        np.testing.assert_allclose(batch.matrix[k], one.matrix, atol=1e-12)


def test_fit_rigid_weights_ignore_an_outlier(rng):
    src = rng.normal(size=(8, 3)) * 10
    dst = src + np.array([1.0, 0.0, 0.0])
    dst[0] += 50.0
    w = np.ones(8)
    w[0] = 0.0
    fit = fit_rigid(src, dst, weights=w)
    np.testing.assert_allclose(fit.translation, [1.0, 0.0, 0.0], atol=1e-10)


@settings(max_examples=25, deadline=None)
@given(rotvec=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
       shift=st.lists(st.floats(-500.0, 500.0), min_size=3, max_size=3),
       seed=st.integers(0, 2**16))
def test_fit_rigid_round_trip_property(rotvec, shift, seed):
    src = np.random.default_rng(seed).normal(size=(7, 3)) * 25
    R = Rotation.from_rotvec(rotvec).as_matrix()
    fit = fit_rigid(src, src @ R.T + shift)
    np.testing.assert_allclose(fit.rotation, R, atol=1e-9)
    np.testing.assert_allclose(fit.translation, shift, atol=1e-7)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"source": np.zeros((2, 3)), "target": np.zeros((2, 3))}, "at least 3"),
        ({"source": np.zeros((4, 2)), "target": np.zeros((4, 2))}, r"shape \(\.\.\., 3\)"),
        ({"source": np.zeros((4, 3)), "target": np.zeros((5, 3))}, "broadcast"),
        ({"source": np.ones((4, 3)), "target": np.ones((4, 3)), "weights": -np.ones(4)},
         "non-negative"),
        ({"source": np.ones((4, 3)), "target": np.ones((4, 3)), "weights": np.zeros(4)},
         "positive sum"),
        ({"source": np.ones((4, 3)), "target": np.ones((4, 3)), "weights": np.ones(3)},
         "weights"),
        ({"source": np.ones((4, 3)), "target": np.ones((4, 3)), "scale": True}, "coincident"),
        ({"source": np.full((4, 3), np.nan), "target": np.ones((4, 3))}, "finite"),
    ],
)
def test_fit_rigid_errors(kwargs, match):
    with pytest.raises(CondyleError, match=match):
        fit_rigid(**kwargs)


def test_apply_transform_errors():
    with pytest.raises(CondyleError, match=r"\(\.\.\., 4, 4\)"):
        apply_transform(np.eye(3), [0.0, 0.0, 0.0])
    with pytest.raises(CondyleError, match=r"\(\.\.\., 3\)"):
        apply_transform(np.eye(4), [0.0, 0.0])


# ---------------------------------------------------------------------- the finger's frame


@pytest.mark.parametrize("per_frame", [False, True])
def test_register_finger_recovers_the_finger_frame(rng, per_frame):
    finger = Finger.paper_elliptic()
    theta = _poses(rng, 60)
    theta[:, 0] = 0.0  # no abduction: the landmarks lie in the flexion plane exactly
    lm = finger.landmarks(theta)
    device, R, _ = _device(lm, 3)
    reg = register_finger(device, per_frame=per_frame)
    np.testing.assert_allclose(reg.apply(device), lm, atol=1e-9)
    T = reg.transform if not per_frame else reg.transform[0]
    np.testing.assert_allclose(T[:3, :3], R.T, atol=1e-12)
    assert reg.metacarpal_length == pytest.approx(90.0)
    assert reg.plane_rms < 1e-9
    assert reg.flexion_offset > 10.0
    assert reg.valid.all() and reg.per_frame == per_frame


def test_register_finger_with_symmetric_abduction_and_noise():
    rng = np.random.default_rng(7)
    finger = Finger.paper()
    theta = _poses(rng, 400, abduction=0.6)
    device, R, _ = _device(finger.landmarks(theta) + rng.normal(0, 0.1, (400, 5, 3)), 11)
    reg = register_finger(device)
    # Abduction tilts the plane about y, which the projection onto z removes; its chance
    # correlation with flexion tilts it about z by about a degree (fit_finger refines it).
    err = Rotation.from_matrix(reg.transform[:3, :3] @ R).magnitude()
    assert np.degrees(err) < 2.0
    assert reg.plane_rms > 1.0  # abduction spreads the points out of the plane


def test_register_finger_sign_makes_flexion_positive(rng):
    finger = Finger.paper()
    lm = finger.landmarks(_poses(rng, 30) * [0, 1, 1, 1])
    mirrored = lm * [-1.0, -1.0, 1.0]  # the same finger turned by pi about z
    reg = register_finger(mirrored)
    out = reg.apply(mirrored)
    assert np.all(out[:, 4, 1] >= -1e-9)  # the tip toward +y: flexion positive
    np.testing.assert_allclose(out, lm, atol=1e-9)


def test_register_finger_per_frame_follows_a_moving_hand(rng):
    finger = Finger.paper()
    theta = _poses(rng, 40) * [0, 1, 1, 1]
    lm = finger.landmarks(theta)
    # The hand tilts about its MCP's x axis by up to 10 degrees and drifts: one transform
    # per frame follows it exactly, one rigid transform cannot.
    swing = Rotation.from_rotvec(rng.uniform(-0.17, 0.17, (40, 3)) * [1, 0, 0]).as_matrix()
    moved = np.einsum("nij,nkj->nki", swing, lm) + rng.uniform(-20, 20, (40, 1, 3))
    per = register_finger(moved, per_frame=True)
    rigid = register_finger(moved)
    err_per = np.abs(per.apply(moved) - lm).max()
    err_rigid = np.abs(rigid.apply(moved) - lm).max()
    assert err_per < 1e-6 < 1.0 < err_rigid


def test_register_finger_own_plane_follows_roll(rng):
    finger = Finger.paper()
    theta = _poses(rng, 40, abduction=0.0)
    theta[:, 1:3] = rng.uniform(0.4, 1.2, (40, 2))  # flexed: each frame's plane is defined
    lm = finger.landmarks(theta)
    roll = Rotation.from_rotvec(np.column_stack(
        [np.zeros(40), np.zeros(40), rng.uniform(-0.3, 0.3, 40)])).as_matrix()
    rolled = np.einsum("nij,nkj->nki", roll, lm)
    own = register_finger(rolled, per_frame=True, plane="frame")
    fixed = register_finger(rolled, per_frame=True)
    assert np.abs(own.apply(rolled) - lm).max() < 1e-6
    assert np.abs(fixed.apply(rolled) - lm).max() > 1.0


def test_register_finger_invariant_to_the_device_frame(rng):
    finger = Finger.paper_elliptic()
    lm = finger.landmarks(_poses(rng, 50)) + rng.normal(0, 0.2, (50, 5, 3))
    a, _, _ = _device(lm, 1)
    b, _, _ = _device(lm, 2)
    np.testing.assert_allclose(register_finger(a).apply(a), register_finger(b).apply(b),
                               atol=1e-8)


def test_register_finger_leaves_out_dropped_frames(rng):
    finger = Finger.paper()
    lm = finger.landmarks(_poses(rng, 20) * [0, 1, 1, 1])
    lm[3] = np.nan
    mask = np.ones((20, 5), dtype=bool)
    mask[5, 2] = False
    reg = register_finger(lm, mask=mask, per_frame=True)
    assert not reg.valid[3] and not reg.valid[5] and reg.valid.sum() == 18
    assert np.isnan(reg.transform[3]).all()
    np.testing.assert_allclose(reg.apply(lm)[reg.valid], lm[reg.valid], atol=1e-9)


def test_flexion_plane_of_a_planar_finger(rng):
    lm = Finger.paper().landmarks(_poses(rng, 10) * [0, 1, 1, 1])
    normal, spread = flexion_plane(lm)
    np.testing.assert_allclose(np.abs(normal), [1.0, 0.0, 0.0], atol=1e-12)
    assert spread[0] >= spread[1] >= spread[2] and spread[2] < 1e-9


@pytest.mark.parametrize(
    ("landmarks", "kwargs", "match"),
    [
        (np.zeros((4, 4, 3)), {}, "5 markers"),
        (np.zeros((4, 5)), {}, r"\(n_frames, n_markers, 3\)"),
        (np.zeros((0, 5, 3)), {}, "at least one frame"),
        (np.full((4, 5, 3), np.nan), {}, "No frame"),
        (np.zeros((4, 5, 3)), {}, "coincide"),
        (np.ones((4, 5, 3)), {"mask": np.ones(3, dtype=bool)}, "mask"),
        (np.ones((4, 5, 3)), {"plane": "bogus"}, "plane"),
    ],
)
def test_register_finger_errors(landmarks, kwargs, match):
    with pytest.raises(CondyleError, match=match):
        register_finger(landmarks, **kwargs)


def test_register_finger_rejects_a_finger_along_its_normal():
    # The finger bent square to its metacarpal, pointing every way in the plane z = 0:
    # that plane's normal is the metacarpal, and cannot orient the frame.
    angles = np.radians([0.0, 70.0, 150.0, 230.0])
    lm = np.zeros((4, 5, 3))
    lm[:, 0, 2] = -90.0
    for k, r in enumerate((35.0, 60.0, 80.0)):
        lm[:, 2 + k, 0] = r * np.cos(angles)
        lm[:, 2 + k, 1] = r * np.sin(angles)
    with pytest.raises(CondyleError, match="normal lies along the metacarpal"):
        register_finger(lm)


def test_register_finger_warns_when_the_finger_never_flexes(rng):
    lm = Finger.paper().landmarks(np.zeros((5, 4)))
    lm[:, 2:, 0] += rng.normal(0, 0.01, (5, 3))
    reg = register_finger(lm)
    assert "sign of y is a guess" in reg.message
