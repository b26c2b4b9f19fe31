"""Parser and elaborator of gaitopt's GR(1) spec language (grammar: ``grammar.lark``).

``parse(text)`` turns spec text into the ground :class:`~gaitopt.spec.model.Spec`: parameters are
fixed (defaults overridden by ``params``), arrays flattened (``l[0]`` -> ``l0``), ``define``
macros inlined, ``forall``/``exists`` expanded and constants folded. Every problem is a
:class:`~gaitopt.errors.SourceError` ``FILE:LINE:COL: message (in clause LABEL)``.

Spec text is data: it is tokenized and parsed by lark and interpreted by this module; nothing in
it is ever evaluated as Python. Explicit limits (``MAX_*`` below) bound the input size, the
nesting depth and the size of the expanded formulas, so hostile input fails fast and cleanly.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from gaitopt.errors import InputError, SourceError, UnknownNameError
from gaitopt.spec import gr1
from gaitopt.spec.model import (
    FALSE,
    TRUE,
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
    SourceLoc,
    Spec,
    Var,
)

#: the largest spec text accepted, in characters (the paper's specs are about 5 000)
MAX_TEXT_CHARS = 100_000
#: the largest .structuredslugs text accepted (machine-written, one formula per line)
MAX_SLUGS_CHARS = 1_000_000
#: the longest formula line accepted in a .structuredslugs file
MAX_SLUGS_LINE = 250_000
#: the deepest parse tree accepted (operators nested in one another)
MAX_DEPTH = 150
#: the deepest expansion accepted (nesting after ``define`` bodies are inlined)
MAX_EXPANSION_DEPTH = 300
#: the largest total number of ground expression nodes one spec may expand to
MAX_NODES = 500_000
#: the longest array (``boolean[K]``) accepted
MAX_ARRAY = 4096
#: the widest integer domain (``Int(lo..hi)``: hi - lo + 1) accepted
MAX_DOMAIN = 1 << 20
#: the largest magnitude of an integer constant, literal or folded
MAX_INT = 1 << 62

Type = Literal["bool", "int"]


@lru_cache(maxsize=1)
def _lark() -> Lark:
    grammar = (resources.files("gaitopt.spec") / "grammar.lark").read_text(encoding="utf-8")
    return Lark(grammar, parser="lalr", propagate_positions=True, maybe_placeholders=False)


# ----------------------------------------------------------------------------- helpers

_CLAUSE_HEAD = re.compile(r"\b(?:asm|gar)\s+(?:ini\s+)?([A-Za-z_][A-Za-z_0-9]*)\s*:")


def _clause_at(text: str, pos: int) -> str | None:
    """The label of the clause being written at character ``pos`` (for syntax messages)."""
    last = None
    for m in _CLAUSE_HEAD.finditer(text, 0, min(len(text), max(0, pos) + 200)):
        if m.start() > pos:
            break
        last = m
    if last is None or ";" in text[last.end() : pos]:
        return None
    return last.group(1)


def _describe_token(tok: Any) -> str:
    if isinstance(tok, Token):
        if tok.type == "$END":
            return "end of input"
        return repr(str(tok))
    return repr(tok)


def _fmt_expected(expected: Any) -> str:
    names = sorted(str(e) for e in (expected or ()))
    pretty = {
        "SEMICOLON": "';'", "COLON": "':'", "LPAR": "'('", "RPAR": "')'", "LSQB": "'['",
        "RSQB": "']'", "NAME": "a name", "INT": "a number", "CMPOP": "a comparison",
        "PLUS": "'+'", "MINUS": "'-'", "MULOP": "'*' or '%'", "AMPERSAND": "'&'",
        "VBAR": "'|'", "BANG": "'!'", "COMMA": "','", "DOT": "'.'", "EQUAL": "'='",
        "KIND": "'asm'/'gar'", "OWNER": "'env'/'sys'", "QUANT": "'forall'/'exists'",
        "TEMP": "'G'/'GF'", "$END": "end of input",
    }
    shown = sorted({pretty.get(n, "an operator" if n.startswith("__") else f"'{n.lower()}'")
                    for n in names})
    if len(shown) > 8:
        shown = [*shown[:8], "..."]
    return ", ".join(shown)


def _meta_loc(node: Any, file: str, default: SourceLoc | None = None) -> SourceLoc:
    if isinstance(node, Token):
        if node.line is not None:
            return SourceLoc(file, int(node.line), int(node.column or 0))
    elif isinstance(node, Tree):
        meta = node.meta
        if not getattr(meta, "empty", True):
            return SourceLoc(file, int(meta.line), int(meta.column))
    return default or SourceLoc(file, 0, 0)


def _tree_depth_check(tree: Tree, file: str) -> None:
    """Reject parse trees deeper than ``MAX_DEPTH`` (iteratively, before any recursion)."""
    stack: list[tuple[Any, int]] = [(tree, 1)]
    while stack:
        node, d = stack.pop()
        if d > MAX_DEPTH:
            loc = _meta_loc(node, file)
            raise SourceError(
                f"formula nested too deeply (more than {MAX_DEPTH} levels)",
                file, loc.line, loc.col,
            )
        if isinstance(node, Tree):
            stack.extend((c, d + 1) for c in node.children)


# ----------------------------------------------------------------------------- folding


def _check_int(v: int, loc: SourceLoc, clause: str | None) -> int:
    if abs(v) > MAX_INT:
        raise SourceError(f"integer {v} too large (limit 2**62)", loc.file, loc.line, loc.col,
                          clause)
    return v


def mk_not(a: Expr) -> Expr:
    """``!a``, folded for constants."""
    if isinstance(a, Const):
        return Const(not a.value)
    return Not(a)


def mk_and(args: list[Expr]) -> Expr:
    """Conjunction, folded: ``true`` operands dropped, a ``false`` operand makes it ``false``."""
    keep: list[Expr] = []
    for a in args:
        if isinstance(a, Const):
            if not a.value:
                return FALSE
            continue
        keep.append(a)
    if not keep:
        return TRUE
    if len(keep) == 1:
        return keep[0]
    return And(tuple(keep))


def mk_or(args: list[Expr]) -> Expr:
    """Disjunction, folded: ``false`` operands dropped, a ``true`` operand makes it ``true``."""
    keep: list[Expr] = []
    for a in args:
        if isinstance(a, Const):
            if a.value:
                return TRUE
            continue
        keep.append(a)
    if not keep:
        return FALSE
    if len(keep) == 1:
        return keep[0]
    return Or(tuple(keep))


def mk_implies(a: Expr, b: Expr) -> Expr:
    """``a -> b``, folded for constants."""
    if isinstance(a, Const):
        return b if a.value else TRUE
    if isinstance(b, Const):
        return TRUE if b.value else mk_not(a)
    return Implies(a, b)


def mk_iff(a: Expr, b: Expr) -> Expr:
    """``a <-> b``, folded for constants."""
    if isinstance(a, Const) and isinstance(b, Const):
        return Const(bool(a.value) == bool(b.value))
    if isinstance(a, Const):
        return b if a.value else mk_not(b)
    if isinstance(b, Const):
        return a if b.value else mk_not(a)
    return Iff(a, b)


_CMP = {
    "=": lambda x, y: x == y, "!=": lambda x, y: x != y, "<": lambda x, y: x < y,
    "<=": lambda x, y: x <= y, ">": lambda x, y: x > y, ">=": lambda x, y: x >= y,
}


def mk_cmp(op: str, a: Expr, b: Expr) -> Expr:
    """Comparison, folded when both sides are constants."""
    if isinstance(a, Const) and isinstance(b, Const):
        return Const(bool(_CMP[op](a.value, b.value)))
    return Cmp(op, a, b)  # type: ignore[arg-type]


def mk_arith(op: str, a: Expr, b: Expr) -> Expr:
    """Integer arithmetic, folded when both sides are constants (``%`` by 0 is the caller's)."""
    if isinstance(a, Const) and isinstance(b, Const):
        x, y = int(a.value), int(b.value)
        if op == "+":
            return Const(x + y)
        if op == "-":
            return Const(x - y)
        if op == "*":
            return Const(x * y)
        return Const(x % y)
    return Arith(op, a, b)  # type: ignore[arg-type]


def prime(e: Expr) -> Expr:
    """``e`` with every variable read in the next state; raises ``ValueError`` on a primed ref."""
    if isinstance(e, Const):
        return e
    if isinstance(e, Ref):
        if e.next:
            raise ValueError(e.name)
        return Ref(e.name, True)
    if isinstance(e, Not):
        return Not(prime(e.arg))
    if isinstance(e, And):
        return And(tuple(prime(a) for a in e.args))
    if isinstance(e, Or):
        return Or(tuple(prime(a) for a in e.args))
    if isinstance(e, Implies):
        return Implies(prime(e.left), prime(e.right))
    if isinstance(e, Iff):
        return Iff(prime(e.left), prime(e.right))
    if isinstance(e, Cmp):
        return Cmp(e.op, prime(e.left), prime(e.right))
    if isinstance(e, Arith):
        return Arith(e.op, prime(e.left), prime(e.right))
    raise TypeError(f"not an expression node: {e!r}")


# ----------------------------------------------------------------------------- elaboration


@dataclass(frozen=True)
class _VarDecl:
    name: str
    owner: Literal["env", "sys"]
    kind: Literal["bool", "int"]
    lo: int
    hi: int
    size: int | None  # None for a scalar, K for an array of K elements
    loc: SourceLoc


@dataclass(frozen=True)
class _Define:
    name: str
    args: tuple[str, ...]
    body: Any  # lark Tree / Token
    loc: SourceLoc


@dataclass(frozen=True)
class _Bound:
    expr: Expr
    type: Type
    primed: bool  # whether ``expr`` was built inside next(...)


class _Elaborator:
    def __init__(self, text: str, file: str, overrides: Mapping[str, int]) -> None:
        self.text = text
        self.file = file
        self.overrides = dict(overrides)
        self.params: dict[str, int] = {}
        self.param_locs: dict[str, SourceLoc] = {}
        self.vars: dict[str, _VarDecl] = {}
        self.ground_names: dict[str, str] = {}  # flattened var name -> declared name
        self.defines: dict[str, _Define] = {}
        self.out_vars: list[Var] = []
        self.ground_vars: dict[str, Var] = {}  # flattened name -> its Var
        self.clauses: list[Clause] = []
        self.name: str | None = None
        self.nodes = 0
        # per clause
        self.clause: str | None = None
        self.ref_locs: dict[tuple[str, bool], SourceLoc] = {}
        self.depth = 0
        self.define_stack: list[str] = []
        self.memo: dict[tuple[Any, ...], tuple[Expr, Type, int]] = {}
        self.lines = text.splitlines()

    # -- errors
    def err(self, msg: str, where: Any = None, loc: SourceLoc | None = None) -> SourceError:
        if loc is None:
            loc = _meta_loc(where, self.file) if where is not None else SourceLoc(self.file, 0, 0)
        return SourceError(msg, self.file, loc.line, loc.col, self.clause)

    def loc(self, node: Any, default: SourceLoc | None = None) -> SourceLoc:
        return _meta_loc(node, self.file, default)

    def declared(self, name: str) -> str | None:
        if name in self.params:
            return "parameter"
        if name in self.vars:
            return "variable"
        if name in self.defines:
            return "define"
        return None

    def new_global(self, name: str, node: Any) -> None:
        what = self.declared(name)
        if what is not None:
            raise self.err(f"{name} is already declared (as a {what})", node)

    # -- top level
    def run(self, tree: Tree) -> Spec:
        items = list(tree.children)
        declared_params = {str(it.children[1]) for it in items
                           if isinstance(it, Tree) and it.data == "param"}
        for key, value in self.overrides.items():
            if key not in declared_params:
                first = items[0] if items else None
                loc = self.loc(first, SourceLoc(self.file, 1, 1))
                valid = ", ".join(sorted(declared_params)) or "none"
                raise SourceError(
                    f"unknown parameter {key} (set to {value!r}); this spec's parameters: {valid}",
                    self.file, loc.line, loc.col,
                )
        for it in items:
            if not isinstance(it, Tree):
                continue
            kind = it.data
            if kind == "header":
                self.name = str(it.children[0])
            elif kind == "param":
                self.do_param(it)
            elif kind == "vardecl":
                self.do_var(it)
            elif kind == "define":
                self.do_define(it)
            elif kind == "clause":
                self.do_clause(it)
        if not self.out_vars and not self.clauses:
            # an empty (or comment-only) file is a mistake, not the trivial game it would
            # elaborate to (realizable with one state)
            raise SourceError("the spec declares no variables and no clauses (is the file "
                              "empty?)", self.file, 1, 1)
        name = self.name or Path(self.file).stem or "spec"
        return Spec(name=name, vars=tuple(self.out_vars), clauses=tuple(self.clauses),
                    params=dict(self.params), file=self.file)

    def const_int(self, node: Any, what: str) -> int:
        e, t = self.ex(node, {}, False)
        if t != "int" or not isinstance(e, Const) or isinstance(e.value, bool):
            raise self.err(f"{what} must be a constant integer expression", node)
        return int(e.value)

    def do_param(self, it: Tree) -> None:
        ptype, name_tok, default = it.children
        name = str(name_tok)
        self.new_global(name, name_tok)
        lo: int | None = None
        hi: int | None = None
        if isinstance(ptype, Tree) and ptype.data == "ptype_range":
            lo = self.const_int(ptype.children[0], f"lower bound of parameter {name}")
            hi = self.const_int(ptype.children[1], f"upper bound of parameter {name}")
        loc = self.loc(name_tok)
        if name in self.overrides:
            value: Any = self.overrides[name]
            if isinstance(value, bool) or not isinstance(value, int):
                raise self.err(f"parameter {name}: bad value {value!r} (an integer is needed)",
                               loc=loc)
            origin = f"{name}={value} (set)"
        else:
            value = self.const_int(default, f"default of parameter {name}")
            origin = f"{name}={value} (default)"
        if abs(value) > MAX_INT:
            raise self.err(f"parameter {origin}: too large", loc=loc)
        if lo is not None and hi is not None and not lo <= value <= hi:
            raise self.err(f"parameter {origin} out of its range {lo}..{hi}", loc=loc)
        self.params[name] = int(value)
        self.param_locs[name] = loc

    def do_var(self, it: Tree) -> None:
        owner_tok, vtype, name_tok = it.children
        name = str(name_tok)
        self.new_global(name, name_tok)
        owner: Literal["env", "sys"] = "env" if str(owner_tok) == "env" else "sys"
        loc = self.loc(name_tok)
        dims: Any = None
        kind: Literal["bool", "int"]
        if vtype.data == "vtype_bool":
            kind, lo, hi = "bool", 0, 1
            if vtype.children:
                dims = vtype.children[0]
        else:
            kind = "int"
            lo = self.const_int(vtype.children[0], f"lower bound of {name}")
            hi = self.const_int(vtype.children[1], f"upper bound of {name}")
            if hi < lo:
                raise self.err(f"empty domain {lo}..{hi} for {name}", vtype)
            if hi - lo + 1 > MAX_DOMAIN:
                raise self.err(f"domain {lo}..{hi} of {name} too wide (limit {MAX_DOMAIN} values)",
                               vtype)
            if len(vtype.children) > 2:
                dims = vtype.children[2]
        size: int | None = None
        if dims is not None:
            size = self.const_int(dims.children[0], f"size of array {name}")
            if not 1 <= size <= MAX_ARRAY:
                raise self.err(f"array {name} has size {size}; it must be in 1..{MAX_ARRAY}", dims)
        decl = _VarDecl(name, owner, kind, lo, hi, size, loc)
        self.vars[name] = decl
        ground = [name] if size is None else [f"{name}{k}" for k in range(size)]
        for g in ground:
            if g in self.ground_names or (g != name and self.declared(g)):
                other = self.ground_names.get(g, g)
                raise self.err(f"variable {g} (from {name}) clashes with {other}", name_tok)
            self.ground_names[g] = name
            self.out_vars.append(Var(g, owner, kind, lo, hi, loc))
            self.ground_vars[g] = self.out_vars[-1]

    def do_define(self, it: Tree) -> None:
        name_tok = it.children[0]
        name = str(name_tok)
        self.new_global(name, name_tok)
        args: tuple[str, ...] = ()
        body = it.children[-1]
        if len(it.children) == 3:
            args = tuple(str(a) for a in it.children[1].children)
            if len(set(args)) != len(args):
                raise self.err(f"define {name} repeats an argument name", it.children[1])
            for a in args:
                if self.declared(a):
                    raise self.err(f"argument {a} of define {name} shadows a {self.declared(a)}",
                                   it.children[1])
        self.defines[name] = _Define(name, args, body, self.loc(name_tok))

    def do_clause(self, it: Tree) -> None:
        kind_tok = it.children[0]
        ini = len(it.children) == 4 and isinstance(it.children[1], Token) \
            and it.children[1].type == "INI"
        label_tok = it.children[2] if ini else it.children[1]
        body = it.children[-1]
        label = str(label_tok)
        self.clause = label
        self.ref_locs = {}
        self.define_stack = []
        self.depth = 0
        if any(c.label == label for c in self.clauses):
            raise self.err(f"duplicate clause label {label}", label_tok)
        side = "env" if str(kind_tok) == "asm" else "sys"
        # strip the top-level temporal operator to find the GR(1) kind
        temporal = None
        inner = body
        if isinstance(body, Tree) and body.data == "temporal":
            op = str(body.children[0])
            inner = body.children[1]
            if op == "G" and isinstance(inner, Tree) and inner.data == "temporal" \
                    and str(inner.children[0]) == "F":
                op, inner = "GF", inner.children[1]
            if op == "F":
                raise self.err("F (eventually) alone is outside GR(1); use GF (always "
                               "eventually) for a goal", body)
            temporal = op
        if ini and temporal is not None:
            raise self.err(f"'ini' clause {label} cannot start with {temporal}", body)
        kind: ClauseKind
        if temporal is None:
            kind = "env_init" if side == "env" else "sys_init"
        elif temporal == "G":
            kind = "env_safety" if side == "env" else "sys_safety"
        else:
            kind = "env_liveness" if side == "env" else "sys_liveness"
        formula, t = self.ex(inner, {}, False)
        if t != "bool":
            raise self.err(f"clause {label} is an integer expression, not a formula", inner)
        self.check_gr1(kind, formula, body)
        loc = self.loc(it)
        text = ""
        if not getattr(it.meta, "empty", True):
            text = " ".join(self.text[it.meta.start_pos : it.meta.end_pos].split())
        self.clauses.append(Clause(label, kind, formula, loc, self.note_above(loc.line), text))
        self.clause = None

    def note_above(self, line: int) -> str:
        """The ``//!`` comment lines directly above ``line`` (1-based), joined: the clause note."""
        out: list[str] = []
        i = line - 2
        while i >= 0:
            s = self.lines[i].strip()
            if s.startswith("//!"):
                out.append(s[3:].strip())
                i -= 1
            else:
                break
        return " ".join(reversed(out))

    def check_gr1(self, kind: ClauseKind, formula: Expr, body: Any) -> None:
        # the rules live in gr1.placement_problem; here we only locate the offending reference
        found = gr1.placement_problem(kind, self.ref_locs, self.ground_vars)
        if found is not None:
            msg, key = found
            raise self.err(msg, loc=self.ref_locs[key])

    # -- expressions
    def count(self, node: Any, n: int = 1) -> None:
        self.nodes += n
        if self.nodes > MAX_NODES:
            raise self.err(f"spec expands to more than {MAX_NODES} formula nodes", node)

    def ex(self, node: Any, scope: dict[str, _Bound], nxt: bool) -> tuple[Expr, Type]:
        self.depth += 1
        if self.depth > MAX_EXPANSION_DEPTH:
            raise self.err(f"formula nests too deeply after expanding defines (more than "
                           f"{MAX_EXPANSION_DEPTH} levels)", node)
        try:
            self.count(node)
            return self._ex(node, scope, nxt)
        finally:
            self.depth -= 1

    def want(self, node: Any, got: tuple[Expr, Type], t: Type, what: str) -> Expr:
        if got[1] != t:
            need = "a boolean formula" if t == "bool" else "an integer expression"
            have = "an integer" if got[1] == "int" else "a boolean"
            raise self.err(f"type error: {what} needs {need}, got {have}", node)
        return got[0]

    def _ex(self, node: Any, scope: dict[str, _Bound], nxt: bool) -> tuple[Expr, Type]:
        if isinstance(node, Token):
            # a bare INT or NAME that lark inlined (e.g. in ``sum`` positions)
            if node.type == "INT":
                return Const(_check_int(int(node), self.loc(node), self.clause)), "int"
            if node.type == "NAME":
                return self.ex_name(node, scope, nxt)
            raise self.err(f"unexpected token {str(node)!r}", node)
        d = node.data
        ch = node.children
        if d == "num":
            v = int(ch[0])
            return Const(_check_int(v, self.loc(node), self.clause)), "int"
        if d == "true":
            return TRUE, "bool"
        if d == "false":
            return FALSE, "bool"
        if d == "name":
            return self.ex_name(ch[0], scope, nxt)
        if d == "index":
            return self.ex_index(node, scope, nxt)
        if d == "call":
            return self.ex_call(node, scope, nxt)
        if d == "next":
            if nxt:
                raise self.err("next inside next (outside GR(1))", node)
            return self.ex(ch[0], scope, True)
        if d == "not_":
            a = self.want(ch[0], self.ex(ch[0], scope, nxt), "bool", "'!'")
            return mk_not(a), "bool"
        if d in ("and_", "or_"):
            op = "'&'" if d == "and_" else "'|'"
            args = [self.want(c, self.ex(c, scope, nxt), "bool", op) for c in ch]
            return (mk_and(args) if d == "and_" else mk_or(args)), "bool"
        if d == "imp":
            args = [self.want(c, self.ex(c, scope, nxt), "bool", "'->'") for c in ch]
            acc = args[-1]
            for a in reversed(args[:-1]):
                acc = mk_implies(a, acc)
            return acc, "bool"
        if d == "iff":
            args = [self.want(c, self.ex(c, scope, nxt), "bool", "'<->'") for c in ch]
            acc = args[0]
            for a in args[1:]:
                acc = mk_iff(acc, a)
            return acc, "bool"
        if d == "cmp":
            return self.ex_cmp(node, scope, nxt)
        if d in ("sum", "product"):
            acc = self.want(ch[0], self.ex(ch[0], scope, nxt), "int", "arithmetic")
            for i in range(1, len(ch), 2):
                op = str(ch[i])
                rhs_node = ch[i + 1]
                rhs = self.want(rhs_node, self.ex(rhs_node, scope, nxt), "int", f"'{op}'")
                if op == "%" and not isinstance(rhs, Const):
                    # a variable divisor could be 0, where the ground model has no value
                    # (evaluate raises, the BDD encoder refuses): only constant divisors
                    raise self.err("'%' needs a constant divisor (a parameter or a quantified "
                                   "variable); a variable divisor could be 0", rhs_node)
                if op in ("%", "/") and isinstance(rhs, Const) and int(rhs.value) == 0:
                    raise self.err("division by zero" if op == "/" else "modulo by zero",
                                   rhs_node)
                if op == "/":
                    # floor division exists for constant expressions only (parameters,
                    # indices): the ground model has no division
                    if not isinstance(acc, Const) or not isinstance(rhs, Const):
                        raise self.err("'/' is only for constant expressions (parameters, "
                                       "quantified variables)", ch[i])
                    acc = Const(int(acc.value) // int(rhs.value))
                    continue
                acc = mk_arith(op, acc, rhs)
                if isinstance(acc, Const):
                    _check_int(int(acc.value), self.loc(node), self.clause)
            return acc, "int"
        if d == "negate":
            a = self.want(ch[1], self.ex(ch[1], scope, nxt), "int", "unary '-'")
            return mk_arith("-", Const(0), a), "int"
        if d == "quant":
            return self.ex_quant(node, scope, nxt)
        if d == "temporal":
            op = str(ch[0])
            raise self.err(f"temporal operator {op} nested inside a formula (outside GR(1)); "
                           f"G, GF may only start a clause", node)
        raise self.err(f"unsupported construct {d}", node)

    def ref(self, name: str, nxt: bool, node: Any) -> Ref:
        key = (name, nxt)
        if key not in self.ref_locs:
            self.ref_locs[key] = self.loc(node)
        return Ref(name, nxt)

    def ex_name(self, tok: Any, scope: dict[str, _Bound], nxt: bool) -> tuple[Expr, Type]:
        name = str(tok)
        if name in scope:
            b = scope[name]
            if nxt and not b.primed:
                try:
                    return prime(b.expr), b.type
                except ValueError:
                    raise self.err("next inside next (outside GR(1))", tok) from None
            return b.expr, b.type
        if name in self.params:
            return Const(self.params[name]), "int"
        if name in self.defines:
            return self.expand_define(self.defines[name], [], tok, scope, nxt)
        if name in self.vars:
            v = self.vars[name]
            if v.size is not None:
                raise self.err(f"{name} is an array of {v.size}; index it, e.g. {name}[0]", tok)
            return self.ref(name, nxt, tok), v.kind
        raise self.err(f"undeclared name {name}", tok)

    def ex_index(self, node: Tree, scope: dict[str, _Bound], nxt: bool) -> tuple[Expr, Type]:
        name_tok, idx_node = node.children
        name = str(name_tok)
        v = self.vars.get(name)
        if v is None:
            if self.declared(name) or name in scope:
                raise self.err(f"{name} is not an array variable", name_tok)
            raise self.err(f"undeclared name {name}", name_tok)
        if v.size is None:
            raise self.err(f"{name} is not an array; write {name} without an index", name_tok)
        idx = self.want(idx_node, self.ex(idx_node, scope, False), "int", "an array index")
        if not isinstance(idx, Const):
            raise self.err(f"index of {name} must be constant (a parameter or a quantified "
                           f"variable)", idx_node)
        k = int(idx.value)
        if not 0 <= k < v.size:
            raise self.err(f"index {k} out of range 0..{v.size - 1} of {name}", idx_node)
        return self.ref(f"{name}{k}", nxt, node), v.kind

    def ex_call(self, node: Tree, scope: dict[str, _Bound], nxt: bool) -> tuple[Expr, Type]:
        name_tok = node.children[0]
        name = str(name_tok)
        d = self.defines.get(name)
        if d is None:
            if self.declared(name):
                raise self.err(f"{name} is a {self.declared(name)}, not a define with "
                               f"arguments", name_tok)
            raise self.err(f"undeclared name {name}", name_tok)
        return self.expand_define(d, list(node.children[1:]), name_tok, scope, nxt)

    def expand_define(self, d: _Define, arg_nodes: list[Any], where: Any,
                      scope: dict[str, _Bound], nxt: bool) -> tuple[Expr, Type]:
        if len(arg_nodes) != len(d.args):
            raise self.err(f"define {d.name} takes {len(d.args)} argument(s), got "
                           f"{len(arg_nodes)}", where)
        if d.name in self.define_stack:
            chain = " -> ".join([*self.define_stack, d.name])
            raise self.err(f"recursive define: {chain}", where)
        inner: dict[str, _Bound] = {}
        for a, n in zip(d.args, arg_nodes, strict=True):
            e, t = self.ex(n, scope, nxt)
            inner[a] = _Bound(e, t, nxt)
        # Expansions with constant arguments are memoized (the ground tree is shared) and
        # charged their full size again at each use, so define chains that double the formula
        # hit MAX_NODES at once instead of after minutes of work.
        key = None
        consts = [b.expr for b in inner.values() if isinstance(b.expr, Const)]
        if len(consts) == len(inner):
            key = (d.name, nxt, tuple((c.value, type(c.value)) for c in consts))
            hit = self.memo.get(key)
            if hit is not None:
                self.count(where, hit[2])
                return hit[0], hit[1]
        self.define_stack.append(d.name)
        before = self.nodes
        try:
            e, t = self.ex(d.body, inner, nxt)
        finally:
            self.define_stack.pop()
        if key is not None:
            self.memo[key] = (e, t, self.nodes - before)
        return e, t

    def ex_cmp(self, node: Tree, scope: dict[str, _Bound], nxt: bool) -> tuple[Expr, Type]:
        ln, op_tok, rn = node.children
        op = str(op_tok)
        le, lt = self.ex(ln, scope, nxt)
        re_, rt = self.ex(rn, scope, nxt)
        if lt != rt:
            raise self.err(f"type error: '{op}' compares an integer with a boolean", op_tok)
        if lt == "bool" and op not in ("=", "!="):
            raise self.err(f"type error: '{op}' needs integers, got booleans", op_tok)
        for var_side, const_side, n in ((le, re_, rn), (re_, le, ln)):
            if isinstance(var_side, Ref) and isinstance(const_side, Const) and lt == "int":
                decl = self.vars[self.ground_names[var_side.name]]
                val = int(const_side.value)
                if not decl.lo <= val <= decl.hi:
                    raise self.err(f"type error: value {val} out of range {decl.lo}..{decl.hi} "
                                   f"of {var_side.name}", n)
        return mk_cmp(op, le, re_), "bool"

    def ex_quant(self, node: Tree, scope: dict[str, _Bound], nxt: bool) -> tuple[Expr, Type]:
        q_tok, name_tok, lo_n, hi_n, body = node.children
        name = str(name_tok)
        if self.declared(name):
            raise self.err(f"quantified variable {name} shadows a {self.declared(name)}",
                           name_tok)
        lo = self.want(lo_n, self.ex(lo_n, scope, False), "int", "a range bound")
        hi = self.want(hi_n, self.ex(hi_n, scope, False), "int", "a range bound")
        if not isinstance(lo, Const) or not isinstance(hi, Const):
            raise self.err("quantifier range bounds must be constant", lo_n)
        a, b = int(lo.value), int(hi.value)
        if b - a + 1 > MAX_NODES:
            raise self.err(f"quantifier range {a}..{b} too large", lo_n)
        parts: list[Expr] = []
        for k in range(a, b + 1):
            inner = dict(scope)
            inner[name] = _Bound(Const(k), "int", nxt)
            parts.append(self.want(body, self.ex(body, inner, nxt), "bool", str(q_tok)))
        return (mk_and(parts) if str(q_tok) == "forall" else mk_or(parts)), "bool"


# ----------------------------------------------------------------------------- public API


def parse(text: str, file: str = "<string>", params: Mapping[str, int] | None = None) -> Spec:
    """Parse spec text into a ground :class:`Spec`.

    ``file`` names the source in messages; ``params`` overrides parameter defaults
    (``{"M": 4, "N": 64}``). Raises :class:`SourceError` (``FILE:LINE:COL: message (in clause
    LABEL)``) for every problem in the text or in ``params``.
    """
    if not isinstance(text, str):
        raise InputError("text", type(text).__name__, "spec text must be a str", "spec.parse")
    if len(text) > MAX_TEXT_CHARS:
        raise SourceError(f"spec text too large ({len(text)} characters; limit "
                          f"{MAX_TEXT_CHARS})", file, 1, 1)
    try:
        tree = _lark().parse(text)
    except UnexpectedInput as exc:
        raise _syntax_error(exc, text, file) from None
    _tree_depth_check(tree, file)
    try:
        return _Elaborator(text, file, params or {}).run(tree)
    except RecursionError:
        raise SourceError("formula nested too deeply", file, 1, 1) from None


def _syntax_error(exc: UnexpectedInput, text: str, file: str) -> SourceError:
    line = int(getattr(exc, "line", 0) or 0)
    col = int(getattr(exc, "column", 0) or 0)
    pos = int(getattr(exc, "pos_in_stream", 0) or 0)
    if isinstance(exc, UnexpectedCharacters):
        ch = text[pos] if 0 <= pos < len(text) else "?"
        msg = f"syntax error: unexpected character {ch!r}"
    elif isinstance(exc, UnexpectedEOF):
        msg = "syntax error: unexpected end of input"
        line, col = _end_pos(text)
        pos = len(text)
    elif isinstance(exc, UnexpectedToken):
        tok = exc.token
        if tok.type == "$END":
            msg = "syntax error: unexpected end of input"
            line, col = _end_pos(text)
            pos = len(text)
        else:
            msg = f"syntax error: unexpected {_describe_token(tok)}"
        exp = _fmt_expected(exc.expected)
        if exp:
            msg += f"; expected {exp}"
    else:
        msg = "syntax error"
    return SourceError(msg, file, line, col, _clause_at(text, pos))


def _end_pos(text: str) -> tuple[int, int]:
    lines = text.split("\n")
    return len(lines), len(lines[-1]) + 1


def spec_names() -> list[str]:
    """The names of the spec files shipped in the ``gaitopt_specs`` package (without ``.gr1``;
    the test variants as ``variants/NAME``)."""
    root = resources.files("gaitopt_specs")
    names = [p.name[: -len(".gr1")] for p in root.iterdir() if p.name.endswith(".gr1")]
    variants = root / "variants"
    if variants.is_dir():
        names += [f"variants/{p.name[: -len('.gr1')]}" for p in variants.iterdir()
                  if p.name.endswith(".gr1")]
    return sorted(names)


def resolve(path_or_name: str | Path) -> Path:
    """The file a spec argument names: an existing path, or a shipped spec name.

    ``"gait_controller"`` -> ``specs/gait_controller.gr1`` (package ``gaitopt_specs``);
    ``"variants/p3_as_printed"`` -> ``specs/variants/p3_as_printed.gr1``. Raises
    :class:`~gaitopt.errors.UnknownNameError` listing the shipped names otherwise.
    """
    p = Path(path_or_name)
    if p.is_file():
        return p
    name = str(path_or_name)
    looks_like_path = name.endswith(tuple(_EXT_FORMAT)) or name.startswith((".", "/"))
    if not looks_like_path:
        root = resources.files("gaitopt_specs")
        cand = root.joinpath(*f"{name}.gr1".split("/"))
        if cand.is_file():
            return Path(str(cand))
    if p.exists():  # a directory, a device, a FIFO: never read it as spec text
        what = "is a directory" if p.is_dir() else "is not a regular file"
        raise InputError("spec", name, f"{what}; a spec is a file (.gr1, .structuredslugs, "
                         ".slugsin, .spc) or a shipped spec name", "spec path or name")
    if looks_like_path or (p.parent.is_dir() and str(p.parent) != "."):
        raise InputError("spec", name, "no such file (shipped specs: "
                         f"{', '.join(spec_names())})", "spec path or name")
    raise UnknownNameError("spec", name, spec_names(), "spec path or name")


#: the spec formats :func:`load` reads, by the name ``--from`` takes
FORMATS = ("gr1", "structuredslugs", "slugsin", "spc")
_EXT_FORMAT = {".gr1": "gr1", ".structuredslugs": "structuredslugs", ".slugsin": "slugsin",
               ".spc": "spc"}
_SLUGS_SECTION = re.compile(r"\[[A-Za-z_ ]+\]\s*(#.*)?$")
_SPC_SECTION = re.compile(r"(ENV|SYS|ENVINIT|SYSINIT|ENVTRANS|SYSTRANS|ENVGOAL|SYSGOAL):")
_NATIVE_START = re.compile(r"(spec|param|env|sys|define|asm|gar)(?![A-Za-z_0-9])")


def detect_format(text: str, file: str = "<string>") -> str:
    """The format of spec ``text`` by its content: ``[SECTION]`` lines are slugs'
    (``structuredslugs``, whose reader also reads ``slugsin``), gr1c's ``ENV:``/``SYS:``/...
    section heads ``spc``, anything else gaitopt's own language (``gr1``). The first line that
    is neither blank nor a comment decides; a file with none goes by its extension."""
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith(("#", "//", "/*", "*")):
            continue
        if _SLUGS_SECTION.match(line):
            return "slugsin" if file.endswith(".slugsin") else "structuredslugs"
        if _SPC_SECTION.match(raw):
            return "spc"
        return "gr1"
    return _EXT_FORMAT.get(Path(file).suffix, "gr1")


def _first_construct(text: str) -> tuple[int, str]:
    """The first line that is neither blank nor a comment, and its first word."""
    for k, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line and not line.startswith(("#", "//", "/*", "*")):
            return k, line.split()[0][:40]
    return 1, ""


def load(path_or_name: str | Path, params: Mapping[str, int] | None = None,
         fmt: str | None = None) -> Spec:
    """Load a spec by path or by shipped name, in any format gaitopt reads (:data:`FORMATS`).

    The format is detected from the content (:func:`detect_format`); ``fmt`` (``--from``)
    forces one. ``params`` overrides parameter defaults of a ``.gr1`` spec; the other formats
    are ground, so there ``params`` must be empty or equal to the parameters the file records
    (a strategy file's ``params``). Raises :class:`~gaitopt.errors.SourceError` for problems in
    the file (a file in no format gaitopt reads gets one line naming its first construct),
    ``InputError`` for an unknown name or format, or an unreadable file.
    """
    if fmt is not None and fmt not in FORMATS:
        raise UnknownNameError("format", fmt, list(FORMATS), "--from")
    path = resolve(path_or_name)
    limit = MAX_SLUGS_CHARS * 4  # bytes: the longest text accepted, in 4-byte UTF-8
    try:
        size = path.stat().st_size
        if size > limit:  # checked before reading: a huge file is never loaded into memory
            raise SourceError(f"spec file too large ({size} bytes; limit {limit})", str(path),
                              1, 1)
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError("spec", str(path), f"cannot read: {exc.strerror}", "spec.load") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SourceError(f"not UTF-8 text (byte {exc.start})", str(path), 1, 1) from None
    return read_text(text, str(path), params, fmt)


def read_text(text: str, file: str = "<string>", params: Mapping[str, int] | None = None,
              fmt: str | None = None) -> Spec:
    """Spec ``text`` in format ``fmt`` (detected when None) as a ground :class:`Spec`; see
    :func:`load`."""
    forced = fmt is not None
    fmt = fmt or detect_format(text, file)
    if fmt == "gr1":
        try:
            return parse(text, file=file, params=params)
        except SourceError as exc:
            line, word = _first_construct(text)
            # a .gr1 file, or one that starts like gaitopt's language, gets the parser's error
            if forced or file.endswith(".gr1") or not exc.message.startswith("syntax error") \
                    or _NATIVE_START.match(word):
                raise
            raise SourceError(
                f"not a spec format gaitopt reads: {word!r} starts no .gr1 item, and the file "
                "has no slugs [SECTION] or gr1c ENV:/SYS: heads (formats: "
                f"{', '.join(FORMATS)}; --from forces one)", file, line, 1) from None
    if fmt == "spc":
        from gaitopt.spec.spc import read_spc

        spec = read_spc(text, file=file)
    else:
        from gaitopt.spec.interchange import read_structuredslugs

        spec = read_structuredslugs(text, file=file)
    if params and dict(params) != dict(spec.params):
        raise InputError("params", dict(params), f"a {fmt} file is ground: it has no "
                         f"parameters to set (it records {dict(spec.params) or 'none'})", file)
    return spec
