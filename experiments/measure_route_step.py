"""What one controller step costs on a route (roundabout-v0, intersection-v0: `step.route_step`)
beside the straight-road step (highway-v0: `step.straight_step`), in one run: every
`APFController.act` call of a few episodes per env is timed, envs interleaved episode by episode
so a slow spell of the machine hits all of them; prints the median per env and the ratios.

    python experiments/measure_route_step.py [--shape focal-relative] [--seeds 1000:1004]
"""

import argparse
import sys
import time

import numpy as np

from apf_highway.bench import parse_seeds
from apf_highway.controller import APFController
from apf_highway.errors import UsageError
from apf_highway.highway import make_env
from apf_highway.params import Params

ENVS = ("highway-v0", "roundabout-v0", "intersection-v0")


def act_times(env_id: str, seed: int, shape: str, params: Params | None = None) -> list[float]:
    """Wall time of every policy step of one episode [s] (the first, which builds the scene's
    caches, left out), with `params` (default: the defaults)."""
    env = make_env(env_id)
    obs, _ = env.reset(seed=seed)
    driver = APFController(shape, params)
    driver.reset(env)
    times, done = [], False
    while not done:
        t0 = time.perf_counter()
        action = driver.act(obs)
        times.append(time.perf_counter() - t0)
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    env.close()
    return times[1:]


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
    act_times(ENVS[1], seeds[0], args.shape)  # compile / load numba's cache first
    samples: dict[str, list[float]] = {env: [] for env in ENVS}
    for seed in seeds:
        for env_id in ENVS:
            samples[env_id] += act_times(env_id, seed, args.shape)
    medians = {env: float(np.median(samples[env])) * 1e6 for env in ENVS}
    for env in ENVS:
        print(f"{env:16s} {args.shape}: median controller step {medians[env]:6.1f} us over "
              f"{len(samples[env])} steps")
    for env in ENVS[1:]:
        print(f"{env} / {ENVS[0]}: {medians[env] / medians[ENVS[0]]:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
