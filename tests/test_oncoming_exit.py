"""Oncoming traffic (two-way-v0) and a goal lane (exit-v0): the lane roles, the overtake check,
and staged scenes closed-loop."""

import numpy as np
import pytest

from apf_highway import step
from apf_highway.controller import APFController
from apf_highway.episode import drive
from apf_highway.fields import SHAPE_CODES, SHAPES
from apf_highway.highway import make_env, staged_scene
from apf_highway.params import Params
from apf_highway.scene import continuation, lane_roles

ONCOMING = ("b", "a", 0)
"""two-way-v0's lane of the oncoming traffic (it lies on the ego road's lane 0)."""
PARAMS = Params()


def _network(env_id):
    env = make_env(env_id)
    env.reset(seed=0)
    return env.unwrapped.road.network


def test_two_way_lane_0_carries_oncoming_traffic_and_lane_1_does_not():
    roles = lane_roles(_network("two-way-v0"), (("a", "b", 0), ("a", "b", 1)))
    assert list(roles[:, step.ROLE_ONCOMING]) == [1.0, 0.0]
    assert np.all(roles[:, step.ROLE_GOAL_CHANGES] == 0)
    assert np.all(np.isinf(roles[:, step.ROLE_GOAL_END_M]))
    highway = lane_roles(_network("highway-fast-v0"), tuple(("0", "1", k) for k in range(3)))
    assert not highway[:, step.ROLE_ONCOMING].any()


def test_exit_roles_count_the_changes_to_the_exit_lane_and_where_it_ends():
    network = _network("exit-v0")
    goal = ("1", "2", 6)
    first = lane_roles(network, tuple(("0", "1", k) for k in range(6)), goal)
    assert list(first[:, step.ROLE_GOAL_CHANGES]) == [6, 5, 4, 3, 2, 1]
    np.testing.assert_allclose(first[:, step.ROLE_GOAL_END_M], 500.0)  # x of the exit's end
    second = lane_roles(network, tuple(("1", "2", k) for k in range(7)), goal)
    assert list(second[:, step.ROLE_GOAL_CHANGES]) == [6, 5, 4, 3, 2, 1, 0]
    np.testing.assert_allclose(second[:, step.ROLE_GOAL_END_M], 100.0)
    after = lane_roles(network, tuple(("2", "3", k) for k in range(6)), goal)
    assert np.all(np.isinf(after[:, step.ROLE_GOAL_END_M]))  # the exit is behind: no goal
    np.testing.assert_allclose(first[:, step.ROLE_GOAL_START_M], 400.0)  # x of the exit's start
    limits = [26 - 3.4 * m for m in range(6)]  # exit-v0's lane speed limits
    np.testing.assert_allclose(first[:, step.ROLE_GOAL_LEAD_MPS],
                               [sum(limits[k + 1:]) for k in range(6)])
    np.testing.assert_allclose(second[:, step.ROLE_GOAL_START_M], 0.0)
    np.testing.assert_allclose(first[:, step.ROLE_SPEED_LIMIT_MPS], limits)  # each lane's own


def _exit_roles(network_lanes=6):
    network = _network("exit-v0")
    return lane_roles(network, tuple(("0", "1", k) for k in range(network_lanes)), ("1", "2", 6))


@pytest.mark.parametrize("lane", range(6))
def test_a_goal_change_turns_urgent_where_the_plan_leaves_the_lane(lane):
    """The plan enters the exit lane where it begins (x = 400 m) and spends goal_change_time_s in
    each lane before it, at that lane's limit: from lane 4, urgent from 400 - 2 x 9 = 382 m."""
    roles, cp, c = _exit_roles(), PARAMS.controller.record[0], PARAMS.controller
    leave_at = 400.0 - c.goal_change_time_s * sum(26 - 3.4 * m for m in range(lane + 1, 6))
    assert step.goal_state(roles, lane, leave_at - 1.0, cp) == (1, False)
    assert step.goal_state(roles, lane, leave_at + 1.0, cp) == (1, True)
    assert step.goal_state(roles, lane, 501.0, cp) == (0, False)  # the exit is behind


def _beside(gap_front, v_front, gap_rear, v_rear):
    """Two lanes (0: the ego's, 1: the goal side) with one car ahead and one behind in lane 1."""
    inf = np.inf
    return step.Neighbours(
        gap_front=np.array([inf, gap_front]), v_front=np.array([inf, v_front]),
        gap_rear=np.array([inf, gap_rear]), v_rear=np.array([0.0, v_rear]),
        gap_oncoming=np.array([inf, inf]), v_oncoming=np.zeros(2))


def test_goal_seek_drops_back_behind_a_car_alongside_by_the_gap_to_open():
    cp, c = PARAMS.controller.record[0], PARAMS.controller
    cap = step.goal_seek_speed(_beside(-3.0, 15.0, 40.0, 12.0), 1, 15.0, 22.0, cp)
    shortfall = c.safe_gap_min_m + 3.0
    assert cap == pytest.approx(15.0 - max(c.seek_dv_mps, shortfall / c.goal_seek_time_s))
    # no room behind that car for the ego: no drop back
    assert step.goal_seek_speed(_beside(-3.0, 15.0, 2.0, 12.0), 1, 15.0, 22.0, cp) == np.inf


@pytest.mark.parametrize("gap", [6.0, 12.0, 20.0])
def test_goal_seek_slows_to_where_the_change_absorbs_the_closing_speed(gap):
    """A gap long enough, but the ego 12 m/s faster than the car ahead in it: the cap is a speed
    at which the change's FRONT_CLOSING check passes."""
    cp, c = PARAMS.controller.record[0], PARAMS.controller
    nb = _beside(gap, 10.0, 30.0, 8.0)
    assert not step.lane_checks(nb, 1, 22.0, cp, True, c.goal_b_safe_mps2)[step.FRONT_CLOSING]
    cap = step.goal_seek_speed(nb, 1, 22.0, 22.0, cp)
    assert 10.0 < cap < 22.0
    assert step.lane_checks(nb, 1, cap, cp, True, c.goal_b_safe_mps2)[step.FRONT_CLOSING]


def test_goal_seek_passes_a_car_it_closes_on_faster_than_it_can_brake_for():
    """Seed 0's case: 16 m/s, 3.6 m behind a 9 m/s car of the goal side (the front gap asked is
    4 m). Braking at goal_b_safe cannot absorb 7 m/s within 3.6 m, so the ego passes it when it
    may drive seek_dv faster than that car (12.4 m/s, lane 4's limit), else drops back."""
    cp, c = PARAMS.controller.record[0], PARAMS.controller
    nb = _beside(3.6, 9.0, 40.0, 9.0)
    assert step.braking_need(16.0 - 9.0, 3.6) > c.goal_b_safe_mps2
    assert step.goal_seek_speed(nb, 1, 16.0, 12.4, cp) == np.inf
    assert step.goal_seek_speed(nb, 1, 16.0, 9.0 + c.seek_dv_mps - 0.1, cp) < 9.0
    # closing slowly enough to brake for: drops back as before
    assert step.goal_seek_speed(nb, 1, 10.0, 12.4, cp) < 9.0


def test_goal_seek_passes_a_slower_follower_or_drops_behind_one_it_cannot_pass():
    cp, c = PARAMS.controller.record[0], PARAMS.controller
    nb = _beside(np.inf, np.inf, 1.0, 14.0)  # the follower's nose beside the ego's tail
    assert step.goal_seek_speed(nb, 1, 15.0, 14.0 + c.seek_dv_mps, cp) == np.inf
    assert step.goal_seek_speed(nb, 1, 15.0, 15.0, cp) < 14.0 - c.seek_dv_mps + 1e-9


def _neighbours(slow_gap_m, oncoming_gap_m, v_slow=12.0, v_oncoming=-15.0):
    """Lanes (0: oncoming, 1: home): a slow car ahead in home, an oncoming car ahead in lane 0."""
    inf = np.inf
    return step.Neighbours(
        gap_front=np.array([inf, slow_gap_m]), v_front=np.array([inf, v_slow]),
        gap_rear=np.array([inf, inf]), v_rear=np.zeros(2),
        gap_oncoming=np.array([oncoming_gap_m, inf]), v_oncoming=np.array([v_oncoming, 0.0]))


@pytest.mark.parametrize("shape", SHAPES)
def test_an_overtake_is_clear_only_with_room_beyond_the_oncoming_cars_field(shape):
    fp, cp = PARAMS.field.record[0], PARAMS.controller.record[0]
    code = SHAPE_CODES[shape]
    clear = [step.overtake_clear(_neighbours(15.0, gap), 1, 0, 20.0, 20.0, np.inf, code, fp,
                                   cp)
             for gap in (100.0, 300.0, 700.0, np.inf)]
    assert clear == sorted(clear)  # more room never makes it less clear
    assert clear[-1] and not clear[0]  # no oncoming car: clear; 100 m away: not
    # a car too fast to pass within the speed the ego may drive is never clear
    assert not step.overtake_clear(_neighbours(15.0, np.inf, v_slow=19.0), 1, 0, 20.0, 20.0,
                                   np.inf, code, fp, cp)
    # nor one that would end within `overtake_end_margin_m` of the road's end
    assert not step.overtake_clear(_neighbours(15.0, np.inf), 1, 0, 20.0, 20.0, 200.0, code,
                                   fp, cp)


def test_the_relative_velocity_field_asks_more_room_than_the_others():
    """An oncoming car closes at both speeds: the focal-relative field stretches along that
    closing speed, so it asks for the most room before an overtake."""
    fp, cp = PARAMS.field.record[0], PARAMS.controller.record[0]

    def room_needed(shape):
        gaps = np.arange(100.0, 1500.0, 10.0)
        return next(g for g in gaps if step.overtake_clear(
            _neighbours(15.0, g), 1, 0, 20.0, 20.0, np.inf, SHAPE_CODES[shape], fp, cp))

    rooms = {shape: room_needed(shape) for shape in SHAPES}
    assert rooms["focal-relative"] == max(rooms.values())
    assert rooms["focal-relative"] > rooms["focal-obstacle"] > rooms["circular"]


def test_pass_time_solves_the_gain_with_and_without_the_acceleration_phase():
    assert step.pass_time(0.0, 0.0, 5.0, 3.0) == 0.0
    t = step.pass_time(3.0, 0.0, 5.0, 3.0)  # within the ramp (5/3 s, 4.17 m): 3 t^2 / 2 = 3
    assert t == pytest.approx(np.sqrt(2.0))
    t = step.pass_time(50.0, 2.0, 5.0, 3.0)  # 1 s ramp covers 3.5 m, then 5 m/s
    assert t == pytest.approx(1.0 + 46.5 / 5.0)


def _two_way(shape, oncoming_x_m, duration_s=25.0):
    """The ego (20 m/s, lane 1 at x = 30 m) behind a 12 m/s car 30 m ahead; an oncoming car at
    15 m/s starting at x = oncoming_x_m in lane 0. Returns (metrics, time [s] the ego first
    entered lane 0 or None, time the oncoming car passed the ego)."""
    env, obs = staged_scene("two-way-v0", (1, 30.0, 20.0),
                            [(1, 60.0, 12.0), (ONCOMING, 800.0 - oncoming_x_m, 15.0)],
                            duration_s=duration_s)
    core = env.unwrapped
    oncoming = core.road.vehicles[2]
    seen = {"entered": None, "met": None}

    def on_frame(env_, _driver):
        ego = env_.unwrapped.vehicle
        if seen["entered"] is None and ego.position[1] < 2.0:
            seen["entered"] = env_.unwrapped.time
        if seen["met"] is None and oncoming.position[0] < ego.position[0]:
            seen["met"] = env_.unwrapped.time

    metrics = drive(env, APFController(shape), obs, on_frame)
    env.close()
    return metrics, seen["entered"], seen["met"]


@pytest.mark.episode
@pytest.mark.parametrize("shape", SHAPES)
def test_an_overtake_waits_for_a_near_oncoming_car_then_goes(shape):
    metrics, entered, met = _two_way(shape, 230.0)
    assert not metrics.crashed and not metrics.offroad
    assert met is not None and entered is not None and entered > met  # waited for it to pass
    assert metrics.cars_passed == 1 and metrics.overtook


@pytest.mark.episode
@pytest.mark.parametrize("shape", SHAPES)
def test_an_overtake_goes_at_once_when_the_oncoming_car_is_far(shape):
    metrics, entered, met = _two_way(shape, 790.0)
    assert not metrics.crashed and not metrics.offroad
    assert entered is not None and entered < 3.0 and (met is None or entered < met)
    assert metrics.cars_passed == 1


@pytest.mark.episode
@pytest.mark.parametrize("blocked", [False, True])
def test_the_ego_in_the_far_lane_takes_the_exit(blocked):
    """exit-v0's ego starts in lane 0, six lanes from the exit lane; with a car beside it in
    lane 1 (blocked) it must let that car go first."""
    cars = [(1, 150.0, 25.0)] if blocked else []
    env, obs = staged_scene("exit-v0", (0, 150.0, 25.0), cars, duration_s=18.0)
    metrics = drive(env, APFController("focal-relative"), obs)
    env.close()
    assert metrics.arrived and not metrics.crashed and not metrics.offroad
    # six changes; one made across the road's segment boundary (x = 400 m) is not counted
    assert metrics.lane_changes >= 5


@pytest.mark.episode
def test_a_change_into_a_slower_lane_keeps_to_its_speed_limit():
    """The empty exit-v0 road of the far-lane scene: each lane towards the exit is 3.4 m/s
    slower. Driving within the limit of the lane a change goes to (the default) keeps the ego
    within 3 m/s of its lane's limit; within the old lane's only, it is 5-6 m/s over."""
    over = {}
    for on in (True, False):
        env, obs = staged_scene("exit-v0", (0, 150.0, 25.0), [], duration_s=18.0)
        params = PARAMS.with_overrides({"lanes.target_speed_limit": on})
        metrics = drive(env, APFController("focal-relative", params), obs)
        env.close()
        assert metrics.arrived and not metrics.crashed
        over[on] = metrics.max_overspeed_mps
    assert over[True] < 3.0 < 5.0 < over[False]


@pytest.mark.episode
def test_two_way_and_exit_episodes_run_on_test_seeds():
    from apf_highway.episode import EpisodeSpec, run_episode

    for env_id in ("two-way-v0", "exit-v0"):
        apf = run_episode(EpisodeSpec(env=env_id, controller="focal-relative", seed=2040))
        assert apf.steps > 10 and not apf.offroad and not apf.crashed_head_on
        idm = run_episode(EpisodeSpec(env=env_id, controller="idm-mobil", seed=2040))
        assert idm.steps > 10  # the reference (highway-env's own set-up may leave the road)


def test_the_exit_ramp_continues_the_exit_lane_and_through_lanes_continue_their_own():
    network = _network("exit-v0")
    assert continuation(network, ("1", "2", 6)) == ("2", "exit", 0)
    assert continuation(network, ("1", "2", 5)) == ("2", "3", 5)
    assert continuation(network, ("2", "exit", 0)) is None  # the ramp leads nowhere


def _late_change(x_m):
    """The ego starts in lane 5 at x_m [m] at 9 m/s, near the exit lane's end (x = 500 m), and
    changes into the exit lane at once. Returns (metrics, highway-env lane indexes seen, the
    driver)."""
    env, obs = staged_scene("exit-v0", (("1", "2", 5), x_m - 400.0, 9.0), [], duration_s=4.0)
    driver = APFController("focal-relative")
    lanes = []

    def on_frame(env_, _driver):
        lanes.append(env_.unwrapped.vehicle.lane_index)

    metrics = drive(env, driver, obs, on_frame)
    env.close()
    return metrics, lanes, driver


@pytest.mark.episode
def test_a_change_into_the_exit_lane_at_its_end_goes_on_onto_the_ramp():
    """From x = 492 m the change cannot finish on the exit lane: the ego is still nearer lane 5
    where the exit lane ends, and the change goes on onto the ramp (without the continuation
    the tracker takes lane 5 of the next road and the ego turns back)."""
    metrics, lanes, driver = _late_change(492.0)
    assert metrics.arrived and not metrics.crashed
    assert ("1", "2", 6) not in lanes  # never on the exit lane itself: joined the ramp directly
    assert lanes[-1] == ("2", "exit", 0) and driver.tracker.index == ("2", "exit", 0)


@pytest.mark.episode
def test_a_change_that_ends_on_the_exit_lane_follows_the_ramp():
    metrics, lanes, _ = _late_change(485.0)
    assert metrics.arrived and not metrics.crashed and not metrics.offroad
    assert ("1", "2", 6) in lanes and lanes[-1] == ("2", "exit", 0)


@pytest.mark.episode
@pytest.mark.xfail(strict=True, reason="known limitation: on the one-lane ramp the edge barrier "
                   "leaves +-0.5 m free, and an ego joining it 1.9 m off its centre line at "
                   "0.25 rad swings across it and leaves the road")
def test_a_change_that_joins_the_ramp_off_centre_stays_on_the_road():
    metrics, _, _ = _late_change(492.0)
    assert not metrics.offroad


@pytest.mark.parametrize(("speed", "expected"), [
    (25.0, 0.9 * 4.0),  # the goal gain, under the cap 25 sin 0.3 = 7.4 m/s
    (9.0, 9.0 * np.sin(0.3)),  # capped at 2.66 m/s, above the road gain's 2.4
    (6.0, 0.6 * 4.0),  # the cap (1.77 m/s) is below the road gain's own: the road gain
])
def test_the_goal_gain_is_capped_by_the_heading_offset_it_asks(speed, expected):
    rp, cp = PARAMS.road.record[0], PARAMS.controller.record[0]
    assert PARAMS.road.k_lane == 0.6 and PARAMS.goal.goal_heading_offset_rad == 0.3
    assert step.quick_attraction(-4.0, 0.0, speed, 0.9, rp, cp) == pytest.approx(expected)
    assert step.quick_attraction(4.0, 0.0, speed, 0.9, rp, cp) == pytest.approx(-expected)
    assert step.quick_attraction(-4.0, 0.0, speed, -1.0, rp, cp) == pytest.approx(2.4)
