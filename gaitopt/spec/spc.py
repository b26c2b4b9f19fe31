"""Reading gr1c's ``.spc`` format into a ground :class:`~gaitopt.spec.model.Spec`.

The format (gr1c's ``src/gr1c_parse.y``): ``ENV:``/``SYS:`` declare variables, booleans by
name and integers as ``x [0,n]``, each list ended by ``;``; ``ENVINIT:``/``SYSINIT:`` hold one
formula; ``ENVTRANS:``/``SYSTRANS:`` safety formulas ``[](...)`` joined by ``&``;
``ENVGOAL:``/``SYSGOAL:`` goals ``[]<>(...)`` joined by ``&``; every section ends with ``;``
and may be empty. Formulas use ``! & | -> <->``, ``True``/``False``, ``x'`` for next values and
comparisons of a variable with a number (``x' >= 2``); ``&`` and ``|`` share one precedence
level and associate to the left, as in gr1c. ``#`` starts a comment.

Each ``[]``/``[]<>`` item is one clause; an init formula is split into its top-level conjuncts.
A comment line holding a single identifier labels the item (or conjunct) on the line below it,
and the ``# gaitopt spec|param|order|clauses`` comments that :func:`gaitopt.spec.interchange.
to_spc` writes restore name, parameters and orders, so gaitopt's own ``.spc`` output reads back
as the same spec (up to the rewriting the writer needed). Unlabelled clauses are ``ENVTRANS_1``
and so on. Goals may read next values (a goal over transitions), which gr1c itself does not.
"""

from __future__ import annotations

import re
from functools import lru_cache
from importlib import resources
from typing import Literal

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedInput

from gaitopt.errors import SourceError
from gaitopt.spec import gr1
from gaitopt.spec.interchange import SpecMeta
from gaitopt.spec.model import (
    And,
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
from gaitopt.spec.parser import MAX_DEPTH, MAX_DOMAIN, MAX_NODES, MAX_SLUGS_CHARS

_KIND: dict[str, ClauseKind] = {
    "ENVINIT": "env_init", "SYSINIT": "sys_init", "ENVTRANS": "env_safety",
    "SYSTRANS": "sys_safety", "ENVGOAL": "env_liveness", "SYSGOAL": "sys_liveness",
}
_LABEL = re.compile(r"\s*#\s*([A-Za-z_][A-Za-z_0-9]*)\s*$")
_SECTION = re.compile(r"^([A-Z]+):")


@lru_cache(maxsize=1)
def _lark() -> Lark:
    grammar = (resources.files("gaitopt.spec") / "spc.lark").read_text(encoding="utf-8")
    # the basic lexer: a section keyword is always one, so a missing ';' is reported there
    return Lark(grammar, parser="lalr", lexer="basic", propagate_positions=True,
                maybe_placeholders=False)


def _pos(node: object) -> tuple[int, int]:
    if isinstance(node, Token):
        return int(node.line or 0), int(node.column or 0)
    if isinstance(node, Tree) and not getattr(node.meta, "empty", True):
        return int(node.meta.line), int(node.meta.column)
    return 0, 0


class _Reader:
    def __init__(self, text: str, file: str) -> None:
        self.text, self.file = text, file
        self.vars: dict[str, Var] = {}
        self.order: list[str] = []
        self.clauses: list[Clause] = []
        self.labels_at: dict[int, str] = {}  # line -> the label written just above it
        self.counts: dict[str, int] = {}
        self.seen_init: set[str] = set()
        self.label = ""
        self.nodes = 0

    def err(self, msg: str, node: object, label: str | None = None) -> SourceError:
        line, col = _pos(node)
        return SourceError(msg, self.file, line, col, label)

    # -- declarations
    def decl(self, d: Tree, owner: Literal["env", "sys"]) -> None:
        name_tok = d.children[0]
        name = str(name_tok)
        if name in self.vars:
            raise self.err(f"variable {name} declared twice", name_tok)
        line, col = _pos(name_tok)
        loc = SourceLoc(self.file, line, col)
        if len(d.children) == 1:
            self.vars[name] = Var(name, owner, "bool", 0, 1, loc)
        else:
            lo, hi = int(str(d.children[1])), int(str(d.children[2]))
            if lo != 0:
                raise self.err(f"domain [{lo},{hi}] of {name}: gr1c's lower bound must be 0",
                               d.children[1])
            if hi - lo + 1 > MAX_DOMAIN:
                raise self.err(f"domain [{lo},{hi}] of {name} too wide (limit {MAX_DOMAIN} "
                               "values)", d.children[2])
            self.vars[name] = Var(name, owner, "int", lo, hi, loc)
        self.order.append(name)

    # -- formulas
    def ex(self, node: object, depth: int = 0) -> Expr:
        self.nodes += 1
        if self.nodes > MAX_NODES or depth > MAX_DEPTH:
            raise self.err("formula too large or nested too deeply", node, self.label)
        if not isinstance(node, Tree):
            raise self.err(f"unexpected {str(node)!r}", node, self.label)
        d, ch = node.data, node.children
        if d == "true":
            return Const(True)
        if d == "false":
            return Const(False)
        if d in ("var", "cmp"):
            name = str(ch[0])
            primed = len(ch) > 1 and isinstance(ch[1], Token) and ch[1].type == "PRIME"
            v = self.vars.get(name)
            if v is None:
                raise self.err(f"undeclared variable {name}", ch[0], self.label)
            ref = Ref(name, primed)
            if d == "var":
                if v.kind != "bool":
                    raise self.err(f"type error: integer {name} used as a formula (compare it "
                                   "with a number)", ch[0], self.label)
                return ref
            op, num = str(ch[-2]), int(str(ch[-1]))
            if v.kind == "bool":
                if op not in ("=", "!=") or num not in (0, 1):
                    raise self.err(f"type error: boolean {name} compared with {op} {num}",
                                   ch[-2], self.label)
                return ref if (op == "=") == (num == 1) else Not(ref)
            if not v.lo <= num <= v.hi:
                raise self.err(f"type error: value {num} out of range [{v.lo},{v.hi}] of "
                               f"{name}", ch[-1], self.label)
            return Cmp(op, ref, Const(num))  # type: ignore[arg-type]
        if d == "not_":
            return Not(self.ex(ch[-1], depth + 1))
        if d == "paren":
            return self.ex(ch[0], depth + 1)
        if d == "eventually":
            raise self.err("<> (eventually) inside a formula is outside GR(1); goals are "
                           "[]<> items of ENVGOAL/SYSGOAL", ch[0], self.label)
        if d in ("bin", "imp", "iff"):
            acc = self.ex(ch[0], depth + 1)
            for i in range(1, len(ch), 2):
                op, rhs = str(ch[i]), self.ex(ch[i + 1], depth + 1)
                if op == "&":
                    acc = And((acc, rhs))
                elif op == "|":
                    acc = Or((acc, rhs))
                elif op == "->":
                    acc = Implies(acc, rhs)
                else:
                    acc = Iff(acc, rhs)
            return acc
        raise self.err(f"unsupported construct {d}", node, self.label)

    # -- clauses
    def clause(self, sec: str, node: object, formula_node: object | None = None) -> None:
        kind = _KIND[sec]
        line, col = _pos(node)
        label = self.labels_at.get(line)
        if label is None:
            self.counts[sec] = self.counts.get(sec, 0) + 1
            label = f"{sec}_{self.counts[sec]}"
        if any(c.label == label for c in self.clauses):
            raise self.err(f"duplicate clause label {label}", node, label)
        self.label = label
        f = self.ex(formula_node if formula_node is not None else node)
        msg = gr1.clause_problem(kind, f, self.vars)
        if msg:
            raise SourceError(msg, self.file, line, col, label)
        text = ""
        if isinstance(node, Tree) and not getattr(node.meta, "empty", True):
            text = " ".join(self.text[node.meta.start_pos:node.meta.end_pos].split())
        self.clauses.append(Clause(label, kind, f, SourceLoc(self.file, line, col), "", text))

    def conjuncts(self, node: object) -> list[object]:
        """The top-level ``&`` operands of an init formula (gr1c's ``&``/``|`` chain)."""
        if isinstance(node, Tree) and node.data == "bin":
            ch = node.children
            ops = [str(ch[i]) for i in range(1, len(ch), 2)]
            if all(o == "&" for o in ops):
                return [ch[i] for i in range(0, len(ch), 2)]
            last_or = max(i for i, o in enumerate(ops) if o == "|")
            if all(o == "&" for o in ops[last_or + 1:]) and last_or + 1 < len(ops):
                head: object = Tree("bin", ch[: 2 * last_or + 3], node.meta)
                return [head, *(ch[2 * i + 2] for i in range(last_or + 1, len(ops)))]
        return [node]


def read_spc(text: str, file: str = "<string>") -> Spec:
    """Read gr1c's ``.spc`` text (see the module docstring) into a ground :class:`Spec`.

    Problems raise :class:`SourceError` ``FILE:LINE:COL: message (in clause LABEL)``.
    """
    if len(text) > MAX_SLUGS_CHARS:
        raise SourceError(f"input too large ({len(text)} characters; limit {MAX_SLUGS_CHARS})",
                          file, 1, 1)
    r = _Reader(text, file)
    meta = SpecMeta()
    pending: str | None = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        if meta.read(raw, file, lineno):
            continue
        lm = _LABEL.match(raw)
        if lm:
            pending = lm.group(1)
            continue
        stripped = raw.split("#", 1)[0].strip()
        if not stripped or stripped.startswith("#"):
            continue
        sm = _SECTION.match(raw)
        if sm and sm.group(1) not in ("ENV", "SYS", *_KIND):
            raise SourceError(f"unknown section {sm.group(1)}:; gr1c's sections are ENV:, SYS:, "
                              + ", ".join(f"{k}:" for k in _KIND), file, lineno, 1)
        if pending is not None:
            r.labels_at[lineno] = pending
            pending = None
    try:
        tree = _lark().parse(text)
    except UnexpectedInput as exc:
        line = int(getattr(exc, "line", 0) or 0)
        col = int(getattr(exc, "column", 0) or 0)
        tok = getattr(exc, "token", None)
        if tok is not None and getattr(tok, "type", "") == "$END":
            what = "unexpected end of input (a section lacks its ';'?)"
        elif tok is not None and getattr(tok, "type", "").endswith(("VARS", "SEC")):
            what = f"unexpected {str(tok)!r} (the section before it lacks its ';'?)"
        elif tok is not None:
            what = f"unexpected {str(tok)!r}"
        else:
            pos = int(getattr(exc, "pos_in_stream", 0) or 0)
            what = f"unexpected character {text[pos]!r}" if 0 <= pos < len(text) else \
                "unexpected input"
        raise SourceError(f"syntax error: {what}", file, line, col) from None
    for sec in tree.children:
        if not isinstance(sec, Tree):
            continue
        head = sec.children[0]
        key = str(head).rstrip(":")
        if sec.data in ("envvars", "sysvars"):
            owner: Literal["env", "sys"] = "env" if sec.data == "envvars" else "sys"
            for d in sec.children[1:]:
                if isinstance(d, Tree):
                    r.decl(d, owner)
            continue
        body = sec.children[1:]
        if sec.data == "init":
            if key in r.seen_init:
                raise SourceError(f"duplicate {key}", file, *_pos(head))
            r.seen_init.add(key)
            if body:
                for part in r.conjuncts(body[0]):
                    r.clause(key, part)
            continue
        if not body:
            continue
        items = body[0]
        ch = items.children if isinstance(items, Tree) else []
        for i in range(0, len(ch), 2):
            r.clause(key, ch[i + 1], ch[i + 1])
    return meta.spec(file, ".spc", r.vars, r.order, r.clauses)


__all__ = ["read_spc"]
