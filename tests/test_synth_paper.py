"""The paper's three specs: realizability, strategies checked explicitly, unrealizable variants
with their cores and counterstrategies, strategy files.

Strategies are checked by ``gaitopt_verify.checker.check_strategy`` (explicit-state, shares no
code with the BDD solver). Counterstrategies are checked by the small explicit checker below
(test-only, it uses only ``gaitopt.spec.model.evaluate``): the environment keeps its
assumptions on every transition, every answer the system's safety allows is present, and every
cycle visits every environment goal while missing some system goal.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from gaitopt_verify.checker import check_strategy
from hypothesis import HealthCheck, given, settings
from test_synth_helpers import check_counterstrategy, small_specs

from gaitopt.errors import InputError
from gaitopt.spec import load, parse, resolve
from gaitopt.spec.model import Spec
from gaitopt.synth import (
    Strategy,
    load_strategy,
    save_strategy,
    synthesize,
)
from gaitopt.synth.core import is_realizable_subset
from gaitopt.synth.encode import Encoding
from gaitopt.synth.omega_oracle import omega_solve

PAPER = ["gait_controller", "gait_planner_1", "gait_planner_2"]


@pytest.fixture(scope="module")
def results() -> dict[str, object]:
    return {name: synthesize(load(name)) for name in PAPER}


@pytest.mark.parametrize("name", PAPER)
def test_paper_specs_realizable_and_strategy_checks(name: str, results: dict) -> None:
    res = results[name]
    spec = load(name)
    assert res.realizable
    d = res.strategy.to_json()
    verdict = check_strategy(d, spec)
    assert verdict.ok, (verdict.clause, verdict.counterexample)
    # the file format
    assert set(d) == {"spec", "params", "env", "sys", "nodes"}
    assert d["env"] == [v.name for v in spec.env_vars]
    for n in d["nodes"]:
        assert set(n) == {"id", "state", "goal", "initial", "succ"}
        assert set(n["state"]) == {v.name for v in spec.vars}


@pytest.mark.parametrize("name", ["gait_planner_1", "gait_planner_2"])
def test_unminimized_strategy_also_checks_and_is_not_smaller(name: str, results: dict) -> None:
    spec = load(name)
    raw = synthesize(spec, minimize=False).strategy
    assert check_strategy(raw.to_json(), spec).ok
    assert len(raw) >= len(results[name].strategy)


def test_strategies_at_larger_parameters_check() -> None:
    for name, params in (("gait_controller", {"M": 4}), ("gait_planner_2", {"N": 64}),
                         ("gait_planner_1", {"M": 4, "N": 16})):
        spec = load(name, params)
        res = synthesize(spec)
        assert res.realizable
        assert check_strategy(res.strategy.to_json(), spec).ok


def test_backends_agree_on_paper_specs(results: dict) -> None:
    for name in PAPER:
        other = synthesize(load(name), backend="autoref")
        assert other.realizable == results[name].realizable
        assert other.strategy.to_json() == results[name].strategy.to_json()


def test_strategy_file_round_trip_and_step(tmp_path: Path, results: dict) -> None:
    strat: Strategy = results["gait_controller"].strategy
    path = tmp_path / "ctrl.json"
    save_strategy(strat, path)
    back = load_strategy(path)
    assert back.to_json() == strat.to_json() == json.loads(path.read_text())
    start = back.initial_node({"l0": False, "l1": False, "l2": False})
    assert back.node(start).state["p0"] and back.node(start).state["p1"]
    # a limit on finger 0: the successor carries it and the strategy places the third finger
    nxt = back.step(start, {"l0": True, "l1": False, "l2": False})
    assert back.node(nxt).state["l0"] is True
    # all three limited at once breaks A3: not a move the strategy must answer
    with pytest.raises(InputError, match="env_values"):
        back.step(start, {"l0": True, "l1": True, "l2": True})
    with pytest.raises(InputError, match="node_id"):
        back.step(10_000, {"l0": False, "l1": False, "l2": False})


def test_load_strategy_bad_files(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="not JSON"):
        load_strategy(bad)
    bad.write_text(json.dumps({"spec": "x", "params": {}, "env": [], "sys": []}))
    with pytest.raises(InputError, match="nodes"):
        load_strategy(bad)
    with pytest.raises(InputError, match="cannot read"):
        load_strategy(tmp_path / "missing.json")


# ---------------------------------------------------------------------------- unrealizable


def planner2_with_goal_t4() -> Spec:
    text = resolve("gait_planner_2").read_text() + "\ngar G_t4: GF t = 4;\n"
    return parse(text, file="planner2_t4.gr1")


def test_planner2_with_goal_t4_is_unrealizable_with_core_gp8_and_goal() -> None:
    spec = planner2_with_goal_t4()
    res = synthesize(spec)
    assert not res.realizable
    assert not omega_solve(spec).realizable
    assert [c.label for c in res.core] == ["GP8", "G_t4"]
    assert res.core[1].loc.file == "planner2_t4.gr1" and res.core[1].loc.line > 100
    assert res.counterstrategy.complete
    check_counterstrategy(res.counterstrategy, spec)
    # the pair: without GP8 the same goals are realizable (by both tools)
    relaxed = spec.without(["GP8"])
    assert synthesize(relaxed, core=False).realizable
    assert omega_solve(relaxed).realizable


def test_core_is_minimal_and_confirmed_by_omega() -> None:
    for spec in (planner2_with_goal_t4(), load("gait_planner_2").without(["A5"])):
        res = synthesize(spec)
        core = [c.label for c in res.core]
        enc = Encoding.build(spec)
        assert not is_realizable_subset(enc, core)
        sys_labels = {c.label for c in spec.clauses if c.kind.startswith("sys")}
        keep_env = [c.label for c in spec.clauses if c.kind.startswith("env")]
        only = spec.only(core + keep_env)
        assert not omega_solve(only).realizable
        for lab in core:
            assert is_realizable_subset(enc, [x for x in core if x != lab]), lab
            assert omega_solve(only.without([lab])).realizable, lab
        assert set(core) <= sys_labels


def test_planner_without_a5_pair() -> None:
    """A5 (no limit right after a gait) is what lets the planners progress: without it the
    environment blocks every torque with a fresh limit."""
    # (Planner 2 without A5: core checked in test_core_is_minimal_and_confirmed_by_omega)
    spec = load("gait_planner_1").without(["A5"])
    res = synthesize(spec)
    assert not res.realizable and not omega_solve(spec).realizable
    labels = [c.label for c in res.core]
    assert "GP2" in labels  # a limit stops the torque
    check_counterstrategy(res.counterstrategy, spec)
    assert synthesize(load("gait_planner_1"), core=False).realizable


def test_controller_without_a3_stays_realizable() -> None:
    """Dropping A3 does not break the Gait Controller: with a grasp of two fingers the third is
    off the object, so A2 already clears its limit and all M limits at once cannot happen
    unless the system holds all three fingers, which it never needs to. Checked by omega."""
    spec = load("gait_controller").without(["A3"])
    res = synthesize(spec)
    assert res.realizable and omega_solve(spec).realizable
    assert check_strategy(res.strategy.to_json(), spec).ok


def test_controller_without_fairness_of_limits_unrealizable_pair() -> None:
    """Dropping A2 (lifting a finger clears its limit) leaves limits for ever: the goal
    GF !l_some is lost; with A2 it is won."""
    spec = load("gait_controller").without(["A2"])
    res = synthesize(spec)
    assert not res.realizable and not omega_solve(spec).realizable
    # the environment keeps a limit on the lifted finger for ever: the goal alone is the core
    goals = [c.label for c in spec.of_kind("sys_liveness")]
    assert [c.label for c in res.core] == goals
    check_counterstrategy(res.counterstrategy, spec)


@settings(max_examples=100, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                 HealthCheck.data_too_large])
@given(small_specs())
def test_generated_strategies_and_counterstrategies_check(spec: Spec) -> None:
    """On random small specs: a realizable one's strategy passes the verification harness's
    checker, an unrealizable one's counterstrategy passes the explicit check above, and the
    core is unrealizable while each of its proper subsets (minus one label) is realizable."""
    res = synthesize(spec)
    if res.realizable:
        verdict = check_strategy(res.strategy.to_json(), spec)
        assert verdict.ok, (verdict.clause, verdict.counterexample)
    else:
        check_counterstrategy(res.counterstrategy, spec)
        enc = Encoding.build(spec)
        core = [c.label for c in res.core]
        assert not is_realizable_subset(enc, core)
        for lab in core:
            assert is_realizable_subset(enc, [x for x in core if x != lab])
