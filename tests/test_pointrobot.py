"""Point-robot simulator and the paper scenarios."""

import numpy as np
import pytest

from apf_highway.paper import load_scenarios, run_paper, run_variant
from apf_highway.params import FieldParams
from apf_highway.pointrobot import Obstacle, Robot, path_metrics, simulate

POINT = FieldParams(length_m=0, width_m=0, buffer_s_m=0, buffer_d_m=0, rho0_m=2.0, k_rep=0.5,
                    d_safe_m=2.0, b_m=1.5, centred_a_m=3.0, centred_b_m=1.5)


def test_free_robot_drives_straight_to_goal_within_limits():
    robot = Robot()
    traj = simulate((0, 0), (20, 5), [], "focal-relative", POINT, robot)
    assert traj.reached and not traj.collided
    m = path_metrics(traj, (0, 0), (20, 5), np.zeros(0))
    assert m["max_lateral_deviation_m"] < 1e-9
    assert m["path_length_m"] == pytest.approx(np.hypot(20, 5), abs=robot.goal_tol)
    speeds = np.linalg.norm(traj.v, axis=1)
    assert speeds.max() <= robot.v_max + 1e-9
    accel = np.linalg.norm(np.diff(traj.v, axis=0), axis=1) / robot.dt
    assert accel.max() <= robot.a_max + 1e-9


@pytest.mark.parametrize("shape", ["circular", "centred-ellipse", "focal-obstacle",
                                   "focal-relative"])
def test_static_obstacle_is_never_entered(shape):
    obstacle = Obstacle(p0=(10.0, 0.4), radius=0.8)
    traj = simulate((0, 0), (20, 0), [obstacle], shape, POINT, Robot())
    clearance = np.linalg.norm(traj.p - np.array(obstacle.p0), axis=1) - obstacle.radius
    assert not traj.collided and clearance.min() > 0.0
    assert traj.reached


def test_waypoint_obstacle_follows_its_path():
    o = Obstacle(p0=(0, 0), v=(1.0, 0.0), waypoints=((2, 0), (2, 2)))
    p, v = o.state(3.0)
    np.testing.assert_allclose(p, [2.0, 1.0])
    np.testing.assert_allclose(v, [0.0, 1.0])


def test_every_paper_scenario_reaches_the_goal_without_collision():
    data = load_scenarios()
    for figure in data["figure"]:
        for variant in figure["variants"]:
            row, _ = run_variant(data, figure, variant)
            assert row["reached_goal"] and not row["collided"], (figure["id"], variant)


def test_run_paper_writes_all_outputs(tmp_path):
    run_paper(tmp_path)
    for name in ["fig2.png", "fig3.png", "fig4.png", "fig5.png", "fig6.png", "kv_sweep.png",
                 "paper_metrics.csv", "paper_metrics.md"]:
        assert (tmp_path / name).stat().st_size > 100, name
    header = (tmp_path / "paper_metrics.csv").read_text().splitlines()[0].split(",")
    for col in ["figure", "variant", "kv", "reached_goal", "collided", "time_to_goal_s",
                "path_length_m", "min_clearance_m", "max_abs_curvature_1pm",
                "mean_abs_curvature_1pm", "max_lateral_deviation_m"]:
        assert col in header
