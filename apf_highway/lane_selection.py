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

The selector's functions are compiled: they live in `step` (`select_lane`, `is_safe`,
`lane_checks`, `free_speed`, ...), where the controller's compiled step calls them. This module is
their Python face for scenes built in Python. `cp` is `ControllerParams.values`; lanes are
positions in the ego road's lanes (`Scene.lanes`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from apf_highway.fields import SHAPE_CODES
from apf_highway.params import ControllerParams, FieldParams
from apf_highway.scene import Scene
from apf_highway.step import (
    ROLE_COLUMNS,
    ROLE_GOAL_END_M,
    Neighbours,
    initial_state,
    neighbours,
    select_lane,
)


class LaneChoice(NamedTuple):
    """The selector's answer: position of the lane to drive in, and a speed cap [m/s] (inf
    unless the ego is dropping back into a gap)."""

    target: int
    speed_cap_mps: float = np.inf


def lane_neighbours(scene: Scene, field: FieldParams,
                    oncoming_mps: float = ControllerParams().oncoming_speed_mps) -> Neighbours:
    """`step.neighbours` of every lane of a scene."""
    return neighbours(scene.ego_sd[0], scene.lane_d, scene.obs_sd, scene.obs_v,
                      scene.lane_width_m, field.values, oncoming_mps)


class LaneSelector:
    """Keeps the target lane across policy steps (hysteresis, cooldown, abort): the selector
    fields of a `step.STATE_DTYPE` record, which `step.select_lane` reads and updates."""

    def __init__(self, params: ControllerParams, field: FieldParams,
                 shape: str = "focal-relative") -> None:
        self.params = params
        self.field = field
        self.shape = shape
        self.reset()

    def reset(self) -> None:
        self.state = initial_state()

    def update(self, scene: Scene, lane_potential: np.ndarray, t: float,
               emergency: bool = False) -> LaneChoice:
        """`select_lane` for a scene at time t [s]: the lane to drive in and its speed cap
        [m/s] (inf for none; a drop back into a gap, `seek_speed`)."""
        nb = lane_neighbours(scene, self.field, self.params.oncoming_speed_mps)
        self.state[0]["t_s"] = t
        roles = scene.lane_roles
        if roles is None:
            roles = np.zeros((len(scene.lane_d), ROLE_COLUMNS))
            roles[:, ROLE_GOAL_END_M] = np.inf
        v_max = min(self.params.v_des_mps, scene.speed_limit_mps)
        target, cap = select_lane(self.state[0], scene.current, nb, float(scene.ego_v[0]), v_max,
                                  np.asarray(lane_potential, dtype=float), emergency, roles,
                                  float(scene.ego_sd[0]),
                                  np.inf if scene.lane is None else float(
                                      scene.lane.length - scene.ego_sd[0]),
                                  SHAPE_CODES[self.shape],
                                  self.field.values, self.params.values)
        return LaneChoice(int(target), float(cap))
