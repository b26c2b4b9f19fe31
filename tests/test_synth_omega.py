"""gaitopt's BDD GR(1) solver against omega 0.4.0 (an independent implementation).

Same verdict, same winning initial states and the same whole winning region (compared as
explicit sets of valuations, no BDD shared) on every shipped spec and on hypothesis-generated
small specs with boolean and integer variables (integer ranges that are not powers of two, so
that out-of-domain bit patterns matter). The default run checks 250 generated specs (cudd) to
keep the default suite short; the slow run (``-m slow``) checks 1000 more with cudd and 3000
with the autoref backend.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gaitopt.spec import load, spec_names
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
)
from gaitopt.synth import synthesize
from gaitopt.synth.omega_oracle import gaitopt_states, omega_solve


def _compare(spec: Spec, backend: str = "cudd") -> bool:
    res = synthesize(spec, backend=backend, strategy=False, core=False, counterstrategy=True)
    om = omega_solve(spec, winning_region=True)
    assert res.realizable == om.realizable, spec
    game, W = res.game, res.solution.Z
    assert gaitopt_states(game, game.winning_init(W)) == om.win_init
    assert gaitopt_states(game, W) == om.winning
    if not res.realizable:
        # the environment's fixpoint is exactly the complement of the system's
        assert res.counterstrategy is not None and res.counterstrategy.complete
    return res.realizable


@pytest.mark.parametrize("name", spec_names())
def test_shipped_specs_match_omega(name: str) -> None:
    _compare(load(name))


def test_planner2_n16_and_m4_match_omega() -> None:
    assert _compare(load("gait_planner_2", {"N": 16}))
    assert _compare(load("gait_planner_1", {"M": 4}))


def test_planner2_n64_verdict_and_initial_states_match_omega() -> None:
    # omega's parser needs a raised recursion limit at N = 64 (omega_solve raises it)
    spec = load("gait_planner_2", {"N": 64})
    res = synthesize(spec, strategy=False, core=False, counterstrategy=False)
    om = omega_solve(spec)
    assert res.realizable and om.realizable
    assert gaitopt_states(res.game, res.game.winning_init(res.solution.Z)) == om.win_init


# ---------------------------------------------------------------------------- generated specs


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


@settings(max_examples=250, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                 HealthCheck.data_too_large])
@given(small_specs())
def test_generated_specs_match_omega(spec: Spec) -> None:
    _compare(spec)


@pytest.mark.slow
@settings(max_examples=1000, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                 HealthCheck.data_too_large])
@given(small_specs())
def test_generated_specs_match_omega_bulk(spec: Spec) -> None:
    _compare(spec)


@pytest.mark.slow
@settings(max_examples=3000, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                 HealthCheck.data_too_large])
@given(small_specs())
def test_generated_specs_match_omega_deep(spec: Spec) -> None:
    _compare(spec, backend="autoref")


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                 HealthCheck.data_too_large])
@given(small_specs())
def test_generated_specs_both_backends_agree(spec: Spec) -> None:
    a = synthesize(spec, backend="cudd", core=False, counterstrategy=False)
    b = synthesize(spec, backend="autoref", core=False, counterstrategy=False)
    assert a.realizable == b.realizable
    assert gaitopt_states(a.game, a.solution.Z) == gaitopt_states(b.game, b.solution.Z)
    assert a.strategy_states == b.strategy_states
