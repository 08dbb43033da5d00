"""Recompute the `offroad` flag of stored benchmark tables after its definition changed (the ego's
centre on no lane of the network nor between two lanes of one road, `metrics.on_road`; before,
not on the lane highway-env takes as the ego's).

    python experiments/studies/recheck_offroad.py DIR [DIR ...] [--workers 2]

The new flag can only clear an old one, so only the episodes flagged off the road are rerun
(episodes are deterministic: `bench.spec_from_row`). Each rerun must reproduce every other
column of its stored row but the timing ones, or nothing is written. Then, where a flag was
cleared, DIR's episodes.csv, summary.csv and summary.md are written again: the summary's
off-road rate recounted, every other cell kept (compare.csv and the figures do not read the
flag). Prints, per folder, the episodes rerun and the flags cleared, with the (env,
controller, seed) of each.
"""

import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path

from apf_highway.bench import run_local, spec_from_row
from apf_highway.errors import UsageError
from apf_highway.exports import (
    EPISODE_COLUMNS,
    SUMMARY_COLUMNS,
    _fmt,
    atomic_write_text,
    csv_text,
    episode_rows,
    summary_markdown,
)
from apf_highway.store import KEY_COLUMNS, METRIC_COLUMNS

TIMING = ("controller_us", "env_step_us")
GROUP = ("controller", "env", "density", "params")
"""The columns a summary row groups its episodes by."""
TEXT = GROUP[:2] + GROUP[3:]
"""The summary's text columns."""
EXPORTED = tuple(c for c in METRIC_COLUMNS if c in EPISODE_COLUMNS)
"""The metric columns episodes.csv holds (not `steps`, which no export reads)."""


def read_folder(folder: Path) -> list[dict]:
    """The folder's episodes.csv rows."""
    episodes = folder / "episodes.csv"
    if not episodes.is_file():
        raise UsageError(f"{folder} holds no episodes.csv")
    with episodes.open(newline="") as fh:
        reader = csv.DictReader(fh)
        rows, missing = list(reader), set(EPISODE_COLUMNS) - set(reader.fieldnames or ())
    if missing and any(row["offroad"] == "1" for row in rows):
        raise UsageError(f"{episodes} was written before column(s) {', '.join(sorted(missing))} "
                         "existed; rerun its benchmark instead")
    return rows


def rerun_flagged(rows: list[dict], workers: int) -> dict[int, object]:
    """Row number -> the rerun's `EpisodeMetrics`, for every row flagged off the road."""
    todo = [(i, spec_from_row(row)) for i, row in enumerate(rows) if row["offroad"] == "1"]
    rerun = {}
    for i, metrics, error in run_local(todo, workers):
        if error is not None:
            raise RuntimeError(f"row {i} ({rows[i]['env']}, {rows[i]['controller']}, seed "
                               f"{rows[i]['seed']}) failed: {error}")
        rerun[i] = metrics
    return rerun


def mismatches(row: dict, metrics) -> list[str]:
    """The columns (but the flag and the timing ones) where a rerun differs from its row."""
    new = episode_rows([{**metrics.to_dict(), **{k: row[k] for k in KEY_COLUMNS}}])[0]
    return [c for c in EXPORTED if c not in (*TIMING, "offroad")
            and str(_fmt(new[c])) != row[c]]


def rewrite(folder: Path, rows: list[dict]) -> None:
    """Write the folder's episodes.csv from `rows`, and its summary.csv and summary.md with each
    group's `offroad_rate` recounted from them, and only the changed groups' off-road cells of
    the Markdown table written again (every other cell as it was: recomputed from the rounded
    episodes.csv, the means and medians would move in their last digit)."""
    groups: dict[tuple, list[int]] = defaultdict(list)
    for row in rows:
        groups[tuple(row[k] for k in GROUP)].append(int(row["offroad"]))
    with (folder / "summary.csv").open(newline="") as fh:
        summary = list(csv.DictReader(fh))
    changed = []
    for i, row in enumerate(summary):
        flags = groups[tuple(row[k] for k in GROUP)]
        rate = _fmt(sum(flags) / len(flags))
        if rate != row["offroad_rate"]:
            row["offroad_rate"] = rate
            changed.append(i)
    numbers = [{k: (v if k in TEXT or v == "" else float(v)) for k, v in row.items()}
               for row in summary]  # "": a metric that does not apply to the env
    for row in numbers:
        row["episodes"] = int(row["episodes"])
    # the off-road cell of the changed groups' rows only (every other cell was formatted from
    # full precision, which the CSV no longer holds)
    lines = (folder / "summary.md").read_text().split("\n")
    table = summary_markdown(numbers).split("\n")
    column = table[0].split(" | ").index("off road")
    for i in changed:
        cells = lines[i + 2].split(" | ")  # after the header and the rule
        cells[column] = table[i + 2].split(" | ")[column]
        lines[i + 2] = " | ".join(cells)
    atomic_write_text(folder / "episodes.csv", csv_text(rows, EPISODE_COLUMNS))
    atomic_write_text(folder / "summary.csv", csv_text(summary, SUMMARY_COLUMNS))
    atomic_write_text(folder / "summary.md", "\n".join(lines))

def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    try:
        if args.workers < 1:
            raise UsageError(f"--workers {args.workers} must be >= 1")
        loaded = [(folder, read_folder(folder)) for folder in args.folders]
    except UsageError as exc:
        print(f"recheck_offroad: {exc}", file=sys.stderr)
        return 2
    for folder, rows in loaded:
        rerun = rerun_flagged(rows, args.workers)
        for i, metrics in rerun.items():
            differ = mismatches(rows[i], metrics)
            if differ:
                print(f"recheck_offroad: {folder}: {rows[i]['env']} {rows[i]['controller']} seed "
                      f"{rows[i]['seed']} does not reproduce ({', '.join(differ)}); nothing "
                      "written", file=sys.stderr)
                return 1
        cleared = [i for i, m in rerun.items() if not m.offroad]
        for i in cleared:
            rows[i]["offroad"] = "0"
        if cleared:
            rewrite(folder, rows)
        print(f"{folder}: {len(rerun)} episodes off the road rerun, {len(cleared)} cleared")
        for i in cleared:
            print(f"  cleared: {rows[i]['env']} {rows[i]['controller']} seed {rows[i]['seed']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
