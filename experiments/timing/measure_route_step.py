"""What one controller step costs on a route (roundabout-v0, intersection-v0: `step.route_step`)
beside the straight-road step (highway-v0: `step.straight_step`), in one run: every
`APFController.act` call of a few episodes per env is timed, envs interleaved episode by episode
so a slow spell of the machine hits all of them; prints the median per env and the ratios.

    python experiments/timing/measure_route_step.py [--shape focal-relative] [--seeds 1000:1004]
"""

import argparse
import sys

import numpy as np

from apf_highway.bench import parse_seeds
from apf_highway.episode import step_times
from apf_highway.errors import UsageError

ENVS = ("highway-v0", "roundabout-v0", "intersection-v0")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shape", default="focal-relative")
    parser.add_argument("--seeds", default="1000:1004")
    args = parser.parse_args()
    try:
        seeds = parse_seeds(args.seeds)
    except UsageError as exc:
        print(f"measure_route_step: {exc}", file=sys.stderr)
        return 2
    step_times(ENVS[1], seeds[0], args.shape)  # compile / load numba's cache first
    samples: dict[str, list[float]] = {env: [] for env in ENVS}
    for seed in seeds:
        for env_id in ENVS:
            samples[env_id] += step_times(env_id, seed, args.shape)
    medians = {env: float(np.median(samples[env])) * 1e6 for env in ENVS}
    for env in ENVS:
        print(f"{env:16s} {args.shape}: median controller step {medians[env]:6.1f} us over "
              f"{len(samples[env])} steps")
    for env in ENVS[1:]:
        print(f"{env} / {ENVS[0]}: {medians[env] / medians[ENVS[0]]:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
