"""An episode's traffic does not depend on what ran before it in the process: highway-env
1.12.1's intersection-v0 sets three IDM constants on the class at every reset
(`IntersectionEnv._make_vehicles`), which `highway.restore_idm_constants` puts back at every
other env's reset."""

import numpy as np
import pytest
from highway_env.vehicle.behavior import IDMVehicle

from apf_highway.highway import IDM_CONSTANTS, make_env


def _traffic(env_id: str, seed: int, steps: int = 25) -> np.ndarray:
    """Every car's position and speed after `steps` steps of no action."""
    env = make_env(env_id)
    try:
        env.reset(seed=seed)
        for _ in range(steps):
            env.step(np.zeros(2))
        road = env.unwrapped.road
        return np.array([(*v.position, v.speed) for v in road.vehicles])
    finally:
        env.close()


@pytest.mark.episode
def test_exit_traffic_is_the_same_after_an_intersection_episode():
    before = _traffic("exit-v0", 2040)
    intersection = make_env("intersection-v0")
    intersection.reset(seed=2041)
    intersection.close()
    assert IDM_CONSTANTS["DISTANCE_WANTED"] != IDMVehicle.DISTANCE_WANTED  # what it does
    np.testing.assert_array_equal(_traffic("exit-v0", 2040), before)
    assert all(getattr(IDMVehicle, k) == v for k, v in IDM_CONSTANTS.items())


def test_a_plain_gymnasium_env_is_put_back_by_restore_idm_constants():
    """The README's advice for envs made with `gymnasium.make`: after an intersection-v0 reset,
    `restore_idm_constants` puts highway-env's own values back on the class."""
    import gymnasium as gym

    from apf_highway.highway import restore_idm_constants

    env = gym.make("intersection-v0")
    try:
        env.reset(seed=2042)
        changed = any(getattr(IDMVehicle, k) != v for k, v in IDM_CONSTANTS.items())
    finally:
        env.close()
        restore_idm_constants()  # the later tests drive highway-env's own IDM either way
    assert changed
    assert all(getattr(IDMVehicle, k) == v for k, v in IDM_CONSTANTS.items())
