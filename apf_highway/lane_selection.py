"""Lane selection: the highway answer to APF's local minimum behind a slower car.

Pure APF follows a slower leader forever (its force there is purely longitudinal). Each policy
step the selector scores the ego's lane and its neighbours by

    cost_k = -free_speed_k + lane_potential_gain * U_k,

where free_speed_k is the speed the lane's leader allows within `lookahead_m` and U_k the total
obstacle potential at the lane centre beside the ego (the shape-dependent part: a field that
reaches further back makes the ego leave earlier). It moves to an adjacent lane only when that lane
is better by `lane_gain_mps` and safe ahead and behind, and aborts a change that turns unsafe.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from apf_highway.params import ControllerParams, FieldParams
from apf_highway.scene import Scene


@dataclass(frozen=True)
class Neighbours:
    """Closest cars ahead and behind in each candidate lane, arrays of shape (k,): bumper gaps
    [m] (inf when there is none) and speeds along s [m/s]."""

    gap_front: np.ndarray
    v_front: np.ndarray
    gap_rear: np.ndarray
    v_rear: np.ndarray


def lane_neighbours(scene: Scene, field: FieldParams) -> Neighbours:
    """Leader and follower in every lane of `scene.lane_d` (a car counts for every lane its
    footprint overlaps, so a car straddling two lanes blocks both)."""
    ds = scene.obs_sd[:, 0] - scene.ego_sd[0]
    half = (scene.lane_width_m + field.width_m) / 2
    overlap = np.abs(scene.obs_sd[None, :, 1] - scene.lane_d[:, None]) < half
    k = len(scene.lane_d)
    if ds.size == 0:
        inf = np.full(k, np.inf)
        return Neighbours(inf, inf, inf, np.zeros(k))
    rows = np.arange(k)
    ahead = np.where(overlap & (ds >= 0), ds, np.inf)
    behind = np.where(overlap & (ds < 0), -ds, np.inf)
    i_f, i_r = ahead.argmin(axis=1), behind.argmin(axis=1)
    dist_f, dist_r = ahead[rows, i_f], behind[rows, i_r]
    v = scene.obs_v[:, 0]
    return Neighbours(gap_front=dist_f - field.length_m,
                      v_front=np.where(np.isfinite(dist_f), v[i_f], np.inf),
                      gap_rear=dist_r - field.length_m,
                      v_rear=np.where(np.isfinite(dist_r), v[i_r], 0.0))


def free_speed(nb: Neighbours, v_des: float, params: ControllerParams) -> np.ndarray:
    """Speed each lane allows [m/s]: v_des, or the leader's speed plus what the free gap buys
    (gap beyond `safe_gap_min_m`, spread over 4 s), when the leader is within `lookahead_m`."""
    limited = nb.v_front + np.maximum(nb.gap_front - params.safe_gap_min_m, 0.0) / 4.0
    return np.where(nb.gap_front > params.lookahead_m, v_des, np.minimum(v_des, limited))


def is_safe(nb: Neighbours, v_ego: float, params: ControllerParams) -> np.ndarray:
    """Safe to be in each lane now: gaps above a time gap, and the closing speeds can be absorbed
    (the ego brakes at most b_safe behind the new leader, the new follower likewise)."""
    g0 = params.safe_gap_min_m
    front_ok = nb.gap_front >= g0 + params.safe_gap_front_s * v_ego
    rear_ok = nb.gap_rear >= g0 + params.safe_gap_rear_s * nb.v_rear
    # Closing speeds towards the new leader and of the new follower; 0 where there is no car.
    closing_f = np.where(np.isfinite(nb.gap_front), v_ego - nb.v_front, 0.0)
    closing_r = np.where(np.isfinite(nb.gap_rear), nb.v_rear - v_ego, 0.0)
    room_f = np.maximum(np.where(np.isfinite(nb.gap_front), nb.gap_front, 1e9) - g0, 0.1)
    room_r = np.maximum(np.where(np.isfinite(nb.gap_rear), nb.gap_rear, 1e9) - g0, 0.1)
    absorb_f = (closing_f <= 0) | (closing_f**2 / (2 * room_f) <= params.b_safe_mps2)
    absorb_r = (closing_r <= 0) | (closing_r**2 / (2 * room_r) <= params.b_safe_mps2)
    return front_ok & rear_ok & absorb_f & absorb_r


class LaneSelector:
    """Keeps the target lane across policy steps (hysteresis, cooldown, abort)."""

    def __init__(self, params: ControllerParams, field: FieldParams) -> None:
        self.params = params
        self.field = field
        self.reset()

    def reset(self) -> None:
        self.target = None  # lane index tuple
        self.origin = None
        self.last_change_t = -np.inf

    def update(self, scene: Scene, lane_potential: np.ndarray, t: float) -> int:
        """Position in `scene.lanes` of the lane to drive in. lane_potential: (k,) U at each
        candidate lane centre beside the ego."""
        current = scene.lanes[scene.current]
        if self.target not in scene.lanes:  # first step, or a new road segment
            self.target = _same_lane_id(self.target, scene.lanes, current)
            self.origin = _same_lane_id(self.origin, scene.lanes, None)
        target_pos = scene.lanes.index(self.target)
        nb = lane_neighbours(scene, self.field)
        safe = is_safe(nb, scene.ego_v[0], self.params)
        if self.target != current:
            if not safe[target_pos] and self.origin in scene.lanes:
                self.target, self.origin = self.origin, None  # abort back to where we came from
            return scene.lanes.index(self.target)
        self.origin = None
        cooling_down = t - self.last_change_t < self.params.lane_change_cooldown_s
        if not self.params.lane_change or cooling_down:
            return target_pos
        costs = (-free_speed(nb, self.params.v_des_mps, self.params)
                 + self.params.lane_potential_gain * np.minimum(lane_potential, 10.0))
        best = target_pos
        for k in (target_pos - 1, target_pos + 1):
            if 0 <= k < len(scene.lanes) and safe[k] \
                    and costs[k] < costs[best] - self.params.lane_gain_mps:
                best = k
        if best != target_pos:
            self.origin, self.target, self.last_change_t = current, scene.lanes[best], t
        return best


def _same_lane_id(index, lanes: tuple, default):
    """The lane of `lanes` with the id of `index` (the same lane on the next road segment)."""
    if index is not None and index[2] < len(lanes):
        return lanes[index[2]]
    return default
