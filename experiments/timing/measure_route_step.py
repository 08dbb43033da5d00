"""What one controller step costs on a route (roundabout-v0, intersection-v0: `step.route_step`)
beside the straight-road step (highway-v0: `step.straight_step`), in one run: every
`APFController.act` call of a few episodes per env is timed, envs interleaved episode by episode
so a slow spell of the machine hits all of them; prints the median per env and the ratios. With
`--set KEY=VALUE` (repeatable) the same episodes also run with those parameters, interleaved
with the defaults', and the ratios are printed for both.

    python experiments/timing/measure_route_step.py [--shape focal-relative] [--seeds 1000:1004]
        [--set routes.commit=true]
"""

import argparse
import sys

import numpy as np

from apf_highway.bench import parse_seeds
from apf_highway.episode import step_times
from apf_highway.errors import UsageError
from apf_highway.params import Params

ENVS = ("highway-v0", "roundabout-v0", "intersection-v0")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shape", default="focal-relative")
    parser.add_argument("--seeds", default="1000:1004")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    try:
        seeds = parse_seeds(args.seeds)
        overrides = dict(item.split("=", 1) for item in args.set)
        settings = {"defaults": Params()}
        if overrides:
            settings[", ".join(args.set)] = Params().with_overrides(overrides)
    except (UsageError, ValueError) as exc:
        print(f"measure_route_step: {exc}", file=sys.stderr)
        return 2
    for params in settings.values():  # compile / load numba's cache first
        step_times(ENVS[2], seeds[0], args.shape, params)
    samples: dict[tuple, list[float]] = {(s, e): [] for s in settings for e in ENVS}
    for seed in seeds:
        for name, params in settings.items():
            for env_id in ENVS:
                samples[name, env_id] += step_times(env_id, seed, args.shape, params)
    for name in settings:
        medians = {env: float(np.median(samples[name, env])) * 1e6 for env in ENVS}
        for env in ENVS:
            print(f"{name}: {env:16s} {args.shape}: median controller step "
                  f"{medians[env]:6.1f} us over {len(samples[name, env])} steps")
        for env in ENVS[1:]:
            print(f"{name}: {env} / {ENVS[0]}: {medians[env] / medians[ENVS[0]]:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
