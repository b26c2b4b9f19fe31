"""The ground GR(1) spec model shared by the parser, the synthesizer and the verifier.

A :class:`Spec` is what a spec file means once its parameters are fixed: every array is flattened
(``l[0]`` becomes the variable ``l0``), every ``define`` is inlined, every ``forall``/``exists`` is
expanded, every parameter is a constant. What is left is a finite set of boolean and
bounded-integer variables, each owned by the environment or the system, and a list of labelled
clauses in the six GR(1) kinds.

Semantics (the same for every consumer):

* A *state* assigns every variable a value (``bool`` for boolean variables, ``int`` in
  ``[lo, hi]`` for integer ones).
* The game is **Mealy**: from state ``s`` the environment picks its next values ``e'``; the system,
  seeing ``e'``, picks ``s'``. Environment safety may read ``s`` and ``e'`` (never the system's
  next values); system safety may read ``s``, ``e'`` and ``s'``.
* Initial condition: **for every** environment initial assignment satisfying the conjunction of
  ``env_init`` clauses, **there exists** a system initial assignment such that ``sys_init`` holds
  (``sys_init`` may read environment variables) and the system wins from there.
* The spec is the implication ``(env_init & G env_safety & GF env_liveness) ->
  (sys_init & G sys_safety & GF sys_liveness)`` in its usual strict-realizability reading: the
  system must keep its safety for as long as the environment keeps its own.

Expressions are immutable trees of the node classes below. ``Ref(name, next=True)`` is the
primed (next-step) value of a variable. Integer expressions are ``Const`` (int), ``Ref`` to an
integer variable, and ``Arith``; boolean ones are everything else.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field, replace
from typing import Literal, Union

Owner = Literal["env", "sys"]
ClauseKind = Literal[
    "env_init", "sys_init", "env_safety", "sys_safety", "env_liveness", "sys_liveness"
]
CLAUSE_KINDS: tuple[ClauseKind, ...] = (
    "env_init",
    "sys_init",
    "env_safety",
    "sys_safety",
    "env_liveness",
    "sys_liveness",
)


@dataclass(frozen=True)
class SourceLoc:
    """Where something was written: file path (or ``<string>``), 1-based line and column."""

    file: str = "<string>"
    line: int = 0
    col: int = 0

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


@dataclass(frozen=True)
class Var:
    """A ground variable. Booleans have ``kind="bool"`` (lo=0, hi=1); integers ``[lo, hi]``."""

    name: str
    owner: Owner
    kind: Literal["bool", "int"] = "bool"
    lo: int = 0
    hi: int = 1
    loc: SourceLoc = field(default_factory=SourceLoc, compare=False)

    @property
    def values(self) -> list[bool] | list[int]:
        """All values of the domain, in order."""
        if self.kind == "bool":
            return [False, True]
        return list(range(self.lo, self.hi + 1))


# ----------------------------------------------------------------------------- expressions


@dataclass(frozen=True)
class Const:
    """A constant: ``bool`` for formulas, ``int`` for integer expressions."""

    value: bool | int


@dataclass(frozen=True)
class Ref:
    """A variable; ``next=True`` reads its value in the next state (``next(x)`` / ``x'``)."""

    name: str
    next: bool = False


@dataclass(frozen=True)
class Not:
    """Negation ``!arg`` of a boolean expression."""

    arg: Expr


@dataclass(frozen=True)
class And:
    """Conjunction of two or more boolean expressions."""

    args: tuple[Expr, ...]


@dataclass(frozen=True)
class Or:
    """Disjunction of two or more boolean expressions."""

    args: tuple[Expr, ...]


@dataclass(frozen=True)
class Implies:
    """Implication ``left -> right``."""

    left: Expr
    right: Expr


@dataclass(frozen=True)
class Iff:
    """Equivalence ``left <-> right``."""

    left: Expr
    right: Expr


@dataclass(frozen=True)
class Cmp:
    """Integer (or boolean, for ``=``/``!=``) comparison; op in ``= != < <= > >=``."""

    op: Literal["=", "!=", "<", "<=", ">", ">="]
    left: Expr
    right: Expr


@dataclass(frozen=True)
class Arith:
    """Integer arithmetic; op in ``+ - * %``. ``%`` is Python's (result has the divisor's sign)."""

    op: Literal["+", "-", "*", "%"]
    left: Expr
    right: Expr


Expr = Union[Const, Ref, Not, And, Or, Implies, Iff, Cmp, Arith]  # noqa: UP007

TRUE = Const(True)
FALSE = Const(False)


def conj(args: Iterable[Expr]) -> Expr:
    """``And`` of ``args`` (``TRUE`` for none, the argument itself for one)."""
    items = tuple(args)
    if not items:
        return TRUE
    if len(items) == 1:
        return items[0]
    return And(items)


def disj(args: Iterable[Expr]) -> Expr:
    """``Or`` of ``args`` (``FALSE`` for none, the argument itself for one)."""
    items = tuple(args)
    if not items:
        return FALSE
    if len(items) == 1:
        return items[0]
    return Or(items)


def children(e: Expr) -> tuple[Expr, ...]:
    """The direct sub-expressions of ``e``."""
    if isinstance(e, (Const, Ref)):
        return ()
    if isinstance(e, Not):
        return (e.arg,)
    if isinstance(e, (And, Or)):
        return e.args
    return (e.left, e.right)


def walk(e: Expr) -> Iterator[Expr]:
    """Pre-order traversal (iterative: deep formulas do not hit the recursion limit)."""
    stack = [e]
    while stack:
        node = stack.pop()
        yield node
        stack.extend(reversed(children(node)))


def refs(e: Expr) -> set[tuple[str, bool]]:
    """The ``(name, next)`` pairs that ``e`` reads."""
    return {(n.name, n.next) for n in walk(e) if isinstance(n, Ref)}


State = Mapping[str, "bool | int"]


def evaluate(e: Expr, cur: State, nxt: State | None = None) -> bool | int:
    """Evaluate ``e`` in the current state ``cur`` and (for primed refs) the next state ``nxt``.

    Pure explicit evaluation; used by the explicit-state checks and the runtime monitors. Raises
    ``KeyError`` for a variable missing from the state and ``ValueError`` for a primed reference
    when ``nxt`` is ``None``.
    """
    if isinstance(e, Const):
        return e.value
    if isinstance(e, Ref):
        if e.next:
            if nxt is None:
                raise ValueError(f"next({e.name}) evaluated without a next state")
            return nxt[e.name]
        return cur[e.name]
    if isinstance(e, Not):
        return not evaluate(e.arg, cur, nxt)
    if isinstance(e, And):
        return all(evaluate(a, cur, nxt) for a in e.args)
    if isinstance(e, Or):
        return any(evaluate(a, cur, nxt) for a in e.args)
    if isinstance(e, Implies):
        return (not evaluate(e.left, cur, nxt)) or bool(evaluate(e.right, cur, nxt))
    if isinstance(e, Iff):
        return bool(evaluate(e.left, cur, nxt)) == bool(evaluate(e.right, cur, nxt))
    if isinstance(e, Cmp):
        lv, rv = evaluate(e.left, cur, nxt), evaluate(e.right, cur, nxt)
        if e.op == "=":
            return lv == rv
        if e.op == "!=":
            return lv != rv
        if e.op == "<":
            return lv < rv
        if e.op == "<=":
            return lv <= rv
        if e.op == ">":
            return lv > rv
        return lv >= rv
    if isinstance(e, Arith):
        lv, rv = int(evaluate(e.left, cur, nxt)), int(evaluate(e.right, cur, nxt))
        if e.op == "+":
            return lv + rv
        if e.op == "-":
            return lv - rv
        if e.op == "*":
            return lv * rv
        return lv % rv
    raise TypeError(f"not an expression node: {e!r}")


# ----------------------------------------------------------------------------- clauses, spec


@dataclass(frozen=True)
class Clause:
    """One labelled clause (``A1``, ``P2``, ``GP5``...). ``formula`` is ground.

    For ``*_liveness`` the formula is the GF-argument (a state predicate, or a predicate over a
    step when it reads ``next``: a goal over transitions); for
    ``*_safety`` it is the G-argument (may read next values); for ``*_init`` a state predicate.
    ``note`` carries the documented decision where the paper is ambiguous.
    """

    label: str
    kind: ClauseKind
    formula: Expr
    loc: SourceLoc = field(default_factory=SourceLoc, compare=False)
    note: str = field(default="", compare=False)
    text: str = field(default="", compare=False)  # the clause as written, for messages


@dataclass(frozen=True)
class Spec:
    """A ground GR(1) spec: variables (declaration order) and labelled clauses (file order)."""

    name: str
    vars: tuple[Var, ...]
    clauses: tuple[Clause, ...]
    params: Mapping[str, int] = field(default_factory=dict)
    file: str = field(default="<string>", compare=False)

    # -- lookups
    def var(self, name: str) -> Var:
        """The variable called ``name``; ``KeyError`` if there is none."""
        for v in self.vars:
            if v.name == name:
                return v
        raise KeyError(name)

    @property
    def env_vars(self) -> tuple[Var, ...]:
        """The environment's variables, in declaration order."""
        return tuple(v for v in self.vars if v.owner == "env")

    @property
    def sys_vars(self) -> tuple[Var, ...]:
        """The system's variables, in declaration order."""
        return tuple(v for v in self.vars if v.owner == "sys")

    def of_kind(self, kind: ClauseKind) -> tuple[Clause, ...]:
        """The clauses of one kind, in file order."""
        return tuple(c for c in self.clauses if c.kind == kind)

    def clause(self, label: str) -> Clause:
        """The clause labelled ``label``; ``KeyError`` if there is none."""
        for c in self.clauses:
            if c.label == label:
                return c
        raise KeyError(label)

    @property
    def labels(self) -> list[str]:
        """Every clause label, in file order."""
        return [c.label for c in self.clauses]

    # -- derived specs (for cores and mutation)
    def without(self, labels: Iterable[str]) -> Spec:
        """The same spec without the clauses labelled ``labels``."""
        drop = set(labels)
        return replace(self, clauses=tuple(c for c in self.clauses if c.label not in drop))

    def only(self, labels: Iterable[str]) -> Spec:
        """The same spec with only the clauses labelled ``labels`` (file order kept)."""
        keep = set(labels)
        return replace(self, clauses=tuple(c for c in self.clauses if c.label in keep))

    def with_clauses(self, clauses: Iterable[Clause]) -> Spec:
        """The same variables and params with ``clauses`` instead."""
        return replace(self, clauses=tuple(clauses))
