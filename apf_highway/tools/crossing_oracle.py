"""How early could any driver arrive on intersection-v0, roundabout-v0 and u-turn-v0? A bound
per seed.

The traffic is recorded without the ego: after the reset (which places the ego and plans its
route, `route.plan`) the ego is taken off the road, and the env steps its other cars to the end
of the episode, every simulation frame. So no car reacts to the ego: a car that would follow it,
yield to it (the map's priorities, `RegulatedRoad`) or brake for it does not, and a car that
intersection-v0 would not have spawned near the ego is spawned. That is where the bound is
approximate; every other assumption is generous to the ego. Then a search over a grid of the
ego's arc length along its route and its speed (`earliest_arrival`) finds the earliest frame at
which an ego with these abilities arrives:

- along the route's path only (the centre lines the controller follows), speeds from 0 to each
  sample's speed limit and within `--lateral-accel` of the curvature (the controller's
  `routes.lateral_accel_max_mps2`), accelerations from -b_max to +a_max (the controller's 5 and
  3 m/s^2) in steps of 1 m/s^2, held over frames of 0.2 s;
- its box (5 m x 2 m, as highway-env's cars) covered by three discs of 1.3 m radius along its
  length, as every other car's; a cell is free in a frame when every disc pair stays `--gap`
  metres apart at all of the frame's simulation frames;
- arrived as the episodes count it (`metrics.MetricsRecorder`), at the first path sample where
  highway-env's nearest lane says so: intersection-v0, 25 m into the exit road
  (`has_arrived`); roundabout-v0 and u-turn-v0, on the route's last road (the planned exit,
  the road past the U-turn; u-turn-v0's route keeps its start lane, the inner one).

A seed the search cannot arrive in is one that no driver within those abilities completes in
time without a car giving way to it. Prints each seed's earliest arrival [s] (or "none"), then
the shares arrivable by each duration.

With `--against EPISODES.csv` (a bench's rows, e.g. docs/crossing_long/episodes.csv) it also
prints, for each controller and episode length there, how many of the seeds arrivable by then
the controller arrived in, and how many it arrived in that the search calls unarrivable (a check
of the bound: none, but for a car that gave way to the ego).

    python -m apf_highway.tools.crossing_oracle [--env intersection-v0] [--seeds 1000:1100]
        [--duration 13 --duration 25] [--gap 1.0] [--lateral-accel 4.0] [--csv FILE]
        [--against EPISODES.csv ...]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass

import numpy as np

from apf_highway import route
from apf_highway.bench import parse_seeds
from apf_highway.compare import load_rows
from apf_highway.errors import UsageError
from apf_highway.highway import default_config, make_env
from apf_highway.params import Params
from apf_highway.step import (
    DISC_OFFSETS_M,
    DISC_RADIUS_M,
    PATH_CURVATURE,
    PATH_HEADING,
    PATH_S,
    PATH_SPEED_LIMIT,
    PATH_X,
    PATH_Y,
)

FRAME_S = 0.2
"""The search's frame [s]."""
V_STEP_MPS = 0.2
"""Its speed grid [m/s]: 1 m/s^2 over a frame."""
S_STEP_M = V_STEP_MPS * FRAME_S
"""Its arc-length grid [m]: one speed step held over a frame moves one cell."""
FREE_STEP_M = 0.2
"""The arc-length grid on which cells are tested against the cars [m] (each search cell takes
its nearest)."""
ARRIVAL_ENVS = ("intersection-v0", "roundabout-v0", "u-turn-v0")


@dataclass(frozen=True)
class Traffic:
    """One seed's recorded traffic and the ego's route."""

    sim_dt_s: float
    s0_m: float
    """The ego's arc length along its route at the reset [m]."""
    v0_mps: float
    goal_s_m: float
    path: np.ndarray
    """The route's path table (`step.PATH_*` columns)."""
    frames: list
    """Every simulation frame's cars: an (n, 3) array of x [m], y [m], heading [rad]."""


def record_traffic(env_id: str, seed: int, duration_s: float) -> Traffic:
    """The other cars of `env_id` on `seed` for `duration_s`, stepped without the ego."""
    env = make_env(env_id, env_config={"duration": duration_s})
    try:
        env.reset(seed=seed)
        core = env.unwrapped
        planned = route.plan(core)
        if planned is None:
            raise UsageError(f"{env_id} has no route for its ego")
        ego = core.vehicle
        s0, _ = planned.coords(ego.position)
        v0 = float(ego.speed)
        core.road.vehicles.remove(ego)
        sim_dt = 1.0 / core.config["simulation_frequency"]

        def frame() -> np.ndarray:
            return np.array([(v.position[0], v.position[1], v.heading)
                             for v in core.road.vehicles], dtype=float).reshape(-1, 3)

        frames = [frame()]
        for _ in range(int(round(duration_s / sim_dt))):  # one simulation frame a step
            env.step(np.zeros(2))  # the env's own spawning and clearing too
            frames.append(frame())
        goal = arrival_s(core, planned, s0)
        return Traffic(sim_dt, float(s0), v0, goal, planned.table, frames)
    finally:
        env.close()


def arrival_s(core, planned, s0_m: float) -> float:
    """The arc length [m] of the first path sample past `s0_m` at which an ego on the path
    counts as arrived, with the lane highway-env's nearest-lane rule gives it there: the env's
    own `has_arrived` (intersection-v0), else on the route's last road."""
    network = core.road.network
    last_road = tuple(planned.lanes[-1][:2])
    for row in planned.table:
        if row[PATH_S] < s0_m:
            continue
        position = np.array([row[PATH_X], row[PATH_Y]])
        index = network.get_closest_lane_index(position, row[PATH_HEADING])
        if hasattr(core, "has_arrived"):
            lane = network.get_lane(index)
            if "il" in index[0] and "o" in index[1] and lane.local_coordinates(position)[
                    0] >= 25.0:  # intersection-v0's has_arrived, exit distance 25 m
                return float(row[PATH_S])
        elif tuple(index[:2]) == last_road:
            return float(row[PATH_S])
    return float(planned.end_s_m)


def discs(x, y, heading) -> np.ndarray:
    """(..., 3, 2) disc centres of boxes at x, y [m] with `heading` [rad]."""
    offsets = np.array(DISC_OFFSETS_M)
    c, s = np.cos(heading)[..., None], np.sin(heading)[..., None]
    return np.stack([x[..., None] + offsets * c, y[..., None] + offsets * s], axis=-1)


def free_along(traffic: Traffic, s_grid: np.ndarray, frame_cars: list, gap_m: float
               ) -> np.ndarray:
    """Whether the ego's box at each arc length of `s_grid` keeps `gap_m` [m] between discs to
    every car of every one of `frame_cars` (arrays of x, y, heading)."""
    path = traffic.path
    x = np.interp(s_grid, path[:, PATH_S], path[:, PATH_X])
    y = np.interp(s_grid, path[:, PATH_S], path[:, PATH_Y])
    h = np.interp(s_grid, path[:, PATH_S], np.unwrap(path[:, PATH_HEADING]))
    ego = discs(x, y, h)  # (ns, 3, 2)
    reach = 2 * DISC_RADIUS_M + gap_m
    free = np.ones(s_grid.size, dtype=bool)
    for cars in frame_cars:
        if not len(cars):
            continue
        near = np.hypot(cars[:, 0][None] - x[:, None], cars[:, 1][None] - y[:, None]) < (
            5.0 + reach)  # (ns, nc): only pairs whose centres are close need the discs
        rows, cols = np.nonzero(near)
        if rows.size == 0:
            continue
        theirs = discs(cars[cols, 0], cars[cols, 1], cars[cols, 2])  # (np, 3, 2)
        d = np.linalg.norm(ego[rows][:, :, None, :] - theirs[:, None, :, :], axis=-1)
        hit = (d < reach).any(axis=(1, 2))
        free[rows[hit]] = False
    return free


def earliest_arrival(traffic: Traffic, duration_s: float, gap_m: float = 1.0,
                     a_max_mps2: float = 3.0, b_max_mps2: float = 5.0,
                     lateral_accel_mps2: float = 4.0) -> float | None:
    """The earliest time [s] at which the ego reaches `traffic.goal_s_m` along its route within
    `duration_s`, or None (module docstring)."""
    path = traffic.path
    s = np.arange(traffic.s0_m, traffic.goal_s_m + S_STEP_M, S_STEP_M)
    speeds = np.arange(0.0, float(np.nanmax(np.where(np.isfinite(path[:, PATH_SPEED_LIMIT]),
                                                     path[:, PATH_SPEED_LIMIT], 0.0)))
                       + V_STEP_MPS / 2, V_STEP_MPS)
    limit = np.interp(s, path[:, PATH_S], path[:, PATH_SPEED_LIMIT])
    curv = np.interp(s, path[:, PATH_S], path[:, PATH_CURVATURE])
    v_cap = np.minimum(limit, np.sqrt(lateral_accel_mps2 / np.maximum(curv, 1e-9)))
    allowed = speeds[:, None] <= v_cap[None, :] + 1e-9  # (nv, ns)
    coarse = np.arange(s[0], s[-1] + FREE_STEP_M, FREE_STEP_M)
    nearest = np.minimum(np.rint((s - s[0]) / FREE_STEP_M).astype(int), coarse.size - 1)
    per_frame = max(int(round(FRAME_S / traffic.sim_dt_s)), 1)
    state = np.zeros((speeds.size, s.size), dtype=bool)
    state[int(np.argmin(np.abs(speeds - traffic.v0_mps))), 0] = True
    accels = range(-int(round(b_max_mps2)), int(round(a_max_mps2)) + 1)
    for step in range(1, int(round(duration_s / FRAME_S)) + 1):
        sub = traffic.frames[(step - 1) * per_frame + 1: step * per_frame + 1]
        if not sub:
            break
        free = free_along(traffic, coarse, sub, gap_m)[nearest]
        moved = np.zeros_like(state)
        rows = np.flatnonzero(state.any(axis=1))
        for dv in accels:
            for i in rows:
                j = i + dv
                if not 0 <= j < speeds.size:
                    continue
                shift = int(round((speeds[i] + speeds[j]) / 2 * FRAME_S / S_STEP_M))
                if shift:
                    moved[j, shift:] |= state[i, :-shift]
                else:
                    moved[j] |= state[i]
        state = moved & allowed & free[None, :]
        if state[:, -1].any():
            return step * FRAME_S
        if not state.any():
            return None
    return None


def against(rows: list[dict], times: dict, own_s: float) -> list[str]:
    """Lines setting each controller's arrivals (bench rows, one episode length a group: their
    `env.duration`, else the env's own `own_s`) beside the seeds `times` calls arrivable."""
    groups: dict[tuple, dict[int, bool]] = {}
    for r in rows:
        duration = float(json.loads(r["params"] or "{}").get("env.duration", own_s))
        if int(r["seed"]) in times:
            groups.setdefault((r["controller"], duration), {})[int(r["seed"])] = bool(
                int(float(r["arrived"])))
    lines = []
    for (controller, duration), arrived in sorted(groups.items()):
        can = {s for s in arrived if times[s] is not None and times[s] <= duration + 1e-9}
        got = sum(arrived[s] for s in can)
        beyond = sum(arrived[s] for s in set(arrived) - can)
        lines.append(f"{controller}, {duration:g} s: arrived in {got} of the {len(can)} seeds "
                     f"arrivable ({100 * got / max(len(can), 1):.0f} %), and in {beyond} the "
                     "bound calls unarrivable")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="intersection-v0", choices=ARRIVAL_ENVS)
    parser.add_argument("--seeds", default="1000:1100")
    parser.add_argument("--duration", type=float, action="append",
                        help="episode lengths [s] to report (repeatable; default: the env's "
                             "own and 25)")
    parser.add_argument("--gap", type=float, default=1.0, help="disc gap to every car [m]")
    parser.add_argument("--lateral-accel", type=float,
                        default=Params().routes.lateral_accel_max_mps2)
    parser.add_argument("--csv", help="also write seed, earliest arrival [s] to this file")
    parser.add_argument("--against", action="append", default=[], metavar="EPISODES",
                        help="a bench's episodes.csv or folder to set beside the bound")
    args = parser.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
        own = float(default_config(args.env)["duration"])
        durations = sorted(set(args.duration or [own, 25.0]))
        rows = [r for path in args.against for r in load_rows(path) if r["env"] == args.env]
        if args.gap < 0 or min(durations) <= 0:
            raise UsageError("--gap must be >= 0 and --duration > 0")
        following = Params().following
        times = {}
        for seed in seeds:
            traffic = record_traffic(args.env, seed, max(durations))
            times[seed] = earliest_arrival(traffic, max(durations), args.gap,
                                           following.a_max_mps2, following.b_max_mps2,
                                           args.lateral_accel)
            shown = "none" if times[seed] is None else f"{times[seed]:.1f}"
            print(f"seed {seed}: {shown}", flush=True)
    except UsageError as exc:
        print(f"crossing_oracle: error: {exc}", file=sys.stderr)
        return 2
    for duration in durations:
        k = sum(1 for t in times.values() if t is not None and t <= duration + 1e-9)
        print(f"{args.env}, gap {args.gap:g} m: arrivable by {duration:g} s in {k} of "
              f"{len(times)} seeds")
    for line in against(rows, times, own):
        print(line)
    if args.csv:
        with open(args.csv, "w") as fh:
            fh.write("seed,earliest_arrival_s\n")
            fh.writelines(f"{seed},{'' if t is None else f'{t:.1f}'}\n"
                          for seed, t in times.items())
    return 0


if __name__ == "__main__":
    sys.exit(main())
