"""highway-env adapter: with `fast_road` and `fast_observation`, the only modules that import
highway_env.

`make_env` builds an env with the observation and action the controller needs; `IDMReference`
lets highway-env's own IDM + MOBIL driver drive the ego, as the benchmark's reference.
"""

from __future__ import annotations

import difflib
import functools
import math
import os
import tomllib

import gymnasium as gym
import highway_env  # noqa: F401  (registers the envs)
import numpy as np
from highway_env.vehicle.behavior import IDMVehicle

from apf_highway import route
from apf_highway.errors import UsageError
from apf_highway.scene import FEATURES

ENVS = ("highway-v0", "highway-fast-v0", "merge-v0", "roundabout-v0", "racetrack-v0",
        "intersection-v0", "exit-v0", "two-way-v0")
ROAD_END_MARGIN_M = 10.0
"""two-way-v0's episode ends when the ego is this close to its road's end, roundabout-v0's when
it is this close to the end of an exit road [m]."""
TWO_WAY_PERCEPTION_M = 800.0
"""two-way-v0's observation range [m]: its whole road. highway-env observes cars within 200 m
(`PERCEPTION_DISTANCE`), 4 s at the 50 m/s an oncoming car closes at, too short to judge an
overtake that takes 7-10 s; the controller needs to see the oncoming car first."""
TWO_WAY_DURATION_S = 40.0
"""two-way-v0's episode length when no `duration` is given [s] (its config has none; 40 s is
highway-v0's own)."""
OBSERVED_VEHICLES = 15
ACCELERATION_RANGE_MPS2 = (-IDMVehicle.ACC_MAX, IDMVehicle.ACC_MAX)
"""The ego's ContinuousAction range [m/s^2]: highway-env's own IDM cars' limit (6), where the
action's default is 5, so that the ego can brake as hard as the car ahead of it
(`controller.b_emergency_mps2`); the controller's own limits (a_max 3, b_max 5) are inside it."""


def default_config(env_id: str) -> dict:
    """highway-env's default config of `env_id`; UsageError for an unknown id."""
    if env_id not in ENVS:
        raise UsageError(f"unknown env {env_id!r}; valid: {', '.join(ENVS)}")
    return _env_class(env_id).default_config()


def _env_class(env_id: str):
    entry = gym.spec(env_id).entry_point
    module, name = entry.split(":")
    return getattr(__import__(module, fromlist=[name]), name)


PROTECTED_KEYS = {
    "observation": "the controller reads its own Kinematics observation "
                   "(see apf_highway.highway.controller_config)",
    "action": "the controller emits ContinuousAction (see apf_highway.highway.controller_config)",
    "render_mode": "set by the tool (videos render offscreen)",
}
"""highway-env config keys a user may not set, with the reason."""


def controller_config(policy_frequency: int | None = None, env_id: str | None = None) -> dict:
    """The observation and action config `APFController` needs, to merge into your own
    `gymnasium.make(env_id, config=...)`: a Kinematics observation (unnormalised, ego-relative,
    see_behind, `OBSERVED_VEHICLES` rows of `scene.FEATURES`) and ContinuousAction over
    `ACCELERATION_RANGE_MPS2` (lateral only on racetrack-v0, as the env's own). policy_frequency
    [Hz], when given, must divide the env's simulation frequency (highway-env silently slows or
    freezes the world otherwise)."""
    action = {"type": "ContinuousAction", "acceleration_range": list(ACCELERATION_RANGE_MPS2)}
    if env_id == "racetrack-v0":
        action.update(longitudinal=False, lateral=True)
    config = {
        "observation": {
            "type": "Kinematics", "vehicles_count": OBSERVED_VEHICLES, "features": list(FEATURES),
            "normalize": False, "absolute": False, "see_behind": True, "clip": False,
            "order": "sorted",
        },
        "action": action,
    }
    if policy_frequency is not None:
        config["policy_frequency"] = int(policy_frequency)
    return config


def parse_env_value(text: str):
    """A config value from the command line, read as a TOML value (3, 0.5, true, [1, 2], "a");
    anything that is not one is the text itself."""
    try:
        return tomllib.loads(f"value = {text}")["value"]
    except tomllib.TOMLDecodeError:
        return str(text)


def check_env_config(env_id: str, env_config: dict) -> dict:
    """`env_config` checked against `env_id`'s own `default_config()`: known keys only (with a
    suggestion), none the controller depends on (`PROTECTED_KEYS`), each value of the default's
    type; UsageError otherwise. Returns it with CLI strings read as values (`parse_env_value`)."""
    base = default_config(env_id)
    out = {}
    for key, raw in env_config.items():
        if key in PROTECTED_KEYS:
            raise UsageError(f"env config key {key!r} cannot be set: {PROTECTED_KEYS[key]}")
        if key not in base:
            close = difflib.get_close_matches(key, list(base), n=1, cutoff=0.6)
            hint = f"did you mean {close[0]!r}?" if close else f"valid: {', '.join(sorted(base))}"
            raise UsageError(f"unknown {env_id} config key {key!r}; {hint}")
        value = parse_env_value(raw) if isinstance(raw, str) else raw
        default = base[key]
        if not _same_kind(value, default):
            raise UsageError(f"{env_id} config {key}={value!r} must be like its default "
                             f"{default!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise UsageError(f"{env_id} config {key}={value!r} is not finite")
        out[key] = value
    return out


def _same_kind(value, default) -> bool:
    if default is None:
        return True
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(value, bool) and isinstance(default, bool)
    if isinstance(default, int | float):
        return isinstance(value, int | float)
    return isinstance(value, type(default))


def use_offscreen_video_driver() -> None:
    """The one place that decides SDL's video driver: offscreen when unset, empty or 'dummy'
    (with 'dummy', highway-env 1.12.1 draws every frame black); any other choice is the user's."""
    if os.environ.get("SDL_VIDEODRIVER", "") in ("", "dummy"):
        os.environ["SDL_VIDEODRIVER"] = "offscreen"


def make_env(env_id: str, density: float | None = None, render: bool = False,
             policy_frequency: int | None = None, duration_s: float | None = None,
             vehicles_count: int | None = None, env_config: dict | None = None,
             stock_sim: bool = False) -> gym.Env:
    """An env whose observation and action suit `APFController` (`controller_config`).

    Policy frequency = simulation frequency unless given; `render_mode="rgb_array"` when
    `render`; density -> vehicles_density; env_config: further highway-env config keys
    (`check_env_config`); the road is `fast_road.FastRoad` (the same results, faster) where the
    installed highway-env is verified for it, unless `stock_sim`.
    """
    base = default_config(env_id)
    extra = check_env_config(env_id, env_config or {})
    sim_hz = int(extra.get("simulation_frequency", base["simulation_frequency"]))
    policy_hz = int(policy_frequency or extra.get("policy_frequency") or sim_hz)
    if policy_hz <= 0 or sim_hz <= 0 or sim_hz % policy_hz:
        raise UsageError(f"policy frequency {policy_hz} Hz must divide {env_id}'s simulation "
                         f"frequency {sim_hz} Hz")
    config = {**extra, **controller_config(policy_hz, env_id)}
    if density is not None:
        if not (density > 0 and math.isfinite(density)):
            raise UsageError(f"--density {density!r} must be a finite number > 0")
        if "vehicles_density" not in base:
            raise UsageError(f"{env_id} has no vehicles_density; drop --density for it")
        config["vehicles_density"] = float(density)
    if duration_s is not None:
        config["duration"] = duration_s
    if vehicles_count is not None:
        config["vehicles_count"] = vehicles_count
    if render:
        use_offscreen_video_driver()
    fast = not stock_sim and fast_road_verified()
    return _env_subclass(env_id, fast)(config=config, render_mode="rgb_array" if render else None)


def fast_road_verified() -> bool:
    """Whether the installed highway-env is a release `fast_road` was verified on."""
    from importlib.metadata import version

    from apf_highway.fast_road import VERIFIED_VERSIONS

    return version("highway-env") in VERIFIED_VERSIONS


@functools.cache
def _env_subclass(env_id: str, fast_sim: bool) -> type:
    """`env_id`'s class without rewards, with highway-env's IDM constants as defined at every
    reset (`restore_idm_constants`), and with `fast_road.FastRoad` after every reset and
    `fast_observation.FastKinematicObservation` whenever the spaces are defined when
    `fast_sim`. Rewards: merge-v0 and roundabout-v0 (highway-env 1.12.1) compute theirs with
    `action in [0, 2]`, which raises for a continuous action array; no driver here uses rewards,
    so every env reports 0."""
    base = _env_class(env_id)

    def _rewards(self, action) -> dict:
        return {}

    def _reward(self, action) -> float:
        return 0.0

    members = {"_rewards": _rewards, "_reward": _reward}
    if "_spawn_vehicle" in vars(base) and "step" in vars(base):
        members.update(_spawning_at_own_rate(base))
    if base.__name__ == "TwoWayEnv":
        members.update(_is_truncated=_truncated_at_duration_or_road_end,
                       PERCEPTION_DISTANCE=TWO_WAY_PERCEPTION_M)
    if base.__name__ == "RoundaboutEnv":
        def _is_truncated(self) -> bool:
            return base._is_truncated(self) or _at_network_end(self.road.network, self.vehicle)

        members["_is_truncated"] = _is_truncated
    def _reset(self) -> None:
        restore_idm_constants()
        base._reset(self)
        if fast_sim:
            fast_road.accelerate(self.road)

    members["_reset"] = _reset
    if fast_sim:
        from apf_highway import fast_observation, fast_road

        def define_spaces(self) -> None:
            base.define_spaces(self)
            fast_observation.accelerate(self.observation_type)

        members["define_spaces"] = define_spaces
    name = f"{base.__name__}NoReward{'FastSim' if fast_sim else ''}"
    return type(name, (base,), members)


IDM_CONSTANTS = {name: getattr(IDMVehicle, name)
                 for name in ("DISTANCE_WANTED", "COMFORT_ACC_MAX", "COMFORT_ACC_MIN")}
"""highway-env's IDM constants as it defines them. intersection-v0 (highway-env 1.12.1,
`IntersectionEnv._make_vehicles`) sets these three on the class at every reset, so without
`restore_idm_constants` every env reset after it in the same process (a bench worker, the test
suite) drives cars with a 7 m jam distance and 6 / -3 m/s^2 comfort limits."""


def restore_idm_constants() -> None:
    """Put `IDM_CONSTANTS` back on highway-env's IDMVehicle (intersection-v0's own reset then
    sets its own again)."""
    for name, value in IDM_CONSTANTS.items():
        setattr(IDMVehicle, name, value)


def _spawning_at_own_rate(base: type) -> dict:
    """intersection-v0 (highway-env 1.12.1) tries to spawn a car at every `step`, so the traffic
    it makes grows with the policy frequency: at 15 Hz it would be 15 times its own (1 Hz
    default). These members keep highway-env's own rate: a step spawns only when it crosses a
    period of the env's default policy frequency; the cars placed at reset are untouched."""
    own_hz = float(base.default_config()["policy_frequency"])

    def step(self, action):
        before = self.time
        self._spawn_this_step = math.floor(before * own_hz + 1e-9) != math.floor(
            (before + 1.0 / self.config["policy_frequency"]) * own_hz + 1e-9)
        try:
            return base.step(self, action)
        finally:
            self._spawn_this_step = None

    def _spawn_vehicle(self, *args, **kwargs):
        if getattr(self, "_spawn_this_step", None) is False:
            return None
        return base._spawn_vehicle(self, *args, **kwargs)

    return {"step": step, "_spawn_vehicle": _spawn_vehicle}


def _truncated_at_duration_or_road_end(self) -> bool:
    """two-way-v0 (highway-env 1.12.1) never truncates and has no `duration`, and its road is
    800 m long: the episode ends at `duration` when given (`make_env`'s duration_s), else after
    `TWO_WAY_DURATION_S`, or when the ego comes within `ROAD_END_MARGIN_M` of its road's end."""
    ego = self.vehicle
    lane = self.road.network.get_lane(ego.lane_index)
    s = lane.local_coordinates(ego.position)[0]
    along = math.cos(ego.heading - lane.heading_at(s)) > 0  # else a lane of the other way
    left = lane.length - s if along else s
    duration = self.config.get("duration", TWO_WAY_DURATION_S)
    return self.time >= duration or left <= ROAD_END_MARGIN_M


def _at_network_end(network, vehicle) -> bool:
    """Whether `vehicle` is within `ROAD_END_MARGIN_M` of the end of a lane that the network
    does not continue: roundabout-v0's exit roads end 128 m past the ring, which a 25 s
    episode reaches; highway-env ends its episode only at `duration`, and past a lane's end a
    car is off the road."""
    lane_index = vehicle.lane_index
    if lane_index is None or lane_index[1] in network.graph:
        return False
    lane = network.get_lane(lane_index)
    return lane.length - lane.local_coordinates(vehicle.position)[0] <= ROAD_END_MARGIN_M


def simulation_frequency(env_id: str) -> int:
    """Simulation frequency of `env_id` [Hz]: the policy and video frame rate by default."""
    return int(default_config(env_id)["simulation_frequency"])


OWN_SETUPS = {"ExitEnv": {"route_to": "exit"}, "TwoWayEnv": {"lane_change": False}}
"""highway-env's own set-up of the reference driver by env class, beyond a destination: the
node to route to (exit-v0's exit road), whether it changes lanes (two-way-v0's own cars do not)."""


class IDMReference:
    """highway-env's IDMVehicle (IDM + MOBIL) drives the ego from the same start state.

    The action returned is ignored by the IDM vehicle. On an env with a destination
    (`route.destination`: roundabout-v0, intersection-v0) or a set-up of its own
    (`OWN_SETUPS`: exit-v0, two-way-v0) it gets highway-env's own set-up for that env's ego: the
    route to the destination (exit-v0: to its exit), no lane changes where the env's own cars
    make none (two-way-v0: it never overtakes), and the target speed of the env's own action
    nearest the ego's start speed (`own_target_speed`: 8 m/s on roundabout-v0, 9 m/s on
    intersection-v0, 24 m/s on exit-v0, the start speed of 30 m/s on two-way-v0). Elsewhere its
    target speed is the controller's desired speed (`target_speed_mps`), so both drivers pursue
    the same goal.
    """

    name = "idm-mobil"

    def __init__(self, target_speed_mps: float) -> None:
        self.target_speed_mps = target_speed_mps
        self.last = None

    def reset(self, env) -> None:
        core = env.unwrapped
        old = core.vehicle
        setup = next((OWN_SETUPS[c.__name__] for c in type(core).__mro__
                      if c.__name__ in OWN_SETUPS), {})
        goal = route.destination(core) or setup.get("route_to")
        own = goal is not None or bool(setup)
        target = own_target_speed(core, old.speed) if own else self.target_speed_mps
        ego = IDMVehicle(core.road, old.position, heading=old.heading, speed=old.speed,
                         target_speed=target,
                         enable_lane_change=setup.get("lane_change", True))
        if goal is not None:
            ego.plan_route_to(goal)
        core.road.vehicles[core.road.vehicles.index(old)] = ego
        core.controlled_vehicles[0] = ego
        self.size = core.action_type.space().shape[0]

    def act(self, obs) -> np.ndarray:
        return np.zeros(self.size, dtype=np.float32)


def own_target_speed(core, speed_mps: float) -> float:
    """The target speed highway-env gives its own ego at the start: of the env's default
    action's `target_speeds`, the one nearest `speed_mps` [m/s] (its MDPVehicle's choice);
    `speed_mps` itself when the default action has none."""
    speeds = type(core).default_config().get("action", {}).get("target_speeds")
    if not speeds:
        return float(speed_mps)
    return float(min(speeds, key=lambda v: abs(v - speed_mps)))


def staged_scene(env_id: str, ego: tuple[int, float, float],
                 cars: list[tuple[int, float, float]], cut_in: dict | None = None,
                 duration_s: float = 15.0, render: bool = False):
    """A hand-built scene for behaviour checks on a straight road (highway, exit-v0, two-way-v0):
    (env, first observation). The env's own cars are removed.

    ego: (lane id, s [m], speed [m/s]); cars: (lane, s, speed) of IDM cars that keep their
    lane and speed, lane an id of the first road or a full lane index (two-way-v0's oncoming
    lane ("b", "a", 0)); cut_in: {car position in `cars`: target lane id} for cars that change
    lane.
    """
    env = make_env(env_id, duration_s=duration_s, vehicles_count=0, render=render)
    env.reset(seed=0)
    core = env.unwrapped
    road = core.road
    road.vehicles = [core.vehicle]  # two-way-v0 places its own cars whatever the count
    (start, end) = next((a, b) for a, tos in road.network.graph.items() for b in tos)

    def lane(i):
        return road.network.get_lane(i if isinstance(i, tuple) else (start, end, i))

    lane_id, s, speed = ego
    _place(core.vehicle, lane(lane_id), s, speed)
    for k, (lane_id, s, speed) in enumerate(cars):
        car = IDMVehicle(road, lane(lane_id).position(s, 0.0), lane(lane_id).heading_at(s), speed,
                         target_speed=speed, enable_lane_change=False)
        if cut_in and k in cut_in:
            car.target_lane_index = (start, end, cut_in[k])
        road.vehicles.append(car)
    return env, core.observation_type.observe()


def staged_route_scene(env_id: str, ego: tuple[tuple, float, float],
                       cars: list[tuple], env_config: dict | None = None,
                       render: bool = False):
    """A hand-built scene on an env with a destination (roundabout-v0, intersection-v0):
    (env, first observation). The env's own cars are removed (intersection-v0 spawns none).

    ego: (lane index, s [m], speed [m/s]); cars: (lane index, s, speed, destination node) of IDM
    cars that follow highway-env's route to their destination at that speed; a destination of
    None makes the car a wreck (crashed: it stands, as highway-env's crashed cars do), and a
    fifth item, if any, puts the car that far across its lane's centre [m].
    """
    config = dict(env_config or {})
    if env_id == "intersection-v0":
        config.setdefault("spawn_probability", 0.0)
    env = make_env(env_id, env_config=config, render=render)
    env.reset(seed=0)
    core = env.unwrapped
    road = core.road
    road.vehicles = [core.vehicle]
    lane_index, s, speed = ego
    _place(core.vehicle, road.network.get_lane(lane_index), s, speed)
    for lane_index, s, speed, goal, *across in cars:
        lane = road.network.get_lane(lane_index)
        car = IDMVehicle(road, lane.position(s, across[0] if across else 0.0),
                         lane.heading_at(s), speed, target_speed=speed)
        if goal is None:
            car.crashed = True
        else:
            car.plan_route_to(goal)
        road.vehicles.append(car)
    return env, core.observation_type.observe()


def _place(vehicle, lane, s: float, speed: float) -> None:
    """Put a vehicle on a lane's centre at arc length s [m], along the lane, at speed [m/s]."""
    vehicle.position = lane.position(s, 0.0)
    vehicle.heading = lane.heading_at(s)
    vehicle.speed = speed
    vehicle.on_state_update()
