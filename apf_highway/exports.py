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

from apf_highway.stats import mean_interval, wilson_interval

EPISODE_COLUMNS = ("controller", "env", "seed", "density", "params", "crashed", "offroad",
                   "sim_time_s", "distance_m", "mean_speed_mps", "min_ttc_s", "min_gap_m",
                   "rms_jerk_mps3", "lane_changes", "controller_us", "env_step_us")
SUMMARY_COLUMNS = ("controller", "env", "density", "params", "episodes", "collision_rate",
                   "collision_ci_low", "collision_ci_high", "offroad_rate", "mean_speed_mps",
                   "mean_speed_ci_low", "mean_speed_ci_high", "distance_m", "min_ttc_s",
                   "rms_jerk_mps3", "lane_changes", "controller_us", "env_step_us")


def _file_mode() -> int:
    """The mode a new file gets under the process's umask (mkstemp's own is 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _atomic(path: Path, suffix: str, write) -> None:
    """write(temporary path) in the same folder, then rename it over `path`; the temporary file
    is removed when writing fails (a full disk, an interrupt)."""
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

    _atomic(path, ".tmp", write)


def atomic_save_figure(fig, path: Path) -> None:
    _atomic(path, ".png", lambda tmp: fig.savefig(tmp, dpi=110, bbox_inches="tight"))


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
        for flag in ("crashed", "offroad"):
            row[flag] = int(bool(row[flag]))
        row["lane_changes"] = int(row["lane_changes"])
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
        })
    return summary


def _mean(items, key) -> float:
    return float(np.mean([r[key] for r in items]))


def _median(items, key) -> float:
    return float(np.median([r[key] for r in items]))


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A GitHub Markdown table of already formatted cells."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def summary_markdown(summary: list[dict]) -> str:
    """A Markdown table: collision rate with its Wilson interval, speed with its t interval;
    TTC, controller and env-step times are medians over episodes of per-episode values."""
    header = ["controller", "env", "density", "params", "episodes", "collisions [95 % CI]",
              "off road", "mean speed m/s [95 % CI]", "median min TTC s", "RMS jerk m/s^3",
              "lane changes", "controller us", "env step us"]
    rows = [[s["controller"], s["env"], f"{s['density']:g}", s["params"] or "{}",
             str(s["episodes"]),
             f"{100 * s['collision_rate']:.1f} % [{100 * s['collision_ci_low']:.1f}, "
             f"{100 * s['collision_ci_high']:.1f}]",
             f"{100 * s['offroad_rate']:.0f} %",
             f"{s['mean_speed_mps']:.2f} [{s['mean_speed_ci_low']:.2f}, "
             f"{s['mean_speed_ci_high']:.2f}]",
             f"{s['min_ttc_s']:.2f}", f"{s['rms_jerk_mps3']:.2f}", f"{s['lane_changes']:.1f}",
             f"{s['controller_us']:.0f}", f"{s['env_step_us']:.0f}"] for s in summary]
    return markdown_table(header, rows)


def write_exports(store, out: Path, experiment=None) -> list[dict]:
    """Write episodes.csv, summary.csv, summary.md, failures and plots into `out`."""
    from apf_highway import plotting

    out = Path(out)
    rows = episode_rows(store.rows("ok"))
    summary = summarise(rows)
    atomic_write_text(out / "episodes.csv", csv_text(rows, EPISODE_COLUMNS))
    atomic_write_text(out / "summary.csv", csv_text(summary, SUMMARY_COLUMNS))
    atomic_write_text(out / "summary.md", summary_markdown(summary))
    failed = store.rows("failed")
    if failed:
        atomic_write_text(out / "failures.csv", csv_text(
            failed, ("controller", "env", "density", "params", "seed", "error")))
    if summary:
        for name, fig in plotting.bench_figures(summary, rows, experiment).items():
            atomic_save_figure(fig, out / name)
    return summary
