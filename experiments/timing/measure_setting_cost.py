"""What one controller setting costs per controller step: focal-relative on the same seeds with
the setting at two values, each episode driven both ways in turn in one run, every `act` call
timed; prints the medians and their ratio (a ratio in one run: the machines' speed drifts).

    python experiments/timing/measure_setting_cost.py [--env roundabout-v0] [--seeds 1000:1004]
        [--set routes.conflict_lookahead_s=0,3]

The default compares the crossing-traffic lookahead off (0 s) and on (3 s);
`--set routes.conflict_predict=false,true` the prediction of where each car will be.
"""

import argparse
import sys

import numpy as np

from apf_highway.bench import parse_seeds
from apf_highway.episode import step_times
from apf_highway.errors import UsageError
from apf_highway.params import Params, parse_assignment


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="roundabout-v0")
    parser.add_argument("--seeds", default="1000:1004", help="A:B, seeds A..B-1")
    parser.add_argument("--set", default="routes.conflict_lookahead_s=0,3",
                        help="KEY=OFF,ON: the setting and its two values (the first is the base)")
    args = parser.parse_args()
    try:
        key, text = parse_assignment(args.set)
        values = [v.strip() for v in text.split(",")]
        if len(values) != 2:
            raise UsageError(f"--set {args.set!r}: give exactly two values, KEY=OFF,ON")
        settings = [Params().with_overrides({key: value}) for value in values]
        seeds = parse_seeds(args.seeds)
        step_times(args.env, seeds[0], "focal-relative")  # compile / load numba's cache first
    except UsageError as exc:
        print(f"measure_setting_cost: {exc}", file=sys.stderr)
        return 2
    steps: list[list[float]] = [[], []]
    for seed in seeds:
        for k, params in enumerate(settings):
            steps[k] += step_times(args.env, seed, "focal-relative", params)
    medians = [float(np.median(v)) * 1e6 for v in steps]
    for value, median, times in zip(values, medians, steps, strict=True):
        print(f"{args.env} {key}={value}: median controller step {median:6.1f} us over "
              f"{len(times)} steps")
    print(f"{values[1]} / {values[0]}: {medians[1] / medians[0]:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
