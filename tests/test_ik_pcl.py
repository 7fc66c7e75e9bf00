"""Point-cloud IK: look-ups, refinement, saved clouds and the paper's errors."""

import numpy as np
import pytest

import condyle
from condyle import CondyleError, DataFileError, Finger
from condyle.ik import PointCloud, solve
from condyle.ik.pcl import solve_pcl
from condyle.workspace import sample_workspace


def test_look_up_is_the_brute_force_nearest_sample():
    # The paper's Algorithm 3: the sample whose fingertip is nearest, by brute force.
    finger = Finger.paper()
    cloud = PointCloud.build(finger, 3000, seed=4)
    targets = condyle.trajectories.heart()[::10]
    res = solve(finger, targets, method="pcl", cloud=cloud)
    d = np.linalg.norm(cloud.tips[None] - targets[:, None], axis=-1)
    np.testing.assert_array_equal(res.theta, cloud.theta[np.argmin(d, axis=1)])
    np.testing.assert_allclose(res.residual, d.min(axis=1), atol=1e-12)
    assert res.reachable is None and not res.converged.any()
    assert np.all(res.iterations == 0)


def test_cloud_is_coupled_and_deterministic():
    finger = Finger.paper_elliptic()
    a = PointCloud.build(finger, 500, seed=9)
    b = PointCloud.build(finger, 500, seed=9)
    np.testing.assert_array_equal(a.tips, b.tips)
    np.testing.assert_allclose(a.theta[:, 2], finger.alpha * a.theta[:, 3])
    free = PointCloud.build(finger, 500, seed=9, coupled=False)
    assert not free.coupled
    assert np.abs(free.theta[:, 2] - finger.alpha * free.theta[:, 3]).max() > 0.1


@pytest.mark.parametrize("coupled", [True, False])
def test_refined_round_trip_is_exact(finger, coupled):
    ws = sample_workspace(finger, 5000, seed=21, coupled=True)
    res = solve(finger, ws.tips, method="pcl", n_samples=4000, refine=True, coupled=coupled)
    assert res.success, res.message
    assert res.residual.max() < 1e-9 and np.all(res.reachable)
    np.testing.assert_allclose(res.theta[:, 2], finger.alpha * res.theta[:, 3], rtol=1e-14)


def test_refined_flags_unreachable_targets():
    finger = Finger.paper()
    res = solve_pcl(finger, [[0.0, 0.0, 150.0], [0.0, 40.0, 60.0], [0.0, 60.0, 50.0]],
                    refine=True)
    np.testing.assert_array_equal(res.converged, [False, False, True])
    np.testing.assert_array_equal(res.reachable, [False, True, True])
    np.testing.assert_allclose(res.residual[0], 150.0 - finger.length, atol=1e-6)


def test_paper_point_cloud_errors():
    # The paper: about 8000 samples give errors up to about 2 mm (heart) and 6 mm (circle).
    # Here (coupled clouds, seeds 0-4) the largest errors are 3-5 mm and 7-8 mm: the
    # circle's are larger because 103 of its points lie outside the in-limit workspace.
    finger = Finger.paper()
    heart, circle = condyle.trajectories.heart(), condyle.trajectories.circle()
    for seed in range(5):
        cloud = PointCloud.build(finger, 8000, seed=seed)
        h = solve(finger, heart, method="pcl", cloud=cloud)
        c = solve(finger, circle, method="pcl", cloud=cloud)
        assert 2.5 < h.residual.max() < 5.0 and 1.5 < h.residual.mean() < 2.5
        assert 6.0 < c.residual.max() < 9.0 and 2.0 < c.residual.mean() < 3.5
        # Never better than the exact nearest in-limit pose.
        nearest = solve(finger, circle).residual
        assert np.all(c.residual >= nearest - 1e-9)


def test_save_and_load(tmp_path):
    finger = Finger.paper_elliptic()
    cloud = PointCloud.build(finger, 300, seed=2)
    path = cloud.save(tmp_path / "cloud.npz")
    back = PointCloud.load(path)
    np.testing.assert_array_equal(back.theta, cloud.theta)
    assert back.coupled and back.matches(finger) and not back.matches(Finger.paper())
    targets = cloud.tips[:5] + 0.1
    np.testing.assert_array_equal(solve(finger, targets, method="pcl", cloud=back).theta,
                                  solve(finger, targets, method="pcl", cloud=cloud).theta)


def test_cloud_errors(tmp_path):
    finger = Finger.paper()
    cloud = PointCloud.build(finger, 50, seed=1)
    with pytest.raises(CondyleError, match="built for another finger"):
        solve(Finger.paper_elliptic(), [0.0, 50.0, 50.0], method="pcl", cloud=cloud)
    with pytest.raises(CondyleError, match="built for another finger"):
        solve(finger, [0.0, 50.0, 50.0], method="pcl", cloud=cloud, alpha=2.0)
    with pytest.raises(CondyleError, match="Expected `cloud` to be a PointCloud"):
        solve(finger, [0.0, 50.0, 50.0], method="pcl", cloud=cloud.workspace)
    with pytest.raises(CondyleError, match=r"expected a \.npz file name"):
        cloud.save(tmp_path / "cloud.csv")
    with pytest.raises(CondyleError, match="no such file"):
        PointCloud.load(tmp_path / "absent.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(DataFileError, match="not a condyle point-cloud file"):
        PointCloud.load(bad)
    ws_file = cloud.workspace.save(tmp_path / "ws.npz")  # a workspace, not a cloud
    with pytest.raises(DataFileError, match="not a condyle point-cloud file"):
        PointCloud.load(ws_file)
    with pytest.raises(CondyleError, match="Expected `n` to be a positive integer"):
        solve(finger, [0.0, 50.0, 50.0], method="pcl", n_samples=0)
    with pytest.raises(CondyleError, match="to be finite"):
        solve(finger, [0.0, np.nan, 50.0], method="pcl", cloud=cloud)
