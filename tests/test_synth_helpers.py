"""Shared helpers of the synthesis tests (no tests here): a hypothesis generator of small GR(1)
specs and an explicit-state checker of environment counterstrategies.

The counterstrategy checker is independent of the BDD code (it uses only
``gaitopt.spec.model.evaluate``): the environment keeps its assumptions on every transition, every
answer the system's safety allows is present, and every cycle visits every environment goal
while missing some system goal.
"""

from __future__ import annotations

import itertools

import networkx as nx
from hypothesis import strategies as st

from gaitopt.spec.model import (
    And,
    Arith,
    Clause,
    Cmp,
    Const,
    Expr,
    Iff,
    Implies,
    Not,
    Or,
    Ref,
    Spec,
    Var,
    evaluate,
)
from gaitopt.synth import CounterStrategy


@st.composite
def small_specs(draw: st.DrawFn) -> Spec:
    """A random GR(1) spec over 2-4 variables (booleans, integers in 0..hi with hi in 1..4).

    Drawn with plain ``draw(st.integers(...))`` choices (not nested strategy objects) so that
    hundreds of examples are cheap to generate and still shrink.
    """
    vars_: list[Var] = []
    for owner, prefix in (("env", "e"), ("sys", "s")):
        for k in range(draw(st.integers(1, 2))):
            if draw(st.booleans()):
                vars_.append(Var(f"{prefix}{k}", owner, "int", 0, draw(st.integers(1, 4))))  # type: ignore[arg-type]
            else:
                vars_.append(Var(f"{prefix}{k}", owner))  # type: ignore[arg-type]

    def pick(items: list) -> object:  # type: ignore[type-arg]
        return items[draw(st.integers(0, len(items) - 1))]

    def ref(pool: list[Var], owners_next: set[str]) -> Ref:
        v = pick(pool)
        assert isinstance(v, Var)
        nxt = v.owner in owners_next and draw(st.booleans())
        return Ref(v.name, nxt)

    def term(ints: list[Var], owners_next: set[str]) -> Expr:
        r = ref(ints, owners_next)
        k = draw(st.integers(0, 4))
        if k == 0:
            return Const(draw(st.integers(0, 4)))
        if k == 1:
            return Arith("+", r, Const(draw(st.integers(0, 2))))
        if k == 2:
            return Arith("-", r, Const(draw(st.integers(0, 2))))
        if k == 3:
            return Arith("%", Arith("+", r, Const(draw(st.integers(0, 3)))),
                         Const(draw(st.integers(1, 3))))
        return r

    def atom(pool: list[Var], owners_next: set[str]) -> Expr:
        bools = [v for v in pool if v.kind == "bool"]
        ints = [v for v in pool if v.kind == "int"]
        k = draw(st.integers(0, 9))
        if k == 0:
            return Const(draw(st.booleans()))
        if ints and (k >= 5 or not bools):
            op = pick(["=", "!=", "<", "<=", ">", ">="])
            return Cmp(op, ref(ints, owners_next), term(ints, owners_next))  # type: ignore[arg-type]
        return ref(bools, owners_next) if bools else Const(True)

    def formula(pool: list[Var], owners_next: set[str], depth: int) -> Expr:
        k = draw(st.integers(0, 5 if depth > 0 else 0))
        if k == 0:
            return atom(pool, owners_next)
        a = formula(pool, owners_next, depth - 1)
        if k == 1:
            return Not(a)
        b = formula(pool, owners_next, depth - 1)
        if k == 2:
            return And((a, b))
        if k == 3:
            return Or((a, b))
        if k == 4:
            return Implies(a, b)
        return Iff(a, b)

    env_pool = [v for v in vars_ if v.owner == "env"]
    clauses: list[Clause] = []
    n = 0
    for kind, pool, nxt in (("env_init", env_pool, set()), ("sys_init", vars_, set()),
                            ("env_safety", vars_, {"env"}), ("sys_safety", vars_, {"env", "sys"}),
                            ("env_liveness", vars_, set()), ("sys_liveness", vars_, set())):
        hi = 1 if kind.endswith("init") else 2
        for _ in range(draw(st.integers(0, hi))):
            n += 1
            clauses.append(Clause(f"C{n}", kind, formula(pool, nxt, 2)))  # type: ignore[arg-type]
    return Spec("gen", tuple(vars_), tuple(clauses))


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
    e0 = d["initial_env"]
    assert all({k: n["state"][k] for k in d["env"]} == e0 for n in init)
    # env_init may read only environment variables here: any system part will do
    assert ok("env_init", e0 | {k: spec.var(k).values[0] for k in d["sys"]})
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


