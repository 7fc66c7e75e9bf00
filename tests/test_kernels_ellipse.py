"""The joint kernel: the vectorisable sine and cosine, and the contact against the angle form."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from condyle.joint import ellipse_contact, ellipse_contact_derivative
from condyle.kernels import ellipse
from condyle.kernels.backend import HAVE_NUMBA, NUMPY

_, contact_frame, contact_jet, contact_shape = NUMPY.get(ellipse.build)
sincos = ellipse.poly_sincos  # what the compiled loops use
ULP = np.finfo(float).eps


def test_sincos_within_an_ulp_of_libm():
    x = np.concatenate([np.linspace(-100, 100, 200_001), np.arange(-64, 65) * np.pi / 4,
                        [0.0, -0.0, 1e-300, np.pi / 2, -np.pi]])
    s, c = sincos(x)
    assert np.abs(s - np.sin(x)).max() <= 2 * ULP
    assert np.abs(c - np.cos(x)).max() <= 2 * ULP
    assert np.all(s * s + c * c - 1 < 4 * ULP)


@given(st.floats(-1e4, 1e4))
def test_sincos_property(x):
    s, c = sincos(np.float64(x))
    assert abs(s - np.sin(x)) <= 2 * ULP and abs(c - np.cos(x)) <= 2 * ULP


def test_atan2_within_two_ulp_of_libm(rng):
    n = 400_000
    y = rng.normal(size=n) * 10.0 ** rng.uniform(-8, 8, n)
    x = rng.normal(size=n) * 10.0 ** rng.uniform(-8, 8, n)
    edges = np.array([0.0, -0.0, 1.0, -1.0, 1e-300, -1e-300, 3.0, -3.0])
    y = np.concatenate([y, np.repeat(edges, edges.size)])
    x = np.concatenate([x, np.tile(edges, edges.size)])
    ref = np.arctan2(y, x)
    got = ellipse.poly_atan2(y, x)
    assert np.all(np.abs(got - ref) <= 2 * np.spacing(np.abs(ref)))
    np.testing.assert_array_equal(np.signbit(got), np.signbit(ref))  # (atan2(-0, 1) = -0)


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_compiled_atan2_is_the_numpy_form(rng):
    from condyle.kernels.backend import compiled, entry

    atan2 = compiled().get(ellipse.build_trig)[1]

    @entry
    def run(y, x, out):  # pragma: no cover - compiled
        for i in range(y.shape[0]):
            out[i] = atan2(y[i], x[i])

    y, x = rng.normal(size=(2, 10_000))
    out = np.empty_like(y)
    run(y, x, out)
    ref = ellipse.poly_atan2(y, x)  # (the compiled form may fuse a multiply and an add)
    assert np.all(np.abs(out - ref) <= 2 * np.spacing(np.abs(ref)))


@given(st.floats(0.01, 50), st.floats(0.01, 50), st.floats(-7, 7))
def test_frame_angle_of_the_jet_is_the_atan2_form(across, along, theta):
    u, z, cp, sp, du, dz, dphi = contact_jet(across, along, theta)
    u2, z2, phi = ellipse_contact(across, along, theta)
    assert (u, z) == (u2, z2)
    np.testing.assert_allclose([cp, sp], [np.cos(phi), np.sin(phi)], atol=1e-12)
    np.testing.assert_allclose([du, dz, dphi], ellipse_contact_derivative(across, along, theta),
                               rtol=0, atol=0)


def test_jet_matches_central_differences():
    theta = np.linspace(-3, 3, 61)
    h = 1e-6
    up = np.array(contact_frame(5.0, 2.5, theta + h)[:2])
    down = np.array(contact_frame(5.0, 2.5, theta - h)[:2])
    jet = contact_jet(5.0, 2.5, theta)
    np.testing.assert_allclose(jet[4:6], (up - down) / (2 * h), atol=1e-7)
    _, _, phi_up = ellipse_contact(5.0, 2.5, theta + h)
    _, _, phi_down = ellipse_contact(5.0, 2.5, theta - h)
    np.testing.assert_allclose(jet[6], (phi_up - phi_down) / (2 * h), atol=1e-7)
