"""Paired comparisons: each driver against a baseline on the same episodes.

Two drivers that ran the same env, density, params and seeds met the same traffic at the start
(on a multi-ego env, each ego is paired with the same ego of the other driver),
so the per-seed difference is the fair comparison; separate per-driver intervals waste that
pairing (shapes each at its own preset, `--params tuned`, pair as one setting:
`presets.setting_label`). For every (controller, baseline, env, density, params) group and metric:

- continuous metrics (the score among them): n paired seeds, the mean of the differences
  (controller - baseline) with its Student-t 95 % interval, and the two-sided Wilcoxon
  signed-rank p-value;
- events (crashed, crashed_at_fault, comfortable, ttc_ok, arrived, crashed_head_on,
  overtook): the mean difference of the
  0/1 values with the same interval, the discordant pairs (only the controller, only the
  baseline) and the exact McNemar p-value.
"""

from __future__ import annotations

from collections import defaultdict

from apf_highway.metrics import applies
from apf_highway.presets import setting_label
from apf_highway.stats import mcnemar_exact_p, mean_interval, signed_rank_p

DEFAULT_BASELINE = "centred-ellipse"
CONTINUOUS = ("score", "score_pace", "mean_speed_mps", "route_progress_m", "rms_jerk_mps3",
              "min_ttc_s", "min_ttc_projected_s", "lane_changes", "max_abs_lon_jerk_mps3",
              "max_abs_jerk_mps3", "max_abs_lat_accel_mps2", "cars_passed")
EVENTS = ("crashed", "crashed_at_fault", "comfortable", "ttc_ok", "arrived", "crashed_head_on",
          "overtook", "crashed_between_egos")
COLUMNS = ("controller", "baseline", "env", "density", "params", "metric", "test", "n",
           "mean_diff", "ci_low", "ci_high", "p_value", "only_controller", "only_baseline")


def paired_comparisons(rows: list[dict], baseline: str = DEFAULT_BASELINE) -> list[dict]:
    """Rows of `COLUMNS` for every controller against `baseline` (see the module docstring).
    Metrics missing from the rows (an older store) or that do not apply to the env
    (`metrics.applies`) are skipped; a group without the baseline gives nothing."""
    groups: dict[tuple, dict[str, dict[int, dict]]] = defaultdict(lambda: defaultdict(dict))
    for r in rows:
        groups[(r["env"], float(r["density"]), setting_label(r["controller"], r["params"]))][
            r["controller"]][(int(r["seed"]), int(r.get("ego") or 0))] = r
    out = []
    for (env, density, params), by_controller in sorted(groups.items()):
        base = by_controller.get(baseline)
        if base is None:
            continue
        for controller, episodes in sorted(by_controller.items()):
            seeds = sorted(set(episodes) & set(base))
            if controller == baseline or not seeds:
                continue
            pairs = [(episodes[s], base[s]) for s in seeds]
            key = {"controller": controller, "baseline": baseline, "env": env,
                   "density": density, "params": params}
            for metric in CONTINUOUS + EVENTS:
                if not applies(metric, env) or not all(
                        _has(a, metric) and _has(b, metric) for a, b in pairs):
                    continue
                out.append({**key, **compared_metric(metric, pairs)})
    return out


def _has(row: dict, metric: str) -> bool:
    return row.get(metric) not in (None, "")


def compared_metric(metric: str, pairs: list[tuple[dict, dict]]) -> dict:
    """`COLUMNS` of `metric` over (controller row, baseline row) pairs: n, the mean difference
    with its t 95 % interval, the test and its p (and the discordant pairs of an event)."""
    a = [float(x[metric]) for x, _ in pairs]
    b = [float(y[metric]) for _, y in pairs]
    diffs = [x - y for x, y in zip(a, b, strict=True)]
    mean, low, high = mean_interval(diffs)
    result = {"metric": metric, "n": len(diffs), "mean_diff": mean, "ci_low": low,
              "ci_high": high}
    if metric in EVENTS:
        only_a = sum(1 for x, y in zip(a, b, strict=True) if x and not y)
        only_b = sum(1 for x, y in zip(a, b, strict=True) if y and not x)
        return {**result, "test": "exact McNemar", "p_value": mcnemar_exact_p(only_a, only_b),
                "only_controller": only_a, "only_baseline": only_b}
    return {**result, "test": "signed-rank", "p_value": signed_rank_p(diffs),
            "only_controller": "", "only_baseline": ""}


def load_rows(path) -> list[dict]:
    """Episode rows of a bench folder (its results.sqlite) or of an episodes.csv file; UsageError
    when neither can be read."""
    import csv
    import sqlite3
    from pathlib import Path

    from apf_highway.errors import UsageError

    path = Path(path)
    try:
        if path.is_dir():
            db = path / "results.sqlite"
            if not db.is_file():
                raise UsageError(f"{path} holds no results.sqlite")
            from apf_highway.store import ResultsStore

            with ResultsStore(db, readonly=True) as store:
                rows = store.rows("ok")
            if not rows:
                raise UsageError(f"{db} holds no finished episodes")
            return rows
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, UnicodeDecodeError, sqlite3.Error, csv.Error) as exc:
        raise UsageError(f"cannot read episodes from {path}: {exc}") from None
    needed = {"controller", "env", "density", "params", "seed"}
    if not rows or not needed <= set(rows[0]):
        raise UsageError(f"{path} has no episode rows with columns {', '.join(sorted(needed))}")
    return rows


def select_rows(path, keep, controllers: str | None = None) -> list[dict]:
    """The `load_rows` of path for which keep(row) holds, of the given controllers only
    (comma-separated; None for all), sorted by controller, env, density, params and seed: the
    episodes a diagnostic script reruns."""
    wanted = set(controllers.split(",")) if controllers else None
    rows = [r for r in load_rows(path) if keep(r) and (wanted is None or r["controller"] in wanted)]
    return sorted(rows, key=lambda r: (r["controller"], r["env"], float(r["density"]),
                                       r["params"], int(r["seed"])))


def verdict(row: dict, alpha: float = 0.05) -> str:
    """Words for one comparison row: which way the difference goes, or that n seeds cannot
    tell (p >= alpha)."""
    if row["p_value"] >= alpha:
        return f"no difference shown ({row['n']} seeds, p = {row['p_value']:.2f})"
    sign = "higher" if row["mean_diff"] > 0 else "lower"
    return f"{sign} by {abs(row['mean_diff']):.3g} (p = {row['p_value']:.2g})"
