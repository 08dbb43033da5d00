"""Perception on a curved road: the Python path that roundabouts and racetracks take (fast)."""

import numpy as np
import pytest
from highway_env.road.lane import CircularLane
from highway_env.road.road import RoadNetwork

from apf_highway import step
from apf_highway.controller import APFController
from apf_highway.scene import LaneTracker, build_scene

RADIUS_M, WIDTH_M = 50.0, 4.0


def ring() -> RoadNetwork:
    """Two concentric lanes of a quarter circle, 4 m apart (lane 0 the outer one)."""
    net = RoadNetwork()
    for k in range(2):
        net.add_lane("a", "b", CircularLane([0.0, 0.0], RADIUS_M - WIDTH_M * k, 0.0, np.pi / 2,
                                            clockwise=True, width=WIDTH_M))
    return net


def row(lane, s, speed, ego=None):
    """An observation row of a car at arc length s on `lane`, driving along it at `speed`."""
    p = lane.position(s, 0.0)
    h = lane.heading_at(s)
    v = speed * np.array([np.cos(h), np.sin(h)])
    if ego is not None:  # the others are relative to the ego
        p, v = p - ego[1:3], v - ego[3:5]
    return np.array([1.0, *p, *v, np.cos(h), np.sin(h)])


def test_cars_on_a_circular_lane_are_seen_in_arc_length_and_braked_for():
    net = ring()
    outer, inner = net.get_lane(("a", "b", 0)), net.get_lane(("a", "b", 1))
    ego = row(outer, 10.0, 20.0)
    obs = np.vstack([ego, row(outer, 30.0, 5.0, ego), row(inner, 10.0, 20.0, ego)])
    scene = build_scene(obs, LaneTracker(net))
    assert scene.current == 0 and scene.lane is outer
    np.testing.assert_allclose(scene.ego_sd, [10.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(scene.ego_v, [20.0, 0.0], atol=1e-9)
    # The car ahead: 20 m further along the arc, in the ego's lane, 5 m/s along it.
    np.testing.assert_allclose(scene.obs_sd[0], [30.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(scene.obs_v[0], [5.0, 0.0], atol=1e-9)
    # The car beside: same arc length, one lane across; the lane offsets agree with it.
    assert abs(scene.obs_sd[1, 1]) == pytest.approx(WIDTH_M)
    assert scene.lane_d[1] == pytest.approx(scene.obs_sd[1, 1])
    ctrl = APFController("focal-relative")
    ctrl.config = step.initial_config(step.FOCAL_RELATIVE, 1 / 15, 5.0)
    decision = ctrl.decide(scene)
    assert decision.accel_mps2 < -3.0  # 15 m/s faster, 15 m of bumper gap: brakes hard
    assert np.isfinite(decision.steering_rad) and decision.target_lane in (0, 1)
