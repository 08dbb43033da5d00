"""Hindsight on a recorded episode: would a given braking of the ego, from the reset, have kept
it behind a car ahead as that car actually drove?

`Recording` keeps every car's lane, position and speed at the reset and every car's position at
each frame (an `episode.drive` frame hook). `braked_into` replays a braking profile of the ego
along its lane at the reset against one car's recorded positions (hit, no hit, or undecided
when the recording ends first); `closes` replays it against a car assumed to brake by a given
profile. The profiles are distances travelled [m] after t [s] from a speed v0 [m/s]:
`constant_braking` (the road's limit, for `apf_highway/tools/collision_causes.py`) and
`jerk_limited_braking` (`COMFORTABLE_BRAKING`: the hardest braking within nuPlan's comfort
bounds, for `apf_highway.tools.comfort_breaches` and `spawn_gaps.py`). The car ahead is taken
not to
react to the ego behind it, which holds for highway-env's IDM cars in their own lane.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from apf_highway import comfort

Profile = Callable[[float, float], float]
"""Distance [m] travelled after t [s] from the speed v0 [m/s]: profile(t, v0)."""


class Recording:
    """Frame hook for `episode.drive(env, driver, obs, on_frame)`: `spawn` maps each car's id to
    (lane index, position [m], speed [m/s]) at the first frame (after the driver's reset, which
    may replace the ego); `track` is (time [s], {car id: position [m]}) at every frame."""

    def __init__(self) -> None:
        self.spawn: dict[int, tuple[tuple, np.ndarray, float]] = {}
        self.track: list[tuple[float, dict[int, np.ndarray]]] = []

    def __call__(self, env, driver=None) -> None:
        core = env.unwrapped
        if not self.spawn:
            self.spawn = {id(v): (tuple(v.lane_index), v.position.copy(), float(v.speed))
                          for v in core.road.vehicles}
        self.track.append((float(core.time),
                           {id(v): v.position.copy() for v in core.road.vehicles}))

    def gap_at_reset(self, ego, other) -> float:
        """Bumper gap [m] from the ego to `other` along the ego's lane at the reset."""
        lane = ego.road.network.get_lane(self.spawn[id(ego)][0])
        s_ego, s_other = (lane.local_coordinates(self.spawn[id(v)][1])[0] for v in (ego, other))
        return s_other - s_ego - (ego.LENGTH + other.LENGTH) / 2

    def car_ahead(self, ego, vehicles):
        """The nearest car that was ahead of the ego in its lane at the reset, or None."""
        if id(ego) not in self.spawn:
            return None
        lane_index, ego_xy, _ = self.spawn[id(ego)]
        lane = ego.road.network.get_lane(lane_index)
        s_ego = lane.local_coordinates(ego_xy)[0]
        ahead = [(lane.local_coordinates(self.spawn[id(v)][1])[0] - s_ego, v) for v in vehicles
                 if v is not ego and id(v) in self.spawn and self.spawn[id(v)][0] == lane_index]
        ahead = [(ds, v) for ds, v in ahead if ds > 0]
        return min(ahead, key=lambda item: item[0])[1] if ahead else None


def constant_braking(decel_mps2: float) -> Profile:
    """Braking at decel [m/s^2] from the first instant to a stop."""
    def travelled(t: float, v0: float) -> float:
        t = min(t, v0 / decel_mps2)
        return v0 * t - decel_mps2 * t * t / 2
    return travelled


def jerk_limited_braking(decel_mps2: float, jerk_mps3: float) -> Profile:
    """From zero acceleration, the deceleration grows at jerk [m/s^3] up to decel [m/s^2] and
    stays there to a stop: the hardest braking within both bounds."""
    ramp_s = decel_mps2 / jerk_mps3

    def travelled(t: float, v0: float) -> float:
        ramp_drop = jerk_mps3 * ramp_s * ramp_s / 2  # speed lost over the whole ramp
        if v0 <= ramp_drop:  # stops during the ramp, at v0 = jerk t^2 / 2
            t = min(t, math.sqrt(2 * v0 / jerk_mps3))
            return v0 * t - jerk_mps3 * t ** 3 / 6
        if t <= ramp_s:
            return v0 * t - jerk_mps3 * t ** 3 / 6
        v1 = v0 - ramp_drop
        s1 = v0 * ramp_s - jerk_mps3 * ramp_s ** 3 / 6
        tau = min(t - ramp_s, v1 / decel_mps2)
        return s1 + v1 * tau - decel_mps2 * tau * tau / 2
    return travelled


def closes(gap_m: float, v_ego: float, ego: Profile, v_other: float, other: Profile,
           step_s: float = 0.01) -> bool:
    """A car `gap_m` [m] ahead (bumper gap) at v_other [m/s] brakes by `other` while the ego, at
    v_ego, brakes by `ego`: does the gap close before the ego stops? Checked every step_s [s]."""
    t, moved = 0.0, -1.0
    while True:
        travelled = ego(t, v_ego)
        if gap_m + other(t, v_other) - travelled <= 0:
            return True
        if travelled <= moved:  # the ego has stopped
            return False
        moved, t = travelled, t + step_s


COMFORTABLE_BRAKING = jerk_limited_braking(-comfort.MIN_LON_ACCEL_MPS2,
                                           comfort.MAX_ABS_LON_JERK_MPS3)
"""The hardest braking within nuPlan's comfort bounds: 4.13 m/s^3 up to 4.05 m/s^2."""


def braked_into(recording: Recording, ego, other, profile: Profile) -> bool | None:
    """Braking by `profile` from its speed at the reset, along its lane then, would the ego have
    hit `other` as that car actually drove (`other` ahead in that lane at the reset)? True: a hit
    within the recording, judged as highway-env does (the bumper gap would close within the next
    frame at the present closing rate). None, undecided: the recording ends (an episode ends at
    the ego's own crash) while the replayed ego still moves and the gap still closes. False
    otherwise: no hit, `other` not ahead in the lane at the reset, or off the road."""
    spawn = recording.spawn
    if id(other) not in spawn or id(ego) not in spawn or spawn[id(other)][0] != spawn[id(ego)][0]:
        return False
    lane_index, ego_xy, v0 = spawn[id(ego)]
    lane = ego.road.network.get_lane(lane_index)
    s0 = lane.local_coordinates(ego_xy)[0]
    t0, last_gap, t, closing = recording.track[0][0], math.inf, 0.0, False
    for t, positions in recording.track:
        if id(other) not in positions:
            return False
        gap = (lane.local_coordinates(positions[id(other)])[0] - s0 - profile(t - t0, v0)
               - (ego.LENGTH + other.LENGTH) / 2)
        if gap <= 0 or (math.isfinite(last_gap) and 2 * gap - last_gap <= 0):
            return True
        closing, last_gap = gap < last_gap, gap
    still_moving = profile(t - t0 + 0.1, v0) > profile(t - t0, v0)
    return None if still_moving and closing else False
