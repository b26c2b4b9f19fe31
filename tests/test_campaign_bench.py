"""`gaitopt bench campaign`: its workload and its output (figures, never timing assertions)."""

from __future__ import annotations

import json

import pytest

from gaitopt.bench.campaign import cpu_run
from gaitopt.campaign.runners import RESULT_FIELDS


def test_cpu_run_is_a_deterministic_payload(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GAITOPT_BENCH_UNITS", "20")
    a = cpu_run({"mu_deg": 15.0})
    assert set(RESULT_FIELDS) <= set(a) and a["works"] is True
    assert cpu_run({"mu_deg": 15.0})["checksum"] == a["checksum"]
    assert cpu_run({"mu_deg": 16.0})["checksum"] != a["checksum"]


def test_bench_prints_both_measurements(capsys: pytest.CaptureFixture[str]) -> None:
    from gaitopt.cli import main

    assert main(["bench", "campaign", "--runs", "2", "--work", "0.01", "--repeat", "1",
                 "--json"]) == 0
    fig = json.loads(capsys.readouterr().out)
    assert fig["runs"] == 2 and fig["failed_1"] == 0 and fig["failed_2"] == 0
    assert fig["speedup_2_vs_1"] == pytest.approx(fig["wall_s_1_worker"]
                                                  / fig["wall_s_2_workers"])
    assert main(["bench", "campaign", "--runs", "1"]) == 2
