"""Episode metrics from the simulator's ground truth (every column defined in docs/metrics.md).

`MetricsRecorder.update(core_env)` after every step reads the ego and its neighbours from the
highway-env road (not from the observation), so metrics do not depend on what a driver perceives.
Comfort (`comfort`) and the projected time to collision and at-fault rule (`safety`) follow
nuPlan's closed-loop metrics.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from apf_highway import safety
from apf_highway import score as scoring
from apf_highway.comfort import Comfort, comfort
from apf_highway.errors import UsageError
from apf_highway.lane_frame import to_lane_frame
from apf_highway.multi_ego import MULTI_EGO_CLASS
from apf_highway.route import Route

ARRIVAL_CLASSES = ("RoundaboutEnv", "IntersectionEnv", "ExitEnv", "UTurnEnv")
"""Env classes with a destination, where `arrived` means something (exit-v0: the exit taken)."""
ONCOMING_CLASSES = ("TwoWayEnv",)
"""Env classes with an oncoming lane, where `crashed_head_on` and `overtook` mean something."""
METRICS_FOR = {"arrived": ARRIVAL_CLASSES, "crashed_head_on": ONCOMING_CLASSES,
               "overtook": ONCOMING_CLASSES, "crashed_between_egos": (MULTI_EGO_CLASS,)}
"""Metrics that apply to some envs only -> the env classes (and their subclasses) they apply
to."""


def applies(metric: str, env: str) -> bool:
    """Whether `metric` means anything on `env` (`METRICS_FOR`): tables and plots show no value
    where it does not (elsewhere its column is 0 by definition)."""
    from apf_highway import envs

    classes = METRICS_FOR.get(metric)
    if classes is None:
        return True
    try:
        return any(envs.is_a(env, name) for name in classes)
    except UsageError:
        return False  # an id this highway-env does not register (a stored table's)


TTC_CAP_S = 99.0
GAP_SEARCH_RADIUS_M = 60.0


@dataclass(frozen=True)
class EpisodeMetrics:
    """One episode's outcome. Speeds [m/s], distances [m], times [s], jerk [m/s^3]."""

    crashed: bool
    offroad: bool
    sim_time_s: float
    distance_m: float
    mean_speed_mps: float
    min_ttc_s: float
    min_gap_m: float
    rms_jerk_mps3: float
    lane_changes: int
    controller_us: float
    env_step_us: float
    steps: int
    crashed_at_fault: bool
    min_ttc_projected_s: float
    ttc_ok: bool
    max_overspeed_mps: float
    speed_limit_ok: bool
    min_lon_accel_mps2: float
    max_lon_accel_mps2: float
    max_abs_lat_accel_mps2: float
    max_abs_yaw_rate_radps: float
    max_abs_yaw_accel_radps2: float
    max_abs_lon_jerk_mps3: float
    max_abs_jerk_mps3: float
    comfortable: bool
    arrived: bool
    route_progress_m: float
    crashed_head_on: bool
    cars_passed: int
    overtook: bool
    mean_overspeed_mps: float
    against_flow_m: float
    limit_progress_m: float
    pace_progress_m: float
    progress_ratio: float
    score: float
    score_pace: float
    crashed_between_egos: bool
    """The ego's collision was with another ego of a multi-ego env (0 on single-ego envs)."""

    def to_dict(self) -> dict:
        """The metrics as plain Python values (bool, int, float; never a numpy scalar), so
        that json, csv and sqlite take them as they are."""
        return {k: v.item() if isinstance(v, np.generic) else v
                for k, v in asdict(self).items()}


class MetricsRecorder:
    """Accumulates per-step quantities of the ego; `result()` summarises them."""

    def __init__(self, dt_s: float, route: Route | None = None,
                 has_arrived: Callable | None = None,
                 off_route: frozenset[tuple[str, str]] = frozenset()) -> None:
        """dt_s: the step [s]; route: the ego's (`route.plan`), None for an env without a
        destination; has_arrived: the env's own arrival test of a vehicle, where it has one;
        off_route: roads (from, to) off the ego's way without a route (`route.off_route_roads`:
        exit-v0's highway past the exit), where driving is no progress."""
        self.dt = dt_s
        self.route, self.has_arrived, self.off_route = route, has_arrived, off_route
        self.on_way: list[bool] = []  # at each step: not on an off-route road
        self.arrived = False
        self.route_start_m = self.route_max_m = None
        self.crashed = self.offroad = False
        self.speeds: list[float] = []
        self.min_ttc = TTC_CAP_S
        self.min_gap = float("inf")
        self.lane_changes = 0
        self.last_lane = None
        self.controller_s: list[float] = []
        self.env_step_s: list[float] = []
        self.velocity: list[np.ndarray] = []
        self.heading: list[float] = []
        self.crashed_at_fault = self.crashed_head_on = self.crashed_between_egos = False
        self.ahead_ids: set[int] = set()  # same-direction cars seen ahead of the ego
        self.passed_ids: set[int] = set()  # ... and later behind it
        self.min_ttc_projected = np.inf
        self.max_overspeed = 0.0
        self.overspeed_s = 0.0  # the integral of max(0, speed - limit) [m]
        self.limit_s = 0.0  # the integral of the ego's lane's speed limit [m]
        self.pace: list[float] = []  # the surrounding traffic's speed at each step [m/s]

    def update(self, core, controller_s: float | None = None, env_step_s: float | None = None
               ) -> None:
        ego = core.vehicle
        lane = ego.lane
        if ego.crashed and not self.crashed:
            self.crashed_at_fault = self._at_fault(core, ego, lane)
            other = _crash_partner(core, ego)
            self.crashed_head_on = other is not None and abs(
                _wrap(other.heading - ego.heading)) > HEAD_ON_RAD
            self.crashed_between_egos = other is not None and any(
                other is v for v in getattr(core, "controlled_vehicles", ()))
        self.crashed |= bool(ego.crashed)
        self.velocity.append(np.array(ego.velocity, dtype=float))
        self.heading.append(float(ego.heading))
        limit = float(lane.speed_limit or 0.0)
        if limit:
            self.max_overspeed = max(self.max_overspeed, float(ego.speed - limit))
            self.overspeed_s += max(0.0, float(ego.speed) - limit) * self.dt
        self.limit_s += limit * self.dt
        self.offroad |= not on_road(core.road.network, ego)
        self._progress(ego)
        s_ego, _ = lane.local_coordinates(ego.position)
        heading_err = ego.heading - lane.heading_at(s_ego)
        self.speeds.append(float(ego.speed * np.cos(heading_err)))
        self.on_way.append(tuple(ego.lane_index[:2]) not in self.off_route)
        self._neighbours(core, ego, lane, s_ego, limit)
        index = ego.lane_index
        if self.last_lane is not None and index[:2] == self.last_lane[:2] \
                and index[2] != self.last_lane[2]:
            self.lane_changes += 1
        self.last_lane = index
        if controller_s is not None:
            self.controller_s.append(controller_s)
        if env_step_s is not None:
            self.env_step_s.append(env_step_s)

    def _progress(self, ego) -> None:
        """Route progress and arrival: the env's own `has_arrived` where it has one, else the
        ego on the route's last road (roundabout-v0: leaving the ring at the planned exit)."""
        if self.route is None:
            if self.has_arrived is not None:  # exit-v0: the env's own success, no route
                self.arrived |= bool(self.has_arrived(ego))
            return
        s, _ = self.route.coords(ego.position)
        if self.route_start_m is None:
            self.route_start_m = self.route_max_m = s
        self.route_max_m = max(self.route_max_m, min(s, self.route.end_s_m))
        if self.has_arrived is not None:
            self.arrived |= bool(self.has_arrived(ego))
        else:
            self.arrived |= tuple(ego.lane_index[:2]) == tuple(self.route.lanes[-1][:2]) or (
                s >= self.route.end_s_m)

    def _neighbours(self, core, ego, lane, s_ego: float, limit: float) -> None:
        """Update the minimum bumper gap to any car, the minimum TTC to the leader and the
        traffic's pace (the mean speed along the ego's lane of the same-direction cars within
        `GAP_SEARCH_RADIUS_M`; the lane's speed limit `limit` [m/s] where there are none)."""
        others = [v for v in core.road.vehicles if v is not ego
                  and np.linalg.norm(v.position - ego.position) < GAP_SEARCH_RADIUS_M]
        if others and not ego.crashed:
            self.min_ttc_projected = min(self.min_ttc_projected, safety.projected_ttc(
                ego.position, ego.heading, ego.velocity, [v.position for v in others],
                [v.heading for v in others], [v.velocity for v in others], ego.LENGTH,
                ego.WIDTH))
        if others:
            pos = np.array([v.position for v in [ego, *others]])
            vel = np.array([v.velocity for v in [ego, *others]])
            sd, v_sd = to_lane_frame(lane, pos, vel)
            rel = sd[1:] - sd[0]
            box = np.maximum(np.abs(rel) - [ego.LENGTH, ego.WIDTH], 0.0)
            self.min_gap = min(self.min_gap, float(np.hypot(box[:, 0], box[:, 1]).min()))
            self._passing(ego, others, rel[:, 0])
            same = [abs(_wrap(v.heading - ego.heading)) <= HEAD_ON_RAD for v in others]
            self.pace.append(float(v_sd[1:, 0][same].mean()) if any(same) else limit)
        else:
            self.pace.append(limit)
        front, _ = core.road.neighbour_vehicles(ego, ego.lane_index)
        if front is not None:
            s_front, _ = lane.local_coordinates(front.position)
            gap = s_front - s_ego - (ego.LENGTH + front.LENGTH) / 2
            closing = ego.speed - front.speed * np.cos(front.heading - ego.heading)
            if closing > 1e-6:
                self.min_ttc = min(self.min_ttc, max(gap, 0.0) / closing)

    def _passing(self, ego, others, rel_s: np.ndarray) -> None:
        """Cars passed: same-direction cars (heading within `HEAD_ON_RAD`) seen ahead of the
        ego (along its lane) at one step and behind it at a later one."""
        for other, ds in zip(others, rel_s, strict=True):
            if abs(_wrap(other.heading - ego.heading)) > HEAD_ON_RAD:
                continue
            if ds > 0:
                self.ahead_ids.add(id(other))
            elif id(other) in self.ahead_ids:
                self.passed_ids.add(id(other))

    @staticmethod
    def _at_fault(core, ego, lane) -> bool:
        """`safety.at_fault` against the nearest other car that crashed at this step."""
        other = _crash_partner(core, ego)
        if other is None:  # an obstacle, or a car not in the road's list: the ego ran into it
            return True
        s_ego, _ = lane.local_coordinates(ego.position)
        return safety.at_fault(ego.position, ego.heading, ego.velocity, other.position,
                               other.velocity, lane.heading_at(s_ego), ego.LENGTH, ego.WIDTH)

    def result(self) -> EpisodeMetrics:
        speeds = np.array(self.speeds) if self.speeds else np.zeros(1)
        comfy = comfort(np.array(self.velocity), np.array(self.heading), self.dt) if (
            self.velocity) else Comfort(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, True)
        ttc = float(min(self.min_ttc_projected, TTC_CAP_S))
        accel = np.diff(speeds) / self.dt
        jerk = np.diff(accel) / self.dt
        duration = len(self.speeds) * self.dt
        # without a route the ego's way is its lanes: its progress is the distance driven,
        # but none on a road off its way (exit-v0's highway past the exit)
        on_route = self.route is not None and self.route_start_m is not None
        progress = float(self.route_max_m - self.route_start_m) if on_route else float(
            speeds[np.array(self.on_way, dtype=bool)].sum() * self.dt) if self.speeds else 0.0
        cap = float(self.route.end_s_m - self.route_start_m) if on_route else np.inf
        limit_progress = float(min(self.limit_s, cap))
        pace_progress = float(min(np.mean(self.pace) * duration, cap)) if self.pace else 0.0
        mean_overspeed = self.overspeed_s / duration if duration else 0.0
        against = against_flow_m(speeds, self.dt) if self.speeds else 0.0
        terms = {"crashed_at_fault": self.crashed_at_fault, "offroad": self.offroad,
                 "against_flow_m": against, "progress_m": progress, "arrived": self.arrived,
                 "ttc_ok": ttc >= safety.TTC_OK_S, "mean_overspeed_mps": mean_overspeed,
                 "comfortable": comfy.comfortable}
        by_limit = scoring.score(**terms, reference_m=limit_progress)
        return EpisodeMetrics(
            crashed=self.crashed, offroad=self.offroad,
            sim_time_s=duration,
            distance_m=float(speeds.sum() * self.dt),
            mean_speed_mps=float(speeds.mean()),
            min_ttc_s=float(min(self.min_ttc, TTC_CAP_S)),
            min_gap_m=float(self.min_gap if np.isfinite(self.min_gap) else 999.0),
            rms_jerk_mps3=float(np.sqrt(np.mean(jerk**2))) if jerk.size else 0.0,
            lane_changes=self.lane_changes,
            controller_us=_median_us(self.controller_s),
            env_step_us=_median_us(self.env_step_s),
            steps=len(self.speeds),
            crashed_at_fault=self.crashed_at_fault,
            min_ttc_projected_s=ttc,
            ttc_ok=terms["ttc_ok"],
            max_overspeed_mps=self.max_overspeed,
            speed_limit_ok=self.max_overspeed <= scoring.MAX_OVERSPEED_MPS,
            **comfy.to_dict(),
            arrived=self.arrived,
            route_progress_m=progress,
            crashed_head_on=self.crashed_head_on,
            cars_passed=len(self.passed_ids),
            overtook=bool(self.passed_ids),
            mean_overspeed_mps=float(mean_overspeed),
            against_flow_m=float(against),
            limit_progress_m=limit_progress,
            pace_progress_m=pace_progress,
            progress_ratio=by_limit.progress,
            score=by_limit.value,
            score_pace=scoring.score(**terms, reference_m=pace_progress).value,
            crashed_between_egos=self.crashed_between_egos,
        )


HEAD_ON_RAD = math.pi / 2
"""A car whose heading differs from the ego's by more than this drives the other way [rad]."""


def on_road(network, vehicle) -> bool:
    """Whether the vehicle's centre lies on the road: on its own lane (highway-env's
    `on_road`), on any lane of the network, or between the centre lines of two lanes of one
    road. highway-env's own flag reads only the lane it takes as the vehicle's (the nearest by
    distance and heading), and two lanes of one road do not always meet: racetrack-v0's f-g
    lanes, 5 m wide, lie 5.09 m apart, so a car changing lane there is on neither for a step."""
    if vehicle.on_road:
        return True
    position = vehicle.position
    for roads in network.graph.values():
        for lanes in roads.values():
            sides = set()
            for lane in lanes:
                s, r = lane.local_coordinates(position)
                if lane.on_lane(position, s, r):
                    return True
                if 0.0 <= s <= lane.length and abs(r) <= lane.width_at(s):
                    sides.add(r > 0.0)
            if len(sides) == 2:  # beside a lane on either side
                return True
    return False


def against_flow_m(forward_speeds: np.ndarray, dt_s: float) -> float:
    """The largest distance moved against the lane's direction within one window of
    `score.DIRECTION_WINDOW_S` [m] (0 when never), from the forward speeds along the ego's lane
    at each step [m/s] and the step [s]."""
    window = max(1, int(round(scoring.DIRECTION_WINDOW_S / dt_s)))
    moved = np.convolve(np.asarray(forward_speeds, dtype=float) * dt_s, np.ones(window),
                        mode="valid") if len(forward_speeds) >= window else np.array(
        [np.sum(forward_speeds) * dt_s])
    return float(max(0.0, -moved.min()))


def _wrap(angle: float) -> float:
    """Angle wrapped to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _crash_partner(core, ego):
    """The nearest other car of the road that is crashed (the ego's partner at its crash), or
    None (an obstacle, or a car not in the road's list)."""
    hit = [v for v in core.road.vehicles if v is not ego and getattr(v, "crashed", False)]
    if not hit:
        return None
    return min(hit, key=lambda v: np.linalg.norm(v.position - ego.position))


def _median_us(samples: list[float]) -> float:
    return float(np.median(samples) * 1e6) if samples else 0.0
