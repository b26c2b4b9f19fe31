"""Recovery from assumption violations (``on_violation="recover"``): the paper's Gait Planner 2
failure with a scripted environment, local patching against re-synthesis, weakening, and the
closed loop on the kinematic plant."""

from __future__ import annotations

import functools

import pytest
from gaitopt_verify.checker import check_strategy

from gaitopt.errors import InputError
from gaitopt.sim.api import RunConfig, strategy_table
from gaitopt.sim.recovery import (
    KINDS,
    Recovery,
    discrete_run,
    paper_failure_env,
    scripted_breaks,
)
from gaitopt.spec import load
from gaitopt.synth.api import synthesize
from gaitopt.synth.patch import nodes_changed, patch_strategy, relax_spec, weaken

P2 = {"M": 3, "N": 8}


@functools.cache
def _spec():  # type: ignore[no-untyped-def]
    return load("gait_planner_2", P2)


@functools.cache
def _recovery(kinds: tuple[str, ...] = KINDS) -> Recovery:
    return Recovery(_spec(), kinds, compare=False, drop_check=False)


def _table():  # type: ignore[no-untyped-def]
    return strategy_table("gait_planner_2", M=3, N=8)


def test_paper_failure_with_stop_stalls_at_t2_on_A5():
    """The scripted environment reproduces the paper's run: t0 -> t3, back to t1, towards t3
    again, and a limit right after a gait in t2: the strategy has no move (A5 broken) and the
    run stalls there."""
    spec = _spec()
    r = discrete_run(spec, _table(), paper_failure_env(spec), 500)
    assert r.stop_reason == "assumption violation"
    assert [v["clause"] for v in r.violations] == ["A5"]
    ts = [s["t"] for s in r.trace]
    assert ts[-1] == 2 and r.trace[-1]["flag"] and r.trace[-1]["tau_r"]
    first3, back1 = ts.index(3), len(ts) - 1 - ts[::-1].index(1)
    assert first3 < back1 < len(ts) - 1 and 4 not in ts  # t0 -> t3 -> t1 -> t2, never t4
    assert r.alternations == 1


@pytest.mark.parametrize("persistent", [True, False])
def test_paper_failure_with_recover_completes_10_alternations(persistent):
    """With the recovery ladder the run reaches both goals again after every recovery and
    completes 10 alternations; every violation names A5 and the recovery used, with its
    latency."""
    spec = _spec()
    rec = _recovery()
    rec.reset()
    r = discrete_run(spec, _table(), paper_failure_env(spec, persistent), 4000, rec,
                     alternations=10)
    assert r.stop_reason == "alternations done" and r.alternations == 10
    assert r.violations and all(v["clause"] == "A5" for v in r.violations)
    assert len(r.violations) == (9 if persistent else 1)
    assert all(v["recovery"] in ("resync", "resynth") and v["recovery_ms"] > 0
               for v in r.violations)
    ts = [s["t"] for s in r.trace]
    for v in r.violations:
        after = ts[v["step"] + 1:]
        assert 3 in after and 1 in after[after.index(3):], v  # both goals again
    # P1 on every step, the recovered ones too
    assert all(sum(s[f"p{i}"] for i in range(3)) >= 2 for s in r.trace)


@pytest.mark.parametrize("kinds", [("resynth",), ("patch",)])
def test_each_synthesis_kind_alone_recovers_the_paper_failure(kinds):
    spec = _spec()
    rec = Recovery(spec, kinds, compare=True, drop_check=False)
    r = discrete_run(spec, _table(), paper_failure_env(spec, persistent=False), 4000, rec,
                     alternations=10)
    assert r.alternations == 10 and [v["recovery"] for v in r.violations] == [kinds[0]]
    if kinds == ("patch",):
        info = r.recoveries[0]["patch"]
        assert info["relaxed"] == ["A5"]
        assert info["nodes_changed"] < info["resynth_nodes_changed"]


def test_resync_alone_does_not_recover_the_paper_failure():
    """No node of the strategy carries the state after the break (a limit on a grasping
    finger in t2 with that grasp), so resync alone stalls like `stop`: the ladder needs the
    synthesis kinds."""
    spec = _spec()
    rec = Recovery(spec, ("resync",), compare=False, drop_check=False)
    r = discrete_run(spec, _table(), paper_failure_env(spec), 4000, rec, alternations=10)
    assert r.stop_reason == "assumption violation" and r.alternations == 1
    assert r.recoveries[0]["kind"] is None
    assert r.recoveries[0]["attempts"][0]["kind"] == "resync"


def _patch_cases(every: int):  # type: ignore[no-untyped-def]
    rec = _recovery()
    return rec, scripted_breaks(_spec(), rec.base)[::every]


def _check_patch_cases(every: int) -> None:
    rec, cases = _patch_cases(every)
    spec = _spec()
    assert {c for c, _, _ in cases} == {"A4", "A5"}
    sizes = []
    for _clause, s, e in cases:
        relaxed, labels = relax_spec(spec, [(s, e)])
        assert labels == [_clause]
        pr = patch_strategy(rec.base, rec.game, rec.sol, relaxed, [(s, e)], radius=1,
                            max_radius=3)
        got = check_strategy(pr.strategy.to_json(), relaxed)
        assert got.ok, (got.clause, s, e)
        # the original is not a strategy for the relaxed spec (the broken move is unanswered)
        assert not check_strategy(rec.base.to_json(), relaxed).ok
        full = synthesize(relaxed, counterstrategy=False, core=False, minimize=False)
        assert full.strategy is not None
        sizes.append((pr.nodes_changed, nodes_changed(rec.base, full.strategy)))
    assert all(a <= b for a, b in sizes), sizes
    assert sum(a < b for a, b in sizes) >= 0.9 * len(sizes), sizes


def test_patch_changes_fewer_nodes_than_resynthesis_and_passes_the_checker():
    """A sample of the scripted single A4 / A5 breaks (every 8th of 96 at N = 8): the patched
    strategy passes the checker against the relaxed spec it was patched for, and changes no
    more nodes than a full re-synthesis of that spec (fewer in at least 90 % of the cases;
    ``gaitopt bench recover`` prints the figures over all of them)."""
    _check_patch_cases(8)


@pytest.mark.slow
def test_patch_on_every_scripted_break():
    _check_patch_cases(1)


def test_weakening_a5_by_limits_clear_eventually_is_realizable_but_vacuous():
    """A5 replaced by GF !l_some: realizable, but the strategy can keep a limited finger on
    (A1 keeps it limited) and so falsify the environment's new liveness: a vacuous win, which
    the recovery reports and does not use. Dropping A5 outright is unrealizable, with a core."""
    spec = _spec()
    w = weaken(spec, "A5")
    assert w.realizable and w.vacuous and w.trapped > 0
    assert "W_A5" in w.spec.labels and "A5" not in w.spec.labels
    rec = Recovery(spec, ("weaken",), compare=False, drop_check=True)
    table = _table()
    node = next(n for n in sorted(table.nodes) if table.state(n)["flag"]
                and table.state(n)["tau_r"])
    st = table.state(node)
    on = [i for i in range(3) if st[f"p{i}"]]
    env = {f"l{i}": i == on[0] for i in range(3)}
    out = rec.recover(table, node, env, [bool(st[f"p{i}"]) for i in range(3)], st["t"], "A5")
    assert out.kind is None
    info = out.info["weaken"]
    assert info["realizable"] is True and info["vacuous"] is True
    assert info["dropped"]["realizable"] is False and info["dropped"]["core"]


def test_recover_settings_are_validated():
    with pytest.raises(InputError, match="recovery"):
        RunConfig(controller="gait_planner_2", on_violation="recover",
                  recovery=("resync", "bogus")).validate()
    with pytest.raises(InputError, match="on_violation"):
        RunConfig(on_violation="retry").validate()
    RunConfig(controller="gait_planner_2", on_violation="recover",
              recovery=("patch", "resynth")).validate()
    with pytest.raises(InputError, match="recovery"):
        Recovery(_spec(), ("fix",))


# ---------------------------------------------------------------------------- closed loop


def _scripted_run(on_violation: str, max_steps: int, N: int = 8,  # type: ignore[no-untyped-def]
                  a5_contract: bool = False, env_override=None):
    """Gait Planner 2 on the kinematic plant with the executor tests' scripted primitives.
    At N = 8 with the paper's executor (no A5 contract) a grasp here turns the object far
    less than a 45 deg sector, so limits come right after gaits (A5), as in the paper."""
    import numpy as np
    from test_sim_executor import MU, SHAPE, ScriptedPrimitives, _spec_monitor

    from gaitopt.core.hand import default_hand
    from gaitopt.sim.executor import Executor, ExecutorSettings
    from gaitopt.sim.mapping import load_mapping
    from gaitopt.sim.plant import PlantConfig, hand_geometry, make_plant
    from gaitopt.sim.record import RunRecord
    from gaitopt.sim.setup import initial_configuration

    strat = strategy_table("gait_planner_2", M=3, N=N)
    hand = default_hand(SHAPE)
    plant = make_plant("kinematic")
    plant.reset(hand_geometry(hand), SHAPE, PlantConfig(mu_deg=MU),
                initial_configuration(hand, SHAPE, MU, [0, 1]), np.zeros(3))
    cfg = ExecutorSettings(mu_deg=MU, N=N, frames=False, max_steps=max_steps,
                           a5_contract=a5_contract, on_violation=on_violation)
    rec = RunRecord(config={})
    recovery = (Recovery(load("gait_planner_2", dict(strat.params)), compare=False)
                if on_violation == "recover" else None)
    ex = Executor(hand, SHAPE, strat, load_mapping(), plant,
                  ScriptedPrimitives(hand, SHAPE, MU, a5_contract, False), cfg, rec,
                  monitor=_spec_monitor(strat), env_override=env_override, recovery=recovery)
    if env_override is not None:
        env_override.executor = ex
    ex.run()
    return rec


def _limit_after_a_gait_at_t2(N: int):  # type: ignore[no-untyped-def]
    """A scripted environment over the measured one: the first time a gait ends in the paper's
    t2 (sector 2N/8) with a torque towards t3, a limit arises on a grasping finger (A5)."""
    t2 = 2 * N // 8
    done = []

    def env(step, measured, st):  # type: ignore[no-untyped-def]
        out = dict(measured)
        ex = env.executor  # type: ignore[attr-defined]
        node = ex.strat.state(ex.node) if ex.node is not None else {}
        if (not done and node.get("flag") and node.get("tau_r") and node.get("t") == t2
                and not any(measured.values())):
            out[f"l{next(i for i in range(3) if st.p[i])}"] = True
            done.append(step)
        return out

    env.executor = None  # type: ignore[attr-defined]
    env.done = done  # type: ignore[attr-defined]
    return env


def test_plant_level_limit_after_a_gait_at_t2_stalls_with_stop():
    """On the kinematic plant, with the A5 contract kept (N = 64: no A5 break of its own), a
    scripted limit right after a gait in t2: `stop` stalls there on A5."""
    env = _limit_after_a_gait_at_t2(64)
    rec = _scripted_run("stop", 400, N=64, a5_contract=True, env_override=env)
    assert env.done and rec.stop_reason == "assumption violation"
    assert [v["clause"] for v in rec.assumption_violations] == ["A5"]
    assert rec.assumption_violations[0]["step"] == env.done[0] - 1
    assert rec.steps[-1].state["t"] == 16 and rec.alternations == 0


@pytest.mark.slow
def test_plant_level_limit_after_a_gait_at_t2_recovers_and_completes_10_alternations():
    """The same with `recover`: one recovery, then 10 alternations (1243 steps, about 70 s)."""
    env = _limit_after_a_gait_at_t2(64)
    rec = _scripted_run("recover", 1500, N=64, a5_contract=True, env_override=env)
    s = rec.summary()
    assert s["stop_reason"] == "alternations done" and s["alternations"] == 10
    assert [(v["clause"], v["recovery"] is not None) for v in s["assumption_violations"]] \
        == [("A5", True)]


def test_executor_recovers_from_a5_and_the_record_names_each_recovery():
    stop = _scripted_run("stop", 60)
    assert stop.stop_reason == "assumption violation"
    first = stop.assumption_violations[0]
    assert first["clause"] == "A5" and "recovery" not in first
    rec = _scripted_run("recover", 60)
    assert rec.error is None and not rec.primitive_failures
    assert rec.stop_reason == "max steps" and len(rec.steps) == 60
    viol = rec.assumption_violations
    assert len(viol) >= 2 and viol[0]["step"] == first["step"]
    for v in viol:
        # the monitor (resumed after each recovery) still names the clause
        assert v["clause"] == "A5" and "env_safety clause A5 broken" in v["message"], v
        assert v["recovery"] in KINDS and v["recovery_ms"] > 0
    assert [(r["step"], r["kind"]) for r in rec.recoveries] == \
        [(v["step"], v["recovery"]) for v in viol]
    s = rec.summary()
    assert sum(s["recovery_counts"].values()) == len(viol) and "failed" not in \
        s["recovery_counts"]
    assert not s["guarantee_violations"]
    # after each recovery the executor follows the strategy it recovered to
    assert all(st.p_measured.count(True) >= 2 for st in rec.steps)


@pytest.mark.slow
def test_executor_with_recover_completes_10_alternations_at_n8():
    """The scripted-primitive run above, to the end: 10 alternations (784 steps, about 130
    A5 breaks recovered, about 40 s)."""
    rec = _scripted_run("recover", 1200)
    s = rec.summary()
    assert s["stop_reason"] == "alternations done" and s["alternations"] == 10
    assert s["assumption_violations"] and "failed" not in s["recovery_counts"]


@pytest.mark.slow
def test_table2_row1_planner2_n8_kinematic_completes_10_alternations_with_recover():
    """Kinematic Table II row 1 (our primitives), Gait Planner 2 at the paper's N = 8: with
    ``recover`` it completes 10 alternations, the recoveries counted in the record (about
    100 A5 breaks; about 90 s). With ``stop`` it stops at its first A5 (or, with the A5
    contract, on Grasp Select's ``short_rotation``)."""
    from gaitopt.sim.api import row_cells, run

    c = row_cells("1.1")[0]
    cfg = RunConfig(controller="gait_planner_2", a=c["a"], b=c["b"], mu_deg=c["mu_deg"],
                    plant="kinematic", N=8, on_violation="recover", frames=False)
    s = run(cfg).summary()
    assert s["stop_reason"] == "alternations done" and s["alternations"] == 10
    counts = s["recovery_counts"]
    assert sum(counts.values()) == len(s["assumption_violations"]) > 0
    assert "failed" not in counts


def test_cli_on_violation_recover(capsys):  # type: ignore[no-untyped-def]
    """``gaitopt run --on-violation recover``: the paper's executor at N = 8 breaks A5 within
    a few steps; the run goes on and the JSON record names the recovery and its latency."""
    import json

    from gaitopt.cli import main

    main(["run", "--plant", "kinematic", "--row", "1.1", "--controller", "gait_planner_2",
          "--N", "8", "--no-a5-contract", "--on-violation", "recover", "--max-steps", "14",
          "--json"])
    out = json.loads(capsys.readouterr().out)
    out = out[0] if isinstance(out, list) else out
    assert out["config"]["on_violation"] == "recover" and out["config"]["a5_contract"] is False
    assert out["steps"] == 14 and out["assumption_violations"]
    v = out["assumption_violations"][0]
    assert v["clause"] == "A5" and v["recovery"] in KINDS and v["recovery_ms"] > 0
    assert out["recoveries"][0]["step"] == v["step"]
    assert sum(out["recovery_counts"].values()) == len(out["assumption_violations"])


@pytest.mark.slow
def test_bench_recover_prints_latency_per_kind(capsys):  # type: ignore[no-untyped-def]
    import json

    from gaitopt.cli import main

    assert main(["bench", "recover", "--quick", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["single"]) == set(KINDS)
    for k in ("resync", "resynth", "patch"):
        v = out["single"][k]
        assert v["n"] > 0 and 0 < v["median_ms"] <= v["p95_ms"]
    assert out["single"]["weaken"]["n"] == 0 and out["weaken"]["vacuous"] > 0
    pv = out["patch_vs_resynth"]
    assert pv["fewer"] + pv["equal"] == pv["cases"] > 0
    assert out["paper_failure"]["alternations"] == 10
