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
from dataclasses import dataclass

import gymnasium as gym
import highway_env  # noqa: F401  (registers the envs)
import numpy as np
from highway_env.vehicle.behavior import IDMVehicle

from apf_highway import envs, route
from apf_highway.errors import UsageError
from apf_highway.scene import FEATURES

ROAD_END_MARGIN_M = 10.0
"""two-way-v0's episode ends when the ego is this close to its road's end, roundabout-v0's when
it is this close to the end of an exit road [m]."""
TWO_WAY_PERCEPTION_M = 800.0
"""two-way-v0's observation range [m]: its whole road. highway-env observes cars within 200 m
(`PERCEPTION_DISTANCE`), 4 s at the 50 m/s an oncoming car closes at, too short to judge an
overtake that takes 7-10 s; the controller needs to see the oncoming car first."""
NO_DURATION_S = 40.0
"""The episode length [s] of the envs that highway-env never ends by time, when no `duration` is
given: two-way-v0 and the merge envs (their configs have none; 40 s is highway-v0's own). A
merge episode otherwise ends only past the ramp, so an ego that stops never ends it."""
OBSERVED_VEHICLES = 15
ACCELERATION_RANGE_MPS2 = (-IDMVehicle.ACC_MAX, IDMVehicle.ACC_MAX)
"""The ego's ContinuousAction range [m/s^2]: highway-env's own IDM cars' limit (6), where the
action's default is 5, so that the ego can brake as hard as the car ahead of it
(`following.b_emergency_mps2`); the controller's own limits (a_max 3, b_max 5) are inside it."""


def default_config(env_id: str) -> dict:
    """highway-env's default config of `env_id`; UsageError for an unknown or refused id
    (`envs.check_env`)."""
    envs.check_env(env_id)
    return envs.env_class(env_id).default_config()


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
    freezes the world otherwise): UsageError when it is not a positive integer, or, with
    `env_id`, does not divide that env's default simulation frequency."""
    if policy_frequency is not None:
        if isinstance(policy_frequency, bool) or not isinstance(policy_frequency, int | np.integer
                                                                ) or policy_frequency < 1:
            raise UsageError(f"policy_frequency={policy_frequency!r} must be an integer >= 1 "
                             "[Hz]")
        if env_id is not None:
            sim_hz = simulation_frequency(env_id)
            if sim_hz % policy_frequency:
                raise UsageError(f"policy_frequency={policy_frequency!r} must divide "
                                 f"{env_id}'s simulation frequency {sim_hz} Hz (highway-env "
                                 "silently slows or freezes the world otherwise)")
    action = {"type": "ContinuousAction", "acceleration_range": list(ACCELERATION_RANGE_MPS2)}
    if env_id is not None and envs.is_a(env_id, "RacetrackEnv"):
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
    except (tomllib.TOMLDecodeError, RecursionError):
        return str(text)


@dataclass(frozen=True)
class ConfigRange:
    """What a numeric highway-env config key may be: an integer or any finite number, within
    lo (excluded when strict) and hi."""

    integer: bool = False
    lo: float | None = None
    hi: float | None = None
    strict: bool = False

    def text(self) -> str:
        parts = ["an integer" if self.integer else "a number"]
        if self.lo is not None:
            parts.append(f"{'>' if self.strict else '>='} {self.lo:g}")
        if self.hi is not None:
            parts.append(f"<= {self.hi:g}")
        return " ".join(parts[:1]) + (" " + " and ".join(parts[1:]) if parts[1:] else "")

    def admits(self, value) -> bool:
        if isinstance(value, bool) or not isinstance(value, int if self.integer else int | float):
            return False
        low = self.lo is None or (value > self.lo if self.strict else value >= self.lo)
        return low and (self.hi is None or value <= self.hi)


CONFIG_RANGES = {
    "lanes_count": ConfigRange(integer=True, lo=1),
    "vehicles_count": ConfigRange(integer=True, lo=0),
    "initial_vehicle_count": ConfigRange(integer=True, lo=0),
    "controlled_vehicles": ConfigRange(integer=True, lo=1, hi=1),
    "initial_lane_id": ConfigRange(integer=True, lo=0),
    "policy_frequency": ConfigRange(integer=True, lo=1),
    "simulation_frequency": ConfigRange(integer=True, lo=1),
    "screen_width": ConfigRange(integer=True, lo=1),
    "screen_height": ConfigRange(integer=True, lo=1),
    "duration": ConfigRange(lo=0, strict=True),
    "vehicles_density": ConfigRange(lo=0, strict=True),
    "ego_spacing": ConfigRange(lo=0, strict=True),
    "spawn_probability": ConfigRange(lo=0, hi=1),
    "scaling": ConfigRange(lo=0, strict=True),
}
"""The numeric config keys of the supported envs whose values the env cannot build outside a
range (every other numeric key: any finite number). controlled_vehicles: the controller drives
one ego."""
ENV_CONFIG_RANGES = {
    "ExitEnv": {"lanes_count": ConfigRange(integer=True, lo=2)},
    "MultiAgentIntersectionEnv": {"controlled_vehicles": ConfigRange(integer=True, lo=1, hi=4)},
    "RoundaboutEnv": {"incoming_vehicle_destination": ConfigRange(integer=True, lo=0, hi=2)},
}
"""Ranges of one env class's own (and its subclasses'): exit-v0 spawns its cars on every lane
but the exit's (1 lane: no lane to spawn on), the multi-agent intersection places its
controlled cars one per arm, roundabout-v0 picks the incoming car's exit from a list of 3."""


def check_env_config(env_id: str, env_config: dict) -> dict:
    """`env_config` checked against `env_id`'s own `default_config()`: known keys only (with a
    suggestion), none the controller depends on (`PROTECTED_KEYS`), each value of the default's
    type and within the range the env can build (`CONFIG_RANGES`, `ENV_CONFIG_RANGES`; a list as
    long as its default), `initial_lane_id` below `lanes_count`, the policy frequency dividing
    the simulation frequency, `other_vehicles_type` a class that imports; UsageError (one line
    naming the key, the value and what is allowed) otherwise. Returns it with CLI strings read
    as values (`parse_env_value`)."""
    base = default_config(env_id)
    ranges = dict(CONFIG_RANGES)
    for name, own in ENV_CONFIG_RANGES.items():
        if envs.is_a(env_id, name):
            ranges.update(own)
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
        where = f"{env_id} config {key}={value!r}"
        if not _same_kind(value, default):
            raise UsageError(f"{where} must be like its default {default!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise UsageError(f"{where} is not finite")
        if key in ranges and value is not None and not ranges[key].admits(value):
            raise UsageError(f"{where} is not allowed; allowed: {ranges[key].text()}")
        if isinstance(default, list) and len(value) != len(default):
            raise UsageError(f"{where} must have {len(default)} items, as its default "
                             f"{default!r}")
        out[key] = value
    _check_relations(env_id, {**base, **out}, out)
    return out


def _check_relations(env_id: str, config: dict, given: dict) -> None:
    """The checks between keys of `check_env_config` on the merged config."""
    lane_id, lanes = config.get("initial_lane_id"), config.get("lanes_count")
    if lane_id is not None and lanes is not None and lane_id >= lanes:
        raise UsageError(f"{env_id} config initial_lane_id={lane_id!r} is out of range; "
                         f"allowed: 0 to {lanes - 1} (lanes_count={lanes})")
    policy_hz, sim_hz = config["policy_frequency"], config["simulation_frequency"]
    if ("policy_frequency" in given or "simulation_frequency" in given) and sim_hz % policy_hz:
        raise UsageError(f"{env_id} config policy_frequency={policy_hz!r} must divide "
                         f"simulation_frequency={sim_hz!r} (highway-env silently slows or "
                         "freezes the world otherwise)")
    if "other_vehicles_type" in given:
        from highway_env import utils

        try:
            utils.class_from_path(given["other_vehicles_type"])
        except (ImportError, AttributeError, ValueError):
            raise UsageError(f"{env_id} config other_vehicles_type="
                             f"{given['other_vehicles_type']!r} names no class that imports "
                             "(e.g. 'highway_env.vehicle.behavior.IDMVehicle')") from None


def _same_kind(value, default) -> bool:
    if default is None:
        return True
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(value, bool) and isinstance(default, bool)
    if isinstance(default, int | float):
        return isinstance(value, int | float)
    if isinstance(default, list) and isinstance(value, list):
        return all(_same_kind(v, d) for v, d in zip(value, default, strict=False))
    return isinstance(value, type(default))


def use_offscreen_video_driver() -> None:
    """The one place that decides SDL's video driver: offscreen when unset, empty or 'dummy'
    (with 'dummy', highway-env 1.12.1 draws every frame black); any other choice is the user's."""
    if os.environ.get("SDL_VIDEODRIVER", "") in ("", "dummy"):
        os.environ["SDL_VIDEODRIVER"] = "offscreen"


def make_env(env_id: str, density: float | None = None, render: bool = False,
             policy_frequency: int | None = None, duration_s: float | None = None,
             vehicles_count: int | None = None, env_config: dict | None = None,
             stock_sim: bool = False, driver_config: dict | None = None) -> gym.Env:
    """An env whose observation and action suit `APFController` (`controller_config`).

    Policy frequency: `policy_frequency`, else the env config's, else the driver's, else the
    simulation frequency; `render_mode="rgb_array"` when
    `render`; density -> vehicles_density; env_config: further highway-env config keys
    (`check_env_config`); driver_config: the observation and action a driver asks for
    (`Driver.env_config`; default `controller_config`'s); the road is `fast_road.FastRoad` (the
    same results, faster) where the installed highway-env is verified for it, unless
    `stock_sim`.
    """
    base = default_config(env_id)
    extra = check_env_config(env_id, env_config or {})
    own = controller_config(env_id=env_id) if driver_config is None else driver_config
    sim_hz = int(extra.get("simulation_frequency", base["simulation_frequency"]))
    policy_hz = int(policy_frequency or extra.get("policy_frequency")
                    or own.get("policy_frequency") or sim_hz)
    if policy_hz <= 0 or sim_hz <= 0 or sim_hz % policy_hz:
        raise UsageError(f"policy frequency {policy_hz} Hz must divide {env_id}'s simulation "
                         f"frequency {sim_hz} Hz")
    config = {**extra, **own, "policy_frequency": policy_hz}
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
    base = envs.env_class(env_id)

    def _rewards(self, action) -> dict:
        return {}

    def _reward(self, action) -> float:
        return 0.0

    members = {"_rewards": _rewards, "_reward": _reward}
    spawner = next((c for c in base.__mro__ if "_spawn_vehicle" in vars(c)), None)
    if spawner is not None and "step" in vars(spawner):  # intersection-v0 and its variants
        members.update(_spawning_at_own_rate(base))
    kinds = {c.__name__ for c in base.__mro__}
    if "TwoWayEnv" in kinds:
        members.update(_is_truncated=_truncated_at_duration_or_road_end,
                       PERCEPTION_DISTANCE=TWO_WAY_PERCEPTION_M)
    elif "duration" not in base.default_config():  # the merge envs
        def _is_truncated(self) -> bool:
            return base._is_truncated(self) or _past_duration(self)

        members["_is_truncated"] = _is_truncated
    if "RoundaboutEnv" in kinds:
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


def _past_duration(self) -> bool:
    """An env without a `duration` of its own is past `duration` when given (`make_env`'s
    duration_s), else past `NO_DURATION_S`."""
    return self.time >= self.config.get("duration", NO_DURATION_S)


def _truncated_at_duration_or_road_end(self) -> bool:
    """two-way-v0 (highway-env 1.12.1) never truncates and has no `duration`, and its road is
    800 m long: the episode ends at `_past_duration`, or when the ego comes within
    `ROAD_END_MARGIN_M` of its road's end."""
    ego = self.vehicle
    lane = self.road.network.get_lane(ego.lane_index)
    s = lane.local_coordinates(ego.position)[0]
    along = math.cos(ego.heading - lane.heading_at(s)) > 0  # else a lane of the other way
    left = lane.length - s if along else s
    return _past_duration(self) or left <= ROAD_END_MARGIN_M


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

    def env_config(self, env_id: str) -> dict:
        """The APF's observation and action (`controller_config`): the IDM car ignores both,
        and so the traffic is the same as the APF's."""
        return controller_config(env_id=env_id)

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
        mine = next(i for i, v in enumerate(core.controlled_vehicles) if v is old)
        core.controlled_vehicles[mine] = ego  # the ego of a multi-ego env's view is not 0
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
    if envs.is_a(env_id, "IntersectionEnv"):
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
