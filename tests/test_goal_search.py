"""The goal search (`step.goal_search`, off by default): the way into a goal lane through the
predicted traffic, on hand-made lanes, and one exit-v0 episode driven with it."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apf_highway import step
from apf_highway.params import Params

PARAMS = Params().with_overrides({"controller.goal_search_horizon_s": 20.0})
"""The search is off by default (`goal_search_horizon_s` = 0); these check it switched on."""
CP, FP = PARAMS.controller.values, PARAMS.field.values
LENGTH_M = PARAMS.field.length_m
LANES_D = np.array([0.0, 4.0, 8.0])
"""Three lanes: the ego's (0), one to cross (1), the goal lane (2)."""
CAPS = np.array([25.0, 25.0, 25.0])
GOAL_FROM_M, GOAL_TO_M = 200.0, 300.0


def _search(cars, v_ego=20.0, caps=CAPS, cp=CP):
    """The search of an ego at s = 0 in lane 0; cars: (lane, s [m], speed [m/s])."""
    obs_sd = np.array([[s, LANES_D[lane]] for lane, s, _ in cars]).reshape(-1, 2)
    obs_v = np.array([[v, 0.0] for _, _, v in cars]).reshape(-1, 2)
    return step.goal_search(0.0, v_ego, LANES_D, caps, GOAL_FROM_M, GOAL_TO_M, obs_sd, obs_v,
                            4.0, FP, cp)


def test_an_empty_road_is_crossed_no_sooner_than_the_goal_lane_allows():
    """From s = 0 at 20 m/s, capped at 25 m/s, the goal lane's start at 200 m is reached no
    sooner than in 200 / 25 = 8 s, and on an empty road a little after (the speed steps)."""
    found, _, v_next, frame = _search([])
    assert found
    assert 8.0 <= frame * step.SEARCH_DT_S <= 10.0
    assert abs(v_next - 20.0) <= step.SEARCH_DV_MPS + 1e-9


def test_a_lane_that_is_a_wall_of_cars_cannot_be_crossed():
    wall = [(1, s, 20.0) for s in np.arange(-200.0, 600.0, 8.0)]
    assert not _search(wall)[0]


def test_a_car_beside_the_ego_rules_out_a_change_now():
    found, change_now, _, _ = _search([(1, 0.0, 20.0)])
    assert found and not change_now


def test_slower_caps_only_delay_the_goal_lane():
    fast = _search([(1, 30.0, 18.0), (2, 250.0, 10.0)])
    slow = _search([(1, 30.0, 18.0), (2, 250.0, 10.0)], caps=np.array([15.0, 15.0, 15.0]))
    assert fast[0] and slow[0] and slow[3] >= fast[3]


def test_a_short_horizon_finds_no_way_to_a_far_goal_lane():
    short = Params().with_overrides({"controller.goal_search_horizon_s": 4.0}).controller.values
    assert not _search([], cp=short)[0]


@settings(max_examples=30, deadline=None)
@given(gap=st.floats(0.5, 60.0), v_lead=st.floats(0.0, 30.0), v_follow=st.floats(0.0, 40.0))
def test_a_predicted_follower_never_runs_into_its_leader(gap, v_lead, v_follow):
    """The follower holds its speed, but stays at least min(its gap, a car's length + 2 m)
    behind its leader's predicted position (bumper gap `gap` [m] at the start)."""
    s_follow = 0.0
    s_lead = s_follow + LENGTH_M + gap
    obs_sd = np.array([[s_lead, 4.0], [s_follow, 4.0]])
    obs_v = np.array([[v_lead, 0.0], [v_follow, 0.0]])
    frames = 20
    in_lanes, s = step.predicted_cars(obs_sd, obs_v, LANES_D, 4.0, frames, FP)
    assert in_lanes[:, 1].all() and not in_lanes[:, 0].any()
    t = np.arange(frames + 1) * step.SEARCH_DT_S
    np.testing.assert_allclose(s[:, 0], s_lead + v_lead * t)
    keep = min(s_lead - s_follow, LENGTH_M + 2.0)
    assert (s[:, 1] <= s[:, 0] - keep + 1e-9).all()
    assert (s[:, 1] <= s_follow + v_follow * t + 1e-9).all()


@pytest.mark.episode
def test_with_the_search_the_ego_in_the_far_lane_takes_the_exit():
    """exit-v0's staged scene of `test_oncoming_exit` (the ego in lane 0, six lanes from the
    exit lane, an empty road), with the search on: through the compiled straight-road step, the
    lane beyond the first road (the exit lane) included. (With a car beside the ego in lane 1
    the search does not take the exit in time, where the default rules do: docs/tuning.md.)"""
    from apf_highway.controller import APFController
    from apf_highway.episode import drive
    from apf_highway.highway import staged_scene

    env, obs = staged_scene("exit-v0", (0, 150.0, 25.0), [], duration_s=18.0)
    metrics = drive(env, APFController("focal-relative", PARAMS), obs)
    env.close()
    assert metrics.arrived and not metrics.crashed and not metrics.offroad
