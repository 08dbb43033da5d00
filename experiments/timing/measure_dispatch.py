"""What numba's dispatcher costs a policy step, as the controller calls it: between two
`env.step` calls of roundabout-v0, when the CPU's caches hold the simulator's data, not ours.

Empty compiled functions are called with the route step's arguments (the observation, the path
table and five one-element structured arrays) or with plain arrays, returning a NamedTuple
(`step.StepResult`), a plain tuple or an int, one kind per policy step in turn; prints each
kind's median call time [us]. The difference between the kinds is what the entry points' plain
tuple (`step.entry_result`) saves, and what the structured arrays cost.

    python experiments/timing/measure_dispatch.py [--seeds 1000:1006]
"""

import argparse
import sys
import time

import numpy as np
from numba import njit

from apf_highway import step
from apf_highway.bench import parse_seeds
from apf_highway.controller import APFController
from apf_highway.errors import UsageError
from apf_highway.highway import make_env

StepResult = step.StepResult


@njit
def returns_named_tuple(obs, path, config, state, field, road, controller):
    return StepResult(0, 0.0, 0.0, 0)


@njit
def returns_tuple(obs, path, config, state, field, road, controller):
    return 0, 0.0, 0.0, 0


@njit
def returns_int(obs, path, config, state, field, road, controller):
    return 0


KINDS = (
    ("records in, NamedTuple out", returns_named_tuple, True),
    ("records in, tuple out", returns_tuple, True),
    ("records in, int out", returns_int, True),
    ("plain arrays in, int out", returns_int, False),
)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="1000:1006")
    args = parser.parse_args()
    try:
        seeds = parse_seeds(args.seeds)
    except UsageError as exc:
        print(f"measure_dispatch: {exc}", file=sys.stderr)
        return 2
    plain = tuple(np.zeros(4) for _ in range(5))
    samples: dict[str, list[float]] = {name: [] for name, _, _ in KINDS}
    calls = 0
    for seed in seeds:
        env = make_env("roundabout-v0")
        obs, _ = env.reset(seed=seed)
        driver = APFController("focal-relative")
        driver.reset(env)
        done = False
        while not done:
            name, func, records = KINDS[calls % len(KINDS)]
            calls += 1
            o = np.ascontiguousarray(obs, dtype=np.float64)
            call_args = (o, driver.route.table, driver.config, driver.state,
                         *driver._records) if records else (o, driver.route.table, *plain)
            if calls <= len(KINDS):
                func(*call_args)  # compile; not timed
            else:
                t0 = time.perf_counter()
                func(*call_args)
                samples[name].append(time.perf_counter() - t0)
            obs, _, terminated, truncated, _ = env.step(driver.act(obs))
            done = terminated or truncated
        env.close()
    for name, times in samples.items():
        print(f"{name:28s} median {np.median(times) * 1e6:5.1f} us over {len(times)} calls")
    return 0


if __name__ == "__main__":
    sys.exit(main())
