"""Why route episodes did not arrive: reruns each episode of a bench folder that neither arrived
nor crashed and reports, at its end, the ego's speed and whether a crashed car stands on the
ego's path ahead (within `AHEAD_M` along it and a lane width across, where a crashed car, often
turned, overlaps the ego's corridor): the route blocked by other cars' collision, which the ego,
keeping its lane, waits behind.

    python experiments/crossing_blocked.py BENCH_DIR|EPISODES.csv [--controller NAME] [--env ENV]
"""

import argparse
import sys
from pathlib import Path

from apf_highway.bench import spec_from_row
from apf_highway.compare import load_rows
from apf_highway.episode import EpisodeSpec, run_episode
from apf_highway.errors import UsageError

AHEAD_M = 40.0


def blocked_at_end(spec: EpisodeSpec) -> tuple[bool, float]:
    """(a crashed car on the path ahead at the episode's end, the ego's final speed [m/s])."""
    end: dict = {}

    def on_frame(env, driver) -> None:  # every frame; the last one is the episode's end
        core, route = env.unwrapped, driver.route
        s_ego, _ = route.coords(core.vehicle.position)
        end["speed"], end["blocked"] = float(core.vehicle.speed), False
        for car in core.road.vehicles:
            if car is not core.vehicle and car.crashed:
                s, d = route.coords(car.position)
                end["blocked"] |= 0.0 < s - s_ego <= AHEAD_M and abs(d) <= route.table[0, 4]

    run_episode(spec, on_frame=on_frame)
    return end["blocked"], end["speed"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bench", type=Path, help="a bench folder or its episodes.csv")
    parser.add_argument("--controller", default="focal-relative")
    parser.add_argument("--env", default="roundabout-v0")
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
        blocked, speed = blocked_at_end(spec)
        n_blocked += blocked
        print(f"seed {r['seed']}: route progress {float(r['route_progress_m']):.1f} m, final "
              f"speed {max(speed, 0.0):.1f} m/s, crashed car on the path ahead: {blocked}")
    print(f"{len(stuck)} episodes neither arrived nor crashed; in {n_blocked} a crashed car "
          f"stands on the path within {AHEAD_M:g} m ahead of the ego at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
