"""Fold case splits over an integer into arithmetic: ``AND_k ((x = k & R) -> next(y) = f(k))``
becomes ``R -> next(y) = (x + d) % S`` (or ``next(y) = x``).

The paper's planners write how the sector ``t`` evolves (GP1, GP2, GP4) as one implication per
sector ``k``; the ground model keeps them so, ``N`` conjuncts per clause. A BDD encoder that
reads those conjuncts does ``N`` times the work of one adder, and a tool that reads them as
written (slugs) cannot do better. :func:`compact_formula` recognizes the pattern and writes the
successor arithmetic it stands for, which the bit-level encoder (:mod:`gaitopt.synth.encode`)
turns into a ripple adder and the structuredslugs writer into slugs' own ``+``.

The fold is exact on the domain of ``x``: a group is folded only when its antecedents name every
value ``k`` of ``x`` exactly once with the same remaining conjuncts ``R``, and the consequents
are ``next(y) = c_k`` with ``c_k - lo = (k - lo + d) mod S`` for one ``d`` (``x`` and ``y`` of
the same domain ``[lo, lo + S - 1]``), or all the same formula (which then no longer depends on
``k``). Every consumer conjoins the domain constraints (``lo <= x <= hi``), under which ``OR_k
x = k`` is true. Anything else is left as written.
"""

from __future__ import annotations

from dataclasses import replace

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
    Var,
)

#: a conjunct's fold key: (case variable, remaining antecedent, consequent kind, target)
_Key = tuple[str, tuple[Expr, ...], str, object]


def _conjuncts(e: Expr) -> list[Expr]:
    if isinstance(e, And):
        out: list[Expr] = []
        for a in e.args:
            out += _conjuncts(a)
        return out
    return [e]


def _case(a: Expr, vars: dict[str, Var]) -> tuple[str, int] | None:
    """``(x, k)`` when ``a`` is ``x = k`` (either side) for a current integer ``x``."""
    if not isinstance(a, Cmp) or a.op != "=":
        return None
    r, c = (a.left, a.right) if isinstance(a.left, Ref) else (a.right, a.left)
    if not (isinstance(r, Ref) and isinstance(c, Const)) or r.next:
        return None
    v = vars.get(r.name)
    if v is None or v.kind != "int" or isinstance(c.value, bool):
        return None
    return r.name, int(c.value)


def _split(e: Expr, vars: dict[str, Var]) -> tuple[str, int, tuple[Expr, ...], Expr] | None:
    """``(x, k, R, C)`` when ``e`` is ``(x = k & R) -> C`` with exactly one case on ``x``."""
    if not isinstance(e, Implies):
        return None
    parts = _conjuncts(e.left)
    cases = [(i, c) for i, p in enumerate(parts) if (c := _case(p, vars)) is not None]
    if len(cases) != 1:
        return None
    i, (x, k) = cases[0]
    return x, k, tuple(parts[:i] + parts[i + 1:]), e.right


def _target(c: Expr, vars: dict[str, Var]) -> tuple[tuple[str, bool], int] | None:
    """``((y, next), c)`` when ``c`` is ``y = c`` / ``next(y) = c`` for an integer ``y``."""
    if not isinstance(c, Cmp) or c.op != "=":
        return None
    r, k = (c.left, c.right) if isinstance(c.left, Ref) else (c.right, c.left)
    if not (isinstance(r, Ref) and isinstance(k, Const)) or isinstance(k.value, bool):
        return None
    v = vars.get(r.name)
    if v is None or v.kind != "int":
        return None
    return (r.name, r.next), int(k.value)


def _successor(x: Var, y: str, nxt: bool, cases: dict[int, int], vars: dict[str, Var]
               ) -> Expr | None:
    """``next(y) = (x + d) % S`` (``= x`` for ``d = 0``) if ``cases`` (k -> c_k) is that map."""
    v = vars[y]
    if (v.lo, v.hi) != (x.lo, x.hi):
        return None
    size = x.hi - x.lo + 1
    d = (cases[x.lo] - x.lo) % size
    if any(c != x.lo + (k - x.lo + d) % size for k, c in cases.items()):
        return None
    lhs = Ref(y, nxt)
    if d == 0:
        return Cmp("=", lhs, Ref(x.name))
    code: Expr = Ref(x.name) if x.lo == 0 else Arith("-", Ref(x.name), Const(x.lo))
    rhs: Expr = Arith("%", Arith("+", code, Const(d)), Const(size))
    if x.lo != 0:
        rhs = Arith("+", rhs, Const(x.lo))
    return Cmp("=", lhs, rhs)


def _fold_and(args: list[Expr], vars: dict[str, Var]) -> list[Expr]:
    # per fold key: the conjuncts' positions, case values k, consequents and targets c_k
    groups: dict[_Key, list[tuple[int, int, Expr, int]]] = {}
    targets: dict[_Key, tuple[str, bool]] = {}
    for pos, a in enumerate(args):
        sp = _split(a, vars)
        if sp is None:
            continue
        x, k, rest, c = sp
        tg = _target(c, vars)
        if tg is not None:
            key: _Key = (x, rest, "succ", tg[0])
            targets[key] = tg[0]
            groups.setdefault(key, []).append((pos, k, c, tg[1]))
        else:
            groups.setdefault((x, rest, "same", c), []).append((pos, k, c, 0))
    replaced: dict[int, Expr | None] = {}
    for key, members in groups.items():
        x, rest = key[0], key[1]
        var = vars[x]
        ks = [k for _, k, _, _ in members]
        if len(members) < 2 or sorted(ks) != list(range(var.lo, var.hi + 1)):
            continue
        if key in targets:
            y_name, y_next = targets[key]
            new = _successor(var, y_name, y_next, {k: ck for _, k, _, ck in members}, vars)
        else:
            new = members[0][2]
        if new is None:
            continue
        folded = new if not rest else Implies(rest[0] if len(rest) == 1 else And(rest), new)
        replaced[members[0][0]] = folded
        for pos, _, _, _ in members[1:]:
            replaced[pos] = None
    if not replaced:
        return args
    out: list[Expr] = []
    for pos, a in enumerate(args):
        if pos not in replaced:
            out.append(a)
        elif (f := replaced[pos]) is not None:
            out.append(f)
    return out


def compact_formula(e: Expr, vars: dict[str, Var]) -> Expr:
    """``e`` with every foldable case split replaced by its arithmetic (see the module doc).

    ``vars`` maps names to the spec's :class:`Var` (domains decide what folds). The result is
    equivalent to ``e`` on every state whose integers lie in their domains. The conjuncts of a
    folded group are not searched further (their parts are kept as written); everything else
    is, so that a case split nested in a formula is found too.
    """
    if isinstance(e, And):
        flat = _conjuncts(e)
        folded = _fold_and(flat, vars)
        if folded is flat:  # nothing folds at this level: search the conjuncts as written
            kids = tuple(compact_formula(a, vars) for a in e.args)
            return e if all(k is a for k, a in zip(kids, e.args, strict=True)) else And(kids)
        kept = {id(a) for a in flat}
        out = [compact_formula(a, vars) if id(a) in kept else a for a in folded]
        return out[0] if len(out) == 1 else And(tuple(out))
    if isinstance(e, (Or, Not, Implies, Iff)):
        if isinstance(e, Or):
            kids = tuple(compact_formula(a, vars) for a in e.args)
            return e if all(k is a for k, a in zip(kids, e.args, strict=True)) else Or(kids)
        if isinstance(e, Not):
            k = compact_formula(e.arg, vars)
            return e if k is e.arg else Not(k)
        left, right = compact_formula(e.left, vars), compact_formula(e.right, vars)
        if left is e.left and right is e.right:
            return e
        return Implies(left, right) if isinstance(e, Implies) else Iff(left, right)
    return e


def compact_spec(spec: Spec) -> Spec:
    """``spec`` with :func:`compact_formula` applied to every clause (labels, kinds, locations,
    notes and texts kept)."""
    vars = {v.name: v for v in spec.vars}
    return spec.with_clauses(replace(c, formula=compact_formula(c.formula, vars))
                             for c in spec.clauses)
