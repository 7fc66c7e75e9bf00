"""The paper's IK experiment (Figs. 7-8): heart and circle by point cloud and Newton."""

import numpy as np
import pytest

from condyle import CondyleError, Finger
from condyle.ik.experiment import EXPERIMENT_METHODS, paper_ik_experiment, trajectory_ik


@pytest.fixture(scope="module")
def runs():
    return paper_ik_experiment(methods=EXPERIMENT_METHODS)


def test_heart(runs):
    heart = runs["heart"]
    assert len(heart.targets) == 629
    assert heart.unreachable_within_limits.size == 0
    assert heart.max_error("newton") < 1e-9 and heart.max_error("newton_free") < 1e-9
    assert heart.max_error("pcl_refine") < 1e-9
    # The paper: about +-2 mm. The look-up misses by 2 mm on average, up to about 4.6 mm.
    assert 1.5 < heart.errors("pcl").mean() < 2.5 and heart.max_error("pcl") < 5.0
    assert heart.max_error("optimize") < 1e-3


def test_circle_needs_a_hyperextended_mcp(runs):
    circle = runs["circle"]
    assert len(circle.targets) == 361
    # Points 219..321 (the circle's part nearest the palm, angles 219-321 degrees) are
    # reachable with the coupling only with theta2 < 0.
    np.testing.assert_array_equal(circle.unreachable_within_limits, np.arange(219, 322))
    np.testing.assert_array_equal(circle.outside_limits, np.arange(219, 322))
    assert circle.out_of_reach.size == 0
    free = circle.results["newton_free"]
    assert free.residual.max() < 1e-9
    assert np.all(free.theta[219:322, 1] < 0) and np.all(free.theta[:219, 1] >= 0)
    # Newton is exact wherever the circle is reachable within the limits.
    reach = circle.newton.converged
    assert circle.errors("newton")[reach].max() < 1e-9
    assert 5.0 < circle.errors("newton")[~reach].max() < 6.0
    # The paper: up to about 6 mm for the look-up. Here about 8 mm at worst.
    assert 6.0 < circle.max_error("pcl") < 9.0
    assert circle.axis_errors("pcl").shape == (361, 3)
    assert "103 points unreachable within the limits" in circle.message


def test_custom_trajectory_and_errors():
    pts = Finger.paper().fk(np.zeros((3, 4)))
    run = trajectory_ik(Finger.paper(), pts, methods=("newton",))
    assert run.name == "custom" and run.max_error("newton") < 1e-9
    with pytest.raises(CondyleError, match="No 'pcl' result"):
        run.errors("pcl")
    with pytest.raises(CondyleError, match="Expected methods from"):
        trajectory_ik(methods=("magic",))
    with pytest.raises(CondyleError, match="only to a named trajectory"):
        trajectory_ik(Finger.paper(), pts, radius=3.0)
    small = trajectory_ik(trajectory="circle", radius=5.0, methods=("pcl",), n_samples=500)
    assert small.n_samples == 500 and small.unreachable_within_limits.size == 0
