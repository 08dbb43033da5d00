"""Results store: one sqlite row per finished episode, committed as it finishes (resume-safe).

Rows are keyed by (controller, env, density, params, seed); `params` is the canonical JSON of the
overrides that differ from the defaults. A rerun skips keys that are done; an episode that raised
is stored with status 'failed' and its error, and is retried by the next run.
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

from apf_highway.errors import UsageError
from apf_highway.metrics import EpisodeMetrics

TOOL = "apf-highway"
"""The `meta` row that marks a store as ours."""
METRIC_COLUMNS = tuple(EpisodeMetrics.__dataclass_fields__)
KEY_COLUMNS = ("controller", "env", "density", "params", "seed")

_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS episodes (
    controller TEXT NOT NULL, env TEXT NOT NULL, density REAL NOT NULL, params TEXT NOT NULL,
    seed INTEGER NOT NULL, status TEXT NOT NULL, error TEXT,
    {", ".join(f"{c} REAL" for c in METRIC_COLUMNS)},
    PRIMARY KEY (controller, env, density, params, seed)
);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
"""


def canonical_params(overrides: dict) -> str:
    """Stable text of a parameter override dict (sorted keys, floats as floats)."""
    return json.dumps({k: overrides[k] for k in sorted(overrides)}, separators=(",", ":"))


class ResultsStore:
    """sqlite3 store in DIR/results.sqlite. Use as a context manager or call close()."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(self.path, timeout=30)
        try:
            tables = {r[0] for r in self.db.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
        except sqlite3.DatabaseError:
            self.db.close()
            raise UsageError(f"{self.path} is not an apf-highway results store") from None
        if tables and not ({"episodes", "meta"} <= tables and self._is_ours()):
            self.db.close()
            raise UsageError(f"{self.path} holds another program's tables "
                             f"({', '.join(sorted(tables))}); use another --out")
        self.db.executescript(_SCHEMA)
        self._add_missing_columns()
        self.db.execute("INSERT OR IGNORE INTO meta VALUES ('tool', ?)", (TOOL,))
        self.db.commit()

    def _add_missing_columns(self) -> None:
        """A store written before a metric existed gets its column (empty); `done_keys` then
        counts its episodes as not done, so a rerun recomputes them (never a default)."""
        have = {r[1] for r in self.db.execute("PRAGMA table_info(episodes)")}
        for column in METRIC_COLUMNS:
            if column not in have:
                self.db.execute(f"ALTER TABLE episodes ADD COLUMN {column} REAL")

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
        row = self.db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return row[0] if row else None

    def set_meta(self, key: str, value: str) -> None:
        self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, value))
        self.db.commit()

    def done_keys(self) -> set[tuple]:
        """Keys of the episodes finished with every metric column filled."""
        complete = " AND ".join(f"{c} IS NOT NULL" for c in METRIC_COLUMNS)
        rows = self.db.execute(
            f"SELECT {', '.join(KEY_COLUMNS)} FROM episodes WHERE status = 'ok' AND {complete}"
        ).fetchall()
        return {tuple(r) for r in rows}

    def record(self, key: tuple, metrics: EpisodeMetrics | None, error: str | None = None
               ) -> None:
        """Insert or replace one episode and commit at once."""
        values = [None] * len(METRIC_COLUMNS)
        if metrics is not None:
            d = metrics.to_dict()
            values = [float(d[c]) for c in METRIC_COLUMNS]
        status = "ok" if error is None else "failed"
        cols = (*KEY_COLUMNS, "status", "error", *METRIC_COLUMNS)
        self.db.execute(
            f"INSERT OR REPLACE INTO episodes ({', '.join(cols)}) "
            f"VALUES ({', '.join('?' * len(cols))})", (*key, status, error, *values))
        self.db.commit()

    def rows(self, status: str = "ok") -> list[dict]:
        """Episodes of a status; 'ok' rows only with every metric column filled."""
        complete = "".join(f" AND {c} IS NOT NULL" for c in METRIC_COLUMNS) if (
            status == "ok") else ""
        cur = self.db.execute(
            f"SELECT * FROM episodes WHERE status = ?{complete} ORDER BY controller, env, "
            "density, params, seed", (status,))
        names = [c[0] for c in cur.description]
        return [dict(zip(names, r, strict=True)) for r in cur.fetchall()]
