"""How soon each shape reaches its route's exit road on an empty road network, from highway-env's
own start of the ego: the least time a route can take, against the env's own duration.

    python experiments/studies/empty_route_time.py [--env roundabout-v0]

roundabout-v0: the ego at ('ser', 'ses', 0), 125 m, 8 m/s, bound for the north exit ('nx', 'nxs').
Prints, per shape, the time [s] at which the ego is first on the exit road (none within 20 s:
"never").
"""

import argparse
import sys

from apf_highway.controller import APFController
from apf_highway.episode import drive
from apf_highway.fields import SHAPES
from apf_highway.highway import default_config, staged_route_scene

STARTS = {"roundabout-v0": ((("ser", "ses", 0), 125.0, 8.0), ("nx", "nxs"))}
"""env -> (the ego's start as highway-env places it: lane, arc length [m], speed [m/s]; the
route's exit road)."""
SECONDS = 20.0


def time_to_exit(env_id: str, shape: str) -> float | None:
    """The time [s] the ego of `shape` is first on the exit road, None within `SECONDS`."""
    start, exit_road = STARTS[env_id]
    env, obs = staged_route_scene(env_id, start, [], {"duration": SECONDS})
    seen: list[float] = []

    def on_frame(env, driver) -> None:
        if not seen and env.unwrapped.vehicle.lane_index[:2] == exit_road:
            seen.append(float(env.unwrapped.time))

    try:
        drive(env, APFController(shape), obs, on_frame)
    finally:
        env.close()
    return seen[0] if seen else None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="roundabout-v0", help=", ".join(STARTS))
    args = parser.parse_args()
    if args.env not in STARTS:
        print(f"empty_route_time: --env {args.env!r} is not staged here; valid: "
              f"{', '.join(STARTS)}", file=sys.stderr)
        return 2
    print(f"{args.env}: its own duration {default_config(args.env)['duration']} s")
    for shape in SHAPES:
        t = time_to_exit(args.env, shape)
        print(f"{shape}: on the exit road at {'never' if t is None else f'{t:.2f} s'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
