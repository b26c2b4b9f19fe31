"""`gaitopt bench primitives` end to end on a tiny run (slow: it samples and solves)."""

import json

import pytest

from gaitopt.cli import main


@pytest.mark.slow
def test_bench_primitives_json(capsys):
    rc = main(["bench", "primitives", "--samples", "3", "--fm-samples", "1", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for part in ("grasp_select", "finger_move"):
        for name in ("ours", "paper"):
            d = out[part][name]
            assert {"median_ms", "p95_ms", "samples"} <= set(d)
    assert "rotation_vs_best" in out["grasp_select"]["ours"]
    assert "success_low_mu" in out["finger_move"]["ours"]


def test_bench_rejects_bad_arguments(capsys):
    assert main(["bench", "primitives", "--samples", "0"]) == 2
    assert "--samples" in capsys.readouterr().err
