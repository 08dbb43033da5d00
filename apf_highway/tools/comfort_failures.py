"""Which of nuPlan's comfort bounds the episodes of a bench break, per controller, env, density
and parameter setting (one line each; an episode may break several).

    python -m apf_highway.tools.comfort_failures docs/highway_metrics/episodes.csv
"""

import csv
import sys
from collections import Counter

from apf_highway import comfort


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
    episodes, broken, comfortable = Counter(), Counter(), Counter()
    for r in rows:
        group = (r["controller"], r["env"], float(r["density"]), r["params"])
        episodes[group] += 1
        comfortable[group] += bool(float(r["comfortable"]))
        for key, (_, lo, hi) in comfort.BOUNDS.items():
            value = float(r[key])
            if (lo is not None and value < lo) or (hi is not None and value > hi):
                broken[(group, key)] += 1
    for group in sorted(episodes):
        controller, env, density, params = group
        parts = [f"{key} {broken[(group, key)]}" for key in comfort.BOUNDS if broken[(group, key)]]
        setting = "" if params in ("", "{}") else f" {params}"
        print(f"{controller} {env} d={density:g}{setting} ({episodes[group]} episodes, "
              f"{comfortable[group]} comfortable): {', '.join(parts) or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
