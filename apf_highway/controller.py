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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from apf_highway import fields
from apf_highway.lane_frame import wrap_to_pi
from apf_highway.lane_selection import LaneSelector
from apf_highway.params import Params
from apf_highway.road_terms import desired_speed, edge_barrier, lane_attraction
from apf_highway.scene import FEATURES, LaneTracker, ObservationError, Scene, build_scene

MAX_HEADING_OFFSET_RAD = np.pi / 4


@dataclass(frozen=True)
class Decision:
    """What the controller computed at one step (for videos and debugging)."""

    scene: Scene
    geometry: fields.Geometry
    eta: np.ndarray
    force_sd: np.ndarray
    accel_mps2: float
    steering_rad: float
    target_lane: int


class APFController:
    """APF driver for highway-env with one of the obstacle shapes in `fields.SHAPES`.

    Policy interface: `reset(env)` once per episode, then `act(obs) -> action` each policy step.
    """

    def __init__(self, shape: str, params: Params | None = None) -> None:
        if shape not in fields.SHAPES:
            raise ValueError(f"unknown shape {shape!r}; valid: {', '.join(fields.SHAPES)}")
        self.shape = shape
        self.params = params or Params()
        self.selector = LaneSelector(self.params.controller, self.params.field)
        self.last: Decision | None = None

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
        self.vehicle_length = core.vehicle.LENGTH
        self.t = 0.0
        self.steering = 0.0
        self.selector.reset()
        self.last = None

    def act(self, obs: np.ndarray) -> np.ndarray:
        """One policy step: observation -> normalised action in [-1, 1]."""
        scene = build_scene(obs, self.tracker)
        decision = self.decide(scene)
        self.last = decision
        self.steering = decision.steering_rad
        self.t += self.dt
        out = []
        if self.longitudinal:
            out.append(_normalise(decision.accel_mps2, self.accel_range))
        if self.lateral:
            out.append(_normalise(decision.steering_rad, self.steer_range))
        return np.array(out, dtype=np.float32)

    def decide(self, scene: Scene) -> Decision:
        """Forces and commands for one scene (pure given the selector's lane state)."""
        fp = self.params.field
        geo = fields.geometry(self.shape, scene.obs_v, scene.ego_v, fp)
        s_ego, d_ego = scene.ego_sd
        points = np.column_stack([np.full(len(scene.lane_d) + 1, s_ego),
                                  np.concatenate([[d_ego], scene.lane_d])])
        r = points[:, None, :] - scene.obs_sd[None, :, :]
        eta, grad = fields.obstacle_eta(r, geo, scene.ego_v[0], fp)
        lane_potential = fields.repulsive_potential(eta[1:], fp.k_rep).sum(axis=-1)
        need_here = self._braking_need(scene, r[0], scene.lane_d[scene.current])
        target, speed_cap = self.selector.update(
            scene, lane_potential, self.t, emergency=need_here < -self.params.controller.b_max_mps2)
        force = fields.repulsive_force(eta[0], grad[0], fp.k_rep)
        accel = self._longitudinal(scene, r[0], eta[0], scene.lane_d[target], speed_cap,
                                   need_here if target == scene.current else None)
        steering = self._steering(scene, force[:, 1].sum(), scene.lane_d[target])
        return Decision(scene, geo, eta[0], force.sum(axis=0), accel, steering, target)

    def _longitudinal(self, scene: Scene, r: np.ndarray, eta: np.ndarray, d_target: float,
                      speed_cap_mps: float = np.inf, needed: float | None = None) -> float:
        """Acceleration [m/s^2]: goal term (towards the desired speed, or the gap-seeking speed
        cap) + in-path repulsion, capped by braking authority; never below a standstill.
        needed: the braking need for `d_target` when already known."""
        cp = self.params.controller
        v_s = scene.ego_v[0]
        in_path = self._in_path(scene, r, d_target)
        push = cp.k_long * fields.repulsion_intensity(eta) * np.sign(r[:, 0]) * in_path
        v_des = min(cp.v_des_mps, scene.speed_limit_mps, speed_cap_mps)
        accel = desired_speed(v_s, v_des, self.params.road) + push.sum()
        accel = _clamp(float(accel), -cp.b_max_mps2, cp.a_max_mps2)
        if needed is None:
            needed = self._braking_need(scene, r, d_target, in_path)
        if needed < -cp.brake_engage_mps2:
            accel = min(accel, needed)
        accel = max(accel, -cp.b_max_mps2)
        # Never reverse: brake at most to a standstill within one policy step (highway-env's
        # cars keep integrating a negative speed, and a reversing ego with steering turns across
        # the road).
        return float(max(accel, min(-v_s / self.dt, cp.a_max_mps2)))

    def _in_path(self, scene: Scene, r: np.ndarray, d_target: float) -> np.ndarray:
        """Weight in [0, 1] of each obstacle being in the ego's path: 1 up to `corridor_margin_m`
        of lateral gap (here or at the target lane centre), 0 from 0.5 m more."""
        fp, cp = self.params.field, self.params.controller
        gap_here = np.abs(r[:, 1]) - fp.width_m
        gap_target = np.abs(scene.obs_sd[:, 1] - d_target) - fp.width_m
        lateral_gap = np.maximum(np.minimum(gap_here, gap_target), 0.0)
        return np.clip(1.0 - (lateral_gap - cp.corridor_margin_m) / 0.5, 0.0, 1.0)

    def _braking_need(self, scene: Scene, r: np.ndarray, d_target: float,
                      in_path: np.ndarray | None = None) -> float:
        """Deceleration [m/s^2, <= 0] that stops the ego `brake_gap_min_m` short of every car
        ahead in its path it is closing on, -c^2 / (2 gap); 0 when there is none."""
        fp, cp = self.params.field, self.params.controller
        if in_path is None:
            in_path = self._in_path(scene, r, d_target)
        ahead = (r[:, 0] < 0) & (in_path > 0)
        if not ahead.any():
            return 0.0
        gap = -r[ahead, 0] - fp.length_m
        closing = scene.ego_v[0] - scene.obs_v[ahead, 0]
        room = np.maximum(gap - cp.brake_gap_min_m, 0.1)
        return min(float(np.where(closing > 0, -closing**2 / (2 * room), 0.0).min()), 0.0)

    def _steering(self, scene: Scene, obstacle_force_d: float, d_target: float) -> float:
        """Steering angle [rad] from the lateral terms, via heading and the bicycle model."""
        rp, cp = self.params.road, self.params.controller
        d_ego = scene.ego_sd[1]
        max_push = rp.k_lane * rp.max_in_lane_offset_m
        v_lat = (lane_attraction(d_ego, d_target, rp)
                 + _clamp(float(obstacle_force_d), -max_push, max_push)
                 + edge_barrier(d_ego, *scene.road_edges, self.params.field.width_m / 2, rp))
        speed = max(scene.speed, 1.0)
        s_ahead = scene.ego_sd[0] + speed * cp.tau_pursuit_s
        heading_ref = scene.lane.heading_at(s_ahead) + _clamp(
            math.asin(_clamp(v_lat / speed, -1.0, 1.0)), -MAX_HEADING_OFFSET_RAD,
            MAX_HEADING_OFFSET_RAD)
        heading_rate = cp.kp_heading * wrap_to_pi(heading_ref - scene.heading)
        slip = math.asin(_clamp(self.vehicle_length / 2 / speed * heading_rate, -1.0, 1.0))
        steering = _clamp(math.atan(2 * math.tan(slip)), -cp.steer_max_rad, cp.steer_max_rad)
        max_step = cp.steer_rate_radps * self.dt
        return _clamp(steering, self.steering - max_step, self.steering + max_step)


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


def _normalise(value: float, value_range: tuple[float, float]) -> float:
    """Map a physical command to highway-env's [-1, 1] action scale (inverse of utils.lmap)."""
    lo, hi = value_range
    return _clamp(2.0 * (value - lo) / (hi - lo) - 1.0, -1.0, 1.0)


def _clamp(value: float, lo: float, hi: float) -> float:
    """Scalar clip (np.clip costs microseconds on scalars, and this runs every step)."""
    return lo if value < lo else hi if value > hi else value
