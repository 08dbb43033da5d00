"""highway-env adapter: the one module that imports highway_env.

`make_env` builds an env with the observation and action the controller needs; `IDMReference`
lets highway-env's own IDM + MOBIL driver drive the ego, as the benchmark's reference.
"""

from __future__ import annotations

import functools

import gymnasium as gym
import highway_env  # noqa: F401  (registers the envs)
import numpy as np
from highway_env.vehicle.behavior import IDMVehicle

from apf_highway.errors import UsageError
from apf_highway.scene import FEATURES

ENVS = ("highway-v0", "highway-fast-v0", "merge-v0", "roundabout-v0", "racetrack-v0")
OBSERVED_VEHICLES = 15


def default_config(env_id: str) -> dict:
    """highway-env's default config of `env_id`; UsageError for an unknown id."""
    if env_id not in ENVS:
        raise UsageError(f"unknown env {env_id!r}; valid: {', '.join(ENVS)}")
    return _env_class(env_id).default_config()


def _env_class(env_id: str):
    entry = gym.spec(env_id).entry_point
    module, name = entry.split(":")
    return getattr(__import__(module, fromlist=[name]), name)


def make_env(env_id: str, density: float | None = None, render: bool = False,
             policy_frequency: int | None = None, duration_s: float | None = None,
             vehicles_count: int | None = None) -> gym.Env:
    """An env whose observation and action suit `APFController`.

    Kinematics (unnormalised, ego-relative, see_behind, 15 vehicles, FEATURES), ContinuousAction
    (racetrack-v0 keeps its lateral-only action), policy frequency = simulation frequency unless
    given (it must divide the simulation frequency: highway-env would silently slow or freeze
    the world otherwise), `render_mode="rgb_array"` when `render`, density -> vehicles_density.
    """
    base = default_config(env_id)
    sim_hz = int(base["simulation_frequency"])
    policy_hz = int(policy_frequency or sim_hz)
    if policy_hz <= 0 or sim_hz % policy_hz:
        raise UsageError(f"policy frequency {policy_hz} Hz must divide {env_id}'s simulation "
                         f"frequency {sim_hz} Hz")
    action = {"type": "ContinuousAction"}
    if env_id == "racetrack-v0":
        action.update(longitudinal=False, lateral=True)
    config = {
        "observation": {
            "type": "Kinematics", "vehicles_count": OBSERVED_VEHICLES, "features": list(FEATURES),
            "normalize": False, "absolute": False, "see_behind": True, "clip": False,
            "order": "sorted",
        },
        "action": action,
        "policy_frequency": policy_hz,
    }
    if density is not None:
        if not density > 0:
            raise UsageError(f"--density {density!r} must be > 0")
        if "vehicles_density" not in base:
            raise UsageError(f"{env_id} has no vehicles_density; drop --density for it")
        config["vehicles_density"] = float(density)
    if duration_s is not None:
        config["duration"] = duration_s
    if vehicles_count is not None:
        config["vehicles_count"] = vehicles_count
    return _rewardless_class(env_id)(config=config, render_mode="rgb_array" if render else None)


@functools.cache
def _rewardless_class(env_id: str) -> type:
    """`env_id`'s class without rewards: merge-v0 and roundabout-v0 (highway-env 1.12.1) compute
    theirs with `action in [0, 2]`, which raises for a continuous action array. No driver here
    uses rewards, so every env reports 0."""
    base = _env_class(env_id)

    def _rewards(self, action) -> dict:
        return {}

    def _reward(self, action) -> float:
        return 0.0

    return type(f"{base.__name__}NoReward", (base,), {"_rewards": _rewards, "_reward": _reward})


def simulation_frequency(env_id: str) -> int:
    """Simulation frequency of `env_id` [Hz]: the policy and video frame rate by default."""
    return int(default_config(env_id)["simulation_frequency"])


class IDMReference:
    """highway-env's IDMVehicle (IDM + MOBIL) drives the ego from the same start state.

    The action returned is ignored by the IDM vehicle; its target speed is the controller's
    desired speed, so both drivers pursue the same goal.
    """

    name = "idm-mobil"

    def __init__(self, target_speed_mps: float) -> None:
        self.target_speed_mps = target_speed_mps
        self.last = None

    def reset(self, env) -> None:
        core = env.unwrapped
        old = core.vehicle
        ego = IDMVehicle(core.road, old.position, heading=old.heading, speed=old.speed,
                         target_speed=self.target_speed_mps)
        core.road.vehicles[core.road.vehicles.index(old)] = ego
        core.controlled_vehicles[0] = ego
        self.size = core.action_type.space().shape[0]

    def act(self, obs) -> np.ndarray:
        return np.zeros(self.size, dtype=np.float32)


def staged_scene(env_id: str, ego: tuple[int, float, float],
                 cars: list[tuple[int, float, float]], cut_in: dict | None = None,
                 duration_s: float = 15.0, render: bool = False):
    """A hand-built scene for behaviour checks on a straight highway: (env, first observation).

    ego: (lane id, s [m], speed [m/s]); cars: (lane id, s, speed) of IDM cars that keep their
    lane and speed; cut_in: {car position in `cars`: target lane id} for cars that change lane.
    """
    env = make_env(env_id, duration_s=duration_s, vehicles_count=0, render=render)
    env.reset(seed=0)
    core = env.unwrapped
    road = core.road
    (start, end) = next((a, b) for a, tos in road.network.graph.items() for b in tos)

    def lane(i):
        return road.network.get_lane((start, end, i))

    vehicle = core.vehicle
    lane_id, s, speed = ego
    vehicle.position = lane(lane_id).position(s, 0.0)
    vehicle.heading = lane(lane_id).heading_at(s)
    vehicle.speed = speed
    vehicle.on_state_update()
    for k, (lane_id, s, speed) in enumerate(cars):
        car = IDMVehicle(road, lane(lane_id).position(s, 0.0), lane(lane_id).heading_at(s), speed,
                         target_speed=speed, enable_lane_change=False)
        if cut_in and k in cut_in:
            car.target_lane_index = (start, end, cut_in[k])
        road.vehicles.append(car)
    return env, core.observation_type.observe()
