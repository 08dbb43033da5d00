"""What the crossing-traffic lookahead (`controller.conflict_lookahead_s`) costs per controller
step: focal-relative on the same seeds with the lookahead off (0 s) and on (the default), each
episode driven both ways in turn in one run, every `act` call timed; prints the medians and
their ratio (a ratio in one run: the machines' speed drifts).

    python experiments/measure_lookahead_cost.py [--env roundabout-v0] [--seeds 1000:1004]
"""

import argparse
import sys

import numpy as np
from measure_route_step import act_times

from apf_highway.bench import parse_seeds
from apf_highway.errors import UsageError
from apf_highway.params import Params


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="roundabout-v0")
    parser.add_argument("--seeds", default="1000:1004", help="A:B, seeds A..B-1")
    args = parser.parse_args()
    try:
        seeds = parse_seeds(args.seeds)
        act_times(args.env, seeds[0], "focal-relative")  # compile / load numba's cache first
    except UsageError as exc:
        print(f"measure_lookahead_cost: {exc}", file=sys.stderr)
        return 2
    default = Params().controller.conflict_lookahead_s
    steps: dict[float, list[float]] = {0.0: [], default: []}
    for seed in seeds:
        for lookahead_s in steps:
            params = Params().with_overrides({"controller.conflict_lookahead_s": lookahead_s})
            steps[lookahead_s] += act_times(args.env, seed, "focal-relative", params)
    medians = {k: float(np.median(v)) * 1e6 for k, v in steps.items()}
    for lookahead_s, median in medians.items():
        print(f"{args.env} lookahead {lookahead_s:g} s: median controller step {median:6.1f} us "
              f"over {len(steps[lookahead_s])} steps")
    print(f"on / off: {medians[default] / medians[0.0]:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
