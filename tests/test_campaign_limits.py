"""Per-run CPU budget (cpu_limit_s) and the shuffled execution order of a campaign."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import test_campaign_fixtures as fx

from gaitopt.campaign.expand import execution_order, expand
from gaitopt.campaign.report import failure_reason, reason_label
from gaitopt.campaign.run import run_campaign
from gaitopt.campaign.spec import parse_campaign
from gaitopt.campaign.store import Store
from gaitopt.campaign.worker import CPU_LIMIT_REPEAT_S

LIMITED = """
[campaign]
name = "lim"
runner = "test_campaign_fixtures:budgeted"
cpu_limit_s = 0.4
timeout_s = 60

[grid]
mu_deg = [30, 41, 42, 43]
"""


def test_cpu_limit_stops_runs_and_keeps_what_they_achieved(tmp_path: Path) -> None:
    t0 = time.perf_counter()
    s = run_campaign(parse_campaign(LIMITED), tmp_path / "r.db", workers=2, progress=False)
    assert time.perf_counter() - t0 < 50  # ended by the CPU limit, not the 60 s kill
    by_mu = {r["mu_deg"]: r for r in s.rows}
    # under the budget: the row is exactly the runner's own result, no limit fields
    plain = by_mu[30.0]
    assert "cpu_limit_hit" not in plain
    assert plain["net_rotation_deg"] == fx.deterministic({"mu_deg": 30.0, "seed": 0})[
        "net_rotation_deg"]
    # caught by the runner (as the gait executor does): a failed run that keeps its result
    r41 = by_mu[41.0]
    assert (r41["status"], r41["cpu_limit_hit"], r41["cpu_limit_s"]) == ("failed", True, 0.4)
    assert r41["reason"] == ("CpuLimitExceeded: cpu_limit_s=0.4: run used more than 0.4 CPU s "
                             "(result kept)")
    assert r41["error"] == "CpuLimitExceeded: cpu_limit_s=0.4: run used more than 0.4 CPU s"
    assert r41["net_rotation_deg"] == 1.0 and r41["progress_made"] is True
    assert r41["works"] is False
    assert failure_reason(r41) == "CPU limit (0.4 s) reached at 1 deg"
    assert reason_label(r41) == "CPU limit (# s) reached"
    # escaping the runner: a failed run with the limit as its reason, nothing kept
    r42 = by_mu[42.0]
    assert r42["status"] == "failed" and r42["net_rotation_deg"] is None
    assert r42["reason"] == "CpuLimitExceeded: cpu_limit_s=0.4: run used more than 0.4 CPU s"
    # swallowed once: raised again CPU_LIMIT_REPEAT_S later, so the run still ends
    r43 = by_mu[43.0]
    assert r43["cpu_limit_hit"] is True and r43["grasp_switches"] == 2
    assert s.n_failed == 3
    with Store(tmp_path / "r.db") as st:
        cpu = {r["params"]["mu_deg"]: r["cpu_s"] for r in st.records()}
    # the profiling timer and process_time account CPU time differently (ticks, threads, and
    # more so on a loaded machine): each run is placed between the limits, not timed. 41
    # stopped at the first limit, 43 (which ignored it) at the repeat, half a repeat later
    assert 0.9 * 0.4 <= cpu[41.0] < 0.4 + CPU_LIMIT_REPEAT_S
    assert 0.4 + 0.5 * CPU_LIMIT_REPEAT_S <= cpu[43.0] < 0.4 + 2 * CPU_LIMIT_REPEAT_S


def test_cpu_limit_override_and_bad_values(tmp_path: Path) -> None:
    from gaitopt.errors import InputError, SourceError

    with pytest.raises(SourceError, match=r"\[campaign\] cpu_limit_s: expected a number of "
                       r"seconds > 0, got -1"):
        parse_campaign(LIMITED.replace("cpu_limit_s = 0.4", "cpu_limit_s = -1"), "c.toml")
    with pytest.raises(InputError, match="--cpu-limit"):
        run_campaign(parse_campaign(LIMITED), tmp_path / "r.db", cpu_limit_s=0.0,
                     progress=False)
    spec = parse_campaign(LIMITED.replace("[30, 41, 42, 43]", "[41]"))
    db = tmp_path / "o.db"
    s = run_campaign(spec, db, cpu_limit_s=0.2, progress=False)
    assert s.rows[0]["cpu_limit_s"] == 0.2
    # a run stopped by its budget is failed: --retry-failed reruns it, e.g. with a larger one
    again = run_campaign(spec, db, cpu_limit_s=0.3, retry_failed=True, progress=False)
    assert again.n_ran == 1 and again.rows[0]["cpu_limit_s"] == 0.3


SHUFFLED = """
[campaign]
name = "sh"
runner = "test_campaign_fixtures:deterministic"
seed = 3
order = "shuffled"

[grid]
mu_deg = [15, 25, 35, 45]
b_over_a = [1.0, 1.2, 1.4]
primitives = ["ours", "paper"]
"""


def test_shuffled_order_keeps_cells_together_and_rows_unchanged(tmp_path: Path) -> None:
    spec = parse_campaign(SHUFFLED)
    runs = expand(spec)
    order = execution_order(spec, runs)
    assert sorted(r.index for r in order) == list(range(len(runs)))  # a permutation
    assert [r.index for r in order] != list(range(len(runs)))
    cells = [(r.params["mu_deg"], r.params["b_over_a"]) for r in order]
    assert cells[0::2] == cells[1::2]  # ours and paper of a cell back to back
    assert [r.params["primitives"] for r in order[:2]] == ["ours", "paper"]
    assert execution_order(spec, runs) == order  # drawn from the seed: same every time
    file_order = parse_campaign(SHUFFLED.replace('order = "shuffled"', ""))
    assert [r.key for r in expand(file_order)] == [r.key for r in runs]
    a = run_campaign(spec, tmp_path / "a.db", workers=2, progress=False)
    b = run_campaign(file_order, tmp_path / "b.db", workers=2, progress=False)
    assert a.rows == b.rows


def test_bad_order_is_one_line() -> None:
    from gaitopt.errors import SourceError

    with pytest.raises(SourceError) as e:
        parse_campaign(SHUFFLED.replace('"shuffled"', '"random"'), "c.toml")
    assert str(e.value) == ("c.toml:6:1: [campaign] order: bad value 'random': must be one of "
                            "file, shuffled")


def test_max_runs_then_rerun_completes_the_same_table(tmp_path: Path) -> None:
    spec = parse_campaign(SHUFFLED)
    db = tmp_path / "r.db"
    first = run_campaign(spec, db, workers=2, max_runs=5, progress=False)
    assert (first.n_ran, first.n_missing) == (5, 19)
    order = execution_order(spec, expand(spec))
    assert {r["key"] for r in first.rows} == {r.key for r in order[:5]}
    rest = run_campaign(spec, db, workers=2, progress=False)
    assert (rest.n_skipped, rest.n_ran, rest.n_missing) == (5, 19, 0)
    clean = run_campaign(spec, tmp_path / "clean.db", workers=2, progress=False)
    assert rest.rows == clean.rows


def test_stop_after_starts_no_new_run_and_loses_none(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GAITOPT_FIXTURE_SLEEP", "0.3")  # the workers inherit it
    spec = parse_campaign(SHUFFLED)
    db = tmp_path / "r.db"
    t0 = time.perf_counter()
    part = run_campaign(spec, db, workers=2, stop_after_s=1.0, progress=False)
    assert time.perf_counter() - t0 < 30
    assert 0 < part.n_ran < 24 and part.n_failed == 0  # in-flight runs finished, not failed
    assert part.n_missing == 24 - part.n_ran
    order = [r.key for r in execution_order(spec, expand(spec))]
    assert {r["key"] for r in part.rows} == set(order[:part.n_ran])  # a prefix of the order
    monkeypatch.delenv("GAITOPT_FIXTURE_SLEEP")
    rest = run_campaign(spec, db, workers=2, progress=False)
    assert rest.n_ran == 24 - part.n_ran and rest.n_missing == 0
    assert rest.rows == run_campaign(
        spec, tmp_path / "clean.db", workers=2, progress=False).rows


@pytest.mark.slow
def test_dask_cpu_limit_and_stop_after_match_local(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("distributed")
    spec = parse_campaign(LIMITED)
    local = run_campaign(spec, tmp_path / "l.db", workers=2, progress=False)
    dask = run_campaign(spec, tmp_path / "d.db", dask_local=2, progress=False)
    assert dask.rows == local.rows
    monkeypatch.setenv("GAITOPT_FIXTURE_SLEEP", "0.5")
    sh = parse_campaign(SHUFFLED)
    part = run_campaign(sh, tmp_path / "p.db", dask_local=2, stop_after_s=3.0, progress=False)
    assert 0 < part.n_ran < 24 and part.n_failed == 0  # abandoned runs are not stored
    monkeypatch.delenv("GAITOPT_FIXTURE_SLEEP")
    rest = run_campaign(sh, tmp_path / "p.db", workers=2, progress=False)
    assert rest.n_missing == 0
    assert rest.rows == run_campaign(sh, tmp_path / "c.db", workers=2, progress=False).rows


@pytest.mark.parametrize("max_runs", [2.5, "3", 0, True])
def test_max_runs_must_be_a_positive_integer(tmp_path: Path, max_runs: object) -> None:
    # 2.5 / "3" used to reach todo[:max_runs] (TypeError after the store was opened)
    from gaitopt.errors import InputError

    with pytest.raises(InputError) as ei:
        run_campaign(parse_campaign(LIMITED), tmp_path / "r.db", max_runs=max_runs,
                     progress=False)
    assert ei.value.param == "--max-runs"
    assert not (tmp_path / "r.db").exists()


def test_cpu_budget_disarms_when_the_limit_fires_while_leaving(monkeypatch) -> None:
    # SIGPROF arriving as the run returns (simulated: the handler runs at the disarming
    # setitimer call) must neither leave the timer armed nor leave the raising handler
    # installed: it would then fire in the worker's protocol code and kill the worker
    import signal

    from gaitopt.campaign import worker as W

    real = signal.setitimer
    before = signal.getsignal(signal.SIGPROF)
    budget = W._CpuBudget(50.0)
    fired = []

    def late_signal(which: int, seconds: float, interval: float = 0.0):  # type: ignore[no-untyped-def]
        if seconds == 0.0 and not fired:
            fired.append(True)
            signal.getsignal(signal.SIGPROF)(signal.SIGPROF, None)
        return real(which, seconds, interval)

    monkeypatch.setattr(W.signal, "setitimer", late_signal)
    try:
        with budget:
            pass
    except W.CpuLimitExceeded:
        pass  # the run was over its budget: failing it is fine, the cleanup is what matters
    finally:
        armed = signal.getitimer(signal.ITIMER_PROF)
        handler = signal.getsignal(signal.SIGPROF)
        real(signal.ITIMER_PROF, 0.0, 0.0)
        signal.signal(signal.SIGPROF, before)
    assert fired
    assert armed == (0.0, 0.0)
    assert handler == before
