"""Results store: one sqlite row per finished episode, committed as it finishes (resume-safe).

Rows are keyed by (controller, env, density, params, seed, ego); `params` is the canonical JSON
of the overrides that differ from the defaults, and `ego` numbers the controlled cars of a
multi-ego env (0 on every other env): an episode is one row per ego, recorded together. A rerun
skips episodes that are done; an episode that raised
is stored with status 'failed' and its error, and is retried by the next run.

A store that another process holds locked is waited for (`LOCK_WAIT_S`, a signal stops the wait
at once), then refused with `StoreError` naming the lock; `ResultsStore(path, readonly=True)`
reads without writing anything (`compare`, `report`).
"""

from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path
from urllib.parse import quote

from apf_highway import signals
from apf_highway.errors import RunError, UsageError
from apf_highway.metrics import EpisodeMetrics

TOOL = "apf-highway"
"""The `meta` row that marks a store as ours."""
METRIC_COLUMNS = tuple(EpisodeMetrics.__dataclass_fields__)
KEY_COLUMNS = ("controller", "env", "density", "params", "seed")
"""An episode's key (its rows add `ego`)."""
KNOWN_BEFORE = {"crashed_between_egos": 0.0}
"""Metrics whose value is known in every row of a store older than them: multi-ego envs ran
only once `crashed_between_egos` existed, so an older row's is 0 (filled in, not recomputed)."""

_EPISODES = f"""
CREATE TABLE IF NOT EXISTS {{name}} (
    controller TEXT NOT NULL, env TEXT NOT NULL, density REAL NOT NULL, params TEXT NOT NULL,
    seed INTEGER NOT NULL, ego INTEGER NOT NULL DEFAULT 0, status TEXT NOT NULL, error TEXT,
    {", ".join(f"{c} REAL" for c in METRIC_COLUMNS)},
    PRIMARY KEY (controller, env, density, params, seed, ego)
);
"""
_SCHEMA = _EPISODES.format(name="episodes") + """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
"""


LOCK_WAIT_S = 30.0
"""How long a command waits for a store that another process holds locked [s]."""
_LOCK_POLL_S = 0.05
"""sqlite's own busy wait per try [s]; between tries a signal can stop the wait."""


class StoreError(RunError):
    """A store that cannot be used for a reason that is not the user's input: locked by
    another process, or on a read-only file system (exit 1)."""


def canonical_params(overrides: dict) -> str:
    """Stable text of a parameter override dict (sorted keys, floats as floats)."""
    return json.dumps({k: overrides[k] for k in sorted(overrides)}, separators=(",", ":"))


class ResultsStore:
    """sqlite3 store in DIR/results.sqlite. Use as a context manager or call close().

    readonly: open an existing store for reading only (no folder, table or row is created);
    UsageError when `path` is missing or not a store of ours."""

    def __init__(self, path: Path, readonly: bool = False) -> None:
        self.path = Path(path)
        self.readonly = readonly
        if readonly:
            if not self.path.is_file():
                raise UsageError(f"{self.path} is not a results store (no such file)")
            uri = f"file:{quote(str(self.path.resolve()))}?mode=ro"
            self.db = sqlite3.connect(uri, uri=True, timeout=_LOCK_POLL_S)
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.db = sqlite3.connect(self.path, timeout=_LOCK_POLL_S)
        try:
            self._open()
        except BaseException:
            self.db.close()
            raise

    def _open(self) -> None:
        try:
            tables = {r[0] for r in self._run(lambda: self.db.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'").fetchall())}
        except sqlite3.DatabaseError as exc:  # "file is not a database" (lock waits: `_run`)
            raise UsageError(f"{self.path} is not an apf-highway results store "
                             f"({exc})") from None
        if self.readonly and not tables:
            raise UsageError(f"{self.path} is not an apf-highway results store (it is empty)")
        if tables and not ({"episodes", "meta"} <= tables and self._run(self._is_ours)):
            raise UsageError(f"{self.path} holds another program's tables "
                             f"({', '.join(sorted(tables))}); use another --out")
        if self.readonly:
            return
        self._run(lambda: self.db.executescript(_SCHEMA))
        self._run(self._add_ego_key)
        self._run(self._add_missing_columns)
        self._run(lambda: (self.db.execute("INSERT OR IGNORE INTO meta VALUES ('tool', ?)",
                                           (TOOL,)), self.db.commit()))

    def _run(self, operation):
        """operation() with the store's lock waited for: a try every `_LOCK_POLL_S` for up to
        `LOCK_WAIT_S`, a signal honoured between tries; StoreError when the lock is still held,
        or when the file cannot be written (read-only)."""
        deadline = time.monotonic() + LOCK_WAIT_S
        while True:
            try:
                return operation()
            except sqlite3.OperationalError as exc:
                text = str(exc)
                if "locked" not in text and "busy" not in text:
                    if "readonly" in text or "read-only" in text:
                        raise StoreError(f"{self.path} cannot be written ({text}); use an "
                                         "--out on a writable disk") from None
                    raise StoreError(f"{self.path}: {text}") from None
                if self.db.in_transaction:
                    self.db.rollback()
                if time.monotonic() >= deadline:
                    raise StoreError(f"{self.path} is locked by another process (waited "
                                     f"{LOCK_WAIT_S:.0f} s); let it finish or use another "
                                     "--out") from None
                signals.check()
                time.sleep(_LOCK_POLL_S)

    def _add_ego_key(self) -> None:
        """A store written before multi-ego envs (no `ego` column) is rebuilt, in one
        transaction, with `ego` in its key and 0 in every row (they are all single-ego), and
        the metrics `KNOWN_BEFORE` it lacks filled in."""
        have = [r[1] for r in self.db.execute("PRAGMA table_info(episodes)")]
        if "ego" in have:
            return
        kept = ", ".join(have)
        known = "".join(f"UPDATE episodes_keyed SET {c} = {value!r};"
                        for c, value in KNOWN_BEFORE.items() if c not in have)
        self.db.executescript(
            "BEGIN;" + _EPISODES.format(name="episodes_keyed")
            + f"INSERT INTO episodes_keyed ({kept}) SELECT {kept} FROM episodes;" + known
            + "DROP TABLE episodes; ALTER TABLE episodes_keyed RENAME TO episodes; COMMIT;")

    def _add_missing_columns(self) -> None:
        """A store written before a metric existed gets its column: empty, so that `done_keys`
        counts its episodes as not done and a rerun recomputes them (never a default), but for
        the metrics `KNOWN_BEFORE`, filled with their known value."""
        have = {r[1] for r in self.db.execute("PRAGMA table_info(episodes)")}
        for column in METRIC_COLUMNS:
            if column not in have:
                self.db.execute(f"ALTER TABLE episodes ADD COLUMN {column} REAL")
                if column in KNOWN_BEFORE:
                    self.db.execute(f"UPDATE episodes SET {column} = ?",
                                    (KNOWN_BEFORE[column],))
        self.db.commit()

    def _is_ours(self) -> bool:
        row = self.db.execute("SELECT value FROM meta WHERE key = 'tool'").fetchone()
        return row is not None and row[0] == TOOL

    def __enter__(self) -> ResultsStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.db.close()

    def get_meta(self, key: str) -> str | None:
        row = self._run(lambda: self.db.execute("SELECT value FROM meta WHERE key = ?",
                                                (key,)).fetchone())
        return row[0] if row else None

    def set_meta(self, key: str, value: str) -> None:
        self._run(lambda: (self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)",
                                           (key, value)), self.db.commit()))

    def done_keys(self) -> set[tuple]:
        """Keys of the episodes finished with every metric column filled (in any ego's row:
        an episode's rows are recorded together)."""
        complete = " AND ".join(f"{c} IS NOT NULL" for c in METRIC_COLUMNS)
        rows = self._run(lambda: self.db.execute(
            f"SELECT {', '.join(KEY_COLUMNS)} FROM episodes WHERE status = 'ok' AND {complete}"
        ).fetchall())
        return {tuple(r) for r in rows}

    def record(self, key: tuple, metrics: EpisodeMetrics | list | None,
               error: str | None = None) -> None:
        """Insert or replace one episode (`metrics`: one per ego, or one for a single-ego
        env; None with an error) and commit at once."""
        egos = metrics if isinstance(metrics, list) else [metrics]
        status = "ok" if error is None else "failed"
        cols = (*KEY_COLUMNS, "ego", "status", "error", *METRIC_COLUMNS)
        rows = []
        for ego, m in enumerate(egos):
            values = [None] * len(METRIC_COLUMNS)
            if m is not None:
                d = m.to_dict()
                values = [float(d[c]) for c in METRIC_COLUMNS]
            rows.append((*key, ego, status, error, *values))

        where = " AND ".join(f"{c} = ?" for c in KEY_COLUMNS)

        def write():
            self.db.execute(f"DELETE FROM episodes WHERE {where}", key)
            self.db.executemany(f"INSERT INTO episodes ({', '.join(cols)}) "
                                f"VALUES ({', '.join('?' * len(cols))})", rows)
            self.db.commit()

        self._run(write)

    def rows(self, status: str = "ok") -> list[dict]:
        """Episodes of a status; 'ok' rows only with every metric column filled (of those the
        store has: a store read read-only may predate a metric)."""
        have = {r[1] for r in self._run(lambda: self.db.execute(
            "PRAGMA table_info(episodes)").fetchall())}
        complete = "".join(f" AND {c} IS NOT NULL" for c in METRIC_COLUMNS if c in have) if (
            status == "ok") else ""

        def select():
            cur = self.db.execute(
                f"SELECT * FROM episodes WHERE status = ?{complete} ORDER BY controller, env, "
                "density, params, seed" + (", ego" if "ego" in have else ""), (status,))
            return [c[0] for c in cur.description], cur.fetchall()

        names, rows = self._run(select)
        return [dict(zip(names, r, strict=True)) for r in rows]
