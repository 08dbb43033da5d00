"""The APF highway controller: lane-space forces -> continuous [throttle, steering].

Every shape runs through the same code; only `shape` changes the obstacle field. Each step:

1. perception (`scene.build_scene`): ego and neighbours in the ego lane's (s, d) frame;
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

Steps 2-5 run as one compiled (numba) function, `control_step`, built from the compiled pieces
of `fields`, `lane_selection` and `road_terms`; on straight roads step 1 joins it
(`straight_step`), so a policy step is one call into compiled code. (Written with numpy calls, the
same maths cost ~400 us a step in an episode, numpy's per-call overhead far above the work.)
`APFController` is the Python face: episode state, the road network, the action layout, and the
step's `Decision` for videos.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numba
import numpy as np
from numba import njit

from apf_highway import fields
from apf_highway.fields import obstacle_terms
from apf_highway.lane_frame import wrap_to_pi
from apf_highway.lane_selection import LaneSelector, neighbours, select_lane
from apf_highway.params import FieldParams, Params
from apf_highway.road_terms import desired_speed, edge_barrier, lane_attraction
from apf_highway.scene import (
    DIR_X,
    DIR_Y,
    FEATURES,
    SPEED_LIMIT,
    WIDTH,
    LaneTracker,
    ObservationError,
    Scene,
    build_scene,
    perceive_straight,
    straight_scene,
)

MAX_HEADING_OFFSET_RAD = math.pi / 4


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
        return obstacle_terms(fields.SHAPE_CODES[self.shape], sc.ego_sd[0], sc.ego_sd[1],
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
    """

    def __init__(self, shape: str, params: Params | None = None) -> None:
        if shape not in fields.SHAPES:
            raise ValueError(f"unknown shape {shape!r}; valid: {', '.join(fields.SHAPES)}")
        self.shape = shape
        self.params = params or Params()
        self._shape_code = fields.SHAPE_CODES[shape]
        self._records = tuple(getattr(self.params, section).record
                              for section in ("field", "road", "controller"))
        self._tau_pursuit_s = self.params.controller.tau_pursuit_s
        self._straight_step = straight_step
        self.selector = LaneSelector(self.params.controller, self.params.field)
        self._last: Decision | tuple | None = None

    def __getstate__(self) -> dict:
        """Picklable: the compiled entry point is not, so a copy starts from the dispatcher."""
        return {**self.__dict__, "_straight_step": straight_step}

    def reset(self, env) -> None:
        """Read the road, the policy period and the action layout of a freshly reset env."""
        core = env.unwrapped
        check_observation_config(core.config["observation"])
        action = core.action_type
        if type(action).__name__ != "ContinuousAction":
            raise ObservationError(f"the controller needs ContinuousAction, got "
                                   f"{type(action).__name__}")
        self.tracker = LaneTracker(core.road.network)
        self.dt = 1.0 / core.config["policy_frequency"]
        self.longitudinal, self.lateral = action.longitudinal, action.lateral
        self.accel_range = action.acceleration_range
        self.steer_range = action.steering_range
        self.vehicle_length = float(core.vehicle.LENGTH)
        self.t = 0.0
        self.steering = 0.0
        self.selector.reset()
        self._last = None

    def act(self, obs: np.ndarray) -> np.ndarray:
        """One policy step: observation -> normalised action in [-1, 1].

        On a straight road the ego was already on, the whole step is one compiled call
        (`straight_step`), and its `Decision` (`last`) is only made when asked for; otherwise the
        scene is built in Python and `decide` runs.
        """
        obs = np.ascontiguousarray(obs, dtype=np.float64)
        road = self.tracker.road_now
        lane = -1
        if road is not None and road.straight is not None and obs.ndim == 2 and (
                obs.shape[1] == len(FEATURES)):
            args = (obs, road.straight, self._shape_code, self.t, self.dt, self.steering,
                    self.vehicle_length, self.selector.state, *self._records)
            lane, accel, steering, target = self._straight_step(*args)
            if self._straight_step is straight_step:  # compiled now: skip the dispatch from now on
                self._straight_step = entry_point(straight_step, args)
        if lane >= 0:
            self.tracker.stay_on(lane)
            self._last = (accel, steering, target, obs, road, lane)
        else:  # a new road, a curved one, or an observation to check
            self._last = decision = self.decide(build_scene(obs, self.tracker))
            accel, steering = decision.accel_mps2, decision.steering_rad
        self.steering = steering
        self.t += self.dt
        # highway-env's [-1, 1] action scale (the inverse of its utils.lmap), clipped
        (a_lo, a_hi), (s_lo, s_hi) = self.accel_range, self.steer_range
        accel = min(max(2.0 * (accel - a_lo) / (a_hi - a_lo) - 1.0, -1.0), 1.0)
        steering = min(max(2.0 * (steering - s_lo) / (s_hi - s_lo) - 1.0, -1.0), 1.0)
        if self.longitudinal and self.lateral:
            return np.array((accel, steering), dtype=np.float32)
        return np.array((steering,) if self.lateral else (accel,), dtype=np.float32)

    @property
    def last(self) -> Decision | None:
        """The last step's `Decision` (None before the first step)."""
        if isinstance(self._last, tuple):  # made now, from what the compiled step returned
            accel, steering, target, obs, road, lane = self._last
            self._last = Decision(accel, steering, target, self.shape, self.params.field,
                                  functools.partial(straight_scene, obs, road, lane))
        return self._last

    def decide(self, scene: Scene) -> Decision:
        """Commands for one scene (pure given the selector's lane state)."""
        s_ahead = scene.ego_sd[0] + max(scene.speed, 1.0) * self._tau_pursuit_s
        accel, steering, target = control_step(
            self._shape_code, scene.ego_sd, scene.ego_v, scene.obs_sd, scene.obs_v,
            scene.lane_d, scene.current, scene.lane_width_m, scene.speed_limit_mps,
            scene.heading, scene.lane.heading_at(s_ahead), scene.speed, self.t, self.dt,
            self.steering, self.vehicle_length, self.selector.state,
            *(record[0] for record in self._records))
        return Decision(accel, steering, target, self.shape, self.params.field, scene)


def entry_point(dispatcher, args: tuple) -> Callable:
    """The machine-code entry point of a compiled (numba) function for the types of `args`, or
    the function itself if it has none: calling the entry point skips numba's per-call type
    dispatch (about 8 us of a policy step after an `env.step`, measured). Only for arguments
    whose types never change between calls: the entry point does not check them."""
    try:
        return dispatcher.overloads[tuple(numba.typeof(a) for a in args)].entry_point
    except (AttributeError, KeyError):
        return dispatcher


def check_observation_config(config: dict) -> None:
    """Refuse observations the controller would misread (normalised, absolute, other features)."""
    if config.get("type") != "Kinematics":
        raise ObservationError(f"the controller needs a Kinematics observation, got "
                               f"{config.get('type')!r}")
    if tuple(config.get("features", ())) != FEATURES:
        raise ObservationError(f"the controller needs features {list(FEATURES)}, got "
                               f"{config.get('features')}")
    if config.get("normalize", True) or config.get("absolute", False):
        raise ObservationError(
            "the controller needs an unnormalised, ego-relative Kinematics observation "
            "(normalize=False, absolute=False): highway-env clips normalised positions, which "
            "loses the ego's position; use apf_highway.highway.make_env")


@njit(cache=True)
def control_step(shape, ego_sd, ego_v, obs_sd, obs_v, lane_d, current, lane_width, speed_limit,
                 heading, lane_heading_ahead, speed, t, dt, steering_prev, vehicle_length,
                 selector_state, fp, rp, cp):
    """One step of the controller for a lane-frame scene (see `Scene`); compiled.

    lane_heading_ahead: the ego lane's heading [rad] `tau_pursuit_s` ahead; t: time [s]; dt: policy
    period [s]; steering_prev: last steering command [rad]; selector_state: the lane selector's
    state (`lane_selection.initial_state`, updated in place); fp, rp, cp: the field, road and
    controller `Params` sections' `.values`.
    Returns acceleration [m/s^2], steering [rad] and the target lane (position in the road's
    lanes).
    """
    eta, force, lane_potential = obstacle_terms(shape, ego_sd[0], ego_sd[1], lane_d, ego_v,
                                                obs_sd, obs_v, fp)
    push, need = path_terms(ego_sd, ego_v[0], obs_sd, obs_v, eta, lane_d[current], fp, cp)
    nb = neighbours(ego_sd[0], lane_d, obs_sd, obs_v, lane_width, fp)
    target, speed_cap = select_lane(selector_state, current, nb, ego_v[0], lane_potential, t,
                                    need < -cp.b_max_mps2, cp)
    if target != current:
        push, need = path_terms(ego_sd, ego_v[0], obs_sd, obs_v, eta, lane_d[target], fp, cp)
    v_des = min(cp.v_des_mps, speed_limit, speed_cap)
    accel = longitudinal(ego_v[0], v_des, push, need, dt, rp, cp)
    d_min, d_max = lane_d.min() - lane_width / 2, lane_d.max() + lane_width / 2  # road edges
    steer = steering_command(ego_sd[1], lane_d[target], force[1], d_min, d_max, speed, heading,
                             lane_heading_ahead, steering_prev, dt, vehicle_length, fp, rp, cp)
    return accel, steer, target


@njit(cache=True)
def straight_step(obs, table, shape, t, dt, steering_prev, vehicle_length, selector_state, field,
                  road, controller):
    """The whole policy step on a road of straight lanes (`scene.Road.straight` table), compiled:
    `scene.perceive_straight` then `control_step`. field, road, controller: the `Params`
    sections' `.record` arrays (arrays cross into compiled code fastest). Returns (lane,
    acceleration [m/s^2], steering [rad], target lane); lane -1 when the ego is no longer on this
    road lengthwise, -2 when the ego row of `obs` is absent or not finite (the caller then takes
    the checked Python path)."""
    if not (obs[0, 0] >= 0.5 and np.isfinite(obs[0]).all()):
        return -2, 0.0, 0.0, -1
    lane, lane_d, ego_sd, ego_v, obs_sd, obs_v, _, heading, speed = perceive_straight(obs, table,
                                                                                      -1)
    if lane < 0:
        return -1, 0.0, 0.0, -1
    lane_heading = math.atan2(table[lane, DIR_Y], table[lane, DIR_X])
    accel, steer, target = control_step(
        shape, ego_sd, ego_v, obs_sd, obs_v, lane_d, lane, table[lane, WIDTH],
        table[lane, SPEED_LIMIT],
        heading, lane_heading, speed, t, dt, steering_prev, vehicle_length, selector_state,
        field[0], road[0], controller[0])
    return lane, accel, steer, target


@njit(cache=True)
def path_terms(ego_sd, v_s, obs_sd, obs_v, eta, d_target, fp, cp):
    """What the cars in the ego's path ask of its speed, towards lane offset d_target [m].

    A car's in-path weight is 1 up to `corridor_margin_m` of lateral gap (from the ego, or from
    the target lane's centre), 0 from 0.5 m more. Returns (push, need): push = sum of in-path
    weight x sign(r_s) x phi(eta) (k_long push is the obstacle braking [m/s^2]); need = the
    deceleration [m/s^2, <= 0] that stops the ego `brake_gap_min_m` short of every in-path car
    ahead it closes on, -c^2 / (2 gap) for closing speed c; 0 when there is none.
    """
    push = need = 0.0
    for i in range(obs_sd.shape[0]):
        rs = ego_sd[0] - obs_sd[i, 0]
        gap_here = abs(ego_sd[1] - obs_sd[i, 1]) - fp.width_m
        gap_target = abs(obs_sd[i, 1] - d_target) - fp.width_m
        lateral_gap = max(min(gap_here, gap_target), 0.0)
        weight = min(max(1.0 - (lateral_gap - cp.corridor_margin_m) / 0.5, 0.0), 1.0)
        e = eta[i]
        if e < 1.0 and rs != 0.0:
            push += 2.0 * (1.0 / e - 1.0) / (e * e) * math.copysign(weight, rs)
        closing = v_s - obs_v[i, 0]
        if rs < 0 and weight > 0 and closing > 0:
            room = max(-rs - fp.length_m - cp.brake_gap_min_m, 0.1)
            need = min(need, -closing * closing / (2 * room))
    return push, need


@njit(cache=True)
def longitudinal(v_s, v_des, push, need, dt, rp, cp):
    """Acceleration [m/s^2]: goal term towards v_des [m/s] + k_long x the in-path repulsion
    `push`, capped by braking authority (once the braking need `need` [m/s^2] exceeds
    `brake_engage_mps2`, brake at least that hard); never below a standstill."""
    accel = desired_speed(v_s, v_des, rp) + cp.k_long * push
    accel = min(max(accel, -cp.b_max_mps2), cp.a_max_mps2)
    if need < -cp.brake_engage_mps2:
        accel = min(accel, need)
    accel = max(accel, -cp.b_max_mps2)
    # Never reverse: brake at most to a standstill within one policy step dt [s] (highway-env's
    # cars keep integrating a negative speed, and a reversing ego with steering turns across the
    # road).
    return max(accel, min(-v_s / dt, cp.a_max_mps2))


@njit(cache=True)
def steering_command(d_ego, d_target, force_d, d_min, d_max, speed, heading, lane_heading_ahead,
                     steering_prev, dt, vehicle_length, fp, rp, cp):
    """Steering angle [rad] from the lateral terms (lane attraction towards d_target, the
    obstacles' lateral force, capped at `max_in_lane_offset_m` of shift, and the road-edge
    barrier between d_min and d_max [m]) -> lateral speed -> heading reference -> the kinematic
    bicycle model, with steering and steering-rate limits."""
    max_push = rp.k_lane * rp.max_in_lane_offset_m
    v_lat = (lane_attraction(d_ego, d_target, rp) + min(max(force_d, -max_push), max_push)
             + edge_barrier(d_ego, d_min, d_max, fp.width_m / 2, rp))
    speed = max(speed, 1.0)
    offset = math.asin(min(max(v_lat / speed, -1.0), 1.0))
    heading_ref = lane_heading_ahead + min(max(offset, -MAX_HEADING_OFFSET_RAD),
                                           MAX_HEADING_OFFSET_RAD)
    heading_rate = cp.kp_heading * wrap_to_pi(heading_ref - heading)
    slip = math.asin(min(max(vehicle_length / 2 / speed * heading_rate, -1.0), 1.0))
    steering = min(max(math.atan(2 * math.tan(slip)), -cp.steer_max_rad), cp.steer_max_rad)
    max_step = cp.steer_rate_radps * dt
    return min(max(steering, steering_prev - max_step), steering_prev + max_step)
