"""Crossing traffic on staged scenes: the ego on its route yields to a car whose field covers its
path ahead, holds short of the ring or the junction, and goes through when the way is clear."""

import numpy as np
import pytest

from apf_highway.controller import APFController
from apf_highway.episode import drive as drive_episode
from apf_highway.episode import drive_staged
from apf_highway.fields import SHAPES
from apf_highway.highway import ROAD_END_MARGIN_M, staged_route_scene
from apf_highway.params import Params

pytestmark = pytest.mark.episode

ROUNDABOUT_EGO = (("ser", "ses", 0), 125.0, 8.0)  # highway-env's own start, 21 m before the ring
JUNCTION_EGO = (("o0", "ir0", 0), 80.0, 8.0)  # 20 m before the junction, northbound


def drive(env_id, ego, cars, shape, env_config, seconds=10.0):
    return drive_staged(env_id, ego, cars, shape, env_config, seconds)


@pytest.mark.parametrize("shape", SHAPES)
def test_clear_roundabout_entry_is_taken_without_stopping(shape):
    crashed, lowest, progress = drive("roundabout-v0", ROUNDABOUT_EGO, [], shape,
                                      {"duration": 20}, seconds=8.0)
    assert not crashed and lowest > 6.0 and progress > 55.0  # into the ring's third quarter


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("car", [(5.0, 14.0), (10.0, 10.0)], ids=["14mps", "10mps"])
def test_ego_yields_to_a_car_circulating_towards_its_entry(shape, car):
    """A car on the ring's outer lane (its position on ('we', 'sx', 1) [m], speed [m/s]) that
    reaches the entry when the ego would: the ego slows to let it by and does not collide."""
    s, speed = car
    crashed, lowest, _ = drive("roundabout-v0", ROUNDABOUT_EGO,
                               [(("we", "sx", 1), s, speed, "exr")], shape, {"duration": 20},
                               seconds=8.0)
    assert not crashed and lowest < 4.0


@pytest.mark.parametrize("shape", SHAPES)
def test_car_whose_ring_path_curves_into_the_entry(shape):
    """A car entering the ring's quarter before the entry at 12 m/s arrives with the ego, but its
    velocity, extrapolated in a straight line, points past the entry until it is 10 m away:
    judged where it is, the focal-relative field and the circle saw the conflict too late and
    the ego was hit (a strict expected failure until `routes.conflict_predict`); judged
    also where it will be when the ego gets to the entry, every shape holds short of the ring."""
    crashed, _, _ = drive("roundabout-v0", ROUNDABOUT_EGO,
                          [(("we", "sx", 1), 0.0, 12.0, "exr")], shape, {"duration": 20},
                          seconds=6.0)
    assert not crashed


@pytest.mark.parametrize("destination", ["o1", "o2"], ids=["left-turn", "straight"])
def test_clear_junction_is_crossed_without_stopping(destination):
    for shape in SHAPES:
        crashed, lowest, progress = drive("intersection-v0", JUNCTION_EGO, [], shape,
                                          {"destination": destination, "duration": 20})
        assert not crashed and lowest > 7.0 and progress > 60.0, shape


@pytest.mark.parametrize("destination", ["o1", "o2"], ids=["left-turn", "straight"])
@pytest.mark.parametrize("s", [70.0, 75.0, 80.0])
def test_ego_yields_to_a_car_crossing_from_the_right(destination, s):
    """A car on the priority road from the right (('o3', 'ir3', 0) at s [m], 10 m/s, going
    straight on) that reaches the junction with the ego: focal-relative slows from 8 m/s to
    let it by (to 3.3-4.6 m/s: it goes on behind the car, `conflict_lookahead_s`), and does not
    collide."""
    crashed, lowest, progress = drive("intersection-v0", JUNCTION_EGO,
                                      [(("o3", "ir3", 0), s, 10.0, "o1")], "focal-relative",
                                      {"destination": destination, "duration": 20})
    assert not crashed and lowest < 5.0 and progress > 30.0  # and then goes on


@pytest.mark.parametrize("car_s", [64.0, 66.0])
def test_ego_turning_left_yields_to_a_car_that_will_cross_when_it_gets_there(car_s):
    """intersection-v0's own start: the ego 38 m before the junction at 10 m/s, turning left,
    and a car from the left (('o1', 'ir1', 0) at car_s [m], 8 m/s, straight on to o3) whose
    field covers the ego's path only once both are at the crossing. Judged where the car will
    be when the ego gets there (`routes.conflict_predict`), the ego yields and then turns;
    judged where the car is now, it enters the junction in front of the car and is hit (at
    car_s = 60 m too before the route step's steering followed its curve,
    `routes.route_curve_feedforward`: now it passes in front there)."""
    ego = (("o0", "ir0", 0), 62.0, 10.0)
    car = [(("o1", "ir1", 0), car_s, 8.0, "o3")]
    config = {"destination": "o1"}
    crashed, lowest, progress = drive("intersection-v0", ego, car, "focal-relative", config,
                                      seconds=15.0)
    assert not crashed and lowest < 5.0 and progress > 60.0
    now_only = Params().with_overrides({"routes.conflict_predict": False})
    crashed_now, _, _ = drive_staged("intersection-v0", ego, car, "focal-relative", config,
                                     15.0, now_only)
    assert crashed_now


@pytest.mark.parametrize("s", [70.0, 75.0, 80.0])
def test_oncoming_car_turning_left_across_the_ego_does_not_hit_it(s):
    """An oncoming car turning left across the ego's straight path (('o2', 'ir2', 0) at s [m],
    9 m/s, to o3): no collision (highway-env's car, on a road of the same priority, yields to
    the ego when the ego is nearer the junction, so the ego need not stop)."""
    crashed, _, progress = drive("intersection-v0", JUNCTION_EGO,
                                 [(("o2", "ir2", 0), s, 9.0, "o3")], "focal-relative",
                                 {"destination": "o2", "duration": 20})
    assert not crashed and progress > 60.0


def test_ego_goes_on_behind_a_car_that_crosses_ahead_of_it():
    """A car on the priority road from the right (('o3', 'ir3', 0) at 88 m, 10 m/s) crosses the
    junction about 2 s before the ego, going straight on, gets there: the ego judges where the
    car will be by then (`routes.conflict_lookahead_s`), slows only a little and goes on
    behind it; judged where the car is now (and no gap acceptance to commit it), it slows to
    under 3 m/s."""
    car = [(("o3", "ir3", 0), 88.0, 10.0, "o1")]
    config = {"destination": "o2", "duration": 20}
    crashed, lowest, progress = drive("intersection-v0", JUNCTION_EGO, car, "focal-relative",
                                      config)
    assert not crashed and lowest > 6.0 and progress > 60.0
    now_only = Params().with_overrides({"routes.conflict_lookahead_s": 0.0,
                                        "routes.commit": False})
    _, lowest_now, _ = drive_staged("intersection-v0", JUNCTION_EGO, car, "focal-relative",
                                    config, 10.0, now_only)
    assert lowest_now < 3.0


RING_EGO = (("ex", "ee", 1), 0.0, 8.0)  # on the ring's inner lane, its exit two quarters on


@pytest.mark.parametrize("shape", ["centred-ellipse", "focal-obstacle", "focal-relative"])
def test_a_wreck_in_the_rings_other_lane_is_passed_without_stopping(shape):
    """A crashed car standing in the ring's outer lane (('ee', 'nx', 0) at 10 m) beside the
    ego's path on the curved inner lane: judged in the path's frame (`routes.standing_mps`)
    it is a lane away and the ego drives on past it; in the straight frame of each path sample
    the wreck lies on the tangent's line ahead and the ego stops for it (with no gap acceptance
    to commit it past). (The circle's 12 m radius covers the lane beside: it slows to the pass
    speed, `routes.pass_speed_mps`.)"""
    wreck = [(("ee", "nx", 0), 10.0, 0.0, None)]
    crashed, lowest, progress = drive("roundabout-v0", RING_EGO, wreck, shape, {"duration": 20})
    assert not crashed and lowest > 6.0 and progress > 90.0
    straight = Params().with_overrides({"routes.standing_mps": 0.0, "routes.commit": False})
    _, lowest_straight, _ = drive_staged("roundabout-v0", RING_EGO, wreck, shape,
                                         {"duration": 20}, 10.0, straight)
    assert lowest_straight < 1.0


@pytest.mark.parametrize("shape", SHAPES)
def test_a_wreck_on_the_path_stops_the_ego_short_of_it(shape):
    """A crashed car standing on the ego's lane of the ring (('ee', 'nx', 1) at 10 m): the ego
    stops before it and does not touch it."""
    crashed, lowest, progress = drive("roundabout-v0", RING_EGO,
                                      [(("ee", "nx", 1), 10.0, 0.0, None)], shape,
                                      {"duration": 20})
    assert not crashed and lowest < 0.5 and progress < 25.0


EXIT_EGO = (("ee", "nx", 1), 2.0, 6.0)  # on the ring's inner lane, 15 m before its exit
EXIT_ROAD = ("nxs", "nxr", 0)  # the straight exit road beyond, one lane


def drive_past_a_wreck(shape, across_m, params=None):
    """The ego leaving the ring, a wreck 10 m into the exit road `across_m` [m] off its lane's
    centre: (the episode's metrics, the ego's lowest speed [m/s] and its largest offset
    across the exit road [m] while beside the wreck, how far past the wreck it ends [m])."""
    env, obs = staged_route_scene("roundabout-v0", EXIT_EGO,
                                  [(EXIT_ROAD, 10.0, 0.0, None, across_m)], {"duration": 18})
    lane = env.unwrapped.road.network.get_lane(EXIT_ROAD)
    beside = []

    def on_frame(env, driver) -> None:
        ego = env.unwrapped.vehicle
        s, d = lane.local_coordinates(ego.position)
        if abs(s - 10.0) < 5.0:
            beside.append((float(ego.speed), abs(d)))

    try:
        metrics = drive_episode(env, APFController(shape, params), obs, on_frame)
        past = lane.local_coordinates(env.unwrapped.vehicle.position)[0] - 10.0
    finally:
        env.close()
    speeds, offsets = zip(*beside, strict=True) if beside else ((np.nan,), (np.nan,))
    return metrics, min(speeds), max(offsets), past


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("across_m", [2.1, -2.1])
def test_a_wreck_beside_the_path_is_passed_slowly_within_the_lane(shape, across_m):
    """A wreck half off the exit road, 0.1 m of gap across from an ego on the lane's centre:
    the ego moves away within its lane (0.4-0.5 m, `step.pass_offset`), passes beside it at
    the pass speed (`routes.pass_speed_mps`) without stopping, stays on the road and
    touches nothing; with the pass off it stops short of it, as for a car on its path."""
    metrics, lowest, widest, past = drive_past_a_wreck(shape, across_m)
    assert not metrics.crashed and not metrics.offroad
    assert 2.0 < lowest < 2.7 and 0.3 < widest < 0.7 and past > 10.0
    off = Params().with_overrides({"routes.pass_speed_mps": 0.0})
    metrics_off, _, _, past_off = drive_past_a_wreck(shape, across_m, off)
    assert not metrics_off.crashed and past_off < -5.0


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("across_m", [1.6, -1.6])
def test_a_wreck_further_into_the_lane_is_passed_over_its_edge_when_allowed(shape, across_m):
    """A wreck 1.6 m off the exit road's centre overlaps an ego on the centre by 0.4 m: with the
    ego's side kept 0.5 m inside the lane (`routes.pass_edge_margin_m` = 0.5) there is no
    room to pass, and the ego stops short of it. With the default, the side up to 0.5 m beyond
    the lane's edge, it passes at about 1 m across (the bridge from the ring to the exit road
    crossed within the lane first), at the pass speed, on the road, touching nothing."""
    inside = Params().with_overrides({"routes.pass_edge_margin_m": 0.5})
    metrics, _, _, past = drive_past_a_wreck(shape, across_m, inside)
    assert not metrics.crashed and past < -5.0
    metrics, lowest, widest, past = drive_past_a_wreck(shape, across_m)
    assert not metrics.crashed and not metrics.offroad
    assert 2.0 < lowest < 2.7 and 0.8 < widest < 1.3 and past > 10.0


def test_a_roundabout_episode_ends_before_its_exit_road_does():
    """Past the end of roundabout-v0's exit road (('nxs', 'nxr', 0), 127.5 m, which the network
    does not continue) a car is off the road: an ego 30 m before that end at 9 m/s, coasting,
    has its episode truncated ROAD_END_MARGIN_M before it, still on the road."""
    env, _ = staged_route_scene("roundabout-v0", (("nxs", "nxr", 0), 97.5, 9.0), [],
                                {"duration": 25})
    core = env.unwrapped
    truncated, steps = False, 0
    while not truncated and steps < 100:
        _, _, _, truncated, _ = env.step(np.array([0.0, 0.0]))
        steps += 1
        assert core.vehicle.on_road
    lane = core.road.network.get_lane(("nxs", "nxr", 0))
    left = lane.length - lane.local_coordinates(core.vehicle.position)[0]
    env.close()
    assert truncated and steps > 10 and 0 < left <= ROAD_END_MARGIN_M
