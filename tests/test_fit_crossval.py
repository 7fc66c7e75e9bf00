"""K-fold cross-validation of the circle and ellipse fits."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from condyle import CondyleError
from condyle.fit import (
    compare_models,
    cross_validate,
    ellipse_points,
    fit_circle,
    fit_ellipse,
    kfold,
)


def noisy(rng, axes, n=600, noise=0.5, span=(0.2, 2.9)):
    """Three sweeps of a trajectory over `span`, as a recording would repeat them."""
    t = np.tile(np.linspace(*span, n // 3), 3)
    xy = ellipse_points(t, axes)
    return xy + rng.normal(0.0, noise, xy.shape)


@settings(max_examples=50, deadline=None)
@given(n=st.integers(2, 300), k=st.integers(2, 20), scheme=st.sampled_from(["contiguous",
                                                                             "random"]))
def test_kfold_is_an_even_partition(n, k, scheme):
    if k > n:
        with pytest.raises(CondyleError, match="2 <= k <= n"):
            kfold(n, k, scheme=scheme)
        return
    folds = kfold(n, k, scheme=scheme, seed=0)
    sizes = np.bincount(folds, minlength=k)
    assert folds.shape == (n,) and sizes.sum() == n
    assert sizes.min() >= 1 and sizes.max() - sizes.min() <= 1
    if scheme == "contiguous":
        assert np.all(np.diff(folds) >= 0)


def test_kfold_reference_and_seeds():
    np.testing.assert_array_equal(kfold(7, 3), [0, 0, 0, 1, 1, 2, 2])
    np.testing.assert_array_equal(kfold(50, 5, scheme="random", seed=3),
                                  kfold(50, 5, scheme="random", seed=3))
    assert not np.array_equal(kfold(50, 5, scheme="random", seed=3),
                              kfold(50, 5, scheme="random", seed=4))


@pytest.mark.parametrize(("args", "kwargs", "match"), [
    ((10, 1), {}, "2 <= k <= n"),
    ((3, 4), {}, "2 <= k <= n"),
    ((10, 2.5), {}, "`k` to be an integer"),
    ((10, True), {}, "`k` to be an integer"),
    ((-1, 2), {}, "non-negative integer"),
    ((10, 2), {"scheme": "blocked"}, "Unknown fold scheme"),
])
def test_kfold_errors(args, kwargs, match):
    with pytest.raises(CondyleError, match=match):
        kfold(*args, **kwargs)


def test_held_out_errors_come_from_fits_without_their_fold():
    rng = np.random.default_rng(0)
    xy = noisy(rng, (40, 30))
    cv = cross_validate(xy, "ellipse", 4, centre=(0, 0), method="metric")
    for j in range(4):
        held = cv.folds == j
        fit = fit_ellipse(xy[~held], (0, 0), "metric")
        np.testing.assert_allclose(cv.errors[held], fit.error(xy[held]), rtol=1e-9)
        assert cv.train_mse[j] == pytest.approx(fit.mse, rel=1e-9)
        assert cv.fold_mse[j] == pytest.approx(np.mean(cv.errors[held] ** 2))
    assert cv.cv_mse == pytest.approx(np.mean(cv.errors**2))
    assert cv.full_mse == pytest.approx(fit_ellipse(xy, (0, 0), "metric").mse)
    assert cv.cv_mse > cv.full_mse        # held-out error exceeds the training error
    assert cv.success and len(cv.fits) == 4 and cv.score == "paper"


def test_ellipse_wins_on_ellipse_data():
    rng = np.random.default_rng(1)
    xy = noisy(rng, (40, 30))
    for score in ("paper", "radial", "distance"):
        method = "metric" if score == "paper" else "geometric"
        cmp = compare_models(xy, centre=(0, 0), method=method, score=score)
        assert cmp.ellipse_better, cmp.message
        assert cmp.ratio < 0.7 and cmp.folds_won == 5


def test_ellipse_does_not_win_on_circle_data():
    # Its extra parameter lowers the training error, never the held-out error by more than a tie.
    rng = np.random.default_rng(2)
    xy = noisy(rng, (35, 35), noise=1.0)
    cmp = compare_models(xy, centre=(0, 0), score="distance")
    assert cmp.train_ratio <= 1.0
    assert not cmp.ellipse_better
    assert cmp.ratio > 0.99
    assert "ellipse ties" in cmp.message or "worse" in cmp.message


def test_shared_folds_and_random_scheme():
    rng = np.random.default_rng(3)
    xy = noisy(rng, (40, 30), n=300)
    cmp = compare_models(xy, 3, centre=(0, 0), scheme="random", seed=7)
    np.testing.assert_array_equal(cmp.circle.folds, cmp.ellipse.folds)
    np.testing.assert_array_equal(cmp.circle.folds, kfold(300, 3, scheme="random", seed=7))
    assert cmp.circle.scheme == "random" and "random CV" in cmp.message
    np.testing.assert_allclose(cmp.fold_difference, cmp.ellipse.fold_mse - cmp.circle.fold_mse)


def test_explicit_folds_are_relabelled():
    rng = np.random.default_rng(4)
    xy = noisy(rng, (40, 30), n=90)
    labels = np.repeat([10, 20, 30], 30)
    cv = cross_validate(xy, "circle", folds=labels, centre=(0, 0))
    np.testing.assert_array_equal(cv.folds, np.repeat([0, 1, 2], 30))
    assert cv.k == 3 and cv.scheme == "given"


def test_paper_method_cross_validates_with_its_solver():
    rng = np.random.default_rng(5)
    xy = noisy(rng, (40, 30), n=300)
    cmp = compare_models(xy, centre=(0, 0), method="paper",
                         ellipse_options={"solver": "gauss-newton"})
    assert all(f.solver == "gauss-newton" for f in cmp.ellipse.fits)
    assert cmp.circle.method == "paper"


def test_results_serialise():
    rng = np.random.default_rng(6)
    xy = noisy(rng, (40, 30), n=150)
    cmp = compare_models(xy, centre=(0, 0))
    data = json.loads(json.dumps(cmp.to_dict()))
    assert data["ratio"] == pytest.approx(cmp.ratio)
    assert data["ellipse"]["cv_mse"] == pytest.approx(cmp.ellipse.cv_mse)
    assert cmp.message in repr(cmp) and cmp.circle.message in repr(cmp.circle)


def test_failed_fold_fits_are_reported():
    rng = np.random.default_rng(7)
    t = rng.uniform(-0.15, 0.15, 300)
    xy = np.column_stack([200 * np.sin(t), 200 * np.cos(t)]) + rng.normal(0, 1.0, (300, 2))
    cv = cross_validate(xy, "ellipse", 3, rotated=True)
    assert not cv.success and "failed" in cv.message


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"model": "parabola"}, "Unknown model"),
    ({"score": "mae"}, "Unknown score"),
    ({"folds": [0, 1]}, "Expected `folds` to be 9 integers"),
    ({"folds": np.zeros(9, dtype=int)}, "at least 2 folds"),
    ({"folds": np.linspace(0, 1, 9)}, "integers"),
    ({"k": 10}, "2 <= k <= n"),
    ({"radius": 3.0}, "Bad option for fit_circle"),
    ({"method": "paper"}, "needs the centre"),
    ({"xy": [[1.0, 2.0, 3.0]]}, r"shape \(\.\.\., 2\)"),
])
def test_cross_validate_errors(kwargs, match):
    t = np.linspace(0.1, 3.0, 9)
    args = {"xy": np.column_stack([4 * np.cos(t), 3 * np.sin(t)]), "model": "circle", "k": 3,
            **kwargs}
    with pytest.raises(CondyleError, match=match):
        cross_validate(**args)


def test_fold_too_small_for_the_model_raises():
    t = np.linspace(0.1, 3.0, 6)
    xy = np.column_stack([4 * np.cos(t), 3 * np.sin(t)])
    with pytest.raises(CondyleError, match="at least 5 points"):
        cross_validate(xy, "ellipse", 3, rotated=True)
    assert fit_circle(xy).success
