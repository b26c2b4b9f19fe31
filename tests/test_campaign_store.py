"""The SQLite result store (upsert semantics, durability settings) and CSV/Parquet export."""

from __future__ import annotations

import csv
import json
import sqlite3
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gaitopt.campaign.expand import RunSpec, run_key
from gaitopt.campaign.export import export, to_csv
from gaitopt.campaign.store import Store, make_row
from gaitopt.campaign.worker import Outcome
from gaitopt.errors import InputError


def run(i: int, **params: float | str) -> RunSpec:
    p: dict[str, float | str] = {"mu_deg": 30.0 + i, "primitives": "ours", **params}
    return RunSpec(i, run_key("gait", p), p)


OK = Outcome("ok", {"works": True, "net_rotation_deg": 720.0, "grasp_switches": 6,
                    "assumption_violations": [], "extra": 1}, None, 1.5)
BAD = Outcome("failed", None, "worker process died (SIGKILL)", 0.2)


def test_wal_mode_and_schema(tmp_path: Path) -> None:
    with Store(tmp_path / "r.db"):
        pass
    con = sqlite3.connect(tmp_path / "r.db")
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    cols = [r[1] for r in con.execute("PRAGMA table_info(runs)")]
    assert cols[:5] == ["key", "campaign", "idx", "params", "status"]
    pk = [r[1] for r in con.execute("PRAGMA table_info(runs)") if r[5]]
    assert pk == ["key"]


def test_each_put_is_committed_at_once(tmp_path: Path) -> None:
    db = tmp_path / "r.db"
    with Store(db) as s:
        s.put("c", run(0), OK)
        # another connection (another process, say) sees it before the writer closes
        other = sqlite3.connect(db)
        assert other.execute("SELECT count(*) FROM runs").fetchone()[0] == 1
        s.put("c", run(1), BAD)
        assert other.execute("SELECT count(*) FROM runs").fetchone()[0] == 2


def test_ok_rows_are_never_overwritten_failed_rows_may_be(tmp_path: Path) -> None:
    with Store(tmp_path / "r.db") as s:
        r0, r1 = run(0), run(1)
        assert s.put("c", r0, OK)
        assert not s.put("c", r0, BAD)  # a success stays
        assert s.records([r0.key])[0]["status"] == "ok"
        assert s.put("c", r1, BAD)
        assert s.done_keys([r0.key, r1.key]) == {r0.key, r1.key}
        assert s.done_keys([r0.key, r1.key], include_failed=False) == {r0.key}
        assert s.put("c", r1, OK)  # a retry replaces a failure
        assert s.records([r1.key])[0]["status"] == "ok"
        n = s.con.execute("SELECT count(*) FROM runs").fetchone()[0]
        assert n == 2


def test_rows_follow_the_given_run_order(tmp_path: Path) -> None:
    runs = [run(i) for i in range(5)]
    with Store(tmp_path / "r.db") as s:
        for r in reversed(runs):
            s.put("c", r, OK if r.index % 2 else BAD)
        rows = s.rows(runs)
    assert [r["index"] for r in rows] == list(range(5))
    assert [r["status"] for r in rows] == ["failed", "ok", "failed", "ok", "failed"]
    assert rows[0]["works"] is False and rows[0]["reason"] == BAD.reason
    assert rows[1]["net_rotation_deg"] == 720.0 and rows[1]["extra"] == 1
    assert "elapsed_s" not in rows[1]


def test_make_row_prefixes_result_fields_that_shadow_parameters() -> None:
    rec = {"index": 0, "key": "k", "campaign": "c", "params": {"mu_deg": 30.0},
           "status": "ok", "reason": None, "result": {"works": True, "mu_deg": 29.9},
           "elapsed_s": 1.0, "finished_at": "t"}
    row = make_row(rec, volatile=True)
    assert row["mu_deg"] == 30.0 and row["result_mu_deg"] == 29.9
    assert row["elapsed_s"] == 1.0


def test_not_a_database(tmp_path: Path) -> None:
    f = tmp_path / "x.db"
    f.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(InputError, match="not a gaitopt result database"):
        Store(f)
    with pytest.raises(InputError, match="no such result database"):
        Store(tmp_path / "missing.db", create=False)


ROWS = [
    {"index": 0, "key": "a", "mu_deg": 30.0, "primitives": "ours", "status": "ok",
     "reason": None, "works": True, "net_rotation_deg": 720.5, "grasp_switches": 6,
     "assumption_violations": []},
    {"index": 1, "key": "b", "mu_deg": 20.0, "primitives": "paper", "status": "failed",
     "reason": "timeout: run exceeded 3 s (worker killed)", "works": False,
     "net_rotation_deg": None, "grasp_switches": None,
     "assumption_violations": [{"clause": "A4", "step": 3}]},
]


def test_csv_export_round_trip(tmp_path: Path) -> None:
    f = tmp_path / "rows.csv"
    export(ROWS, f)
    with open(f, newline="") as fh:
        back = list(csv.DictReader(fh))
    assert list(back[0]) == list(ROWS[0])
    assert float(back[0]["net_rotation_deg"]) == 720.5
    assert back[1]["net_rotation_deg"] == ""
    assert json.loads(back[1]["assumption_violations"]) == [{"clause": "A4", "step": 3}]
    assert back[1]["reason"] == ROWS[1]["reason"]


def test_parquet_export_round_trip(tmp_path: Path) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    f = tmp_path / "rows.parquet"
    export(ROWS, f)
    t = pq.read_table(f).to_pylist()
    assert [r["key"] for r in t] == ["a", "b"]
    assert t[0]["net_rotation_deg"] == 720.5 and t[1]["net_rotation_deg"] is None
    assert t[0]["works"] is True and t[1]["works"] is False
    assert json.loads(t[1]["assumption_violations"]) == [{"clause": "A4", "step": 3}]


def test_unknown_export_format(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"use FILE\.csv or FILE\.parquet"):
        export(ROWS, tmp_path / "rows.xlsx")


@given(st.lists(st.dictionaries(st.sampled_from(["x", "y", "z"]),
                                st.one_of(st.integers(-5, 5), st.text(max_size=5),
                                          st.none()), min_size=1), min_size=1, max_size=6))
def test_csv_has_every_column_of_every_row(rows: list[dict[str, object]]) -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "r.csv"
        to_csv(rows, f)
        with open(f, newline="") as fh:
            back = list(csv.DictReader(fh))
    cols = list(dict.fromkeys(k for r in rows for k in r))
    assert len(back) == len(rows)
    for r, b in zip(rows, back, strict=True):
        assert list(b) == cols
        for k in cols:
            v = r.get(k)
            assert b[k] == ("" if v is None else str(v))
