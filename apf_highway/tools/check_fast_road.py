"""Does the fast simulator drive exactly as highway-env's own? Every vehicle's position, heading
and speed and every observation at every step, and the episode's metrics, stock (highway-env's
road and observation) against fast (`fast_road`, `fast_observation`), per env and seed.

    python -m apf_highway.tools.check_fast_road [--envs highway-v0,...] [--seeds 0:20]

Prints one line per env (episodes compared, states and observations compared, differing ones)
and exits 1 if any state, observation or metric differs, 2 on bad input.
"""

import argparse
import sys

import numpy as np

from apf_highway.bench import parse_seeds
from apf_highway.driver import make_driver
from apf_highway.envs import check_env
from apf_highway.errors import UsageError
from apf_highway.highway import make_env
from apf_highway.metrics import MetricsRecorder
from apf_highway.params import Params

TIMING = ("controller_us", "env_step_us")
CHECKED = ("highway-v0", "highway-fast-v0", "merge-v0", "roundabout-v0", "racetrack-v0",
           "intersection-v0")


def trace(env_id: str, seed: int, controller: str, stock: bool, density: float | None = None,
          duration_s: float | None = None):
    """(per-step states (steps, vehicles, 4), per-step observation bytes, metrics dict without
    timing) of one episode."""
    env = make_env(env_id, density=density, stock_sim=stock, duration_s=duration_s)
    obs, _ = env.reset(seed=seed)
    core = env.unwrapped
    assert type(core.road).__name__.startswith("Fast") is (not stock), type(core.road)
    assert type(core.observation_type).__name__.startswith("Fast") is (not stock)
    driver = make_driver(controller, Params())
    driver.reset(env)
    recorder = MetricsRecorder(1.0 / core.config["policy_frequency"])
    states, observations, done = [], [obs.tobytes()], False
    while not done:
        obs, _, terminated, truncated, _ = env.step(driver.act(obs))
        recorder.update(core)
        states.append([(*v.position, v.heading, v.speed) for v in core.road.vehicles])
        observations.append(obs.tobytes())
        done = terminated or truncated
    env.close()
    metrics = {k: v for k, v in recorder.result().to_dict().items() if k not in TIMING}
    return states, observations, metrics


def compare(env_id: str, seed: int, controller: str, density=None, duration_s=None) -> tuple:
    """(states compared, states differing, observations compared, observations differing,
    metrics identical) for one episode."""
    a, oa, ma = trace(env_id, seed, controller, True, density, duration_s)
    b, ob, mb = trace(env_id, seed, controller, False, density, duration_s)
    if len(a) != len(b):
        n = max(len(a), len(b))
        return n, n, n + 1, n + 1, False
    compared = differing = 0
    for sa, sb in zip(a, b, strict=True):
        sa, sb = np.array(sa), np.array(sb)
        compared += len(sa)
        differing += len(sa) if sa.shape != sb.shape else int((sa != sb).any(axis=1).sum())
    obs_differing = sum(x != y for x, y in zip(oa, ob, strict=True))
    return compared, differing, len(oa), obs_differing, ma == mb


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
            check_env(e)
    except UsageError as exc:
        print(f"check_fast_road: {exc}", file=sys.stderr)
        return 2
    bad = False
    for env_id in envs:
        density = args.density if env_id.startswith("highway") else None
        totals = np.zeros(5, dtype=int)
        for seed in seeds:
            *counts, same_metrics = compare(env_id, seed, args.controller, density)
            totals += [*counts, not same_metrics]
        bad |= totals[1] > 0 or totals[3] > 0 or totals[4] > 0
        print(f"{env_id}{f' density {density:g}' if density else ''}: {len(seeds)} episodes, "
              f"{totals[0]} vehicle states, {totals[1]} differing, {totals[2]} observations, "
              f"{totals[3]} differing, {totals[4]} episodes with differing metrics", flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
