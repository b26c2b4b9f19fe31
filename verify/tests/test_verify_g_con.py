"""The controller's goal G_con (``GF !l_some``) belongs to the planners too: the paper's
Planner formula is ``(phi_e,con & phi_e,plan) -> (phi_s,con & phi_s,plan)`` and G_con is
"added conjunctively into phi_s,con". A planner strategy synthesized without it may stall for
ever with a limit held; the harness must reject such a strategy and name G_con."""

from __future__ import annotations

import pytest
from gaitopt_verify.checker import check_strategy

from gaitopt.spec import load
from gaitopt.synth.api import synthesize

PLANNERS = ["gait_planner_1", "gait_planner_2"]


@pytest.mark.parametrize("name", PLANNERS)
def test_planners_carry_every_controller_clause(name: str) -> None:
    """phi_s,con and phi_e,con are part of each planner: every clause label of the Gait
    Controller is a clause of the planner, with the same kind."""
    con = load("gait_controller", {"M": 3})
    plan = load(name, {"M": 3, "N": 8})
    kinds = {c.label: c.kind for c in plan.clauses}
    missing = [c.label for c in con.clauses if kinds.get(c.label) != c.kind]
    assert not missing, f"{name} lacks the controller's {missing}"


def test_strategy_that_stalls_with_a_limit_held_is_rejected_naming_G_con() -> None:
    """Planner 1's strategy synthesized from its spec without G_con (77 nodes at M = 3,
    N = 8) has a reachable cycle on which a limit is never
    cleared: checked against the planner spec, the harness names G_con and returns that
    cycle."""
    spec = load("gait_planner_1", {"M": 3, "N": 8})
    weak = spec.with_clauses(c for c in spec.clauses if c.label != "G_con")
    res = synthesize(weak, counterstrategy=False, core=False)
    assert res.realizable and res.strategy is not None
    strat = res.strategy.to_json()
    assert check_strategy(strat, weak).ok  # fine for the spec it was synthesized from
    got = check_strategy(strat, spec)
    assert not got.ok and got.clause == "G_con", got.clause
    cx = got.counterexample
    assert cx is not None and cx["kind"] == "liveness" and cx["cycle"]
    for nid in cx["cycle"]:
        state = cx["states"][str(nid)]
        assert any(state[f"l{i}"] for i in range(3)), (nid, state)


@pytest.mark.parametrize("name", PLANNERS)
def test_planner_strategies_clear_limits_infinitely_often(name: str) -> None:
    """The planner specs with G_con stay realizable and their strategies pass the checker."""
    spec = load(name, {"M": 3, "N": 8})
    res = synthesize(spec, counterstrategy=False, core=False)
    assert res.realizable and res.strategy is not None
    assert check_strategy(res.strategy.to_json(), spec).ok


@pytest.mark.parametrize("name", PLANNERS)
def test_a_planted_stall_with_a_limit_held_is_rejected_naming_G_con(name: str) -> None:
    """The planner's own strategy with one node turned into a stall: a reachable node with a
    limit on a grasping finger, two fingers on, no torque, no flag, and (Planner 1) in the
    goal sector, made its own only successor. That self-loop answers the one move the
    assumptions leave (A1 keeps the limit, A4 adds none) and keeps every safety guarantee,
    so only a liveness goal can reject it: G_con, the first goal in file order (for Planner 1
    the only one, since the stall sits in its goal sector)."""
    spec = load(name, {"M": 3, "N": 8})
    res = synthesize(spec, counterstrategy=False, core=False)
    assert res.strategy is not None
    strat = res.strategy.to_json()
    goal = spec.params.get("GOAL")

    def stall(n: dict) -> bool:
        s = n["state"]
        on = [i for i in range(3) if s[f"p{i}"]]
        return (len(on) == 2 and any(s[f"l{i}"] for i in on)
                and not (s["tau_r"] or s["tau_l"] or s["flag"])
                and (goal is None or s["t"] == goal))

    node = next(n for n in strat["nodes"] if stall(n))
    node["succ"] = [node["id"]]
    got = check_strategy(strat, spec)
    assert not got.ok and got.clause == "G_con", got.clause
    assert got.counterexample is not None and got.counterexample["cycle"] == [node["id"]]
