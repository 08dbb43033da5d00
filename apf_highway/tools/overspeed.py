"""How far over the lane's speed limit each controller drives: per env, controller, density and
params of a bench folder (or its episodes.csv), the episodes, the share within nuPlan's
speed-limit compliance (`speed_limit_ok`: never more than 2.23 m/s over) and the median and
largest of the episodes' `max_overspeed_mps` (the ego's speed less its lane's limit, at every
policy step).

    python -m apf_highway.tools.overspeed BENCH_DIR|EPISODES.csv [--controllers a,b]
"""

import argparse
import sys
from collections import defaultdict
from statistics import median

from apf_highway.compare import select_rows
from apf_highway.errors import UsageError

COLUMNS = ("max_overspeed_mps", "speed_limit_ok")


def overspeed_table(rows: list[dict]) -> list[tuple]:
    """(env, controller, density, params, episodes, share speed_limit_ok, median and max of
    max_overspeed_mps [m/s]) per group of `rows`, sorted; UsageError when the rows lack those
    columns."""
    missing = [c for c in COLUMNS if rows and c not in rows[0]]
    if missing:
        raise UsageError(f"the episodes have no {', '.join(missing)} column (a run older than "
                         "that metric)")
    groups = defaultdict(list)
    for r in rows:
        groups[(r["env"], r["controller"], float(r["density"]), r["params"])].append(r)
    out = []
    for key, group in sorted(groups.items()):
        over = [float(r["max_overspeed_mps"]) for r in group]
        ok = sum(float(r["speed_limit_ok"]) > 0.5 for r in group) / len(group)
        out.append((*key, len(group), ok, median(over), max(over)))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", help="a bench folder or an episodes.csv")
    parser.add_argument("--controllers", help="only these (comma-separated)")
    args = parser.parse_args()
    try:
        table = overspeed_table(select_rows(args.results, lambda r: True, args.controllers))
    except UsageError as exc:
        print(f"overspeed: {exc}", file=sys.stderr)
        return 2
    print("env controller density params: episodes, speed limit ok, max overspeed median / max")
    for env, name, density, params, n, ok, mid, top in table:
        print(f"{env} {name} d={density:g} {params}: {n}, {ok:.0%}, {mid:.2f} / {top:.2f} m/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
