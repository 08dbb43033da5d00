"""The goal search (`step.goal_search`, off by default): the way into a goal lane through the
predicted traffic, on hand-made lanes, and one exit-v0 episode driven with it."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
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


def _search(cars, v_ego=20.0, caps=CAPS, cp=CP, may_change=True):
    """The search of an ego at s = 0 in lane 0; cars: (lane, s [m], speed [m/s])."""
    obs_sd = np.array([[s, LANES_D[lane]] for lane, s, _ in cars]).reshape(-1, 2)
    obs_v = np.array([[v, 0.0] for _, _, v in cars]).reshape(-1, 2)
    return step.goal_search(0.0, v_ego, LANES_D, caps, caps, GOAL_FROM_M, GOAL_TO_M, obs_sd,
                            obs_v, 4.0, may_change, FP, cp)


def test_an_empty_road_is_crossed_no_sooner_than_the_goal_lane_allows():
    """From s = 0 at 20 m/s, capped at 25 m/s, the goal lane's start at 200 m is reached no
    sooner than in 200 / 25 = 8 s, and on an empty road a little after (the speed steps)."""
    found, _, v_next, frame = _search([])
    assert found
    assert 8.0 <= frame * step.SEARCH_DT_S <= 10.0
    assert v_next == np.inf or abs(v_next - 20.0) <= step.SEARCH_DV_MPS + 1e-9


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


def test_no_change_now_when_the_controller_may_not_start_one():
    assert not _search([], may_change=False)[1]


def _predict(cars, frames=20, limits=(25.0, 25.0, 25.0)):
    """`predicted_cars` of cars: (lane, s [m], speed [m/s])."""
    obs_sd = np.array([[s, LANES_D[lane]] for lane, s, _ in cars]).reshape(-1, 2)
    obs_v = np.array([[v, 0.0] for _, _, v in cars]).reshape(-1, 2)
    return step.predicted_cars(obs_sd, obs_v, LANES_D, np.array(limits), 4.0, frames, FP)


def test_a_lone_car_speeds_up_to_its_lane_limit_and_no_further():
    _, s, v = _predict([(1, 0.0, 10.0)])
    assert np.all(np.diff(v[:, 0]) >= -1e-9) and v[-1, 0] <= 25.0 + 1e-9 and v[-1, 0] > 20.0
    assert np.all(np.diff(s[:, 0]) > 0)


def test_a_car_in_no_lane_of_the_search_holds_its_speed():
    obs_sd, obs_v = np.array([[0.0, -4.0]]), np.array([[12.0, 0.0]])
    in_lanes, s, v = step.predicted_cars(obs_sd, obs_v, LANES_D, np.full(3, 25.0), 4.0, 10, FP)
    assert not in_lanes.any()
    np.testing.assert_allclose(s[:, 0], 12.0 * np.arange(11) * step.SEARCH_DT_S)
    np.testing.assert_allclose(v[:, 0], 12.0)


@settings(max_examples=30, deadline=None)
@given(gap=st.floats(20.0, 80.0), v_lead=st.floats(0.0, 20.0), v_follow=st.floats(0.0, 25.0))
def test_a_predicted_follower_stays_behind_its_leader(gap, v_lead, v_follow):
    """highway-env's IDM: a follower starting a bumper gap of `gap` [m] behind its leader, at a
    closing speed it can absorb braking at 4 m/s^2, never reaches it; the leader, alone ahead,
    drives as it would alone."""
    assume(max(v_follow - v_lead, 0.0) ** 2 / (2 * 4.0) < gap)
    cars = [(1, LENGTH_M + gap, v_lead), (1, 0.0, v_follow)]
    in_lanes, s, _ = _predict(cars, frames=40)
    assert in_lanes[:, 1].all() and not in_lanes[:, 0].any()
    alone = _predict(cars[:1], frames=40)[1][:, 0]
    np.testing.assert_allclose(s[:, 0], alone)
    assert (s[:, 1] < s[:, 0] - LENGTH_M).all()


@pytest.mark.episode
@pytest.mark.parametrize("blocked", [False, True])
def test_with_the_search_the_ego_in_the_far_lane_takes_the_exit(blocked):
    """exit-v0's staged scene of `test_oncoming_exit` (the ego in lane 0, six lanes from the
    exit lane; blocked: a car beside it in lane 1), with the search on: through the compiled
    straight-road step, the lane beyond the first road (the exit lane) included."""
    from apf_highway.controller import APFController
    from apf_highway.episode import drive
    from apf_highway.highway import staged_scene

    cars = [(1, 150.0, 25.0)] if blocked else []
    env, obs = staged_scene("exit-v0", (0, 150.0, 25.0), cars, duration_s=18.0)
    metrics = drive(env, APFController("focal-relative", PARAMS), obs)
    env.close()
    assert metrics.arrived and not metrics.crashed and not metrics.offroad


def _prediction_error(monkeypatch):
    """experiments/prediction_error.py as a module (it imports its sibling exit_oracle)."""
    from experiment_scripts import EXPERIMENTS, load

    monkeypatch.syspath_prepend(str(EXPERIMENTS))
    return load("prediction_error")


@pytest.mark.episode
def test_the_idm_prediction_beats_holding_the_speed_on_recorded_traffic(monkeypatch):
    """experiments/prediction_error.py on one test seed: 5 s on, the IDM prediction of
    `predicted_cars` is nearer where exit-v0's cars were than a car holding its speed."""
    found = _prediction_error(monkeypatch).errors([2001])
    idm, held = found["IDM"][5.0], found["holds its speed"][5.0]
    assert idm.size == held.size > 0
    assert np.median(idm) < np.median(held) and np.percentile(idm, 90) < np.percentile(held, 90)


def test_prediction_error_refuses_bad_seeds(monkeypatch, capsys):
    module = _prediction_error(monkeypatch)
    monkeypatch.setattr("sys.argv", ["prediction_error.py", "--seeds", "x"])
    assert module.main() == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_the_search_from_a_scene_is_the_search_over_its_lanes():
    """`goal_search_from` runs `goal_search` over `goal_search_lanes`: on a hand-made scene of
    the three lanes (the goal lane 2 from 200 to 300 m), the same way as the search itself."""
    roles = np.zeros((3, step.ROLE_COLUMNS))
    roles[0, step.ROLE_GOAL_CHANGES] = 2
    roles[:, step.ROLE_GOAL_START_M], roles[:, step.ROLE_GOAL_END_M] = GOAL_FROM_M, GOAL_TO_M
    roles[:, step.ROLE_SPEED_LIMIT_MPS] = CAPS
    obs_sd, obs_v = np.array([[30.0, 4.0]]), np.array([[18.0, 0.0]])
    scene = step.LaneScene(np.array([0.0, 0.0]), np.array([20.0, 0.0]), obs_sd, obs_v, LANES_D,
                           0, 4.0, 25.0, 0.0, 0.0, 20.0, roles, 1e3)
    lanes_d, caps, limits = step.goal_search_lanes(scene, CP)
    assert np.allclose(lanes_d, LANES_D) and np.allclose(caps, CAPS) and np.allclose(limits, CAPS)
    assert step.goal_search_from(scene, True, FP, CP) == _search([(1, 30.0, 18.0)])
    roles[0, step.ROLE_GOAL_CHANGES] = 0  # in the goal lane's line already: nothing to search
    assert not step.goal_search_from(scene, True, FP, CP)[0]


def _search_trace():
    from experiment_scripts import load

    return load("search_trace")


@pytest.mark.episode
def test_on_an_empty_road_the_traced_way_holds():
    """experiments/search_trace.py on exit-v0's staged scene with no car (the ego in lane 0 at
    150 m): the search drives, the episode arrives, and until the last lane before the exit lane
    every line finds a way, whose goal-lane time moves by at most one search frame: with no car
    to mispredict, the way the ego drives is the way the search found at the start."""
    from apf_highway.cli import episode_spec
    from apf_highway.controller import APFController
    from apf_highway.episode import drive
    from apf_highway.highway import staged_scene

    module = _search_trace()

    def fake_run_episode(spec, on_frame):
        env, obs = staged_scene("exit-v0", (0, 150.0, 25.0), [], duration_s=18.0)
        try:
            return drive(env, APFController("focal-relative", spec.params), obs, on_frame)
        finally:
            env.close()

    module.run_episode = fake_run_episode
    rows, metrics = module.trace(episode_spec("exit-v0", "focal-relative", 0,
                                              ["controller.goal_search_horizon_s=20"]), 1.0)
    assert metrics.arrived
    before = [row for row in rows if row[1] < 5]
    assert len(before) >= 5 and all(row[-1] is not None for row in before)
    arrivals = [row[0] + row[-1][3] * step.SEARCH_DT_S for row in before]
    assert max(arrivals) - min(arrivals) <= step.SEARCH_DT_S + 1e-9


def test_search_trace_refuses_bad_input(monkeypatch, capsys):
    module = _search_trace()
    for argv in (["--every", "-1"], ["--controller", "idm-mobil"]):
        monkeypatch.setattr("sys.argv", ["search_trace.py", *argv])
        assert module.main() == 2
        assert capsys.readouterr().err.count("\n") == 1


def test_the_prediction_drives_highway_envs_own_idm_constants():
    """`predicted_cars` restates highway-env's IDM (step imports no other module): its constants
    are IDMVehicle's own, as `highway.IDM_CONSTANTS` keeps them against intersection-v0's."""
    from highway_env.vehicle.behavior import IDMVehicle

    from apf_highway.highway import IDM_CONSTANTS

    assert IDM_CONSTANTS["COMFORT_ACC_MAX"] == step.IDM_A_MPS2
    assert -IDM_CONSTANTS["COMFORT_ACC_MIN"] == step.IDM_B_MPS2
    assert IDM_CONSTANTS["DISTANCE_WANTED"] == step.IDM_JAM_M
    assert (step.IDM_TIME_GAP_S, step.IDM_DELTA, step.IDM_ACC_MAX_MPS2) == (
        IDMVehicle.TIME_WANTED, IDMVehicle.DELTA, IDMVehicle.ACC_MAX)
