"""How much faster the fast road steps highway-env: the same episodes on the stock and the fast
road, alternating, in one run (median `env.step` per episode, then the median of the ratios).

    python experiments/timing/measure_fast_road.py [--env highway-v0] [--density 1]
                                                   [--seeds 1000:1004]
"""

import argparse
import sys
import time

import numpy as np

from apf_highway.bench import parse_seeds
from apf_highway.driver import make_driver
from apf_highway.errors import UsageError
from apf_highway.highway import make_env
from apf_highway.params import Params


def step_times(env_id: str, seed: int, stock: bool, density) -> list[float]:
    env = make_env(env_id, density=density, stock_sim=stock)
    obs, _ = env.reset(seed=seed)
    driver = make_driver("focal-relative", Params())
    driver.reset(env)
    times, done = [], False
    while not done:
        action = driver.act(obs)
        t0 = time.perf_counter()
        obs, _, terminated, truncated, _ = env.step(action)
        times.append(time.perf_counter() - t0)
        done = terminated or truncated
    env.close()
    return times


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="highway-v0")
    parser.add_argument("--density", type=float)
    parser.add_argument("--seeds", default="1000:1004")
    args = parser.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
    except UsageError as exc:
        print(f"measure_fast_road: {exc}", file=sys.stderr)
        return 2
    step_times(args.env, seeds[0], False, args.density)  # compile and warm up
    stock, fast = [], []
    for seed in seeds:
        stock.append(np.median(step_times(args.env, seed, True, args.density)) * 1e3)
        fast.append(np.median(step_times(args.env, seed, False, args.density)) * 1e3)
    ratio = np.array(fast) / np.array(stock)
    density = f" density {args.density:g}" if args.density else ""
    print(f"{args.env}{density}, {len(seeds)} episodes: median env.step stock "
          f"{np.median(stock):.2f} ms, fast {np.median(fast):.2f} ms; fast / stock median "
          f"{np.median(ratio):.3f} (range {ratio.min():.3f}-{ratio.max():.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
