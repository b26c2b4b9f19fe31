"""The checker against an independent oracle (Emerson-Lei fixpoint, no SCCs) on random games."""

from __future__ import annotations

import itertools
from typing import Any

import pytest
from gaitopt_verify import handmade
from gaitopt_verify.checker import check_strategy
from gaitopt_verify.evalc import compile_expr
from gaitopt_verify.oracle import oracle_verdict
from hypothesis import event, given
from hypothesis import strategies as st

from gaitopt.spec.model import (
    And,
    Arith,
    Clause,
    Cmp,
    Const,
    Iff,
    Implies,
    Not,
    Or,
    Ref,
    Spec,
    Var,
    evaluate,
)

VARS = (Var("a", "env"), Var("b", "env"), Var("x", "sys"), Var("n", "sys", "int", 0, 2))
a, b, x, n = Ref("a"), Ref("b"), Ref("x"), Ref("n")
a_, b_, x_, n_ = Ref("a", True), Ref("b", True), Ref("x", True), Ref("n", True)
POOL = {
    "env_init": [Not(a), Or((a, b))],
    "env_safety": [Implies(a, Not(a_)), Or((b_, a_)), Implies(x, Not(b_))],
    "sys_safety": [Implies(a_, x_), Or((Cmp("!=", n_, Const(2)), Not(b_))),
                   Implies(x, Cmp("=", n_, Arith("%", Arith("+", n, Const(1)), Const(3)))),
                   Implies(b, Not(x_))],
    "sys_init": [Cmp("=", n, Const(0)), x],
    "env_liveness": [a, b, Not(x)],
    "sys_liveness": [x, Cmp("=", n, Const(2)), Not(a)],
}
STATES = [dict(zip(("a", "b", "x", "n"), v, strict=True))
          for v in itertools.product([False, True], [False, True], [False, True], [0, 1, 2])]


@st.composite
def games(draw: st.DrawFn) -> tuple[dict[str, Any], Spec]:
    clauses = []
    for kind, pool in POOL.items():
        for k, f in enumerate(pool):
            if draw(st.booleans()):
                clauses.append(Clause(f"{kind}_{k}", kind, f))  # type: ignore[arg-type]
    spec = Spec("random", VARS, tuple(clauses))
    init_s = spec.of_kind("sys_init")
    safety = spec.of_kind("sys_safety")
    nodes: list[dict[str, Any]] = []
    # one initial node per environment valuation (its sys part meeting sys_init when possible)
    for ea, eb in itertools.product([False, True], repeat=2):
        cand = [s for s in STATES if (s["a"], s["b"]) == (ea, eb)]
        good = [s for s in cand if all(evaluate(c.formula, s) for c in init_s)] or cand
        state = draw(st.sampled_from(good if draw(st.integers(0, 29)) else cand))
        nodes.append({"id": len(nodes), "state": dict(state),
                      "initial": draw(st.integers(0, 29)) > 0, "succ": []})
    for i in draw(st.lists(st.integers(0, len(STATES) - 1), max_size=8)):
        nodes.append({"id": len(nodes), "state": dict(STATES[i]), "initial": False, "succ": []})
    for node in nodes:
        for ea, eb in itertools.product([False, True], repeat=2):
            same = [m for m in nodes if (m["state"]["a"], m["state"]["b"]) == (ea, eb)]
            safe = [m for m in same
                    if all(evaluate(c.formula, node["state"], m["state"]) for c in safety)]
            pick = safe if safe and draw(st.integers(0, 39)) > 0 else same
            if pick and draw(st.integers(0, 39)) > 0:  # mostly answered, sometimes not
                node["succ"].append(draw(st.sampled_from(pick))["id"])
        if draw(st.integers(0, 19)) == 0:  # sometimes an extra (maybe ambiguous) edge
            node["succ"].append(draw(st.sampled_from(nodes))["id"])
    return {"nodes": nodes}, spec


def _category(res: Any, spec: Spec) -> str:
    if res.ok:
        return "ok"
    if res.clause == "unanswered_init" or res.counterexample["kind"] == "init":
        return "init"
    if res.clause in ("unanswered", "nondeterministic"):
        return "unanswered"
    if res.counterexample["kind"] == "liveness":
        return f"liveness:{res.clause}"
    return "safety"


@given(games())
def test_checker_agrees_with_fixpoint_oracle(game):
    strategy, spec = game
    got = _category(check_strategy(strategy, spec), spec)
    _ok, why = oracle_verdict(strategy, spec)
    event(why.split(":")[0])
    assert got.startswith("liveness") == why.startswith("liveness")
    if why.startswith("liveness") or why == "ok":
        assert got == why
    else:
        assert got in ("init", "unanswered", "safety") and why != "ok"
        if why == "init":
            assert got == "init"


def test_oracle_on_fixtures_and_a_cut_goal():
    spec = handmade.controller_spec(3)
    s = handmade.figure3_strategy(3)
    assert oracle_verdict(s, spec) == (True, "ok")
    lim = next(n for n in s["nodes"] if n["state"]["l0"] and all(
        n["state"][f"p{i}"] for i in range(3)) and not n["state"]["l1"])
    lim["succ"] = [lim["id"]]
    assert oracle_verdict(s, spec) == (False, "liveness:G_free")
    for which in (1, 2):
        assert oracle_verdict(handmade.planner_strategy(which), handmade.planner_spec(which))[0]


# ----------------------------------------------------------------------------- compiled clauses

LEAVES = st.sampled_from([a, b, x, a_, b_, x_, Const(True), Const(False)])
INTS = st.sampled_from([n, n_, Const(0), Const(1), Const(2), Const(-3)])


def _exprs() -> st.SearchStrategy[Any]:
    ints = st.recursive(INTS, lambda t: st.builds(
        Arith, st.sampled_from(["+", "-", "*", "%"]), t,
        st.one_of(t.filter(lambda e: not (isinstance(e, Const) and e.value == 0)),
                  st.just(Const(3)))), max_leaves=4)
    # % by an expression that may be 0 raises ZeroDivisionError in both evaluators alike
    bools = st.one_of(LEAVES, st.builds(Cmp, st.sampled_from(["=", "!=", "<", "<=", ">", ">="]),
                                        ints, ints))
    return st.recursive(bools, lambda t: st.one_of(
        st.builds(Not, t), st.builds(Implies, t, t), st.builds(Iff, t, t),
        st.builds(And, st.tuples(t, t, t)), st.builds(Or, st.tuples(t, t))), max_leaves=12)


@given(_exprs(), st.sampled_from(STATES), st.sampled_from(STATES))
def test_compiled_clauses_equal_the_reference_evaluator(e, cur, nxt):
    f = compile_expr(e)
    try:
        want: Any = evaluate(e, cur, nxt)
    except ZeroDivisionError:
        with pytest.raises(ZeroDivisionError):
            f(cur, nxt)
        return
    got = f(cur, nxt)
    assert got == want and type(got) is type(want)


def test_indexed_sector_conjunctions_equal_the_reference_evaluator():
    """The GP1/GP2/GP4 shape, AND_k (t = k & tau & !l' -> t' = k+1), is evaluated through an
    index on t; every (cur, next) pair of a 12-sector domain gives the reference's value."""
    N = 12
    t, t_, tau, lim_ = Ref("t"), Ref("t", True), Ref("tau"), Ref("l", True)
    gp1 = And(tuple(Implies(And((Cmp("=", t, Const(k)), tau, Not(lim_))),
                            Cmp("=", t_, Const((k + 1) % N))) for k in range(N)))
    gp4 = And((*(Implies(And((Cmp("=", Const(k), t), Not(tau))), Cmp("=", t_, Const(k)))
                 for k in range(N)), Or((tau, Not(lim_)))))
    for e in (gp1, gp4):
        f = compile_expr(e)
        for tv, tv_, tau_v, l_v in itertools.product(range(N), range(N), [False, True],
                                                      [False, True]):
            cur, nxt = {"t": tv, "tau": tau_v}, {"t": tv_, "l": l_v}
            assert f(cur, nxt) == evaluate(e, cur, nxt)
