"""What the crossing-traffic lookahead (`controller.conflict_lookahead_s`) costs per controller
step: focal-relative on the same seeds with the lookahead off (0 s) and on (the default), each
episode driven both ways in turn in one run, every `act` call timed; prints the medians and
their ratio (a ratio in one run: the machines' speed drifts).

    python experiments/measure_lookahead_cost.py [--env roundabout-v0] [--seeds 1000:1004]
"""

import argparse
import sys
import time

import numpy as np

from apf_highway.controller import APFController
from apf_highway.highway import make_env
from apf_highway.params import Params


def timed_steps(env_id: str, seed: int, lookahead_s: float) -> list[float]:
    """Every `act` call's duration [s] over one episode."""
    env = make_env(env_id)
    obs, _ = env.reset(seed=seed)
    driver = APFController("focal-relative", Params().with_overrides(
        {"controller.conflict_lookahead_s": lookahead_s}))
    driver.reset(env)
    times, done = [], False
    try:
        while not done:
            t0 = time.perf_counter()
            action = driver.act(obs)
            times.append(time.perf_counter() - t0)
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
    finally:
        env.close()
    return times


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="roundabout-v0")
    parser.add_argument("--seeds", default="1000:1004", help="A:B, seeds A..B-1")
    args = parser.parse_args()
    try:
        first, last = (int(x) for x in args.seeds.split(":"))
    except ValueError:
        print(f"measure_lookahead_cost: --seeds must be A:B, got {args.seeds!r}", file=sys.stderr)
        return 2
    default = Params().controller.conflict_lookahead_s
    steps: dict[float, list[float]] = {0.0: [], default: []}
    for seed in range(first, last):
        for lookahead_s in steps:
            steps[lookahead_s].extend(timed_steps(args.env, seed, lookahead_s))
    medians = {k: float(np.median(v)) * 1e6 for k, v in steps.items()}
    for lookahead_s, median in medians.items():
        print(f"{args.env} lookahead {lookahead_s:g} s: median controller step {median:6.1f} us "
              f"over {len(steps[lookahead_s])} steps")
    print(f"on / off: {medians[default] / medians[0.0]:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
