"""Where does the ego lose speed? For every policy step the ego drives below a speed threshold,
what keeps it from a better lane, counted over episodes of highway-v0.

    python -m apf_highway.tools.slow_steps [--controller focal-relative] [--seeds 0:40]
                                           [--density 1]
                                     [--below 27] [--set section.key=value ...] [--workers 2]

A neighbour lane is "better" when its free speed (`step.free_speed`) beats the ego's
lane by `lanes.lane_gain_mps`. Each slow step falls in one class:
- no better neighbour, with or without a better lane two lanes away (the route through a busy
  neighbour lane that gap seeking is for);
- a better neighbour refused by the lane-change checks (`step.lane_checks`: the front
  or the rear gap, told apart by whether the follower is slower than the ego, or the braking a
  closing car would need), every failing check named;
- a better neighbour that is safe, but the ego is changing lanes, in its cooldown, or the lane
  potential outweighs the gain.
Prints the classes with their share of the slow steps, and the mean speed of the episodes.
Use tuning seeds (0-99) for diagnosis.
"""

import argparse
import collections
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from apf_highway.bench import parse_seeds
from apf_highway.controller import APFController
from apf_highway.errors import UsageError
from apf_highway.fields import SHAPES
from apf_highway.highway import make_env
from apf_highway.lane_selection import lane_neighbours
from apf_highway.params import Params, parse_assignment
from apf_highway.step import (
    FRONT_CLOSING,
    FRONT_GAP,
    REAR_CLOSING,
    REAR_GAP,
    free_speed,
    lane_checks,
)

CHECK_NAMES = {FRONT_GAP: "front gap", REAR_GAP: "rear gap", FRONT_CLOSING: "front closing",
               REAR_CLOSING: "rear closing"}


def classify(scene, target, params) -> str:
    """The class of one slow step (see the module docstring)."""
    cp = params.controller
    nb = lane_neighbours(scene, params.field)
    v_ego = float(scene.ego_v[0])
    free = free_speed(nb, min(cp.v_des_mps, scene.speed_limit_mps), cp.values)
    here = scene.current
    better = [k for k in (here - 1, here + 1)
              if 0 <= k < len(free) and free[k] > free[here] + cp.lane_gain_mps]
    if not better:
        far = any(0 <= k < len(free) and free[k] > free[here] + cp.lane_gain_mps
                  for k in (here - 2, here + 2))
        return "no better neighbour" + (", a better lane two away" if far else "")
    best = max(better, key=lambda k: free[k])
    checks = lane_checks(nb, best, v_ego, cp.values)
    failed = [name + (" (slower follower)" if code == REAR_GAP and nb.v_rear[best] < v_ego
                      else "") for code, name in CHECK_NAMES.items() if not checks[code]]
    if failed:
        return "better neighbour refused: " + " + ".join(failed)
    if target != here:
        return "better neighbour safe: changing lanes"
    return "better neighbour safe: cooldown or lane potential"


def episode(job: tuple) -> tuple[collections.Counter, float]:
    """Slow-step classes and mean speed [m/s] of one episode."""
    shape, seed, density, below, params = job
    env = make_env("highway-v0", density=density)
    obs, _ = env.reset(seed=seed)
    controller = APFController(shape, params)
    controller.reset(env)
    counts, speeds = collections.Counter(), []
    done = False
    while not done:
        action = controller.act(obs)
        decision = controller.last
        v = float(decision.scene.ego_v[0])
        speeds.append(v)
        if v < below:
            counts[classify(decision.scene, decision.target_lane, params)] += 1
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    env.close()
    return counts, float(np.mean(speeds))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="focal-relative", choices=SHAPES)
    parser.add_argument("--seeds", default="0:40")
    parser.add_argument("--density", type=float, default=1.0)
    parser.add_argument("--below", type=float, default=27.0, help="slow: below this [m/s]")
    parser.add_argument("--set", action="append", default=[], metavar="section.key=value")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
        params = Params().with_overrides(dict(parse_assignment(a) for a in args.set))
        if args.workers < 1 or not args.density > 0:
            raise UsageError("--workers must be >= 1 and --density > 0")
    except UsageError as exc:
        print(f"slow_steps: {exc}", file=sys.stderr)
        return 2
    jobs = [(args.controller, s, args.density, args.below, params) for s in seeds]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(episode, jobs))
    total = sum((c for c, _ in results), collections.Counter())
    slow = sum(total.values())
    episode_speeds = [v for _, v in results]
    print(f"{args.controller}, highway-v0 density {args.density:g}, seeds {args.seeds}: mean "
          f"speed {np.mean(episode_speeds):.2f} m/s; {slow} steps below {args.below:g} m/s")
    for name, n in total.most_common():
        print(f"  {100 * n / max(slow, 1):5.1f} %  {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
