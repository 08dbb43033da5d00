"""How well does the goal search predict exit-v0's cars? Errors of `step.predicted_cars` on
recorded traffic, beside those of a car that holds its speed.

The traffic is recorded as `exit_oracle.record_traffic` records it (the ego held straight in
the empty left lane, where no car reacts to it). From every second frame of it (every 2 s),
every car is predicted with all the others known, and its predicted position 2, 5 and 10 s on
is compared with where it was; a car that changed lanes (none does on exit-v0) is left out.
Prints the median, 90th percentile and largest absolute error [m] of each predictor.

    python experiments/prediction_error.py [--seeds 0:10]
"""

import argparse
import sys

import numpy as np
from exit_oracle import EXIT_LANE, record_traffic

from apf_highway import step
from apf_highway.bench import parse_seeds
from apf_highway.errors import UsageError
from apf_highway.params import FieldParams

HORIZONS_S = (2.0, 5.0, 10.0)
LANE_WIDTH_M = 4.0
EVERY_S = 2.0


def errors(seeds: list[int]) -> dict[str, dict[float, np.ndarray]]:
    """{predictor: {horizon [s]: absolute errors [m]}} over the recorded traffic of `seeds`."""
    fp = FieldParams().values
    lanes_d = np.arange(EXIT_LANE + 1) * LANE_WIDTH_M
    found = {name: {h: [] for h in HORIZONS_S} for name in ("holds its speed", "IDM")}
    for seed in seeds:
        traffic = record_traffic(seed)
        dt, frames = traffic.dt_s, traffic.frames
        n = min(len(cars) for cars in frames)  # the cars there from start to end
        ahead = [int(round(h / dt)) for h in HORIZONS_S]
        search_frames = int(round(max(HORIZONS_S) / step.SEARCH_DT_S))
        for f0 in range(0, len(frames) - max(ahead), int(round(EVERY_S / dt))):
            now = frames[f0][:n]
            obs_sd = np.array([[x, lane * LANE_WIDTH_M] for lane, x, _ in now])
            obs_v = np.array([[v, 0.0] for _, _, v in now])
            _, s, _ = step.predicted_cars(obs_sd, obs_v, lanes_d, np.array(traffic.limits_mps),
                                          LANE_WIDTH_M, search_frames, fp)
            for h, k in zip(HORIZONS_S, ahead, strict=True):
                later = frames[f0 + k]
                for i, (lane, x, v) in enumerate(now):
                    if later[i][0] != lane:
                        continue
                    found["holds its speed"][h].append(abs(later[i][1] - (x + v * h)))
                    found["IDM"][h].append(abs(later[i][1] - s[int(round(h / step.SEARCH_DT_S)),
                                                                i]))
    return {name: {h: np.array(e) for h, e in by_h.items()} for name, by_h in found.items()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0:10", help="A:B or a,b,c")
    args = parser.parse_args()
    try:
        seeds = parse_seeds(args.seeds)
    except UsageError as exc:
        print(f"prediction_error: {exc}", file=sys.stderr)
        return 2
    for name, by_h in errors(seeds).items():
        for h, e in by_h.items():
            print(f"{name:>16}, {h:4.1f} s on: median {np.median(e):5.2f} m, 90th percentile "
                  f"{np.percentile(e, 90):5.2f} m, largest {e.max():5.1f} m ({e.size} cars)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
