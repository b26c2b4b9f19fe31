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


def test_gait_bench_timing_proxy_splits_and_restores():
    """The gait benchmark's timing proxies: delegate everything, time the named methods, and
    leave the run API's factories as they were."""
    import time

    import gaitopt.sim.api as api
    import gaitopt.sim.prims as prims
    from gaitopt.bench.gait import Timed, timing_proxies

    class Inner:
        name = "x"

        def slow(self, v):
            time.sleep(0.01)
            return v + 1

        def fast(self):
            return 7

    clock = {"a": 0.0}
    t = Timed(Inner(), {"slow": "a"}, clock)
    assert t.name == "x" and t.slow(1) == 2 and t.fast() == 7
    assert clock["a"] >= 0.01
    before = (prims.make_primitives, api.make_plant)
    with timing_proxies({}):
        assert prims.make_primitives is not before[0] and api.make_plant is not before[1]
    assert (prims.make_primitives, api.make_plant) == before


@pytest.mark.slow
def test_bench_gait_json_split_adds_up(capsys):
    rc = main(["bench", "gait", "--plant", "kinematic", "--rotation", "10", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for prim in ("ours", "paper"):
        r = out["plants"]["kinematic"]["primitives"][prim]
        assert set(r["split"]) == {"manipulate_s", "grasp_select_s", "finger_move_s", "plant_s",
                                   "executor_s", "physics_s", "control_s"}
        # the kinematic plant has no physics: its plant time is all control
        assert r["split"]["physics_s"] == 0.0
        # executor_s is defined as the remainder (wall minus the timed buckets), so the sum is
        # wall by construction; what can fail is the remainder going negative, i.e. a bucket
        # timed twice (nested proxied calls) or time counted outside the run
        assert all(v >= 0 for v in r["split"].values()), r["split"]
        assert r["split"]["executor_s"] <= r["wall_seconds"]


@pytest.mark.slow
def test_bench_gait_pybullet_splits_physics_from_control(capsys):
    rc = main(["bench", "gait", "--plant", "pybullet", "--primitives", "ours", "--rotation",
               "5", "--json"])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)["plants"]["pybullet"]["primitives"]["ours"]
    sp = r["split"]
    assert sp["physics_s"] > 0.0 and sp["control_s"] > 0.0
    assert sp["physics_s"] + sp["control_s"] == pytest.approx(sp["plant_s"])


@pytest.mark.slow
def test_bench_gait_profile_and_finger_move_counts(capsys, tmp_path):
    """--profile writes a readable cProfile of the run; the Finger Move figures are the calls
    the timing proxy counted."""
    import pstats

    prof = tmp_path / "gait.prof"
    rc = main(["bench", "gait", "--plant", "kinematic", "--primitives", "ours", "--rotation",
               "20", "--json", "--profile", str(prof)])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)["plants"]["kinematic"]["primitives"]["ours"]
    st = pstats.Stats(str(prof))
    assert any(fn[2] == "run" and fn[0].endswith("api.py") for fn in st.stats)  # type: ignore[attr-defined]
    fm = r["finger_move"]
    assert fm["calls"] == r["calls"].get("place", 0) + r["calls"].get("lift", 0)
    assert fm["calls"] > 0 and fm["nlp_solves"] >= 1
    assert fm["calls_per_switch"] == pytest.approx(fm["calls"] / max(r["grasp_switches"], 1))
    assert set(r["split_cpu"]) == {"manipulate_s", "grasp_select_s", "finger_move_s", "plant_s",
                                   "executor_s"}
