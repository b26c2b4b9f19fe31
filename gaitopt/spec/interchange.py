"""Interchange with other GR(1) tools: slugs' ``.structuredslugs`` and ``.slugsin`` (read and
write) and gr1c's ``.spc`` (write here; read by :mod:`gaitopt.spec.spc`).

``.structuredslugs`` (slugs, LTLMoP): sections ``[INPUT]`` (environment variables), ``[OUTPUT]``
(system variables), ``[ENV_INIT]``, ``[SYS_INIT]``, ``[ENV_TRANS]``, ``[SYS_TRANS]``,
``[ENV_LIVENESS]``, ``[SYS_LIVENESS]``; one formula per line, each line one conjunct (one
clause); integer variables ``x:0...7``; primes ``x'``, ``next(f)`` or ``X f`` for next values
(goals included); ``! ~ & && /\\ | || \\/ ^ -> --> <-> <-->``, ``= != < <= > >=``, ``+ - *``;
``#`` comments. A line that is a complete formula in slugs' prefix notation (``| ! a ! b'``,
see :func:`read_prefix`) is read as one, as slugs' compiler passes such lines through.

``.slugsin`` (slugs' own input, what its compiler produces) is the same sections with every
formula in prefix notation and integers declared bit by bit (``x@0.0.7``, ``x@1``, ``x@2``);
:func:`read_structuredslugs` reads it too (the integer comes back as ``x`` in ``0..7``), and
:func:`to_slugsin` writes it.

Labels, the spec name, the parameter values and the declaration order survive a round trip
through comments that this module writes and reads back::

    # gaitopt spec gait_controller
    # gaitopt param M = 3
    # gaitopt order l0 l1 l2 p0 p1 p2
    # gaitopt clauses I_env I_sys A1 A2 ...
    [ENV_TRANS]
    # A1
    ((p0 & l0) -> l0') ...

A comment line holding a single identifier labels the formula line that follows it; formulas
without one are labelled ``SECTION_k`` (``ENV_TRANS_2``).

``.spc`` (gr1c): ``ENV:``/``SYS:`` declarations (``x [0,7]``), ``ENVINIT:``, ``SYSINIT:``,
``ENVTRANS:``, ``SYSTRANS:`` (``[]`` formulas joined by ``&``), ``ENVGOAL:``, ``SYSGOAL:``
(``[]<>``); labels as ``#`` comments.

What a target format cannot say directly is rewritten into an equivalent formula: slugs has no
``-``, ``*`` of variables or ``%`` (and no negative numbers), gr1c only compares a variable with
a number, so such a comparison becomes the disjunction, over the values of the integer
variables it reads, of the assignments that make it true (exact over the finite domains).
Boolean ``=``/``!=`` is written ``<->``/``!(<->)``.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Iterator
from dataclasses import replace
from functools import lru_cache
from importlib import resources
from typing import Literal

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedInput

from gaitopt.errors import InputError, SourceError
from gaitopt.spec import gr1
from gaitopt.spec.compact import compact_spec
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
    SourceLoc,
    Spec,
    Var,
    children,
    evaluate,
    walk,
)
from gaitopt.spec.parser import (
    MAX_DEPTH,
    MAX_DOMAIN,
    MAX_EXPANSION_DEPTH,
    MAX_NODES,
    MAX_SLUGS_CHARS,
    MAX_SLUGS_LINE,
)

#: structuredslugs section -> clause kind (INPUT/OUTPUT are declarations)
SLUGS_SECTIONS: dict[str, ClauseKind] = {
    "ENV_INIT": "env_init",
    "SYS_INIT": "sys_init",
    "ENV_TRANS": "env_safety",
    "SYS_TRANS": "sys_safety",
    "ENV_LIVENESS": "env_liveness",
    "SYS_LIVENESS": "sys_liveness",
}
_KIND_SECTION = {k: s for s, k in SLUGS_SECTIONS.items()}

#: gr1c section per clause kind, in the order gr1c's manual lists them
SPC_SECTIONS: dict[ClauseKind, str] = {
    "env_init": "ENVINIT",
    "sys_init": "SYSINIT",
    "env_safety": "ENVTRANS",
    "sys_safety": "SYSTRANS",
    "env_liveness": "ENVGOAL",
    "sys_liveness": "SYSGOAL",
}

#: names the target formats reserve (slugs: X F G U W next TRUE FALSE; gr1c: True False)
_SLUGS_RESERVED = {"X", "F", "G", "U", "W", "next", "TRUE", "FALSE"}
_SPC_RESERVED = {"True", "False", "ENV", "SYS", "ENVINIT", "SYSINIT", "ENVTRANS", "SYSTRANS",
                 "ENVGOAL", "SYSGOAL"}
#: the largest number of value combinations a rewritten comparison may enumerate
MAX_LOWERING_CASES = 65536

_LABEL = re.compile(r"#\s*([A-Za-z_][A-Za-z_0-9]*)\s*$")
_META = re.compile(r"\s*#\s*gaitopt\s+(spec|param|order|clauses)\b\s*(.*)$")
_DECL = re.compile(r"([A-Za-z_.][A-Za-z_0-9.]*)\s*(?::\s*(-?[0-9]{1,18})\s*\.\.\.\s*"
                   r"(-?[0-9]{1,18}))?\s*$")
#: a bit of an integer as slugs' compiler declares it: x@0.lo.hi (bit 0), x@i (the others)
_BIT_DECL = re.compile(r"([A-Za-z_.][A-Za-z_0-9.]*)@([0-9]{1,6})(?:\.(-?[0-9]{1,18})\."
                       r"(-?[0-9]{1,18}))?")


# ----------------------------------------------------------------------------- writing


def _lower_cmp(e: Cmp, vars: dict[str, Var], fmt: str) -> Expr:
    """``e`` as a disjunction over the values of the integer variables it reads."""
    rs = sorted({(n.name, n.next) for n in walk(e) if isinstance(n, Ref)})
    if not rs:
        try:
            return Const(bool(evaluate(e, {}, {})))
        except ZeroDivisionError:
            return Const(False)
    domains = [vars[name].values for name, _ in rs]
    cases = 1
    for d in domains:
        cases *= len(d)
        if cases > MAX_LOWERING_CASES:
            raise InputError("spec", str(e)[:80], f"comparison needs more than "
                             f"{MAX_LOWERING_CASES} cases to be written as {fmt}", fmt)
    terms: list[Expr] = []
    for combo in itertools.product(*domains):
        cur = {name: v for (name, nx), v in zip(rs, combo, strict=True) if not nx}
        nxt = {name: v for (name, nx), v in zip(rs, combo, strict=True) if nx}
        try:
            ok = bool(evaluate(e, cur, nxt))
        except ZeroDivisionError:
            ok = False
        if ok:
            eqs = [Cmp("=", Ref(name, nx), Const(int(v)))
                   for (name, nx), v in zip(rs, combo, strict=True)]
            terms.append(eqs[0] if len(eqs) == 1 else And(tuple(eqs)))
    if not terms:
        return Const(False)
    return terms[0] if len(terms) == 1 else Or(tuple(terms))


def _native(e: Cmp, vars: dict[str, Var], fmt: str) -> bool:
    """Whether comparison ``e`` can be written directly in ``fmt``."""
    if fmt == "spc":
        a, b = e.left, e.right
        return (isinstance(a, Ref) and isinstance(b, Const)) or (
            isinstance(b, Ref) and isinstance(a, Const))
    for n in walk(e):
        if isinstance(n, Arith) and n.op != "+":
            return False
        if isinstance(n, Const) and not isinstance(n.value, bool) and int(n.value) < 0:
            return False
        if isinstance(n, Ref) and vars[n.name].lo < 0:
            return False
    return True


def _successor_cases(e: Cmp, vars: dict[str, Var]) -> Expr | None:
    """``y = (x + d) % S`` (what :func:`gaitopt.spec.compact.compact_formula` writes for a
    sector's successor) in slugs' arithmetic, which has ``+`` but no ``%`` or ``-``:
    ``(x < S - d -> y = x + d) & (x >= S - d -> y + (S - d) = x)``, exact for ``x`` and ``y``
    in ``0..S-1`` and ``0 < d < S``; None for any other comparison."""
    if e.op != "=" or not isinstance(e.left, Ref) or not isinstance(e.right, Arith):
        return None
    y, m = e.left, e.right
    if m.op != "%" or not isinstance(m.right, Const) or not isinstance(m.left, Arith):
        return None
    a = m.left
    if a.op != "+" or not isinstance(a.left, Ref) or not isinstance(a.right, Const):
        return None
    x, d, size = a.left, int(a.right.value), int(m.right.value)
    vx, vy = vars.get(x.name), vars.get(y.name)
    if vx is None or vy is None or vx.kind != "int" or vy.kind != "int":
        return None
    if (vx.lo, vx.hi) != (0, size - 1) or (vy.lo, vy.hi) != (0, size - 1) or not 0 < d < size:
        return None
    wrap = Const(size - d)
    return And((Implies(Cmp("<", x, wrap), Cmp("=", y, Arith("+", x, Const(d)))),
                Implies(Cmp(">=", x, wrap), Cmp("=", Arith("+", y, wrap), x))))


_OP_TOKENS = {"ANDOP", "OROP", "IMPOP", "IFFOP"}
_MIRROR = {"=": "=", "!=": "!=", "<": ">", "<=": ">=", ">": "<", ">=": "<="}


class _Writer:
    def __init__(self, spec: Spec, fmt: str) -> None:
        self.fmt = fmt
        self.vars = {v.name: v for v in spec.vars}
        self.true, self.false = ("TRUE", "FALSE") if fmt == "structuredslugs" else ("True",
                                                                                     "False")
        reserved = _SLUGS_RESERVED if fmt == "structuredslugs" else _SPC_RESERVED
        for v in spec.vars:
            if v.name in reserved:
                raise InputError("variable", v.name, f"is a reserved word in {fmt}", fmt)
            if not re.fullmatch(r"[A-Za-z_][A-Za-z_0-9]*", v.name):
                raise InputError("variable", v.name, f"is not a valid {fmt} identifier", fmt)
            if fmt == "spc" and v.kind == "int" and v.lo != 0:
                raise InputError("variable", v.name, f"domain {v.lo}..{v.hi}: gr1c supports "
                                 "only [0,n]", fmt)
            if fmt == "structuredslugs" and v.kind == "int" and v.lo < 0:
                raise InputError("variable", v.name, f"domain {v.lo}..{v.hi}: slugs supports "
                                 "only non-negative integers", fmt)

    def name(self, r: Ref) -> str:
        return r.name + ("'" if r.next else "")

    def s(self, e: Expr) -> str:
        # Every compound sub-formula is parenthesized, so reading it back gives the same tree.
        if isinstance(e, Const):
            if isinstance(e.value, bool):
                return self.true if e.value else self.false
            return str(int(e.value))
        if isinstance(e, Ref):
            return self.name(e)
        if isinstance(e, Not):
            return "!" + self.s(e.arg) if isinstance(e.arg, (Ref, Const)) else \
                "!" + self.paren(e.arg)
        if isinstance(e, And):
            return "(" + " & ".join(self.s(a) for a in e.args) + ")"
        if isinstance(e, Or):
            return "(" + " | ".join(self.s(a) for a in e.args) + ")"
        if isinstance(e, Implies):
            return f"({self.s(e.left)} -> {self.s(e.right)})"
        if isinstance(e, Iff):
            return f"({self.s(e.left)} <-> {self.s(e.right)})"
        if isinstance(e, Cmp):
            if gr1.expr_type(e.left, self.vars) == "bool":
                iff = f"({self.s(e.left)} <-> {self.s(e.right)})"
                return iff if e.op == "=" else "!" + iff
            succ = _successor_cases(e, self.vars) if self.fmt == "structuredslugs" else None
            if succ is not None:
                return self.s(succ)
            if not _native(e, self.vars, self.fmt):
                return self.paren(_lower_cmp(e, self.vars, self.fmt))
            left, op, right = e.left, str(e.op), e.right
            if self.fmt == "spc" and isinstance(left, Const):
                left, op, right = right, _MIRROR[op], left
            return f"({self.s(left)} {op} {self.s(right)})"
        if isinstance(e, Arith):
            return f"({self.s(e.left)} {e.op} {self.s(e.right)})"
        raise TypeError(f"not an expression node: {e!r}")

    def paren(self, e: Expr) -> str:
        out = self.s(e)
        return out if out.startswith("(") and _balanced_outer(out) else f"({out})"


def _balanced_outer(s: str) -> bool:
    """Whether the first '(' of ``s`` closes at its last character."""
    depth = 0
    for i, ch in enumerate(s):
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
            if depth == 0:
                return i == len(s) - 1
    return False


def _header(spec: Spec) -> list[str]:
    out = ["# written by gaitopt (gaitopt spec SPEC --to ...); regenerate rather than edit",
           f"# gaitopt spec {spec.name}"]
    out += [f"# gaitopt param {k} = {v}" for k, v in spec.params.items()]
    out.append("# gaitopt order " + " ".join(v.name for v in spec.vars))
    out.append("# gaitopt clauses " + " ".join(c.label for c in spec.clauses))
    return out


def _note_lines(c: Clause) -> list[str]:
    lines = []
    if c.note:
        lines.append(f"#   note: {' '.join(c.note.split())}")
    if c.text:
        lines.append(f"#   from: {' '.join(c.text.split())}")
    return lines


class SpecMeta:
    """What the ``# gaitopt ...`` comments of a written spec carry (its name, parameters,
    declaration order and clause order), as the structuredslugs and ``.spc`` readers read it
    back."""

    def __init__(self) -> None:
        self.name: str | None = None
        self.params: dict[str, int] = {}
        self.order: list[str] | None = None
        self.clause_order: list[str] | None = None

    def read(self, line: str, file: str, lineno: int) -> bool:
        """Take ``line`` if it is such a comment (True); a bad parameter comment raises
        :class:`SourceError` at ``file:lineno``."""
        m = _META.match(line)
        if m is None:
            return False
        what, rest = m.group(1), m.group(2).strip()
        if what == "spec":
            self.name = rest or None
        elif what == "order":
            self.order = rest.split()
        elif what == "clauses":
            self.clause_order = rest.split()
        else:
            pm = re.fullmatch(r"([A-Za-z_][A-Za-z_0-9]*)\s*=\s*(-?[0-9]{1,19})", rest)
            if pm is None:
                raise SourceError(f"bad parameter comment {rest!r}", file, lineno, 1)
            self.params[pm.group(1)] = int(pm.group(2))
        return True

    def spec(self, file: str, suffix: str, vars: dict[str, Var], decl_order: list[str],
             clauses: list[Clause]) -> Spec:
        """The :class:`Spec` of what was read: the variables in the recorded order and the
        clauses in the recorded order where those name exactly what was read, else as read;
        the recorded name, else the file's stem without ``suffix``."""
        ordered = decl_order
        if self.order is not None and sorted(self.order) == sorted(decl_order):
            ordered = self.order
        if self.clause_order is not None and (
                sorted(self.clause_order) == sorted(c.label for c in clauses)):
            rank = {lab: i for i, lab in enumerate(self.clause_order)}
            clauses = sorted(clauses, key=lambda c: rank[c.label])
        stem = file.rsplit("/", 1)[-1]
        if stem.endswith(suffix):
            stem = stem[: -len(suffix)]
        return Spec(self.name or stem or "spec", tuple(vars[n] for n in ordered),
                    tuple(clauses), self.params, file)


def to_structuredslugs(spec: Spec, compact: bool = True) -> str:
    """``spec`` as slugs' ``.structuredslugs`` text (labels, name, params kept in comments).

    ``compact`` (the default) writes every case split over an integer that
    :func:`gaitopt.spec.compact.compact_formula` folds as the arithmetic it stands for: GP1's
    ``N`` implications per torque become ``(t < N-1 -> t' = t + 1) & (t >= N-1 -> t' + (N-1) =
    t)``, which slugs' compiler turns into an adder on the bits, so slugs gets the encoding
    that does not grow with ``N``; the file then reads back as the same game (the same
    clauses on the variables' domains), not as the same formula trees. ``compact=False``
    writes the clauses as they are (reading back gives ``spec`` itself).
    Raises :class:`InputError` if a name or domain cannot be expressed in the format.
    """
    gr1.check(spec)
    if compact:
        spec = compact_spec(spec)
    w = _Writer(spec, "structuredslugs")
    out = _header(spec)
    out.append("")
    for section, owner in (("INPUT", "env"), ("OUTPUT", "sys")):
        out.append(f"[{section}]")
        for v in spec.vars:
            if v.owner == owner:
                out.append(v.name if v.kind == "bool" else f"{v.name}:{v.lo}...{v.hi}")
        out.append("")
    for section, kind in SLUGS_SECTIONS.items():
        cl = spec.of_kind(kind)
        if not cl:
            continue
        out.append(f"[{section}]")
        for c in cl:
            out += _note_lines(c)
            out.append(f"# {c.label}")
            out.append(w.s(c.formula))
        out.append("")
    return "\n".join(out)


def to_spc(spec: Spec) -> str:
    """``spec`` as gr1c's ``.spc`` text (labels in comments).

    gr1c reads SYSINIT under its default interpretation ALL_ENV_EXIST_SYS_INIT, which matches
    gaitopt's (for all env init, exists sys init) when SYSINIT reads only system variables.
    A goal over transitions is written reduced (:func:`gaitopt.spec.gr1.reduce_transition_goals`:
    one more system variable and one more system safety clause), since gr1c's goals are state
    predicates; a comment says so.
    Raises :class:`InputError` if a name or domain cannot be expressed in the format.
    """
    gr1.check(spec)
    reduced, aux = gr1.reduce_transition_goals(spec)
    if aux:  # gr1c's goals are state predicates: write the reduced game, said in a comment
        spec = reduced.with_clauses(
            replace(c, label=c.label.replace(gr1.AUX_SUFFIX, "_aux"))
            if gr1.is_aux_definition(c) else c for c in reduced.clauses)
    w = _Writer(spec, "spc")
    out = _header(spec)
    for name, label in aux.items():
        out.append(f"# goal {label} is over transitions: gr1c's goals are state predicates, so "
                   f"it is written as []<>{name} with the system variable {name} and the clause "
                   f"{label}_aux: [](next({name}) <-> goal)")
    for sec, owner in (("ENV", "env"), ("SYS", "sys")):
        decls = [v.name if v.kind == "bool" else f"{v.name} [0,{v.hi}]"
                 for v in spec.vars if v.owner == owner]
        out.append(f"{sec}: {' '.join(decls)};")
    out.append("")
    for kind, sec in SPC_SECTIONS.items():
        cl = spec.of_kind(kind)
        out.append(f"{sec}:")
        for i, c in enumerate(cl):
            out += _note_lines(c)
            out.append(f"# {c.label}")
            body = w.s(c.formula)
            if kind.endswith("_safety"):
                body = f"[]({body})" if not body.startswith("(") else f"[]{body}"
            elif kind.endswith("_liveness"):
                body = f"[]<>({body})" if not body.startswith("(") else f"[]<>{body}"
            elif not body.startswith("("):
                body = f"({body})"
            out.append(("  " if i == 0 else "& ") + body)
        out.append(";")
        out.append("")
    return "\n".join(out)


class _PrefixWriter:
    """Ground formulas in slugs' prefix notation over slugs' bits (``.slugsin``)."""

    def __init__(self, spec: Spec) -> None:
        self.vars = {v.name: v for v in spec.vars}
        self.bits = {v.name: _slugs_bits(v) for v in spec.vars if v.kind == "int"}

    def eq(self, name: str, nxt: bool, value: int) -> list[str]:
        v = self.vars[name]
        code = value - v.lo
        lits = [("" if (code >> i) & 1 else "! ") + b + ("'" if nxt else "")
                for i, b in enumerate(self.bits[name])]
        return self.chain("&", lits, "1")

    @staticmethod
    def chain(op: str, parts: list[str], empty: str) -> list[str]:
        if not parts:
            return [empty]
        return [op] * (len(parts) - 1) + parts

    def s(self, e: Expr) -> list[str]:
        if isinstance(e, Const):
            return ["1" if e.value else "0"]
        if isinstance(e, Ref):
            return [e.name + ("'" if e.next else "")]
        if isinstance(e, Not):
            return ["!", *self.s(e.arg)]
        if isinstance(e, (And, Or)):
            op = "&" if isinstance(e, And) else "|"
            out = [op] * (len(e.args) - 1)
            for a in e.args:
                out += self.s(a)
            return out
        if isinstance(e, Implies):
            return ["|", "!", *self.s(e.left), *self.s(e.right)]
        if isinstance(e, Iff):
            return ["!", "^", *self.s(e.left), *self.s(e.right)]
        if isinstance(e, Cmp):
            if gr1.expr_type(e.left, self.vars) == "bool":
                xor = ["^", *self.s(e.left), *self.s(e.right)]
                return ["!", *xor] if e.op == "=" else xor
            bitwise = self.on_bits(e)
            if bitwise is not None:
                return bitwise
            low = _lower_cmp(e, self.vars, "slugsin")
            if isinstance(low, Cmp):
                r, c = (low.left, low.right) if isinstance(low.left, Ref) else (low.right,
                                                                                low.left)
                if isinstance(r, Ref) and isinstance(c, Const):
                    return self.eq(r.name, r.next, int(c.value))
            return self.s(low)
        raise TypeError(f"not a formula node: {e!r}")

    def _bits_of(self, r: Ref) -> list[str]:
        return [b + ("'" if r.next else "") for b in self.bits[r.name]]

    def on_bits(self, e: Cmp) -> list[str] | None:
        """``x = c``, ``x != c``, ``y = x`` and ``y = (x + d) % 2^b`` (same domain
        ``0..2^b-1``: the folded successor of :mod:`gaitopt.spec.compact`) on the bits: a cube,
        a bitwise equivalence, or a ripple adder of the constant ``d`` whose carries sit in
        slugs' memory cells (``$``/``?``), so the line grows with the bits, not with the
        values; None for anything else."""
        if e.op in ("=", "!=") and isinstance(e.left, Ref) and isinstance(e.right, Const):
            v = self.vars.get(e.left.name)
            if v is None or v.kind != "int":
                return None
            val = int(e.right.value)
            eq = self.eq(v.name, e.left.next, val) if v.lo <= val <= v.hi else ["0"]
            return eq if e.op == "=" else ["!", *eq]
        if e.op != "=" or not isinstance(e.left, Ref):
            return None
        y, rhs = e.left, e.right
        vy = self.vars.get(y.name)
        if vy is None or vy.kind != "int" or vy.lo != 0:
            return None
        b = len(self.bits[y.name])
        if isinstance(rhs, Ref):
            vx = self.vars.get(rhs.name)
            if vx is None or (vx.kind, vx.lo, vx.hi) != ("int", vy.lo, vy.hi):
                return None
            same = [["!", "^", yi, xi] for yi, xi in zip(self._bits_of(y), self._bits_of(rhs),
                                                          strict=True)]
            return ["&"] * (len(same) - 1) + [t for q in same for t in q]
        if not (isinstance(rhs, Arith) and rhs.op == "%" and isinstance(rhs.right, Const)
                and isinstance(rhs.left, Arith) and rhs.left.op == "+"
                and isinstance(rhs.left.left, Ref) and isinstance(rhs.left.right, Const)):
            return None
        x, d, size = rhs.left.left, int(rhs.left.right.value), int(rhs.right.value)
        vx = self.vars.get(x.name)
        if vx is None or (vx.kind, vx.lo, vx.hi) != ("int", 0, vy.hi) or size != vy.hi + 1 \
                or size != 1 << b or not 0 < d < size:
            return None
        xs, ys = self._bits_of(x), self._bits_of(y)
        dbit = [(d >> i) & 1 for i in range(b)]
        # carry into bit i (i >= 1) is memory cell i - 1: c1 = x0 & d0, then majority with d_i
        cells: list[list[str]] = []
        for i in range(1, b):
            if i == 1:
                cells.append([xs[0]] if dbit[0] else ["0"])
            else:
                cells.append(["|" if dbit[i - 1] else "&", xs[i - 1], "?", str(i - 2)])
        eqs: list[list[str]] = []
        for i in range(b):
            bit = [xs[i]] if i == 0 else ["^", xs[i], "?", str(i - 1)]
            if dbit[i]:
                bit = ["!", *bit]
            eqs.append(["!", "^", ys[i], *bit])
        body = ["&"] * (len(eqs) - 1) + [t for q in eqs for t in q]
        if not cells:
            return body
        return ["$", str(len(cells) + 1), *[t for c in cells for t in c], *body]

    def domain(self, v: Var, nxt: bool) -> list[str]:
        """``v - lo <= hi - lo`` over its bits (slugs' compiler adds the same constraint)."""
        return self.s(disj_values(v, nxt))


def disj_values(v: Var, nxt: bool) -> Expr:
    """``v`` in its domain, as the disjunction of its values."""
    return Or(tuple(Cmp("=", Ref(v.name, nxt), Const(k)) for k in range(v.lo, v.hi + 1)))


def to_slugsin(spec: Spec, compact: bool = True) -> str:
    """``spec`` in slugs' own input format (``.slugsin``, what slugs' compiler produces): boolean
    variables and the bits of integers (``x@0.lo.hi``, ``x@1``, ... least significant first) in
    ``[INPUT]``/``[OUTPUT]``, every clause in prefix notation over those bits, labels and the
    spec's name, parameters and orders in comments (as :func:`to_structuredslugs`).

    Integer comparisons are written as the disjunction of the value combinations that satisfy
    them. An integer whose range is not a power of two gets the domain constraint slugs'
    compiler adds (labels ``x_domain_init`` and ``x_domain_trans``, in the player's init and
    trans sections). ``compact`` (the default) first folds case splits over an integer
    (:func:`gaitopt.spec.compact.compact_spec`) and writes ``t' = t`` and a power-of-two
    sector successor ``t' = (t + d) % N`` on the bits (:meth:`_PrefixWriter.on_bits`: an
    adder with its carries in slugs' memory), as slugs' compiler does for ``+``; the file then
    reads back as the same game rather than the same formula trees. Raises
    :class:`InputError` if a name cannot be written or a comparison needs more than
    ``MAX_LOWERING_CASES`` cases.
    """
    gr1.check(spec)
    if compact:
        spec = compact_spec(spec)
    _Writer(spec, "structuredslugs")  # the same name rules as structuredslugs
    w = _PrefixWriter(spec)
    for v in spec.vars:
        if v.kind == "int" and v.lo == v.hi:
            raise InputError("variable", v.name, f"domain {v.lo}..{v.hi} has one value; slugs "
                             "gives such an integer no bits", "slugsin")
    out = _header(spec)
    out.append("")
    for section, owner in (("INPUT", "env"), ("OUTPUT", "sys")):
        out.append(f"[{section}]")
        for v in spec.vars:
            if v.owner == owner:
                out += [v.name] if v.kind == "bool" else w.bits[v.name]
        out.append("")
    extra: dict[str, list[tuple[str, str]]] = {s: [] for s in SLUGS_SECTIONS}
    taken = set(spec.labels)

    def fresh(base: str) -> str:
        label, k = base, 1
        while label in taken:
            k += 1
            label = f"{base}_{k}"
        taken.add(label)
        return label

    for v in spec.vars:
        if v.kind == "int" and (v.hi - v.lo + 1) != 2 ** len(w.bits[v.name]):
            side = "ENV" if v.owner == "env" else "SYS"
            extra[f"{side}_INIT"].append((fresh(f"{v.name}_domain_init"),
                                          " ".join(w.domain(v, False))))
            extra[f"{side}_TRANS"].append((fresh(f"{v.name}_domain_trans"),
                                           " ".join(w.domain(v, True))))
    for section, kind in SLUGS_SECTIONS.items():
        cl = spec.of_kind(kind)
        if not cl and not extra[section]:
            continue
        out.append(f"[{section}]")
        for c in cl:
            out += _note_lines(c)
            out.append(f"# {c.label}")
            out.append(" ".join(w.s(c.formula)))
        for label, line in extra[section]:
            out.append("#   note: the domain constraint slugs' compiler adds")
            out.append(f"# {label}")
            out.append(line)
        out.append("")
    return "\n".join(out)


# ----------------------------------------------------------------------------- reading


@lru_cache(maxsize=1)
def _slugs_lark() -> Lark:
    grammar = (resources.files("gaitopt.spec") / "slugs.lark").read_text(encoding="utf-8")
    return Lark(grammar, parser="lalr", propagate_positions=True, maybe_placeholders=False)


def _bit_expr(v: Var, i: int, nxt: bool) -> Expr:
    """Bit ``i`` (0 the least significant) of ``v - lo``: slugs' bit ``v@i`` as a formula."""
    if v.kind == "bool":
        return Ref(v.name, nxt)
    offset: Expr = Ref(v.name, nxt) if v.lo == 0 else Arith("-", Ref(v.name, nxt), Const(v.lo))
    return Cmp(">=", Arith("%", offset, Const(2 ** (i + 1))), Const(2 ** i))


def _slugs_bits(v: Var) -> list[str]:
    """The names slugs' compiler gives the bits of integer ``v`` (least significant first)."""
    n = 0
    while 2 ** n <= v.hi - v.lo:
        n += 1
    return [f"{v.name}@{i}" + (f".{v.lo}.{v.hi}" if i == 0 else "") for i in range(n)]


class _FormulaReader:
    def __init__(self, vars: dict[str, Var], file: str, line: int, label: str,
                 bits: dict[str, tuple[str, int]] | None = None) -> None:
        self.vars = vars
        self.bits = bits or {}
        self.file = file
        self.line = line
        self.label = label
        self.nodes = 0

    def err(self, msg: str, node: object) -> SourceError:
        col = 0
        if isinstance(node, Token) and node.column is not None:
            col = int(node.column)
        elif isinstance(node, Tree) and not getattr(node.meta, "empty", True):
            col = int(node.meta.column)
        return SourceError(msg, self.file, self.line, col, self.label)

    def read(self, node: object, nxt: bool = False, depth: int = 0) -> tuple[Expr, str]:
        self.nodes += 1
        if self.nodes > MAX_NODES or depth > MAX_DEPTH:
            raise self.err("formula too large or nested too deeply", node)
        if isinstance(node, Token):
            if node.type == "INT":
                return Const(int(node)), "int"
            raise self.err(f"unexpected {str(node)!r}", node)
        if not isinstance(node, Tree):
            raise self.err("unexpected input", node)
        d, ch = node.data, node.children
        if d == "num":
            return Const(int(str(ch[0]))), "int"
        if d == "true":
            return Const(True), "bool"
        if d == "false":
            return Const(False), "bool"
        if d == "name":
            name = str(ch[0])
            primed = len(ch) > 1
            if primed and nxt:
                raise self.err(f"{name}' inside next(...)", ch[0])
            v = self.vars.get(name)
            if v is None:
                bit = self.bits.get(name)
                if bit is not None:
                    return _bit_expr(self.vars[bit[0]], bit[1], primed or nxt), "bool"
                raise self.err(f"undeclared name {name}", ch[0])
            return Ref(name, primed or nxt), v.kind
        if d == "next":
            if nxt:
                raise self.err("next inside next", node)
            return self.read(ch[-1], True, depth + 1)
        if d == "temporal":
            raise self.err(f"temporal operator {ch[0]!s} inside a formula line: each "
                           "section's formulas are propositional (with next) in GR(1); the "
                           "section gives G or GF", ch[0])
        if d == "until":
            raise self.err(f"temporal operator {ch[1]!s} (until) is outside GR(1)", ch[1])
        if d == "not_":
            a, t = self.read(ch[1], nxt, depth + 1)
            self.want(t, "bool", node)
            return Not(a), "bool"
        if d in ("and_", "or_", "imp", "iff", "xor"):
            items = [self.read(c, nxt, depth + 1) for c in ch
                     if not (isinstance(c, Token) and c.type in _OP_TOKENS)]
            for _, t in items:
                self.want(t, "bool", node)
            args = [a for a, _ in items]
            if d == "and_":
                return And(tuple(args)), "bool"
            if d == "or_":
                return Or(tuple(args)), "bool"
            acc = args[0]
            for a in args[1:]:  # left-associative, as in slugs' grammar
                if d == "imp":
                    acc = Implies(acc, a)
                elif d == "iff":
                    acc = Iff(acc, a)
                else:
                    acc = Not(Iff(acc, a))
            return acc, "bool"
        if d == "cmp":
            (le, lt), (re_, rt) = self.read(ch[0], nxt, depth + 1), self.read(ch[2], nxt,
                                                                               depth + 1)
            op = str(ch[1])
            if lt != rt:
                raise self.err(f"type error: '{op}' compares an integer with a boolean", ch[1])
            if lt == "bool" and op not in ("=", "!="):
                raise self.err(f"type error: '{op}' needs integers", ch[1])
            for vs, cs in ((le, re_), (re_, le)):
                if isinstance(vs, Ref) and isinstance(cs, Const) and lt == "int":
                    var = self.vars[vs.name]
                    if not var.lo <= int(cs.value) <= var.hi:
                        raise self.err(f"type error: value {int(cs.value)} out of range "
                                       f"{var.lo}..{var.hi} of {vs.name}", ch[1])
            return Cmp(op, le, re_), "bool"  # type: ignore[arg-type]
        if d in ("sum", "product"):
            acc, t = self.read(ch[0], nxt, depth + 1)
            self.want(t, "int", node)
            for i in range(1, len(ch), 2):
                rhs, t = self.read(ch[i + 1], nxt, depth + 1)
                self.want(t, "int", node)
                acc = Arith(str(ch[i]), acc, rhs)  # type: ignore[arg-type]
            return acc, "int"
        raise self.err(f"unsupported construct {d}", node)

    def want(self, got: str, need: str, node: object) -> None:
        if got != need:
            raise self.err(f"type error: expected {'a formula' if need == 'bool' else 'a number'}"
                           f", got {'a number' if got == 'int' else 'a formula'}", node)


class _Frame:
    __slots__ = ("args", "col", "need", "op")

    def __init__(self, op: str, need: int, col: int) -> None:
        self.op, self.need, self.col = op, need, col
        self.args: list[Expr] = []


_PREFIX_OPS = {"&", "|", "^", "!", "$", "?"}


def _expanded_size(e: Expr, limit: int) -> int:
    """The node count of ``e`` as a tree (shared sub-terms counted at every use), capped just
    above ``limit``; linear in the number of distinct nodes."""
    memo: dict[int, int] = {}
    order: list[Expr] = []
    stack = [e]
    while stack:
        node = stack.pop()
        if id(node) in memo:
            continue
        memo[id(node)] = -1
        order.append(node)
        stack.extend(children(node))
    for node in reversed(order):
        memo[id(node)] = min(limit + 1, 1 + sum(memo[id(c)] for c in children(node)))
    return memo[id(e)]


def read_prefix(line: str, vars: dict[str, Var], bits: dict[str, tuple[str, int]]
                ) -> tuple[Expr | None, str, int]:
    """Read one formula line in slugs' prefix (Polish) notation, the ``.slugsin`` form.

    Tokens, separated by blanks: ``& | ^`` (binary), ``!`` (unary), ``0``/``1`` (false/true),
    a declared boolean variable or a bit of an integer one (``x@0.0.7``, ``x@1``), primed for
    its next value (``a'``), and slugs' memory ``$ n f1 ... fn`` (the value of ``fn``, where
    ``? k`` reads ``fk+1`` of the innermost ``$``). Returns ``(formula, "", 0)``, or ``(None,
    reason, column)`` when the line is not a prefix formula (the caller then reads it as infix,
    as slugs' compiler does).
    """
    toks = [(m.group(0), m.start() + 1) for m in re.finditer(r"\S+", line)]
    frames = [_Frame("top", 1, 1)]
    k = 0

    def deliver(e: Expr) -> str | None:
        while True:
            top = frames[-1]
            top.args.append(e)
            if len(top.args) < top.need or top.op == "top":
                return None
            frames.pop()
            if top.op == "!":
                e = Not(top.args[0])
            elif top.op == "&":
                e = And((top.args[0], top.args[1]))
            elif top.op == "|":
                e = Or((top.args[0], top.args[1]))
            elif top.op == "^":
                e = Not(Iff(top.args[0], top.args[1]))
            else:  # "$": the value of the last memory cell
                e = top.args[-1]

    while k < len(toks):
        tok, col = toks[k]
        if len(frames[0].args) == 1:
            return None, f"text after a complete formula at {tok!r}", col
        if tok in ("&", "|", "^"):
            frames.append(_Frame(tok, 2, col))
        elif tok == "!":
            frames.append(_Frame("!", 1, col))
        elif tok in ("$", "?"):
            if k + 1 >= len(toks) or not toks[k + 1][0].isdigit():
                return None, f"'{tok}' needs a number after it", col
            n = int(toks[k + 1][0][:7])
            k += 1
            if tok == "$":
                if n < 1:
                    return None, "'$ 0' has no value", col
                frames.append(_Frame("$", n, col))
            else:
                mem = next((f for f in reversed(frames) if f.op == "$"), None)
                if mem is None or n >= len(mem.args):
                    return None, f"'? {n}' reads a memory cell not computed yet", col
                deliver(mem.args[n])
        elif tok in ("0", "1"):
            deliver(Const(tok == "1"))
        else:
            name, primed = (tok[:-1], True) if tok.endswith("'") else (tok, False)
            v = vars.get(name)
            if v is not None and v.kind == "bool":
                deliver(Ref(name, primed))
            elif name in bits and v is None:
                base, i = bits[name]
                deliver(_bit_expr(vars[base], i, primed))
            else:
                return None, f"{tok!r} is not an operator or a boolean variable or bit", col
        k += 1
    if len(frames[0].args) != 1 or len(frames) != 1:
        col = frames[-1].col if len(frames) > 1 else 1
        return None, f"operator at column {col} lacks operands", col
    out = frames[0].args[0]
    if _expanded_size(out, MAX_NODES) > MAX_NODES:
        return None, f"formula expands to more than {MAX_NODES} nodes", 1
    out = _flatten_chains(out)
    if _depth(out) > MAX_EXPANSION_DEPTH:
        return None, f"formula nested more than {MAX_EXPANSION_DEPTH} levels deep", 1
    return out, "", 0


def _chain_leaves(node: And | Or) -> list[Expr]:
    """The operands of the maximal chain of ``node``'s operator below ``node`` (in order)."""
    out: list[Expr] = []
    stack: list[Expr] = [node]
    while stack:
        n = stack.pop()
        if type(n) is type(node):
            stack.extend(reversed(children(n)))
        else:
            out.append(n)
    return out


def _flatten_chains(root: Expr) -> Expr:
    """``root`` with nested ``&`` (``|``) chains made one n-ary node: prefix notation nests a
    conjunction of n operands n levels deep (``& & & a b c d``), which would otherwise make
    deep trees of long, ordinary clauses. Iterative; linear in the expanded size."""
    done: dict[int, Expr] = {}
    stack = [root]
    while stack:
        n = stack[-1]
        if id(n) in done:
            stack.pop()
            continue
        if isinstance(n, (And, Or)):
            parts = _chain_leaves(n)
        elif isinstance(n, (Not, Iff)):
            parts = list(children(n))
        else:  # constants, variables, the comparisons that stand for integer bits
            done[id(n)] = n
            stack.pop()
            continue
        pending = [c for c in parts if id(c) not in done]
        if pending:
            stack.extend(pending)
            continue
        stack.pop()
        new = [done[id(c)] for c in parts]
        if isinstance(n, And):
            done[id(n)] = And(tuple(new))
        elif isinstance(n, Or):
            done[id(n)] = Or(tuple(new))
        elif isinstance(n, Not):
            done[id(n)] = Not(new[0])
        else:
            done[id(n)] = Iff(new[0], new[1])
    return done[id(root)]


def _depth(root: Expr) -> int:
    """The nesting depth of ``root`` (iterative)."""
    best = 0
    stack = [(root, 1)]
    seen: dict[int, int] = {}
    while stack:
        n, d = stack.pop()
        if seen.get(id(n), 0) >= d:
            continue
        seen[id(n)] = d
        best = max(best, d)
        stack.extend((c, d + 1) for c in children(n))
    return best


def _check_bits(bit_decl: dict[str, set[int]], vars: dict[str, Var], file: str,
                line: int) -> None:
    """Every integer declared bit by bit has all its bits (checked before the first formula)."""
    for base, seen in list(bit_decl.items()):
        need = len(_slugs_bits(vars[base]))
        if len(seen) != need:
            missing = min(set(range(need)) - seen)
            raise SourceError(f"integer {base} in {vars[base].lo}...{vars[base].hi} lacks the "
                              f"declaration of its bit {base}@{missing}", file, line, 1)
        del bit_decl[base]


def _lark_problem(exc: UnexpectedInput, text: str) -> str:
    """What lark found, in a few words (one line)."""
    pos = int(getattr(exc, "pos_in_stream", 0) or 0)
    tok = getattr(exc, "token", None)
    if tok is not None and getattr(tok, "type", "") == "$END":
        return "unexpected end of line"
    if tok is not None:
        return f"unexpected {str(tok)!r}"
    if 0 <= pos < len(text):
        return f"unexpected character {text[pos]!r}"
    return "unexpected end of line"


def _lines(text: str) -> Iterator[tuple[int, str]]:
    yield from enumerate(text.splitlines(), start=1)


def read_structuredslugs(text: str, file: str = "<string>") -> Spec:
    """Read slugs' ``.structuredslugs`` (or ``.slugsin``) text into a ground :class:`Spec`.

    Problems raise :class:`SourceError` ``FILE:LINE:COL: message (in clause LABEL)``. Comments
    written by :func:`to_structuredslugs` restore labels, name, params and declaration order.
    """
    if len(text) > MAX_SLUGS_CHARS:
        raise SourceError(f"input too large ({len(text)} characters; limit {MAX_SLUGS_CHARS})",
                          file, 1, 1)
    meta = SpecMeta()
    section: str | None = None
    vars: dict[str, Var] = {}
    decl_order: list[str] = []
    clauses: list[Clause] = []
    pending_label: str | None = None
    counts: dict[str, int] = {}
    labels: set[str] = set()
    note: list[str] = []
    bits: dict[str, tuple[str, int]] = {}
    bit_decl: dict[str, set[int]] = {}
    for lineno, raw in _lines(text):
        stripped = raw.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            if meta.read(stripped, file, lineno):
                continue
            lm = _LABEL.match(stripped)
            if lm:
                pending_label = lm.group(1)
            elif stripped.startswith("#   note:"):
                note.append(stripped[len("#   note:"):].strip())
            continue
        body = raw.split("#", 1)[0].rstrip()
        if stripped.startswith("["):
            sm = re.fullmatch(r"\[([A-Z_]+)\]", body.strip())
            if sm is None or (sm.group(1) not in SLUGS_SECTIONS
                              and sm.group(1) not in ("INPUT", "OUTPUT")):
                raise SourceError(f"unknown section {body.strip()!r}; sections: [INPUT], "
                                  f"[OUTPUT], " + ", ".join(f"[{s}]" for s in SLUGS_SECTIONS),
                                  file, lineno, raw.index("[") + 1)
            section = sm.group(1)
            pending_label, note = None, []
            continue
        if section is None:
            raise SourceError("text before the first [SECTION]", file, lineno, 1)
        col0 = len(raw) - len(raw.lstrip()) + 1
        if section in ("INPUT", "OUTPUT"):
            owner: Literal["env", "sys"] = "env" if section == "INPUT" else "sys"
            loc = SourceLoc(file, lineno, col0)
            bm = _BIT_DECL.fullmatch(body.strip())
            if bm is not None:  # a bit of an integer, as slugs' compiler declares it
                base, idx = bm.group(1), int(bm.group(2))
                if bm.group(3) is not None:
                    if idx != 0:
                        raise SourceError(f"bad bit declaration {body.strip()!r}: only bit 0 "
                                          "carries the range (x@0.lo.hi)", file, lineno, col0)
                    if base in vars:
                        raise SourceError(f"variable {base} declared twice", file, lineno, col0)
                    lo, hi = int(bm.group(3)), int(bm.group(4))
                    if hi < lo:
                        raise SourceError(f"empty domain {lo}...{hi} of {base}", file, lineno,
                                          col0)
                    if hi - lo + 1 > MAX_DOMAIN:
                        raise SourceError(f"domain {lo}...{hi} of {base} too wide (limit "
                                          f"{MAX_DOMAIN} values)", file, lineno, col0)
                    vars[base] = Var(base, owner, "int", lo, hi, loc)
                    decl_order.append(base)
                    names = _slugs_bits(vars[base])
                    for i, bname in enumerate(names):
                        bits[bname] = (base, i)
                    bit_decl[base] = {0}
                    continue
                v = vars.get(base)
                if v is None or v.kind != "int" or base not in bit_decl or v.owner != owner:
                    raise SourceError(f"bit {body.strip()} before {base}@0.LO.HI declares "
                                      f"{base} in this section", file, lineno, col0)
                if idx >= len(_slugs_bits(v)) or idx in bit_decl[base]:
                    raise SourceError(f"bit {body.strip()} does not belong to {base} in "
                                      f"{v.lo}...{v.hi} (bits {base}@0..{len(_slugs_bits(v)) - 1}"
                                      ", each once)", file, lineno, col0)
                bit_decl[base].add(idx)
                continue
            dm = _DECL.fullmatch(body.strip())
            if dm is None:
                raise SourceError(f"bad declaration {body.strip()!r} (a name, name:lo...hi, or "
                                  "a bit name@i)", file, lineno, col0)
            vname = dm.group(1)
            if vname in vars:
                raise SourceError(f"variable {vname} declared twice", file, lineno, col0)
            if dm.group(2) is None:
                vars[vname] = Var(vname, owner, "bool", 0, 1, loc)
            else:
                lo, hi = int(dm.group(2)), int(dm.group(3))
                if hi < lo:
                    raise SourceError(f"empty domain {lo}...{hi} of {vname}", file, lineno, col0)
                if hi - lo + 1 > MAX_DOMAIN:
                    raise SourceError(f"domain {lo}...{hi} of {vname} too wide (limit "
                                      f"{MAX_DOMAIN} values)", file, lineno, col0)
                vars[vname] = Var(vname, owner, "int", lo, hi, loc)
                for i, bname in enumerate(_slugs_bits(vars[vname])):
                    bits[bname] = (vname, i)
            decl_order.append(vname)
            continue
        kind = SLUGS_SECTIONS[section]
        if pending_label is None:
            counts[section] = counts.get(section, 0) + 1
            label = f"{section}_{counts[section]}"
        else:
            label = pending_label
        pending_label = None
        if label in labels:
            raise SourceError(f"duplicate clause label {label}", file, lineno, col0, label)
        labels.add(label)
        if len(body) > MAX_SLUGS_LINE:
            raise SourceError(f"formula line too long ({len(body)} characters; limit "
                              f"{MAX_SLUGS_LINE})", file, lineno, col0, label)
        _check_bits(bit_decl, vars, file, lineno)
        formula, why, _ = read_prefix(body, vars, bits)
        if formula is None:
            try:
                tree = _slugs_lark().parse(body)
            except UnexpectedInput as exc:
                col = int(getattr(exc, "column", 0) or 0)
                raise SourceError(f"syntax error in formula: {_lark_problem(exc, body)}; nor is "
                                  f"it a prefix-notation line ({why})", file, lineno, col,
                                  label) from None
            reader = _FormulaReader(vars, file, lineno, label, bits)
            formula, t = reader.read(tree)
            if t != "bool":
                raise SourceError("a number is not a formula", file, lineno, col0, label)
        msg = gr1.clause_problem(kind, formula, vars)
        if msg:
            raise SourceError(msg, file, lineno, col0, label)
        clauses.append(Clause(label, kind, formula, SourceLoc(file, lineno, col0),
                              " ".join(note), body.strip()))
        note = []
    _check_bits(bit_decl, vars, file, len(text.splitlines()))
    return meta.spec(file, ".structuredslugs", vars, decl_order, clauses)


def normalize_bool_cmp(e: Expr, vars: dict[str, Var]) -> Expr:
    """``e`` with boolean ``a = b`` / ``a != b`` written as ``a <-> b`` / ``!(a <-> b)`` (what
    the writers emit), for comparing specs across a round trip."""
    if isinstance(e, (Const, Ref)):
        return e
    if isinstance(e, Not):
        return Not(normalize_bool_cmp(e.arg, vars))
    if isinstance(e, And):
        return And(tuple(normalize_bool_cmp(a, vars) for a in e.args))
    if isinstance(e, Or):
        return Or(tuple(normalize_bool_cmp(a, vars) for a in e.args))
    if isinstance(e, Implies):
        return Implies(normalize_bool_cmp(e.left, vars), normalize_bool_cmp(e.right, vars))
    if isinstance(e, Iff):
        return Iff(normalize_bool_cmp(e.left, vars), normalize_bool_cmp(e.right, vars))
    if isinstance(e, Cmp):
        left, right = normalize_bool_cmp(e.left, vars), normalize_bool_cmp(e.right, vars)
        if gr1.expr_type(e.left, vars) == "bool":
            iff = Iff(left, right)
            return iff if e.op == "=" else Not(iff)
        return Cmp(e.op, left, right)
    if isinstance(e, Arith):
        return Arith(e.op, normalize_bool_cmp(e.left, vars), normalize_bool_cmp(e.right, vars))
    raise TypeError(f"not an expression node: {e!r}")


__all__ = [
    "SLUGS_SECTIONS",
    "SPC_SECTIONS",
    "normalize_bool_cmp",
    "read_prefix",
    "read_structuredslugs",
    "to_slugsin",
    "to_spc",
    "to_structuredslugs",
]
