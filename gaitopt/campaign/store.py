"""The result store: one SQLite file, one row per run, written the moment the run ends.

Durability: WAL journal, each finished run committed in its own transaction by the one writer
(the parent process; workers only return results). A campaign killed at any moment keeps every
run committed before; a rerun asks :meth:`Store.done_keys` and runs only the rest.

Upsert semantics: the primary key is the run key (hash of runner and parameters). A row is
written once. The only overwrite ever made is a *failed* row replaced by a new outcome when the
user reruns with ``retry_failed``; a successful (``status = 'ok'``) row is never overwritten, so
no run is counted twice.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from gaitopt.campaign.expand import RunSpec
from gaitopt.campaign.runners import RESULT_FIELDS
from gaitopt.campaign.worker import Outcome
from gaitopt.errors import InputError

SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS campaigns (
    name TEXT PRIMARY KEY,
    spec TEXT NOT NULL,
    n_runs INTEGER NOT NULL,
    created_at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS runs (
    key TEXT PRIMARY KEY,
    campaign TEXT NOT NULL,
    idx INTEGER NOT NULL,
    params TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    reason TEXT,
    result TEXT,
    elapsed_s REAL,
    finished_at TEXT NOT NULL,
    cpu_s REAL
);
CREATE INDEX IF NOT EXISTS runs_by_campaign ON runs (campaign, idx);
"""

#: columns that depend on the machine and the moment, not on the run's parameters
VOLATILE = ("elapsed_s", "cpu_s", "finished_at")


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


class Store:
    """A campaign result database at ``path`` (created if missing)."""

    def __init__(self, path: str | Path, create: bool = True) -> None:
        self.path = Path(path)
        if not create and not self.path.exists():
            raise InputError("DB", str(path), "no such result database")
        try:
            self.con = sqlite3.connect(self.path, timeout=30, isolation_level=None)
            self.con.execute("PRAGMA journal_mode=WAL")
            self.con.execute("PRAGMA synchronous=NORMAL")
            self.con.executescript(_SCHEMA)
            row = self.con.execute("SELECT value FROM meta WHERE key='schema'").fetchone()
        except sqlite3.DatabaseError as exc:
            raise InputError("DB", str(path), f"not a gaitopt result database: {exc}") from None
        if row is None:
            self.con.execute("INSERT OR IGNORE INTO meta VALUES ('schema', ?)",
                             (str(SCHEMA_VERSION),))
        elif int(row[0]) != SCHEMA_VERSION:
            raise InputError("DB", str(path), f"schema version {row[0]}, this gaitopt reads "
                             f"{SCHEMA_VERSION}")
        cols = {r[1] for r in self.con.execute("PRAGMA table_info(runs)")}
        if "cpu_s" not in cols:  # databases written before the column existed
            self.con.execute("ALTER TABLE runs ADD COLUMN cpu_s REAL")

    def close(self) -> None:
        """Close the connection (the WAL is checkpointed by SQLite)."""
        self.con.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ writing

    def register_campaign(self, name: str, spec: Mapping[str, Any], n_runs: int) -> None:
        """Record (or refresh) the campaign's description."""
        self.con.execute(
            "INSERT INTO campaigns VALUES (?, ?, ?, ?) ON CONFLICT(name) DO UPDATE SET "
            "spec = excluded.spec, n_runs = excluded.n_runs",
            (name, json.dumps(spec, sort_keys=True), n_runs, _now()))

    def put(self, campaign: str, run: RunSpec, out: Outcome) -> bool:
        """Commit one finished run in its own transaction. Returns False (and writes nothing)
        if the key already holds a successful row."""
        cur = self.con.execute(
            "INSERT INTO runs (key, campaign, idx, params, status, reason, result, elapsed_s, "
            "finished_at, cpu_s) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?) "
            "ON CONFLICT(key) DO UPDATE SET "
            "campaign = excluded.campaign, idx = excluded.idx, status = excluded.status, "
            "reason = excluded.reason, result = excluded.result, "
            "elapsed_s = excluded.elapsed_s, finished_at = excluded.finished_at, "
            "cpu_s = excluded.cpu_s WHERE runs.status = 'failed'",
            (run.key, campaign, run.index, json.dumps(dict(run.params), sort_keys=True),
             out.status, out.reason,
             None if out.result is None else json.dumps(out.result, sort_keys=True),
             out.elapsed_s, _now(), out.cpu_s))
        return cur.rowcount > 0

    # ------------------------------------------------------------------ reading

    def done_keys(self, keys: Iterable[str], include_failed: bool = True) -> set[str]:
        """The subset of ``keys`` already stored (only successful ones if not
        ``include_failed``)."""
        want = set(keys)
        q = "SELECT key FROM runs" + ("" if include_failed else " WHERE status = 'ok'")
        return {k for (k,) in self.con.execute(q) if k in want}

    def records(self, keys: Sequence[str] | None = None) -> list[dict[str, Any]]:
        """Raw stored runs: dicts with ``key, campaign, index, params, status, reason, result,
        elapsed_s, cpu_s, finished_at``; in the order of ``keys`` (missing keys skipped), or,
        for all runs, by campaign then index."""
        rows = self.con.execute(
            "SELECT key, campaign, idx, params, status, reason, result, elapsed_s, finished_at, "
            "cpu_s FROM runs ORDER BY campaign, idx, key").fetchall()
        recs = {r[0]: {"key": r[0], "campaign": r[1], "index": r[2],
                       "params": json.loads(r[3]), "status": r[4], "reason": r[5],
                       "result": None if r[6] is None else json.loads(r[6]),
                       "elapsed_s": r[7], "cpu_s": r[9], "finished_at": r[8]} for r in rows}
        if keys is None:
            return list(recs.values())
        return [recs[k] for k in keys if k in recs]

    def rows(self, runs: Sequence[RunSpec] | None = None,
             volatile: bool = False) -> list[dict[str, Any]]:
        """Flat result rows (see :func:`make_row`), in the order of ``runs`` (their index
        replaces the stored one) or of :meth:`records`. ``volatile`` adds ``elapsed_s``,
        ``cpu_s`` and ``finished_at``."""
        if runs is None:
            recs = self.records()
        else:
            recs = self.records([r.key for r in runs])
            index = {r.key: r.index for r in runs}
            for rec in recs:
                rec["index"] = index[rec["key"]]
        return [make_row(rec, volatile) for rec in recs]

    def campaigns(self) -> list[dict[str, Any]]:
        """Stored campaign descriptions: ``name, spec (dict), n_runs, created_at``."""
        return [{"name": n, "spec": json.loads(s), "n_runs": k, "created_at": c}
                for n, s, k, c in self.con.execute(
                    "SELECT name, spec, n_runs, created_at FROM campaigns ORDER BY name")]


def make_row(rec: Mapping[str, Any], volatile: bool = False) -> dict[str, Any]:
    """One flat row: ``index, key, campaign``, the run's parameters, ``status`` and ``reason``,
    then the ``gaitopt run --json`` fields (``None`` when the run failed, but for a run stopped
    by its CPU limit, which keeps what it achieved; ``works`` False for every failed run), then
    any further result fields in name order (prefixed ``result_`` where a name is also a
    parameter)."""
    row: dict[str, Any] = {"index": rec["index"], "key": rec["key"],
                           "campaign": rec["campaign"]}
    params = rec["params"]
    row.update(params)
    row["status"] = rec["status"]
    row["reason"] = rec["reason"]
    result = rec["result"] or {}
    for f in RESULT_FIELDS:
        row[f] = result.get(f)
    if rec["status"] != "ok" or row["works"] is None:
        row["works"] = False
    for f in sorted(set(result) - set(RESULT_FIELDS)):
        row[f"result_{f}" if f in row else f] = result[f]
    if volatile:
        row["elapsed_s"] = rec["elapsed_s"]
        row["cpu_s"] = rec.get("cpu_s")
        row["finished_at"] = rec["finished_at"]
    return row
