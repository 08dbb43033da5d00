"""Lane changes at walking pace against the heading cap: how far past the new lane's centre line
each shape swings when it leaves a lane blocked by a stopped car, for a few caps.

    python experiments/studies/slow_lane_change.py [--caps 0.5,0.6,0.7,0.785398]

The scene (highway-v0, 8 s): the ego in lane 1 at each of `SPEEDS_MPS`, stopped cars at each of
`GAPS_M` ahead (centre to centre; the bumper gap is 5 m less) in its lane and in lane 0, lane 2
free. Prints one row per shape, speed and gap: per cap, the lane changes and the furthest the
ego's centre went past lane 2's centre line [m] (negative: it stayed on the near side; above
+2: it reached lane 3). `steering.heading_offset_max_rad` was chosen on this table and the
tuning seeds (docs/tuning.md).
"""

import argparse
import sys

from apf_highway.controller import APFController
from apf_highway.episode import drive
from apf_highway.fields import SHAPES
from apf_highway.highway import staged_scene
from apf_highway.params import Params

EGO_S = 100.0
SPEEDS_MPS = (3.0, 4.0, 5.0, 6.0, 8.0)
GAPS_M = (11.0, 12.0, 13.0, 14.0)


def swing(shape: str, speed: float, gap: float, cap: float) -> tuple[int, float]:
    """(lane changes, furthest past lane 2's centre line [m]) of one staged change."""
    env, obs = staged_scene("highway-v0", (1, EGO_S, speed),
                            [(1, EGO_S + gap, 0.0), (0, EGO_S + gap, 0.0)], duration_s=8)
    new_lane = env.unwrapped.road.network.get_lane(("0", "1", 2))
    past: list[float] = []

    def on_frame(env_, _driver) -> None:
        past.append(float(new_lane.local_coordinates(env_.unwrapped.vehicle.position)[1]))

    params = Params().with_overrides({"steering.heading_offset_max_rad": cap})
    metrics = drive(env, APFController(shape, params), obs, on_frame)
    env.close()
    return metrics.lane_changes, max(past)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--caps", default="0.5,0.6,0.7,0.785398",
                        help="heading caps [rad], comma-separated")
    args = parser.parse_args()
    try:
        caps = [float(c) for c in args.caps.split(",")]
    except ValueError:
        print(f"slow_lane_change: --caps {args.caps!r} is not a comma list of numbers",
              file=sys.stderr)
        return 2
    if not all(0 < c <= 1.5707963267948966 for c in caps):
        print("slow_lane_change: each cap must be in (0, pi/2]", file=sys.stderr)
        return 2
    print("| shape | speed m/s | gap m | " + " | ".join(f"cap {c:g}" for c in caps) + " |")
    print("|---|---|---|" + "---|" * len(caps))
    for shape in SHAPES:
        for speed in SPEEDS_MPS:
            for gap in GAPS_M:
                cells = [swing(shape, speed, gap, cap) for cap in caps]
                print(f"| {shape} | {speed:g} | {gap:g} | "
                      + " | ".join(f"{n} / {d:+.2f}" for n, d in cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
