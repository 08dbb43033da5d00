"""How much of `rms_jerk_mps3` is the ego's own speed: reruns episodes of a bench folder (or its
episodes.csv) and prints, per episode and per params group, the RMS of the second difference of
the forward speed as the metric takes it (the speed projected on the nearest lane's heading,
`metrics`) and of the car's own speed (highway-env's `speed`), at every policy step [m/s^3];
then the medians. On a curve the projection changes where the heading leaves the lane's (the
slip angle of a car that follows its path, a switch of the nearest lane at a junction) without
the car's speed changing.

    python -m apf_highway.tools.speed_projection BENCH_DIR|EPISODES.csv [--controller NAME]
        [--env ENV] [--seeds A:B]
"""

import argparse
import sys
from statistics import median

import numpy as np

from apf_highway.bench import parse_seeds, spec_from_row
from apf_highway.compare import load_rows
from apf_highway.episode import run_episode
from apf_highway.errors import UsageError


def rms_second_difference(values: list[float], dt: float) -> float:
    """RMS of the second difference of `values` sampled every dt [s], over dt^2."""
    jerk = np.diff(np.asarray(values, dtype=float), 2) / dt**2
    return float(np.sqrt(np.mean(jerk**2))) if jerk.size else 0.0


def both_jerks(row: dict) -> tuple[float, float]:
    """(the metric's RMS jerk, the car's own speed's) [m/s^3] of one episode, rerun."""
    projected, own, dt = [], [], []

    def on_frame(env, driver) -> None:
        core = env.unwrapped
        ego = core.vehicle
        s_ego, _ = ego.lane.local_coordinates(ego.position)
        projected.append(float(ego.speed * np.cos(ego.heading - ego.lane.heading_at(s_ego))))
        own.append(float(ego.speed))
        dt[:] = [1.0 / core.config["policy_frequency"]]

    run_episode(spec_from_row(row), on_frame=on_frame)
    return rms_second_difference(projected, dt[0]), rms_second_difference(own, dt[0])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bench", help="a bench folder or its episodes.csv")
    parser.add_argument("--controller", default="focal-relative")
    parser.add_argument("--env", default="roundabout-v0")
    parser.add_argument("--seeds", default=None, help="A:B or a comma list; default: all")
    args = parser.parse_args()
    try:
        rows = load_rows(args.bench)
        seeds = set(parse_seeds(args.seeds)) if args.seeds else None
    except UsageError as exc:
        print(f"speed_projection: {exc}", file=sys.stderr)
        return 2
    chosen = [r for r in rows if r["controller"] == args.controller and r["env"] == args.env
              and (seeds is None or int(float(r["seed"])) in seeds)]
    if not chosen:
        print(f"speed_projection: no {args.controller} episodes of {args.env} in {args.bench}",
              file=sys.stderr)
        return 2
    for params in sorted({r["params"] for r in chosen}):
        pairs = []
        for r in sorted((r for r in chosen if r["params"] == params),
                        key=lambda r: int(float(r["seed"]))):
            pairs.append(both_jerks(r))
            print(f"{params} seed {int(float(r['seed']))}: forward speed {pairs[-1][0]:.1f}, "
                  f"own speed {pairs[-1][1]:.1f} m/s^3")
        print(f"{params}: {len(pairs)} episodes, medians: forward speed "
              f"{median(p[0] for p in pairs):.1f}, own speed {median(p[1] for p in pairs):.1f} "
              "m/s^3")
    return 0


if __name__ == "__main__":
    sys.exit(main())
