"""omega (0.4.0) as an independent GR(1) oracle for tests and ``gaitopt bench synth``.

omega is a test-only dependency; it is imported inside the functions. The translation keeps
gaitopt's semantics (:mod:`gaitopt.spec.model`) by configuring omega's ``Automaton``:

* ``moore = False``: Mealy system, ``cpre = \\A e': \\E s': env_action => sys_action /\\ Z'``;
* ``plus_one = False``: plain implication (the strict-realizability reading gaitopt uses:
  after the environment breaks its safety the system is free, before that it is bound);
* ``qinit = '\\A \\E'``: for every environment initial valuation there is a system one;
* integer domains: omega encodes ``x in lo..hi`` with bits that also hold values outside the
  range, so the type invariants are conjoined to the initial conditions (current step) and to
  the actions (next step), exactly as gaitopt's ``dom`` constraints;
* liveness: ``win['[]<>']`` the system goals, ``win['<>[]']`` the complements of the
  environment goals (``FALSE`` when it has none, ``TRUE`` goal when the system has none).

States are compared explicitly (sets of value tuples in ``spec.vars`` order), so no BDD is
shared between gaitopt and omega.
"""

from __future__ import annotations

import contextlib
import io
import sys
import time
from dataclasses import dataclass
from typing import Any

from gaitopt.errors import GaitoptError
from gaitopt.spec.model import (
    And,
    Arith,
    Cmp,
    Const,
    Expr,
    Iff,
    Implies,
    Not,
    Or,
    Ref,
    Spec,
)


def to_omega_expr(e: Expr, spec: Spec) -> str:
    """The expression ``e`` in omega's TLA+-like syntax (fully parenthesized)."""

    def is_int(x: Expr) -> bool:
        if isinstance(x, Const):
            return not isinstance(x.value, bool)
        if isinstance(x, Ref):
            return spec.var(x.name).kind == "int"
        return isinstance(x, Arith)

    def go(x: Expr) -> str:
        if isinstance(x, Const):
            if isinstance(x.value, bool):
                return "TRUE" if x.value else "FALSE"
            return str(x.value) if x.value >= 0 else f"(0 - {-x.value})"
        if isinstance(x, Ref):
            return x.name + ("'" if x.next else "")
        if isinstance(x, Not):
            return f"(~ {go(x.arg)})"
        if isinstance(x, And):
            return "(" + " /\\ ".join(go(a) for a in x.args) + ")" if x.args else "TRUE"
        if isinstance(x, Or):
            return "(" + " \\/ ".join(go(a) for a in x.args) + ")" if x.args else "FALSE"
        if isinstance(x, Implies):
            return f"({go(x.left)} => {go(x.right)})"
        if isinstance(x, Iff):
            return f"({go(x.left)} <=> {go(x.right)})"
        if isinstance(x, Cmp):
            if not is_int(x.left):
                u = f"({go(x.left)} <=> {go(x.right)})"
                return u if x.op == "=" else f"(~ {u})"
            op = "#" if x.op == "!=" else x.op
            return f"({go(x.left)} {op} {go(x.right)})"
        if isinstance(x, Arith):
            return f"({go(x.left)} {x.op} {go(x.right)})"
        raise TypeError(repr(x))

    return go(e)


@dataclass
class OmegaResult:
    """omega's verdict, its winning initial states and (when asked) its whole winning region,
    as sets of value tuples in ``spec.vars`` order; ``seconds`` of omega's work (parse + solve),
    split into ``build_seconds``/``solve_seconds`` (wall clock) and ``build_cpu``/``solve_cpu``
    (CPU seconds), and the same for its symbolic transducer when asked."""

    realizable: bool
    win_init: set[tuple[Any, ...]]
    winning: set[tuple[Any, ...]] | None
    seconds: float
    build_seconds: float = 0.0
    solve_seconds: float = 0.0
    strategy_seconds: float | None = None
    build_cpu: float = 0.0
    solve_cpu: float = 0.0
    strategy_cpu: float | None = None


def omega_solve(spec: Spec, winning_region: bool = False, states: bool = True,
                transducer: bool = False) -> OmegaResult:
    """Solve ``spec`` with omega's ``solve_streett_game`` under gaitopt's semantics.

    ``winning_region`` also enumerates the whole winning region; ``states=False`` skips the
    enumeration of the winning initial states (benchmarks); ``transducer`` times omega's
    symbolic strategy construction (``make_streett_transducer``) when realizable.
    """
    from gaitopt.spec.gr1 import is_transition_goal

    over = [c.label for c in spec.clauses if is_transition_goal(c)]
    if over:  # omega's goals are state predicates: the equivalent spec is written by hand
        raise GaitoptError(f"omega_solve: goals over transitions ({', '.join(over)}) are not "
                           "state predicates; give the oracle the spec with explicit "
                           "auxiliary variables")
    try:
        from omega.games import gr1
        from omega.symbolic import temporal as trl
    except ImportError as exc:  # pragma: no cover - test-only dependency
        raise GaitoptError(f"omega is not installed ({exc}); pip install omega==0.4.0") from None
    old_limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old_limit, 100_000))
    try:
        return _omega_solve(gr1, trl, spec, winning_region, states, transducer)
    finally:
        sys.setrecursionlimit(old_limit)


def _omega_solve(gr1: Any, trl: Any, spec: Spec, winning_region: bool, states: bool,
                 transducer: bool) -> OmegaResult:
    t0 = time.perf_counter()
    c0 = time.process_time()
    aut = trl.Automaton()
    aut.declare_variables(**{v.name: ("bool" if v.kind == "bool" else (v.lo, v.hi))
                             for v in spec.vars})
    aut.varlist["env"] = [v.name for v in spec.env_vars]
    aut.varlist["sys"] = [v.name for v in spec.sys_vars]
    aut.prime_varlists()

    def typ(owner: str, nxt: bool) -> Any:
        u = aut.true
        for v in spec.vars:
            if v.owner == owner and v.kind == "int":
                n = v.name + ("'" if nxt else "")
                u &= aut.add_expr(f"({n} >= {v.lo}) /\\ ({n} <= {v.hi})")
        return u

    def conj(kind: str) -> Any:
        u = aut.true
        for c in spec.of_kind(kind):  # type: ignore[arg-type]
            u &= aut.add_expr(to_omega_expr(c.formula, spec))
        return u

    dom = typ("env", False) & typ("sys", False)
    aut.init["env"] = conj("env_init") & typ("env", False)
    aut.init["sys"] = conj("sys_init") & typ("sys", False)
    aut.action["env"] = conj("env_safety") & typ("env", True)
    aut.action["sys"] = conj("sys_safety") & typ("sys", True)
    aut.win["<>[]"] = [~aut.add_expr(to_omega_expr(c.formula, spec))
                       for c in spec.of_kind("env_liveness")] or [aut.false]
    aut.win["[]<>"] = [aut.add_expr(to_omega_expr(c.formula, spec))
                       for c in spec.of_kind("sys_liveness")] or [aut.true]
    aut.moore = False
    aut.plus_one = False
    aut.qinit = "\\A \\E"
    t1, c1 = time.perf_counter(), time.process_time()
    z, yij, xijk = gr1.solve_streett_game(aut)
    with contextlib.redirect_stdout(io.StringIO()):  # omega prints why init fails
        realizable = bool(gr1.is_realizable(z, aut))
    t2, c2 = time.perf_counter(), time.process_time()
    seconds = t2 - t0
    strategy_seconds = strategy_cpu = None
    if transducer and realizable:
        gr1.make_streett_transducer(z, yij, xijk, aut)
        strategy_seconds = time.perf_counter() - t2
        strategy_cpu = time.process_time() - c2
    names = [v.name for v in spec.vars]

    def enum(u: Any) -> set[tuple[Any, ...]]:
        out = set()
        for d in aut.pick_iter(u, care_vars=names):
            out.add(tuple(bool(d[n]) if spec.var(n).kind == "bool" else int(d[n])
                          for n in names))
        return out

    win_init = enum(z & dom & aut.init["env"] & aut.init["sys"]) if states else set()
    return OmegaResult(realizable, win_init, enum(z & dom) if winning_region else None,
                       seconds, t1 - t0, t2 - t1, strategy_seconds, c1 - c0, c2 - c1,
                       strategy_cpu)


def gaitopt_states(game: Any, u: Any) -> set[tuple[Any, ...]]:
    """The states of the gaitopt BDD ``u`` (current bits of ``game.enc``) as value tuples."""
    enc = game.enc
    bdd = enc.backend.bdd
    out = set()
    for bits in bdd.pick_iter(u & enc.dom, care_vars=enc.env_cur + enc.sys_cur):
        vals = enc.decode(bits, enc.spec.vars)
        out.add(tuple(vals[v.name] for v in enc.spec.vars))
    return out
