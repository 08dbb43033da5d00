"""Gap acceptance on a route (`apf_highway.commit`): cars matched to their lanes and predicted
along every lane they may take, the ego's way through, the commit and what a committed ego
still sees."""

import math

import numpy as np
import pytest

from apf_highway import step
from apf_highway.commit import COMMIT_HORIZON_S, PLAN_DT_S, LaneMap
from apf_highway.controller import APFController
from apf_highway.highway import staged_route_scene
from apf_highway.params import Params
from apf_highway.tools.crossing_oracle import discs

START_EGO = (("o0", "ir0", 0), 62.0, 10.0)  # about intersection-v0's own start, turning left


def _scene(cars, ego=START_EGO):
    env, obs = staged_route_scene("intersection-v0", ego, cars, {"destination": "o1"})
    driver = APFController("focal-relative")
    driver.reset(env)
    return env, obs, driver


def _standing(lane, s_m, seconds=4.0):
    """Discs of an ego standing on `lane` at arc length `s_m` [m], every PLAN_DT_S."""
    n = int(round(seconds / PLAN_DT_S)) + 1
    x, y = lane.position(s_m, 0.0)
    return discs(np.full(n, x), np.full(n, y), np.full(n, lane.heading_at(s_m)))


EXITS = (("ir1", "il2", 0), ("ir1", "il3", 0), ("ir1", "il0", 0))  # from the west: left, on, right
EXIT_ROADS = (("il2", "o2", 0), ("il3", "o3", 0), ("il0", "o0", 0))  # ... and the roads beyond


def test_a_car_reaching_the_junction_may_take_any_way_out_until_its_lane_parts():
    """A car from the west at 8 m/s: 1 m before the junction, every way out of it is
    predicted (each of its three turn lanes begins where its lane ends), so an ego standing
    5 m into any road beyond is met; 6 m into the turn to the right, only that way is."""
    env, _, _ = _scene([])
    network = env.unwrapped.road.network
    lanes = LaneMap(network)
    standing = [_standing(network.get_lane(e), 5.0) for e in EXIT_ROADS]
    approach = network.get_lane(("o1", "ir1", 0))
    x, y = approach.position(approach.length - 1.0, 0.0)
    h = approach.heading_at(approach.length - 1.0)
    assert all(lanes.gap(x, y, h, 8.0, mine, 0.5) < 0.0 for mine in standing)
    right = network.get_lane(EXITS[2])
    x, y = right.position(6.0, 0.0)
    gaps = [lanes.gap(x, y, right.heading_at(6.0), 8.0, mine, 0.5) for mine in standing]
    assert gaps[2] < 0.0 and gaps[0] > 1.0 and gaps[1] > 1.0
    env.close()


def test_a_car_on_no_lane_has_no_prediction_and_refuses_every_gap():
    env, _, _ = _scene([])
    network = env.unwrapped.road.network
    lanes = LaneMap(network)
    mine = _standing(network.get_lane(EXITS[0]), 5.0)
    lane = network.get_lane(("o1", "ir1", 0))
    x, y = lane.position(60.0, 0.0)
    assert lanes.gap(x, y + 10.0, lane.heading_at(60.0), 8.0, mine, 0.5) == -math.inf  # off
    assert lanes.gap(x, y, lane.heading_at(60.0) + math.pi, 8.0, mine, 0.5) == -math.inf
    assert lanes.gap(x, y, lane.heading_at(60.0), 8.0, mine, 0.5) > 0.0  # 40 m out, 4 s
    env.close()


def test_the_way_through_from_a_stop_takes_the_speed_loops_time():
    env, obs, driver = _scene([], ego=(("o0", "ir0", 0), 85.0, 0.0))
    gap = driver.gap_acceptance
    s0, _ = driver.route.coords(env.unwrapped.vehicle.position)
    def plan(s_m):
        return step.commit_plan(gap.s, gap.v_allowed, s_m, 0.0, gap.end_s, gap.a_max,
                                gap.k_speed, PLAN_DT_S, COMMIT_HORIZON_S)

    way = plan(s0)
    assert way[0] == s0 and way[-1] >= gap.end_s > way[-2] and np.all(np.diff(way) >= 0)
    # no faster than accelerating at a_max = 3 m/s^2 the whole way
    assert PLAN_DT_S * (way.size - 1) >= math.sqrt(2 * (gap.end_s - s0) / 3.0)
    assert plan(s0 - 200.0).size == 0  # over the horizon
    env.close()


@pytest.mark.parametrize("car_s, clear", [(60.0, False), (20.0, True), (-1.0, True)],
                         ids=["a car 40 m out", "a car 80 m out", "no car"])
def test_the_ego_commits_only_when_every_branch_keeps_the_gap(car_s, clear):
    """The ego standing 15 m before the junction (its way through: 7.2 s) and a car from the
    left at 8 m/s on the cross road: 40 m out, its straight-on branch meets the left turn while
    the ego is on it; 80 m out, it gets there after the ego has gone."""
    cars = [(("o1", "ir1", 0), car_s, 8.0, "o3")] if car_s >= 0 else []
    env, obs, driver = _scene(cars, ego=(("o0", "ir0", 0), 85.0, 0.0))
    gap = driver.gap_acceptance
    gap.observe(np.asarray(obs, dtype=np.float64), True)
    assert gap.committed is clear and gap.commits == int(clear)
    env.close()


def test_a_committed_ego_drives_at_the_committed_pace():
    """The ego standing 15 m before the junction, held there at the start (a conflict 10 m
    ahead), commits at once (the car 80 m out above); at `routes.commit_k_speed` 3 1/s it is
    further through in 4 s than at 0 (= road.k_speed, 0.6 1/s)."""
    speeds = {}
    for k in (0.0, 3.0):
        env, obs = staged_route_scene("intersection-v0", (("o0", "ir0", 0), 85.0, 0.0),
                                      [(("o1", "ir1", 0), 20.0, 8.0, "o3")],
                                      {"destination": "o1"})
        driver = APFController("focal-relative",
                               Params().with_overrides({"routes.commit_k_speed": k}))
        driver.reset(env)
        driver.state[0]["conflict_m"] = 10.0
        trace = []
        for _ in range(60):  # 4 s at 15 Hz
            obs, *_ = env.step(driver.act(obs))
            trace.append(env.unwrapped.vehicle.speed)
        assert driver.gap_acceptance.commits == 1 and not env.unwrapped.vehicle.crashed
        speeds[k] = np.asarray(trace)
        env.close()
    # both accelerate at a_max = 3 m/s^2 from the stop; the stiffer loop keeps it up to the
    # curve's cap (7.3 m/s) where the other tails off: a metre further in 4 s (21.3 against 20.3)
    dt = 1.0 / 15
    assert np.sum(speeds[3.0]) * dt > np.sum(speeds[0.0]) * dt + 0.5


def test_a_committed_ego_still_sees_the_car_ahead_on_its_path():
    ahead = (("o0", "ir0", 0), 75.0, 5.0, "o1")
    across = (("o1", "ir1", 0), 30.0, 8.0, "o3")
    env, obs, driver = _scene([ahead, across], ego=(("o0", "ir0", 0), 62.0, 5.0))
    gap = driver.gap_acceptance
    gap.committed = True
    seen = gap.observe(np.asarray(obs, dtype=np.float64), False)
    present = obs[1:, 0] > 0.5
    assert present.sum() == 2 and seen[1:, 0][present].sum() == 1
    kept = seen[1:][seen[1:, 0] > 0.5][0]
    assert kept[1] ** 2 + kept[2] ** 2 == pytest.approx(13.0 ** 2, abs=1.0)  # 13 m ahead
    env.close()


def test_a_committed_ego_still_sees_a_standing_car_beside_its_path():
    """A car standing across the exit road's lanes, turned (so not along the path) and 30 m
    from the ego: a wreck never moves on, so the route step judges it as every standing car."""
    wreck = (("il1", "o1", 0), 10.0, 0.0, "o1", 3.0)
    env, obs, driver = _scene([wreck], ego=(("o0", "ir0", 0), 85.0, 0.0))
    env.unwrapped.road.vehicles[1].heading += 1.0
    obs = env.unwrapped.observation_type.observe()
    gap = driver.gap_acceptance
    gap.committed = True
    assert gap.observe(np.asarray(obs, dtype=np.float64), False)[1, 0] == 1.0
    env.close()


def test_on_by_default_on_routes_only_and_off_when_set_so():
    from apf_highway.highway import make_env

    env, _, _ = _scene([])
    plain = APFController("focal-relative")
    assert plain.gap_acceptance is None  # before reset
    plain.reset(env)
    assert plain.gap_acceptance is not None  # on by default
    off = APFController("focal-relative", Params().with_overrides({"routes.commit": False}))
    off.reset(env)
    assert off.gap_acceptance is None
    env.close()
    highway = make_env("highway-fast-v0")
    highway.reset(seed=0)
    on = APFController("focal-relative")
    on.reset(highway)
    assert on.gap_acceptance is None  # no route
    highway.close()


@pytest.mark.parametrize(("env_id", "crossed"), [
    ("intersection-v0", True), ("roundabout-v0", True), ("u-turn-v0", False)])
def test_only_a_route_that_other_lanes_cross_or_join_has_a_gap_to_accept(env_id, crossed):
    """The junction's and the ring's lanes cross or join the route; the U-turn's route runs on
    roads of its own (two lanes side by side), so the ego there has no gap acceptance."""
    from apf_highway.highway import make_env

    env = make_env(env_id)
    env.reset(seed=1000)
    driver = APFController("focal-relative")
    driver.reset(env)
    assert driver.route is not None and (driver.gap_acceptance is not None) == crossed
    env.close()
