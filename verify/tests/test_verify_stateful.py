"""Hypothesis stateful machines against hand-built strategies, and proof that they can fail."""

from __future__ import annotations

import copy
from typing import Any

import pytest
from gaitopt_verify import handmade, monitor, stateful
from gaitopt_verify.stateful import (
    assumption_breaking_machine,
    response_bounds,
    run_machine,
    strategy_machine,
)

from gaitopt.spec.model import Clause, Ref, Spec, Var

# The machines as pytest test cases; the number of examples comes from the hypothesis profile
# (fast by default, HYPOTHESIS_PROFILE=deep for the deep profile).
TestFigure3 = strategy_machine(handmade.figure3_strategy(3), handmade.controller_spec(3)).TestCase
TestPlanner1 = strategy_machine(handmade.planner_strategy(1), handmade.planner_spec(1)).TestCase
TestPlanner2 = strategy_machine(handmade.planner_strategy(2), handmade.planner_spec(2)).TestCase
TestMonitorPlanner2 = assumption_breaking_machine(
    handmade.planner_strategy(2), handmade.planner_spec(2)).TestCase
TestMonitorFigure3 = assumption_breaking_machine(
    handmade.figure3_strategy(3), handmade.controller_spec(3)).TestCase


def _node(strategy: dict[str, Any], **state: Any) -> dict[str, Any]:
    (hit,) = [n for n in strategy["nodes"] if all(n["state"][k] == v for k, v in state.items())]
    return hit


ALL_L0 = dict(l0=True, l1=False, l2=False, p0=True, p1=True, p2=True)


def test_response_bound_of_figure3_by_hand():
    # goal-free nodes of Figure 3 (some limit): the longest goal-free chain is
    # {l0,l1} on all three -> lift 1 -> place again (l0) -> lift 0: 4 nodes, each its own SCC
    assert response_bounds(handmade.figure3_strategy(3), handmade.controller_spec(3)) == {
        "G_free": 4}


def test_machine_finds_cut_goal():
    s = handmade.figure3_strategy(3)
    n = _node(s, **ALL_L0)
    n["succ"] = [n["id"]]
    v = run_machine(strategy_machine(s, handmade.controller_spec(3)), 100, 30)
    assert v is not None and v.clause == "G_free"


def test_machine_finds_safety_and_unanswered():
    spec = handmade.controller_spec(3)
    s = handmade.figure3_strategy(3)
    _node(s, l0=True, l1=False, l2=False, p0=False, p1=True, p2=True)["state"]["p1"] = False
    v = run_machine(strategy_machine(s, spec), 100, 30)
    assert v is not None and v.clause == "P1"
    s = handmade.figure3_strategy(3)
    free = _node(s, l0=False, l1=False, l2=False, p0=True, p1=True, p2=False)
    free["succ"].remove(_node(s, **ALL_L0)["id"])
    v = run_machine(strategy_machine(s, spec), 100, 30)
    assert v is not None and v.clause == "unanswered"


def test_machine_finds_fair_goal_free_cycle_the_naive_check_misses():
    spec = Spec("naive", (Var("e", "env"), Var("s", "sys")), (
        Clause("E_live", "env_liveness", Ref("e")),
        Clause("S_live", "sys_liveness", Ref("s")),
    ))
    F, T = False, True
    strat = {"nodes": [
        {"id": 0, "state": {"e": F, "s": T}, "initial": True, "succ": [0, 1]},
        {"id": 1, "state": {"e": T, "s": F}, "initial": True, "succ": [1, 0]},
    ]}
    assert response_bounds(strat, spec) == {"S_live": 1}
    v = run_machine(strategy_machine(strat, spec), 100, 30)
    assert v is not None and v.clause == "S_live"


def test_breaking_machine_fails_on_a_monitor_that_misses_a_clause(monkeypatch):
    """The second machine is a real check: a monitor that forgets A1 is caught."""
    spec = handmade.controller_spec(3)

    class Forgetful(monitor.Monitor):
        def step(self, state: dict[str, Any], time: float) -> monitor.Violation | None:
            super().step(state, time)
            every: list[monitor.Violation] = super().violations_list()
            self.violations = [v for v in every if v.clause != "A1"]
            return self.violations[-1] if self.violations else None

    monkeypatch.setattr(stateful, "Monitor", Forgetful)
    v = run_machine(assumption_breaking_machine(handmade.figure3_strategy(3), spec), 200, 30)
    assert v is not None and v.clause == "monitor"


def test_machines_reject_bad_strategies_at_build_time():
    from gaitopt.errors import InputError

    s = copy.deepcopy(handmade.figure3_strategy(3))
    s["nodes"][0]["succ"].append(77)
    with pytest.raises(InputError, match="77"):
        strategy_machine(s, handmade.controller_spec(3))
