"""Well-formedness of ground GR(1) clauses: types, domains, and where ``next`` may appear; the
reduction of goals over transitions to state goals (:func:`reduce_transition_goals`).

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

    No ``next`` in initial conditions; environment safety never reads the system's next values
    (the environment moves first); environment init reads only environment variables. Goals may
    read ``next`` (a goal over transitions, ``GF (a & next(b))``: see
    :func:`reduce_transition_goals`).
    The one place these rules are written: the parser (which then locates the offending
    reference) and :func:`clause_problem` both use it.
    """
    rs = sorted(set(reads))
    primed = [k for k in rs if k[1]]
    if kind.endswith("_init") and primed:
        return f"next({primed[0][0]}) in an initial condition (outside GR(1))", primed[0]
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


# ----------------------------------------------------------------------------- transition goals

#: suffix of the label of the clause that defines a transition goal's auxiliary variable
AUX_SUFFIX = "~aux"


def is_transition_goal(c: Clause) -> bool:
    """Whether ``c`` is a goal over transitions (a liveness clause that reads ``next``)."""
    return c.kind.endswith("_liveness") and any(nx for _, nx in refs(c.formula))


def is_aux_definition(c: Clause) -> bool:
    """Whether ``c`` is a clause :func:`reduce_transition_goals` added (never a user clause)."""
    return c.label.endswith(AUX_SUFFIX)


def reduce_transition_goals(spec: Spec) -> tuple[Spec, dict[str, str]]:
    """``spec`` with every goal over transitions reduced to a state goal, and the map
    ``{auxiliary variable: goal label}`` (empty, and ``spec`` itself, when there is none).

    A goal ``GF phi(s, s')`` that reads next values becomes ``GF aux`` with one new boolean
    *system* variable ``aux`` and the system safety clause ``G (next(aux) <-> phi(s, s'))``
    (label ``LABEL~aux``): ``aux`` holds in a state exactly when the step into it satisfied
    ``phi``, so a play visits ``aux`` infinitely often iff it takes infinitely many steps that
    satisfy ``phi``. The definition constrains nothing but ``aux`` (the system can always meet
    it), and ``aux`` is free initially (one state more or less in a goal does not change
    ``GF``). The same works for an environment goal, which may read the system's next values:
    the system only records whether the step met it, it cannot influence it. The reduction is
    exact: realizability is the same, and the winning region of the reduced game does not depend
    on ``aux`` (its projection is the original game's).
    """
    goals = [c for c in spec.clauses if is_transition_goal(c)]
    if not goals:
        return spec, {}
    names = {v.name for v in spec.vars}
    aux: dict[str, str] = {}
    extra_vars: list[Var] = []
    out: list[Clause] = []
    for c in spec.clauses:
        if not is_transition_goal(c):
            out.append(c)
            continue
        base = "aux_" + "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in c.label)
        name, k = base, 1
        while name in names:
            k += 1
            name = f"{base}_{k}"
        names.add(name)
        aux[name] = c.label
        extra_vars.append(Var(name, "sys", "bool", 0, 1, c.loc))
        out.append(Clause(c.label + AUX_SUFFIX, "sys_safety",
                          Iff(Ref(name, True), c.formula), c.loc,
                          f"defines {name}, the auxiliary variable of goal {c.label} over "
                          "transitions", c.text))
        out.append(Clause(c.label, c.kind, Ref(name), c.loc, c.note, c.text))
    return Spec(spec.name, spec.vars + tuple(extra_vars), tuple(out), spec.params,
                spec.file), aux
