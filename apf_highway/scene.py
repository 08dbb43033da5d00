"""Perception: a Kinematics observation + the road network -> the ego's lane-frame scene.

Observation contract (what `highway.make_env` configures): rows of
`presence, x, y, vx, vy, cos_h, sin_h`, unnormalised; row 0 the ego in world coordinates, the
other rows relative to the ego (highway-env's `absolute=False`). Rows with presence 0 or any
non-finite value are dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from apf_highway.lane_frame import to_lane_frame
from apf_highway.step import (
    PRESENCE_MIN,
    ROLE_COLUMNS,
    ROLE_GOAL_CHANGES,
    ROLE_GOAL_END_M,
    ROLE_GOAL_LEAD_MPS,
    ROLE_GOAL_START_M,
    ROLE_ONCOMING,
    ROLE_SPEED_LIMIT_MPS,
    VEHICLE_LENGTH_M,
    perceive_straight,
    straight_coords,
)

FEATURES = ("presence", "x", "y", "vx", "vy", "cos_h", "sin_h")
MIN_OBSERVED_VEHICLES = 7
"""The ego and a leader and a follower in each of three lanes: the fewest observation rows the
controller can drive on."""


class ObservationError(ValueError):
    """The observation cannot be read (wrong features, normalised, non-finite ego row)."""


@dataclass(frozen=True)
class Scene:
    """The ego and its neighbours in the frame of the ego's current lane.

    ego_sd, ego_v: (2,) ego position [m] and velocity [m/s] in (s, d).
    obs_sd, obs_v: (n, 2) obstacle positions and velocities, same frame.
    lanes: lane indexes of the ego's road, lane_d: (k,) their centres' offsets d [m].
    current: position of the ego's lane in `lanes`; lane_width_m: the ego lane's width [m].
    heading: ego heading [rad]; speed: ego speed [m/s]; position: ego world position [m];
    speed_limit_mps: the ego lane's speed limit (inf when it has none); lane_roles: (k,
    `step.ROLE_COLUMNS`) each lane's roles (oncoming traffic, the way to a goal lane).
    """

    ego_sd: np.ndarray
    ego_v: np.ndarray
    obs_sd: np.ndarray
    obs_v: np.ndarray
    lanes: tuple
    lane_d: np.ndarray
    current: int
    lane_width_m: float
    lane: object
    heading: float
    speed: float
    position: np.ndarray
    speed_limit_mps: float = float("inf")
    lane_roles: np.ndarray | None = None


def read_observation(obs: np.ndarray, features: tuple[str, ...] = FEATURES
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """Split an observation into ego (position, velocity, heading) and obstacles (world frame).

    Returns ego_p (2,), ego_v (2,), obs_p (n, 2), obs_v (n, 2), ego_heading [rad].
    """
    obs = np.asarray(obs, dtype=float)
    if obs.ndim != 2 or obs.shape[1] != len(features):
        raise ObservationError(
            f"observation of shape {obs.shape} does not have the {len(features)} features "
            f"{', '.join(features)}")
    if features != FEATURES:
        obs = obs[:, [features.index(name) for name in FEATURES]]
    check_finite(obs)
    ego = obs[0]
    if not ego[0] > PRESENCE_MIN:
        raise ObservationError("the ego row of the observation is missing or not finite")
    others = obs[1:]
    others = others[others[:, 0] > PRESENCE_MIN]
    ego_p, ego_v = ego[1:3], ego[3:5]
    heading = math.atan2(ego[6], ego[5])
    return ego_p, ego_v, others[:, 1:3] + ego_p, others[:, 3:5] + ego_v, heading


def check_finite(obs: np.ndarray) -> None:
    """Refuse a non-finite value in a row that is present (presence above `PRESENCE_MIN`, or
    itself not finite): ObservationError naming the row and feature. A car with a NaN speed is
    an error of the observation, never a car that is not there. Absent rows may hold anything.
    obs: (n, len(FEATURES)) in `FEATURES` order."""
    if math.isfinite(float(obs.sum())):  # the common case, one pass
        return
    bad = ~np.isfinite(obs) & ~(obs[:, :1] <= PRESENCE_MIN)
    if bad.any():
        i, j = (int(k) for k in np.argwhere(bad)[0])
        who = "the ego row" if i == 0 else f"row {i} (a present car)"
        raise ObservationError(f"{who} of the observation has {FEATURES[j]} = {obs[i, j]}; "
                               "every feature of a present row must be finite")


class Road(NamedTuple):
    """One road of the network (its side-by-side lanes) as the tracker keeps it.

    straight: for a road of straight lanes, a (k, 9) table, one row per lane: start point [m],
    unit direction, unit lateral vector (two columns each), length [m], width [m], speed limit
    [m/s] (inf for none) (what `perceive_straight` reads); None when a lane of the road is
    curved. roles: a (k, `step.ROLE_COLUMNS`) table of each lane's roles (`lane_roles`).
    """

    lanes: tuple
    objects: tuple
    straight: np.ndarray | None
    roles: np.ndarray


# The columns of `Road.straight` are `step`'s START_X ... SPEED_LIMIT (the compiled step reads
# them); the table is built in `LaneTracker.road` in that order.


def lane_roles(network, lanes: tuple, goal: tuple | None = None) -> np.ndarray:
    """Each lane's roles, a (k, `step.ROLE_COLUMNS`) table (see `step.ROLE_ONCOMING`):

    - oncoming: a lane of the reverse road lies on the lane (its ends swapped, within
      `SAME_POINT_M`): two-way-v0's left lane, which the oncoming traffic drives;
    - the way to `goal` (a lane index, exit-v0's exit lane), when the goal lane lies beside this
      road and does not end behind it: the signed number of lane changes to it (its lateral
      offset in lane widths), the arc length on each lane where the goal lane ends and where it
      begins, and the sum of the speed limits of the lanes crossed on the way (`goal_state`).
    """
    roles = np.zeros((len(lanes), ROLE_COLUMNS))
    roles[:, ROLE_GOAL_END_M] = np.inf
    roles[:, ROLE_GOAL_START_M] = -np.inf
    for k, index in enumerate(lanes):
        lane = network.get_lane(index)
        roles[k, ROLE_SPEED_LIMIT_MPS] = lane.speed_limit or 0.0
        start, end = lane.position(0.0, 0.0), lane.position(lane.length, 0.0)
        for reverse in network.graph.get(index[1], {}).get(index[0], []):
            if (np.linalg.norm(reverse.position(0.0, 0.0) - end) < SAME_POINT_M and np.linalg.norm(
                    reverse.position(reverse.length, 0.0) - start) < SAME_POINT_M):
                roles[k, ROLE_ONCOMING] = 1.0
        if goal is None:
            continue
        goal_lane = network.get_lane(goal)
        end_s = lane.local_coordinates(goal_lane.position(goal_lane.length, 0.0))[0]
        lateral = goal_lane.local_coordinates(lane.position(min(end_s, lane.length), 0.0))[1]
        if end_s > 0:
            changes = round(-lateral / goal_lane.width)
            roles[k, ROLE_GOAL_CHANGES] = changes
            roles[k, ROLE_GOAL_END_M] = end_s
            roles[k, ROLE_GOAL_START_M] = lane.local_coordinates(goal_lane.position(0.0, 0.0))[0]
            step = 1 if changes > 0 else -1
            crossed = [lanes[m] for m in range(k + step, k + changes, step) if 0 <= m < len(lanes)]
            roles[k, ROLE_GOAL_LEAD_MPS] = sum(network.get_lane(i).speed_limit or np.inf
                                            for i in crossed)
    return roles


SAME_POINT_M = 0.5
"""Two lane ends this close are the same point [m]."""


JOIN_MARGIN_M = 0.5
"""A change into the goal lane goes on onto its continuation if the ego's centre is at most this
far outside the continuation's edge where the goal lane ends [m]."""


def continuation(network, index: tuple) -> tuple | None:
    """The lane that begins where lane `index` ends (within `SAME_POINT_M`), or None: exit-v0's
    exit ramp `("2", "exit", 0)` continues its exit lane `("1", "2", 6)`, which no through lane
    does."""
    end = network.get_lane(index).position(network.get_lane(index).length, 0.0)
    for to, lanes in network.graph.get(index[1], {}).items():
        for k, lane in enumerate(lanes):
            if np.linalg.norm(lane.position(0.0, 0.0) - end) < SAME_POINT_M:
                return index[1], to, k
    return None


class LaneTracker:
    """Finds the ego's lane cheaply: among the lanes of the road it was on, else the whole
    network (highway-env's `get_closest_lane_index`). One per episode. goal: a lane index the
    ego is bound for (exit-v0's exit lane), or None; `goal_next` is the lane that continues it
    (exit-v0's exit ramp, `("2", "exit", 0)`), or None."""

    def __init__(self, network, goal: tuple | None = None) -> None:
        self.network = network
        self.goal = goal
        self.goal_next = continuation(network, goal) if goal is not None else None
        self.index = None  # the lane the ego was last found on (highway-env lane index)
        self.road_now: Road | None = None  # the road of `index`
        self._roads: dict = {}

    def locate(self, position: np.ndarray, heading: float, bound_for: tuple | None = None
               ) -> tuple[tuple, Road, np.ndarray]:
        """(ego lane index, its road, the ego's (s, d) in each of the road's lanes).

        bound_for: the lane a change under way heads for. When the ego leaves its road while
        changing into the goal lane, it is found on the goal's continuation (the change goes on
        onto the exit ramp) if its centre is at most `JOIN_MARGIN_M` outside that lane's edge;
        otherwise on the network's closest lane, the through road's lane being left (further
        out, the ramp's edge barrier would swing the ego across the ramp)."""
        if self.index is not None:
            road = self.road(self.index)
            coords = self._coords(road, position)
            best = int(np.argmin(np.abs(coords[:, 1])))
            if -VEHICLE_LENGTH_M <= coords[best, 0] < road.objects[best].length:
                self.index, self.road_now = road.lanes[best], road
                return self.index, road, coords
            if self.goal_next is not None and bound_for == self.goal:
                following = self.road(self.goal_next)
                coords = self._coords(following, position)
                if abs(coords[0, 1]) < following.objects[0].width_at(coords[0, 0]) / 2 + (
                        JOIN_MARGIN_M):
                    self.index, self.road_now = self.goal_next, following
                    return self.index, following, coords
        self.index = self.network.get_closest_lane_index(position, heading)
        self.road_now = road = self.road(self.index)
        return self.index, road, self._coords(road, position)

    def stay_on(self, lane: int) -> None:
        """The ego was found on lane position `lane` of `road_now` (by the compiled step)."""
        self.index = self.road_now.lanes[lane]

    def road(self, index) -> Road:
        """The road of lane `index` (built once per road)."""
        key = index[:2]
        if key not in self._roads:
            lanes = tuple(self.network.all_side_lanes(index))
            objects = tuple(self.network.get_lane(li) for li in lanes)
            straight = None
            if all(type(lane).__name__ == "StraightLane" for lane in objects):
                straight = np.array([[*o.start, *o.direction, *o.direction_lateral, o.length,
                                      o.width, o.speed_limit or np.inf] for o in objects],
                                    dtype=np.float64)
            self._roads[key] = Road(lanes, objects, straight,
                                    lane_roles(self.network, lanes, self.goal))
        return self._roads[key]

    @staticmethod
    def _coords(road: Road, position: np.ndarray) -> np.ndarray:
        if road.straight is not None:
            return straight_coords(np.asarray(position, dtype=np.float64), road.straight)
        return np.array([lane.local_coordinates(position) for lane in road.objects], dtype=float)


def build_scene(obs: np.ndarray, tracker: LaneTracker, bound_for: tuple | None = None
                ) -> Scene:
    """Lane-frame scene of an observation; `tracker` knows the road network and the ego's lane,
    bound_for is the lane a change under way heads for (`LaneTracker.locate`).

    The other lanes' centre offsets are the differences of the ego's lateral coordinate in each
    lane (exact for parallel lanes, the local value on curves). Straight roads take the compiled
    path (`perceive_straight`); curved ones go through the lanes' `local_coordinates`.
    """
    obs = np.asarray(obs, dtype=np.float64)
    ego_p, ego_v, obs_p, obs_v, heading = read_observation(obs)  # the one check of its rows
    index, road, coords = tracker.locate(ego_p, heading, bound_for)
    current = road.lanes.index(index)
    if road.straight is not None:
        return straight_scene(obs, road, current)
    sd, v = to_lane_frame(road.objects[current], np.vstack([ego_p, obs_p]),
                          np.vstack([ego_v, obs_v]))
    return _scene(road, current, coords[current, 1] - coords[:, 1], sd[0], v[0], sd[1:], v[1:],
                  ego_p, heading, math.hypot(*ego_v))


def straight_scene(obs: np.ndarray, road: Road, lane: int) -> Scene:
    """Scene of a float64 observation in lane position `lane` of a straight road."""
    return _scene(road, *perceive_straight(obs, road.straight, lane))


def _scene(road: Road, current: int, lane_d, ego_sd, ego_v, obs_sd, obs_v, position, heading,
           speed) -> Scene:
    lane = road.objects[current]
    return Scene(
        ego_sd=ego_sd, ego_v=ego_v, obs_sd=obs_sd, obs_v=obs_v, lanes=road.lanes, lane_d=lane_d,
        current=current, lane_width_m=float(lane.width_at(ego_sd[0])), lane=lane,
        heading=heading, speed=speed, position=position,
        speed_limit_mps=float(lane.speed_limit) if lane.speed_limit else float("inf"),
        lane_roles=road.roles)
