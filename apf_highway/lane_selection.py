"""Lane selection: the highway answer to APF's local minimum behind a slower car.

Pure APF follows a slower leader forever (its force there is purely longitudinal). Each policy
step the selector scores the ego's lane and its neighbours by

    cost_k = -free_speed_k + lane_potential_gain * U_k,

where free_speed_k is the speed the lane's leader allows within `lookahead_m` and U_k the total
obstacle potential at the lane centre beside the ego (the shape-dependent part: a field that
reaches further back makes the ego leave earlier). The ego moves to an adjacent lane only when that
lane is better by `lane_gain_mps` and safe ahead and behind, and aborts a change that turns unsafe.

Emergency (on by default): when braking at the limit cannot stop the ego short of the car ahead,
the neighbour lane with the most room that is safe for a change under way is taken at once.

Gap seeking (off by default: on the tuning seeds it bought 0.13 m/s for 58 % more jerk, see the
README): a neighbour lane also counts as the route to the lanes beyond it (their free speed less
`lane_gain_mps` per extra lane), and when the better neighbour lane is unsafe only because its car
beside or just ahead of the ego leaves too short a front gap (and the lane is clear far enough
behind), the ego's speed is capped at that car's speed less `seek_dv_mps`, so it drops back into
the gap behind it instead of riding alongside.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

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


def route_value(free: np.ndarray, current: int, penalty_mps: float) -> np.ndarray:
    """Value of each lane as a route away from `current` [m/s]: the best free speed of that lane or
    of a lane beyond it on the same side, less `penalty_mps` per extra lane to cross."""
    value = np.array(free, dtype=float)
    for k in range(1, current):  # left of the ego: lane k - 1 lies beyond lane k
        value[k] = max(value[k], value[k - 1] - penalty_mps)
    for k in range(len(value) - 2, current, -1):  # right of the ego: lane k + 1 lies beyond
        value[k] = max(value[k], value[k + 1] - penalty_mps)
    return value


def seek_speed(nb: Neighbours, k: int, v_ego: float, params: ControllerParams) -> float:
    """Speed cap [m/s] that opens a gap behind lane k's leader, or inf when dropping back would
    not make lane k safe (its front gap is fine, or it lacks room behind for the drop)."""
    needed_front = params.safe_gap_min_m + params.safe_gap_front_s * v_ego
    shortfall = needed_front - nb.gap_front[k]
    if not np.isfinite(nb.gap_front[k]) or shortfall <= 0:
        return np.inf
    needed_rear = params.safe_gap_min_m + params.safe_gap_rear_s * nb.v_rear[k]
    if nb.gap_rear[k] - shortfall < needed_rear:
        return np.inf
    return max(float(nb.v_front[k]) - params.seek_dv_mps, 0.0)


def is_safe(nb: Neighbours, v_ego: float, params: ControllerParams, committed: bool = False
            ) -> np.ndarray:
    """Safe to be in each lane now: gaps above a time gap, and the closing speeds can be absorbed
    (the ego brakes at most b_safe behind the new leader, the new follower likewise).

    committed: for a change under way, the front time gap is not asked for (the ego's own braking
    for its new leader restores it; asking for it would abort every change that accelerates)."""
    g0 = params.safe_gap_min_m
    front_ok = nb.gap_front >= g0 + (0.0 if committed else params.safe_gap_front_s * v_ego)
    rear_ok = nb.gap_rear >= g0 + params.safe_gap_rear_s * nb.v_rear
    # Closing speeds towards the new leader and of the new follower; 0 where there is no car.
    closing_f = np.where(np.isfinite(nb.gap_front), v_ego - nb.v_front, 0.0)
    closing_r = np.where(np.isfinite(nb.gap_rear), nb.v_rear - v_ego, 0.0)
    room_f = np.maximum(np.where(np.isfinite(nb.gap_front), nb.gap_front, 1e9) - g0, 0.1)
    room_r = np.maximum(np.where(np.isfinite(nb.gap_rear), nb.gap_rear, 1e9) - g0, 0.1)
    absorb_f = (closing_f <= 0) | (closing_f**2 / (2 * room_f) <= params.b_safe_mps2)
    absorb_r = (closing_r <= 0) | (closing_r**2 / (2 * room_r) <= params.b_safe_mps2)
    return front_ok & rear_ok & absorb_f & absorb_r


class LaneChoice(NamedTuple):
    """The selector's answer: position of the lane to drive in, and a speed cap [m/s] (inf
    unless the ego is dropping back into a gap)."""

    target: int
    speed_cap_mps: float = np.inf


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
        self.seeking = None  # lane index tuple whose gap the ego is dropping back into
        self.seek_since = -np.inf

    def update(self, scene: Scene, lane_potential: np.ndarray, t: float,
               emergency: bool = False) -> LaneChoice:
        """The lane to drive in (position in `scene.lanes`) and the gap-seeking speed cap.
        lane_potential: (k,) U at each candidate lane centre beside the ego. emergency: braking
        at the limit cannot stop the ego short of the car ahead; then the neighbour lane with the
        most room ahead among those safe for a change under way is taken at once (no cooldown)."""
        current = scene.lanes[scene.current]
        if self.target not in scene.lanes:  # first step, or a new road segment
            self.target = _same_lane_id(self.target, scene.lanes, current)
            self.origin = _same_lane_id(self.origin, scene.lanes, None)
        target_pos = scene.lanes.index(self.target)
        nb = lane_neighbours(scene, self.field)
        if self.target != current:
            still_safe = is_safe(nb, scene.ego_v[0], self.params, committed=True)[target_pos]
            if not still_safe and self.origin in scene.lanes:
                self.target, self.origin = self.origin, None  # abort back to where we came from
            return LaneChoice(scene.lanes.index(self.target))
        self.origin = None
        side = [k for k in (target_pos - 1, target_pos + 1) if 0 <= k < len(scene.lanes)]
        if emergency and self.params.lane_change and self.params.emergency_lane_change:
            escape = is_safe(nb, scene.ego_v[0], self.params, committed=True)
            room = [k for k in side if escape[k]]  # each asks less than b_safe of the brakes
            if room:
                return self._change(scene, max(room, key=lambda k: nb.gap_front[k]), t)
        cooling_down = t - self.last_change_t < self.params.lane_change_cooldown_s
        if not self.params.lane_change or cooling_down:
            return LaneChoice(target_pos)
        p = self.params
        safe = is_safe(nb, scene.ego_v[0], p)
        value = free_speed(nb, p.v_des_mps, p)
        if p.gap_seek:
            value = route_value(value, target_pos, p.lane_gain_mps)
        costs = -value + p.lane_potential_gain * np.minimum(lane_potential, 10.0)
        seeking = scene.lanes.index(self.seeking) if self.seeking in scene.lanes else None
        for k in sorted(side, key=lambda k: costs[k]):
            if safe[k] and (k == seeking or costs[k] < costs[target_pos] - p.lane_gain_mps):
                return self._change(scene, k, t)
        if not p.gap_seek:
            return LaneChoice(target_pos)
        return self._seek(scene, nb, value, side, seeking, t)

    def _change(self, scene: Scene, k: int, t: float) -> LaneChoice:
        """Start a change to lane position k."""
        self.origin, self.target = scene.lanes[scene.current], scene.lanes[k]
        self.last_change_t, self.seeking = t, None
        return LaneChoice(k)

    def _seek(self, scene: Scene, nb: Neighbours, value: np.ndarray, side: list,
              seeking: int | None, t: float) -> LaneChoice:
        """Gap seeking, when no change is possible now: a faster route blocked beside the ego
        (judged by speed alone: its potential is high *because* of the blocking car) -> drop back
        into the gap behind, changing as soon as that lane is safe. Seeking starts when the ego's
        lane is slow by its free speed, and goes on while the route beats the ego's leader's speed
        (the gap the ego opens while dropping back raises its free speed, not its leader's), for at
        most `seek_timeout_s`; after it ends, one step passes before a new start."""
        p, current = self.params, scene.current
        if seeking is not None:
            keep = value[seeking] > min(nb.v_front[current], p.v_des_mps) + p.lane_gain_mps
            if not keep or t - self.seek_since > p.seek_timeout_s:
                self.seeking = None
                return LaneChoice(current)
        elif self.seeking is None:
            faster = [k for k in side if value[k] > value[current] + p.lane_gain_mps]
            if faster:
                seeking, self.seek_since = max(faster, key=lambda k: value[k]), t
        self.seeking = None if seeking is None else scene.lanes[seeking]
        if seeking is None:
            return LaneChoice(current)
        return LaneChoice(current, seek_speed(nb, seeking, scene.ego_v[0], p))


def _same_lane_id(index, lanes: tuple, default):
    """The lane of `lanes` with the id of `index` (the same lane on the next road segment)."""
    if index is not None and index[2] < len(lanes):
        return lanes[index[2]]
    return default
