"""How often highway-v0 spawns the ego too close to the car ahead to guarantee a stop behind it:
per seed, at the reset only (no driving), whether braking from the first instant would fail to
stop the ego behind the car ahead in its lane should that car brake at highway-env's maximum
(6 m/s^2) from then on. Judged for two ways of braking: within nuPlan's comfort bounds
(`hindsight.COMFORTABLE_BRAKING`: the deceleration growing at 4.13 m/s^3 to 4.05 m/s^2) and
at the road's own limit, 6 m/s^2 at once.

    python experiments/studies/spawn_gaps.py [--density 1] [--seeds 1000:1100]

Prints the count and the seeds for each.
"""

import argparse
import sys

from highway_env.vehicle.behavior import IDMVehicle

from apf_highway import hindsight
from apf_highway.bench import parse_seeds
from apf_highway.errors import UsageError
from apf_highway.highway import make_env

ROAD_LIMIT = hindsight.constant_braking(IDMVehicle.ACC_MAX)
"""Braking at highway-env's maximum: the ego's second way of braking, and the car ahead's."""
BRAKINGS = {"within nuPlan's bounds": hindsight.COMFORTABLE_BRAKING, "at 6 m/s^2": ROAD_LIMIT}


def too_close(density: float, seed: int) -> dict[str, bool]:
    """For each of `BRAKINGS`: the ego spawned inside that braking's worst-case gap."""
    env = make_env("highway-v0", density=density)
    try:
        env.reset(seed=seed)
        recording = hindsight.Recording()
        recording(env)
        ego = env.unwrapped.vehicle
        leader = recording.car_ahead(ego, env.unwrapped.road.vehicles)
        if leader is None:
            return dict.fromkeys(BRAKINGS, False)
        gap = recording.gap_at_reset(ego, leader)
        v_ego, v_leader = recording.spawn[id(ego)][2], recording.spawn[id(leader)][2]
        return {name: hindsight.closes(gap, v_ego, braking, v_leader, ROAD_LIMIT)
                for name, braking in BRAKINGS.items()}
    finally:
        env.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--density", type=float, default=1.0)
    parser.add_argument("--seeds", default="1000:1100", help="A:B or a,b,c")
    args = parser.parse_args()
    try:
        seeds = parse_seeds(args.seeds)
    except UsageError as exc:
        print(f"spawn_gaps: {exc}", file=sys.stderr)
        return 2
    if not args.density > 0:
        print(f"spawn_gaps: --density {args.density:g} must be > 0", file=sys.stderr)
        return 2
    verdicts = {seed: too_close(args.density, seed) for seed in seeds}
    for name in BRAKINGS:
        hits = [seed for seed, verdict in verdicts.items() if verdict[name]]
        print(f"density {args.density:g}, braking {name}: {len(hits)} of {len(seeds)} seeds "
              f"spawn inside the worst-case gap: {', '.join(map(str, hits)) or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
