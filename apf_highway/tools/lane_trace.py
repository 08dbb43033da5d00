"""Where an episode's ego changes lane: one line per lane it enters (highway-env's nearest lane),
with the time [s], x [m] and speed [m/s] there and that lane's speed limit [m/s], then whether
the episode arrived, crashed or left the road.

    python -m apf_highway.tools.lane_trace [--env exit-v0] [--controller focal-relative] [--seed 0]
                                     [--set KEY=VALUE ...] [--env-set KEY=VALUE ...]
"""

import argparse
import sys

from apf_highway.cli import episode_arguments, episode_spec
from apf_highway.episode import CONTROLLERS, EpisodeSpec, run_episode
from apf_highway.errors import UsageError


def lane_entries(spec: EpisodeSpec) -> tuple[list[tuple], object]:
    """(time [s], lane index, x [m], speed [m/s], the lane's speed limit [m/s] or None) at each
    lane the ego enters, and the episode's metrics."""
    entries: list[tuple] = []

    def on_frame(env, driver) -> None:
        core = env.unwrapped
        ego = core.vehicle
        lane = tuple(ego.lane_index)
        if not entries or entries[-1][1] != lane:
            limit = core.road.network.get_lane(lane).speed_limit
            entries.append((float(core.time), lane, float(ego.position[0]), float(ego.speed),
                            limit))

    metrics = run_episode(spec, on_frame=on_frame)
    return entries, metrics


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    episode_arguments(parser, "exit-v0", 0, ", ".join(CONTROLLERS))
    args = parser.parse_args()
    try:
        spec = episode_spec(args.env, args.controller, args.seed, args.set, args.env_set)
        entries, metrics = lane_entries(spec)
    except UsageError as exc:
        print(f"lane_trace: {exc}", file=sys.stderr)
        return 2
    for t, lane, x, speed, limit in entries:
        print(f"t {t:5.1f} s  {lane}  x {x:6.1f} m  {speed:5.1f} m/s  limit {limit} m/s")
    print(f"arrived {metrics.arrived}, crashed {metrics.crashed}, off road {metrics.offroad}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
