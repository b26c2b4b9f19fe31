"""Campaign runs: local worker processes, failures, resuming after SIGKILL, Dask, the CLI."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
import test_campaign_fixtures as fx
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitopt.campaign.expand import expand
from gaitopt.campaign.run import run_campaign
from gaitopt.campaign.runners import RESULT_FIELDS, RUNNERS
from gaitopt.campaign.spec import CampaignSpec, parse_campaign
from gaitopt.campaign.store import Store
from gaitopt.errors import InputError

TESTS = Path(__file__).resolve().parent


def spec_text(runner: str = "test_campaign_fixtures:deterministic", timeout: float = 30,
              mus: str = "[15, 20, 25, 30]") -> str:
    return f"""
[campaign]
name = "t"
runner = "{runner}"
seed = 1
timeout_s = {timeout}

[fixed]
plant = "kinematic"

[grid]
mu_deg = {mus}
b_over_a = [1.0, 1.25]
primitives = ["ours", "paper"]

[[cell]]
a = 0.06

[[cell]]
a = 0.08
"""


def reference_rows(spec: CampaignSpec) -> list[dict[str, object]]:
    """What the rows must be: the fixture called directly, in expansion order."""
    return [{**r.params, **fx.deterministic(dict(r.params))} for r in expand(spec)]


def strip(rows: list[dict[str, object]]) -> list[dict[str, object]]:
    keep = {"status", "reason", "key", "index", "campaign"}
    return [{k: v for k, v in r.items() if k not in keep} for r in rows]


def test_local_rows_equal_the_runner_called_directly(tmp_path: Path) -> None:
    spec = parse_campaign(spec_text())
    s = run_campaign(spec, tmp_path / "r.db", workers=1, progress=False)
    assert (s.n_runs, s.n_ran, s.n_failed, s.n_skipped) == (32, 32, 0, 0)
    assert [r["index"] for r in s.rows] == list(range(32))
    assert [r["key"] for r in s.rows] == [r.key for r in expand(spec)]
    assert strip(s.rows) == reference_rows(spec)
    assert all(f in s.rows[0] for f in RESULT_FIELDS)


def test_two_workers_give_the_same_rows_as_one(tmp_path: Path) -> None:
    spec = parse_campaign(spec_text())
    one = run_campaign(spec, tmp_path / "one.db", workers=1, progress=False)
    two = run_campaign(spec, tmp_path / "two.db", workers=2, progress=False)
    assert two.rows == one.rows


def test_crashes_and_timeouts_are_recorded_and_the_campaign_goes_on(tmp_path: Path) -> None:
    spec = parse_campaign(spec_text("test_campaign_fixtures:crashy", timeout=1.0,
                                    mus="[11, 12, 13, 14, 16, 30]").replace(
        "[[cell]]\na = 0.08\n", "").replace('b_over_a = [1.0, 1.25]', 'b_over_a = [1.0]'))
    s = run_campaign(spec, tmp_path / "r.db", workers=2, progress=False)
    assert s.n_runs == 12 and s.n_ran == 12
    reasons = {(r["mu_deg"], r["primitives"]): (r["status"], r["reason"]) for r in s.rows}
    for p in ("ours", "paper"):
        assert reasons[(11.0, p)] == ("failed", "ValueError: fixture failure at mu=11")
        assert reasons[(12.0, p)] == ("failed", "worker process died (exit code 3)")
        assert reasons[(13.0, p)] == ("failed", "worker process died (SIGKILL)")
        assert reasons[(14.0, p)] == ("failed", "timeout: run exceeded 1 s (worker killed)")
        assert reasons[(16.0, p)] == ("failed", "runner returned list, not a dict")
        assert reasons[(30.0, p)] == ("ok", None)
    assert s.n_failed == 10
    ok = [r for r in s.rows if r["status"] == "ok"]
    ref = {r["primitives"]: r for r in reference_rows(spec) if r["mu_deg"] == 30.0}
    assert strip(ok) == [ref["ours"], ref["paper"]]
    failed = [r for r in s.rows if r["status"] == "failed"]
    assert all(r["works"] is False and r["net_rotation_deg"] is None for r in failed)


def test_rerun_skips_done_runs_and_retry_reruns_only_failures(tmp_path: Path) -> None:
    text = spec_text("test_campaign_fixtures:crashy", mus="[11, 30]")
    spec = parse_campaign(text)
    db = tmp_path / "r.db"
    first = run_campaign(spec, db, workers=2, progress=False)
    assert (first.n_ran, first.n_failed) == (16, 8)
    with Store(db) as st:
        before = {r["key"]: r for r in st.records()}
    again = run_campaign(spec, db, workers=2, progress=False)
    assert (again.n_skipped, again.n_ran) == (16, 0)
    assert again.rows == first.rows
    retry = run_campaign(spec, db, workers=2, progress=False, retry_failed=True)
    assert (retry.n_skipped, retry.n_ran, retry.n_failed) == (8, 8, 8)
    with Store(db) as st:
        after = {r["key"]: r for r in st.records()}
    assert set(after) == set(before)
    for k, r in before.items():
        if r["status"] == "ok":  # successful rows are never rewritten
            assert after[k] == r


def _count(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        con = sqlite3.connect(db, timeout=5)
        try:
            return int(con.execute("SELECT count(*) FROM runs").fetchone()[0])
        finally:
            con.close()
    except sqlite3.OperationalError:  # table not created yet
        return 0


def test_sigkill_mid_run_then_rerun_gives_the_uninterrupted_table(tmp_path: Path) -> None:
    f = tmp_path / "c.toml"
    f.write_text(spec_text())
    db = tmp_path / "killed.db"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), *sys.path]),
           "GAITOPT_FIXTURE_SLEEP": "0.25"}
    cmd = [sys.executable, "-m", "gaitopt", "campaign", str(f), "--db", str(db),
           "--workers", "2"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while _count(db) < 4 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        if proc.stderr is not None:
            proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    time.sleep(0.3)  # the workers die with their parent (PR_SET_PDEATHSIG) or at EOF
    n_kept = _count(db)
    assert 4 <= n_kept < 32, "the kill must land mid-campaign"
    with Store(db) as st:
        kept = {r["key"]: r for r in st.records()}
    env.pop("GAITOPT_FIXTURE_SLEEP")
    rerun = subprocess.run([*cmd, "--json"], env=env, capture_output=True, text=True,
                           timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    out = json.loads(rerun.stdout)
    assert out["summary"]["n_skipped"] == n_kept
    assert out["summary"]["n_ran"] == 32 - n_kept
    spec = parse_campaign(spec_text())
    clean = run_campaign(spec, tmp_path / "clean.db", workers=2, progress=False)
    assert out["rows"] == clean.rows
    assert strip(out["rows"]) == reference_rows(spec)
    with Store(db) as st:
        final = {r["key"]: r for r in st.records()}
    assert len(final) == 32
    for k, r in kept.items():  # nothing run twice: kept rows untouched
        assert final[k] == r


def test_cli_json_and_export(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from gaitopt.cli import main

    f = tmp_path / "c.toml"
    f.write_text(spec_text(mus="[20, 30]"))
    csv_path = tmp_path / "rows.csv"
    rc = main(["campaign", str(f), "--db", str(tmp_path / "r.db"), "--json", "--export",
               str(csv_path), "--workers", "2"])
    assert rc == 0
    cap = capsys.readouterr()
    spec = parse_campaign(spec_text(mus="[20, 30]"))
    # stdout is the JSON alone; stderr (not a terminal here) has the progress lines only
    err = cap.err.splitlines()
    assert err and all(ln.startswith(f"{spec.name}: ") for ln in err), cap.err
    rows = json.loads(cap.out)["rows"]
    assert strip(rows) == reference_rows(spec)
    lines = csv_path.read_text().splitlines()
    assert len(lines) == 1 + len(rows)
    assert lines[0].startswith("index,key,campaign,")


def test_progress_bar_reports_runs_and_failures(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    spec = parse_campaign(spec_text("test_campaign_fixtures:crashy", mus="[11, 30]"))
    run_campaign(spec, tmp_path / "r.db", workers=2, progress=True)
    err = capsys.readouterr().err
    assert "16/16" in err and "failed=8" in err and "run/s" in err


def test_registered_runner_name(tmp_path: Path) -> None:
    if "fixture-deterministic" not in RUNNERS:
        RUNNERS.add("fixture-deterministic", "test_campaign_fixtures:deterministic")
    spec = parse_campaign(spec_text("fixture-deterministic", mus="[30]"))
    s = run_campaign(spec, tmp_path / "r.db", progress=False)
    assert strip(s.rows) == reference_rows(spec)


def test_bad_runner_path_is_refused_before_running(tmp_path: Path) -> None:
    spec = parse_campaign(spec_text("test_campaign_fixtures:nope"))
    with pytest.raises(InputError, match="has no function 'nope'"):
        run_campaign(spec, tmp_path / "r.db", progress=False)
    assert _count(tmp_path / "r.db") == 0


def test_missing_requirement_is_a_clear_error_before_any_run(tmp_path: Path) -> None:
    spec = parse_campaign(spec_text("test_campaign_fixtures:needs_missing"))
    with pytest.raises(InputError, match=r"cannot import module 'gaitopt_no_such_module'"):
        run_campaign(spec, tmp_path / "r.db", progress=False)
    assert _count(tmp_path / "r.db") == 0


def test_one_pybullet_client_per_worker_process_imported_lazily(tmp_path: Path) -> None:
    pytest.importorskip("pybullet")
    text = spec_text("test_campaign_fixtures:probe", mus="[20, 30, 40]").replace(
        'plant = "kinematic"', "").replace("[grid]", '[grid]\nplant = ["kinematic", "pybullet"]')
    s = run_campaign(parse_campaign(text), tmp_path / "r.db", workers=1, progress=False)
    assert s.n_failed == 0
    assert len({r["pid"] for r in s.rows}) == 1  # one long-lived worker
    # order: kinematic runs come before pybullet runs of the same cell; pybullet is imported
    # only by the first pybullet run
    assert s.rows[0]["plant"] == "kinematic" and s.rows[0]["pybullet_loaded_before"] is False
    clients = {r["client"] for r in s.rows if r["plant"] == "pybullet"}
    assert len(clients) == 1 and None not in clients  # connected once, reused


def test_gait_runner_builds_pybullet_worlds_in_the_workers_one_client(monkeypatch) -> None:
    """The gait runner hands this process's DIRECT client to ``run_config`` for pybullet runs
    (and none for kinematic ones); ``test_sim_plant`` checks the record does not change."""
    pytest.importorskip("pybullet")
    from gaitopt.campaign import worker
    from gaitopt.campaign.runners import gait_runner
    from gaitopt.sim import api

    seen: list[object] = []

    def fake(d: dict[str, object], client: int | None = None) -> dict[str, object]:
        seen.append(client)
        return {"works": True}

    monkeypatch.setattr(api, "run_config", fake)
    gait_runner({"plant": "pybullet", "mu_deg": 30.0, "a": 0.06, "b_over_a": 1.1})
    gait_runner({"plant": "pybullet", "mu_deg": 40.0, "a": 0.06, "b_over_a": 1.1})
    gait_runner({"plant": "kinematic", "mu_deg": 40.0, "a": 0.06, "b_over_a": 1.1})
    cid = worker.pybullet_client()
    assert seen == [cid, cid, None]


# ----------------------------------------------------------------------------- Dask


def test_dask_local_cluster_rows_identical_to_local_processes(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    spec = parse_campaign(spec_text(mus="[20, 30]"))
    local = run_campaign(spec, tmp_path / "local.db", workers=2, progress=False)
    dask = run_campaign(spec, tmp_path / "dask.db", dask_local=2, progress=False)
    assert dask.rows == local.rows
    assert dask.n_ran == 16


@pytest.mark.slow
def test_dask_scheduler_address_with_crashes_and_timeouts(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    spec = parse_campaign(spec_text("test_campaign_fixtures:crashy", timeout=1.0,
                                    mus="[11, 12, 13, 14, 16, 30]"))
    local = run_campaign(spec, tmp_path / "local.db", workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dask = run_campaign(spec, tmp_path / "dask.db", scheduler=cluster.scheduler_address,
                            progress=False)
    assert dask.rows == local.rows
    assert dask.n_failed == local.n_failed == 40


def test_bad_scheduler_address() -> None:
    pytest.importorskip("distributed")
    from gaitopt.campaign.executors import run_dask

    with pytest.raises(InputError, match="cannot connect to the Dask scheduler"):
        list(run_dask("m:f", [("k", {})], scheduler="tcp://127.0.0.1:9", connect_timeout_s=1))


def test_gait_runner_passes_the_simulator_what_its_run_config_takes(
        monkeypatch: pytest.MonkeyPatch) -> None:
    api = pytest.importorskip("gaitopt.sim.api")
    if not hasattr(api, "RunConfig"):
        pytest.skip("gaitopt.sim.api has no RunConfig")
    from gaitopt.campaign.runners import gait_runner

    seen: list[dict[str, object]] = []

    def fake_run_config(d: dict[str, object], client: int | None = None) -> dict[str, object]:
        api.RunConfig.from_dict(dict(d))  # the simulator's own validation accepts it
        assert client is None  # a kinematic run gets no pybullet client
        seen.append(dict(d))
        return {"works": True}

    monkeypatch.setattr(api, "run_config", fake_run_config)
    out = gait_runner({"mu_deg": 45.0, "a": 0.06, "b_over_a": 1.3, "primitives": "paper",
                       "plant": "kinematic", "controller": "gait_controller", "M": 3,
                       "rotation_deg": 720.0, "seed": 0})
    assert out == {"works": True}
    (d,) = seen
    assert d["b"] == pytest.approx(0.078)
    assert "b_over_a" not in d and "seed" not in d
    assert d["frames"] is False
    assert (d["mu_deg"], d["a"], d["primitives"]) == (45.0, 0.06, "paper")


_EXPECT = {11.0: "ValueError: fixture failure at mu=11", 12.0: "worker process died (exit code 3)",
           13.0: "worker process died (SIGKILL)", 16.0: "runner returned list, not a dict",
           30.0: None, 40.0: None}


@settings(max_examples=6)
@given(mus=st.lists(st.sampled_from(sorted(_EXPECT)), min_size=1, max_size=7),
       workers=st.integers(1, 3))
def test_every_task_gets_exactly_one_outcome(mus: list[float], workers: int) -> None:
    from gaitopt.campaign.executors import run_local

    tasks = [(f"k{i}", {"mu_deg": mu}) for i, mu in enumerate(mus)]
    got = list(run_local("test_campaign_fixtures:crashy", tasks, workers=workers,
                         log=subprocess.DEVNULL))
    assert sorted(k for k, _ in got) == sorted(k for k, _ in tasks)
    by_key = dict(got)
    for key, cfg in tasks:
        out = by_key[key]
        assert out.reason == _EXPECT[cfg["mu_deg"]]
        assert (out.status == "ok") == (out.reason is None)
        if out.status == "ok":
            assert out.result == fx.deterministic(cfg)


def test_dry_run_lists_runs_and_what_is_stored(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    from gaitopt.cli import main

    f = tmp_path / "c.toml"
    f.write_text(spec_text(mus="[20, 30]"))
    db = tmp_path / "r.db"
    assert main(["campaign", str(f), "--db", str(db), "--dry-run", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)["runs"]
    spec = parse_campaign(spec_text(mus="[20, 30]"))
    assert [r["key"] for r in listed] == [r.key for r in expand(spec)]
    assert not any(r["stored"] for r in listed) and not db.exists()
    half = CampaignSpec(**{**spec.__dict__, "grid": {**spec.grid, "mu_deg": (20.0,)}})
    run_campaign(half, db, progress=False)
    assert main(["campaign", str(f), "--db", str(db), "--dry-run", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)["runs"]
    assert [r["stored"] for r in listed] == [r["mu_deg"] == 20.0 for r in listed]


def test_progress_lines_when_stderr_is_not_a_terminal() -> None:
    """A batch job's log gets plain lines with the bar's figures, not carriage returns: one
    at the start, then at most one per interval, and a last one."""
    import io

    from gaitopt.campaign import run as run_mod

    buf = io.StringIO()
    p = run_mod._ProgressLines(10, "robustness", buf, every_s=0.0)
    p.update(1)
    p.set_postfix(failed=1)
    p.update(3)
    p.close()
    lines = buf.getvalue().splitlines()
    assert len(lines) == 4 and "\r" not in buf.getvalue()
    assert lines[0] == "robustness: 10 runs to run"
    assert lines[1].startswith("robustness: 1/10 runs done (0 failed) in ")
    assert lines[2].startswith("robustness: 4/10 runs done (1 failed) in ")
    assert "runs/s, time left " in lines[2] and lines[2].endswith(" min")
    quiet = io.StringIO()
    q = run_mod._ProgressLines(10, "x", quiet, every_s=3600.0)
    for _ in range(5):
        q.update(1)
        q.refresh()
    assert quiet.getvalue() == "x: 10 runs to run\n"  # nothing more within the interval
    q.close()
    assert quiet.getvalue().splitlines()[1].startswith("x: 5/10 runs done (0 failed) in ")


def test_a_campaign_without_a_terminal_writes_progress_lines(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]) -> None:
    """The wiring: ``progress=None`` (the CLI's default) with stderr not a terminal."""
    from gaitopt.campaign import run as run_mod

    monkeypatch.setattr(run_mod, "PROGRESS_LINE_S", 0.0)
    monkeypatch.setattr(run_mod, "HEARTBEAT_S", 3600.0)  # lines from ended runs only
    s = run_campaign(parse_campaign(spec_text()), tmp_path / "r.db", workers=1, progress=None)
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("t: ")]
    assert len(lines) == s.n_ran + 2  # the first, one per run (interval 0), the last
    assert lines[0] == f"t: {s.n_ran} runs to run"
    assert lines[-1].startswith(f"t: {s.n_ran}/{s.n_ran} runs done ({s.n_failed} failed)")
