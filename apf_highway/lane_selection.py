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
    """Closest cars ahead and behind in one lane: bumper gaps [m] and speeds along s [m/s]."""

    gap_front: float
    v_front: float
    gap_rear: float
    v_rear: float


def lane_neighbours(scene: Scene, d_lane: float, field: FieldParams) -> Neighbours:
    """Leader and follower of the lane whose centre is at `d_lane` (a car counts for every lane
    its footprint overlaps, so a car straddling two lanes blocks both)."""
    ds = scene.obs_sd[:, 0] - scene.ego_sd[0]
    overlap = np.abs(scene.obs_sd[:, 1] - d_lane) < (scene.lane_width_m + field.width_m) / 2
    ahead = overlap & (ds >= 0)
    behind = overlap & (ds < 0)
    inf = float("inf")
    gap_f, v_f, gap_r, v_r = inf, inf, inf, 0.0
    if ahead.any():
        i = np.flatnonzero(ahead)[np.argmin(ds[ahead])]
        gap_f, v_f = float(ds[i] - field.length_m), float(scene.obs_v[i, 0])
    if behind.any():
        i = np.flatnonzero(behind)[np.argmax(ds[behind])]
        gap_r, v_r = float(-ds[i] - field.length_m), float(scene.obs_v[i, 0])
    return Neighbours(gap_f, v_f, gap_r, v_r)


def free_speed(nb: Neighbours, v_des: float, params: ControllerParams) -> float:
    """Speed the lane allows [m/s]: v_des, or the leader's speed plus what the free gap buys
    (gap beyond `safe_gap_min_m`, spread over 4 s), when the leader is within `lookahead_m`."""
    if nb.gap_front > params.lookahead_m:
        return v_des
    return min(v_des, nb.v_front + max(nb.gap_front - params.safe_gap_min_m, 0.0) / 4.0)


def is_safe(nb: Neighbours, v_ego: float, params: ControllerParams) -> bool:
    """Safe to be in this lane now: gaps above a time gap, and the closing speeds can be absorbed
    (the ego brakes at most b_safe behind the new leader, the new follower likewise)."""
    g0 = params.safe_gap_min_m

    def absorbable(closing: float, gap: float) -> bool:
        return closing <= 0 or closing**2 / (2 * max(gap - g0, 0.1)) <= params.b_safe_mps2

    front_ok = nb.gap_front >= g0 + params.safe_gap_front_s * v_ego
    rear_ok = nb.gap_rear >= g0 + params.safe_gap_rear_s * nb.v_rear
    return bool(front_ok and rear_ok and absorbable(v_ego - nb.v_front, nb.gap_front)
                and absorbable(nb.v_rear - v_ego, nb.gap_rear))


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
        if self.target not in scene.lanes:  # new road segment, or first step
            self.target, self.origin = current, None
        target_pos = scene.lanes.index(self.target)
        if self.target != current:
            nb = lane_neighbours(scene, scene.lane_d[target_pos], self.field)
            if not is_safe(nb, scene.ego_v[0], self.params) and self.origin in scene.lanes:
                self.target, self.origin = self.origin, None  # abort back to where we came from
            return scene.lanes.index(self.target)
        self.origin = None
        cooling_down = t - self.last_change_t < self.params.lane_change_cooldown_s
        if not self.params.lane_change or cooling_down:
            return target_pos
        costs = self._costs(scene, lane_potential)
        best = target_pos
        for k in (target_pos - 1, target_pos + 1):
            if 0 <= k < len(scene.lanes) and costs[k] < costs[best] - self.params.lane_gain_mps:
                nb = lane_neighbours(scene, scene.lane_d[k], self.field)
                if is_safe(nb, scene.ego_v[0], self.params):
                    best = k
        if best != target_pos:
            self.origin, self.target, self.last_change_t = current, scene.lanes[best], t
        return best

    def _costs(self, scene: Scene, lane_potential: np.ndarray) -> np.ndarray:
        speeds = np.array([
            free_speed(lane_neighbours(scene, d, self.field), self.params.v_des_mps, self.params)
            for d in scene.lane_d])
        return -speeds + self.params.lane_potential_gain * np.minimum(lane_potential, 10.0)
