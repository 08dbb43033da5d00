"""Which of nuPlan's comfort bounds the episodes of a bench break, per controller.

    python experiments/comfort_failures.py docs/highway_metrics/episodes.csv
"""

import csv
import sys
from collections import Counter

from apf_highway import comfort

BOUNDS = {
    "min_lon_accel_mps2": (comfort.MIN_LON_ACCEL_MPS2, None),
    "max_lon_accel_mps2": (None, comfort.MAX_LON_ACCEL_MPS2),
    "max_abs_lat_accel_mps2": (None, comfort.MAX_ABS_LAT_ACCEL_MPS2),
    "max_abs_yaw_rate_radps": (None, comfort.MAX_ABS_YAW_RATE_RADPS),
    "max_abs_yaw_accel_radps2": (None, comfort.MAX_ABS_YAW_ACCEL_RADPS2),
    "max_abs_lon_jerk_mps3": (None, comfort.MAX_ABS_LON_JERK_MPS3),
    "max_abs_jerk_mps3": (None, comfort.MAX_ABS_JERK_MPS3),
}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: comfort_failures.py EPISODES.csv", file=sys.stderr)
        return 2
    try:
        with open(argv[0], newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as exc:
        print(f"comfort_failures: cannot read {argv[0]}: {exc.strerror}", file=sys.stderr)
        return 2
    episodes, broken = Counter(), Counter()
    for r in rows:
        episodes[r["controller"]] += 1
        for key, (lo, hi) in BOUNDS.items():
            value = float(r[key])
            if (lo is not None and value < lo) or (hi is not None and value > hi):
                broken[(r["controller"], key)] += 1
    for controller in sorted(episodes):
        parts = [f"{key} {broken[(controller, key)]}" for key in BOUNDS
                 if broken[(controller, key)]]
        print(f"{controller} ({episodes[controller]} episodes): {', '.join(parts) or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
