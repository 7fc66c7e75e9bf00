"""MJCF export checked by MuJoCo's own kinematics and simulation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import condyle
from condyle.export import (
    Skeleton,
    mjcf_joint_names,
    mjcf_qpos,
    mjcf_theta,
    theta_from_phi,
    to_mjcf,
)
from condyle.export.xmlfile import xml_numbers
from helpers.export import FITTED_LIKE, MARKERS, finger_states, fingers
from helpers.mjcf import (
    SIM_COUPLING_RESIDUAL,
    SIM_LIMIT_OVERSHOOT,
    SIM_SLIDE_RESIDUAL_MM,
    engine_polynomial_fill,
    equality_residuals,
    load_mjcf,
    simulate,
    sites_mm,
)
from helpers.optional import require

#: Sites against condyle's landmarks with the slides filled exactly, mm.
EXACT_TOL_MM = 1e-9
#: The engine's equality residual at a state filled through its own polynomials, m.
POLY_FILL_TOL = 1e-12
#: A bound that is never approached would test nothing: the worst error seen at
#: random states must reach this fraction of it.
TIGHTNESS = 0.5
#: Gravity simulation: its length, s (the bounds it is held to: helpers.mjcf's SIM_*).
SIM_SECONDS = 1.0
N_STATES = 300



@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=1, max_size=6))
def test_xml_numbers_read_back_exactly(values):
    """The numbers both XML formats write: one token a number, each the same float again."""
    assert [float(t) for t in xml_numbers(np.array(values)).split(" ")] == values
    assert xml_numbers(values[0]) == repr(float(values[0]))

def test_loads_with_radian_limits_and_named_joints(export_finger, tmp_path, capfd):
    res = to_mjcf(export_finger, tmp_path / "f.xml")
    text = (tmp_path / "f.xml").read_text()
    assert '<compiler angle="radian"' in text
    assert "Worst contact-point error" in text and "mcp_flexion:" in text
    _, model, _ = load_mjcf(res.path, capfd)
    assert [model.joint(i).name for i in range(model.njnt)] == res.joint_names
    assert res.joint_names == mjcf_joint_names(export_finger)
    hinge = model.joint("pip_flexion")
    phi_limits = condyle.ellipse_contact(export_finger.pip.across, export_finger.pip.along,
                                         export_finger.limits[2])[2]
    np.testing.assert_allclose(hinge.range, phi_limits, rtol=0, atol=1e-15)
    assert model.nsite == 5 and model.ngeom == 4
    n_slides = 2 * sum(not getattr(export_finger, f).is_circle
                       for f in ("abduction", "mcp", "pip", "dip"))
    assert model.nq == 4 + n_slides
    assert model.neq == n_slides + 1  # the slides' polynomials and the coupling


def test_sites_match_condyle_exactly_with_slides_filled(export_finger, tmp_path):
    res = to_mjcf(export_finger, tmp_path / "f.xml")
    mujoco, model, data = load_mjcf(res.path)
    theta = finger_states(export_finger, N_STATES, seed=11)
    sites = sites_mm(mujoco, model, data, res.site_names, mjcf_qpos(export_finger, theta))
    assert np.abs(sites - export_finger.landmarks(theta)).max() <= EXACT_TOL_MM


def test_qpos_batch_matches_single_and_inverts(export_finger):
    theta = finger_states(export_finger, 7, seed=2)
    batch = mjcf_qpos(export_finger, theta)
    single = np.array([mjcf_qpos(export_finger, t) for t in theta])
    np.testing.assert_array_equal(batch, single)
    np.testing.assert_allclose(mjcf_theta(export_finger, batch), theta, rtol=0, atol=1e-12)
    assert mjcf_qpos(export_finger, theta.reshape(7, 1, 4)).shape == (7, 1, batch.shape[-1])


def test_sites_through_the_engines_polynomials_stay_within_the_bound(export_finger, tmp_path):
    res = to_mjcf(export_finger, tmp_path / "f.xml")
    mujoco, model, data = load_mjcf(res.path)
    theta = finger_states(export_finger, N_STATES, seed=12)
    qpos = engine_polynomial_fill(mujoco, model, mjcf_qpos(export_finger, theta))
    np.testing.assert_allclose(qpos, mjcf_qpos(export_finger, theta, exact=False),
                               rtol=0, atol=1e-15)
    for q in qpos[:20]:  # the engine agrees that these states satisfy its slide equalities
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        names = [model.equality(i).name for i in range(model.neq)]
        slide = [r for r, n in zip(equality_residuals(mujoco, data), names, strict=True)
                 if not n.endswith("_coupling")]
        assert np.abs(slide).max(initial=0.0) <= POLY_FILL_TOL
    sites = sites_mm(mujoco, model, data, res.site_names, qpos)
    error = np.linalg.norm(sites - export_finger.landmarks(theta), axis=-1)
    assert error.max() <= res.bound + EXACT_TOL_MM


@pytest.mark.parametrize("index", range(4))
def test_each_joints_bound_is_true_and_not_loose(index, tmp_path):
    finger = condyle.Finger.paper_elliptic()
    res = to_mjcf(finger, tmp_path / "f.xml")
    mujoco, model, data = load_mjcf(res.path)
    rng = np.random.default_rng(100 + index)
    theta = np.zeros((N_STATES, 4))
    theta[:, index] = rng.uniform(*finger.limits[index], N_STATES)
    qpos = engine_polynomial_fill(mujoco, model, mjcf_qpos(finger, theta))
    tip = sites_mm(mujoco, model, data, ["lm_tip"], qpos)[:, 0]
    error = np.linalg.norm(tip - finger.fk(theta), axis=-1)
    bound = res.max_error[condyle.JOINT_NAMES[index]]
    assert error.max() <= bound
    assert error.max() >= TIGHTNESS * bound


def test_coupling_polynomial_within_its_bound(export_finger, tmp_path):
    res = to_mjcf(export_finger, tmp_path / "f.xml")
    mujoco, model, data = load_mjcf(res.path)
    i = model.equality("dip_flexion_coupling").id
    assert model.eq_obj1id[i] == model.joint("dip_flexion").id
    assert model.eq_obj2id[i] == model.joint("pip_flexion").id
    lo, hi = export_finger.coupled_limits[2]
    theta3 = np.random.default_rng(5).uniform(lo, hi, N_STATES)
    exact = export_finger.couple(0.0, 0.0, theta3)
    pip, dip = export_finger.pip, export_finger.dip
    phi3 = condyle.ellipse_contact(pip.across, pip.along, theta3)[2]
    phi4 = np.polynomial.polynomial.polyval(phi3, model.eq_data[i, :5])
    engine = exact.copy()
    engine[:, 3] = theta_from_phi(dip.across, dip.along, phi4)
    phi4_exact = condyle.ellipse_contact(dip.across, dip.along, exact[:, 3])[2]
    assert np.abs(phi4 - phi4_exact).max() <= res.coupling_error["dip_flexion"] + 1e-15
    sites = sites_mm(mujoco, model, data, ["lm_tip"], mjcf_qpos(export_finger, engine))[:, 0]
    tip_error = np.linalg.norm(sites - export_finger.fk(exact), axis=-1)
    assert tip_error.max() <= res.coupling_tip_error["dip_flexion"] + EXACT_TOL_MM


def consistent_state(finger, theta3):
    """A coupled pose whose slides and DIP follow the exported polynomials."""
    sk = Skeleton.from_finger(finger)
    theta = finger.couple(0.2, 0.5, theta3)
    fit = sk.couplings[0][2]
    phi3 = condyle.ellipse_contact(finger.pip.across, finger.pip.along, theta3)[2]
    phi4 = np.polynomial.polynomial.polyval(phi3, fit.coef)
    theta[3] = theta_from_phi(finger.dip.across, finger.dip.along, phi4)
    return mjcf_qpos(finger, theta, exact=False)


def test_simulation_under_gravity_keeps_the_equalities(export_finger, tmp_path):
    res = to_mjcf(export_finger, tmp_path / "f.xml")
    mujoco, model, data = load_mjcf(res.path)
    lo, hi = export_finger.coupled_limits[2]
    data.qpos[:] = consistent_state(export_finger, 0.5 * (lo + hi))
    names = [model.equality(i).name for i in range(model.neq)]
    is_coupling = np.array([n.endswith("_coupling") for n in names])
    start = data.qpos.copy()
    worst, overshoot = simulate(mujoco, model, data, condyle.JOINT_NAMES, SIM_SECONDS)
    assert np.all(np.isfinite(data.qpos))
    assert np.abs(data.qpos - start).max() > 0.05  # it did fall
    assert all(w.number == 0 for w in data.warning)
    assert worst[~is_coupling].max(initial=0.0) * 1e3 <= SIM_SLIDE_RESIDUAL_MM
    assert worst[is_coupling].max() <= SIM_COUPLING_RESIDUAL
    assert overshoot <= SIM_LIMIT_OVERSHOOT


#: Structure: identical through every round trip.
STRUCTURE_FIELDS = ("jnt_type", "jnt_limited", "eq_type", "eq_obj1id", "eq_obj2id",
                    "geom_type", "exclude_signature", "body_parentid", "jnt_bodyid",
                    "site_bodyid", "qpos0")
#: Numbers: identical through ``MjSpec`` itself; MuJoCo's own XML writer
#: (``MjSpec.to_xml``) prints 6 significant digits and has no setting for more.
NUMBER_FIELDS = ("body_pos", "body_quat", "body_ipos", "body_mass", "body_inertia", "jnt_axis",
                 "jnt_pos", "jnt_range", "jnt_solref", "dof_damping", "eq_data", "eq_solref",
                 "eq_solimp", "site_pos", "geom_pos", "geom_size")
WRITER_RTOL = 5e-6
#: Sites after MuJoCo's 6-digit text, mm.
WRITER_SITE_TOL_MM = 1e-3


def test_round_trip_through_mjspec_loses_nothing(export_finger, tmp_path):
    mujoco = require("mujoco")
    res = to_mjcf(export_finger, tmp_path / "f.xml")
    model = mujoco.MjModel.from_xml_path(str(res.path))
    spec = mujoco.MjSpec.from_file(str(res.path))
    compiled = spec.compile()
    for field in STRUCTURE_FIELDS + NUMBER_FIELDS:  # the spec holds every number exactly
        np.testing.assert_array_equal(getattr(compiled, field), getattr(model, field),
                                      err_msg=field)
    text = spec.to_xml()
    assert mujoco.MjSpec.from_string(text).to_xml() == text
    again = mujoco.MjModel.from_xml_string(text)
    for field in STRUCTURE_FIELDS:
        np.testing.assert_array_equal(getattr(again, field), getattr(model, field), err_msg=field)
    for field in NUMBER_FIELDS:
        ref = getattr(model, field)
        np.testing.assert_allclose(getattr(again, field), ref, rtol=WRITER_RTOL,
                                   atol=WRITER_RTOL * np.abs(ref).max(), err_msg=field)
    assert again.opt.timestep == model.opt.timestep
    for kind, n in (("body", model.nbody), ("joint", model.njnt), ("site", model.nsite),
                    ("equality", model.neq), ("geom", model.ngeom)):
        assert [getattr(again, kind)(i).name for i in range(n)] == \
               [getattr(model, kind)(i).name for i in range(n)]
    theta = finger_states(export_finger, 50, seed=8)
    qpos = mjcf_qpos(export_finger, theta)
    exact = sites_mm(mujoco, compiled, mujoco.MjData(compiled), res.site_names, qpos)
    assert np.abs(exact - export_finger.landmarks(theta)).max() <= EXACT_TOL_MM
    sites = sites_mm(mujoco, again, mujoco.MjData(again), res.site_names, qpos)
    assert np.abs(sites - export_finger.landmarks(theta)).max() <= WRITER_SITE_TOL_MM


def test_adjacent_bones_never_collide(export_finger, tmp_path):
    res = to_mjcf(export_finger, tmp_path / "f.xml")
    mujoco, model, data = load_mjcf(res.path)
    pairs = {tuple(sorted((model.body(p >> 16).name, model.body(p & 0xFFFF).name)))
             for p in model.exclude_signature}
    assert pairs == {("metacarpal", "proximal"), ("intermediate", "proximal"),
                     ("distal", "intermediate")}
    adjacent = {("metacarpal", "proximal"), ("proximal", "intermediate"),
                ("intermediate", "distal")}
    for q in mjcf_qpos(export_finger, finger_states(export_finger, 50, seed=4)):
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        for c in data.contact[: data.ncon]:
            bodies = (model.body(model.geom_bodyid[c.geom1]).name,
                      model.body(model.geom_bodyid[c.geom2]).name)
            assert bodies not in adjacent and bodies[::-1] not in adjacent


def test_two_fingers_on_a_root_share_one_file(tmp_path):
    mujoco = require("mujoco")
    placement = np.eye(4)
    placement[:3, :3] = condyle.EllipticJoint.circle("abduction", 1.0).transform(0.3)[:3, :3]
    placement[:3, 3] = [20.0, 0.0, 5.0]
    sk = Skeleton.from_fingers({"index_": (condyle.Finger.paper_elliptic(), np.eye(4)),
                                "middle_": (FITTED_LIKE, placement)})
    res = to_mjcf(sk, tmp_path / "hand.xml")
    model = mujoco.MjModel.from_xml_path(str(res.path))
    data = mujoco.MjData(model)
    theta = np.stack([finger_states(f, 20, seed=k) for k, f in enumerate(sk.fingers)], axis=1)
    sites = sites_mm(mujoco, model, data, res.site_names, mjcf_qpos(sk, theta))
    expected = sk.site_positions(theta)
    assert np.abs(sites - expected).max() <= EXACT_TOL_MM
    assert res.site_names[5] == "lm_middle_metacarpal_base"


def test_bad_input_is_refused(tmp_path):
    with pytest.raises(condyle.CondyleError, match="Expected `model` to be a Finger"):
        to_mjcf("paper", tmp_path / "f.xml")
    with pytest.raises(condyle.CondyleError, match=r"Expected `theta` to have shape \(\.\.\., 4\)"):
        mjcf_qpos(condyle.Finger.paper(), [0.1, 0.2, 0.3])
    with pytest.raises(condyle.CondyleError, match="Expected `qpos` to have shape"):
        mjcf_theta(condyle.Finger.paper_elliptic(), np.zeros(4))
    with pytest.raises(condyle.CondyleError, match="non-empty dict"):
        Skeleton.from_fingers({})
    with pytest.raises(condyle.CondyleError, match="rigid"):
        Skeleton.from_fingers({"a": (condyle.Finger.paper(), 2 * np.eye(4))})


def test_extra_markers_are_sites_where_condyle_puts_them(tmp_path):
    mujoco = require("mujoco")
    sk = Skeleton.from_finger(FITTED_LIKE, markers=MARKERS)
    res = to_mjcf(sk, tmp_path / "f.xml")
    assert set(MARKERS) <= set(res.site_names) and len(res.site_names) == 9
    model = mujoco.MjModel.from_xml_path(str(res.path))
    theta = finger_states(FITTED_LIKE, 30, seed=9)
    sites = sites_mm(mujoco, model, mujoco.MjData(model), res.site_names, mjcf_qpos(sk, theta))
    assert np.abs(sites - sk.site_positions(theta)).max() <= EXACT_TOL_MM
    landmarks = [res.site_names.index("lm_" + n) for n in condyle.LANDMARK_NAMES]
    np.testing.assert_allclose(sk.site_positions(theta)[:, landmarks],
                               FITTED_LIKE.landmarks(theta), rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("markers", "message"),
    [
        ([("nail", "distal")], "Expected `markers` to be a dict"),
        ({"nail": "distal"}, "to be \\(body, point\\)"),
        ({"nail": ("thumb", [0, 0, 0])}, "to be one of"),
        ({"lm_tip": ("distal", [0, 0, 0])}, "already a site"),
        ({"nail": ("distal", [0, 0])}, r"Expected `markers\['nail'\]` to have shape \(\.\.\., 3\)"),
    ],
)
def test_bad_markers_are_refused(markers, message):
    with pytest.raises(condyle.CondyleError, match=message):
        Skeleton.from_finger(condyle.Finger.paper(), markers=markers)


def test_a_finger_without_coupled_poses_is_refused():
    finger = condyle.Finger.paper().replace(limits=[[-1, 1], [0, 1], [0.0, 0.2], [0.5, 1.0]])
    with pytest.raises(condyle.CondyleError, match="No coupled pose"):
        Skeleton.from_finger(finger)


@settings(max_examples=25)
@given(fingers(), st.integers(0, 2**31 - 1))
def test_any_finger_is_exact_and_within_its_bound(tmp_path_factory, finger, seed):
    mujoco = require("mujoco")
    res = to_mjcf(finger, tmp_path_factory.mktemp("f") / "f.xml")
    model = mujoco.MjModel.from_xml_path(str(res.path))
    data = mujoco.MjData(model)
    theta = finger_states(finger, 40, seed)
    exact = sites_mm(mujoco, model, data, res.site_names, mjcf_qpos(finger, theta))
    assert np.abs(exact - finger.landmarks(theta)).max() <= EXACT_TOL_MM
    poly = sites_mm(mujoco, model, data, res.site_names,
                    engine_polynomial_fill(mujoco, model, mjcf_qpos(finger, theta)))
    assert np.linalg.norm(poly - finger.landmarks(theta), axis=-1).max() <= res.bound + EXACT_TOL_MM
