"""The readings of the paper that gaitopt settles (specs/README.md), checked two ways:

* directly, by evaluating the clauses over every state (pair) with ``model.evaluate``;
* with ``omega`` (an independent GR(1) solver, test dependency) as the realizability oracle for
  realizable/unrealizable spec pairs.
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import pytest

from gaitopt.spec import load
from gaitopt.spec.model import Clause, Cmp, Const, Expr, Ref, evaluate

omega_trl = pytest.importorskip("omega.symbolic.temporal")
omega_gr1 = pytest.importorskip("omega.games.gr1")


def _tla(e: Expr) -> str:
    """A ground formula in omega's TLA+-like syntax."""
    from gaitopt.spec.model import And, Arith, Iff, Implies, Not, Or

    if isinstance(e, Const):
        if isinstance(e.value, bool):
            return "TRUE" if e.value else "FALSE"
        return str(e.value)
    if isinstance(e, Ref):
        return e.name + ("'" if e.next else "")
    if isinstance(e, Not):
        return f"~ ({_tla(e.arg)})"
    if isinstance(e, And):
        return "(" + r" /\ ".join(_tla(a) for a in e.args) + ")"
    if isinstance(e, Or):
        return "(" + r" \/ ".join(_tla(a) for a in e.args) + ")"
    if isinstance(e, Implies):
        return f"(({_tla(e.left)}) => ({_tla(e.right)}))"
    if isinstance(e, Iff):
        return f"(({_tla(e.left)}) <=> ({_tla(e.right)}))"
    if isinstance(e, Cmp):
        return f"({_tla(e.left)} {e.op} {_tla(e.right)})"
    if isinstance(e, Arith):
        return f"({_tla(e.left)} {e.op} {_tla(e.right)})"
    raise TypeError(e)


def realizable(spec, plus_one=False) -> bool:
    """GR(1) realizability by omega: Mealy, for all env init exists sys init."""
    aut = omega_trl.Automaton()
    aut.declare_variables(**{v.name: ("bool" if v.kind == "bool" else (v.lo, v.hi))
                             for v in spec.vars})
    aut.varlist = {"env": [v.name for v in spec.env_vars], "sys": [v.name for v in spec.sys_vars]}
    aut.prime_varlists()

    def conj(kind):
        return r" /\ ".join(f"({_tla(c.formula)})" for c in spec.of_kind(kind)) or "TRUE"

    aut.init["env"], aut.init["sys"] = conj("env_init"), conj("sys_init")
    aut.action["env"], aut.action["sys"] = conj("env_safety"), conj("sys_safety")
    aut.win["[]<>"] = aut.bdds_from(*([_tla(c.formula) for c in spec.of_kind("sys_liveness")]
                                      or ["TRUE"]))
    aut.win["<>[]"] = aut.bdds_from(*([f"~ ({_tla(c.formula)})"
                                       for c in spec.of_kind("env_liveness")] or ["FALSE"]))
    aut.qinit = r"\A \E"
    aut.moore = False
    aut.plus_one = plus_one
    z, _, _ = omega_gr1.solve_streett_game(aut)
    return bool(omega_gr1.is_realizable(z, aut))


@pytest.mark.parametrize(("name", "params"), [
    ("gait_controller", None), ("gait_controller", {"M": 4}), ("gait_controller", {"M": 5}),
    ("gait_planner_1", None), ("gait_planner_1", {"N": 4}), ("gait_planner_2", None),
    ("gait_planner_2", {"N": 4}), ("gait_planner_2", {"N": 16}),
    ("gait_planner_2", {"M": 4, "N": 8}),
])
@pytest.mark.parametrize("plus_one", [False, True])
def test_paper_specs_are_realizable(name, params, plus_one):
    assert realizable(load(name, params), plus_one)


def test_realizable_unrealizable_pairs(capsys):
    # P3 as printed: only direct finger swaps can change the grasp ...
    assert realizable(load("variants/gait_controller_p3_printed"))
    # ... so adding "place before lift" leaves no way to clear a limit
    assert not realizable(load("variants/gait_controller_p3_printed_place"))
    # Planner 2 with the ban on the start sector (a fixed t_4 at N = 4 is 4 mod 4 = 0)
    p2 = load("gait_planner_2", {"N": 4})
    assert realizable(p2)
    assert not realizable(_replace(p2, "GP8", Cmp("!=", Ref("t", True), Const(0))))
    # goals that the environment can block: a goal on a limit
    spec = load("gait_controller")
    blocked = spec.with_clauses([*spec.clauses, Clause("G_bad", "sys_liveness", Ref("l0"))])
    assert not realizable(blocked)
    capsys.readouterr()  # omega prints why an initial condition fails


def _replace(spec, label, formula):
    return spec.with_clauses([replace(c, formula=formula) if c.label == label else c
                              for c in spec.clauses])


def _states(spec, fixed=None):
    vs = [v for v in spec.vars if not fixed or v.name not in fixed]
    for combo in itertools.product(*(v.values for v in vs)):
        yield {**(fixed or {}), **dict(zip([v.name for v in vs], combo, strict=True))}


def test_p3_printed_versus_fixed_over_all_states():
    fixed, printed = load("gait_controller"), load("variants/gait_controller_p3_printed")
    # the two files differ only in the minimal-grasp define and gaitopt's X_place
    assert [c.label for c in printed.clauses] == [lab for lab in fixed.labels
                                                   if lab != "X_place"]
    same = [c.label for c in printed.clauses if c.formula == fixed.clause(c.label).formula]
    assert sorted(set(printed.labels) - set(same)) == ["P1", "P2", "P3"]
    all_on = {"l0": False, "l1": False, "l2": False, "p0": True, "p1": True, "p2": True}
    two = dict(all_on, p2=False)
    for label in ("P1", "P3"):
        assert evaluate(fixed.clause(label).formula, two, all_on)
        assert not evaluate(printed.clause(label).formula, two, all_on)  # no 3-finger grasp
    # under the printed P3 a superposition never holds, so P2 constrains nothing
    pairs = [(s, n) for s in _states(printed) for n in _states(printed)]
    assert all(evaluate(printed.clause("P2").formula, s, n) for s, n in pairs)
    assert not all(evaluate(fixed.clause("P2").formula, s, n) for s, n in pairs)
    # the direct swap p0 p1 -> p1 p2 is allowed by every printed clause
    swap = dict(two, p0=False, p2=True)
    assert all(evaluate(c.formula, two, swap) for c in printed.of_kind("sys_safety"))


def test_x_place_is_the_only_clause_forbidding_swaps():
    with_, without = load("gait_controller"), load("variants/gait_controller_no_place")
    assert set(with_.labels) - set(without.labels) == {"X_place"}
    swaps = []
    for s in _states(without):
        for n in _states(without):
            if all(evaluate(c.formula, s, n) for c in without.of_kind("sys_safety")):
                lifted = any(s[f"p{i}"] and not n[f"p{i}"] for i in range(3))
                placed = any(not s[f"p{i}"] and n[f"p{i}"] for i in range(3))
                if lifted and placed:
                    swaps.append((s, n))
                    assert not evaluate(with_.clause("X_place").formula, s, n)
    assert swaps  # without X_place, swaps exist


def _env_dead_ends(spec):
    """Steps allowed by both players' safety after which no environment move keeps A1-A5."""
    fixed = {"t": 0, "tau_r": False, "tau_l": False}
    env_f = [c.formula for c in spec.of_kind("env_safety")]
    sys_f = [c.formula for c in spec.of_kind("sys_safety")
             if c.label in ("GP5", "GP6", "X_flag", "P1", "X_place")]
    lims = [dict(zip(("l0", "l1", "l2"), c, strict=True))
            for c in itertools.product([False, True], repeat=3)]
    out = []
    for s in _states(spec, fixed):
        for n in _states(spec, fixed):
            if not all(evaluate(f, s, n) for f in env_f + sys_f):
                continue
            if not any(all(evaluate(f, n, {**n, **lim}) for f in env_f) for lim in lims):
                out.append((s, n))
    return out


def test_flag_cannot_deadlock_the_environment():
    """Without X_flag the system may raise the flag during a gait, after which A1 and A5
    contradict each other (a vacuous win); with X_flag the environment always has a move."""
    assert _env_dead_ends(load("gait_planner_1")) == []
    dead = _env_dead_ends(load("variants/gait_planner_1_no_flag_fix"))
    assert dead and all(n["flag"] and (n["l0"] or n["l1"] or n["l2"]) for _, n in dead)


def test_n_over_2_ban_keeps_paper_sector_at_n8():
    assert load("gait_planner_2").params["T_BAN"] == 4
    assert load("gait_planner_2", {"N": 4}).params["T_BAN"] == 2
    assert load("gait_planner_2", {"N": 64}).params["T_BAN"] == 32
    p2 = load("gait_planner_2", {"N": 4})
    assert not evaluate(p2.clause("GP8").formula, {}, {"t": 2})
    assert evaluate(p2.clause("GP8").formula, {}, {"t": 0})
