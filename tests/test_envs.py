"""Which envs the drivers take: read from gymnasium's registry, each known by its class."""

import gymnasium as gym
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
    assert {"parking-v0", "lane-keeping-v0", "intersection-multi-agent-v0"} <= refused
    assert {"merge-v1", "exit-v1", "roundabout-v1", "intersection-v2", "u-turn-v0",
            "racetrack-oval-v0"} <= driven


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
