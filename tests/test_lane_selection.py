"""Lane selection on hand-made scenes: lane checks, the drop back, emergency escape (fast)."""

import numpy as np
import pytest

from apf_highway.lane_selection import LaneSelector, lane_neighbours
from apf_highway.params import ControllerParams, FieldParams, Params
from apf_highway.scene import Scene
from apf_highway.step import is_safe, seek_speed

LANE_W = 4.0
FIELD = FieldParams()


def scene(cars, ego_lane=1, ego_speed=25.0, lanes=3):
    """Straight road with `lanes` lanes, ego at s = 0 in `ego_lane`; cars: (lane, ds, speed)."""
    lane_d = (np.arange(lanes) - ego_lane) * LANE_W
    sd = np.array([[ds, lane_d[lane]] for lane, ds, _ in cars], dtype=float).reshape(-1, 2)
    v = np.array([[speed, 0.0] for *_, speed in cars], dtype=float).reshape(-1, 2)
    return Scene(ego_sd=np.zeros(2), ego_v=np.array([ego_speed, 0.0]), obs_sd=sd, obs_v=v,
                 lanes=tuple(("a", "b", k) for k in range(lanes)), lane_d=lane_d,
                 current=ego_lane, lane_width_m=LANE_W, lane=None, heading=0.0,
                 speed=ego_speed, position=np.zeros(2))


def test_seek_speed_drops_back_only_when_there_is_room_behind():
    params = ControllerParams()
    # Neighbour lane 0: a car alongside (bumper gap < 0) at 21 m/s, nothing behind.
    nb = lane_neighbours(scene([(0, 1.0, 21.0)]), FIELD)
    assert seek_speed(nb, 0, 22.0, params.values) == pytest.approx(21.0 - params.seek_dv_mps)
    # A car 8 m behind in that lane: dropping back would run into it.
    nb = lane_neighbours(scene([(0, 1.0, 21.0), (0, -13.0, 21.0)]), FIELD)
    assert seek_speed(nb, 0, 22.0, params.values) == np.inf
    # Front gap already long enough: nothing to seek.
    nb = lane_neighbours(scene([(0, 60.0, 21.0)]), FIELD)
    assert seek_speed(nb, 0, 22.0, params.values) == np.inf


def test_committed_change_does_not_ask_for_the_front_time_gap():
    params = ControllerParams()
    nb = lane_neighbours(scene([(0, 17.0, 25.0)]), FIELD)  # 12 m bumper gap, same speed
    assert not is_safe(nb, 25.0, params.values)[0]  # 4 m + 0.8 s x 25 m/s = 24 m asked for
    assert is_safe(nb, 25.0, params.values, True)[0]


def test_emergency_takes_a_neighbour_lane_that_a_normal_change_refuses():
    # A car crawling 35 m ahead (bumper gap), both neighbours: a car 12 m ahead at our speed.
    cars = [(1, 40.0, 2.0), (0, 17.0, 25.0), (2, 17.0, 25.0)]
    potential = np.zeros(3)
    selector = LaneSelector(ControllerParams(), FIELD)
    assert selector.update(scene(cars), potential, t=0.0).target == 1  # normal: not safe
    selector.reset()
    choice = selector.update(scene(cars), potential, t=0.0, emergency=True)
    assert choice.target in (0, 2)
    # Not when the neighbour is occupied beside the ego.
    blocked = [(1, 40.0, 2.0), (0, 0.0, 25.0), (2, 2.0, 25.0)]
    selector.reset()
    assert selector.update(scene(blocked), potential, t=0.0, emergency=True).target == 1
    # And never with emergency changes switched off.
    off = Params().with_overrides({"lanes.emergency_lane_change": False}).controller
    assert LaneSelector(off, FIELD).update(scene(cars), potential, 0.0, emergency=True).target == 1


@pytest.mark.parametrize("fade, share", [(0.0, 1.0), (4.0, 0.5), (2.0, 0.0), (1.0, 0.0)])
def test_rear_time_gap_fades_for_a_slower_follower(fade, share):
    params = ControllerParams(safe_gap_rear_fade_mps=fade)
    asked = params.safe_gap_min_m + share * params.safe_gap_rear_s * 23.0  # follower at 23 m/s
    for gap in (asked - 0.2, asked + 0.2):  # bumper gaps just short of and just past the ask
        nb = lane_neighbours(scene([(0, -(gap + FIELD.length_m), 23.0)]), FIELD)
        assert is_safe(nb, 25.0, params.values)[0] == (gap > asked)


@pytest.mark.parametrize("fade", [0.0, 2.0, 8.0])
def test_rear_fade_never_relaxes_a_faster_or_too_close_follower(fade):
    params = ControllerParams(safe_gap_rear_fade_mps=fade)
    faster = lane_neighbours(scene([(0, -15.0, 27.0)]), FIELD)  # 10 m back, 2 m/s faster
    assert not is_safe(faster, 25.0, params.values)[0]  # 4 m + 0.5 s x 27 m/s = 17.5 m asked
    close = lane_neighbours(scene([(0, -8.0, 15.0)]), FIELD)  # 3 m back, 10 m/s slower
    assert not is_safe(close, 25.0, params.values)[0]  # under the 4 m minimum gap


@pytest.mark.parametrize("fade, share", [(0.0, 1.0), (4.0, 0.5), (2.0, 0.0), (1.0, 0.0)])
def test_front_time_gap_fades_for_a_faster_leader(fade, share):
    params = ControllerParams(safe_gap_front_fade_mps=fade)
    asked = params.safe_gap_min_m + share * params.safe_gap_front_s * 25.0  # ego at 25 m/s
    for gap in (asked - 0.2, asked + 0.2):  # leader at 27 m/s, just short of and past the ask
        nb = lane_neighbours(scene([(0, gap + FIELD.length_m, 27.0)]), FIELD)
        assert is_safe(nb, 25.0, params.values)[0] == (gap > asked)


@pytest.mark.parametrize("fade", [0.0, 2.0, 8.0])
def test_front_fade_never_relaxes_a_slower_or_too_close_leader(fade):
    params = ControllerParams(safe_gap_front_fade_mps=fade)
    slower = lane_neighbours(scene([(0, 20.0, 24.0)]), FIELD)  # 15 m ahead, 1 m/s slower
    assert not is_safe(slower, 25.0, params.values)[0]  # 4 m + 0.8 s x 25 m/s = 24 m asked
    close = lane_neighbours(scene([(0, 8.0, 35.0)]), FIELD)  # 3 m ahead, 10 m/s faster
    assert not is_safe(close, 25.0, params.values)[0]  # under the 4 m minimum gap


def _slow_steps():
    from experiment_scripts import load

    return load("slow_steps")


def test_slow_steps_names_what_keeps_the_ego_from_a_better_lane():
    slow_steps, params = _slow_steps(), Params()
    leader = (1, 15.0, 20.0)  # ego lane: a 20 m/s car 10 m ahead
    assert slow_steps.classify(scene([leader, (0, 15.0, 20.0), (2, 15.0, 20.0)]), 1, params) == (
        "no better neighbour")
    assert slow_steps.classify(scene([leader, (0, 15.0, 20.0), (2, 15.0, 20.0)], lanes=4), 1,
                               params) == "no better neighbour, a better lane two away"
    refused = slow_steps.classify(scene([leader, (2, 15.0, 20.0), (0, -8.0, 23.0)]), 1, params)
    assert refused == "better neighbour refused: rear gap (slower follower)"  # 3 m back
    assert slow_steps.classify(scene([leader, (2, 15.0, 20.0)]), 0, params) == (
        "better neighbour safe: changing lanes")


def test_slow_steps_refuses_bad_input_in_one_line(capsys):
    assert _slow_steps().main(["--seeds", "5:5"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
