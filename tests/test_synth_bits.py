"""Integers on the bits: the adder/comparator encoding and the folding of case splits give the
same BDD as the value-map encoding of the clauses as written (an independent construction),
on generated integer formulas and on the paper's planners; strategies synthesized with it
pass the independent checker; bad options are refused by name."""

from __future__ import annotations

import pytest
from gaitopt_verify.checker import check_strategy
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitopt.errors import InputError
from gaitopt.spec import load
from gaitopt.spec.compact import compact_formula
from gaitopt.spec.model import And, Arith, Clause, Cmp, Const, Implies, Ref, Spec, Var
from gaitopt.synth import synthesize
from gaitopt.synth.backend import make_backend
from gaitopt.synth.encode import Encoding, clause_differences
from gaitopt.synth.solver import Game, solve

VARS = (Var("e", "env"), Var("n", "env", "int", 0, 5), Var("s", "sys"),
        Var("k", "sys", "int", 2, 9), Var("m", "sys", "int", -3, 3))
INTS = [("n", 0, 5), ("k", 2, 9), ("m", -3, 3)]


@st.composite
def int_exprs(draw, depth=2):
    if depth == 0 or draw(st.booleans()):
        if draw(st.booleans()):
            return Const(draw(st.integers(-4, 12)))
        name = draw(st.sampled_from([n for n, _, _ in INTS]))
        return Ref(name, draw(st.booleans()))
    op = draw(st.sampled_from(["+", "-", "*", "%"]))
    left = draw(int_exprs(depth - 1))
    right = Const(draw(st.integers(1, 7))) if op == "%" else draw(int_exprs(depth - 1))
    return Arith(op, left, right)


@st.composite
def cmps(draw):
    return Cmp(draw(st.sampled_from(["=", "!=", "<", "<=", ">", ">="])), draw(int_exprs()),
               draw(int_exprs()))


@settings(max_examples=150, deadline=None)
@given(st.lists(cmps(), min_size=1, max_size=4))
def test_bits_equal_value_maps_on_generated_comparisons(formulas):
    spec = Spec("g", VARS, tuple(Clause(f"C{i}", "sys_safety", f)
                                 for i, f in enumerate(formulas)))
    assert clause_differences(spec, spec) == []  # value maps (a) against bits (b)


def test_a_wrong_encoding_is_seen():
    # the reference check can fail: x' = x + 1 against x' = x + 2 on a 0..7 counter
    vs = (Var("x", "sys", "int", 0, 7),)
    one = Spec("a", vs, (Clause("C", "sys_safety", Cmp("=", Ref("x", True),
                                                       Arith("+", Ref("x"), Const(1)))),))
    two = one.with_clauses([Clause("C", "sys_safety", Cmp("=", Ref("x", True),
                                                          Arith("+", Ref("x"), Const(2))))])
    assert clause_differences(one, two) == ["C"]


def _case_split(n: int, d: int, rest: bool = True) -> And:
    """``AND_k ((t = k & g) -> next(t) = (k + d) % n)``, as the planners write GP1."""
    parts = []
    for k in range(n):
        ante = And((Cmp("=", Ref("t"), Const(k)), Ref("g"))) if rest else \
            Cmp("=", Ref("t"), Const(k))
        parts.append(Implies(ante, Cmp("=", Ref("t", True), Const((k + d) % n))))
    return And(tuple(parts))


@pytest.mark.parametrize(("n", "d"), [(8, 1), (8, 7), (8, 0), (13, 1), (13, 12), (5, 3)])
def test_case_splits_fold_into_successor_arithmetic(n, d):
    vs = {"g": Var("g", "sys"), "t": Var("t", "sys", "int", 0, n - 1)}
    folded = compact_formula(_case_split(n, d), vs)
    want = Cmp("=", Ref("t", True), Ref("t")) if d == 0 else Cmp(
        "=", Ref("t", True), Arith("%", Arith("+", Ref("t"), Const(d)), Const(n)))
    assert folded == Implies(Ref("g"), want)
    spec = Spec("c", tuple(vs.values()), (Clause("C", "sys_safety", _case_split(n, d)),))
    assert clause_differences(spec, spec) == []


def test_partial_or_irregular_case_splits_stay_as_written():
    vs = {"g": Var("g", "sys"), "t": Var("t", "sys", "int", 0, 7)}
    missing = And(_case_split(8, 1).args[:-1])  # sector 7 not covered
    assert compact_formula(missing, vs) == missing
    irregular = list(_case_split(8, 1).args)
    irregular[3] = Implies(irregular[3].left, Cmp("=", Ref("t", True), Const(0)))
    odd = And(tuple(irregular))
    assert compact_formula(odd, vs) == odd


@pytest.mark.parametrize("name", ["gait_controller", "gait_planner_1", "gait_planner_2"])
@pytest.mark.parametrize("n", [8, 12, 64])
def test_paper_specs_same_clauses_both_encodings(name, n):
    spec = load(name, None if name == "gait_controller" else {"N": n})
    assert clause_differences(spec, spec) == []


@pytest.mark.parametrize("name", ["gait_planner_1", "gait_planner_2"])
@pytest.mark.parametrize("n", [16, 256])
def test_strategies_with_bits_pass_the_checker(name, n):
    spec = load(name, {"N": n})
    new = synthesize(spec, core=False, counterstrategy=False)
    old = synthesize(spec, core=False, counterstrategy=False, arith="cases", order="declared")
    assert new.realizable and old.realizable
    res = check_strategy(new.strategy.to_json(), spec)
    assert res.ok, (res.clause, res.counterexample)
    # the winning regions agree (same game, whichever encoding): one manager, both encodings
    be = make_backend("cudd")
    za = solve(Game.from_encoding(Encoding.build(spec, be)), early_stop=False)
    zb = solve(Game.from_encoding(Encoding.build(spec, be, arith="cases")), early_stop=False)
    assert za.Z == zb.Z and za.Z != be.bdd.false
    assert len(new.strategy) == len(old.strategy)


def test_unknown_encoding_or_order_is_named():
    spec = load("gait_planner_2", {"N": 8})
    with pytest.raises(InputError, match=r"arith.*unknown integer encoding.*bits, cases"):
        synthesize(spec, arith="onehot")
    with pytest.raises(InputError, match=r"order.*unknown variable order.*ints_first"):
        synthesize(spec, order="random")


def test_ints_first_order_puts_the_integer_bits_on_top():
    enc = Encoding.build(load("gait_planner_2", {"N": 8}))
    bdd = enc.backend.bdd
    top = [bdd.var_at_level(i) for i in range(6)]
    assert top == ["t@2", "t@2'", "t@1", "t@1'", "t@0", "t@0'"]
    enc2 = Encoding.build(load("gait_planner_2", {"N": 8}), order="declared")
    assert enc2.backend.bdd.var_at_level(0) == "l0"


@pytest.mark.parametrize(("name", "n"), [("gait_controller", None), ("gait_planner_1", 16),
                                         ("gait_planner_2", 13), ("gait_planner_2", 64)])
def test_alternating_rings_are_the_plain_rings(name, n):
    """The rings computed without renaming (over current and next bits in turn) are the rings
    of the plain iteration, ring by ring, in both forms; so are the winning region and verdict."""
    enc = Encoding.build(load(name, None if n is None else {"N": n}))
    game = Game.from_encoding(enc)
    a = solve(game, early_stop=False)
    b = solve(game, early_stop=False, alternate=False)
    assert a.realizable and b.realizable and a.Z == b.Z
    assert len(a.rings) == len(b.rings)
    for (ya, xa), (yb, xb) in zip(a.rings, b.rings, strict=True):
        assert len(ya) == len(yb) > 1
        for r in range(len(yb)):
            assert ya[r] == yb[r]
            assert ya.primed(r) == enc.prime(yb[r])
            assert xa[r] == xb[r]


def test_alternation_stays_off_with_environment_goals():
    # an environment goal needs the nu X loops: the plain iteration runs (and agrees)
    from test_synth_solver import wait_game  # the solver tests' game (tests/ is on sys.path)

    spec = wait_game(True)
    enc = Encoding.build(spec)
    game = Game.from_encoding(enc)
    a, b = solve(game, early_stop=False), solve(game, early_stop=False, alternate=False)
    assert a.realizable == b.realizable and a.Z == b.Z
    assert isinstance(a.rings[0][0], list)
