"""Do two benchmark runs drive the same episodes? Compares the behaviour columns (not the timing
ones) episode by episode, for the episodes both runs hold.

    python -m apf_highway.tools.compare_episodes OLD NEW [--controllers a,b] [--ignore-sim]
                                           [--ignore-param KEY]

OLD, NEW: a bench output folder (its results.sqlite, full precision) or an episodes.csv file
(as written, rounded). Two folders are compared at full precision; a folder against a CSV is
read as the episodes.csv it would write (`exports.episode_rows`, six digits). Prints how many
episodes are in both and how many match exactly, and for each that differs (20 at most) the
columns it differs in; exits 1 if any differs. `--ignore-param KEY`
pairs rows whose params differ only in KEY: a run with `--set KEY=...` against one without.
"""

import argparse
import csv
import io
import json
import sqlite3
import sys
from pathlib import Path

from apf_highway.compare import load_rows
from apf_highway.errors import UsageError
from apf_highway.exports import EPISODE_COLUMNS, csv_text, episode_rows

KEY = ("controller", "env", "density", "params", "seed", "ego")
"""An ego's row (`ego` 0 where a run predates multi-ego envs)."""
BEHAVIOUR = ("crashed", "offroad", "sim_time_s", "distance_m", "mean_speed_mps", "min_ttc_s",
             "min_gap_m", "rms_jerk_mps3", "lane_changes")


def without(params: str, keys) -> str:
    """A row's params without `keys` (`sim.stock`, the stock-road marker: to pair a --stock-sim
    run with its twin; a parameter set in one run only)."""
    values = json.loads(params)
    for key in keys:
        values.pop(key, None)
    return json.dumps(values, separators=(",", ":"))


def load(path: Path, as_csv: bool = False) -> dict:
    """(controller, env, density, params, seed, ego) -> behaviour values, from a store or a CSV;
    as_csv: a store's rows as its episodes.csv would hold them."""
    if path.is_dir() and not (path / "results.sqlite").is_file():
        raise UsageError(f"{path} holds no results.sqlite")
    if path.is_dir() and not as_csv:
        con = sqlite3.connect(f"file:{path / 'results.sqlite'}?mode=ro", uri=True)
        have = {r[1] for r in con.execute("PRAGMA table_info(episodes)")}
        key = [k if k in have else "0" for k in KEY]  # a store from before egos: ego 0
        rows = con.execute(f"SELECT {', '.join(key + list(BEHAVIOUR))} FROM episodes "
                           "WHERE status = 'ok'").fetchall()
        return {tuple(str(v) for v in r[:len(KEY)]): r[len(KEY):] for r in rows}
    rows = load_rows(path)  # UsageError: a folder without results.sqlite, an unreadable file
    if path.is_dir():
        rows = csv.DictReader(io.StringIO(csv_text(episode_rows(rows), EPISODE_COLUMNS)))
    return {tuple(str(r.get(k) or 0) if k == "ego" else r[k] for k in KEY):
            tuple(r[c] for c in BEHAVIOUR) for r in rows}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    parser.add_argument("--controllers", help="only these (comma-separated)")
    parser.add_argument("--ignore-sim", action="store_true",
                        help="pair rows that differ only in the stock-road marker")
    parser.add_argument("--ignore-param", action="append", default=[], metavar="KEY",
                        help="pair rows whose params differ only in KEY (repeatable)")
    args = parser.parse_args()
    try:
        as_csv = not (args.old.is_dir() and args.new.is_dir())
        old, new = load(args.old, as_csv), load(args.new, as_csv)
    except (OSError, sqlite3.Error, KeyError, UsageError) as exc:
        print(f"compare_episodes: cannot read the runs: {exc}", file=sys.stderr)
        return 2
    ignored = args.ignore_param + (["sim.stock"] if args.ignore_sim else [])
    if ignored:
        old, new = ({(k[0], k[1], k[2], without(k[3], ignored), *k[4:]): v
                     for k, v in run.items()} for run in (old, new))
    wanted = set(args.controllers.split(",")) if args.controllers else None
    common = [k for k in new if k in old and (wanted is None or k[0] in wanted)]
    differ = [k for k in common if old[k] != new[k]]
    print(f"{len(common)} episodes in both runs, {len(common) - len(differ)} identical in "
          f"{', '.join(BEHAVIOUR)}")
    for k in differ[:20]:
        columns = [c for c, a, b in zip(BEHAVIOUR, old[k], new[k], strict=True) if a != b]
        print("differs:", dict(zip(KEY, k, strict=True)), "in", ", ".join(columns))
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
