"""The gap plan of a change towards a goal lane (exit-v0): the speed profile it assumes and the
gap and line-up speed it picks (`step.cheapest_gap_speed`), on hand-made lanes."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apf_highway import step
from apf_highway.params import Params

PARAMS = Params().with_overrides({"controller.goal_plan_horizon_s": 4.0})
"""The plan is off by default (`goal_plan_horizon_s` = 0); these check it switched on."""
CP, FP = PARAMS.controller.record[0], PARAMS.field.record[0]
LENGTH_M = PARAMS.field.length_m
C = PARAMS.controller
LANE_D = np.array([0.0, 4.0])
"""Two lanes: the ego's (0) and the goal side (1)."""


@settings(max_examples=60, deadline=None)
@given(v0=st.floats(0.0, 30.0), u=st.floats(0.0, 30.0), t=st.floats(0.0, 8.0))
def test_the_speed_profile_is_the_integral_of_its_speed(v0, u, t):
    """Distance = the integral of the speed, which moves from v0 to u at a_up or b_down and
    then holds u."""
    a_up, b_down = 3.0, 4.0
    dist, v = step.speed_profile(v0, u, t, a_up, b_down)
    times = np.linspace(0.0, t, 2001)
    speeds = [step.speed_profile(v0, u, x, a_up, b_down)[1] for x in times]
    assert dist == pytest.approx(np.trapezoid(speeds, times), abs=1e-3)
    assert min(v0, u) - 1e-9 <= v <= max(v0, u) + 1e-9
    if t >= abs(u - v0) / (a_up if u >= v0 else b_down):
        assert v == pytest.approx(u)


def _plan(cars, v_ego, v_max, s_allowed=-np.inf, own_gap=np.inf, v_own=np.inf, s_next=np.nan):
    """The plan from lane 0 into lane 1 of an ego at s = 0; cars: (s [m], speed [m/s]) in
    lane 1."""
    obs_sd = np.array([[s, LANE_D[1]] for s, _ in cars]).reshape(-1, 2)
    obs_v = np.array([[v, 0.0] for _, v in cars]).reshape(-1, 2)
    return step.cheapest_gap_speed(0.0, v_ego, v_max, LANE_D, 1, obs_sd, obs_v, 4.0, own_gap,
                                   v_own, s_allowed, s_next, FP, CP)


def _change_possible(cars, v_ego, u, t):
    """Whether, driving the plan's profile to u, a change into lane 1 passes its checks at t."""
    dist, v = step.speed_profile(v_ego, u, t, C.a_max_mps2, C.goal_b_safe_mps2)
    ahead = [(s + vc * t - dist - LENGTH_M, vc) for s, vc in cars if s + vc * t > dist]
    behind = [(dist - s - vc * t - LENGTH_M, vc) for s, vc in cars if s + vc * t <= dist]
    front = min(ahead, default=(np.inf, np.inf))
    rear = min(behind, default=(np.inf, 0.0))
    nb = step.Neighbours(np.array([front[0]]), np.array([front[1]]), np.array([rear[0]]),
                         np.array([rear[1]]), np.array([np.inf]), np.zeros(1))
    return all(step.lane_checks(nb, 0, v, CP, True, C.goal_b_safe_mps2))


def test_an_empty_goal_side_is_taken_at_the_ego_speed():
    assert _plan([], 14.0, 20.0) == 14.0


def test_a_car_alongside_that_the_ego_cannot_pass_is_dropped_behind():
    """The ego may not drive faster than the car beside it (v_max): it drops back behind it, no
    more than goal_plan_drop below it, and on that profile the change's checks pass within the
    plan's horizon."""
    cars = [(2.0, 12.0)]
    u = _plan(cars, 12.0, 12.0)
    assert 12.0 - C.goal_plan_drop_mps <= u < 12.0
    times = np.arange(0.0, C.goal_plan_horizon_s + 1e-9, step.GAP_PLAN_STEP_S)
    assert any(_change_possible(cars, 12.0, u, t) for t in times)
    assert not _change_possible(cars, 12.0, 12.0, 0.0)  # not possible at once


def test_a_slower_car_alongside_is_passed_when_that_is_sooner():
    """16 m/s beside a 10 m/s car: passing it at 16 clears it before braking behind it would."""
    assert _plan([(3.0, 10.0)], 16.0, 16.0) == 16.0


def test_the_ego_does_not_pass_its_own_leader_to_reach_a_gap():
    """A car of lane 1 just behind the ego's centre: passing it (a_max to 20 m/s) clears it
    sooner than dropping behind it, but not with the ego's own leader 8 m ahead at 12 m/s."""
    cars = [(-3.0, 12.0)]
    free = _plan(cars, 12.0, 20.0)
    held = _plan(cars, 12.0, 20.0, own_gap=8.0, v_own=12.0)
    assert free > 12.0 and held < 12.0


def test_no_change_is_planned_before_the_plan_allows_it():
    """An empty goal side, but the change may start only 20 m on: the ego speeds up to get
    there; 50 m on is out of reach within the horizon at 10 m/s and v_max 10: no plan."""
    assert _plan([], 10.0, 20.0, s_allowed=20.0) > 10.0
    assert math.isnan(_plan([], 10.0, 10.0, s_allowed=50.0))


def test_the_cost_weighs_where_the_change_leaves_the_ego_against_the_plan():
    """A car alongside at the ego's speed: where the plan leaves lane 1 far ahead, the ego
    passes it (that brings it nearer); where that point is already behind it, it drops back
    (that loses less road)."""
    cars = [(0.0, 15.0)]
    assert _plan(cars, 15.0, 20.0, s_next=500.0) > 15.0
    assert _plan(cars, 15.0, 20.0, s_next=-100.0) < 15.0


def test_a_gap_the_ego_would_brake_in_at_once_is_not_taken():
    """A car of lane 1 6 m ahead (bumper gap), both at 20 m/s: the change's own checks pass now,
    but the stop behind that car, should it brake at leader_brake, asks more than
    follow_engage: the plan drops back."""
    nb = step.Neighbours(np.array([6.0]), np.array([20.0]), np.array([np.inf]), np.zeros(1),
                         np.array([np.inf]), np.zeros(1))
    assert all(step.lane_checks(nb, 0, 20.0, CP, True, C.goal_b_safe_mps2))
    assert step.worst_case_need(20.0, 20.0, 6.0 - C.brake_gap_min_m,
                                C.leader_brake_mps2) > C.follow_engage_mps2
    assert _plan([(6.0 + LENGTH_M, 20.0)], 20.0, 20.0) < 20.0


@pytest.mark.episode
@pytest.mark.parametrize("blocked", [False, True])
def test_with_the_plan_the_ego_in_the_far_lane_takes_the_exit(blocked):
    """exit-v0's staged scene of `test_oncoming_exit` (the ego in lane 0, six lanes from the
    exit lane; blocked: a car beside it in lane 1), with the gap plan on."""
    from apf_highway.controller import APFController
    from apf_highway.episode import drive
    from apf_highway.highway import staged_scene

    cars = [(1, 150.0, 25.0)] if blocked else []
    env, obs = staged_scene("exit-v0", (0, 150.0, 25.0), cars, duration_s=18.0)
    metrics = drive(env, APFController("focal-relative", PARAMS), obs)
    env.close()
    assert metrics.arrived and not metrics.crashed and not metrics.offroad
