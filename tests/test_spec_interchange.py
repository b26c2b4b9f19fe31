"""Interchange: .structuredslugs round trip (structural equality of ground formulas), formulas the
targets cannot say directly (semantic equality over all states), gr1c .spc output."""

from __future__ import annotations

import itertools
import re

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gaitopt.errors import InputError, SourceError
from gaitopt.spec import load, resolve
from gaitopt.spec.interchange import (
    normalize_bool_cmp,
    read_structuredslugs,
    to_slugsin,
    to_spc,
    to_structuredslugs,
)
from gaitopt.spec.model import (
    CLAUSE_KINDS,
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
from gaitopt.synth.encode import clause_differences

PAPER = ["gait_controller", "gait_planner_1", "gait_planner_2"]


@pytest.mark.parametrize("name", PAPER)
@pytest.mark.parametrize("params", [None, {"N": 4}, {"N": 64}, {"M": 4, "N": 16}])
def test_paper_specs_round_trip(name, params):
    spec = load(name, params)
    text = to_structuredslugs(spec, compact=False)
    back = read_structuredslugs(text, file="rt.structuredslugs")
    assert back == spec  # name, params, variables, labels, kinds, ground formulas
    # and the labels really sit in the file, one before each formula line
    for c in spec.clauses:
        assert f"\n# {c.label}\n" in text
    # the default export folds the planners' case splits into arithmetic: the same game
    short = to_structuredslugs(spec)
    again = read_structuredslugs(short, file="rt.structuredslugs")
    assert (again.name, again.params, again.vars) == (spec.name, spec.params, spec.vars)
    assert clause_differences(spec, again) == []
    for c in spec.clauses:
        assert f"\n# {c.label}\n" in short
    if name != "gait_controller":
        assert "(t' = (t + 1))" in short and "(t' = t)" in short
        assert len(short) < len(text)


def test_compact_export_is_exact_and_its_check_can_fail():
    spec = load("gait_planner_2", {"N": 16})
    text = to_structuredslugs(spec)
    # GP1's successor off by one: the same shape, another game
    wrong = text.replace("(t' = (t + 1))", "(t' = (t + 2))", 1)
    assert wrong != text
    assert clause_differences(spec, read_structuredslugs(wrong)) == ["GP1"]
    # slugs has + but no % or -: the wrap-arounds (t = 15 -> t' = 0 to the right, t = 0 ->
    # t' = 15 to the left) are written with + only
    assert "((t < 15) -> (t' = (t + 1))) & ((t >= 15) -> ((t' + 15) = t))" in text
    assert "((t < 1) -> (t' = (t + 15))) & ((t >= 1) -> ((t' + 1) = t))" in text
    assert all("%" not in line for line in text.splitlines() if not line.startswith("#"))


def test_reads_plain_structuredslugs():
    text = """# an LTLMoP-style file
[INPUT]
r
x:0...3

[OUTPUT]
g
y:1...4

[ENV_INIT]
!r

[SYS_INIT]
# I_sys
!g & y = 1

[ENV_TRANS]
x' = x | x' = x + 1

[SYS_TRANS]
# S1
r' -> g'
(y' = x' + 1)

[SYS_LIVENESS]
# goal
g
"""
    spec = read_structuredslugs(text, file="demo.structuredslugs")
    assert spec.name == "demo"
    assert [(v.name, v.owner, v.kind, v.lo, v.hi) for v in spec.vars] == [
        ("r", "env", "bool", 0, 1), ("x", "env", "int", 0, 3),
        ("g", "sys", "bool", 0, 1), ("y", "sys", "int", 1, 4)]
    assert spec.labels == ["ENV_INIT_1", "I_sys", "ENV_TRANS_1", "S1", "SYS_TRANS_1", "goal"]
    assert spec.clause("S1").formula == Implies(Ref("r", True), Ref("g", True))
    assert spec.clause("S1").loc.line == 22
    env = spec.clause("ENV_TRANS_1").formula
    assert env == Or((Cmp("=", Ref("x", True), Ref("x")),
                      Cmp("=", Ref("x", True), Arith("+", Ref("x"), Const(1)))))
    assert spec.clause("goal").kind == "sys_liveness"


@pytest.mark.parametrize(("text", "line", "words"), [
    ("[INPUT]\na\n[ENV_TRANS]\nb'\n", 4, "undeclared name b"),
    ("[INPUT]\na\n[OUTPUT]\nb\n[ENV_TRANS]\n# E\nb'\n", 7, "system's next value next(b)"),
    ("[INPUT]\na\n[ENV_INIT]\na'\n", 4, "initial condition"),
    ("[INPUT]\na\n[SYS_LIVENESS]\n(a &\n", 4, "syntax error"),
    ("[INPUT]\nx:0...3\n[ENV_INIT]\nx = 9\n", 4, "value 9 out of range 0..3"),
    ("[INPUT]\na\n[BOGUS]\n", 3, "unknown section"),
    ("a\n", 1, "before the first [SECTION]"),
    ("[INPUT]\na\n[ENV_INIT]\n" + "a & " * 70_000 + "a\n", 4, "formula line too long"),
    ("[INPUT]\na\n[ENV_INIT]\n" + "!" * 200 + "a\n", 4, "nested too deeply"),
])
def test_structuredslugs_errors(text, line, words):
    with pytest.raises(SourceError) as info:
        read_structuredslugs(text, file="e.structuredslugs")
    assert info.value.file == "e.structuredslugs" and info.value.line == line
    assert words in str(info.value)


# ----------------------------------------------------------------------------- hypothesis

ENV = [Var("e0", "env"), Var("e1", "env"), Var("n", "env", "int", 0, 3)]
SYS = [Var("s0", "sys"), Var("s1", "sys"), Var("k", "sys", "int", 0, 2)]
VARS = {v.name: v for v in ENV + SYS}


def _leaves(kind, *, arith_ops=("+",)):
    """Atomic formulas allowed in a clause of ``kind``."""
    cur_ok = [v for v in ENV + SYS if kind != "env_init" or v.owner == "env"]
    nxt_ok = [] if kind.endswith(("_init", "_liveness")) else \
        [v for v in ENV + SYS if kind == "sys_safety" or v.owner == "env"]
    refs = [Ref(v.name) for v in cur_ok] + [Ref(v.name, True) for v in nxt_ok]
    bools = [r for r in refs if VARS[r.name].kind == "bool"]
    ints = [r for r in refs if VARS[r.name].kind == "int"]
    int_term = st.one_of(
        st.sampled_from(ints),
        st.builds(lambda r, op, c: Arith(op, r, Const(c)), st.sampled_from(ints),
                  st.sampled_from(arith_ops), st.integers(1, 3)),
    )
    cmp = st.builds(lambda op, a, b: Cmp(op, a, b),
                    st.sampled_from(["=", "!=", "<", "<=", ">", ">="]),
                    int_term, st.one_of(st.integers(0, 2).map(Const), st.sampled_from(ints)))
    return st.one_of(st.sampled_from(bools), cmp, st.sampled_from([Const(True), Const(False)]))


def _formula(kind, **kw):
    return st.recursive(
        _leaves(kind, **kw),
        lambda sub: st.one_of(
            sub.map(Not),
            st.lists(sub, min_size=2, max_size=3).map(lambda xs: And(tuple(xs))),
            st.lists(sub, min_size=2, max_size=3).map(lambda xs: Or(tuple(xs))),
            st.builds(Implies, sub, sub),
            st.builds(Iff, sub, sub),
        ),
        max_leaves=8,
    )


_FORMULAS = {ops: {kind: _formula(kind, arith_ops=ops) for kind in CLAUSE_KINDS}
             for ops in (("+",), ("+", "-", "*", "%"))}


@st.composite
def specs(draw, arith_ops=("+",)):
    kinds = draw(st.lists(st.sampled_from(CLAUSE_KINDS), min_size=1, max_size=6))
    clauses = tuple(Clause(f"C{i}", kind, draw(_FORMULAS[arith_ops][kind]))
                    for i, kind in enumerate(kinds))
    return Spec("h", tuple(ENV + SYS), clauses, {"P": draw(st.integers(0, 9))})


@given(specs())
def test_round_trip_generated_specs_structurally(spec):
    back = read_structuredslugs(to_structuredslugs(spec, compact=False), file="h.structuredslugs")
    assert back == spec
    assert clause_differences(spec, read_structuredslugs(to_structuredslugs(spec))) == []


def _all_pairs():
    names = [v.name for v in ENV + SYS]
    domains = [v.values for v in ENV + SYS]
    vals = [dict(zip(names, c, strict=True)) for c in itertools.product(*domains)]
    rng = __import__("random").Random(7)  # a fixed sample of next states keeps this fast
    for s in vals:
        for n in rng.sample(vals, 3):
            yield s, n


PAIRS = list(_all_pairs())


def _same_semantics(a, b):
    for ca, cb in zip(a.clauses, b.clauses, strict=True):
        assert (ca.label, ca.kind) == (cb.label, cb.kind)
        for s, n in PAIRS:
            assert bool(evaluate(ca.formula, s, n)) == bool(evaluate(cb.formula, s, n)), ca.label


@given(specs(arith_ops=("+", "-", "*", "%")))
def test_round_trip_with_rewritten_arithmetic_is_semantically_equal(spec):
    # slugs has no '-', '*' or '%': those comparisons are rewritten over the finite domains
    back = read_structuredslugs(to_structuredslugs(spec), file="h.structuredslugs")
    _same_semantics(spec, back)


def test_boolean_equality_round_trips_as_iff():
    spec = Spec("b", tuple(ENV + SYS), (Clause("C", "sys_safety",
                                                Cmp("!=", Ref("s0", True), Ref("e1"))),))
    back = read_structuredslugs(to_structuredslugs(spec))
    assert back.clause("C").formula == Not(Iff(Ref("s0", True), Ref("e1")))
    assert normalize_bool_cmp(spec.clause("C").formula, VARS) == back.clause("C").formula


# ----------------------------------------------------------------------------- gr1c


def _spc_sections(text):
    body = "\n".join(line.split("#", 1)[0] for line in text.splitlines())
    return {m.group(1): m.group(2).strip()
            for m in re.finditer(r"\b([A-Z]+):(.*?);", body, flags=re.S)}


_SPC_KINDS = {"ENVINIT": "env_init", "SYSINIT": "sys_init", "ENVTRANS": "env_safety",
              "SYSTRANS": "sys_safety", "ENVGOAL": "env_liveness", "SYSGOAL": "sys_liveness"}
_SLUGS_OF = {"env_init": "ENV_INIT", "sys_init": "SYS_INIT", "env_safety": "ENV_TRANS",
             "sys_safety": "SYS_TRANS", "env_liveness": "ENV_LIVENESS",
             "sys_liveness": "SYS_LIVENESS"}


def _spc_back(spec, text):
    """Each gr1c section of ``text`` as clauses, read with the slugs formula reader (gr1c's
    operators are a subset of slugs'): ``{kind: [formula, ...]}``."""
    sec = _spc_sections(text)

    def decl(vs):
        return "\n".join(v.name if v.kind == "bool" else f"{v.name}:{v.lo}...{v.hi}" for v in vs)

    out = {}
    for key, kind in _SPC_KINDS.items():
        body = sec[key].replace("[]<>", "").replace("[]", "")
        body = body.replace("True", "TRUE").replace("False", "FALSE")
        goals = [g for g in (" ".join(x.split()) for x in body.split("\n&")) if g] \
            if kind.endswith("_liveness") else [" ".join(body.split()) or "TRUE"]
        got = read_structuredslugs(f"[INPUT]\n{decl(spec.env_vars)}\n[OUTPUT]\n"
                                   f"{decl(spec.sys_vars)}\n[{_SLUGS_OF[kind]}]\n"
                                   + "\n".join(goals))
        out[kind] = [c.formula for c in got.clauses]
    return out


@pytest.mark.parametrize("name", PAPER)
def test_spc_output_says_the_same(name):
    """Each gr1c section evaluates like the conjunction of the clauses it came from."""
    import random

    spec = load(name, {"N": 4})
    text = to_spc(spec)
    sec = _spc_sections(text)
    assert sec["ENV"].split() == [v.name for v in spec.env_vars]
    if name != "gait_controller":
        assert sec["SYS"].endswith("t [0,3]")
    for c in spec.clauses:
        assert f"# {c.label}" in text
    back = _spc_back(spec, text)
    rng = random.Random(3)
    for _ in range(300):
        s = {v.name: rng.choice(v.values) for v in spec.vars}
        n = {v.name: rng.choice(v.values) for v in spec.vars}
        for kind in CLAUSE_KINDS:
            lhs = all(evaluate(f, s, n) for f in back[kind])
            rhs = all(evaluate(c.formula, s, n) for c in spec.of_kind(kind))
            assert lhs == rhs, kind
    assert len(back["sys_liveness"]) == len(spec.of_kind("sys_liveness"))


@given(specs(arith_ops=("+", "-", "*", "%")))
def test_spc_of_generated_specs_says_the_same(spec):
    back = _spc_back(spec, to_spc(spec))
    for kind in CLAUSE_KINDS:
        if kind.endswith("_liveness"):
            assert len(back[kind]) == len(spec.of_kind(kind))
        for s, n in PAIRS[::4]:
            lhs = all(evaluate(f, s, n) for f in back[kind])
            rhs = all(evaluate(c.formula, s, n) for c in spec.of_kind(kind))
            assert lhs == rhs, kind


def test_spc_lowers_variable_comparisons():
    spec = Spec("v", tuple(ENV + SYS), (Clause("C", "sys_safety",
                                                Cmp("<", Ref("k", True), Ref("n"))),))
    text = to_spc(spec)
    assert "k' = 0" in text and "n = 1" in text and "k' < n" not in text


def test_writers_reject_what_the_format_cannot_hold():
    neg = Spec("x", (Var("z", "sys", "int", -1, 2),), ())
    with pytest.raises(InputError, match="gr1c supports only"):
        to_spc(neg)
    with pytest.raises(InputError, match="non-negative"):
        to_structuredslugs(neg)
    reserved = Spec("x", (Var("X", "sys"),), ())
    with pytest.raises(InputError, match="reserved word"):
        to_structuredslugs(reserved)
    bad = Spec("x", (Var("a", "sys"),), (Clause("C", "env_safety", Ref("a", True)),))
    with pytest.raises(SourceError, match="system's next value"):
        to_structuredslugs(bad)


@pytest.mark.parametrize("name", PAPER)
def test_shipped_structuredslugs_are_up_to_date(name):
    """specs/NAME.structuredslugs (for slugs users) is the export of specs/NAME.gr1; regenerate
    with ``gaitopt spec NAME --to structuredslugs -o specs/NAME.structuredslugs``."""
    path = resolve(name).with_suffix(".structuredslugs")
    assert clause_differences(load(name), load(path)) == []
    assert path.read_text() == to_structuredslugs(load(name)) + "\n"


@pytest.mark.parametrize(("name", "n"), [("gait_planner_1", 8), ("gait_planner_2", 16),
                                         ("gait_planner_2", 13), ("gait_planner_2", 256)])
def test_compact_slugsin_is_the_same_game(name, n):
    spec = load(name, {"N": n})
    text = to_slugsin(spec)
    back = read_structuredslugs(text, file="c.slugsin")
    # slugs' domain constraints (N = 13 only) are extra clauses: compare the spec's own
    rank = {c.label: i for i, c in enumerate(spec.clauses)}
    own = back.with_clauses(sorted((c for c in back.clauses if c.label in rank),
                                   key=lambda c: rank[c.label]))
    assert clause_differences(spec, own) == []
    if n & (n - 1) == 0:  # a power of two: the successor is an adder in slugs' memory cells
        assert " $ " in text
        assert len(text) < len(to_slugsin(spec, compact=False)) / (1 if n < 64 else 10)
    # and the check sees a wrong adder: flip the carry of GP1's right torque
    wrong = text.replace("& t@1 ? 0", "| t@1 ? 0", 1)
    if wrong != text:
        bad = read_structuredslugs(wrong, file="c.slugsin")
        assert "GP1" in clause_differences(spec, bad.with_clauses(
            sorted((c for c in bad.clauses if c.label in rank), key=lambda c: rank[c.label])))
