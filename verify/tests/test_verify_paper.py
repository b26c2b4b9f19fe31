"""The checker on the paper's three specs (parsed) and their synthesized strategies, with
planted bugs: each must fail with the right clause named and a valid counterexample."""

from __future__ import annotations

import copy
import functools
import itertools
import random
from typing import Any

import pytest
from gaitopt_verify import handmade
from gaitopt_verify.checker import check_strategy, env_moves
from gaitopt_verify.oracle import oracle_verdict

from gaitopt.spec import load
from gaitopt.spec.model import Spec, evaluate
from gaitopt.synth.api import synthesize

CASES = [
    ("gait_controller", {"M": 3}),
    ("gait_planner_1", {"M": 3, "N": 8}),
    ("gait_planner_2", {"M": 3, "N": 8}),
    ("gait_controller", {"M": 4}),
    ("gait_planner_1", {"M": 3, "N": 16}),
    ("gait_planner_2", {"M": 3, "N": 5}),
]
IDS = [f"{n}-{'-'.join(f'{k}{v}' for k, v in p.items())}" for n, p in CASES]


@functools.cache
def _synth(name: str, items: tuple[tuple[str, int], ...]) -> tuple[Spec, str]:
    spec = load(name, dict(items))
    res = synthesize(spec, counterstrategy=False, core=False)
    assert res.realizable and res.strategy is not None
    import json

    return spec, json.dumps(res.strategy.to_json())


def paper(name: str, params: dict[str, int]) -> tuple[Spec, dict[str, Any]]:
    import json

    spec, text = _synth(name, tuple(sorted(params.items())))
    return spec, json.loads(text)


def _env(spec: Spec, state: dict[str, Any]) -> tuple[Any, ...]:
    return tuple(state[v.name] for v in spec.env_vars)


def _first_broken(spec: Spec, cur: dict[str, Any], nxt: dict[str, Any]) -> str | None:
    for c in spec.of_kind("sys_safety"):
        if not evaluate(c.formula, cur, nxt):
            return c.label
    return None


def _valid_lasso(strategy: dict[str, Any], spec: Spec, cx: dict[str, Any], goal: str) -> None:
    nodes = {n["id"]: n for n in strategy["nodes"]}
    path = [*cx["prefix"], *cx["cycle"], cx["cycle"][0]]
    assert nodes[path[0]]["initial"]
    for u, v in itertools.pairwise(path):
        assert v in nodes[u]["succ"]
        # each step of the lasso is a move the environment is allowed to make
        assert _env(spec, nodes[v]["state"]) in {
            _env(spec, e) for e in env_moves(spec, nodes[u]["state"])}
    g = spec.clause(goal).formula
    assert not any(evaluate(g, nodes[c]["state"]) for c in cx["cycle"])


@pytest.mark.parametrize("name,params", CASES, ids=IDS)
def test_synthesized_strategy_passes(name, params):
    spec, strat = paper(name, params)
    res = check_strategy(strat, spec)
    assert res.ok, res.counterexample
    assert res.stats["reachable"] == len(strat["nodes"])  # minimized: nothing unreachable
    assert oracle_verdict(strat, spec) == (True, "ok")


@pytest.mark.parametrize("name,params", CASES[:3], ids=IDS[:3])
def test_redirected_edges_name_the_first_broken_clause(name, params):
    """Redirect one edge to a node with the same environment valuation (still answered): the
    checker must name the first clause, in file order, that the new transition breaks; one
    planted bug per distinct clause that some redirect breaks."""
    spec, strat = paper(name, params)
    nodes = strat["nodes"]
    planted: dict[str, tuple[int, int, int]] = {}
    for n in nodes:
        for k, m in enumerate(n["succ"]):
            e = _env(spec, nodes[m]["state"])
            for m2 in nodes:
                if m2["id"] != m and _env(spec, m2["state"]) == e:
                    lab = _first_broken(spec, n["state"], m2["state"])
                    if lab is not None and lab not in planted:
                        planted[lab] = (n["id"], k, m2["id"])
    # the controller can only break X_place this way (every node already keeps P1-P3)
    assert len(planted) >= (1 if name == "gait_controller" else 3), planted
    for lab, (nid, k, new) in planted.items():
        mut = copy.deepcopy(strat)
        mut["nodes"][nid]["succ"][k] = new
        res = check_strategy(mut, spec)
        assert not res.ok and res.clause == lab, (lab, res.clause)
        assert res.counterexample["kind"] == "safety"
        assert res.counterexample["prefix"][-2:] == [nid, new]


def _check_flips(name: str, params: dict[str, int], sample: int | None) -> None:
    """Flip system outputs, one at a time (a seeded sample, or all of them): the checker agrees
    with the oracle on each, and names a clause broken on a transition through that node."""
    spec, strat = paper(name, params)
    sites = [(n["id"], v.name) for n in strat["nodes"] for v in spec.sys_vars
             if v.kind == "bool"]
    if sample is not None:
        sites = random.Random(7).sample(sites, min(sample, len(sites)))
    goals = {c.label for c in spec.of_kind("sys_liveness")}
    inits = {c.label for c in spec.of_kind("sys_init")}
    preds = {n["id"]: [p for p in strat["nodes"] if n["id"] in p["succ"]] for n in strat["nodes"]}
    broken = 0
    for nid, var in sites:
        mut = copy.deepcopy(strat)
        node = mut["nodes"][nid]
        node["state"][var] = not node["state"][var]
        res = check_strategy(mut, spec)
        truth, _ = oracle_verdict(mut, spec)
        assert res.ok == truth, (nid, var)
        if res.ok:
            continue
        broken += 1
        touching = {_first_broken(spec, p["state"], node["state"]) for p in preds[nid]}
        touching |= {_first_broken(spec, node["state"], mut["nodes"][m]["state"])
                     for m in node["succ"]}
        assert res.clause in touching | goals | inits | {"unanswered", "unanswered_init",
                                                           "nondeterministic"}, (nid, var)
    assert broken > len(sites) // 2  # most flips break the spec


@pytest.mark.parametrize("name,params", CASES[:3], ids=IDS[:3])
def test_flipped_outputs_are_caught(name, params):
    _check_flips(name, params, sample=40)


@pytest.mark.deep
@pytest.mark.parametrize("name,params", CASES, ids=IDS)
def test_every_flipped_output_is_caught_deep(name, params):
    _check_flips(name, params, sample=None)


def test_flipped_contact_breaks_P1():
    spec, strat = paper("gait_controller", {"M": 3})
    # a free-manipulation node with fingers i, j: lifting j as well leaves one finger
    n = next(n for n in strat["nodes"] if not n["initial"]
             and sum(n["state"][f"p{i}"] for i in range(3)) == 2)
    j = max(i for i in range(3) if n["state"][f"p{i}"])
    mut = copy.deepcopy(strat)
    mut["nodes"][n["id"]]["state"][f"p{j}"] = False
    res = check_strategy(mut, spec)
    assert not res.ok and res.clause == "P1"
    assert res.counterexample["prefix"][-1] == n["id"]


def test_redirect_breaks_P2_with_four_fingers():
    """P2 (one original minimal grasp follows a superposition) can only break when a node can
    move from a superposition to a grasp sharing no pair with it: with M = 4, from three
    fingers on to the fourth and another one."""
    spec, strat = paper("gait_controller", {"M": 4})
    nodes = strat["nodes"]
    found = None
    for n in nodes:
        for k, m in enumerate(n["succ"]):
            e = _env(spec, nodes[m]["state"])
            for m2 in nodes:
                if _env(spec, m2["state"]) == e and _first_broken(
                        spec, n["state"], m2["state"]) == "P2":
                    found = (n["id"], k, m2["id"])
    if found is None:
        pytest.skip("no node pair of this strategy can break P2 by a redirect")
    mut = copy.deepcopy(strat)
    mut["nodes"][found[0]]["succ"][found[1]] = found[2]
    res = check_strategy(mut, spec)
    assert not res.ok and res.clause == "P2"


@pytest.mark.parametrize("name,params", CASES[:3], ids=IDS[:3])
def test_deleted_successor_is_unanswered(name, params):
    spec, strat = paper(name, params)
    n = max(strat["nodes"], key=lambda n: len(n["succ"]))
    mut = copy.deepcopy(strat)
    gone = mut["nodes"][n["id"]]["succ"].pop()
    res = check_strategy(mut, spec)
    assert not res.ok and res.clause == "unanswered"
    assert res.counterexample["env_move"] == {
        v.name: strat["nodes"][gone]["state"][v.name] for v in spec.env_vars}
    assert res.counterexample["prefix"][-1] == n["id"]


@pytest.mark.parametrize("name,params", CASES[:3], ids=IDS[:3])
def test_cut_goal_gives_a_lasso(name, params):
    """Redirect a safe, answered edge so that a goal is never reached again: the oracle finds
    such a cut; the checker names the goal and returns a valid lasso on which it never holds."""
    spec, strat = paper(name, params)
    nodes = strat["nodes"]
    for n in nodes:
        for k, m in enumerate(n["succ"]):
            e = _env(spec, nodes[m]["state"])
            for m2 in nodes:
                if m2["id"] == m or _env(spec, m2["state"]) != e:
                    continue
                if _first_broken(spec, n["state"], m2["state"]) is not None:
                    continue
                mut = copy.deepcopy(strat)
                mut["nodes"][n["id"]]["succ"][k] = m2["id"]
                _ok, why = oracle_verdict(mut, spec)
                if why.startswith("liveness:"):
                    res = check_strategy(mut, spec)
                    assert not res.ok and res.clause == why.split(":", 1)[1]
                    assert res.counterexample["kind"] == "liveness"
                    _valid_lasso(mut, spec, res.counterexample, res.clause)
                    return
    pytest.fail("no goal-cutting redirect found")


@pytest.mark.parametrize("which", [0, 1, 2])
def test_parsed_and_handmade_specs_accept_each_others_strategies(which):
    """Cross-check of two independent readings of the paper (the spec files and
    gaitopt_verify.handmade): each one's strategy satisfies the other's spec."""
    name = ["gait_controller", "gait_planner_1", "gait_planner_2"][which]
    params = {"M": 3} if which == 0 else {"M": 3, "N": 8}
    spec, strat = paper(name, params)
    mine = handmade.controller_spec(3) if which == 0 else handmade.planner_spec(which)
    my_strat = handmade.figure3_strategy(3) if which == 0 else handmade.planner_strategy(which)
    assert check_strategy(strat, mine).ok
    assert check_strategy(my_strat, spec).ok


@pytest.mark.parametrize("name,params", CASES[:3], ids=IDS[:3])
def test_stateful_machines_on_synthesized_strategies(name, params):
    """The environment (hypothesis, the active profile's number of examples) plays the
    synthesized strategy; the second machine breaks assumptions against the monitor."""
    from gaitopt_verify.stateful import (
        assumption_breaking_machine,
        response_bounds,
        run_machine,
        strategy_machine,
    )
    from hypothesis import settings

    spec, strat = paper(name, params)
    profile = settings.default
    n = max(8, (profile.max_examples if profile is not None else 60) // 5)
    assert run_machine(strategy_machine(strat, spec), n, 50, seed=None) is None
    assert run_machine(assumption_breaking_machine(strat, spec), n, 25, seed=None) is None
    bounds = response_bounds(strat, spec)
    assert set(bounds) == {c.label for c in spec.of_kind("sys_liveness")}
    assert all(b >= 1 for b in bounds.values())
