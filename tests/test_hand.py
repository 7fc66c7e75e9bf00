"""The hand: FK and Jacobian against an independent 4x4 chain and finite differences, the
thumb's skew CMC axes and conjunct pronation, the mappings' orders, anthropometry, files
and bad input."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import condyle
from condyle.hand import (
    DOF_NAMES,
    HAND_LANDMARK_NAMES,
    MANO_JOINTS,
    MANO_TO_CONDYLE,
    MEDIAPIPE_TO_CONDYLE,
    THUMB_FRAME_NAMES,
    Hand,
    Thumb,
    to_mano,
    to_mediapipe,
)
from condyle.hand.anthropometry import SEGMENT_RATIOS
from condyle.hand.thumb import CMC_PRONATION_COUPLING

FK_TOL = 1e-9  # mm, against the 4x4 chain
FD_TOL = 1e-5  # mm/rad, central differences with step FD_STEP
FD_STEP = 1e-6


# ---------------------------------------------------------------- an independent 4x4 chain
def _T(R=None, p=(0, 0, 0)):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.eye(3) if R is None else R, p
    return T


def _rot(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _joint(across, along, t, plane):
    # MODEL's joint: contact r (sin, cos), phi from the normal, rotation by phi.
    r = across * along / np.hypot(along * np.sin(t), across * np.cos(t))
    u, z = r * np.sin(t), r * np.cos(t)
    phi = np.arctan2(u / across**2, z / along**2)
    if plane == "abd":
        return _T(_rot([0, 1, 0], phi), [u, 0, z])
    return _T(_rot([1, 0, 0], -phi), [0, u, z])


def _Tz(d):
    return _T(p=[0, 0, d])


def finger_tip_4x4(f, t):
    T = (_joint(f.abduction.across, f.abduction.along, t[0], "abd") @ _Tz(-f.mcp.along)
         @ _joint(f.mcp.across, f.mcp.along, t[1], "fe") @ _Tz(f.proximal)
         @ _joint(f.pip.across, f.pip.along, t[2], "fe") @ _Tz(f.intermediate)
         @ _joint(f.dip.across, f.dip.along, t[3], "fe") @ _Tz(f.distal))
    return T


def thumb_tip_4x4(th, q, coupled=True):
    # The metacarpal's conjunct pronation: a turn about its -z by k q1 after the CMC axes.
    g, k = th.cmc_angle, th.cmc_pronation_coupling if coupled else 0.0
    T = (_T(_rot([1, 0, 0], -q[0])) @ _Tz(th.cmc_separation)
         @ _T(_rot([-np.cos(g), -np.sin(g), 0], q[1])) @ _T(_rot([0, 0, -1], k * q[0]))
         @ _Tz(th.metacarpal - th.cmc_separation)
         @ _joint(th.mcp_abduction.across, th.mcp_abduction.along, q[2], "abd")
         @ _Tz(-th.mcp.along) @ _joint(th.mcp.across, th.mcp.along, q[3], "fe")
         @ _Tz(th.proximal) @ _joint(th.ip.across, th.ip.along, q[4], "fe") @ _Tz(th.distal))
    return T


def hand_tips_4x4(hand, q):
    tips = []
    for d in range(5):
        P = _T(hand.rotations[d], hand.origins[d])
        if d == 0:
            T = thumb_tip_4x4(hand.thumb, q[:5])
        else:
            T = finger_tip_4x4(hand.fingers[d - 1], q[1 + 4 * d: 5 + 4 * d])
        tips.append((P @ T)[:3, 3])
    return np.array(tips)


def _states(rng, n):
    return rng.uniform(-0.6, 1.2, (n, 21))


# ---------------------------------------------------------------- kinematics
def test_fk_against_4x4_chain(any_hand, rng):
    q = _states(rng, 50)
    want = np.array([hand_tips_4x4(any_hand, qi) for qi in q])
    np.testing.assert_allclose(any_hand.fk(q), want, atol=FK_TOL)
    np.testing.assert_allclose(any_hand.landmarks(q)[:, [4, 8, 12, 16, 20]], want, atol=FK_TOL)


def test_fk_batch_matches_single_and_shapes(any_hand, rng):
    q = _states(rng, 12).reshape(3, 4, 21)
    batch = any_hand.fk(q)
    assert batch.shape == (3, 4, 5, 3)
    np.testing.assert_array_equal(batch[1, 2], any_hand.fk(q[1, 2]))
    assert any_hand.landmarks(q).shape == (3, 4, 21, 3)
    assert any_hand.frames(q).shape == (3, 4, len(condyle.hand.HAND_FRAME_NAMES), 4, 4)


@pytest.mark.slow
def test_fk_threads_match(any_hand, rng):
    q = _states(rng, 140_000)  # above the parallel threshold: chunks on two threads
    np.testing.assert_array_equal(any_hand.fk(q, workers=2), any_hand.fk(q, workers=1))
    np.testing.assert_allclose(any_hand.fk(q[::1000]),
                               any_hand.landmarks(q[::1000])[:, [4, 8, 12, 16, 20]], atol=FK_TOL)


def test_frames_are_rigid_and_hold_landmarks(any_hand, rng):
    q = _states(rng, 5)
    F = any_hand.frames(q)
    R = F[..., :3, :3]
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-12)
    names = condyle.hand.HAND_FRAME_NAMES
    np.testing.assert_allclose(F[:, names.index("ring:dip_centre"), :3, 3],
                               any_hand.landmarks(q)[:, HAND_LANDMARK_NAMES.index("ring_dip")])


def _fd(hand, q, points):
    cols = []
    for j in range(21):
        e = np.zeros(21)
        e[j] = FD_STEP
        cols.append((hand.points(q + e, points) - hand.points(q - e, points)) / (2 * FD_STEP))
    return np.stack(cols, axis=-1)


def test_jacobian_against_finite_differences(any_hand, rng):
    points = [*HAND_LANDMARK_NAMES, ("thumb:proximal", (3.0, -7.0, 10.0)),
              ("index:distal", (1.0, -6.0, 9.0)), ("little:intermediate", (-2.0, -5.0, 4.0))]
    q = _states(rng, 4)
    _, jac = any_hand.point_jacobian(q, points)
    np.testing.assert_allclose(jac, _fd(any_hand, q, points), atol=FD_TOL)
    np.testing.assert_allclose(any_hand.jacobian(q), jac[:, [4, 8, 12, 16, 20]])
    # A digit's points never move with another digit's angles.
    assert np.all(jac[:, HAND_LANDMARK_NAMES.index("index_tip"), :, :5] == 0)


@settings(max_examples=15)
@given(st.integers(0, 2**32 - 1))
def test_jacobian_property_random_hands(seed):
    rng = np.random.default_rng(seed)
    hand = Hand.from_anthropometry(rng.uniform(150, 220), rng.uniform(70, 100),
                                   elliptic=bool(seed % 2))
    q = rng.uniform(-1.0, 1.5, 21)
    np.testing.assert_allclose(hand.jacobian(q), _fd(hand, q, [f"{d}_tip" for d in
                                                               condyle.hand.DIGIT_NAMES]),
                               atol=FD_TOL)


# ---------------------------------------------------------------- the thumb's CMC
def test_cmc_axes_are_skew_as_built():
    thumb = Hand.from_anthropometry(190.0, 85.0).thumb
    o1, a1, o2, a2 = thumb.cmc_axes()
    n = np.cross(a1, a2)
    separation = abs((o2 - o1) @ n) / np.linalg.norm(n)
    assert separation == pytest.approx(4.6, abs=1e-12)
    assert np.degrees(np.arccos(abs(a1 @ a2))) == pytest.approx(87.0, abs=1e-9)


def test_cmc_motion_turns_about_the_built_axes():
    # A point moved by q2 alone keeps its distance from the second axis (a rotation
    # about it) and its height along it; moved by q1 alone, from the first axis. The two
    # axes alone: the conjunct pronation turns with q1 about the metacarpal besides.
    thumb = Thumb.default(45.0, 35.0, 28.0, cmc_pronation_coupling=0.0)
    _, a1, o2, a2 = thumb.cmc_axes()
    tips = [thumb.tip(np.array([0.0, t, 0.0, 0.3, 0.4])) for t in np.linspace(-0.5, 0.8, 7)]
    rel = np.array(tips) - o2
    along = rel @ a2
    dist = np.linalg.norm(rel - along[:, None] * a2, axis=1)
    np.testing.assert_allclose(along, along[0], atol=1e-9)
    np.testing.assert_allclose(dist, dist[0], atol=1e-9)
    tips = np.array([thumb.tip(np.array([t, 0.2, 0.0, 0.3, 0.4])) for t in np.linspace(-1, 1, 5)])
    np.testing.assert_allclose(tips @ a1, tips[0] @ a1, atol=1e-9)


def test_the_conjunct_pronation_follows_cmc_flexion(rng):
    # The coupling adds k q1 to the metacarpal's twist (swing-twist, exactly), and
    # with k = 0 the thumb is the two skew axes alone, as before the coupling.
    thumb = Thumb.default(45.0, 35.0, 28.0)
    k = thumb.cmc_pronation_coupling
    assert k == CMC_PRONATION_COUPLING == pytest.approx(23.0 / 76.0)
    bare = thumb.replace(cmc_pronation_coupling=0.0)
    q = rng.uniform(thumb.limits[:, 0], thumb.limits[:, 1], (30, 5))
    np.testing.assert_allclose(thumb.cmc_pronation(q) - bare.cmc_pronation(q), k * q[:, 0],
                               rtol=0, atol=1e-12)
    old = np.array([thumb_tip_4x4(thumb, x, coupled=False)[:3, 3] for x in q])
    np.testing.assert_allclose(bare.tip(q), old, rtol=0, atol=FK_TOL)
    assert np.linalg.norm(thumb.tip(q) - old, axis=-1).max() > 5.0  # the coupling moves it
    # the frames before the turn are the bare thumb's; the metacarpal's origin too
    F, B = thumb.frames(q), bare.frames(q)
    np.testing.assert_array_equal(F[:, :2], B[:, :2])
    np.testing.assert_allclose(F[:, 2, :3, 3], B[:, 2, :3, 3], rtol=0, atol=1e-12)


@pytest.mark.parametrize("k", [0.0, 0.3, -0.8])
def test_the_thumbs_jacobian_with_the_coupling(k, rng):
    # Points fixed in every thumb frame: numpy's and the compiled walk's derivatives
    # against central differences, the coupled pronation in CMC flexion's column.
    from condyle.kernels import hand_markers, spatial

    thumb = Thumb.default(45.0, 35.0, 28.0, cmc_pronation_coupling=k)
    q = rng.uniform(thumb.limits[:, 0], thumb.limits[:, 1], (5, 5))
    local = [(f, rng.normal(0.0, 6.0, 3)) for f in range(len(THUMB_FRAME_NAMES))]
    p, J = spatial.thumb_points_and_jacobian(thumb.record, q, local)
    fd = np.zeros_like(J)
    for c in range(5):
        dq = np.zeros(5)
        dq[c] = FD_STEP
        fd[..., c] = (spatial.thumb_points_and_jacobian(thumb.record, q + dq, local)[0]
                      - spatial.thumb_points_and_jacobian(thumb.record, q - dq, local)[0]
                      ) / (2 * FD_STEP)
    np.testing.assert_allclose(J, fd, rtol=0, atol=FD_TOL)
    frames, offsets = [f for f, _ in local[:8]], np.array([x for _, x in local[:8]])
    got = hand_markers.digit_points(thumb.record, True, frames, offsets, q)
    np.testing.assert_allclose(got[0], p[:, :8], rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[3], J[:, :8], rtol=0, atol=1e-12)


def test_the_pronation_coupling_is_checked():
    thumb = Thumb.default(45.0, 35.0, 28.0)
    with pytest.raises(condyle.CondyleError, match=r"Expected `cmc_pronation_coupling` to "
                                                   r"lie in \[-2, 2\] rad/rad, got 2.5"):
        thumb.replace(cmc_pronation_coupling=2.5)
    with pytest.raises(condyle.CondyleError, match="`cmc_pronation_coupling` to be finite"):
        thumb.replace(cmc_pronation_coupling=np.nan)
    assert thumb.replace(cmc_pronation_coupling=0.1) != thumb


# ---------------------------------------------------------------- mappings
def test_mediapipe_order_and_mapping(any_hand, rng):
    from condyle.io import MEDIAPIPE_HAND_LANDMARKS

    assert tuple(MEDIAPIPE_TO_CONDYLE) == MEDIAPIPE_HAND_LANDMARKS
    assert MEDIAPIPE_TO_CONDYLE["pinky_dip"] == "little_dip"
    assert list(MEDIAPIPE_TO_CONDYLE.values()) == list(HAND_LANDMARK_NAMES)
    q = _states(rng, 3)
    np.testing.assert_array_equal(to_mediapipe(any_hand, q), any_hand.landmarks(q))


def test_mano_order_and_mapping(any_hand, rng):
    assert MANO_JOINTS[:4] == ("wrist", "index1", "index2", "index3")
    assert MANO_JOINTS[7:10] == ("pinky1", "pinky2", "pinky3")
    assert MANO_JOINTS[10] == "ring1" and MANO_JOINTS[13:] == ("thumb1", "thumb2", "thumb3")
    assert MANO_TO_CONDYLE["pinky2"] == "little_pip"
    assert MANO_TO_CONDYLE["thumb1"] == "thumb_cmc" and MANO_TO_CONDYLE["thumb3"] == "thumb_ip"
    q = _states(rng, 2)
    mano = to_mano(any_hand, q)
    assert mano.shape == (2, 16, 3)
    lm = any_hand.landmarks(q)
    np.testing.assert_array_equal(mano[:, 8], lm[:, HAND_LANDMARK_NAMES.index("little_pip")])


# ---------------------------------------------------------------- anthropometry and files
def test_anthropometry_segments_and_straight_hand():
    L = 190.0
    hand = Hand.from_anthropometry(L, 85.0)
    lm = hand.landmarks(np.zeros(21))
    idx = HAND_LANDMARK_NAMES.index
    for f, (meta, prox, mid, dist) in SEGMENT_RATIOS.items():
        if f == "thumb":
            got = [np.linalg.norm(lm[idx(f"thumb_{b}")] - lm[idx(f"thumb_{a}")])
                   for a, b in (("cmc", "mcp"), ("mcp", "ip"), ("ip", "tip"))]
            np.testing.assert_allclose(got, np.array([meta, prox, dist]) * L, rtol=1e-12)
            continue
        got = [np.linalg.norm(lm[idx(f"{f}_{b}")] - lm[idx(f"{f}_{a}")])
               for a, b in (("mcp", "pip"), ("pip", "dip"), ("dip", "tip"))]
        np.testing.assert_allclose(got, np.array([prox, mid, dist]) * L, rtol=1e-12)
    # The MCPs where Buchholz et al. place them (along / hand length, across / breadth).
    from condyle.hand.anthropometry import MCP_ACROSS, MCP_ALONG

    mcps = lm[[idx(f"{f}_mcp") for f in ("index", "middle", "ring", "little")]]
    np.testing.assert_allclose(mcps[:, 2], np.array(MCP_ALONG) * L, rtol=1e-12)
    np.testing.assert_allclose(mcps[:, 0], np.array(MCP_ACROSS) * 85.0, rtol=1e-12)
    # The straight middle fingertip: its MCP plus its three segments (0.99 L).
    assert lm[idx("middle_tip"), 2] == pytest.approx((MCP_ALONG[1] + 0.544) * L)
    assert DOF_NAMES[0] == "thumb_cmc_flexion" and DOF_NAMES[-1] == "little_dip_flexion"


def test_circular_and_scaled(any_hand):
    assert any_hand.circular().thumb.mcp.is_circle
    big = Hand.from_anthropometry(185.0, 84.0).scaled(2.0)
    np.testing.assert_allclose(big.fk(np.zeros(21)),
                               2 * Hand.from_anthropometry(185.0, 84.0).fk(np.zeros(21)))


def test_file_keeps_the_coupling_form(tmp_path):
    hand = Hand.from_anthropometry(180.0, 80.0)
    assert hand.coupling == "contact"
    anat = hand.replace(coupling="anatomical")
    assert anat != hand
    assert Hand.from_file(anat.to_file(tmp_path / "a.toml")) == anat
    contact = hand
    assert Hand.from_file(contact.to_file(tmp_path / "c.toml")) == contact
    # A version-1 file (no `coupling` key) was written when the hand coupled contact angles.
    text = (tmp_path / "c.toml").read_text().replace("version = 2", "version = 1")
    old = tmp_path / "old.toml"
    old.write_text("\n".join(line for line in text.splitlines()
                             if not line.startswith("coupling")))
    assert Hand.from_file(old) == contact


def test_coupling_forms():
    hand = Hand.from_anthropometry(190.0, 85.0).replace(coupling="anatomical")
    q = hand.couple(np.full(21, 0.6))
    a = hand.to_anatomical(q)
    # anatomical: the bone angles in the ratio alpha; contact: the contact angles
    np.testing.assert_allclose(a[7::4] / a[8::4], hand.index.alpha, rtol=1e-12)
    qc = hand.replace(coupling="contact").couple(np.full(21, 0.6))
    np.testing.assert_allclose(qc[7::4] / qc[8::4], hand.index.alpha, rtol=1e-12)
    assert not np.allclose(hand.to_anatomical(qc)[7::4] / hand.to_anatomical(qc)[8::4], 1.5)
    # on circles the two forms are one
    circ = hand.circular()
    np.testing.assert_allclose(circ.couple(np.full(21, 0.6)),
                               circ.replace(coupling="contact").couple(np.full(21, 0.6)))
    with pytest.raises(condyle.CondyleError, match="Expected `coupling` to be one of "
                                                   "anatomical, contact, got 'bone'"):
        hand.replace(coupling="bone")


def test_file_keeps_the_pronation_coupling(tmp_path):
    hand = Hand.from_anthropometry(180.0, 80.0)
    other = hand.replace(thumb=hand.thumb.replace(cmc_pronation_coupling=0.1))
    back = Hand.from_file(other.to_file(tmp_path / "k.toml"))
    assert back == other and back.thumb.cmc_pronation_coupling == 0.1
    # A file written before the coupling (no key) is read with the default coupling.
    text = (tmp_path / "k.toml").read_text()
    old = tmp_path / "old.toml"
    old.write_text("\n".join(line for line in text.splitlines()
                             if not line.startswith("cmc_pronation_coupling")))
    assert Hand.from_file(old) == hand


def test_file_round_trip_exact(any_hand, tmp_path):
    path = any_hand.to_file(tmp_path / "hand.toml")
    back = Hand.from_file(path)
    assert back == any_hand
    q = np.full(21, 0.3)
    np.testing.assert_array_equal(back.fk(q), any_hand.fk(q))


@pytest.mark.parametrize("edit, match", [
    (lambda s: s.replace("version = 2", "version = = 2"), r"line 4, column \d+: not valid TOML"),
    (lambda s: s.replace("version = 2", "version = 3"),
     r"version = 3; this condyle reads version 1 or 2"),
    (lambda s: s.replace('coupling = "contact"', 'coupling = "bone"'),
     r"line 6.*coupling = 'bone': expected 'anatomical' or 'contact'"),
    (lambda s: s.replace("version = 2", "version = 1"), r"unknown key 'coupling'"),
    (lambda s: s.replace("[ring]", "[rung]"), r"unknown key 'rung'; did you mean 'ring'"),
    (lambda s: s.replace("alpha = ", "alpha = 'x' #", 1), r"\[index\] alpha = 'x'"),
    (lambda s: s.replace("bones_mm = [", "bones_mm = [-1.0, ", 1), r"\[thumb\] bones_mm"),
    (lambda s: s.replace("cmc_separation_mm = 4.6", "cmc_separation_mm = 0.0"),
     r"\[thumb\].*cmc_separation"),
    # a value the format reads but the thumb refuses (Hand.from_file builds the thumb)
    (lambda s: s.replace("cmc_separation_mm = 4.6", "cmc_separation_mm = 100.0"),
     r"hand.toml: \[thumb\]: Expected `metacarpal` \(.* mm\) to exceed `cmc_separation`"),
    (lambda s: re.sub(r"cmc_pronation_coupling = \S+", "cmc_pronation_coupling = 3.0", s),
     r"\[thumb\]: Expected `cmc_pronation_coupling` to lie in"),
    (lambda s: re.sub(r"cmc_pronation_coupling = \S+", "cmc_pronation_coupling = 'x'", s),
     r"\[thumb\] cmc_pronation_coupling = 'x': expected a number"),
])
def test_bad_files(tmp_path, edit, match):
    path = Hand.from_anthropometry(180.0, 80.0).to_file(tmp_path / "hand.toml")
    path.write_text(edit(path.read_text()))
    with pytest.raises(condyle.DataFileError, match=match):
        Hand.from_file(path)


@pytest.mark.parametrize("call, match", [
    (lambda h: h.fk(np.zeros(20)), r"Expected `q` to have shape \(\.\.\., 21\), got \(20,\)"),
    (lambda h: h.fk(np.full(21, np.nan)), r"Expected `q` to be finite"),
    (lambda h: h.points(np.zeros(21), ["index_knuckle"]), r"Unknown landmark 'index_knuckle'"),
    (lambda h: h.points(np.zeros(21), [("index:nail", (0, 0, 0))]), r"Unknown frame"),
    (lambda h: h.points(np.zeros(21), [("index:tip", (0, 0))]), r"shape \(3,\)"),
    (lambda h: Hand.from_anthropometry(9.0, 80.0), r"`hand_length` to lie in"),
    (lambda h: Hand.from_anthropometry(180.0, -1.0), r"`hand_breadth` to be finite and posi"),
    (lambda h: h.replace(origins=np.zeros((4, 3))), r"`origins` to have shape \(5, 3\)"),
    (lambda h: h.thumb.replace(cmc_angle=0.0), r"`cmc_angle` to lie in"),
    (lambda h: h.thumb.replace(metacarpal=3.0), r"`metacarpal` .* to exceed"),
    (lambda h: h.thumb.replace(limits=np.zeros((5, 2))), r"ordered"),
])
def test_bad_input(call, match):
    with pytest.raises(condyle.CondyleError, match=match):
        call(Hand.from_anthropometry(180.0, 80.0))


def test_condyle_hand_is_lazy_and_public():
    assert condyle.Hand is Hand and "Hand" in condyle.__all__ and "Hand" in dir(condyle)


# ---------------------------------------------------------------------- from_bones
def _bones(length):
    from condyle.hand.anthropometry import segment_lengths

    seg = segment_lengths(length)
    return {d: tuple(v for v in seg[d] if v is not None) for d in seg}


def test_from_bones_is_the_anthropometric_hand_of_its_bones(any_hand, rng, tmp_path):
    bones = _bones(190.0)
    built = Hand.from_bones(**bones, hand_breadth=85.0)
    ref = Hand.from_anthropometry(190.0, 85.0)
    q = rng.uniform(-0.3, 0.8, (5, 21))
    np.testing.assert_allclose(built.landmarks(q), ref.landmarks(q), atol=1e-9)
    # Named fields give the same hand; and the file round trip is exact.
    named = Hand.from_bones(thumb=dict(zip(("metacarpal", "proximal", "distal"),
                                           bones["thumb"], strict=True)),
                            **{f: dict(zip(("metacarpal", "proximal", "middle", "distal"),
                                           bones[f], strict=True))
                               for f in ("index", "middle", "ring", "little")},
                            hand_breadth=85.0)
    assert named == built
    assert Hand.from_file(built.to_file(tmp_path / "bones.toml")) == built
    # Measured bones, joint centre to joint centre: the straight finger's PIP centre.
    mine = Hand.from_bones(thumb=(46, 37, 30), index=(71, 47, 27, 18), middle=(71, 51, 32, 21),
                           ring=(64, 46, 31, 20), little=(56, 39, 22, 18))
    pip = mine.points(np.zeros(21), ["index_pip", "index_mcp"])
    assert np.linalg.norm(pip[0] - pip[1]) == pytest.approx(47.0, abs=1e-9)


@pytest.mark.parametrize("change, match", [
    ({"index": (71, -47, 27, 18)}, r"`index\.proximal` to be finite and positive"),
    ({"thumb": (46, 37)}, r"`thumb` to be 3 bone lengths"),
    ({"ring": {"metacarpal": 64, "proximal": 46, "middle": 31}}, r"missing 'distal'"),
    ({"ring": {"metacarpal": 64, "proximal": 46, "middle": 31, "distal": 20, "nail": 3}},
     r"unknown 'nail'"),
    ({"little": (56, 39, True, 18)}, r"`little\.middle` to be a number"),
    ({"middle": 5.0}, r"`middle` to be 4 bone lengths"),
    ({"hand_breadth": -1.0}, r"`hand_breadth`"),
])
def test_from_bones_bad_fields(change, match):
    fields = {**_bones(180.0), **change}
    with pytest.raises(condyle.CondyleError, match=match):
        Hand.from_bones(**fields)


def test_a_value_a_finger_refuses_names_the_finger(tmp_path):
    # The format reads a finger's fields; Hand.from_file builds the finger, which refuses
    # limits out of order: the error names the file and the digit.
    path = Hand.from_anthropometry(180.0, 80.0).to_file(tmp_path / "hand.toml")
    head, ring = path.read_text().split("[ring]")
    ring = re.sub(r"limits_rad = \[\[([^,\]]+), ([^\]]+)\]", r"limits_rad = [[\2, \1]", ring,
                  count=1)
    path.write_text(head + "[ring]" + ring)
    with pytest.raises(condyle.DataFileError, match=r"hand.toml: \[ring\]: .*limits"):
        Hand.from_file(path)


def test_scale_digit_scales_either_digit_by_its_fields():
    from condyle.hand.handfile import scale_digit

    hand = Hand.from_anthropometry(180.0, 80.0)
    for digit in (hand.thumb, hand.index):
        scaled = scale_digit(digit, 2.0)
        assert type(scaled) is type(digit)
        for name in ("metacarpal", "proximal", "distal"):
            assert getattr(scaled, name) == 2.0 * getattr(digit, name)
    assert scale_digit(hand.thumb, 2.0).cmc_separation == 2.0 * hand.thumb.cmc_separation
    assert scale_digit(hand.index, 2.0).pip.along == 2.0 * hand.index.pip.along
    assert scale_digit(hand.thumb, 0.5).ip.across == 0.5 * hand.thumb.ip.across
    with pytest.raises(condyle.CondyleError, match=r"`factor`"):
        scale_digit(hand.index, -1.0)
