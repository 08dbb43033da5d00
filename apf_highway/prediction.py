"""Cars predicted along their lanes: every observed car matched to a lane of the road network,
and its future on that lane and on each lane it may take next (a branch each).

Every car in highway-env follows lanes; a straight line is right for it only on a straight
road. `LaneMap` samples the network's lanes every `SAMPLE_M` once per episode and, for each
lane, the chains of samples that run on through every sequence of next lanes (`BRANCH_M` ahead
at most, `MAX_BRANCHES` of them). `LaneMap.predict` matches each observed car to the nearest
sample whose heading is within `MATCH_HEADING_RAD` of the car's and places it, at each time of
a grid, anywhere in a band about its constant-speed position: from braking at
`band_accel_mps2` (to a stop at most) to accelerating at it (up to the larger of its speed and
its lane's limit). The band's points are where `step.gap_clear` judges the car's field.

A car matched to no lane (off the road, crashed and turned across) gets no prediction; the
step then judges it as it stands (`step.conflicts`). No highway_env import: the network and its
lanes are duck-typed.
"""

from __future__ import annotations

import math

import numpy as np

from apf_highway.step import PRED_COLUMNS, PRED_HEADING, PRED_SPEED, PRED_X, PRED_Y

SAMPLE_M = 1.0
"""Spacing of the lane samples [m]."""
BRANCH_M = 150.0
"""A branch runs on this far past the end of the car's own lane at most [m]."""
MAX_BRANCHES = 8
"""Branches kept per lane (the network's next lanes in their order) [-]."""
MATCH_DISTANCE_M = 3.0
"""A car is on a lane when its centre is within this of one of the lane's samples [m]."""
MATCH_HEADING_RAD = math.pi / 4
"""... and its heading within this of the lane's there [rad]."""
BAND_POINTS = 5
"""Points of the band a car may be in at each time (from its slowest to its fastest) [-]."""


class LaneMap:
    """The network's lanes, sampled, and the branches that continue each of them."""

    def __init__(self, network) -> None:
        xy, heading, limit, lane_of = [], [], [], []
        first: dict[tuple, int] = {}
        count: dict[tuple, int] = {}
        indexes = [(a, b, k) for a, ends in network.graph.items() for b, lanes in ends.items()
                   for k in range(len(lanes))]
        for index in indexes:
            lane = network.get_lane(index)
            s = np.arange(0.0, lane.length, SAMPLE_M)
            first[index], count[index] = len(heading), len(s)
            for s_m in s:
                xy.append(lane.position(s_m, 0.0))
                heading.append(lane.heading_at(s_m))
                limit.append(lane.speed_limit or math.inf)
                lane_of.append(len(first) - 1)
        self.xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        self.heading = np.asarray(heading, dtype=np.float64)
        self.speed_limit = np.asarray(limit, dtype=np.float64)
        self.lane_of = np.asarray(lane_of, dtype=np.int64)
        self.indexes = indexes
        own = {index: np.arange(first[index], first[index] + count[index]) for index in indexes}
        self.branches = [self._chains(network, index, own) for index in indexes]

    @staticmethod
    def _next_lanes(network, index) -> list[tuple]:
        """The lanes a car on lane `index` may drive onto at its end: on every road that leaves
        its end node, the lane of its own id if the road has one, else each of its lanes."""
        _from, to, k = index
        out = []
        for nxt, lanes in network.graph.get(to, {}).items():
            ids = [k] if k < len(lanes) else range(len(lanes))
            out.extend((to, nxt, i) for i in ids)
        return out

    def _chains(self, network, index, own) -> list[np.ndarray]:
        """Sample indexes of each branch from lane `index`'s start: the lane, then each
        sequence of next lanes up to `BRANCH_M` past its end (at most `MAX_BRANCHES`)."""
        done: list[np.ndarray] = []
        todo = [([index], 0.0)]
        while todo and len(done) < MAX_BRANCHES:
            lanes, beyond = todo.pop(0)
            nexts = self._next_lanes(network, lanes[-1]) if beyond < BRANCH_M else []
            nexts = [n for n in nexts if n not in lanes]  # no loop back onto the branch
            if not nexts:
                done.append(np.concatenate([own[i] for i in lanes]))
                continue
            for n in nexts:
                todo.append(([*lanes, n], beyond + network.get_lane(n).length))
        done.extend(np.concatenate([own[i] for i in lanes]) for lanes, _ in todo)
        return done[:MAX_BRANCHES]

    def match(self, x: float, y: float, heading: float) -> tuple[int, int]:
        """(lane number, sample index on that lane's branches) of a car at (x, y) [m] heading
        `heading` [rad], or (-1, -1) when it is on no lane."""
        d2 = (self.xy[:, 0] - x) ** 2 + (self.xy[:, 1] - y) ** 2
        turn = np.abs(np.angle(np.exp(1j * (self.heading - heading))))
        d2[turn > MATCH_HEADING_RAD] = np.inf
        best = int(np.argmin(d2))
        if d2[best] > MATCH_DISTANCE_M ** 2:
            return -1, -1
        lane = int(self.lane_of[best])
        return lane, best - int(self.branches[lane][0][0])

    def predict(self, obs: np.ndarray, times_s: np.ndarray, band_accel_mps2: float
                ) -> np.ndarray:
        """Where each car of an ego-relative Kinematics observation `obs` may be at each time
        of `times_s` [s] on each of its branches: an array (cars, MAX_BRANCHES, times,
        BAND_POINTS, PRED_COLUMNS), NaN where there is no prediction (row 0, the ego, absent
        rows, cars on no lane, branches it has not, times past a branch's end)."""
        out = np.full((obs.shape[0], MAX_BRANCHES, len(times_s), BAND_POINTS, PRED_COLUMNS),
                      np.nan)
        ex, ey, evx, evy = obs[0, 1:5]
        t = np.asarray(times_s, dtype=np.float64)
        for i in range(1, obs.shape[0]):
            if obs[i, 0] <= 0.5:
                continue
            x, y = obs[i, 1] + ex, obs[i, 2] + ey
            vx, vy = obs[i, 3] + evx, obs[i, 4] + evy
            lane, at = self.match(x, y, math.atan2(obs[i, 6], obs[i, 5]))
            if lane < 0:
                continue
            v = math.hypot(vx, vy)
            cap = max(v, float(self.speed_limit[self.branches[lane][0][at]]))
            a = band_accel_mps2
            t_up = min((cap - v) / a, 1e9) if a > 0 else np.inf
            fast = np.where(t < t_up, v * t + a * t * t / 2,
                            v * t_up + a * t_up * t_up / 2 + cap * (t - t_up))
            t_stop = v / a if a > 0 else np.inf
            slow = np.where(t < t_stop, v * t - a * t * t / 2, v * t_stop / 2)
            speed = np.linspace(np.maximum(v - a * t, 0.0), np.minimum(v + a * t, cap),
                                BAND_POINTS, axis=-1)
            ahead = np.linspace(slow, fast, BAND_POINTS, axis=-1)  # [times, band] [m]
            steps = np.rint(ahead / SAMPLE_M).astype(np.int64) + at
            for b, chain in enumerate(self.branches[lane]):
                inside = steps < len(chain)
                k = chain[np.minimum(steps, len(chain) - 1)]
                out[i, b, :, :, PRED_X] = np.where(inside, self.xy[k, 0], np.nan)
                out[i, b, :, :, PRED_Y] = np.where(inside, self.xy[k, 1], np.nan)
                out[i, b, :, :, PRED_HEADING] = np.where(inside, self.heading[k], np.nan)
                out[i, b, :, :, PRED_SPEED] = np.where(inside, speed, np.nan)
        return out
