"""Spec interchange by meaning: gaitopt's own language round-trips through structuredslugs,
slugsin and gr1c's .spc with the same synthesis verdict and the same winning states; goals
over transitions; format detection; the hand-written specs in the other tools' styles
(``tests/test_spec_formats_data/``) get the omega oracle's verdict for their equivalent
written by hand in gaitopt's language."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from gaitopt.errors import SourceError
from gaitopt.spec import detect_format, load, parse, read_text
from gaitopt.spec.interchange import read_structuredslugs, to_slugsin, to_spc, to_structuredslugs
from gaitopt.spec.model import Spec
from gaitopt.spec.spc import read_spc
from gaitopt.synth import synthesize
from gaitopt.synth.encode import Encoding
from gaitopt.synth.omega_oracle import omega_solve
from gaitopt.synth.solver import Game, solve

DATA = Path(__file__).parent / "test_spec_formats_data"


def winning(spec: Spec) -> tuple[bool, set[tuple[object, ...]], set[tuple[object, ...]]]:
    """gaitopt's verdict, winning region and winning initial states, as value tuples over the
    spec's own variables (in ``spec.vars`` order; auxiliary variables projected out)."""
    enc = Encoding.build(spec)
    game = Game.from_encoding(enc)
    sol = solve(game, early_stop=False)
    names = [v.name for v in spec.vars]
    bdd = enc.backend.bdd

    def states(u: object) -> set[tuple[object, ...]]:
        out = set()
        for bits in bdd.pick_iter(u & enc.dom, care_vars=enc.env_cur + enc.sys_cur):
            vals = enc.decode(bits, enc.spec.vars)
            out.add(tuple(vals[n] for n in names))
        return out

    return sol.realizable, states(sol.Z), states(game.winning_init(sol.Z))


# ----------------------------------------------------------------------------- grammar-derived
# Text of gaitopt's language, generated production by production from gaitopt/spec/grammar.lark
# (the expression levels iff / imp / or / and / unary / cmp / sum / product / atom), over a
# fixed set of declarations, for each clause kind with the next() placement GR(1) allows.

DECLS = """spec h
env boolean e0; env boolean e1; env Int(0..3) n;
sys boolean s0; sys boolean s1; sys Int(0..2) k;
"""
BOOLS = {"env": ["e0", "e1"], "sys": ["s0", "s1"]}
INTS = {"env": [("n", 3)], "sys": [("k", 2)]}


def _int_expr(owners: list[str], depth: int) -> st.SearchStrategy[str]:
    names = [n for o in owners for n, _ in INTS[o]]
    atom = st.one_of(st.sampled_from(names), st.integers(0, 3).map(str))
    if depth <= 0:
        return atom
    sub = _int_expr(owners, depth - 1)
    return st.one_of(
        atom,
        st.tuples(sub, st.sampled_from(["+", "-", "*"]), sub).map(
            lambda t: f"({t[0]} {t[1]} {t[2]})"),
        st.tuples(sub, st.integers(2, 3)).map(lambda t: f"({t[0]} % {t[1]})"),
    )


def _cmp(owners: list[str]) -> st.SearchStrategy[str]:
    # a variable against a constant stays inside the variable's domain (else a type error)
    var_const = st.sampled_from([(n, hi) for o in owners for n, hi in INTS[o]]).flatmap(
        lambda v: st.tuples(st.just(v[0]), st.sampled_from(["=", "!=", "<", "<=", ">", ">="]),
                            st.integers(0, v[1])).map(lambda t: f"{t[0]} {t[1]} {t[2]}"))
    general = st.tuples(_int_expr(owners, 1), st.sampled_from(["=", "!=", "<", "<=", ">", ">="]),
                        _int_expr(owners, 1)).map(lambda t: f"({t[0]}) {t[1]} ({t[2]})")
    return st.one_of(var_const, general)


def _state_formula(owners: list[str]) -> st.SearchStrategy[str]:
    leaf = st.one_of(st.sampled_from([b for o in owners for b in BOOLS[o]]),
                     st.sampled_from(["true", "false"]), _cmp(owners))
    return st.recursive(leaf, lambda sub: st.one_of(
        sub.map(lambda a: f"!({a})"),
        st.tuples(sub, st.sampled_from(["&", "|", "->", "<->"]), sub).map(
            lambda t: f"({t[0]} {t[1]} {t[2]})"),
        st.tuples(sub, sub).map(lambda t: f"(({t[0]}) = ({t[1]}))"),
    ), max_leaves=5)


def _formula(cur: list[str], nxt: list[str]) -> st.SearchStrategy[str]:
    """A formula over the current values of ``cur``'s variables and next values of ``nxt``'s."""
    parts = [_state_formula(cur)]
    if nxt:
        parts.append(_state_formula(nxt).map(lambda f: f"next({f})"))
    leaf = st.one_of(*parts)
    return st.recursive(leaf, lambda sub: st.one_of(
        sub.map(lambda a: f"!({a})"),
        st.tuples(sub, st.sampled_from(["&", "|", "->", "<->"]), sub).map(
            lambda t: f"({t[0]} {t[1]} {t[2]})"),
    ), max_leaves=4)


KIND_TEXT = {  # clause head and what its formula may read: (current owners, next owners)
    "env_init": ("asm ini {l}: {f};", ["env"], []),
    "sys_init": ("gar ini {l}: {f};", ["env", "sys"], []),
    "env_safety": ("asm {l}: G ({f});", ["env", "sys"], ["env"]),
    "sys_safety": ("gar {l}: G ({f});", ["env", "sys"], ["env", "sys"]),
    "env_liveness": ("asm {l}: GF ({f});", ["env", "sys"], ["env", "sys"]),
    "sys_liveness": ("gar {l}: GF ({f});", ["env", "sys"], ["env", "sys"]),
}


@st.composite
def native_text(draw: st.DrawFn, goals_over_transitions: bool = True) -> str:
    kinds = draw(st.lists(st.sampled_from(sorted(KIND_TEXT)), min_size=1, max_size=6))
    lines = [DECLS]
    for i, kind in enumerate(kinds):
        head, cur, nxt = KIND_TEXT[kind]
        if kind.endswith("_liveness") and not goals_over_transitions:
            nxt = []
        lines.append(head.format(l=f"C{i}", f=draw(_formula(cur, nxt))))
    return "\n".join(lines) + "\n"


def _parse_generated(text: str) -> Spec:
    """The generated text as a spec; texts where folding puts a constant outside a variable's
    domain (``n = (0 - 1)``, a type error of the language) are not examples."""
    try:
        return parse(text, file="h.gr1")
    except SourceError as exc:
        assume("out of range" not in exc.message)
        raise


def _same_game(a: Spec, b: Spec) -> None:
    assert [v.name for v in a.vars] == [v.name for v in b.vars]
    ra, wa, ia = winning(a)
    rb, wb, ib = winning(b)
    assert ra == rb
    assert wa == wb  # the winning region, state by state
    assert ia == ib


@settings(max_examples=25)
@given(native_text())
def test_native_to_structuredslugs_and_back_is_the_same_game(text):
    spec = _parse_generated(text)
    back = read_structuredslugs(to_structuredslugs(spec), file="h.structuredslugs")
    assert [c.label for c in back.clauses] == [c.label for c in spec.clauses]
    _same_game(spec, back)


@settings(max_examples=25)
@given(native_text())
def test_native_to_spc_and_back_is_the_same_game(text):
    spec = _parse_generated(text)
    back = read_spc(to_spc(spec), file="h.spc")
    # goals over transitions come back reduced (one more system variable each): compare the
    # game on the spec's own variables
    extra = [v.name for v in back.vars if v.name not in {u.name for u in spec.vars}]
    assert len(extra) == sum(1 for c in spec.clauses if c.kind.endswith("_liveness")
                             and any(r.next for r in _refs(c.formula)))
    ra, wa, ia = winning(spec)
    rb, wb, ib = winning(back)
    k = len(spec.vars)
    assert ra == rb
    assert wa == {s[:k] for s in wb}
    assert ia == {s[:k] for s in ib}


@settings(max_examples=15)
@given(native_text())
def test_native_to_slugsin_and_back_is_the_same_game(text):
    spec = _parse_generated(text)
    back = read_structuredslugs(to_slugsin(spec), file="h.slugsin")
    _same_game(spec, back)


def _refs(e):
    from gaitopt.spec.model import Ref, walk
    return [n for n in walk(e) if isinstance(n, Ref)]


# ----------------------------------------------------------------------------- transition goals

GOAL_TEXT = """
env boolean a; sys boolean b;
asm A1: GF (a & next(!a));
gar S: G (next(b) -> a);
gar G1: GF (a & next(b));
gar G2: GF (!b & next(b));
"""
# the same game written by hand with the auxiliary variables (the oracle's input)
GOAL_BY_HAND = """
env boolean a; sys boolean b; sys boolean x1; sys boolean x2; sys boolean xa;
gar S: G (next(b) -> a);
gar D1: G (next(x1) <-> (a & next(b)));
gar D2: G (next(x2) <-> (!b & next(b)));
gar DA: G (next(xa) <-> (a & next(!a)));
asm A1: GF xa;
gar G1: GF x1;
gar G2: GF x2;
"""


def test_goal_over_transitions_matches_the_hand_reduction_under_omega():
    spec = parse(GOAL_TEXT)
    by_hand = parse(GOAL_BY_HAND)
    om = omega_solve(by_hand, winning_region=True)
    real, win, _ = winning(spec)
    assert real == om.realizable is True
    assert om.winning is not None
    assert win == {s[:2] for s in om.winning}


def test_strategy_file_speaks_only_of_the_users_variables(tmp_path):
    from gaitopt_verify.checker import check_strategy

    spec = parse(GOAL_TEXT)
    res = synthesize(spec)
    assert res.realizable and res.strategy is not None
    data = res.strategy.to_json()
    assert data["sys"] == ["b"] and data["env"] == ["a"]
    assert all(set(n["state"]) == {"a", "b"} for n in data["nodes"])
    assert set(data["transition_goals"]) == {"A1", "G1", "G2"}
    assert "auxiliary" in data["note"]
    assert check_strategy(data, spec).ok
    # the checker evaluates goals on steps: a goal no step of this strategy meets is refuted
    worse = parse(GOAL_TEXT + "gar G3: GF (b & next(b));\n")
    bad = check_strategy(data, worse)
    assert not bad.ok and bad.clause == "G3" and bad.counterexample["cycle"]


def test_omega_oracle_refuses_goals_over_transitions():
    from gaitopt.errors import GaitoptError

    with pytest.raises(GaitoptError, match="over transitions"):
        omega_solve(parse(GOAL_TEXT))


def test_unrealizable_goal_over_transitions_has_a_core_of_user_clauses():
    spec = parse("env boolean a; sys boolean b;\ngar S: G (next(b) -> next(a));\n"
                 "gar G1: GF (!a & next(b));\ngar I: !b;\n")
    res = synthesize(spec)
    assert not res.realizable
    # G1 alone is already unrealizable (the environment may keep a for ever)
    assert [c.label for c in res.core or []] == ["G1"]
    assert res.counterstrategy is not None
    assert all(set(n.state) == {"a", "b"} for n in res.counterstrategy.nodes)


# ----------------------------------------------------------------------------- hand-written

CASES = sorted(p for p in DATA.iterdir() if p.suffix in (".structuredslugs", ".slugsin", ".spc"))


def test_there_are_at_least_twenty_hand_written_specs():
    assert len(CASES) >= 20
    assert {p.suffix for p in CASES} == {".structuredslugs", ".slugsin", ".spc"}


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.name)
def test_hand_written_spec_gets_the_oracles_verdict(path):
    spec = load(str(path))
    by_hand = load(str(path.with_suffix(".gr1")))
    expect = json.loads(path.with_suffix(".json").read_text())
    om = omega_solve(by_hand, winning_region=True)
    real, win, init = winning(spec)
    assert om.realizable == expect["realizable"]  # the recorded verdict is the oracle's
    assert real == om.realizable
    # same game: the oracle's winning states, on the foreign file's own variables
    names = [v.name for v in by_hand.vars]
    pos = [names.index(v.name) for v in spec.vars]
    assert om.winning is not None
    assert win == {tuple(s[i] for i in pos) for s in om.winning}
    assert init == {tuple(s[i] for i in pos) for s in om.win_init}


# ----------------------------------------------------------------------------- detection, CLI

def test_format_detection_by_content():
    assert detect_format("# c\n[INPUT]\na\n", "x.txt") == "structuredslugs"
    assert detect_format("[INPUT]\na\n", "x.slugsin") == "slugsin"
    assert detect_format("# c\nENV: a;\nSYS: b;\n", "x.gr1") == "spc"
    assert detect_format("// c\nenv boolean a;\n", "x.structuredslugs") == "gr1"
    assert detect_format("", "x.spc") == "spc"
    spec = read_text("[INPUT]\na\n[OUTPUT]\nb\n[SYS_TRANS]\nb' <-> a'\n", "odd.ext")
    assert [v.name for v in spec.vars] == ["a", "b"]


def _cli(*argv: str) -> int:
    from gaitopt.cli import main

    return main(list(argv))


@pytest.mark.parametrize("fmt", ["structuredslugs", "slugsin", "spc"])
def test_synth_and_verify_on_each_format(tmp_path, capsys, fmt):
    src = DATA / {"structuredslugs": "s01_counter_ints.structuredslugs",
                  "slugsin": "b01_memory_cells.slugsin",
                  "spc": "c01_gr1c_example.spc"}[fmt]
    odd = tmp_path / "spec.txt"  # an unusual extension: the content decides
    odd.write_text(src.read_text())
    out = tmp_path / "strategy.json"
    expect = json.loads(src.with_suffix(".json").read_text())["realizable"]
    rc = _cli("synth", str(odd), "--out", str(out))
    assert rc == (0 if expect else 3)
    if expect:
        assert _cli("verify", str(out), str(odd)) == 0
        assert _cli("verify", str(out), str(odd), "--from", fmt) == 0
    capsys.readouterr()


def test_cli_synth_and_verify_native_goal_over_transitions(tmp_path, capsys):
    spec = tmp_path / "g.gr1"
    spec.write_text(GOAL_TEXT)
    out = tmp_path / "g.json"
    assert _cli("synth", str(spec), "--out", str(out)) == 0
    data = json.loads(out.read_text())
    assert "transition_goals" in data and data["sys"] == ["b"]
    assert _cli("verify", str(out), str(spec)) == 0
    capsys.readouterr()


@pytest.mark.parametrize(("text", "fmt", "line", "words"), [
    ("module Foo\nenv boolean a;\n", None, 1, "not a spec format gaitopt reads: 'module'"),
    ("INFO {\n TITLE: x\n}\n", None, 1, "'INFO'"),
    ("[INPUT]\na\n[OBSERVABLE_INPUT]\nb\n", None, 3, "unknown section '[OBSERVABLE_INPUT]'"),
    ("[INPUT]\na\n[SYS_TRANS]\na U a\n", None, 4, "temporal operator U"),
    ("[INPUT]\na\n[SYS_TRANS]\n| a\n", None, 4, "nor is it a prefix-notation line"),
    ("[INPUT]\nx@0.0.5\nx@2\n[SYS_TRANS]\n1\n", None, 5, "lacks the declaration of its bit x@1"),
    ("ENV: a;\nSYS: b;\nSYSTRANS: [](b' -> c);\n", None, 3, "undeclared variable c"),
    ("ENV: a;\nSYSGOAL: [](a);\n", None, 2, "syntax error"),
    ("ENV: a;\nFOO: a;\n", None, 2, "unknown section FOO:"),
    ("ENV: a [1,3];\n", None, 1, "lower bound must be 0"),
    ("ENV: a;\nSYSGOAL: []<>(a & <>a);\n", None, 2, "<> (eventually) inside a formula"),
    ("env boolean a;\n", "spc", 1, "syntax error"),
])
def test_unreadable_input_fails_in_one_line(tmp_path, capsys, text, fmt, line, words):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(SourceError) as info:
        load(str(path), None, fmt)
    assert info.value.file == str(path) and info.value.line == line
    assert words in str(info.value) and "\n" not in str(info.value)
    argv = ["synth", str(path)] + (["--from", fmt] if fmt else [])
    assert _cli(*argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"{path}:{line}:" in err


def test_monitor_sees_a_goal_over_transitions_at_the_step_that_meets_it():
    from gaitopt_verify.monitor import Monitor

    mon = Monitor(parse(GOAL_TEXT))
    trace = [{"a": True, "b": False}, {"a": True, "b": True}, {"a": False, "b": False}]
    for k, state in enumerate(trace):
        assert mon.step(state, float(k)) is None
    live = mon.liveness()
    assert live["G1"]["last_seen"] == 1  # a & next(b) holds on the step 0 -> 1
    assert live["G2"]["last_seen"] == 1  # !b & next(b) too
    assert live["A1"]["last_seen"] == 2  # a & next(!a) on the step 1 -> 2


def test_spec_without_environment_variables_synthesizes_quietly(caplog):
    # slugs' examples often leave [INPUT] empty; strategy extraction then cofactors by an empty
    # environment assignment, which dd used to log as "Call to BDD.let with no effect"
    spec = read_text("[INPUT]\n\n[OUTPUT]\nx:0...3\n\n[SYS_LIVENESS]\nx' = 3 | x = 0\n",
                     "noenv.structuredslugs")
    with caplog.at_level("WARNING"):
        res = synthesize(spec)
    assert res.realizable and res.strategy is not None
    assert not [r for r in caplog.records if "BDD.let" in r.getMessage()]


def test_unrealizable_spec_without_environment_variables_quietly(caplog):
    spec = read_text("[OUTPUT]\nx:0...3\n\n[SYS_TRANS]\nx' = x\n\n[SYS_INIT]\nx = 0\n\n"
                     "[SYS_LIVENESS]\nx = 3\n", "noenv.structuredslugs")
    with caplog.at_level("WARNING"):
        res = synthesize(spec)
    assert not res.realizable and res.counterstrategy is not None
    assert not [r for r in caplog.records if "BDD.let" in r.getMessage()]


def test_long_prefix_conjunction_reads_flat_and_deep_nesting_is_refused():
    # slugs' compiler writes a conjunction of n operands n levels deep (& & & a b c d)
    n = 5000
    line = "& " * (n - 1) + " ".join(["b'"] * n)
    spec = read_text(f"[INPUT]\na\n[OUTPUT]\nb\n[SYS_TRANS]\n{line}\n", "long.slugsin")
    f = spec.clauses[0].formula
    assert type(f).__name__ == "And" and len(f.args) == n
    assert synthesize(spec, strategy=False, core=False, counterstrategy=False).realizable
    deep = "| ! " * 400 + "a" + " b'" * 400
    with pytest.raises(SourceError, match="nested more than 300 levels"):
        read_text(f"[INPUT]\na\n[OUTPUT]\nb\n[SYS_TRANS]\n{deep}\n", "deep.slugsin")


@pytest.mark.parametrize("name", ["gait_controller", "gait_planner_1", "gait_planner_2"])
def test_paper_specs_through_spc_and_slugsin_are_the_same_game(name):
    spec = load(name)
    for back in (read_spc(to_spc(spec), file=f"{name}.spc"),
                 read_structuredslugs(to_slugsin(spec), file=f"{name}.slugsin")):
        assert (back.name, dict(back.params)) == (spec.name, dict(spec.params))
        labels = [c.label for c in spec.clauses]
        assert [c.label for c in back.clauses][: len(labels)] == labels
        _same_game(spec, back)
