"""The spec language and the paper's three specs: parsing, expansion, and what the clauses mean.

Reference values are independent: hand-written Python predicates transcribed from the paper's
formulas, compared with the parsed clauses by brute force over every state (pair).
"""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitopt.spec import load, parse, parse_set_args, spec_names
from gaitopt.spec.model import And, Arith, Cmp, Const, Not, Ref, evaluate, refs

PAPER = ("gait_controller", "gait_planner_1", "gait_planner_2")

CON_LABELS = ["I_env", "I_sys", "A1", "A2", "A3", "A4", "P1", "P2", "P3", "X_place", "G_con"]
PLAN_COMMON = ["I_env", "I_sys", "A1", "A2", "A3", "A4", "P1", "P2", "P3", "X_place", "G_con",
               "I_plan", "A5", "GP1", "GP2", "GP3", "GP4", "GP5", "GP6", "X_flag", "GP7"]
LABELS = {
    "gait_controller": CON_LABELS,
    "gait_planner_1": [*PLAN_COMMON, "G_plan1"],
    "gait_planner_2": [*PLAN_COMMON, "GP8", "G_plan2a", "G_plan2b"],
}


def states(spec, names=None):
    """Every valuation of ``names`` (default: all variables) as dicts."""
    vs = [spec.var(n) for n in names] if names else list(spec.vars)
    for combo in itertools.product(*(v.values for v in vs)):
        yield dict(zip([v.name for v in vs], combo, strict=True))


def test_shipped_names():
    assert set(PAPER) <= set(spec_names())


@pytest.mark.parametrize("name", PAPER)
@pytest.mark.parametrize("N", [4, 8, 16, 64])
def test_paper_specs_parse_for_N(name, N):
    spec = load(name, {"N": N})  # every paper spec takes N (the controller ignores it)
    assert spec.labels == LABELS[name]
    assert spec.name == name
    names = [v.name for v in spec.vars]
    assert names[:6] == ["l0", "l1", "l2", "p0", "p1", "p2"]
    assert all(spec.var(f"l{i}").owner == "env" for i in range(3))
    assert all(spec.var(f"p{i}").owner == "sys" for i in range(3))
    if name != "gait_controller":
        assert names[6:] == ["tau_r", "tau_l", "flag", "t"]
        t = spec.var("t")
        assert (t.owner, t.kind, t.lo, t.hi) == ("sys", "int", 0, N - 1)
    assert spec.params["N"] == N
    assert spec.params["M"] == 3
    for c in spec.clauses:
        assert c.loc.line > 0 and c.loc.col > 0 and c.loc.file.endswith(f"{name}.gr1")
        assert c.text.startswith(("asm", "gar")) and c.label in c.text


@pytest.mark.parametrize("M", [3, 4, 5])
def test_fingers_parameter(M):
    spec = load("gait_planner_2", {"M": M, "N": 16})
    assert [v.name for v in spec.env_vars] == [f"l{i}" for i in range(M)]
    assert [v.name for v in spec.sys_vars][:M] == [f"p{i}" for i in range(M)]
    # the initial grasp is fingers 0 and 1 for every M
    init = spec.clause("I_sys").formula
    good = {f"p{i}": i < 2 for i in range(M)}
    assert evaluate(init, good)
    assert not evaluate(init, {**good, f"p{M - 1}": True})


def test_kinds():
    spec = load("gait_planner_2")
    kinds = {c.label: c.kind for c in spec.clauses}
    assert kinds["I_env"] == "env_init" and kinds["I_sys"] == kinds["I_plan"] == "sys_init"
    assert all(kinds[a] == "env_safety" for a in ("A1", "A2", "A3", "A4", "A5"))
    assert all(kinds[f"GP{k}"] == "sys_safety" for k in range(1, 9))
    assert kinds["G_plan2a"] == kinds["G_plan2b"] == "sys_liveness"
    # GP8 and the goals name the paper's sectors 4, 1, 3 at N = 8
    assert evaluate(spec.clause("G_plan2a").formula, {"t": 1})
    assert evaluate(spec.clause("G_plan2b").formula, {"t": 3})
    assert not evaluate(spec.clause("GP8").formula, {}, {"t": 4})
    assert evaluate(spec.clause("GP8").formula, {}, {"t": 3})


# ----------------------------------------------------------------------------- semantics
# Independent transcriptions of the paper's formulas (M = 3), checked over all state pairs.


def _l_some(s):
    return s["l0"] or s["l1"] or s["l2"]


PAPER_ENV = {
    "A1": lambda s, n: all(not (s[f"p{i}"] and s[f"l{i}"]) or n[f"l{i}"] for i in range(3)),
    "A2": lambda s, n: all(s[f"p{i}"] or not n[f"l{i}"] for i in range(3)),
    "A3": lambda s, n: not (n["l0"] and n["l1"] and n["l2"]),
    "A4": lambda s, n: all(not (_l_some(s) and not s[f"l{i}"]) or not n[f"l{i}"]
                           for i in range(3)),
}


def _grasps_fixed(s):
    """Minimal grasps held under the fixed P3: pairs of fingers in contact."""
    return {(i, j) for i in range(3) for j in range(i + 1, 3) if s[f"p{i}"] and s[f"p{j}"]}


def _grasps_printed(s):
    """Minimal grasps under the printed P3: exactly the two fingers (min_k: !p_k, others on)."""
    on = {i for i in range(3) if s[f"p{i}"]}
    return {tuple(sorted(on))} if len(on) == 2 else set()


def _paper_sys(grasps):
    return {
        "P1": lambda s, n: len(grasps(n)) >= 1,
        "P2": lambda s, n: len(grasps(s)) < 2 or bool(grasps(s) & grasps(n)),
        "P3": lambda s, n: all(not n[f"p{i}"] or any(i in g for g in grasps(n))
                               for i in range(3)),
        "X_place": lambda s, n: not (any(s[f"p{i}"] and not n[f"p{i}"] for i in range(3))
                                     and any(not s[f"p{i}"] and n[f"p{i}"] for i in range(3))),
    }


def test_controller_clauses_match_paper_formulas():
    spec = load("gait_controller")
    pairs = [(s, n) for s in states(spec) for n in states(spec)]
    expected = {**PAPER_ENV, **_paper_sys(_grasps_fixed)}
    for label, pred in expected.items():
        f = spec.clause(label).formula
        bad = [(s, n) for s, n in pairs if bool(evaluate(f, s, n)) != pred(s, n)]
        assert not bad, (label, bad[:1])
    goal = spec.clause("G_con").formula
    assert all(bool(evaluate(goal, s)) == (not _l_some(s)) for s in states(spec))


def test_printed_p3_variant_matches_printed_formulas():
    spec = load("variants/gait_controller_p3_printed")
    pairs = [(s, n) for s in states(spec) for n in states(spec)]
    expected = _paper_sys(_grasps_printed)
    del expected["X_place"]
    assert "X_place" not in spec.labels
    for label, pred in expected.items():
        f = spec.clause(label).formula
        assert all(bool(evaluate(f, s, n)) == pred(s, n) for s, n in pairs), label


def test_initial_state_and_free_manipulation_self_loop():
    """The paper's init satisfies the init clauses; free manipulation p0 p1 !p2 !l may loop."""
    for name in PAPER:
        spec = load(name)
        s = {"l0": False, "l1": False, "l2": False, "p0": True, "p1": True, "p2": False,
             "tau_r": False, "tau_l": False, "flag": False, "t": 0}
        for c in spec.of_kind("env_init") + spec.of_kind("sys_init"):
            assert evaluate(c.formula, s), (name, c.label)
        for c in spec.of_kind("env_safety") + spec.of_kind("sys_safety"):
            assert evaluate(c.formula, s, s), (name, c.label)


def test_figure3_finger_rewind_trace_is_allowed():
    """Figure 3: limit on finger 0, place the auxiliary finger 2, lift finger 0, limit clears."""
    spec = load("gait_controller")
    trace = [
        dict(l0=False, l1=False, l2=False, p0=True, p1=True, p2=False),  # free manipulation
        dict(l0=True, l1=False, l2=False, p0=True, p1=True, p2=True),  # limit; aux placed
        dict(l0=True, l1=False, l2=False, p0=False, p1=True, p2=True),  # finger 0 lifted
        dict(l0=False, l1=False, l2=False, p0=False, p1=True, p2=True),  # limit cleared
    ]
    for s, n in itertools.pairwise(trace):
        for c in spec.of_kind("env_safety") + spec.of_kind("sys_safety"):
            assert evaluate(c.formula, s, n), c.label
    assert evaluate(spec.clause("G_con").formula, trace[-1])
    # swapping fingers in one step is what X_place (gaitopt's clause) forbids
    swap = dict(trace[0], p0=False, p2=True)
    failing = [c.label for c in spec.of_kind("sys_safety")
               if not evaluate(c.formula, trace[0], swap)]
    assert failing == ["X_place"]


def test_planner_sector_dynamics_brute_force():
    """GP1, GP2, GP4 over all sectors at N = 8 against the paper's t_{k+1} / t_{k-1} (mod N)."""
    N = 8
    spec = load("gait_planner_1", {"N": N})
    gp = {k: spec.clause(k).formula for k in ("GP1", "GP2", "GP4")}
    base = {f"{x}{i}": False for x in "lp" for i in range(3)} | {"flag": False}
    for t, t2, tr, tl, lim in itertools.product(range(N), range(N), *[(False, True)] * 3):
        s = {**base, "t": t, "tau_r": tr, "tau_l": tl}
        n = {**base, "t": t2, "tau_r": False, "tau_l": False, "l0": lim}
        ok1 = (not (tr and not lim) or t2 == (t + 1) % N) and \
              (not (tl and not lim) or t2 == (t - 1) % N)
        ok2 = not ((tr or tl) and lim) or t2 == t
        ok4 = (tr or tl) or t2 == t
        assert bool(evaluate(gp["GP1"], s, n)) == ok1
        assert bool(evaluate(gp["GP2"], s, n)) == ok2
        assert bool(evaluate(gp["GP4"], s, n)) == ok4


def test_planner_N256_expands_compactly():
    spec = load("gait_planner_2", {"N": 256})
    assert spec.var("t").hi == 255
    from gaitopt.spec.model import walk

    size = sum(1 for c in spec.clauses for _ in walk(c.formula))
    assert size < 50_000  # linear in N: GP1, GP2, GP4 are conjunctions over k


# ----------------------------------------------------------------------------- language

LANG = """
spec demo
param int K = 3;
param Int(1..10) W = 2;
env boolean[K] a;
sys Int(0..W*2) x;
sys boolean b;
define any_a := exists i in 0..K-1 . a[i];
define pair(i, j) := a[i] & a[j];
//! the note of S1
gar S1: G next(x) = (x + 1) % (W * 2 + 1);
gar S2: G forall k in 0..K-2 . (pair(k, k + 1) -> next(b));
asm E1: GF !any_a;
gar ini I: x = K / 2 & !b;
asm ini J: !a[K - 1];
"""


def test_language_features_expand_to_ground_model():
    spec = parse(LANG, file="demo.gr1")
    assert [v.name for v in spec.vars] == ["a0", "a1", "a2", "x", "b"]
    assert spec.var("x").hi == 4 and spec.params == {"K": 3, "W": 2}
    s1 = spec.clause("S1")
    assert s1.kind == "sys_safety" and s1.note == "the note of S1"
    assert s1.formula == Cmp("=", Ref("x", True),
                             Arith("%", Arith("+", Ref("x"), Const(1)), Const(5)))
    s2 = spec.clause("S2").formula
    assert isinstance(s2, And) and len(s2.args) == 2  # k = 0, 1
    assert refs(s2) == {("a0", False), ("a1", False), ("a2", False), ("b", True)}
    assert spec.clause("E1").kind == "env_liveness"
    # K / 2 folds to 1
    assert spec.clause("I").formula == And((Cmp("=", Ref("x"), Const(1)), Not(Ref("b"))))
    assert spec.clause("J").formula == Not(Ref("a2"))
    spec4 = parse(LANG, params={"K": 4})
    assert [v.name for v in spec4.vars][:4] == ["a0", "a1", "a2", "a3"]
    assert len(spec4.clause("S2").formula.args) == 3  # type: ignore[attr-defined]


def test_constant_folding_and_empty_ranges():
    spec = parse("sys boolean[2] p; gar ini A: p[0] & (forall i in 2..1 . !p[i]);"
                 "gar ini B: exists i in 5..4 . p[0]; gar C: G (1 + 2 * 3 = 7) -> next(p[1]);")
    assert spec.clause("A").formula == Ref("p0")
    assert spec.clause("B").formula == Const(False)
    assert spec.clause("C").formula == Ref("p1", True)


def test_operator_precedence():
    spec = parse("sys boolean a; sys boolean b; sys boolean c;"
                 "gar ini X: a | b & c; gar ini Y: a -> b -> c; gar ini Z: !a & b;")
    cases = list(itertools.product([False, True], repeat=3))
    for a, b, c in cases:
        s = {"a": a, "b": b, "c": c}
        assert evaluate(spec.clause("X").formula, s) == (a or (b and c))
        assert evaluate(spec.clause("Y").formula, s) == ((not a) or ((not b) or c))
        assert evaluate(spec.clause("Z").formula, s) == ((not a) and b)


def test_parse_set_args():
    assert parse_set_args(["M=4", "N = 64"]) == {"M": 4, "N": 64}
    assert parse_set_args(None) == {}


@settings(max_examples=min(25, settings.default.max_examples))
@given(st.sampled_from(PAPER), st.integers(3, 5), st.integers(4, 64))
def test_any_M_N_gives_the_same_clauses_and_consistent_variables(name, M, N):
    spec = load(name, {"M": M, "N": N})
    assert spec.labels == LABELS[name]
    assert [v.name for v in spec.env_vars] == [f"l{i}" for i in range(M)]
    if name != "gait_controller":
        assert spec.var("t").hi == N - 1
        assert spec.params["T_BAN" if name == "gait_planner_2" else "GOAL"] in range(N)
    # the initial state of the paper satisfies both init clauses for every M
    s = {f"l{i}": False for i in range(M)} | {f"p{i}": i < 2 for i in range(M)} | {
        "t": 0, "flag": False, "tau_r": False, "tau_l": False}
    assert all(evaluate(c.formula, s) for c in spec.of_kind("env_init") + spec.of_kind(
        "sys_init"))
    # ... and free manipulation may continue forever (self-loop keeps every safety clause)
    assert all(evaluate(c.formula, s, s) for c in spec.of_kind("env_safety") + spec.of_kind(
        "sys_safety"))


@pytest.mark.parametrize("params", [None, {"M": 4, "N": 16}])
def test_clauses_copied_between_the_spec_files_stay_identical(params):
    """The spec language has no include, so the planners repeat the controller's clauses (and
    planner 2 repeats planner 1's): an edit to one copy only would silently split them."""
    con = load("gait_controller", params)
    p1, p2 = load("gait_planner_1", params), load("gait_planner_2", params)
    for other in (p1, p2):
        for c in con.clauses:
            if c.kind.endswith("_liveness"):
                continue  # each spec has its own goals
            o = other.clause(c.label)
            assert (o.kind, o.formula, o.text, o.note) == (c.kind, c.formula, c.text, c.note), \
                (other.name, c.label)
    for c in p1.clauses:
        if c.label != "G_plan1":
            o = p2.clause(c.label)
            assert (o.kind, o.formula, o.text, o.note) == (c.kind, c.formula, c.text, c.note)
