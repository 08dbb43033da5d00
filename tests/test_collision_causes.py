"""apf_highway/tools/collision_causes.py classifies staged collisions as what they are."""

import numpy as np
import pytest
from experiment_scripts import load

from apf_highway.highway import staged_scene

pytestmark = pytest.mark.episode


class _Hold:
    """A driver that keeps its action: full braking (`brake`) or nothing (speed and lane
    kept, whatever is ahead)."""

    def __init__(self, brake: bool) -> None:
        self.brake = brake

    def reset(self, env) -> None:
        self.action = np.zeros(env.action_space.shape, dtype=np.float32)
        self.action[0] = -1.0 if self.brake else 0.0

    def act(self, obs) -> np.ndarray:
        return self.action


def test_a_car_running_into_the_stopped_ego_is_hit_from_behind():
    env, obs = staged_scene("highway-v0", (1, 100.0, 0.0), [(1, 60.0, 25.0)], duration_s=6)
    env.unwrapped.road.vehicles[-1].COMFORT_ACC_MIN = -0.01  # an IDM car that barely brakes
    story = load("collision_causes").drive_to_crash(env, obs, _Hold(brake=True))
    assert story is not None and story["cause"] == "hit from behind"
    assert not story["spawned_unsafe"]  # it came from behind


def test_the_ego_driving_into_a_car_braking_ahead_is_leader_braking():
    env, obs = staged_scene("highway-v0", (1, 100.0, 25.0), [(1, 112.0, 25.0)], duration_s=6)
    env.unwrapped.road.vehicles[-1].target_speed = 0.0  # the leader brakes from the start
    story = load("collision_causes").drive_to_crash(env, obs, _Hold(brake=False))
    assert story is not None and story["cause"] == "leader braking"
    # 7 m of bumper gap at 25 m/s: a stop behind a leader braking at 6 m/s^2 asks
    # 625 / (2 (7 + 625 / 12)) = 5.3 m/s^2 of the ego, more than its 5.
    assert story["spawned_unsafe"]
    assert not story["unavoidable"]  # braking at 6 from the start keeps the 7 m


def test_a_leader_closed_on_too_close_to_brake_for_is_unavoidable_by_braking():
    """1.5 m of bumper gap, closing at 3 m/s on a leader that brakes at 6 m/s^2: braking as
    hard keeps the closing speed, and the gap is gone in half a second."""
    env, obs = staged_scene("highway-v0", (1, 100.0, 25.0), [(1, 106.5, 22.0)], duration_s=4)
    env.unwrapped.road.vehicles[-1].target_speed = 0.0
    story = load("collision_causes").drive_to_crash(env, obs, _Hold(brake=True))
    assert story is not None and story["spawned_unsafe"] and story["unavoidable"]


def test_a_leader_spawned_far_enough_to_stop_behind_is_not_spawned_unsafe():
    env, obs = staged_scene("highway-v0", (1, 100.0, 25.0), [(1, 140.0, 25.0)], duration_s=8)
    env.unwrapped.road.vehicles[-1].target_speed = 0.0
    story = load("collision_causes").drive_to_crash(env, obs, _Hold(brake=False))
    assert story is not None and story["cause"] == "leader braking"
    assert not story["spawned_unsafe"]  # 35 m: a stop asks 625 / (2 (35 + 52.1)) = 3.6 m/s^2


def test_a_multi_ego_crash_is_rerun_for_its_own_ego():
    """Evaluation seed 1018 of the two egos: ego 1, committed in the junction, is struck by a
    car that turns into the same exit at 6.9 s; ego 0 has no collision."""
    from apf_highway.episode import EpisodeSpec

    causes = load("collision_causes")
    spec = EpisodeSpec("intersection-multi-agent-v1", "focal-relative", 1018)
    story = causes.crash_story(spec, ego=1)
    assert story is not None and 6.5 < story["t_s"] < 7.5
    assert causes.crash_story(spec, ego=0) is None
