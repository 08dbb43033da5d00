"""Stored tables after a default changed: keep the rows a rerun does not touch, relabel the rest.

A results folder in docs/ holds its episodes.csv, not the store it came from. When a
parameter's default changes, the rows it acts on were run with its old value, and their
`params` (the overrides that differ from the defaults) no longer say so. Two commands:

    python -m apf_highway.tools.stored_rows keep FOLDER OUT --drop-controllers A,B
        [--drop-envs X,Y]
        OUT/results.sqlite seeded with FOLDER's rows but those of the dropped controllers on
        the dropped envs (default: the envs driven on a route); `apf-highway bench EXPERIMENT
        --out OUT` then runs just the dropped ones again and writes the whole table.

    python -m apf_highway.tools.stored_rows relabel FOLDER... --key routes.commit --old false
        Every APF row on an env driven on a route gets KEY = OLD in its params where it has no
        KEY (it ran with the old default), and loses KEY where it holds today's default; of a
        bench's exports (episodes.csv, summary, comparisons against the baseline its
        compare.csv names, plots) the files the folder holds are written again from them.

Rows come from episodes.csv, whose numbers have 6 significant digits; the metrics it does not
export are rebuilt (`steps` from `sim_time_s` and the env's policy frequency, those of
`store.KNOWN_BEFORE` at their known value). Bad input: one line, exit 2.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import sys
import tempfile
from functools import cache
from pathlib import Path

from apf_highway.errors import UsageError
from apf_highway.store import (
    KEY_COLUMNS,
    KNOWN_BEFORE,
    METRIC_COLUMNS,
    ResultsStore,
    canonical_params,
)


@cache
def env_facts(env_id: str) -> tuple[bool, int]:
    """(whether the APF controller drives `env_id`'s ego on a route, `route.plan` after a reset
    with seed 0; the policy frequency [Hz] its episodes run at), from one env."""
    from apf_highway import route
    from apf_highway.highway import make_env

    env = make_env(env_id)
    try:
        env.reset(seed=0)
        return route.plan(env.unwrapped) is not None, int(env.unwrapped.config["policy_frequency"])
    finally:
        env.close()


def drives_a_route(env_id: str) -> bool:
    """Whether the APF controller drives `env_id`'s ego on a route (`env_facts`)."""
    return env_facts(env_id)[0]


def read_rows(folder: Path) -> list[dict]:
    """The rows of FOLDER/episodes.csv, as strings, with the metrics it does not export
    rebuilt (module docstring)."""
    path = Path(folder) / "episodes.csv"
    if not path.is_file():
        raise UsageError(f"{path}: no such file")
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        row.setdefault("steps", str(round(float(row["sim_time_s"])
                                          * env_facts(row["env"])[1])))
        for column, value in KNOWN_BEFORE.items():
            row.setdefault(column, str(value))
    missing = [c for c in (*KEY_COLUMNS, *METRIC_COLUMNS) if rows and c not in rows[0]]
    if missing:
        raise UsageError(f"{path} lacks the columns {', '.join(missing)}")
    return rows


def seed_store(rows: list[dict], path: Path) -> ResultsStore:
    """A store at `path` (which must not exist) holding `rows` as finished episodes."""
    if path.exists():
        raise UsageError(f"{path} exists; give a new folder")
    store = ResultsStore(path)
    cols = (*KEY_COLUMNS, "ego", "status", *METRIC_COLUMNS)
    store.db.executemany(
        f"INSERT INTO episodes ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))})",
        [(r["controller"], r["env"], float(r["density"]), r["params"], int(r["seed"]),
          int(r.get("ego") or 0), "ok", *(float(r[c]) for c in METRIC_COLUMNS)) for r in rows])
    store.db.commit()
    return store


def is_apf(controller: str) -> bool:
    from apf_highway.fields import SHAPES

    return controller in SHAPES


def keep(folder: Path, out: Path, controllers: set[str], envs: set[str] | None) -> int:
    """Seed OUT's store with FOLDER's rows but the dropped ones; returns how many dropped."""
    rows = read_rows(folder)
    dropped = [r for r in rows if r["controller"] in controllers and (
        r["env"] in envs if envs is not None else drives_a_route(r["env"]))]
    kept = [r for r in rows if r not in dropped]
    seed_store(kept, Path(out) / "results.sqlite").close()
    return len(dropped)


def relabel_row(row: dict, key: str, old, new) -> dict:
    """`row` with its params saying KEY = OLD where it ran with the old default."""
    held = json.loads(row["params"] or "{}")
    if key not in held:
        held[key] = old
    elif held[key] == new:
        del held[key]
    return {**row, "params": canonical_params(held)}


def relabel(folder: Path, key: str, old) -> int:
    """Relabel FOLDER's rows in place (module docstring); returns how many changed."""
    from apf_highway.exports import DEFAULT_BASELINE, write_exports
    from apf_highway.params import default_value

    new = default_value(key)
    if new == old:
        raise UsageError(f"{key}'s default is {old!r} already")
    rows = read_rows(folder)
    out = [relabel_row(r, key, old, new) if is_apf(r["controller"]) and drives_a_route(r["env"])
           else r for r in rows]
    changed = sum(a["params"] != b["params"] for a, b in zip(rows, out, strict=True))
    baseline = DEFAULT_BASELINE
    compare = Path(folder) / "compare.csv"
    if compare.is_file():
        with compare.open(newline="") as handle:
            baseline = next(csv.DictReader(handle), {}).get("baseline") or baseline
    with tempfile.TemporaryDirectory() as tmp:
        store = seed_store(out, Path(tmp) / "results.sqlite")
        try:
            write_exports(store, Path(tmp), None, baseline)
        finally:
            store.close()
        for written in Path(tmp).iterdir():  # the files the folder holds, not more
            if (Path(folder) / written.name).is_file():
                shutil.copyfile(written, Path(folder) / written.name)
    return changed


def parse_value(text: str):
    """A command-line value as TOML reads it (false, 0.5, "name")."""
    import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    k = sub.add_parser("keep", help="seed a store with the rows a rerun keeps")
    k.add_argument("folder", type=Path)
    k.add_argument("out", type=Path)
    k.add_argument("--drop-controllers", required=True)
    k.add_argument("--drop-envs", default=None)
    r = sub.add_parser("relabel", help="say the old default in the rows that ran with it")
    r.add_argument("folders", type=Path, nargs="+")
    r.add_argument("--key", required=True)
    r.add_argument("--old", required=True)
    args = parser.parse_args(argv)
    try:
        if args.command == "keep":
            envs = set(args.drop_envs.split(",")) if args.drop_envs else None
            n = keep(args.folder, args.out, set(args.drop_controllers.split(",")), envs)
            print(f"{args.out}: {n} rows left to rerun")
        else:
            from apf_highway.params import default_value

            default_value(args.key)  # an unknown key: UsageError
            for folder in args.folders:
                print(f"{folder}: {relabel(folder, args.key, parse_value(args.old))} rows "
                      "relabelled")
    except (UsageError, KeyError, ValueError) as exc:
        print(f"stored_rows: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
