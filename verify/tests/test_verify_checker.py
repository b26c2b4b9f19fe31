"""The explicit-state strategy checker on hand-built specs and strategies with planted bugs."""

from __future__ import annotations

import copy
import itertools
from typing import Any

import pytest
from gaitopt_verify import handmade
from gaitopt_verify.checker import check_strategy, env_moves

from gaitopt.errors import InputError
from gaitopt.spec.model import Clause, Not, Ref, Spec, Var


def _node(strategy: dict[str, Any], **state: Any) -> dict[str, Any]:
    """The unique node whose state matches ``state`` (a partial valuation)."""
    hits = [n for n in strategy["nodes"] if all(n["state"][k] == v for k, v in state.items())]
    assert len(hits) == 1, hits
    return hits[0]


def _by_id(strategy: dict[str, Any], nid: int) -> dict[str, Any]:
    return next(n for n in strategy["nodes"] if n["id"] == nid)


F, T = False, True
FREE01 = dict(l0=F, l1=F, l2=F, p0=T, p1=T, p2=F)
FREE12 = dict(l0=F, l1=F, l2=F, p0=F, p1=T, p2=T)
ALL_L0 = dict(l0=T, l1=F, l2=F, p0=T, p1=T, p2=T)


@pytest.fixture
def fig3() -> dict[str, Any]:
    return handmade.figure3_strategy(3)


@pytest.fixture
def ctl() -> Spec:
    return handmade.controller_spec(3)


def test_figure3_strategy_passes(fig3, ctl):
    res = check_strategy(fig3, ctl)
    assert res.ok, res.counterexample
    assert res.clause is None and res.counterexample is None
    # Figure 3: three free-manipulation nodes (two fingers, no limit), each with a self loop
    free = [n for n in fig3["nodes"] if sum(n["state"][f"p{i}"] for i in range(3)) == 2
            and not any(n["state"][f"l{i}"] for i in range(3))]
    assert len(free) == 3
    assert all(n["id"] in n["succ"] for n in free)
    assert res.stats["reachable"] == len(fig3["nodes"]) == 15


@pytest.mark.parametrize("which,N", [(1, 8), (2, 8), (1, 16), (2, 5)])
def test_planner_strategies_pass(which, N):
    spec = handmade.planner_spec(which, 3, N)
    res = check_strategy(handmade.planner_strategy(which, 3, N), spec)
    assert res.ok, res.counterexample


def test_env_moves_match_brute_force(ctl):
    # from the superposition with l0: A1 keeps l0, A4 forbids new limits -> exactly one move
    assert env_moves(ctl, ALL_L0) == [dict(l0=T, l1=F, l2=F)]
    # from a free node: l2 cannot rise (A2: p2 is off), not all limited (A3) -> 4 moves
    moves = env_moves(ctl, FREE01)
    assert sorted(tuple(m.values()) for m in moves) == [
        (F, F, F), (F, T, F), (T, F, F), (T, T, F)]
    assert env_moves(ctl, None) == [dict(l0=F, l1=F, l2=F)]


def test_swap_in_one_step_breaks_P4(fig3, ctl):
    # redirect free(p0 p1) -> itself to free(p1 p2): finger 0 lifted while 2 is placed
    a, b = _node(fig3, **FREE01), _node(fig3, **FREE12)
    a["succ"] = [b["id"] if m == a["id"] else m for m in a["succ"]]
    res = check_strategy(fig3, ctl)
    assert not res.ok and res.clause == "P4"
    cx = res.counterexample
    assert cx["kind"] == "safety" and cx["prefix"][-2:] == [a["id"], b["id"]]
    assert _by_id(fig3, cx["prefix"][0])["initial"]


def test_flipped_output_breaks_P1(fig3, ctl):
    # after lifting finger 0 the grasp is p1 p2; flip p1 off: a single finger holds the object
    n = _node(fig3, l0=T, l1=F, l2=F, p0=F, p1=T, p2=T)
    n["state"]["p1"] = False
    res = check_strategy(fig3, ctl)
    assert not res.ok and res.clause == "P1"
    assert res.counterexample["prefix"][-1] == n["id"]


def test_deleted_successor_is_unanswered(fig3, ctl):
    a = _node(fig3, **FREE01)
    lim = _node(fig3, **ALL_L0)
    a["succ"].remove(lim["id"])
    res = check_strategy(fig3, ctl)
    assert not res.ok and res.clause == "unanswered"
    cx = res.counterexample
    assert cx["env_move"] == dict(l0=T, l1=F, l2=F)
    assert cx["clauses"] == ["A1", "A2", "A3", "A4"] and "A1" in cx["message"]
    assert cx["prefix"][-1] == a["id"]


def test_two_answers_are_nondeterministic(fig3, ctl):
    a = _node(fig3, **FREE01)
    clone = copy.deepcopy(a)
    clone["id"], clone["initial"] = 99, False
    fig3["nodes"].append(clone)
    a["succ"].append(99)
    res = check_strategy(fig3, ctl)
    assert not res.ok and res.clause == "nondeterministic"


def test_cut_goal_gives_liveness_lasso(fig3, ctl):
    # the superposition with l0 waits for ever instead of lifting finger 0: safe, but the
    # limit is never cleared
    n = _node(fig3, **ALL_L0)
    n["succ"] = [n["id"]]
    res = check_strategy(fig3, ctl)
    assert not res.ok and res.clause == "G_free"
    cx = res.counterexample
    assert cx["kind"] == "liveness" and cx["cycle"] == [n["id"]]
    assert _by_id(fig3, (cx["prefix"] or cx["cycle"])[0])["initial"]
    # the prefix leads into the cycle
    path = [*cx["prefix"], cx["cycle"][0]]
    for u, v in itertools.pairwise(path):
        assert v in _by_id(fig3, u)["succ"]


def test_initial_conditions(fig3, ctl):
    s = copy.deepcopy(fig3)
    _node(s, **FREE01)["initial"] = False
    res = check_strategy(s, ctl)
    assert not res.ok and res.clause == "unanswered_init"
    assert res.counterexample["env_move"] == dict(l0=F, l1=F, l2=F)
    s = copy.deepcopy(fig3)
    _node(s, **FREE12)["initial"] = True
    res = check_strategy(s, ctl)
    assert not res.ok and res.clause == "init_sys"


def _game() -> Spec:
    """env e (GF e), sys s (GF s), no safety: the naive SCC check is fooled below."""
    return Spec("naive", (Var("e", "env"), Var("s", "sys")), (
        Clause("E_live", "env_liveness", Ref("e")),
        Clause("S_live", "sys_liveness", Ref("s")),
    ))


def _game_strategy(b_on_e: int) -> dict[str, Any]:
    # A = (e=F, s=T) goal; B = (e=T, s=F) fair; C = (e=T, s=T) fair and goal
    return {"spec": "naive", "params": {}, "env": ["e"], "sys": ["s"], "nodes": [
        {"id": 0, "state": {"e": F, "s": T}, "initial": True, "goal": 0, "succ": [0, 1]},
        {"id": 1, "state": {"e": T, "s": F}, "initial": True, "goal": 0, "succ": [b_on_e, 0]},
        {"id": 2, "state": {"e": T, "s": T}, "initial": False, "goal": 0, "succ": [1, 0]},
    ]}


def test_goal_in_scc_is_not_enough():
    """{A, B} is one SCC holding the goal node A and the fair node B, yet the environment can
    keep e true at B for ever (B -> B): a fair cycle without the goal. The naive test passes it;
    the restricted-SCC check must not."""
    spec = _game()
    bad = _game_strategy(b_on_e=1)
    res = check_strategy(bad, spec)
    assert not res.ok and res.clause == "S_live"
    assert res.counterexample["cycle"] == [1]
    # naive check: the whole reachable graph is one SCC containing both a fair and a goal node
    import networkx as nx

    g = nx.DiGraph((n["id"], m) for n in bad["nodes"] if n["id"] != 2 for m in n["succ"])
    (scc,) = [c for c in nx.strongly_connected_components(g) if len(c) > 1]
    assert scc == {0, 1}
    # the repaired strategy answers e at B with C (e=T, s=T): the goal recurs on every cycle
    good = _game_strategy(b_on_e=2)
    assert check_strategy(good, spec).ok


def test_fair_cycle_needs_every_env_liveness():
    # two env liveness sets and a complete graph (no env_init: every node is initial)
    spec = Spec("two", (Var("a", "env"), Var("b", "env"), Var("s", "sys")), (
        Clause("Ea", "env_liveness", Ref("a")),
        Clause("Eb", "env_liveness", Ref("b")),
        Clause("Gs", "sys_liveness", Ref("s")),
    ))
    vals = [(F, F), (T, F), (F, T), (T, T)]

    def strat(s_of: dict[tuple[bool, bool], bool]) -> dict[str, Any]:
        ids = {v: k for k, v in enumerate(vals)}
        return {"nodes": [{"id": ids[v], "state": {"a": v[0], "b": v[1], "s": s_of[v]},
                           "initial": True, "succ": list(range(4))} for v in vals]}

    # goal holds whenever a and b are both true or both false: a-only and b-only remain
    bad = strat({(F, F): T, (T, F): F, (F, T): F, (T, T): T})
    res = check_strategy(bad, spec)
    assert not res.ok and res.clause == "Gs"  # a-only <-> b-only is fair and goal-free
    cyc = res.counterexample["cycle"]
    states = res.counterexample["states"]
    assert any(states[str(c)]["a"] for c in cyc) and any(states[str(c)]["b"] for c in cyc)
    assert not any(states[str(c)]["s"] for c in cyc)
    # now goal at b-only too: every goal-free cycle lacks b
    fine = strat({(F, F): T, (T, F): F, (F, T): T, (T, T): T})
    assert check_strategy(fine, spec).ok


def test_bad_input_names_the_problem(fig3, ctl):
    s = copy.deepcopy(fig3)
    del s["nodes"][3]["state"]["p1"]
    with pytest.raises(InputError, match=r"node 3.*p1"):
        check_strategy(s, ctl)
    s = copy.deepcopy(fig3)
    s["nodes"][0]["succ"].append(1234)
    with pytest.raises(InputError, match="1234"):
        check_strategy(s, ctl)
    s = copy.deepcopy(fig3)
    s["nodes"][1]["state"]["p0"] = 7
    with pytest.raises(InputError, match="p0=7"):
        check_strategy(s, ctl)
    with pytest.raises(InputError, match=r"params\.M"):
        check_strategy({**fig3, "params": {"M": 4}}, ctl)
    with pytest.raises(InputError, match="nodes"):
        check_strategy({"spec": "x"}, ctl)
    with pytest.raises(InputError, match="env"):
        check_strategy({**fig3, "env": ["p0"]}, ctl)
    # an env safety clause that reads a system next value is rejected, not a KeyError
    bad = ctl.with_clauses([*ctl.clauses, Clause("Abad", "env_safety", Not(Ref("p0", True)))])
    with pytest.raises(InputError, match="Abad"):
        check_strategy(fig3, bad)
