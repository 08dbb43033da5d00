"""Does the fast road drive exactly as highway-env's own? Every vehicle's position, heading and
speed at every step, and the episode's metrics, stock against fast, per env and seed.

    python experiments/check_fast_road.py [--envs highway-v0,...] [--seeds 0:20]

Prints one line per env (episodes compared, states compared, differing ones) and exits 1 if any
state or metric differs, 2 on bad input.
"""

import argparse
import sys

import numpy as np

from apf_highway.bench import parse_seeds
from apf_highway.episode import make_driver
from apf_highway.errors import UsageError
from apf_highway.highway import ENVS, make_env
from apf_highway.metrics import MetricsRecorder
from apf_highway.params import Params

TIMING = ("controller_us", "env_step_us")
CHECKED = ("highway-v0", "highway-fast-v0", "merge-v0", "roundabout-v0", "racetrack-v0")


def trace(env_id: str, seed: int, controller: str, stock: bool, density: float | None = None,
          duration_s: float | None = None):
    """(per-step states (steps, vehicles, 4), metrics dict without timing) of one episode."""
    env = make_env(env_id, density=density, stock_sim=stock, duration_s=duration_s)
    obs, _ = env.reset(seed=seed)
    core = env.unwrapped
    assert type(core.road).__name__.startswith("Fast") is (not stock), type(core.road)
    driver = make_driver(controller, Params())
    driver.reset(env)
    recorder = MetricsRecorder(1.0 / core.config["policy_frequency"])
    states, done = [], False
    while not done:
        obs, _, terminated, truncated, _ = env.step(driver.act(obs))
        recorder.update(core)
        states.append([(*v.position, v.heading, v.speed) for v in core.road.vehicles])
        done = terminated or truncated
    env.close()
    metrics = {k: v for k, v in recorder.result().to_dict().items() if k not in TIMING}
    return states, metrics


def compare(env_id: str, seed: int, controller: str, density=None, duration_s=None) -> tuple:
    """(states compared, states differing, metrics identical) for one episode."""
    a, ma = trace(env_id, seed, controller, True, density, duration_s)
    b, mb = trace(env_id, seed, controller, False, density, duration_s)
    if len(a) != len(b):
        return max(len(a), len(b)), max(len(a), len(b)), False
    compared = differing = 0
    for sa, sb in zip(a, b, strict=True):
        sa, sb = np.array(sa), np.array(sb)
        compared += len(sa)
        differing += len(sa) if sa.shape != sb.shape else int((sa != sb).any(axis=1).sum())
    return compared, differing, ma == mb


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", default=",".join(CHECKED))
    parser.add_argument("--seeds", default="0:20")
    parser.add_argument("--density", type=float)
    parser.add_argument("--controller", default="focal-relative")
    args = parser.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
        envs = [e for e in args.envs.split(",") if e]
        for e in envs:
            if e not in ENVS:
                raise UsageError(f"unknown env {e!r}; valid: {', '.join(ENVS)}")
    except UsageError as exc:
        print(f"check_fast_road: {exc}", file=sys.stderr)
        return 2
    bad = False
    for env_id in envs:
        density = args.density if env_id.startswith("highway") else None
        totals = [0, 0, 0]
        for seed in seeds:
            compared, differing, same_metrics = compare(env_id, seed, args.controller, density)
            totals[0] += compared
            totals[1] += differing
            totals[2] += not same_metrics
        bad |= totals[1] > 0 or totals[2] > 0
        print(f"{env_id}{f' density {density:g}' if density else ''}: {len(seeds)} episodes, "
              f"{totals[0]} vehicle states, {totals[1]} differing, {totals[2]} episodes with "
              "differing metrics", flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
