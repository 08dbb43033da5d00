"""What the compiled route step itself costs, without numba's dispatcher and with the CPU's
caches warm: the observations of a few focal-relative episodes are recorded, then
`step.route_step` is run on each of them `--repeat` times inside one compiled loop (on a copy of
the state it had then); prints the median time per step [us] per env. `measure_route_step.py`
times the step as the controller calls it between two `env.step` calls; the difference is the
dispatcher, the Python around the call and the caches that the simulator's step empties.

    python experiments/timing/measure_route_kernel.py [--seeds 1000:1003] [--repeat 50]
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

ENVS = ("roundabout-v0", "intersection-v0")


@njit
def repeated_steps(obs, path, config, state, field, road, controller, repeat):
    """`step.route_step` `repeat` times on one observation, each from the same state."""
    for _ in range(repeat):
        step.route_step(obs, path, config, state.copy(), field, road, controller)


def recorded_steps(env_id: str, seeds: list[int]) -> list[tuple]:
    """(observation, path table, driver, state before the step) of every policy step."""
    steps = []
    for seed in seeds:
        env = make_env(env_id)
        obs, _ = env.reset(seed=seed)
        driver = APFController("focal-relative")
        driver.reset(env)
        done = False
        while not done:
            steps.append((np.ascontiguousarray(obs, dtype=np.float64), driver.route.table,
                          driver, driver.state.copy()))
            obs, _, terminated, truncated, _ = env.step(driver.act(obs))
            done = terminated or truncated
        env.close()
    return steps


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="1000:1003")
    parser.add_argument("--repeat", type=int, default=50)
    args = parser.parse_args()
    try:
        seeds = parse_seeds(args.seeds)
        if args.repeat < 1:
            raise UsageError(f"--repeat {args.repeat} must be at least 1")
    except UsageError as exc:
        print(f"measure_route_kernel: {exc}", file=sys.stderr)
        return 2
    for env_id in ENVS:
        times = []
        for obs, path, driver, state in recorded_steps(env_id, seeds):
            records = (getattr(driver.params, k).record for k in ("field", "road", "controller"))
            args_in = (obs, path, driver.config, state, *records, args.repeat)
            repeated_steps(*args_in)  # compiled (or loaded) once, caches warm
            t0 = time.perf_counter()
            repeated_steps(*args_in)
            times.append((time.perf_counter() - t0) / args.repeat)
        median_us = np.median(times) * 1e6
        print(f"{env_id:16s} focal-relative: median compiled route step {median_us:6.1f} us over "
              f"{len(times)} observations")
    return 0


if __name__ == "__main__":
    sys.exit(main())
