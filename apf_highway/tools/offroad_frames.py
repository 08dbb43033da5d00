"""The frames of an episode where highway-env's own `on_road` is False: the time [s], the lane
highway-env takes as the ego's, the ego's lateral offset [m] from each lane of that road (and its
width), and whether `metrics.on_road` (the `offroad` column's test) holds the ego on the road.

    python -m apf_highway.tools.offroad_frames [--env racetrack-v0] [--controller focal-relative]
                                         [--seed 1001] [--set KEY=VALUE ...]
                                         [--env-set KEY=VALUE ...]
"""

import argparse
import sys

from apf_highway.cli import episode_arguments, episode_spec
from apf_highway.episode import CONTROLLERS, EpisodeSpec, run_episode
from apf_highway.errors import UsageError
from apf_highway.metrics import on_road


def offroad_frames(spec: EpisodeSpec) -> list[str]:
    """One line per frame where highway-env's flag is False."""
    lines: list[str] = []

    def on_frame(env, driver) -> None:
        core = env.unwrapped
        ego, network = core.vehicle, core.road.network
        if ego.on_road:
            return
        start, end, _ = ego.lane_index
        offsets = []
        for k, lane in enumerate(network.graph[start][end]):
            s, r = lane.local_coordinates(ego.position)
            offsets.append(f"lane {k} {r:+.3f} (width {lane.width_at(s):g})")
        lines.append(f"t {core.time:5.1f} s  {ego.lane_index}  {', '.join(offsets)}  "
                     f"on the road: {on_road(network, ego)}")

    run_episode(spec, on_frame=on_frame)
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    episode_arguments(parser, "racetrack-v0", 1001, ", ".join(CONTROLLERS))
    args = parser.parse_args()
    try:
        spec = episode_spec(args.env, args.controller, args.seed, args.set, args.env_set)
        lines = offroad_frames(spec)
    except UsageError as exc:
        print(f"offroad_frames: {exc}", file=sys.stderr)
        return 2
    print("\n".join(lines) if lines else "highway-env's on_road held at every frame")
    return 0


if __name__ == "__main__":
    sys.exit(main())
