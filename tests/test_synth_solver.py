"""The BDD solver on hand-made games whose answers are known by reasoning.

Pairs of realizable/unrealizable games, the integer domain constraints (out-of-domain bit
patterns must never help either player), input errors, the backend registry, and agreement of
the ``cudd`` and ``autoref`` backends.
"""

from __future__ import annotations

import pytest
from gaitopt_verify.checker import check_strategy

from gaitopt.errors import InputError, UnknownNameError
from gaitopt.spec.model import (
    And,
    Arith,
    Clause,
    Cmp,
    Const,
    Not,
    Or,
    Ref,
    Spec,
    Var,
)
from gaitopt.synth import BACKENDS, synthesize
from gaitopt.synth.encode import Encoding
from gaitopt.synth.omega_oracle import gaitopt_states
from gaitopt.synth.solver import Game, solve


def wait_game(env_fair: bool, n: int = 4) -> Spec:
    """The system copies ``e`` into ``s`` and walks a counter ``x`` mod ``n`` (or waits); its goal
    is ``s & x = 2``. Realizable iff the environment must raise ``e`` infinitely often."""
    vs = (Var("e", "env"), Var("s", "sys"), Var("x", "sys", "int", 0, n - 1))
    cl = [
        Clause("S1", "sys_safety", Cmp("=", Ref("s", True), Ref("e", True))),
        Clause("S2", "sys_safety", Or((
            Cmp("=", Ref("x", True), Ref("x")),
            Cmp("=", Ref("x", True), Arith("%", Arith("+", Ref("x"), Const(1)), Const(n)))))),
        Clause("G1", "sys_liveness", And((Ref("s"), Cmp("=", Ref("x"), Const(2))))),
        Clause("I1", "sys_init", Cmp("=", Ref("x"), Const(0))),
    ]
    if env_fair:
        cl.append(Clause("A1", "env_liveness", Ref("e")))
    return Spec("wait", vs, tuple(cl))


@pytest.mark.parametrize("backend", ["cudd", "autoref"])
@pytest.mark.parametrize("n", [3, 4, 5])
def test_wait_game_pair(backend: str, n: int) -> None:
    good = synthesize(wait_game(True, n), backend=backend)
    bad = synthesize(wait_game(False, n), backend=backend)
    assert good.realizable and not bad.realizable
    assert check_strategy(good.strategy.to_json(), wait_game(True, n)).ok
    # without the fairness assumption both S1 (s follows e) and G1 are needed, S2 and I1 not
    assert [c.label for c in bad.core] == ["S1", "G1"]
    # winning initial states: x = 0, e and s free: 4 valuations
    g = good.game
    assert len(gaitopt_states(g, g.winning_init(good.solution.Z))) == 4


def test_env_domain_excluded_from_env_moves() -> None:
    """``e`` in 0..2 has a fourth bit pattern (3); if the environment could pick it, the
    system's goal ``s`` (``s' <-> e' <= 2``) would fail for ever. Realizable only because the
    pattern is out of the domain."""
    vs = (Var("e", "env", "int", 0, 2), Var("s", "sys"))
    cl = (Clause("S", "sys_safety", Cmp("=", Ref("s", True),
                                         Cmp("<=", Ref("e", True), Const(2)))),
          Clause("G", "sys_liveness", Ref("s")))
    spec = Spec("dom_env", vs, cl)
    res = synthesize(spec)
    assert res.realizable
    assert all(n.state["e"] in (0, 1, 2) for n in res.strategy.nodes)
    assert check_strategy(res.strategy.to_json(), spec).ok


def test_sys_domain_excluded_from_sys_moves() -> None:
    """The system's goal ``x = 3`` is reachable only through the out-of-domain pattern of
    ``x`` in 0..2: unrealizable; with the goal ``x = 2`` realizable."""
    vs = (Var("e", "env"), Var("x", "sys", "int", 0, 2))
    for goal, expected in ((3, False), (2, True)):
        spec = Spec("dom_sys", vs, (Clause("G", "sys_liveness",
                                           Cmp("=", Ref("x"), Const(goal))),))
        assert synthesize(spec).realizable is expected


def test_winning_region_inside_domain() -> None:
    spec = Spec("w", (Var("x", "sys", "int", 0, 4), Var("e", "env", "int", 1, 3)),
                (Clause("S", "sys_safety", Cmp("!=", Ref("x", True), Ref("x"))),))
    res = synthesize(spec)
    states = gaitopt_states(res.game, res.solution.Z)
    assert len(states) == 5 * 3  # every in-domain state wins, nothing else counted
    enc = res.game.enc
    n_bits = len(enc.env_cur + enc.sys_cur)
    assert enc.backend.bdd.count(res.solution.Z, nvars=n_bits) == 15


def test_env_safety_violation_frees_the_system() -> None:
    """Strict realizability: the environment promises ``G !e'``; the system promises
    ``G (e' -> false)`` which it can keep only while the environment keeps its promise."""
    vs = (Var("e", "env"), Var("s", "sys"))
    asm = Clause("A", "env_safety", Not(Ref("e", True)))
    gar = Clause("P", "sys_safety", Not(Ref("e", True)))
    assert synthesize(Spec("strict", vs, (asm, gar))).realizable
    assert not synthesize(Spec("strict", vs, (gar,))).realizable


def test_for_all_env_init_exists_sys_init() -> None:
    """``sys_init: s <-> e`` is satisfiable for each initial ``e`` (realizable); requiring
    ``s & e`` is not (the environment may start with ``e`` false)."""
    vs = (Var("e", "env"), Var("s", "sys"))
    ok = Clause("I", "sys_init", Cmp("=", Ref("s"), Ref("e")))
    bad = Clause("I", "sys_init", And((Ref("s"), Ref("e"))))
    assert synthesize(Spec("i", vs, (ok,))).realizable
    res = synthesize(Spec("i", vs, (bad,)))
    assert not res.realizable
    assert [c.label for c in res.core] == ["I"]
    assert res.counterstrategy is not None
    assert all(n.state["e"] is False for n in res.counterstrategy.nodes if n.initial)


def test_early_stop_gives_the_same_verdict() -> None:
    for fair in (True, False):
        enc = Encoding.build(wait_game(fair))
        g = Game.from_encoding(enc)
        a, b = solve(g, early_stop=True), solve(g, early_stop=False)
        assert a.realizable == b.realizable == fair
        # recycling changes nothing but the work
        c = solve(g, early_stop=False, recycle=False)
        assert c.Z == b.Z


def test_unknown_backend_lists_valid_names() -> None:
    with pytest.raises(UnknownNameError) as err:
        synthesize(wait_game(True), backend="sylvan")
    assert "autoref" in str(err.value) and "cudd" in str(err.value)
    assert BACKENDS.names() == ["autoref", "cudd"]


@pytest.mark.parametrize(
    ("clause", "needle"),
    [
        (Clause("B1", "sys_safety", Ref("nope")), "nope"),
        (Clause("B2", "env_init", Ref("e", True)), "next"),
        (Clause("B3", "env_safety", Ref("s", True)), "next(s)"),
        (Clause("B4", "sys_safety", Cmp("<", Ref("e"), Ref("s"))), "order comparison"),
        (Clause("B5", "sys_safety", Cmp("=", Ref("x"), Ref("s"))), "boolean with an integer"),
        (Clause("B6", "sys_safety", Cmp("=", Arith("%", Ref("x"), Ref("x")), Const(0))),
         "modulo by a divisor that can be zero"),
    ],
)
def test_bad_clauses_raise_input_error_naming_the_clause(clause: Clause, needle: str) -> None:
    vs = (Var("e", "env"), Var("s", "sys"), Var("x", "sys", "int", 0, 3))
    with pytest.raises(InputError) as err:
        synthesize(Spec("bad", vs, (clause,)))
    assert needle in str(err.value)
    assert clause.label in str(err.value)


def test_synthesize_rejects_non_spec() -> None:
    with pytest.raises(InputError, match="spec"):
        synthesize("gait_controller")  # type: ignore[arg-type]
