"""The paper's three specs: realizability, strategies checked explicitly, unrealizable variants
with their cores and counterstrategies, strategy files.

Strategies are checked by ``gaitopt_verify.checker.check_strategy`` (explicit-state, shares no
code with the BDD solver). Counterstrategies are checked by the small explicit checker below
(test-only, it uses only ``gaitopt.spec.model.evaluate``): the environment keeps its
assumptions on every transition, every answer the system's safety allows is present, and every
cycle visits every environment goal while missing some system goal.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import networkx as nx
import pytest
from gaitopt_verify.checker import check_strategy

from gaitopt.errors import InputError
from gaitopt.spec import load, parse, resolve
from gaitopt.spec.model import Spec, evaluate
from gaitopt.synth import (
    CounterStrategy,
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


def check_counterstrategy(cs: CounterStrategy, spec: Spec) -> None:
    """Explicit check that the environment machine ``cs`` defeats the system on ``spec``."""
    d = cs.to_json()
    assert d["player"] == "env"
    nodes = d["nodes"]
    env_vals = [dict(zip(d["env"], vals, strict=True)) for vals in itertools.product(
        *[spec.var(n).values for n in d["env"]])]
    sys_vals = [dict(zip(d["sys"], vals, strict=True)) for vals in itertools.product(
        *[spec.var(n).values for n in d["sys"]])]

    def ok(kind: str, cur: dict, nxt: dict | None = None) -> bool:
        return all(evaluate(c.formula, cur, nxt) for c in spec.of_kind(kind))  # type: ignore[arg-type]

    init = [n for n in nodes if n["initial"]]
    assert init
    e0 = {k: init[0]["state"][k] for k in d["env"]}
    assert ok("env_init", init[0]["state"])
    # every allowed initial system answer is present
    expect = {tuple(s.values()) for s in sys_vals if ok("sys_init", e0 | s)}
    assert {tuple(n["state"][k] for k in d["sys"]) for n in init} == expect
    g = nx.DiGraph()
    for n in nodes:
        g.add_node(n["id"])
        cur = n["state"]
        succ = [nodes[k] for k in n["succ"]]
        if succ:
            moves = {tuple(s["state"][k] for k in d["env"]) for s in succ}
            assert len(moves) == 1  # the environment picks one move
            e1 = {k: succ[0]["state"][k] for k in d["env"]}
        else:
            # the system is left without an allowed answer: some allowed env move does that
            e1 = next(e for e in env_vals
                      if ok("env_safety", cur, e | {k: cur[k] for k in d["sys"]})
                      and not any(ok("sys_safety", cur, e | s) for s in sys_vals))
        assert ok("env_safety", cur, e1 | {k: cur[k] for k in d["sys"]})
        answers = {tuple(s.values()) for s in sys_vals if ok("sys_safety", cur, e1 | s)}
        assert {tuple(s["state"][k] for k in d["sys"]) for s in succ} == answers
        for k in n["succ"]:
            g.add_edge(n["id"], k)
    # every cycle visits every env goal and misses some system goal
    env_goals = spec.of_kind("env_liveness")
    sys_goals = spec.of_kind("sys_liveness")

    def sat(c, k):  # type: ignore[no-untyped-def]
        return bool(evaluate(c.formula, nodes[k]["state"]))

    for eg in env_goals:
        sub = g.subgraph([k for k in g if not sat(eg, k)])
        assert nx.is_directed_acyclic_graph(sub), f"a cycle avoids env goal {eg.label}"
    for comp in nx.strongly_connected_components(g):
        cyclic = len(comp) > 1 or any(g.has_edge(k, k) for k in comp)
        if cyclic:
            assert any(not any(sat(sg, k) for k in comp) for sg in sys_goals), \
                "a cycle meets every system goal"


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
