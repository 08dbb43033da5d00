"""Gap acceptance on a route: the ego commits to a gap and drives through it.

The route step (`step.route_step`) holds the ego short of every conflict a car's field covers,
and a field stretched along a relative velocity covers the path long before and after the car
is there, so the ego refuses gaps that a driver would take. `GapAcceptance` adds the decision to
go: while a conflict holds or slows the ego (`APFController.conflict_m` finite), before the
route's last lane, it predicts every observed car along its lanes (`LaneMap`: the car matched
to a lane of the network, then along that lane and each sequence of lanes it may take next,
anywhere in a band from braking to accelerating at `routes.commit_band_mps2` about its speed)
and the ego along its path as it would go on through (its speed loop at
`routes.commit_k_speed`, the lanes' limits and the curves' caps, no car asking anything),
every `PLAN_DT_S` until the ego's back is `COMMIT_BEYOND_M` past the start of the route's last
lane. When on every branch and band point
every car keeps `routes.commit_gap_m` between its discs and the ego's (three discs of 1.3 m
along each 5 m x 2 m box), the ego **commits**: from then on until it is past that point the
route step sees only the cars it must still not touch (a car ahead on its path, which it
follows; a standing car, which it passes or holds behind; a car whose straight line meets the
ego's way within `IMMINENT_S`), so it does not stop inside the junction or the ring for a
field that covers its path, and its speed loop drives at the gain its way was planned at.

Only on a route that another road's lanes cross or join (`GapAcceptance.crossed`): on one
without (the U-turn) the cars that hold the ego drive its own lanes, and a committed ego,
seeing only the cars ahead on its path and those about to touch it, came within nuPlan's TTC
bound of the others (u-turn-v0 at 25 s: 49 -> 57 % arrived, but TTC within bound in 96 -> 60 %
of episodes, score -0.10): on seeds 1000-1019, 6 of the 7 first breaches were a committed ego
in the curve closing on a slower car 8-10 m ahead in the lane beside it, turned 0.3-0.4 rad
from the ego's heading, on which the projection along the ego's heading runs.

A car matched to no lane, or a car whose prediction cannot be made, refuses the gap: a wrong
prediction can only make the ego wait. Cars behind the ego on its own path are left out (they
follow it). Each step is one compiled call (`step.gap_step`: `commit_plan`, `way_clear`,
`committed_view`); the check runs every CHECK_PERIOD_S while a conflict holds the ego.
"""

from __future__ import annotations

import math

import numpy as np

from apf_highway import step
from apf_highway.step import PATH_CURVATURE, PATH_S, PATH_SPEED_LIMIT, PATH_X, PATH_Y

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
MATCH_SLACK_M = 0.5
"""... and it may be on every lane that comes within this of its nearest sample's distance
[m]."""
PLAN_DT_S = 0.2
"""Time step of the ego's plan and the cars' predictions [s]."""
COMMIT_HORIZON_S = 8.0
"""A commit whose way through takes longer than this is not made [s]."""
COMMIT_BEYOND_M = 5.0
"""The way through ends when the ego's back is this far into the route's last lane [m]."""
CHECK_PERIOD_S = 0.2
"""The gap is checked at most this often [s] (every third policy step at 15 Hz)."""
CROSSING_M = 2.0
"""A lane of another road crosses or joins the route where it comes this near the path's
centre line [m] (a lane beside it, a lane width across, does not)."""
IMMINENT_S = 2.0
"""A committed ego still sees a car whose straight line meets its way within this [s] (a stop
from 10 m/s at highway-env's 6 m/s^2 takes 1.7 s)."""


def committed_k_speed(params) -> float:
    """The speed loop's gain [1/s] of a committed ego: `routes.commit_k_speed`, or
    `road.k_speed` for 0."""
    return params.routes.commit_k_speed or params.road.k_speed


class LaneMap:
    """The network's lanes, sampled every SAMPLE_M, and the branches that continue each of
    them, as the flat tables `step.car_way_gap` reads."""

    def __init__(self, network) -> None:
        xy, heading, limit, sample_lane, lane_first = [], [], [], [], []
        self.indexes = indexes = [(a, b, k) for a, ends in network.graph.items()
                                  for b, lanes in ends.items() for k in range(len(lanes))]
        own: dict[tuple, np.ndarray] = {}
        for number, index in enumerate(indexes):
            lane = network.get_lane(index)
            s = np.arange(0.0, lane.length, SAMPLE_M)
            lane_first.append(len(heading))
            own[index] = np.arange(len(heading), len(heading) + len(s))
            for s_m in s:
                xy.append(lane.position(s_m, 0.0))
                heading.append(lane.heading_at(s_m))
                limit.append(lane.speed_limit or math.inf)
                sample_lane.append(number)
        self.xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        self.heading = np.asarray(heading, dtype=np.float64)
        self.speed_limit = np.asarray(limit, dtype=np.float64)
        self.sample_lane = np.asarray(sample_lane, dtype=np.int64)
        self.lane_first = np.asarray(lane_first, dtype=np.int64)
        chains = [self._chains(network, index, own) for index in indexes]
        counts = [len(c) for c in chains]
        self.lane_chains = np.stack([np.cumsum([0, *counts[:-1]]), counts], axis=1).astype(
            np.int64)
        flat = [chain for lane in chains for chain in lane]
        self.chain_len = np.asarray([len(c) for c in flat], dtype=np.int64)
        self.chain_first = np.concatenate([[0], np.cumsum(self.chain_len)[:-1]]).astype(np.int64)
        self.chain_samples = np.concatenate(flat).astype(np.int64)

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
            todo.extend(([*lanes, n], beyond + network.get_lane(n).length) for n in nexts)
        done.extend(np.concatenate([own[i] for i in lanes]) for lanes, _ in todo)
        return done[:MAX_BRANCHES]

    def gap(self, x: float, y: float, heading: float, speed: float, mine: np.ndarray,
            band_mps2: float) -> float:
        """The smallest disc gap [m] between a car at (x, y) [m] heading `heading` [rad] at
        `speed` [m/s], predicted on every lane it may be on and every branch of it, and the
        ego's discs `mine` (times every PLAN_DT_S, 3, 2) [m] (`step.path_discs`):
        `step.car_way_gap` (-inf for a car on no lane)."""
        return step.car_way_gap(x, y, heading, speed, mine, PLAN_DT_S, band_mps2, -math.inf,
                                *self.tables)

    @property
    def tables(self) -> tuple:
        """The matching tolerances and the tables, in the order the kernels read them."""
        return (MATCH_HEADING_RAD, MATCH_DISTANCE_M, MATCH_SLACK_M, self.xy, self.heading,
                self.speed_limit, self.sample_lane, self.lane_first, self.lane_chains,
                self.chain_first, self.chain_len, self.chain_samples)


class GapAcceptance:
    """One episode's gap acceptance on one route (module docstring)."""

    def __init__(self, network, route, params, ego_length_m: float, dt_s: float) -> None:
        self.map = LaneMap(network)
        self.route = route
        self.table = path = route.table
        self.s = path[:, PATH_S]
        following, routes = params.following, params.routes
        self.a_max, self.k_speed = following.a_max_mps2, committed_k_speed(params)
        self.gap_m, self.band = routes.commit_gap_m, routes.commit_band_mps2
        self.standing_mps = routes.standing_mps
        cap = np.minimum(np.where(np.isfinite(path[:, PATH_SPEED_LIMIT]),
                                  path[:, PATH_SPEED_LIMIT], following.v_des_mps),
                         following.v_des_mps)
        cap = np.minimum(cap, np.sqrt(routes.lateral_accel_max_mps2
                                      / np.maximum(path[:, PATH_CURVATURE], 1e-9)))
        for j in range(len(cap) - 2, -1, -1):  # reached by slowing at curve_decel over the way
            cap[j] = min(cap[j], math.sqrt(cap[j + 1] ** 2 + 2 * routes.curve_decel_mps2 * (
                self.s[j + 1] - self.s[j])))
        self.v_allowed = cap
        self.end_s = route.exit_s_m + ego_length_m / 2 + COMMIT_BEYOND_M
        self.crossed = self._crossed()
        self.committed = False
        self.commits = 0
        self.check_every = max(int(round(CHECK_PERIOD_S / dt_s)), 1)  # policy steps
        self.steps = 0

    def _crossed(self) -> bool:
        """Whether a lane of a road the route does not drive comes within CROSSING_M of the
        path before `end_s`: a junction's or a ring's lanes cross or join it; where none does
        (the U-turn: only the route's own roads, their lanes side by side) no car crosses the
        ego's way and there is no gap to accept."""
        roads = {(a, b) for a, b, _ in self.route.lanes}
        other = [i for i, (a, b, _) in enumerate(self.map.indexes) if (a, b) not in roads]
        lanes_xy = self.map.xy[np.isin(self.map.sample_lane, other)]
        path_xy = self.table[self.s <= self.end_s][:, [PATH_X, PATH_Y]]
        if not len(lanes_xy) or not len(path_xy):
            return False
        gaps = np.hypot(path_xy[:, None, 0] - lanes_xy[None, :, 0],
                        path_xy[:, None, 1] - lanes_xy[None, :, 1])
        return bool(gaps.min() <= CROSSING_M)

    def observe(self, obs: np.ndarray, held: bool) -> np.ndarray:
        """The observation for the route step this step: `obs` itself, or, committed, the cars
        it must still not touch (`step.committed_view`); one compiled call, `step.gap_step`.
        `held`: a conflict held or slowed the ego at the last step."""
        due = self.steps % self.check_every == 0
        self.steps += 1
        if not (self.committed or (held and due)):
            return obs  # nothing to check, nothing committed: what gap_step would return
        was = self.committed
        out, self.committed = step.gap_step(
            obs, self.table, self.v_allowed, self.end_s, held, due, was, self.a_max,
            self.k_speed, PLAN_DT_S, COMMIT_HORIZON_S, IMMINENT_S, self.band, self.gap_m,
            self.standing_mps, *self.map.tables)
        self.commits += self.committed and not was
        return out
