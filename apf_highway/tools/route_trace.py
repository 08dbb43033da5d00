"""Frame by frame, an episode on a route (roundabout-v0, intersection-v0): the time [s], the ego's
arc length s and offset d across its path [m], speed [m/s] and highway-env lane, and the nearest
other cars in the same path frame (how far ahead along the path, offset across, speed, heading
relative to the ego's [rad], X for a crashed one); then the episode's outcome.

    python -m apf_highway.tools.route_trace [--env roundabout-v0] [--controller focal-relative]
                                      [--seed 1015] [--from 0] [--to 1e9] [--cars 2]
                                      [--set KEY=VALUE ...] [--env-set KEY=VALUE ...]
"""

import argparse
import sys

import numpy as np

from apf_highway import envs
from apf_highway.cli import episode_arguments, episode_spec
from apf_highway.episode import CONTROLLERS, run_episode
from apf_highway.errors import UsageError
from apf_highway.fields import SHAPES


def frame_line(core, driver, cars: int) -> str:
    """One frame: the ego on its path and its `cars` nearest other cars."""
    ego = core.vehicle
    s, d = driver.route.coords(ego.position)
    others = sorted((v for v in core.road.vehicles if v is not ego),
                    key=lambda v: float(np.linalg.norm(v.position - ego.position)))[:cars]
    seen = []
    for car in others:
        s_car, d_car = driver.route.coords(car.position)
        start, end, k = car.lane_index
        relative = (car.heading - ego.heading + np.pi) % (2 * np.pi) - np.pi
        seen.append(f"[{start}-{end}.{k} ahead {s_car - s:+6.1f} d {d_car:+5.2f} v {car.speed:4.1f}"
                    f" h {relative:+.2f}{' X' if car.crashed else ''}]")
    return (f"t {core.time:5.2f} s {s:6.1f} d {d:+.2f} v {ego.speed:5.2f} {ego.lane_index}"
            f"{' crashed' if ego.crashed else ''} " + " ".join(seen))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    episode_arguments(parser, "roundabout-v0", 1015, ", ".join(SHAPES))
    parser.add_argument("--from", dest="t_from", type=float, default=0.0, help="first time [s]")
    parser.add_argument("--to", dest="t_to", type=float, default=1e9, help="last time [s]")
    parser.add_argument("--cars", type=int, default=2, help="nearest cars shown")
    args = parser.parse_args()
    lines: list[str] = []

    def on_frame(env, driver) -> None:
        core = env.unwrapped
        if args.t_from <= core.time <= args.t_to:
            lines.append(frame_line(core, driver, args.cars))

    try:
        envs.check_env(args.env)
        if not envs.has_route(args.env):
            raise UsageError(f"--env {args.env!r} has no route; valid: "
                             f"{', '.join(e for e in envs.driving_envs() if envs.has_route(e))}")
        if args.controller not in SHAPES:
            raise UsageError(f"--controller {args.controller!r} drives no route; valid: "
                             f"{', '.join(c for c in CONTROLLERS if c in SHAPES)}")
        spec = episode_spec(args.env, args.controller, args.seed, args.set, args.env_set)
        metrics = run_episode(spec, on_frame=on_frame)
    except UsageError as exc:
        print(f"route_trace: {exc}", file=sys.stderr)
        return 2
    print("\n".join(lines))
    print(f"crashed {metrics.crashed}, at fault {metrics.crashed_at_fault}, arrived "
          f"{metrics.arrived}, off road {metrics.offroad}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
