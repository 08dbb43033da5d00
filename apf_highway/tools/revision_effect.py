"""What a revision changed, paired on the same episodes: each controller of a NEW run against
itself in an OLD run (same env, density, params and seed), with `compare.paired_comparisons`
(signed-rank for means, exact McNemar for events).

    python -m apf_highway.tools.revision_effect OLD NEW [--metrics a,b] [--controllers a,b]
                                                [--any-params]

OLD, NEW: a bench folder or an episodes.csv. Prints one line per controller, env, density and
metric: the mean difference NEW - OLD with its 95 % interval and p-value (for events, the seeds
where only NEW or only OLD had it). --any-params pairs rows whatever their params: a run with
settings (`--set`) against the defaults on the same seeds.
"""

import argparse
import sys

from apf_highway.compare import load_rows, paired_comparisons
from apf_highway.errors import UsageError

DEFAULT_METRICS = ("crashed", "crashed_at_fault", "mean_speed_mps", "rms_jerk_mps3",
                   "min_ttc_s", "comfortable", "lane_changes")


def revision_effect(old: list[dict], new: list[dict], metrics, controllers=None,
                    any_params=False) -> list[dict]:
    """`paired_comparisons` rows of each controller's NEW rows against its OLD ones (paired
    whatever their params with `any_params`)."""
    if any_params:
        old, new = ([{**r, "params": "{}"} for r in rows] for rows in (old, new))
    out = []
    names = sorted({r["controller"] for r in new} & {r["controller"] for r in old})
    for name in names:
        if controllers and name not in controllers:
            continue
        rows = [{**r, "controller": "new"} for r in new if r["controller"] == name]
        rows += [{**r, "controller": "old"} for r in old if r["controller"] == name]
        out += [{**c, "controller": name} for c in paired_comparisons(rows, baseline="old")
                if c["metric"] in metrics]
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old")
    parser.add_argument("new")
    parser.add_argument("--metrics", default=",".join(DEFAULT_METRICS))
    parser.add_argument("--controllers", help="only these (comma-separated)")
    parser.add_argument("--any-params", action="store_true",
                        help="pair rows whatever their params (settings against defaults)")
    args = parser.parse_args()
    try:
        old, new = load_rows(args.old), load_rows(args.new)
    except UsageError as exc:
        print(f"revision_effect: {exc}", file=sys.stderr)
        return 2
    wanted = set(args.controllers.split(",")) if args.controllers else None
    for c in revision_effect(old, new, args.metrics.split(","), wanted, args.any_params):
        only = (f", only new {c['only_controller']} / only old {c['only_baseline']}"
                if c["test"] == "exact McNemar" else "")
        print(f"{c['controller']} {c['env']} d={c['density']:g} {c['metric']}: "
              f"{c['mean_diff']:+.3f} [{c['ci_low']:+.3f}, {c['ci_high']:+.3f}] (n={c['n']}, "
              f"p={c['p_value']:.2g}{only})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
