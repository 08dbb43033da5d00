"""What holds a standing ego on its route, frame by frame: episodes of one env and shape are run,
and every `--every` seconds at which the ego stands (slower than `--standing` m/s) with a car
that alone holds it (`step.conflicts` with that car only asks it to brake), each such car is
counted by its highway-env lane and by why: its field *now* (the hold stays with
`routes.conflict_predict` off) or only its field *where it will be* when the ego gets there
(the prediction). Prints the share of held frames that some car holds by its field now, and the
lanes of the holders.

    python -m apf_highway.tools.held_by [--env intersection-v0] [--controller focal-relative]
        [--seeds 0:10] [--every 0.5] [--standing 0.3] [--set KEY=VALUE ...]
        [--env-set KEY=VALUE ...]  (no --env-set: duration=25)
"""

import argparse
import collections
import sys

import numpy as np

from apf_highway import envs
from apf_highway.bench import parse_seeds
from apf_highway.cli import episode_arguments, episode_spec
from apf_highway.episode import run_episode
from apf_highway.errors import UsageError
from apf_highway.fields import SHAPES
from apf_highway.tools.crossing_blocked import alone_needs


def holding_cars(driver, obs: np.ndarray, core) -> list[tuple[str, bool]]:
    """(highway-env lane 'from-to', holds without the prediction) of each car that alone holds
    the ego at observation `obs` (`crossing_blocked.alone_needs`)."""
    without = driver.params.controller.record.copy()
    without["conflict_predict"] = False
    by_now = {i for i, _ in alone_needs(driver, obs, without)}
    others = [v for v in core.road.vehicles if v is not core.vehicle]
    held = []
    for i, _ in alone_needs(driver, obs):
        x, y = obs[i, 1] + obs[0, 1], obs[i, 2] + obs[0, 2]
        car = min(others, key=lambda v: (v.position[0] - x) ** 2 + (v.position[1] - y) ** 2)
        held.append((f"{car.lane_index[0]}-{car.lane_index[1]}", i in by_now))
    return held


def held_frames(spec, every_s: float, standing_mps: float) -> list[list[tuple[str, bool]]]:
    """`holding_cars` at every multiple of every_s [s] at which the ego of one episode stands
    (slower than standing_mps [m/s]) and some car holds it."""
    taken: list[list[tuple[str, bool]]] = []

    def on_frame(env, driver) -> None:
        core = env.unwrapped
        ticks = core.time / every_s
        if abs(ticks - round(ticks)) > 1e-6 or core.vehicle.speed >= standing_mps:
            return
        held = holding_cars(driver, np.asarray(core.observation_type.observe(),
                                               dtype=np.float64), core)
        if held:
            taken.append(held)

    run_episode(spec, on_frame=on_frame)
    return taken


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    episode_arguments(parser, "intersection-v0", None, ", ".join(SHAPES))
    parser.add_argument("--seeds", default="0:10")
    parser.add_argument("--every", type=float, default=0.5, help="sampling period [s]")
    parser.add_argument("--standing", type=float, default=0.3, help="standing below [m/s]")
    args = parser.parse_args()
    frames: list[list[tuple[str, bool]]] = []
    try:
        if args.every <= 0.0:
            raise UsageError(f"--every {args.every:g} must be positive")
        envs.check_env(args.env)
        if not envs.has_route(args.env):
            raise UsageError(f"--env {args.env!r} has no route; valid: "
                             f"{', '.join(e for e in envs.driving_envs() if envs.has_route(e))}")
        if args.controller not in SHAPES:
            raise UsageError(f"--controller {args.controller!r} drives no route; valid: "
                             f"{', '.join(SHAPES)}")
        for seed in parse_seeds(args.seeds):
            spec = episode_spec(args.env, args.controller, seed, args.set,
                                args.env_set or ["duration=25"])
            frames += held_frames(spec, args.every, args.standing)
    except UsageError as exc:
        print(f"held_by: {exc}", file=sys.stderr)
        return 2
    if not frames:
        print("no held frame")
        return 0
    by_now = [any(now for _, now in held) for held in frames]
    lanes = collections.Counter(lane for held in frames for lane, _ in held)
    predicted_only = collections.Counter(lane for held, now in zip(frames, by_now, strict=True)
                                         if not now for lane, _ in held)
    n_now = sum(by_now)
    print(f"{len(frames)} held frames ({args.every:g} s apart): some car holds the ego by its "
          f"field now in {n_now} ({100.0 * n_now / len(frames):.0f} %), only by a predicted "
          f"field in {len(frames) - n_now}")
    print("holders by lane (frames): " + ", ".join(f"{k} {v}" for k, v in lanes.most_common()))
    print("in the frames held only by a prediction: "
          + ", ".join(f"{k} {v}" for k, v in predicted_only.most_common()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
