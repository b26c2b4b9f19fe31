"""Expressions of :mod:`gaitopt.spec.model` compiled once into Python closures.

The checker, the monitor and the stateful machines evaluate the same clauses millions of times
(a Gait Planner at N = 256 has clauses with hundreds of conjuncts); walking the tree with
:func:`gaitopt.spec.model.evaluate` on every call dominates their run time. :func:`compile_expr`
builds the equivalent closure once: the same values (booleans as ``bool``, integers as
``int``, ``%`` with Python's sign rule) and the same errors (``KeyError`` for a variable missing
from a state, ``ValueError`` for a primed reference without a next state). The oracle
(:mod:`.oracle`) keeps using the reference evaluator, and a property test checks that both agree
on random expressions.
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Mapping
from typing import Any

from gaitopt.spec.model import And, Arith, Cmp, Const, Expr, Iff, Implies, Not, Or, Ref

__all__ = ["Compiled", "compile_expr"]

#: ``f(cur, nxt) -> bool | int``; ``nxt`` may be None when the expression reads no next value
Compiled = Callable[[Mapping[str, Any], "Mapping[str, Any] | None"], Any]

_CMP: dict[str, Callable[[Any, Any], bool]] = {
    "=": operator.eq, "!=": operator.ne, "<": operator.lt, "<=": operator.le,
    ">": operator.gt, ">=": operator.ge,
}
_ARITH: dict[str, Callable[[int, int], int]] = {
    "+": operator.add, "-": operator.sub, "*": operator.mul, "%": operator.mod,
}


def compile_expr(e: Expr) -> Compiled:
    """Compile ``e`` into ``f(cur, nxt)`` equal to ``evaluate(e, cur, nxt)`` for all states."""
    if isinstance(e, Const):
        value = e.value
        return lambda c, n: value
    if isinstance(e, Ref):
        name = e.name
        if e.next:
            def nxt_ref(c: Mapping[str, Any], n: Mapping[str, Any] | None) -> Any:
                if n is None:
                    raise ValueError(f"next({name}) evaluated without a next state")
                return n[name]
            return nxt_ref
        return lambda c, n: c[name]
    if isinstance(e, Not):
        f = compile_expr(e.arg)
        return lambda c, n: not f(c, n)
    if isinstance(e, And):
        indexed = _indexed_conj(e)
        if indexed is not None:
            return indexed
        fs = tuple(compile_expr(a) for a in e.args)

        def conj(c: Mapping[str, Any], n: Mapping[str, Any] | None) -> bool:
            for g in fs:
                if not g(c, n):
                    return False
            return True
        return conj
    if isinstance(e, Or):
        fs = tuple(compile_expr(a) for a in e.args)

        def disj(c: Mapping[str, Any], n: Mapping[str, Any] | None) -> bool:
            for g in fs:
                if g(c, n):
                    return True
            return False
        return disj
    if isinstance(e, Implies):
        lf, rf = compile_expr(e.left), compile_expr(e.right)
        return lambda c, n: (not lf(c, n)) or bool(rf(c, n))
    if isinstance(e, Iff):
        lf, rf = compile_expr(e.left), compile_expr(e.right)
        return lambda c, n: bool(lf(c, n)) == bool(rf(c, n))
    if isinstance(e, Cmp):
        lf, rf, cmp = compile_expr(e.left), compile_expr(e.right), _CMP[e.op]
        return lambda c, n: cmp(lf(c, n), rf(c, n))
    if isinstance(e, Arith):
        lf, rf, op = compile_expr(e.left), compile_expr(e.right), _ARITH[e.op]
        return lambda c, n: op(int(lf(c, n)), int(rf(c, n)))
    raise TypeError(f"not an expression node: {e!r}")


#: below this many guarded implications an index does not pay
_INDEX_MIN = 8


def _guard(e: Expr) -> tuple[str, bool, Any] | None:
    """``(name, next, value)`` when ``e`` is ``x = c`` or a conjunction with such a conjunct."""
    if isinstance(e, Cmp) and e.op == "=":
        if isinstance(e.left, Ref) and isinstance(e.right, Const):
            return e.left.name, e.left.next, e.right.value
        if isinstance(e.right, Ref) and isinstance(e.left, Const):
            return e.right.name, e.right.next, e.left.value
    if isinstance(e, And):
        for a in e.args:
            g = _guard(a)
            if g is not None:
                return g
    return None


def _indexed_conj(e: And) -> Compiled | None:
    """``AND_k (x = k & ... -> phi_k)`` (GP1, GP2, GP4 expanded over N sectors) evaluated by
    looking up the implications whose guard matches the current value of ``x``: the others
    hold vacuously. Other conjuncts are evaluated as usual. None when the pattern is absent."""
    keyed: dict[tuple[str, bool], dict[Any, list[Expr]]] = {}
    for a in e.args:
        if isinstance(a, Implies):
            g = _guard(a.left)
            if g is not None:
                keyed.setdefault((g[0], g[1]), {}).setdefault(g[2], []).append(a)
    if not keyed:
        return None
    (name, nx), table = max(keyed.items(), key=lambda kv: sum(map(len, kv[1].values())))
    count = sum(map(len, table.values()))
    if count < _INDEX_MIN:
        return None
    chosen = {id(a) for group in table.values() for a in group}
    rest = tuple(compile_expr(a) for a in e.args if id(a) not in chosen)
    by_value = {k: tuple(compile_expr(a) for a in group) for k, group in table.items()}
    key_of = compile_expr(Ref(name, nx))
    empty: tuple[Compiled, ...] = ()

    def conj_indexed(c: Mapping[str, Any], n: Mapping[str, Any] | None) -> bool:
        for g in by_value.get(key_of(c, n), empty):
            if not g(c, n):
                return False
        for g in rest:
            if not g(c, n):
                return False
        return True

    return conj_indexed
