"""Exports of a results store: episodes.csv, summary.csv, summary.md and PNG plots.

Every file is written atomically (temporary file in the same folder, then rename), so an
interrupted run never leaves a truncated table.
"""

from __future__ import annotations

import csv
import io
import os
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np

from apf_highway.compare import COLUMNS as COMPARE_COLUMNS
from apf_highway.compare import DEFAULT_BASELINE, paired_comparisons
from apf_highway.errors import UsageError
from apf_highway.metrics import applies
from apf_highway.stats import mean_interval, wilson_interval

EPISODE_COLUMNS = ("controller", "env", "seed", "density", "params", "crashed", "offroad",
                   "sim_time_s", "distance_m", "mean_speed_mps", "min_ttc_s", "min_gap_m",
                   "rms_jerk_mps3", "lane_changes", "controller_us", "env_step_us",
                   "crashed_at_fault", "min_ttc_projected_s", "ttc_ok", "max_overspeed_mps",
                   "speed_limit_ok", "min_lon_accel_mps2", "max_lon_accel_mps2",
                   "max_abs_lat_accel_mps2", "max_abs_yaw_rate_radps",
                   "max_abs_yaw_accel_radps2", "max_abs_lon_jerk_mps3", "max_abs_jerk_mps3",
                   "comfortable", "arrived", "route_progress_m", "crashed_head_on",
                   "cars_passed", "overtook", "score", "score_pace", "progress_ratio",
                   "limit_progress_m", "pace_progress_m", "mean_overspeed_mps",
                   "against_flow_m", "ego", "crashed_between_egos")
FLAGS = ("crashed", "offroad", "crashed_at_fault", "ttc_ok", "speed_limit_ok", "comfortable",
         "arrived", "crashed_head_on", "overtook", "crashed_between_egos")
RATES = {"at_fault": "crashed_at_fault", "comfortable": "comfortable", "ttc_ok": "ttc_ok",
         "speed_limit_ok": "speed_limit_ok", "arrived": "arrived", "head_on": "crashed_head_on",
         "overtook": "overtook", "between_egos": "crashed_between_egos"}
"""Summary rate columns (with Wilson intervals) -> the episode flag they count."""
SUMMARY_COLUMNS = ("controller", "env", "density", "params", "episodes", "collision_rate",
                   "collision_ci_low", "collision_ci_high", "offroad_rate", "mean_speed_mps",
                   "mean_speed_ci_low", "mean_speed_ci_high", "distance_m", "min_ttc_s",
                   "rms_jerk_mps3", "lane_changes", "controller_us", "env_step_us",
                   *(f"{name}{part}" for name in RATES
                     for part in ("_rate", "_ci_low", "_ci_high")),
                   "max_abs_lon_jerk_mps3", "max_abs_jerk_mps3", "min_ttc_projected_s",
                   "route_progress_m", "cars_passed", "score", "score_ci_low",
                   "score_ci_high", "score_pace", "score_pace_ci_low", "score_pace_ci_high",
                   "progress_ratio")


def check_out_dir(path, flag: str = "--out") -> Path:
    """An output folder checked before anything runs: named, and neither a file, nor a symlink
    to nothing, nor inside a file. UsageError otherwise; the folder is made when first
    written."""
    text = str(path)
    if not text.strip():
        raise UsageError(f"{flag} '' names no folder")
    out = Path(text)
    if out.is_symlink() and not out.exists():
        raise UsageError(f"{flag} {text!r} is a symlink to {os.readlink(out)!r}, which does not "
                         "exist")
    if out.exists() and not out.is_dir():
        raise UsageError(f"{flag} {text!r} is a file, not a folder")
    above = next((p for p in out.parents if p.exists()), None)
    if above is not None and not above.is_dir():
        raise UsageError(f"{flag} {text!r} is inside {str(above)!r}, which is a file")
    return out


def _file_mode() -> int:
    """The mode a new file gets under the process's umask (mkstemp's own is 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def atomic_write(path: Path, suffix: str, write) -> None:
    """write(temporary path) in the same folder, then rename it over `path` with the mode a new
    file gets (`_file_mode`); the temporary file is removed when writing fails (a full disk, an
    interrupt)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, _file_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    def write(tmp):
        with open(tmp, "w", newline="") as fh:
            fh.write(text)

    atomic_write(path, ".tmp", write)


def atomic_save_figure(fig, path: Path) -> None:
    atomic_write(path, ".png", lambda tmp: fig.savefig(tmp, dpi=110, bbox_inches="tight"))


def csv_text(rows: list[dict], columns: tuple[str, ...]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({c: _fmt(row.get(c)) for c in columns})
    return buf.getvalue()


def _fmt(value):
    if isinstance(value, float):
        return f"{value:.6g}"
    return value


def episode_rows(store_rows: list[dict]) -> list[dict]:
    out = []
    for r in store_rows:
        row = dict(r)
        for flag in FLAGS:
            if flag in row:  # a store read read-only may predate a flag
                row[flag] = int(bool(row[flag]))
        row["lane_changes"] = int(row["lane_changes"])
        row["ego"] = int(row.get("ego") or 0)
        out.append(row)
    return out


def summarise(rows: list[dict]) -> list[dict]:
    """One row per (controller, env, density, params) with the summary columns (docs/design.md,
    Contracts)."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["controller"], r["env"], r["density"], r["params"])].append(r)
    summary = []
    for (controller, env, density, params), items in sorted(groups.items()):
        n = len(items)
        crashes = sum(int(bool(r["crashed"])) for r in items)
        low, high = wilson_interval(crashes, n)
        speed, s_low, s_high = mean_interval(r["mean_speed_mps"] for r in items)
        summary.append({
            "controller": controller, "env": env, "density": density, "params": params,
            "episodes": n, "collision_rate": crashes / n, "collision_ci_low": low,
            "collision_ci_high": high,
            "offroad_rate": sum(int(bool(r["offroad"])) for r in items) / n,
            "mean_speed_mps": speed, "mean_speed_ci_low": s_low, "mean_speed_ci_high": s_high,
            "distance_m": _mean(items, "distance_m"), "min_ttc_s": _median(items, "min_ttc_s"),
            "rms_jerk_mps3": _mean(items, "rms_jerk_mps3"),
            "lane_changes": _mean(items, "lane_changes"),
            "controller_us": _median(items, "controller_us"),
            "env_step_us": _median(items, "env_step_us"),
            **{f"{name}{part}": value for name, flag in RATES.items()
               for part, value in zip(("_rate", "_ci_low", "_ci_high"),
                                      _rate(items, flag) if applies(flag, env) else NA * 3,
                                      strict=True)},
            "max_abs_lon_jerk_mps3": _median(items, "max_abs_lon_jerk_mps3"),
            "max_abs_jerk_mps3": _median(items, "max_abs_jerk_mps3"),
            "min_ttc_projected_s": _median(items, "min_ttc_projected_s"),
            "route_progress_m": _mean(items, "route_progress_m"),
            "cars_passed": _mean(items, "cars_passed"),
            **_mean_interval(items, "score"), **_mean_interval(items, "score_pace"),
            "progress_ratio": _mean(items, "progress_ratio"),
        })
    return summary


NA = ("",)
"""A summary cell of a metric that does not apply to the env (`metrics.applies`): no value."""


def _rate(items, flag) -> tuple[float, float, float]:
    """Share of episodes with `flag` and its Wilson 95 % interval."""
    if any(r.get(flag, "") == "" for r in items):
        return (float("nan"),) * 3
    k = sum(int(bool(r[flag])) for r in items)
    return (k / len(items), *wilson_interval(k, len(items)))


def _mean_interval(items, key) -> dict:
    """`key`, `key_ci_low`, `key_ci_high`: a column's mean with its Student-t 95 % interval;
    NaN where rows lack it."""
    values = [r.get(key, "") for r in items]
    mean, low, high = (float("nan"),) * 3 if "" in values else mean_interval(
        float(v) for v in values)
    return {key: mean, f"{key}_ci_low": low, f"{key}_ci_high": high}


def _mean(items, key) -> float:
    """Mean of a column; NaN where rows lack it (an episodes.csv written before it existed)."""
    values = [r.get(key, "") for r in items]
    return float("nan") if "" in values else float(np.mean(values))


def _median(items, key) -> float:
    """Median of a column; NaN where rows lack it."""
    values = [r.get(key, "") for r in items]
    return float("nan") if "" in values else float(np.median(values))


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A GitHub Markdown table of already formatted cells."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def summary_markdown(summary: list[dict]) -> str:
    """A Markdown table: collision rate with its Wilson interval, speed with its t interval;
    TTC, controller and env-step times are medians over episodes of per-episode values."""
    header = ["controller", "env", "density", "params", "episodes", "collisions [95 % CI]",
              "at fault [95 % CI]", "off road", "arrived [95 % CI]",
              "mean speed m/s [95 % CI]", "median min TTC s",
              "RMS jerk m/s^3", "comfortable [95 % CI]", "TTC ok [95 % CI]", "lane changes",
              "controller us", "env step us"]
    rows = [[s["controller"], s["env"], f"{s['density']:g}", s["params"] or "{}",
             str(s["episodes"]),
             f"{100 * s['collision_rate']:.1f} % [{100 * s['collision_ci_low']:.1f}, "
             f"{100 * s['collision_ci_high']:.1f}]",
             _rate_cell(s, "at_fault"),
             f"{100 * s['offroad_rate']:.0f} %", _rate_cell(s, "arrived"),
             f"{s['mean_speed_mps']:.2f} [{s['mean_speed_ci_low']:.2f}, "
             f"{s['mean_speed_ci_high']:.2f}]",
             f"{s['min_ttc_s']:.2f}", f"{s['rms_jerk_mps3']:.2f}",
             _rate_cell(s, "comfortable"), _rate_cell(s, "ttc_ok"), f"{s['lane_changes']:.1f}",
             f"{s['controller_us']:.0f}", f"{s['env_step_us']:.0f}"] for s in summary]
    return markdown_table(header, rows)


def _rate_cell(s: dict, name: str) -> str:
    """A rate with its interval in percent; a dash where the metric does not apply."""
    if s[name + "_rate"] == "":
        return "–"
    return (f"{100 * s[name + '_rate']:.0f} % [{100 * s[name + '_ci_low']:.0f}, "
            f"{100 * s[name + '_ci_high']:.0f}]")


def compare_markdown(rows: list[dict]) -> str:
    """The paired comparisons as a Markdown table: one line per (controller, condition,
    metric)."""
    if not rows:
        return ""
    header = ["controller", "baseline", "env", "density", "params", "metric", "n",
              "mean diff [95 % CI]", "test", "p", "discordant (only controller / only baseline)"]
    cells = [[r["controller"], r["baseline"], r["env"], f"{r['density']:g}", r["params"] or "{}",
              r["metric"], str(r["n"]),
              f"{r['mean_diff']:+.3g} [{r['ci_low']:+.3g}, {r['ci_high']:+.3g}]", r["test"],
              f"{r['p_value']:.3g}",
              f"{r['only_controller']} / {r['only_baseline']}" if r["only_controller"] != ""
              else ""] for r in rows]
    return markdown_table(header, cells)


def write_exports(store, out: Path, experiment=None, baseline: str = DEFAULT_BASELINE
                  ) -> list[dict]:
    """Write episodes.csv, summary.csv, summary.md, compare.csv (controllers against
    `baseline` on the same seeds), failures and plots into `out`."""
    from apf_highway import plotting

    out = Path(out)
    rows = episode_rows(store.rows("ok"))
    summary = summarise(rows)
    compared = paired_comparisons(rows, baseline)
    atomic_write_text(out / "episodes.csv", csv_text(rows, EPISODE_COLUMNS))
    atomic_write_text(out / "summary.csv", csv_text(summary, SUMMARY_COLUMNS))
    text = summary_markdown(summary)
    if compared:
        text += (f"\n## Paired comparisons against {baseline} (same seeds)\n\n"
                 + compare_markdown(compared))
        atomic_write_text(out / "compare.csv", csv_text(compared, COMPARE_COLUMNS))
    atomic_write_text(out / "summary.md", text)
    failed = store.rows("failed")
    if failed:
        atomic_write_text(out / "failures.csv", csv_text(
            failed, ("controller", "env", "density", "params", "seed", "error")))
    if summary:
        for name, fig in plotting.bench_figures(summary, rows, experiment, compared).items():
            atomic_save_figure(fig, out / name)
    return summary
