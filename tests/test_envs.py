"""Which envs the drivers take: read from gymnasium's registry, each known by its class."""

import gymnasium as gym
import highway_env  # noqa: F401  (registers its envs)
import pytest

from apf_highway import envs, metrics
from apf_highway.errors import UsageError


def test_every_env_highway_env_registers_is_driven_or_refused_with_a_reason():
    registered = [k for k, s in gym.registry.items()
                  if isinstance(s.entry_point, str) and s.entry_point.startswith("highway_env.")]
    assert set(envs.highway_env_ids()) == set(registered)
    driven = set(envs.driving_envs())
    refused = {e for e in registered if envs.refusal(e)}
    assert driven | refused == set(registered) and not driven & refused
    assert {"parking-v0", "parking-parked-v0", "lane-keeping-v0"} <= refused
    assert {"merge-v1", "exit-v1", "roundabout-v1", "intersection-v2", "u-turn-v0",
            "racetrack-oval-v0", "intersection-multi-agent-v1"} <= driven


def test_a_twin_is_known_by_its_class():
    assert envs.has_route("roundabout-v1") and envs.has_route("intersection-v2")
    assert not envs.has_route("merge-v1")
    assert metrics.applies("arrived", "exit-v1") and not metrics.applies("arrived", "merge-v1")
    assert metrics.applies("overtook", "two-way-v0")
    assert not metrics.applies("overtook", "no-such-env-v0")


@pytest.mark.parametrize("env_id", ["nope-v0", "CartPole-v1", "parking-v0"])
def test_check_env_refuses_in_one_line(env_id):
    with pytest.raises(UsageError) as err:
        envs.check_env(env_id)
    assert "\n" not in str(err.value)


def test_a_twin_names_its_older_id():
    assert envs.twin_of("exit-v1") == "exit-v0"
    assert envs.twin_of("intersection-v2") == "intersection-v0"
    assert envs.twin_of("merge-v0") is None and envs.twin_of("intersection-v1") is None


def test_the_u_turn_is_a_route_to_the_road_past_it():
    from apf_highway import route
    from apf_highway.highway import make_env

    env = make_env("u-turn-v0")
    env.reset(seed=1000)
    planned = route.plan(env.unwrapped)
    assert [lane[:2] for lane in planned.lanes] == [("a", "b"), ("b", "c"), ("c", "d")]
    assert metrics.applies("arrived", "u-turn-v1")


def test_a_corner_between_lanes_is_cut_not_driven():
    """roundabout-generic-v0's entry meets the ring at the start of its lane with a 1.15 rad
    corner: the path bridges it, and no sample turns tighter than a 4 m radius."""
    from apf_highway import route
    from apf_highway.highway import make_env
    from apf_highway.step import PATH_BRIDGE, PATH_CURVATURE

    env = make_env("roundabout-generic-v0")
    env.reset(seed=1000)
    table = route.plan(env.unwrapped).table
    ahead = table[:-int(route.RUN_OUT_M)]
    assert ahead[:, PATH_CURVATURE].max() < 0.25
    assert ahead[:, PATH_BRIDGE].sum() > 0


@pytest.mark.parametrize("env_id", ["merge-v0", "merge-generic-v1"])
def test_a_merge_episode_whose_ego_stops_ends_at_forty_seconds(env_id):
    """highway-env's merge envs end only past the ramp; `make_env` ends them at NO_DURATION_S
    too, so an ego that stands never hangs a bench."""
    import numpy as np

    from apf_highway.highway import NO_DURATION_S, make_env

    env = make_env(env_id, policy_frequency=1)
    env.reset(seed=2041)
    brake = np.array([-1.0, 0.0], dtype=np.float32)  # the action's full braking, no steering
    steps, done = 0, False
    while not done and steps < 100:
        _, _, terminated, truncated, _ = env.step(brake)
        steps, done = steps + 1, terminated or truncated
    core = env.unwrapped
    assert truncated and not terminated and core.vehicle.speed < 0.1
    assert core.time == pytest.approx(NO_DURATION_S)
