"""Lane selection: the highway answer to APF's local minimum behind a slower car.

Pure APF follows a slower leader forever (its force there is purely longitudinal). Each policy
step the selector scores the ego's lane and its neighbours by

    cost_k = -free_speed_k + lane_potential_gain * U_k,

where free_speed_k is the speed the lane's leader allows within `lookahead_m` and U_k the total
obstacle potential at the lane centre beside the ego (the shape-dependent part: a field that
reaches further back makes the ego leave earlier). The ego moves to an adjacent lane only when that
lane is better by `lane_gain_mps` and safe ahead and behind (behind, a slower follower is asked for
less of the time gap; ahead, optionally, a faster leader), and aborts a change that turns unsafe.

Emergency (on by default): when braking at the limit cannot stop the ego short of the car ahead,
the neighbour lane with the most room that is safe for a change under way is taken at once.

Gap seeking (off by default: with the front-gap fade it is the one lever that moved the speed,
0.4-1.9 m/s on the tuning seeds, for 30-100 % more jerk; see the README's "Known limits"): a
neighbour lane also counts as the route to the lanes beyond it (their free speed less
`lane_gain_mps` per extra lane), and when the better neighbour lane is unsafe only because its car
beside or just ahead of the ego leaves too short a front gap (and the lane is clear far enough
behind), the ego's speed is capped at that car's speed less `seek_dv_mps`, so it drops back into
the gap behind it instead of riding alongside (optionally only once the seek has lasted
`seek_patience_s`).

The functions are compiled (numba): the controller runs them inside its compiled step. `cp` is
`ControllerParams.values`; lanes are positions in the ego road's lanes (`Scene.lanes`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from apf_highway.params import ControllerParams, FieldParams
from apf_highway.scene import Scene


class Neighbours(NamedTuple):
    """Closest cars ahead and behind in each candidate lane, arrays of shape (k,): bumper gaps
    [m] (inf when there is none) and speeds along s [m/s] (inf ahead, 0 behind when none)."""

    gap_front: np.ndarray
    v_front: np.ndarray
    gap_rear: np.ndarray
    v_rear: np.ndarray


class LaneChoice(NamedTuple):
    """The selector's answer: position of the lane to drive in, and a speed cap [m/s] (inf
    unless the ego is dropping back into a gap)."""

    target: int
    speed_cap_mps: float = np.inf


@njit(cache=True)
def neighbours(s_ego, lane_d, obs_sd, obs_v, lane_width, fp):
    """Leader and follower in each lane centred at lane_d (k,) [m], lanes `lane_width` [m] wide:
    a car counts for every lane its footprint overlaps (so a car straddling two lanes blocks
    both); gaps are bumper gaps (centre distance less the car length). fp: `FieldParams.values`."""
    half_overlap = (lane_width + fp.width_m) / 2
    k = lane_d.shape[0]
    gap_front, v_front = np.full(k, np.inf), np.full(k, np.inf)
    gap_rear, v_rear = np.full(k, np.inf), np.zeros(k)
    for j in range(k):
        best_front = best_rear = np.inf
        for i in range(obs_sd.shape[0]):
            if abs(obs_sd[i, 1] - lane_d[j]) >= half_overlap:
                continue
            ds = obs_sd[i, 0] - s_ego
            if 0 <= ds < best_front:
                best_front, v_front[j] = ds, obs_v[i, 0]
            elif ds < 0 and -ds < best_rear:
                best_rear, v_rear[j] = -ds, obs_v[i, 0]
        gap_front[j], gap_rear[j] = best_front - fp.length_m, best_rear - fp.length_m
    return Neighbours(gap_front, v_front, gap_rear, v_rear)


def lane_neighbours(scene: Scene, field: FieldParams) -> Neighbours:
    """`neighbours` of every lane of a scene."""
    return neighbours(scene.ego_sd[0], scene.lane_d, scene.obs_sd, scene.obs_v,
                      scene.lane_width_m, field.values)


@njit(cache=True)
def free_speed(nb, v_des, cp):
    """Speed each lane allows [m/s]: v_des, or the leader's speed plus what the free gap buys
    (gap beyond `safe_gap_min_m`, spread over 4 s), when the leader is within `lookahead_m`."""
    out = np.empty(nb.gap_front.shape[0])
    for j in range(out.shape[0]):
        limited = nb.v_front[j] + max(nb.gap_front[j] - cp.safe_gap_min_m, 0.0) / 4.0
        out[j] = v_des if nb.gap_front[j] > cp.lookahead_m else min(v_des, limited)
    return out


@njit(cache=True)
def route_value(free, current, penalty_mps):
    """Value of each lane as a route away from `current` [m/s]: the best free speed of that lane or
    of a lane beyond it on the same side, less `penalty_mps` per extra lane to cross."""
    value = free.copy()
    for k in range(1, current):  # left of the ego: lane k - 1 lies beyond lane k
        value[k] = max(value[k], value[k - 1] - penalty_mps)
    for k in range(len(value) - 2, current, -1):  # right of the ego: lane k + 1 lies beyond
        value[k] = max(value[k], value[k + 1] - penalty_mps)
    return value


@njit(cache=True)
def _time_gap_share(closing, fade):
    """Share of a lane-change time gap asked of a car whose gap to the ego closes at `closing`
    [m/s] (negative: it opens): 1 for a gap that closes or holds, falling linearly to 0 for one
    opening at `fade` [m/s] (an opening gap only grows; the minimum gap is still asked). Always 1
    when fade is 0."""
    if fade <= 0:
        return 1.0
    return min(max(1.0 + closing / fade, 0.0), 1.0)


@njit(cache=True)
def seek_speed(nb, k, v_ego, cp):
    """Speed cap [m/s] that opens a gap behind lane k's leader, or inf when dropping back would
    not make lane k safe (its front gap is fine, or it lacks room behind for the drop). The gaps
    asked are those of `lane_checks`."""
    front_asked, rear_asked, _, _ = gaps_asked(nb, k, v_ego, cp)
    shortfall = front_asked - nb.gap_front[k]
    if not math.isfinite(nb.gap_front[k]) or shortfall <= 0:
        return np.inf
    if nb.gap_rear[k] - shortfall < rear_asked:
        return np.inf
    return max(nb.v_front[k] - cp.seek_dv_mps, 0.0)


@njit(cache=True)
def gaps_asked(nb, j, v_ego, cp, committed=False):
    """The bumper gaps [m] a change into lane j asks ahead and behind, and the speeds [m/s] at
    which those gaps close (0 with no car). Each is `safe_gap_min_m` plus a time gap (ahead
    `safe_gap_front_s` x v_ego, none for a change under way; behind `safe_gap_rear_s` x the
    follower's speed) that fades for a car the ego pulls away from (`_time_gap_share`)."""
    closing_f = v_ego - nb.v_front[j] if math.isfinite(nb.gap_front[j]) else 0.0
    closing_r = nb.v_rear[j] - v_ego if math.isfinite(nb.gap_rear[j]) else 0.0
    front_share = 0.0 if committed else _time_gap_share(closing_f, cp.safe_gap_front_fade_mps)
    front = cp.safe_gap_min_m + front_share * cp.safe_gap_front_s * v_ego
    rear = cp.safe_gap_min_m + _time_gap_share(closing_r, cp.safe_gap_rear_fade_mps) * (
        cp.safe_gap_rear_s * nb.v_rear[j])
    return front, rear, closing_f, closing_r


# The lane-change checks, in the order `lane_checks` returns them.
FRONT_GAP, REAR_GAP, FRONT_CLOSING, REAR_CLOSING = range(4)


@njit(cache=True)
def lane_checks(nb, j, v_ego, cp, committed=False):
    """Lane j's lane-change checks, a tuple of 4 booleans: FRONT_GAP, REAR_GAP (the gaps at least
    `gaps_asked`), FRONT_CLOSING, REAR_CLOSING (the closing speeds can be absorbed: the ego brakes
    at most b_safe behind the new leader, the new follower likewise).

    committed: for a change under way, the front time gap is not asked for (the ego's own braking
    for its new leader restores it; asking for it would abort every change that accelerates)."""
    g0 = cp.safe_gap_min_m
    gap_f, gap_r = nb.gap_front[j], nb.gap_rear[j]
    front_asked, rear_asked, closing_f, closing_r = gaps_asked(nb, j, v_ego, cp, committed)
    front_gap, rear_gap = gap_f >= front_asked, gap_r >= rear_asked
    front_closing = closing_f <= 0 or closing_f**2 / (2 * max(gap_f - g0, 0.1)) <= cp.b_safe_mps2
    rear_closing = closing_r <= 0 or closing_r**2 / (2 * max(gap_r - g0, 0.1)) <= cp.b_safe_mps2
    return front_gap, rear_gap, front_closing, rear_closing


@njit(cache=True)
def is_safe(nb, v_ego, cp, committed=False):
    """Safe to be in each lane now (k,): every check of `lane_checks` passes."""
    safe = np.empty(nb.gap_front.shape[0], dtype=np.bool_)
    for j in range(safe.shape[0]):
        front_gap, rear_gap, front_closing, rear_closing = lane_checks(nb, j, v_ego, cp,
                                                                       committed)
        safe[j] = front_gap and rear_gap and front_closing and rear_closing
    return safe


# The selector's state between steps, a float vector (lanes as positions, -1 for none).
TARGET, ORIGIN, LAST_CHANGE_T, SEEKING, SEEK_SINCE = range(5)


def initial_state() -> np.ndarray:
    """State of a selector before its first step: no target, no change yet, not seeking."""
    return np.array([-1.0, -1.0, -np.inf, -1.0, -np.inf])


@njit(cache=True)
def select_lane(state, current, nb, v_ego, lane_potential, t, emergency, cp):
    """The lane to drive in (position) and the gap-seeking speed cap [m/s]; updates `state`.

    current: the ego's lane; lane_potential: (k,) U at each lane centre beside the ego; t [s];
    emergency: braking at the limit cannot stop the ego short of the car ahead; then the neighbour
    lane with the most room ahead among those safe for a change under way is taken at once (no
    cooldown). A stored lane beyond this road's lanes (a new road segment) falls back to the
    ego's lane.
    """
    k = nb.gap_front.shape[0]
    target, origin = int(state[TARGET]), int(state[ORIGIN])
    if not 0 <= target < k:  # first step, or a road with fewer lanes
        target, origin = current, (origin if origin < k else -1)
    if target != current:  # a change under way: keep it while safe, else abort
        if not is_safe(nb, v_ego, cp, True)[target] and origin >= 0:
            target, origin = origin, -1
        state[TARGET], state[ORIGIN] = target, origin
        return target, np.inf
    state[TARGET], state[ORIGIN] = target, -1
    left, right = target - 1, target + 1
    if emergency and cp.lane_change and cp.emergency_lane_change:
        escape = is_safe(nb, v_ego, cp, True)  # each asks less than b_safe of the brakes
        best = -1
        for side in (left, right):
            if 0 <= side < k and escape[side] and (
                    best < 0 or nb.gap_front[side] > nb.gap_front[best]):
                best = side
        if best >= 0:
            return _change(state, current, best, t), np.inf
    if not cp.lane_change or t - state[LAST_CHANGE_T] < cp.lane_change_cooldown_s:
        return target, np.inf
    safe = is_safe(nb, v_ego, cp, False)
    value = free_speed(nb, cp.v_des_mps, cp)
    if cp.gap_seek:
        value = route_value(value, target, cp.lane_gain_mps)
    cost_left, cost_right, cost_here = (_lane_cost(value, lane_potential, left, cp),
                                        _lane_cost(value, lane_potential, right, cp),
                                        _lane_cost(value, lane_potential, target, cp))
    seeking = int(state[SEEKING]) if state[SEEKING] < k else -1
    by_cost = ((right, cost_right), (left, cost_left)) if right < k and (
        left < 0 or cost_right < cost_left) else ((left, cost_left), (right, cost_right))
    for side, cost in by_cost:
        if 0 <= side < k and safe[side] and (
                side == seeking or cost < cost_here - cp.lane_gain_mps):
            return _change(state, current, side, t), np.inf
    if not cp.gap_seek:
        return target, np.inf
    return current, _seek(state, current, nb, value, v_ego, seeking, t, cp)


@njit(cache=True)
def _lane_cost(value, lane_potential, k, cp):
    """cost_k = -value_k + lane_potential_gain * min(U_k, 10) [m/s]; 0 for a lane off the road."""
    if not 0 <= k < value.shape[0]:
        return 0.0
    return -value[k] + cp.lane_potential_gain * min(lane_potential[k], 10.0)


@njit(cache=True)
def _change(state, current, k, t):
    """Start a change from `current` to lane k at time t [s]; returns k."""
    state[TARGET], state[ORIGIN], state[LAST_CHANGE_T], state[SEEKING] = k, current, t, -1
    return k


@njit(cache=True)
def _seek(state, current, nb, value, v_ego, seeking, t, cp):
    """Gap seeking, when no change is possible now: a faster route blocked beside the ego
    (judged by speed alone: its potential is high *because* of the blocking car) -> drop back
    into the gap behind, changing as soon as that lane is safe. Seeking starts when the ego's
    lane is slow by its free speed, and goes on while the route beats the ego's leader's speed
    (the gap the ego opens while dropping back raises its free speed, not its leader's), for at
    most `seek_timeout_s`; after it ends, one step passes before a new start. The ego drops back
    only once a seek has lasted `seek_patience_s` (most blocks clear by themselves: the car
    beside is passed or pulls away). Returns the speed cap [m/s] (inf when not dropping back)."""
    if seeking >= 0:
        keep = value[seeking] > min(nb.v_front[current], cp.v_des_mps) + cp.lane_gain_mps
        if not keep or t - state[SEEK_SINCE] > cp.seek_timeout_s:
            state[SEEKING] = -1
            return np.inf
    elif state[SEEKING] < 0:  # (a seek on a lane this road does not have ends here)
        for side in (current - 1, current + 1):
            if 0 <= side < value.shape[0] and value[side] > value[current] + cp.lane_gain_mps and (
                    seeking < 0 or value[side] > value[seeking]):
                seeking = side
        if seeking >= 0:
            state[SEEK_SINCE] = t
    state[SEEKING] = seeking
    if seeking < 0 or t - state[SEEK_SINCE] < cp.seek_patience_s:
        return np.inf
    return seek_speed(nb, seeking, v_ego, cp)


class LaneSelector:
    """Keeps the target lane across policy steps (hysteresis, cooldown, abort): the state that
    `select_lane` reads and updates."""

    def __init__(self, params: ControllerParams, field: FieldParams) -> None:
        self.params = params
        self.field = field
        self.reset()

    def reset(self) -> None:
        self.state = initial_state()

    def update(self, scene: Scene, lane_potential: np.ndarray, t: float,
               emergency: bool = False) -> LaneChoice:
        """`select_lane` for a scene: the lane to drive in and the gap-seeking speed cap."""
        nb = lane_neighbours(scene, self.field)
        target, cap = select_lane(self.state, scene.current, nb, float(scene.ego_v[0]),
                                  np.asarray(lane_potential, dtype=float), float(t), emergency,
                                  self.params.values)
        return LaneChoice(int(target), float(cap))
