"""Bit-level encoding of a ground :class:`~gaitopt.spec.model.Spec` into BDDs.

* A boolean variable ``x`` is one BDD variable ``x``; its next-step copy is ``x'``.
* An integer variable ``x`` in ``[lo, hi]`` is ``b = ceil(log2(hi - lo + 1))`` bits ``x@b-1 ..
  x@0`` (most significant first) holding ``x - lo`` in binary, with primed copies ``x@k'``.
  Bit patterns above ``hi - lo`` are outside the domain; the *domain constraints* ``dom`` (current)
  and ``dom'`` (next) exclude them, and the solver conjoins them into the initial conditions, the
  transition relations and every quantification.
* Variable order (``order=``): each current bit is immediately followed by its primed copy, so
  renaming ``x -> x'`` is a shift by one level and the relations stay narrow. ``"ints_first"``
  (the default) puts the integers' bits on top (most significant first), then the booleans,
  environment before system, in declaration order; ``"declared"`` puts every environment
  variable before every system variable, in declaration order. On the planners the integers on
  top make the fixpoint about 1.5x to 2x faster (``gaitopt bench synth --order``): the sector
  ``t`` is what the transition relation and the goals mostly test, and with its bits above the
  booleans each ring of the fixpoint is a few nodes per value interval of ``t``.

Integer arithmetic (``arith="bits"``, the default) is encoded on the bits: every integer
sub-expression of a comparison is a two's-complement vector of BDDs, wide enough for every value
the comparison's sub-expressions can take (bounded from the variables' domains), so arithmetic
modulo ``2^W`` is exact. ``+``/``-`` are ripple-carry adders, ``*`` shift-and-add, ``x % m`` for
a constant ``m > 0`` the selection ``x - q m`` over the few quotients ``q`` that ``x``'s range
allows; ``=`` is a bitwise XNOR, ``<`` the sign of the difference. A comparison therefore costs
``O(W)`` BDD operations whatever the domain size. Before encoding, every clause goes through
:func:`gaitopt.spec.compact.compact_formula`, which folds a case split ``AND_k ((t = k & R) ->
next(t = (k + 1) % N))`` (how the planners write GP1, GP2 and GP4) into ``R -> next(t) = (t + 1)
% N``: ``O(log N)`` work instead of ``N`` cases.

``arith="cases"`` keeps the value-map encoding, ``{value: BDD of the states where the expression
has that value}`` (a ``Ref`` to ``t`` in ``[0, 255]`` is 256 cubes, a comparison conjoins the
matching pairs), on the clauses as written: ``O(N)`` work per comparison. It is the reference
the bit encoding is tested and benchmarked against, and the fallback for what the bits do not
cover (a modulo by a non-constant or over too many quotients).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from gaitopt.errors import InputError
from gaitopt.spec.compact import compact_formula
from gaitopt.spec.gr1 import reduce_transition_goals
from gaitopt.spec.model import (
    And,
    Arith,
    Clause,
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
from gaitopt.synth.backend import Backend, Node, make_backend


def _nbits(v: Var) -> int:
    size = v.hi - v.lo + 1
    return max(1, (size - 1).bit_length())


#: the integer encodings :meth:`Encoding.build` accepts (``arith=``)
ARITH = ("bits", "cases")
#: the static variable orders :meth:`Encoding.build` accepts (``order=``)
ORDERS = ("ints_first", "declared")
#: the most quotients ``x % m`` is encoded with on the bits (more: value maps)
MAX_MOD_QUOTIENTS = 64


def _signed_width(lo: int, hi: int) -> int:
    """The fewest two's-complement bits holding every integer in ``[lo, hi]``."""
    w = 1
    while not (-(1 << (w - 1)) <= lo and hi <= (1 << (w - 1)) - 1):
        w += 1
    return w


def prime(name: str) -> str:
    """The BDD name of the next-step copy of bit ``name``."""
    return name + "'"


@dataclass
class Encoding:
    """The BDD manager, the bits of every variable and the BDD of every clause of ``spec``.

    Attributes: ``bits[name]`` the current-step BDD variables of spec variable ``name`` (MSB
    first); ``env_cur``/``sys_cur``/``env_next``/``sys_next`` the bit lists per player and step;
    ``dom``/``dom_env``/``dom_sys`` (current) and ``dom_env_next``/``dom_sys_next`` the domain
    constraints; ``clause_bdd[k]`` the BDD of ``spec.clauses[k]``.

    ``spec`` is the spec the game is played on: the user's spec with its goals over transitions
    reduced (:func:`gaitopt.spec.gr1.reduce_transition_goals`); ``user_spec`` is the spec as
    given, ``aux`` maps each auxiliary system variable to the label of the goal it stands for
    (empty, and ``spec is user_spec``, when no goal reads ``next``).
    """

    spec: Spec
    backend: Backend
    bits: dict[str, list[str]] = field(default_factory=dict)
    env_cur: list[str] = field(default_factory=list)
    sys_cur: list[str] = field(default_factory=list)
    env_next: list[str] = field(default_factory=list)
    sys_next: list[str] = field(default_factory=list)
    clause_bdd: list[Node] = field(default_factory=list)
    user_spec: Spec | None = None
    aux: dict[str, str] = field(default_factory=dict)
    arith: str = "bits"
    order: str = "ints_first"
    _maps: dict[tuple[str, bool], dict[int, Node]] = field(default_factory=dict)

    # ------------------------------------------------------------------ construction
    @classmethod
    def build(cls, spec: Spec, backend: str | Backend = "cudd", reordering: bool = False,
              arith: str = "bits", order: str = "ints_first") -> Encoding:
        """Declare the bits of ``spec`` (in a fresh manager of ``backend``) and encode its clauses.

        ``reordering`` turns CUDD's dynamic reordering on while solving (off by default: the
        interleaved static order is better on the gait specs, see ``gaitopt bench synth``).
        ``arith`` picks the integer encoding (``ARITH``; see the module docstring): both give
        the same BDD for every clause on the variables' domains. ``order`` picks the static
        variable order (``ORDERS``, module docstring). Raises
        :class:`~gaitopt.errors.InputError` for clauses that read unknown variables, mix
        booleans and integers, or read ``next`` where the clause kind forbids it, and for an
        unknown ``arith`` or ``order``.
        """
        if arith not in ARITH:
            raise InputError("arith", arith, f"unknown integer encoding (valid: "
                             f"{', '.join(ARITH)})", "Encoding.build")
        if order not in ORDERS:
            raise InputError("order", order, f"unknown variable order (valid: "
                             f"{', '.join(ORDERS)})", "Encoding.build")
        validate(spec)  # before any BDD exists: no manager is left in a traceback
        game_spec, aux = reduce_transition_goals(spec)
        be = make_backend(backend, "synthesize(backend=...)") if isinstance(backend, str) \
            else backend
        enc = cls(spec=game_spec, backend=be, user_spec=spec, aux=aux, arith=arith,
                  order=order)
        be.set_reordering(False)  # keep the interleaved order while building
        enc._declare()
        enc.clause_bdd = [enc._clause(c) for c in enc.spec.clauses]
        be.set_reordering(reordering)
        return enc

    def _declare(self) -> None:
        bdd = self.backend.bdd
        seen: set[str] = set()
        players = [v for v in self.spec.vars if v.owner == "env"] + \
            [v for v in self.spec.vars if v.owner == "sys"]
        levels = players if self.order == "declared" else \
            [v for v in players if v.kind == "int"] + [v for v in players if v.kind != "int"]
        for v in players:
            if v.name in seen:
                raise InputError("vars", v.name, "variable declared twice", self.spec.file)
            seen.add(v.name)
            if v.kind == "int" and v.hi < v.lo:
                raise InputError(v.name, (v.lo, v.hi), "empty integer range", self.spec.file)
            names = [v.name] if v.kind == "bool" else \
                [f"{v.name}@{k}" for k in reversed(range(_nbits(v)))]
            self.bits[v.name] = names
            for b in names:
                (self.env_cur if v.owner == "env" else self.sys_cur).append(b)
                (self.env_next if v.owner == "env" else self.sys_next).append(prime(b))
        for v in levels:
            for b in self.bits[v.name]:
                bdd.declare(b, prime(b))
        self.rename_map = {b: prime(b) for b in self.env_cur + self.sys_cur}
        self.unprime_map = {prime(b): b for b in self.env_cur + self.sys_cur}
        self.dom_env = self._dom(self.spec.env_vars, False)
        self.dom_sys = self._dom(self.spec.sys_vars, False)
        self.dom_env_next = self._dom(self.spec.env_vars, True)
        self.dom_sys_next = self._dom(self.spec.sys_vars, True)
        self.dom = self.dom_env & self.dom_sys

    def _dom(self, vars_: tuple[Var, ...], nxt: bool) -> Node:
        bdd = self.backend.bdd
        u = bdd.true
        for v in vars_:
            if v.kind == "int" and (v.hi - v.lo + 1) != 1 << _nbits(v):
                names = self.bits[v.name]
                if nxt:
                    names = [prime(b) for b in names]
                # value - lo <= hi - lo: an unsigned comparator on the bits (MSB first)
                u &= self._le_const([bdd.var(b) for b in names], v.hi - v.lo)
        return u

    def _le_const(self, bits_msb: list[Node], c: int) -> Node:
        """``code <= c`` for the unsigned number whose bits (MSB first) are ``bits_msb``."""
        bdd = self.backend.bdd
        n = len(bits_msb)
        le = bdd.true  # the suffix below bit k is <= c's suffix
        for k in range(n):  # from the least significant bit up
            b = bits_msb[n - 1 - k]
            if (c >> k) & 1:
                le = ~b | le
            else:
                le = ~b & le
        return le

    # ------------------------------------------------------------------ cubes and decoding
    def value_assignment(self, v: Var, value: bool | int, nxt: bool = False) -> dict[str, bool]:
        """The bit assignment ``{bdd var: bool}`` encoding ``v = value`` (``nxt``: primed bits)."""
        names = self.bits[v.name]
        if nxt:
            names = [prime(b) for b in names]
        if v.kind == "bool":
            return {names[0]: bool(value)}
        code = int(value) - v.lo
        n = len(names)
        return {b: bool((code >> (n - 1 - k)) & 1) for k, b in enumerate(names)}

    def value_cube(self, v: Var, value: bool | int, nxt: bool = False) -> Node:
        """The BDD of ``v = value`` (``nxt``: in the next step)."""
        return self.backend.bdd.cube(self.value_assignment(v, value, nxt))

    def assignment(self, state: dict[str, bool | int], vars_: tuple[Var, ...] | None = None,
                   nxt: bool = False) -> dict[str, bool]:
        """Bit assignment of the valuation ``state`` (``{spec var: value}``) over ``vars_``."""
        out: dict[str, bool] = {}
        for v in (self.spec.vars if vars_ is None else vars_):
            out.update(self.value_assignment(v, state[v.name], nxt))
        return out

    def decode(self, bits: dict[str, bool], vars_: tuple[Var, ...], nxt: bool = False
               ) -> dict[str, bool | int]:
        """Inverse of :meth:`assignment`: the values of ``vars_`` from a bit assignment."""
        out: dict[str, bool | int] = {}
        for v in vars_:
            names = self.bits[v.name]
            if nxt:
                names = [prime(b) for b in names]
            if v.kind == "bool":
                out[v.name] = bool(bits[names[0]])
            else:
                code = 0
                for b in names:
                    code = (code << 1) | int(bool(bits[b]))
                out[v.name] = v.lo + code
        return out

    def prime(self, u: Node) -> Node:
        """Rename every current bit of ``u`` to its next copy."""
        return self.backend.bdd.let(self.rename_map, u)

    def unprime(self, u: Node) -> Node:
        """Rename every next bit of ``u`` to its current copy (``u`` reads next bits only)."""
        return self.backend.bdd.let(self.unprime_map, u)

    def swap(self, u: Node) -> Node:
        """``u`` with every current bit and its next copy exchanged (simultaneously)."""
        return self.backend.bdd.let(self.rename_map | self.unprime_map, u)

    # ------------------------------------------------------------------ expressions
    def _where(self, clause: Clause | None) -> str:
        if clause is None:
            return self.spec.file
        return f"{clause.loc} (clause {clause.label})"

    def _var(self, name: str, clause: Clause | None) -> Var:
        try:
            return self.spec.var(name)
        except KeyError:
            raise InputError("variable", name, "not declared in the spec",
                             self._where(clause)) from None

    def _ref_map(self, r: Ref, clause: Clause | None) -> dict[int, Node]:
        key = (r.name, r.next)
        if key not in self._maps:
            v = self._var(r.name, clause)
            if v.kind != "int":
                raise InputError("expression", r.name, "boolean variable used as an integer",
                                 self._where(clause))
            self._maps[key] = {val: self.value_cube(v, val, r.next) for val in v.values}
        return self._maps[key]

    def int_map(self, e: Expr, clause: Clause | None = None) -> dict[int, Node]:
        """The value map ``{value: BDD}`` of the integer expression ``e``."""
        bdd = self.backend.bdd
        if isinstance(e, Const):
            if isinstance(e.value, bool):
                raise InputError("expression", e.value, "boolean constant used as an integer",
                                 self._where(clause))
            return {int(e.value): bdd.true}
        if isinstance(e, Ref):
            return self._ref_map(e, clause)
        if isinstance(e, Arith):
            lm, rm = self.int_map(e.left, clause), self.int_map(e.right, clause)
            out: dict[int, Node] = {}
            for a, ua in lm.items():
                for b, ub in rm.items():
                    if e.op == "%" and b == 0:
                        raise InputError("expression", "% 0", "modulo by zero is possible",
                                         self._where(clause))
                    val = a + b if e.op == "+" else a - b if e.op == "-" else \
                        a * b if e.op == "*" else a % b
                    w = ua & ub
                    if w == bdd.false:
                        continue
                    out[val] = out[val] | w if val in out else w
            return out
        raise InputError("expression", type(e).__name__, "not an integer expression",
                         self._where(clause))

    def _is_int(self, e: Expr, clause: Clause | None) -> bool:
        if isinstance(e, Const):
            return not isinstance(e.value, bool)
        if isinstance(e, Ref):
            return self._var(e.name, clause).kind == "int"
        return isinstance(e, Arith)

    def expr(self, e: Expr, clause: Clause | None = None) -> Node:
        """The BDD of the boolean expression ``e`` over current and primed bits."""
        bdd = self.backend.bdd
        if isinstance(e, Const):
            if not isinstance(e.value, bool):
                raise InputError("expression", e.value, "integer constant used as a formula",
                                 self._where(clause))
            return bdd.true if e.value else bdd.false
        if isinstance(e, Ref):
            v = self._var(e.name, clause)
            if v.kind != "bool":
                raise InputError("expression", e.name, "integer variable used as a formula",
                                 self._where(clause))
            return bdd.var(prime(e.name) if e.next else e.name)
        if isinstance(e, Not):
            return ~self.expr(e.arg, clause)
        if isinstance(e, And):
            u = bdd.true
            for a in e.args:
                u &= self.expr(a, clause)
            return u
        if isinstance(e, Or):
            u = bdd.false
            for a in e.args:
                u |= self.expr(a, clause)
            return u
        if isinstance(e, Implies):
            return ~self.expr(e.left, clause) | self.expr(e.right, clause)
        if isinstance(e, Iff):
            return self.expr(e.left, clause).equiv(self.expr(e.right, clause))
        if isinstance(e, Cmp):
            li, ri = self._is_int(e.left, clause), self._is_int(e.right, clause)
            if not li and not ri:
                if e.op not in ("=", "!="):
                    raise InputError("expression", e.op, "order comparison of booleans",
                                     self._where(clause))
                u = self.expr(e.left, clause).equiv(self.expr(e.right, clause))
                return u if e.op == "=" else ~u
            if li != ri:
                raise InputError("expression", e.op, "compares a boolean with an integer",
                                 self._where(clause))
            if self.arith == "bits":
                return self._bits_cmp(e, clause)
            return self._cmp(e.op, self.int_map(e.left, clause), self.int_map(e.right, clause))
        if isinstance(e, Arith):
            raise InputError("expression", e.op, "integer arithmetic used as a formula",
                             self._where(clause))
        raise InputError("expression", repr(e), "not an expression node", self._where(clause))

    def _cmp(self, op: str, lm: dict[int, Node], rm: dict[int, Node]) -> Node:
        bdd = self.backend.bdd
        if op in ("=", "!="):
            u = bdd.false
            for a, ua in lm.items():
                if a in rm:
                    u |= ua & rm[a]
            if op == "=":
                return u
            # a != b: some pair of different values
            return self._cmp("<", lm, rm) | self._cmp(">", lm, rm)
        if op in (">", ">="):
            return self._cmp("<" if op == ">" else "<=", rm, lm)
        strict = op == "<"
        # left < right: for each right value b, the union of left values below b
        keys = sorted(set(lm) | set(rm))
        below = bdd.false
        u = bdd.false
        for k in keys:
            if not strict and k in lm:
                below |= lm[k]
            if k in rm and below != bdd.false:
                u |= rm[k] & below
            if strict and k in lm:
                below |= lm[k]
        return u

    # ------------------------------------------------------------------ integers on the bits
    def _range(self, e: Expr, out: list[tuple[int, int]]) -> tuple[int, int]:
        """The value range of the integer expression ``e``; appends every range the bit
        encoding of ``e`` must hold (sub-expressions, and the differences ``%`` forms)."""
        if isinstance(e, Const):
            r = (int(e.value), int(e.value))
        elif isinstance(e, Ref):
            v = self.spec.var(e.name)
            r = (v.lo, v.hi)
            out.append((0, v.hi - v.lo))
        elif isinstance(e, Arith):
            (a, b), (p, q) = self._range(e.left, out), self._range(e.right, out)
            if e.op == "+":
                r = (a + p, b + q)
            elif e.op == "-":
                r = (a - q, b - p)
            elif e.op == "*":
                ps = [a * p, a * q, b * p, b * q]
                r = (min(ps), max(ps))
            else:
                r = (0, q - 1) if p > 0 else (p + 1, 0)
                if p == q and p > 0:  # x - q m for the quotients q of x's range
                    out.append((a - (b // p + 1) * p, b - (a // p) * p))
        else:  # validate() admits nothing else here
            raise InputError("expression", type(e).__name__, "not an integer expression",
                             self.spec.file)
        out.append(r)
        return r

    def _bits_cmp(self, e: Cmp, clause: Clause | None) -> Node:
        bdd = self.backend.bdd
        # x = c for a variable: one cube, as in the value-map encoding
        for r, c in ((e.left, e.right), (e.right, e.left)):
            if isinstance(r, Ref) and isinstance(c, Const) and e.op in ("=", "!="):
                v = self._var(r.name, clause)
                val = int(c.value)
                cube = self.value_cube(v, val, r.next) if v.lo <= val <= v.hi else bdd.false
                return cube if e.op == "=" else ~cube
        spans: list[tuple[int, int]] = []
        (a, b), (p, q) = self._range(e.left, spans), self._range(e.right, spans)
        spans += [(a - q, b - p), (p - b, q - a)]  # left - right and right - left
        w = _signed_width(min(s for s, _ in spans), max(t for _, t in spans))
        x, y = self._bv(e.left, w, clause), self._bv(e.right, w, clause)
        if e.op in ("=", "!="):
            u = bdd.true
            for xi, yi in zip(x, y, strict=True):
                u &= xi.equiv(yi)
            return u if e.op == "=" else ~u
        if e.op in (">", ">="):
            x, y = y, x
        d = self._bv_sub(x, y)  # exact: w holds left - right
        lt = d[-1]  # the sign bit: left < right
        if e.op in ("<", ">"):
            return lt
        zero = bdd.true
        for di in d:
            zero &= ~di
        return lt | zero

    def _bv_const(self, c: int, w: int) -> list[Node]:
        bdd = self.backend.bdd
        return [bdd.true if (c >> i) & 1 else bdd.false for i in range(w)]

    def _bv_add(self, x: list[Node], y: list[Node], carry: Node | None = None) -> list[Node]:
        bdd = self.backend.bdd
        c = bdd.false if carry is None else carry
        out = []
        for xi, yi in zip(x, y, strict=True):
            h = ~xi.equiv(yi)  # xor (dd's Function has no ^)
            out.append(~h.equiv(c))
            c = (xi & yi) | (c & h)
        return out

    def _bv_sub(self, x: list[Node], y: list[Node]) -> list[Node]:
        return self._bv_add(x, [~yi for yi in y], self.backend.bdd.true)

    def _bv_mul(self, x: list[Node], y: list[Node]) -> list[Node]:
        bdd = self.backend.bdd
        w = len(x)
        acc = self._bv_const(0, w)
        for i, yi in enumerate(y):
            if yi == bdd.false:
                continue
            part = [bdd.false] * i + [yi & xj for xj in x[: w - i]]
            acc = self._bv_add(acc, part)
        return acc

    def _bv_select(self, cases: list[tuple[Node, list[Node]]], w: int) -> list[Node]:
        """The vector equal to ``vec`` where ``cond`` holds, for disjoint ``(cond, vec)``."""
        bdd = self.backend.bdd
        out = [bdd.false] * w
        for cond, vec in cases:
            out = [o | (cond & vi) for o, vi in zip(out, vec, strict=True)]
        return out

    def _bv(self, e: Expr, w: int, clause: Clause | None) -> list[Node]:
        """The ``w``-bit two's-complement vector (LSB first) of the integer expression ``e``."""
        bdd = self.backend.bdd
        if isinstance(e, Const):
            return self._bv_const(int(e.value), w)
        if isinstance(e, Ref):
            v = self._var(e.name, clause)
            names = self.bits[v.name]
            code = [bdd.var(prime(b) if e.next else b) for b in reversed(names)]
            code = (code + [bdd.false] * w)[:w]
            return code if v.lo == 0 else self._bv_add(code, self._bv_const(v.lo, w))
        if isinstance(e, Arith):
            if e.op in ("+", "-", "*"):
                x, y = self._bv(e.left, w, clause), self._bv(e.right, w, clause)
                return self._bv_add(x, y) if e.op == "+" else self._bv_sub(x, y) \
                    if e.op == "-" else self._bv_mul(x, y)
            spans: list[tuple[int, int]] = []
            a, b = self._range(e.left, spans)
            p, q = self._range(e.right, spans)
            if p == q and p > 0 and b // p - a // p + 1 <= MAX_MOD_QUOTIENTS:
                x = self._bv(e.left, w, clause)
                cases = []
                for k in range(a // p, b // p + 1):
                    r = self._bv_sub(x, self._bv_const(k * p, w))  # x - k m
                    ge = ~r[-1]  # x >= k m
                    lt = self._bv_sub(r, self._bv_const(p, w))[-1]  # x < (k + 1) m
                    cases.append((ge & lt, r))
                return self._bv_select(cases, w)
        # what the bits do not cover: the value map, read back as bits
        m = self.int_map(e, clause)
        return self._bv_select([(u, self._bv_const(val, w)) for val, u in m.items()], w)

    def _clause(self, c: Clause) -> Node:
        # typing and next() placement were checked by validate() before the manager existed
        if self.arith == "bits":
            return self.expr(compact_formula(c.formula, {v.name: v for v in self.spec.vars}), c)
        return self.expr(c.formula, c)


# ---------------------------------------------------------------------------- validation


def _where(spec: Spec, c: Clause) -> str:
    return f"{c.loc} (clause {c.label})"


def validate(spec: Spec) -> None:
    """Check the clauses of ``spec`` without BDDs: declared variables, boolean/integer typing,
    ``next`` only where the clause kind allows it (not in initial conditions; goals may read it),
    no modulo by a divisor that can be zero.

    Raises :class:`~gaitopt.errors.InputError` naming the clause (label and file:line).
    """
    names: set[str] = set()
    for v in spec.vars:
        if v.name in names:
            raise InputError("vars", v.name, "variable declared twice", spec.file)
        names.add(v.name)
        if v.kind == "int" and v.hi < v.lo:
            raise InputError(v.name, (v.lo, v.hi), "empty integer range", spec.file)
    kinds = {v.name: v for v in spec.vars}
    for c in spec.clauses:
        where = _where(spec, c)
        nexts: set[str] = set()  # the variables the clause reads in the next step

        def var(name: str, where: str = where) -> Var:
            if name not in kinds:
                raise InputError("variable", name, "not declared in the spec", where)
            return kinds[name]

        def rng(e: Expr, where: str = where, nexts: set[str] = nexts) -> tuple[int, int]:
            """Type-check the integer expression ``e`` and bound its value."""
            if isinstance(e, Const):
                if isinstance(e.value, bool):
                    raise InputError("expression", e.value, "boolean constant used as an integer",
                                     where)
                return int(e.value), int(e.value)
            if isinstance(e, Ref):
                v = var(e.name)
                if e.next:
                    nexts.add(e.name)
                if v.kind != "int":
                    raise InputError("expression", e.name, "boolean variable used as an integer",
                                     where)
                return v.lo, v.hi
            if isinstance(e, Arith):
                (a, b), (p, q) = rng(e.left), rng(e.right)
                if e.op == "+":
                    return a + p, b + q
                if e.op == "-":
                    return a - q, b - p
                if e.op == "*":
                    ps = [a * p, a * q, b * p, b * q]
                    return min(ps), max(ps)
                if p <= 0 <= q:
                    raise InputError("expression", "% 0", "modulo by a divisor that can be zero",
                                     where)
                return (0, q - 1) if p > 0 else (p + 1, 0)
            raise InputError("expression", type(e).__name__, "not an integer expression", where)

        def is_int(e: Expr) -> bool:
            if isinstance(e, Const):
                return not isinstance(e.value, bool)
            if isinstance(e, Ref):
                return var(e.name).kind == "int"
            return isinstance(e, Arith)

        def check(e: Expr, where: str = where, nexts: set[str] = nexts) -> None:
            """Type-check the boolean expression ``e``."""
            if isinstance(e, Const):
                if not isinstance(e.value, bool):
                    raise InputError("expression", e.value, "integer constant used as a formula",
                                     where)
            elif isinstance(e, Ref):
                if e.next:
                    nexts.add(e.name)
                if var(e.name).kind != "bool":
                    raise InputError("expression", e.name, "integer variable used as a formula",
                                     where)
            elif isinstance(e, Not):
                check(e.arg)
            elif isinstance(e, (And, Or)):
                for a in e.args:
                    check(a)
            elif isinstance(e, (Implies, Iff)):
                check(e.left)
                check(e.right)
            elif isinstance(e, Cmp):
                li, ri = is_int(e.left), is_int(e.right)
                if li != ri:
                    raise InputError("expression", e.op, "compares a boolean with an integer",
                                     where)
                if li:
                    rng(e.left)
                    rng(e.right)
                else:
                    if e.op not in ("=", "!="):
                        raise InputError("expression", e.op, "order comparison of booleans",
                                         where)
                    check(e.left)
                    check(e.right)
            elif isinstance(e, Arith):
                raise InputError("expression", e.op, "integer arithmetic used as a formula", where)
            else:
                raise InputError("expression", repr(e), "not an expression node", where)

        check(c.formula)
        if c.kind in ("env_init", "sys_init") and nexts:
            raise InputError("formula", sorted(nexts)[0],
                             f"next() is not allowed in a {c.kind} clause", where)
        if c.kind == "env_safety":
            bad = sorted(n for n in nexts if kinds[n].owner == "sys")
            if bad:
                raise InputError("formula", f"next({bad[0]})",
                                 "environment safety may not read the system's next values",
                                 where)


def clause_differences(a: Spec, b: Spec, backend: str = "cudd",
                       arith: tuple[str, str] = ("cases", "bits")) -> list[str]:
    """The labels of the clauses that mean different things in ``a`` and ``b``.

    Both specs must declare the same variables (names, owners, kinds, domains) and the same
    clause labels and kinds in the same order (else :class:`~gaitopt.errors.InputError` names
    the first mismatch). A clause differs when its BDD, restricted to the variables' domains
    (current and next), differs: the check is exact, whatever the formulas look like (a case
    split against its folded arithmetic, a ground formula against another tool's rewriting).
    ``arith`` are the integer encodings of ``a`` and ``b``: by default ``a`` is the reference,
    encoded case by case as written, and ``b`` goes through the folding and the bits.
    """
    if [(v.name, v.owner, v.kind, v.lo, v.hi) for v in a.vars] != \
            [(v.name, v.owner, v.kind, v.lo, v.hi) for v in b.vars]:
        raise InputError("spec", b.name, "declares other variables than " + a.name, b.file)
    if [(c.label, c.kind) for c in a.clauses] != [(c.label, c.kind) for c in b.clauses]:
        raise InputError("spec", b.name, "has other clause labels or kinds than " + a.name,
                         b.file)
    be = make_backend(backend, "clause_differences(backend=...)")
    ea, eb = Encoding.build(a, be, arith=arith[0]), Encoding.build(b, be, arith=arith[1])
    if [c.label for c in ea.spec.clauses] != [c.label for c in eb.spec.clauses]:
        raise InputError("spec", b.name, "reduces its goals over transitions differently "
                         "from " + a.name, b.file)
    care = ea.dom & ea.dom_env_next & ea.dom_sys_next
    return [c.label for c, ua, ub in zip(ea.spec.clauses, ea.clause_bdd, eb.clause_bdd,
                                         strict=True) if (ua & care) != (ub & care)]
