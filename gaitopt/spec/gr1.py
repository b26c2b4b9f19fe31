"""Well-formedness of ground GR(1) clauses: types, domains, and where ``next`` may appear.

The parser enforces all of this while it expands a spec (with source locations); the readers of
other formats and anyone building a :class:`Spec` by hand use :func:`problems` / :func:`check`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from gaitopt.errors import SourceError
from gaitopt.spec.model import (
    And,
    Arith,
    Clause,
    ClauseKind,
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
    refs,
)


def expr_type(e: Expr, vars: Mapping[str, Var]) -> str:
    """``"bool"`` or ``"int"`` for a well-typed ``e``; raises ``ValueError`` naming the problem.

    Iterative over the tree's nodes (post-order), so deep formulas do not hit the recursion limit.
    """
    types: dict[int, str] = {}
    stack: list[tuple[Expr, bool]] = [(e, False)]
    while stack:
        node, done = stack.pop()
        if not done:
            stack.append((node, True))
            if isinstance(node, Not):
                stack.append((node.arg, False))
            elif isinstance(node, (And, Or)):
                stack.extend((a, False) for a in node.args)
            elif isinstance(node, (Implies, Iff, Cmp, Arith)):
                stack.append((node.left, False))
                stack.append((node.right, False))
            continue
        t: str
        if isinstance(node, Const):
            t = "bool" if isinstance(node.value, bool) else "int"
        elif isinstance(node, Ref):
            if node.name not in vars:
                raise ValueError(f"undeclared variable {node.name}")
            t = vars[node.name].kind
        elif isinstance(node, Not):
            if types[id(node.arg)] != "bool":
                raise ValueError("'!' applied to an integer")
            t = "bool"
        elif isinstance(node, (And, Or)):
            if any(types[id(a)] != "bool" for a in node.args):
                raise ValueError("'&'/'|' applied to an integer")
            t = "bool"
        elif isinstance(node, (Implies, Iff)):
            if types[id(node.left)] != "bool" or types[id(node.right)] != "bool":
                raise ValueError("'->'/'<->' applied to an integer")
            t = "bool"
        elif isinstance(node, Cmp):
            lt, rt = types[id(node.left)], types[id(node.right)]
            if lt != rt:
                raise ValueError(f"'{node.op}' compares an integer with a boolean")
            if lt == "bool" and node.op not in ("=", "!="):
                raise ValueError(f"'{node.op}' needs integers")
            t = "bool"
        elif isinstance(node, Arith):
            if types[id(node.left)] != "int" or types[id(node.right)] != "int":
                raise ValueError(f"'{node.op}' applied to a boolean")
            t = "int"
        else:
            raise ValueError(f"not an expression node: {node!r}")
        types[id(node)] = t
    return types[id(e)]


def placement_problem(
    kind: ClauseKind, reads: Iterable[tuple[str, bool]], vars: Mapping[str, Var]
) -> tuple[str, tuple[str, bool]] | None:
    """The GR(1) rule on *which* variables a clause of ``kind`` may read, applied to the
    ``(name, next)`` pairs it ``reads``: ``(message, offending pair)``, or ``None`` if allowed.

    No ``next`` in initial conditions or goals; environment safety never reads the system's next
    values (the environment moves first); environment init reads only environment variables.
    The one place these rules are written: the parser (which then locates the offending
    reference) and :func:`clause_problem` both use it.
    """
    rs = sorted(set(reads))
    primed = [k for k in rs if k[1]]
    if kind.endswith("_init") and primed:
        return f"next({primed[0][0]}) in an initial condition (outside GR(1))", primed[0]
    if kind.endswith("_liveness") and primed:
        return (f"next({primed[0][0]}) inside a GF goal: a goal is a state predicate "
                f"(outside GR(1))", primed[0])
    if kind == "env_safety":
        bad = [k for k in primed if vars[k[0]].owner == "sys"]
        if bad:
            return (f"environment safety reads the system's next value next({bad[0][0]}); the "
                    f"environment moves first (outside GR(1))", bad[0])
    if kind == "env_init":
        bad = [k for k in rs if vars[k[0]].owner == "sys"]
        if bad:
            return f"environment initial condition reads system variable {bad[0][0]}", bad[0]
    return None


def clause_problem(kind: ClauseKind, formula: Expr, vars: Mapping[str, Var]) -> str | None:
    """Why ``formula`` is not a valid GR(1) clause of ``kind`` over ``vars`` (``None`` if it is)."""
    try:
        t = expr_type(formula, vars)
    except ValueError as exc:
        return f"type error: {exc}"
    if t != "bool":
        return "an integer expression is not a formula"
    found = placement_problem(kind, refs(formula), vars)
    return None if found is None else found[0]


def problems(spec: Spec) -> list[tuple[Clause, str]]:
    """Every ``(clause, problem)`` of ``spec``; also duplicate labels and variable names."""
    out: list[tuple[Clause, str]] = []
    vars = {v.name: v for v in spec.vars}
    seen: set[str] = set()
    for c in spec.clauses:
        if c.label in seen:
            out.append((c, f"duplicate clause label {c.label}"))
        seen.add(c.label)
        msg = clause_problem(c.kind, c.formula, vars)
        if msg:
            out.append((c, msg))
    return out


def check(spec: Spec) -> Spec:
    """Return ``spec`` if it is well formed, else raise :class:`SourceError` for the first
    problem, located at the clause's ``loc``."""
    names = [v.name for v in spec.vars]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})[0]
        raise SourceError(f"variable {dup} declared twice", spec.file, 0, 0)
    for v in spec.vars:
        if v.kind == "int" and v.hi < v.lo:
            raise SourceError(f"empty domain {v.lo}..{v.hi} of {v.name}", v.loc.file,
                              v.loc.line, v.loc.col)
    bad = problems(spec)
    if bad:
        c, msg = bad[0]
        raise SourceError(msg, c.loc.file, c.loc.line, c.loc.col, c.label)
    return spec
