"""Perception: a Kinematics observation + the road network -> the ego's lane-frame scene.

Observation contract (what `highway.make_env` configures): rows of
`presence, x, y, vx, vy, cos_h, sin_h`, unnormalised; row 0 the ego in world coordinates, the
other rows relative to the ego (highway-env's `absolute=False`). Rows with presence 0 or any
non-finite value are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from apf_highway.lane_frame import lane_offset, to_lane_frame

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
    heading_err: ego heading minus the lane heading [rad]; speed: ego speed [m/s].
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
    col = {name: i for i, name in enumerate(features)}
    ego = obs[0]
    if not np.all(np.isfinite(ego)) or ego[col["presence"]] < 0.5:
        raise ObservationError("the ego row of the observation is missing or not finite")
    ego_p = ego[[col["x"], col["y"]]]
    ego_v = ego[[col["vx"], col["vy"]]]
    heading = float(np.arctan2(ego[col["sin_h"]], ego[col["cos_h"]]))
    others = obs[1:]
    keep = (others[:, col["presence"]] > 0.5) & np.all(np.isfinite(others), axis=1)
    others = others[keep]
    obs_p = others[:, [col["x"], col["y"]]] + ego_p
    obs_v = others[:, [col["vx"], col["vy"]]] + ego_v
    return ego_p, ego_v, obs_p, obs_v, heading


def build_scene(obs: np.ndarray, network, lane_index=None) -> Scene:
    """Lane-frame scene of an observation on `network` (highway-env RoadNetwork).

    lane_index: the ego's lane, if the caller already knows it; else the closest lane.
    """
    ego_p, ego_v, obs_p, obs_v, heading = read_observation(obs)
    if lane_index is None:
        lane_index = network.get_closest_lane_index(ego_p, heading)
    lane = network.get_lane(lane_index)
    sd, v = to_lane_frame(lane, np.vstack([ego_p, obs_p]), np.vstack([ego_v, obs_v]))
    lanes = tuple(network.all_side_lanes(lane_index))
    lane_d = np.array([0.0 if li == lane_index else lane_offset(lane, network.get_lane(li), ego_p)
                       for li in lanes])
    s_ego = sd[0, 0]
    return Scene(
        ego_sd=sd[0], ego_v=v[0], obs_sd=sd[1:], obs_v=v[1:], lanes=lanes, lane_d=lane_d,
        current=lanes.index(lane_index), lane_width_m=float(lane.width_at(s_ego)), lane=lane,
        heading=heading, speed=float(np.linalg.norm(ego_v)), position=ego_p)
