"""Routes: the ego's way through highway-env's road network, sampled as a path table.

A continuous-action ego has no route of its own in highway-env, so the controller plans one with
the network's own functions (`shortest_path`, `next_lane_given_next_road`) to the destination the
env gives its own ego: intersection-v0's `destination`, roundabout-v0's exit `nxs` (its
`_make_vehicles` plans its MDP ego to it). The route's lanes are sampled every `PATH_STEP_M` into
a table the compiled step reads (`step.PATH_X` ... `step.PATH_SIN`, `path_table`): arc length `s`
runs along the whole sequence of lanes, across segment boundaries, and `d` across it.

No highway_env import: the network and lanes are duck-typed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from apf_highway.step import PATH_COLUMNS, path_coords

PATH_STEP_M = 1.0
"""Spacing of the path samples [m]."""
RUN_OUT_M = 100.0
"""The path goes on this far past the route's end (the network's next lanes, then straight on
at a speed limit of 0), so the controller always has a path ahead [m]."""
RUN_OUT_MAX_TURN_RAD = math.pi / 4
"""The run-out follows a next lane only if it starts within this of the last lane's end
heading [rad] (intersection-v0's exit road leads back into the junction otherwise)."""
ROAD_END_SPEED_LIMIT_MPS = 0.0
"""The speed limit of the straight run-out past the network's last lane: the road ends there,
and the ego stops before it (`step.road_end_need`) rather than leave the road [m/s]."""
ENV_DESTINATIONS = {"RoundaboutEnv": "nxs", "UTurnEnv": "d"}
"""Destinations by env class, where the env's config has no `destination` key: the exit
roundabout-v0 hard-codes for its own ego, and u-turn-v0's road end past the U-turn (the env
names none: its reward only asks for speed and the left lane)."""


@dataclass(frozen=True)
class Route:
    """A planned route: its lanes (highway-env lane indexes, in order), the sampled path table,
    and the path's arc length [m] where the route's last lane starts (`exit_s_m`) and ends
    (`end_s_m`)."""

    lanes: tuple
    table: np.ndarray
    exit_s_m: float
    end_s_m: float

    def coords(self, position) -> tuple[float, float]:
        """(s, d) [m] of a world position on the path (its nearest sample's frame)."""
        _, s, d = path_coords(float(position[0]), float(position[1]), self.table, -1)
        return s, d


def goal_lane(core) -> tuple | None:
    """The lane the env asks its ego to reach while driving its lanes (no route), or None:
    exit-v0's exit lane, the extra lane of its road ("1", "2") that leads to the exit (its
    `_is_success` is the ego on it, or on the exit road beyond)."""
    if any(c.__name__ == "ExitEnv" for c in type(core).__mro__):
        return ("1", "2", int(core.config["lanes_count"]))
    return None


def off_route_roads(core) -> frozenset[tuple[str, str]]:
    """The roads an ego driving its lanes towards `goal_lane` leaves its way on: those leaving
    the goal lane's end node that do not continue it (exit-v0: ("2", "3"), the highway past
    the exit), where the score counts no progress (nuPlan's progress is along the expert's
    route). Empty without a goal lane."""
    goal = goal_lane(core)
    if goal is None:
        return frozenset()
    network = core.road.network
    lane = network.get_lane(goal)
    end = lane.position(lane.length, 0.0)
    return frozenset((goal[1], to) for to, lanes in network.graph[goal[1]].items()
                     if all(np.linalg.norm(nxt.position(0.0, 0.0) - end) > JOIN_TOLERANCE_M
                            for nxt in lanes))


def arrival_test(core):
    """The env's own test that its ego has arrived, as a function of a vehicle, or None:
    intersection-v0's `has_arrived(vehicle)`; exit-v0's `_is_success()` (it reads the env's
    ego, which is the vehicle recorded)."""
    if hasattr(core, "has_arrived"):
        return core.has_arrived
    if goal_lane(core) is not None:
        return lambda _vehicle: core._is_success()
    return None


def destination(core) -> str | None:
    """The node the ego drives to in this env (`ENV_DESTINATIONS`, else the config's
    `destination`), or None (no destination: the ego drives its lanes)."""
    name = next((ENV_DESTINATIONS[c.__name__] for c in type(core).__mro__
                 if c.__name__ in ENV_DESTINATIONS), None)
    return name or core.config.get("destination")


def plan(core) -> Route | None:
    """The ego's route from its current lane to `destination(core)`; None for envs without
    one, or when the network has no way there."""
    goal = destination(core)
    if goal is None:
        return None
    network = core.road.network
    ego = core.vehicle
    start = network.get_closest_lane_index(ego.position, ego.heading)
    try:
        nodes = network.shortest_path(start[1], goal)
    except (KeyError, ValueError):
        return None
    if not nodes or nodes[-1] != goal:
        return None
    lanes = [start]
    for to in nodes[1:]:
        lanes.append(_next_lane(network, lanes[-1], to))
        if _arrives_on(core, network, lanes[-1]):
            break  # the env's own arrival comes first (a multi-ego intersection's ego 1)
    return Route(*sample(network, lanes))


def _arrives_on(core, network, index) -> bool:
    """Whether the env's own arrival test (`has_arrived`, intersection-v0's) holds at the end
    of lane `index`: a route goes no further (intersection-multi-agent's ego on arm 1 is sent
    to `o1`, its own arm, by a way out of the junction and back in)."""
    if not hasattr(core, "has_arrived"):
        return False
    lane = network.get_lane(index)
    probe = SimpleNamespace(lane_index=index, lane=lane, position=lane.position(lane.length, 0))
    return bool(core.has_arrived(probe))


def _next_lane(network, index, to) -> tuple:
    """The lane of road (index's end, to) that continues lane `index` (highway-env's choice)."""
    _from, _to, _id = index
    lane = network.get_lane(index)
    next_id, _ = network.next_lane_given_next_road(_from, _to, _id, to, None,
                                                   lane.position(lane.length, 0.0))
    return _to, to, next_id


def sample(network, lanes: list) -> tuple[tuple, np.ndarray, float, float]:
    """Sample `lanes` (and `RUN_OUT_M` beyond) into a path table: (lanes, table, exit_s_m,
    end_s_m). Where a lane does not begin where the previous one ends (roundabout-v0's entries
    and exits join the ring a few metres off its lane ends), the path leaves the previous lane
    at its end and joins the next `BRIDGE_M` after the point nearest that end, on a cubic
    Hermite curve (position and heading continuous; its samples marked `PATH_BRIDGE`). It stays
    on the previous lane to its end because a car whose centre is on no lane is off the road
    (`metrics.on_road`). Where it begins there but at a corner (roundabout-generic-v0's entries
    meet the ring's lane at its start, 1.15 rad off), the curve cuts the corner from
    `CORNER_CUT_M` before it to as far after, across the two lanes' overlap."""
    run_out = list(lanes)
    while len(run_out) < 50:  # the network's next lanes past the route's end, while they exist
        last = run_out[-1]
        if sum(network.get_lane(i).length for i in run_out[len(lanes):]) >= RUN_OUT_M or (
                last[1] not in network.graph):
            break
        end = network.get_lane(last)
        nxt = network.next_lane(last, position=end.position(end.length, 0.0))
        turn = math.remainder(network.get_lane(nxt).heading_at(0.0) - end.heading_at(end.length),
                              math.tau)
        if nxt == last or abs(turn) > RUN_OUT_MAX_TURN_RAD:  # not a continuation (a U-turn)
            break
        run_out.append(nxt)
    objects = [network.get_lane(i) for i in run_out]
    starts = [0.0] * len(objects)
    ends = [lane.length for lane in objects]
    bridges: dict[int, tuple] = {}
    for k in range(1, len(objects)):
        prev, lane = objects[k - 1], objects[k]
        p_end = np.asarray(prev.position(prev.length, 0.0))
        s_join = min(max(float(lane.local_coordinates(p_end)[0]), 0.0), lane.length)
        turn = abs(math.remainder(lane.heading_at(s_join) - prev.heading_at(prev.length),
                                  math.tau))
        joined = np.linalg.norm(np.asarray(lane.position(s_join, 0.0)) - p_end
                                ) <= JOIN_TOLERANCE_M
        if joined and turn <= JOIN_TURN_TOLERANCE_RAD:
            starts[k] = s_join
            continue
        if joined:  # a corner: cut it, from CORNER_CUT_M before it to as far after
            ends[k - 1] = max(ends[k - 1] - CORNER_CUT_M, starts[k - 1])
            starts[k] = min(s_join + CORNER_CUT_M, lane.length)
        else:
            starts[k] = min(s_join + BRIDGE_M, lane.length)
        bridges[k] = (prev, ends[k - 1], lane, starts[k])
    points: list[tuple[float, float, float, float, float]] = []  # x, y, heading, width, limit
    on_bridge: list[float] = []  # 1 for a bridge's sample
    marks = []  # path index where each lane's own samples begin
    firsts = []  # path index where each lane begins (its bridge, if any, included)
    for k, lane in enumerate(objects):
        firsts.append(len(points))
        if k in bridges:
            points.extend(_bridge(*bridges[k]))
        on_bridge.extend([1.0] * (len(points) - len(on_bridge)))
        marks.append(len(points))
        n = max(int(math.ceil((ends[k] - starts[k]) / PATH_STEP_M)), 1)
        for s in np.linspace(starts[k], ends[k], n, endpoint=False):
            x, y = lane.position(s, 0.0)
            points.append((x, y, lane.heading_at(s), lane.width_at(s),
                           lane.speed_limit or math.inf))
        on_bridge.extend([0.0] * (len(points) - len(on_bridge)))
    firsts.append(len(points))
    last = objects[-1]
    x, y = last.position(last.length, 0.0)
    h = last.heading_at(last.length)
    for s in np.arange(0.0, RUN_OUT_M + PATH_STEP_M, PATH_STEP_M):  # straight on past the end
        points.append((x + s * math.cos(h), y + s * math.sin(h), h, last.width_at(last.length),
                       ROAD_END_SPEED_LIMIT_MPS))
    on_bridge.extend([0.0] * (len(points) - len(on_bridge)))
    pts = np.array(points, dtype=np.float64)
    s_path = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts[:, :2], axis=0).T))])
    lane_start = np.empty(len(points))
    for first, stop in zip(firsts, [*firsts[1:], len(points)], strict=True):
        lane_start[first:stop] = s_path[first] if first < len(points) else 0.0
    table = path_table(pts[:, 0], pts[:, 1], pts[:, 2], s_path, pts[:, 3], pts[:, 4],
                       curvature(pts[:, 2], s_path), lane_start, np.array(on_bridge))
    exit_index = marks[len(lanes) - 1]
    end_index = marks[len(lanes)] if len(lanes) < len(marks) else len(points) - int(
        RUN_OUT_M / PATH_STEP_M) - 1
    return tuple(lanes), table, float(s_path[exit_index]), float(s_path[end_index])


def path_table(x, y, heading, s, width, speed_limit, curv, lane_start, bridge=0.0
               ) -> np.ndarray:
    """A path table (`step.PATH_X` ... `step.PATH_BRIDGE`) from its columns, one value per
    sample (arrays or scalars): positions [m], heading [rad], arc length [m], lane width [m],
    speed limit [m/s], curvature [1/m], lane start [m], 1 on a bridge's samples; the heading's
    cosine and sine are added (with `math.cos`, `math.sin`: the same values the compiled step
    would compute)."""
    columns = np.broadcast_arrays(*(np.asarray(c, dtype=np.float64) for c in (
        x, y, heading, s, width, speed_limit, curv, lane_start, bridge)))
    cos = np.array([math.cos(h) for h in columns[2]])
    sin = np.array([math.sin(h) for h in columns[2]])
    table = np.column_stack([*columns[:8], cos, sin, columns[8]])
    assert table.shape[1] == PATH_COLUMNS
    return table


JOIN_TOLERANCE_M = 0.5
"""Lanes whose ends are this close join without a bridge [m] ..."""
JOIN_TURN_TOLERANCE_RAD = 0.2
"""... and their headings there this close [rad]: roundabout-generic-v0's entries meet the
ring at its lanes' start with a 1.15 rad corner, which no car at speed follows."""
CORNER_CUT_M = 6.0
"""A bridge across such a corner leaves the previous lane this far before it and joins the next
this far after it [m] (both lanes are 4 m wide there: the cut stays on the road)."""
BRIDGE_M = 8.0
"""A bridge between lanes that do not join ends this far into the next lane [m]."""


def _bridge(prev, s0: float, lane, s1: float) -> list[tuple]:
    """Samples of a cubic Hermite curve from `prev` at s0 to `lane` at s1 (both centre lines),
    tangents along the lanes scaled by the chord (excluding the end point, the next lane's first
    sample)."""
    p0, p1 = np.asarray(prev.position(s0, 0.0)), np.asarray(lane.position(s1, 0.0))
    h0, h1 = prev.heading_at(s0), lane.heading_at(s1)
    chord = float(np.linalg.norm(p1 - p0))
    t0 = chord * np.array([math.cos(h0), math.sin(h0)])
    t1 = chord * np.array([math.cos(h1), math.sin(h1)])
    out = []
    n = max(int(math.ceil(chord / PATH_STEP_M)), 1)
    for u in np.linspace(0.0, 1.0, n, endpoint=False):
        h00, h10, h01, h11 = (2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2,
                              u**3 - u**2)
        d00, d10, d01, d11 = 6 * u**2 - 6 * u, 3 * u**2 - 4 * u + 1, -6 * u**2 + 6 * u, (
            3 * u**2 - 2 * u)
        x, y = h00 * p0 + h10 * t0 + h01 * p1 + h11 * t1
        dx, dy = d00 * p0 + d10 * t0 + d01 * p1 + d11 * t1
        out.append((x, y, math.atan2(dy, dx), min(prev.width_at(s0), lane.width_at(s1)),
                    min(prev.speed_limit or math.inf, lane.speed_limit or math.inf)))
    return out


def curvature(heading: np.ndarray, s: np.ndarray) -> np.ndarray:
    """|d heading / ds| at each sample by central differences [1/m] (one-sided at the ends)."""
    dh = np.angle(np.exp(1j * np.diff(heading)))
    ds = np.maximum(np.diff(s), 1e-9)
    per_step = np.abs(dh) / ds
    out = np.empty_like(heading)
    out[0], out[-1] = per_step[0], per_step[-1]
    out[1:-1] = (per_step[:-1] + per_step[1:]) / 2
    return out
