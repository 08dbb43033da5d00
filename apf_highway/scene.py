"""Perception: a Kinematics observation + the road network -> the ego's lane-frame scene.

Observation contract (what `highway.make_env` configures): rows of
`presence, x, y, vx, vy, cos_h, sin_h`, unnormalised; row 0 the ego in world coordinates, the
other rows relative to the ego (highway-env's `absolute=False`). Rows with presence 0 or any
non-finite value are dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from apf_highway.lane_frame import to_lane_frame

FEATURES = ("presence", "x", "y", "vx", "vy", "cos_h", "sin_h")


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
    speed_limit_mps: the ego lane's speed limit (inf when it has none).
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

    @property
    def road_edges(self) -> tuple[float, float]:
        """(d_min, d_max) of the drivable road around the ego [m]."""
        half = self.lane_width_m / 2
        return float(self.lane_d.min() - half), float(self.lane_d.max() + half)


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
    ego = obs[0]
    if not np.isfinite(ego).all() or ego[0] < 0.5:
        raise ObservationError("the ego row of the observation is missing or not finite")
    others = obs[1:]
    others = others[(others[:, 0] > 0.5) & np.isfinite(others).all(axis=1)]
    ego_p, ego_v = ego[1:3], ego[3:5]
    heading = math.atan2(ego[6], ego[5])
    return ego_p, ego_v, others[:, 1:3] + ego_p, others[:, 3:5] + ego_v, heading


class LaneTracker:
    """Finds the ego's lane cheaply: among the lanes of the road it was on, else the whole
    network (highway-env's `get_closest_lane_index`). One per episode."""

    def __init__(self, network) -> None:
        self.network = network
        self.index = None

    def locate(self, position: np.ndarray, heading: float) -> tuple[tuple, np.ndarray]:
        """(ego lane index, the road's lanes, the ego's (s, d) in each of them)."""
        if self.index is not None:
            lanes, coords = self._road_coords(self.index, position)
            best = int(np.argmin(np.abs(coords[:, 1])))
            lane = self.network.get_lane(lanes[best])
            if -lane.VEHICLE_LENGTH <= coords[best, 0] < lane.length:
                self.index = lanes[best]
                return self.index, lanes, coords
        self.index = self.network.get_closest_lane_index(position, heading)
        lanes, coords = self._road_coords(self.index, position)
        return self.index, lanes, coords

    def _road_coords(self, index, position) -> tuple[tuple, np.ndarray]:
        lanes = tuple(self.network.all_side_lanes(index))
        coords = np.array([self.network.get_lane(li).local_coordinates(position)
                           for li in lanes], dtype=float)
        return lanes, coords


def build_scene(obs: np.ndarray, tracker: LaneTracker) -> Scene:
    """Lane-frame scene of an observation; `tracker` knows the road network and the ego's lane.

    The other lanes' centre offsets are the differences of the ego's lateral coordinate in each
    lane (exact for parallel lanes, the local value on curves).
    """
    ego_p, ego_v, obs_p, obs_v, heading = read_observation(obs)
    lane_index, lanes, coords = tracker.locate(ego_p, heading)
    current = lanes.index(lane_index)
    lane = tracker.network.get_lane(lane_index)
    sd, v = to_lane_frame(lane, np.vstack([ego_p, obs_p]), np.vstack([ego_v, obs_v]))
    lane_d = coords[current, 1] - coords[:, 1]
    return Scene(
        ego_sd=sd[0], ego_v=v[0], obs_sd=sd[1:], obs_v=v[1:], lanes=lanes, lane_d=lane_d,
        current=current, lane_width_m=float(lane.width_at(sd[0, 0])), lane=lane,
        heading=heading, speed=float(np.linalg.norm(ego_v)), position=ego_p,
        speed_limit_mps=float(lane.speed_limit) if lane.speed_limit else float("inf"))
