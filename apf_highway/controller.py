"""The APF highway controller: lane-space forces -> continuous [throttle, steering].

Every shape runs through the same code; only `shape` changes the obstacle field. Each step:

1. perception (`scene`): ego and neighbours in the ego lane's (s, d) frame;
2. obstacle fields (`fields`): eta and grad eta of every obstacle at the ego and at each
   candidate lane centre beside it;
3. lane selection (`lane_selection`): the lane to drive in, from free speed and lane potential;
4. longitudinal: desired-speed term + obstacle braking k_long * phi(eta) for cars in the ego's
   path (by depth in the field, not by the gradient's length, so a needle-shaped ellipse brakes as
   hard as a round one; the desired speed is capped by the lane's speed limit), then the braking
   authority: once stopping short of a car in the path needs more than `brake_engage_mps2`, the
   ego brakes at least c^2 / (2 gap) (closing speed c);
5. lateral: lane attraction to the target lane + the obstacles' lateral force, which may shift
   the reference inside the lane by at most `road.max_in_lane_offset_m` (leaving a lane is a lane
   decision, never a push), + road-edge barrier -> lateral speed -> heading reference ->
   steering through the kinematic bicycle model, with steering and steering-rate limits.

Steps 2-5 are one compiled (numba) function, `step.control_step`; on straight roads step 1 joins
it (`step.straight_step`), so a policy step is one call into compiled code. On an env with a
destination the ego drives a route instead (`route`, `step.route_step`): each car's field is
evaluated on the path ahead, where the car is and where it will be when the ego gets there, and
the cars whose field covers it ask the ego to hold short of the conflict; it keeps the route's
lane and stops before the road's end. With `routes.commit` a gap acceptance (`commit`) may
commit the ego to a gap first and show the step only the cars it must still not touch.
(Written with numpy calls, the same maths cost ~400 us a step, numpy's per-call overhead far
above the work.)
`APFController` is the Python face: the episode's config and state records, the road network,
the action layout, and the step's `Decision` for videos.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np

from apf_highway import fields, route, step
from apf_highway.commit import GapAcceptance, committed_k_speed
from apf_highway.errors import UsageError
from apf_highway.params import FieldParams, Params
from apf_highway.scene import (
    FEATURES,
    MIN_OBSERVED_VEHICLES,
    LaneTracker,
    ObservationError,
    Scene,
    build_scene,
    straight_scene,
)


class NonFiniteActionError(UsageError):
    """The controller computed a non-finite command: its parameters are too extreme for the
    maths (bad input, so the CLI exits 2)."""


class Decision:
    """What the controller computed at one step, for videos and debugging: the commands, and on
    demand the scene and each obstacle's field (rebuilt from the observation when first asked
    for; the policy step itself does not build them on straight roads)."""

    def __init__(self, accel_mps2: float, steering_rad: float, target_lane: int, shape: str,
                 field: FieldParams, scene: Scene | Callable[[], Scene]) -> None:
        self.accel_mps2, self.steering_rad, self.target_lane = accel_mps2, steering_rad, target_lane
        self.shape, self.field = shape, field
        self._scene = scene

    @functools.cached_property
    def scene(self) -> Scene:
        """The ego and its neighbours in the ego lane's frame."""
        return self._scene if isinstance(self._scene, Scene) else self._scene()

    @functools.cached_property
    def _field_terms(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        sc = self.scene
        return step.obstacle_terms(fields.SHAPE_CODES[self.shape], sc.ego_sd[0], sc.ego_sd[1],
                                   sc.lane_d, sc.ego_v, sc.obs_sd, sc.obs_v, self.field.values)

    @property
    def eta(self) -> np.ndarray:
        """(n,) each obstacle's field value at the ego."""
        return self._field_terms[0]

    @property
    def force_sd(self) -> np.ndarray:
        """(2,) total obstacle force at the ego, lane frame (s, d)."""
        return self._field_terms[1]

    @functools.cached_property
    def geometry(self) -> fields.Geometry:
        """The obstacles' field geometry."""
        return fields.geometry(self.shape, self.scene.obs_v, self.scene.ego_v, self.field)


class APFController:
    """APF driver for highway-env with one of the obstacle shapes in `fields.SHAPES`.

    Policy interface: `reset(env)` once per episode, then `act(obs) -> action` each policy step.
    The env must have the observation and action of `highway.controller_config()`.
    """

    def __init__(self, shape: str, params: Params | None = None) -> None:
        if shape not in fields.SHAPES:
            raise ValueError(f"unknown shape {shape!r}; valid: {', '.join(fields.SHAPES)}")
        self.shape = shape
        self.params = params or Params()
        self._records = tuple(getattr(self.params, section).record
                              for section in ("field", "road", "controller"))
        committed_road = self._records[1].copy()  # a committed ego's speed loop
        committed_road["k_speed"] = committed_k_speed(self.params)
        self._committed_records = (self._records[0], committed_road, self._records[2])
        # The episode's constants and state; `reset` reads the policy period and ego length.
        self.config = step.initial_config(fields.SHAPE_CODES[shape], 1.0, 5.0)
        self.state = step.initial_state()
        self.tracker: LaneTracker | None = None
        self.route: route.Route | None = None
        self.gap_acceptance: GapAcceptance | None = None  # routes.commit, a crossed route
        self._last: Decision | tuple | None = None

    @property
    def name(self) -> str:
        """The shape's name, as tables name the driver."""
        return self.shape

    def env_config(self, env_id: str) -> dict:
        """The observation and action it needs on `env_id` (`highway.controller_config`)."""
        from apf_highway.highway import controller_config

        return controller_config(env_id=env_id)

    def reset(self, env) -> None:
        """Read the road, the policy period and the action layout of a freshly reset env."""
        core = env.unwrapped
        check_observation_config(core.config["observation"])
        action = core.action_type
        if type(action).__name__ != "ContinuousAction":
            raise ObservationError(
                f"the controller needs ContinuousAction, got {type(action).__name__}; "
                f"{HOW_TO_CONFIGURE}")
        self.tracker = LaneTracker(core.road.network, route.goal_lane(core))
        self.route = route.plan(core)
        self.gap_acceptance = (GapAcceptance(core.road.network, self.route, self.params,
                                             float(core.vehicle.LENGTH),
                                             1.0 / core.config["policy_frequency"])
                               if self.route is not None and self.params.routes.commit else None)
        if self.gap_acceptance is not None and not self.gap_acceptance.crossed:
            self.gap_acceptance = None  # no other road's lane crosses the route: no gap
        self.longitudinal, self.lateral = action.longitudinal, action.lateral
        self.accel_range = action.acceleration_range
        self.steer_range = action.steering_range
        self.config = step.initial_config(fields.SHAPE_CODES[self.shape],
                                          1.0 / core.config["policy_frequency"],
                                          float(core.vehicle.LENGTH))
        self.state = step.initial_state()
        self._last = None

    @property
    def t(self) -> float:
        """Time since the episode's start [s]."""
        return float(self.state[0]["t_s"])

    @property
    def dt(self) -> float:
        """Policy period [s]."""
        return float(self.config[0]["dt_s"])

    def act(self, obs: np.ndarray) -> np.ndarray:
        """One policy step: observation -> normalised action in [-1, 1].

        On a route (an env with a destination, `route.plan`) the step is one compiled call
        (`step.route_step`). Otherwise, on a straight road the ego was already on, it is one
        compiled call too (`step.straight_step`). After either, the `Decision` (`last`) is only
        made when asked for; on a new road or a curved one the scene is built in Python and
        `decide` runs.
        """
        if self.tracker is None:
            raise RuntimeError("APFController.act() before reset(env): call reset with the "
                               "freshly reset env first")
        obs = np.ascontiguousarray(obs, dtype=np.float64)
        readable = obs.ndim == 2 and obs.shape[1] == len(FEATURES)
        if self.route is not None:
            accel, steering = self._route_act(obs, readable)
        else:
            accel, steering = self._lane_act(obs, readable)
        if not (math.isfinite(accel) and math.isfinite(steering)):
            raise NonFiniteActionError(
                f"{self.shape} computed a non-finite command (acceleration {accel}, steering "
                f"{steering}) at t = {self.t:.2f} s; a parameter is too extreme for the maths")
        # highway-env's [-1, 1] action scale (the inverse of its utils.lmap), clipped
        (a_lo, a_hi), (s_lo, s_hi) = self.accel_range, self.steer_range
        accel = min(max(2.0 * (accel - a_lo) / (a_hi - a_lo) - 1.0, -1.0), 1.0)
        steering = min(max(2.0 * (steering - s_lo) / (s_hi - s_lo) - 1.0, -1.0), 1.0)
        if self.longitudinal and self.lateral:
            return np.array((accel, steering), dtype=np.float32)
        return np.array((steering,) if self.lateral else (accel,), dtype=np.float32)

    def _route_act(self, obs: np.ndarray, readable: bool) -> tuple[float, float]:
        result = None
        if readable:
            records = self._records
            if self.gap_acceptance is not None:
                obs = self.gap_acceptance.observe(obs, math.isfinite(self.conflict_m))
                if self.gap_acceptance.committed:
                    records = self._committed_records
            result = step.StepResult._make(step.route_step(obs, self.route.table, self.config,
                                                           self.state, *records))
        if result is None or result.lane < 0:
            build_scene(obs, self.tracker)  # raises the error naming what is wrong
        self._last = (result, obs, None)
        return result.accel_mps2, result.steering_rad

    def _lane_act(self, obs: np.ndarray, readable: bool) -> tuple[float, float]:
        road = self.tracker.road_now
        result = None
        if road is not None and road.straight is not None and readable:
            result = step.StepResult._make(step.straight_step(obs, road.straight, road.roles,
                                                         self.config, self.state, *self._records))
        if result is not None and result.lane >= 0:
            self.tracker.stay_on(result.lane)
            self._last = (result, obs, road)
            return result.accel_mps2, result.steering_rad
        # a new road, a curved one, or an observation to check
        self._last = decision = self.decide(build_scene(obs, self.tracker, self._bound_for()))
        return decision.accel_mps2, decision.steering_rad

    def _bound_for(self) -> tuple | None:
        """The lane (highway-env index) the lane selector's target is, if a change is under way
        on the ego's road, else None."""
        road, target = self.tracker.road_now, int(self.state[0]["target"])
        if road is None or not 0 <= target < len(road.lanes) or road.lanes[target] == (
                self.tracker.index):
            return None
        return road.lanes[target]

    @property
    def conflict_m(self) -> float:
        """On a route: how far along the path the ego's centre may go before the nearest
        conflict (held short of it), at the last step [m] (inf for none)."""
        return float(self.state[0]["conflict_m"])

    @property
    def last(self) -> Decision | None:
        """The last step's `Decision` (None before the first step)."""
        if isinstance(self._last, tuple):  # made now, from what the compiled step returned
            result, obs, road = self._last
            scene = (functools.partial(build_scene, obs, self.tracker) if road is None else
                     functools.partial(straight_scene, obs, road, result.lane))
            self._last = Decision(result.accel_mps2, result.steering_rad, result.target,
                                  self.shape, self.params.field, scene)
        return self._last

    def decide(self, scene: Scene) -> Decision:
        """One policy step for a scene built in Python (curved roads): commands and the
        advanced episode state."""
        result = step.control_step(lane_scene(scene, self.params.steering.tau_pursuit_s),
                                   self.config, self.state, *self._records)
        return Decision(result.accel_mps2, result.steering_rad, result.target, self.shape,
                        self.params.field, scene)


def lane_scene(scene: Scene, tau_pursuit_s: float) -> step.LaneScene:
    """What the compiled step reads of a `Scene`; the lane's heading is taken `tau_pursuit_s`
    [s] ahead at the ego's speed."""
    s_ahead = scene.ego_sd[0] + max(scene.speed, step.MIN_STEER_SPEED_MPS) * tau_pursuit_s
    return step.LaneScene(
        scene.ego_sd, scene.ego_v, scene.obs_sd, scene.obs_v, scene.lane_d, scene.current,
        scene.lane_width_m, scene.speed_limit_mps, scene.heading, scene.lane.heading_at(s_ahead),
        scene.speed, scene.lane_roles, float(scene.lane.length - scene.ego_sd[0]))


HOW_TO_CONFIGURE = ("merge apf_highway.highway.controller_config() into the env's config, or "
                    "use apf_highway.highway.make_env")


def check_observation_config(config: dict) -> None:
    """Refuse observations the controller would misread (normalised, absolute, other features,
    too few vehicles)."""
    if config.get("type") != "Kinematics":
        raise ObservationError(f"the controller needs a Kinematics observation, got "
                               f"{config.get('type')!r}; {HOW_TO_CONFIGURE}")
    if tuple(config.get("features", ())) != FEATURES:
        raise ObservationError(f"the controller needs features {list(FEATURES)}, got "
                               f"{config.get('features')}; {HOW_TO_CONFIGURE}")
    if config.get("normalize", True) or config.get("absolute", False):
        raise ObservationError(
            "the controller needs an unnormalised, ego-relative Kinematics observation "
            "(normalize=False, absolute=False: highway-env clips normalised positions, which "
            f"loses the ego's position); {HOW_TO_CONFIGURE}")
    if config.get("vehicles_count", 5) < MIN_OBSERVED_VEHICLES:
        raise ObservationError(
            f"the controller needs at least {MIN_OBSERVED_VEHICLES} observed vehicles, got "
            f"{config.get('vehicles_count', 5)}; {HOW_TO_CONFIGURE}")
