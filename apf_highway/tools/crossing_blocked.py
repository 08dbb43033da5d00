"""Why route episodes did not arrive: reruns each episode of a bench folder that neither arrived
nor crashed and reports, at its end, the ego's speed and whether a crashed car stands on the
ego's path ahead (within `AHEAD_M` along it and a lane width across, where a crashed car, often
turned, overlaps the ego's corridor): the route blocked by other cars' collision, which the ego,
keeping its lane, waits behind. With --holders, also each car that alone holds the ego then
(`step.conflicts` with that car only): how far ahead along the path and how far across it [m],
its speed [m/s], and, for a car that stands, the gap across between its footprint and the
ego's at the pass offset (`step.pass_offset`; a pass beside it needs `pass_clearance_m`).

    python -m apf_highway.tools.crossing_blocked BENCH_DIR|EPISODES.csv [--controller NAME]
        [--env ENV] [--holders]
"""

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from apf_highway import step
from apf_highway.bench import spec_from_row
from apf_highway.compare import load_rows
from apf_highway.episode import EpisodeSpec, run_episode
from apf_highway.errors import UsageError

AHEAD_M = 40.0


def alone_needs(driver, obs: np.ndarray, controller=None) -> list[tuple[int, float]]:
    """(row of `obs`, braking need [m/s^2] < 0) of each car that alone holds the route ego at
    observation `obs` (`step.conflicts` with that car only), with the driver's controller
    record or `controller` (a `ControllerParams.record` array) instead."""
    path = driver.route.table
    fp, rp = (getattr(driver.params, k).record[0] for k in ("field", "road"))
    cp = (driver.params.controller.record if controller is None else controller)[0]
    shape, dt = int(driver.config["shape"][0]), float(driver.config["dt_s"][0])
    j_e, s_e, d_e, h_e, v_s, v_d, j_end, _, t_at, v_at = step.route_plan(obs, path, -1, dt, fp,
                                                                      rp, cp)
    d_off = step.pass_offset(obs, path, j_e, j_end, s_e, v_s, v_at, shape, fp, rp, cp, h_e)
    held = []
    for i in range(1, obs.shape[0]):
        if step.is_present(obs, i):
            need = step.conflicts(obs[[0, i]].copy(), path, j_e, j_end, s_e, v_s, v_d, h_e,
                                  t_at, v_at, shape, fp, rp, cp, d_e, d_off)[1]
            if need < 0.0:
                held.append((i, need))
    return held


def holders(driver, obs: np.ndarray) -> list[str]:
    """The cars that alone hold the ego on its path at observation `obs`, one line each."""
    path = driver.route.table
    fp, rp, cp = (getattr(driver.params, k).record.view(np.recarray)[0]
                  for k in ("field", "road", "controller"))
    shape, dt = int(driver.config["shape"][0]), float(driver.config["dt_s"][0])
    j_e, s_e, _, h_e, v_s, _, j_end, _, _, v_at = step.route_plan(obs, path, -1, dt, fp, rp, cp)
    d_off = step.pass_offset(obs, path, j_e, j_end, s_e, v_s, v_at, shape, fp, rp, cp, h_e)
    lines = []
    for i, _ in alone_needs(driver, obs):
        ox, oy = obs[i, 1] + obs[0, 1], obs[i, 2] + obs[0, 2]
        speed = math.hypot(obs[i, 3] + obs[0, 3], obs[i, 4] + obs[0, 4])
        j_i, s_i, d_i = step.path_coords(ox, oy, path, -1)
        line = f"    holder: {s_i - s_e:.1f} m ahead, {d_i:+.2f} m across, {speed:.2f} m/s"
        if speed < cp.standing_mps:
            rel = step.wrap_to_pi(math.atan2(obs[i, 6], obs[i, 5]) - path[j_i, step.PATH_HEADING])
            gap = abs(d_i - d_off) - step.footprint_extents(rel, fp)[1]
            line += f"; standing, gap across {gap:+.2f} m at the pass offset {d_off:+.1f} m"
        lines.append(line)
    return lines


def blocked_at_end(spec: EpisodeSpec, with_holders: bool = False
                   ) -> tuple[bool, float, list[str]]:
    """(a crashed car on the path ahead at the episode's end, the ego's final speed [m/s], the
    cars holding the ego then if `with_holders`)."""
    end: dict = {}

    def on_frame(env, driver) -> None:  # every frame; the last one is the episode's end
        core, route = env.unwrapped, driver.route
        end["driver"], end["obs"] = driver, core.observation_type.observe()
        s_ego, _ = route.coords(core.vehicle.position)
        end["speed"], end["blocked"] = float(core.vehicle.speed), False
        for car in core.road.vehicles:
            if car is not core.vehicle and car.crashed:
                s, d = route.coords(car.position)
                end["blocked"] |= 0.0 < s - s_ego <= AHEAD_M and abs(d) <= route.table[0, 4]

    run_episode(spec, on_frame=on_frame)
    held_by = holders(end["driver"], np.asarray(end["obs"], dtype=np.float64)) if (
        with_holders) else []
    return end["blocked"], end["speed"], held_by


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bench", type=Path, help="a bench folder or its episodes.csv")
    parser.add_argument("--controller", default="focal-relative")
    parser.add_argument("--env", default="roundabout-v0")
    parser.add_argument("--holders", action="store_true",
                        help="also list the cars that hold the ego at the end")
    args = parser.parse_args()
    try:
        rows = load_rows(args.bench)
    except UsageError as exc:
        print(f"crossing_blocked: {exc}", file=sys.stderr)
        return 2
    stuck = [r for r in rows if r["controller"] == args.controller and r["env"] == args.env
             and not float(r["arrived"]) and not float(r["crashed"])]
    n_blocked = 0
    for r in sorted(stuck, key=lambda r: int(r["seed"])):
        spec = spec_from_row(r)
        blocked, speed, held_by = blocked_at_end(spec, args.holders)
        n_blocked += blocked
        print(f"seed {r['seed']}: route progress {float(r['route_progress_m']):.1f} m, final "
              f"speed {max(speed, 0.0):.1f} m/s, crashed car on the path ahead: {blocked}")
        for line in held_by:
            print(line)
    print(f"{len(stuck)} episodes neither arrived nor crashed; in {n_blocked} a crashed car "
          f"stands on the path within {AHEAD_M:g} m ahead of the ego at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
