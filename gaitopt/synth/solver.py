r"""The GR(1) fixpoint on BDDs (Piterman, Pnueli and Sa'ar 2006; Bloem et al., JCSS 2012).

Semantics (those of :mod:`gaitopt.spec.model`): Mealy game, the environment moves first; the
system's controllable predecessor of a set ``Z`` of states is

    cpre(Z) = forall e'. (dom_e' & rho_e -> exists s'. (dom_s' & rho_s & Z'))

which is also the strict-realizability reading: a move of the environment that breaks its
safety ``rho_e`` frees the system from its own safety from then on. The winning region is

    W = nu Z. AND_j mu Y. OR_i nu X. (J_s^j & cpre(Z)) | cpre(Y) | (!J_e^i & cpre(X))

and the spec is realizable iff ``forall e. dom_e -> exists s. dom_s & (theta_e -> theta_s & W)``
(for every allowed environment initial valuation, some system initial valuation wins).

Engineering (each measurable with ``gaitopt bench synth``):

* Gauss-Seidel update of ``Z`` (``Z := Z & Y_j`` after every goal ``j``) so later goals see the
  smaller ``Z`` in the same pass; ``Z`` decreases monotonically.
* Fixpoint recycling (Bloem et al. sec. 5.2): because ``Z`` only shrinks, the ``nu X`` for goal
  ``j``, ring ``r``, assumption ``i`` of the next pass lies below the one of this pass, so it
  starts from it (from the last ring's value when the new ``Y`` needs more rings) instead of
  from ``dom``. Iterating a monotone map downward from a fixpoint of a larger map reaches the
  greatest fixpoint.
* ``Z`` enters ``mu Y`` only through the target ``J_s^j & cpre(Z)``: a goal whose target has
  not changed since its ``Y_j`` was last computed is skipped (fixpoint and rings reused), so the
  confirming last pass costs one ``cpre`` per goal whose target did not move.
* Early termination: ``Z`` over-approximates ``W``; as soon as the initial condition fails for
  ``Z`` the spec is unrealizable and the solver stops (``early_stop=True``).
* The rings ``Y_j^r`` and ``X_j^{r,i}`` of the last pass (computed with the final ``Z``) are kept
  for strategy extraction.
* Rings without renaming: every ``cpre`` reads its argument over the next bits, and the ring
  iteration of a game without environment goals (the gait specs) is a chain of ``cpre``\ s, one
  per ring. Instead of renaming each ring to the next bits, the solver alternates: from a ring
  over the current bits it applies ``cpre`` with the relations' current and next bits exchanged
  (precomputed once), which yields the next ring already over the next bits; from that ring it
  applies the ordinary ``cpre``, which yields one over the current bits. The rings keep the
  form they were computed in (:class:`Rings`, converted on first use); the fixpoint is detected
  one ring late, by comparing a ring with the one two before it (same form; the rings increase,
  so that equality means the ring between was the fixpoint already), and the extra ring is
  dropped, so the rings are exactly those of the plain iteration. About a third of each ring's
  work was the renaming (``gaitopt bench synth``).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import overload

from gaitopt.synth.backend import Node
from gaitopt.synth.encode import Encoding


@dataclass
class Game:
    """The BDDs of a GR(1) game: initial conditions, transition relations (with their next-step
    domain constraints), liveness sets (with the current domain), and the clause labels kept.

    ``theta_e``/``theta_s`` are over current bits; ``rho_e`` over current and env-next bits;
    ``rho_s`` over current and all next bits; ``J_e``/``J_s`` lists of current-bit sets (a spec
    without liveness of a player gets the single set ``dom``, i.e. ``GF true``).
    """

    enc: Encoding
    theta_e: Node
    theta_s: Node
    rho_e: Node
    rho_s: Node
    J_e: list[Node]
    J_s: list[Node]
    labels: list[str] = field(default_factory=list)
    _swapped: tuple[Node, Node, Node] | None = field(default=None, repr=False)

    @classmethod
    def from_encoding(cls, enc: Encoding, keep: Iterable[int] | None = None) -> Game:
        """The game of the clauses ``enc.spec.clauses[k]`` for ``k`` in ``keep`` (all: None)."""
        bdd = enc.backend.bdd
        idx = range(len(enc.spec.clauses)) if keep is None else sorted(set(keep))
        parts: dict[str, list[Node]] = {k: [] for k in (
            "env_init", "sys_init", "env_safety", "sys_safety", "env_liveness", "sys_liveness")}
        labels = []
        for k in idx:
            c = enc.spec.clauses[k]
            parts[c.kind].append(enc.clause_bdd[k])
            labels.append(c.label)

        def conj(us: list[Node]) -> Node:
            u = bdd.true
            for w in us:
                u &= w
            return u

        J_e = [u & enc.dom for u in parts["env_liveness"]] or [enc.dom]
        J_s = [u & enc.dom for u in parts["sys_liveness"]] or [enc.dom]
        return cls(
            enc=enc,
            theta_e=conj(parts["env_init"]),
            theta_s=conj(parts["sys_init"]),
            rho_e=conj(parts["env_safety"]) & enc.dom_env_next,
            rho_s=conj(parts["sys_safety"]) & enc.dom_sys_next,
            J_e=J_e,
            J_s=J_s,
            labels=labels,
        )

    # ------------------------------------------------------------------ predecessors
    def cpre(self, Z: Node) -> Node:
        """Controllable predecessor (Mealy): ``forall e'. rho_e -> exists s'. rho_s & Z'``."""
        enc = self.enc
        ae = enc.backend.and_exists
        u = ae(self.rho_s, enc.prime(Z), enc.sys_next)
        v = ae(self.rho_e, ~u, enc.env_next)
        return ~v & enc.dom

    def cpre_of_next(self, Zp: Node) -> Node:
        """:meth:`cpre` of the set whose copy over the next bits is ``Zp`` (no renaming)."""
        enc = self.enc
        ae = enc.backend.and_exists
        u = ae(self.rho_s, Zp, enc.sys_next)
        v = ae(self.rho_e, ~u, enc.env_next)
        return ~v & enc.dom

    def cpre_to_next(self, Z: Node) -> Node:
        """:meth:`cpre` of ``Z`` (current bits), returned over the next bits: the same
        predecessor computed with the relations' current and next bits exchanged."""
        enc = self.enc
        if self._swapped is None:
            self._swapped = (enc.swap(self.rho_s), enc.swap(self.rho_e),
                             enc.dom_env_next & enc.dom_sys_next)
        rho_s, rho_e, dom_next = self._swapped
        ae = enc.backend.and_exists
        u = ae(rho_s, Z, enc.sys_cur)
        v = ae(rho_e, ~u, enc.env_cur)
        return ~v & dom_next

    def epre(self, Z: Node) -> Node:
        """Environment forcing predecessor: ``exists e'. rho_e & forall s'. rho_s -> Z'``.

        The dual of :meth:`cpre` (``epre(Z) = dom & !cpre(dom & !Z)``); a move after which the
        system has no allowed answer counts as forcing any ``Z`` (the system broke its safety).
        """
        enc = self.enc
        ae = enc.backend.and_exists
        bad = ae(self.rho_s, ~enc.prime(Z), enc.sys_next)  # some allowed answer leaves Z
        return ae(self.rho_e, ~bad, enc.env_next) & enc.dom

    def init_ok(self, Z: Node) -> bool:
        """``forall e. dom_e -> exists s. dom_s & (theta_e -> theta_s & Z)``."""
        enc = self.enc
        bdd = enc.backend.bdd
        u = bdd.exist(enc.sys_cur, enc.dom_sys & (~self.theta_e | (self.theta_s & Z)))
        return bdd.forall(enc.env_cur, ~enc.dom_env | u) == bdd.true

    def winning_init(self, Z: Node) -> Node:
        """The winning initial states ``dom & theta_e & theta_s & Z`` (current bits)."""
        return self.enc.dom & self.theta_e & self.theta_s & Z


class Rings(Sequence[Node]):
    """The rings of one goal, each kept over the bits it was computed on.

    ``rings[r]`` is ring ``r`` over the current bits and :meth:`primed` the same ring over the
    next bits; whichever was not computed is renamed on first use and kept.
    """

    def __init__(self, enc: Encoding) -> None:
        self._enc = enc
        self._cur: list[Node | None] = []
        self._nxt: list[Node | None] = []

    def append(self, u: Node, primed: bool) -> None:
        """Add the next ring, ``u`` over the next bits if ``primed`` else the current ones."""
        self._cur.append(None if primed else u)
        self._nxt.append(u if primed else None)

    def pop(self) -> None:
        """Drop the last ring."""
        self._cur.pop()
        self._nxt.pop()

    def raw(self, r: int) -> tuple[Node, bool]:
        """Ring ``r`` in the form it was computed in, and whether that is over the next bits."""
        u = self._cur[r]
        return (u, False) if u is not None else (self._nxt[r], True)

    def __len__(self) -> int:
        return len(self._cur)

    @overload
    def __getitem__(self, r: int) -> Node: ...

    @overload
    def __getitem__(self, r: slice) -> list[Node]: ...

    def __getitem__(self, r: int | slice) -> Node | list[Node]:
        if isinstance(r, slice):
            return [self[k] for k in range(*r.indices(len(self)))]
        u = self._cur[r]
        if u is None:
            u = self._enc.unprime(self._nxt[r])
            self._cur[r] = u
        return u

    def primed(self, r: int) -> Node:
        """Ring ``r`` over the next bits."""
        u = self._nxt[r]
        if u is None:
            u = self._enc.prime(self._cur[r])
            self._nxt[r] = u
        return u

    def __iter__(self) -> Iterator[Node]:
        return (self[k] for k in range(len(self)))


class _SameX(Sequence[list[Node]]):
    """``X[r] = [Y[r]] * m``: without environment goals each ``nu X`` is its ring's start."""

    def __init__(self, rings: Rings, m: int) -> None:
        self._rings, self._m = rings, m

    def __len__(self) -> int:
        return len(self._rings)

    @overload
    def __getitem__(self, r: int) -> list[Node]: ...

    @overload
    def __getitem__(self, r: slice) -> list[list[Node]]: ...

    def __getitem__(self, r: int | slice) -> list[Node] | list[list[Node]]:
        if isinstance(r, slice):
            return [self[k] for k in range(*r.indices(len(self)))]
        return [self._rings[r]] * self._m


def _rings_alternating(game: Game, goal: Node, m: int) -> tuple[Rings, _SameX, int]:
    r"""The rings ``Y_{r+1} = goal | cpre(Y_r)`` from ``Y_0 = false``, alternating between the
    current and the next bits (module docstring), and the number of ``cpre``\ s."""
    enc = game.enc
    bdd = enc.backend.bdd
    goal_p = enc.prime(goal)
    Ys = Rings(enc)
    Y, primed, n = bdd.false, False, 0
    while True:
        Y = (goal_p | game.cpre_to_next(Y)) if not primed else (goal | game.cpre_of_next(Y))
        primed = not primed
        n += 1
        Ys.append(Y, primed)
        k = len(Ys) - 1
        if k == 0 and Y == bdd.false:
            break
        if k >= 1:
            back = bdd.false if k == 1 else Ys.raw(k - 2)[0]  # same form as Y
            if Y == back:  # then ring k - 1 equalled ring k - 2: the plain loop stopped there
                Ys.pop()
                break
    return Ys, _SameX(Ys, m), n


@dataclass
class Solution:
    """What :func:`solve` found.

    ``Z`` is the winning region (an over-approximation when ``early`` is true); ``realizable``
    the verdict; ``rings[j] = (Y, X)`` with ``Y[r]`` the increasing rings of goal ``j`` (the last
    repeated once) and ``X[r][i]`` the ``nu X`` of ring ``r`` and assumption ``i`` (final pass
    only, ``None`` when stopped early); ``passes`` the number of ``nu Z`` passes and ``cpres`` the
    number of controllable-predecessor computations.
    """

    Z: Node
    realizable: bool
    early: bool
    rings: list[tuple[Sequence[Node], Sequence[list[Node]]]] | None
    passes: int
    cpres: int


def solve(game: Game, early_stop: bool = True, recycle: bool = True, alternate: bool = True
          ) -> Solution:
    """Run the GR(1) fixpoint on ``game``; see the module docstring for the formula and tricks.

    ``early_stop`` returns as soon as the initial condition is lost (then ``rings`` is None and
    ``Z`` only over-approximates the winning region); ``recycle`` turns fixpoint recycling on;
    ``alternate`` computes the rings of a game without environment goals without renaming
    (module docstring; the same rings either way).
    """
    enc = game.enc
    bdd = enc.backend.bdd
    dom = enc.dom
    Z = dom
    memo: dict[int, Sequence[list[Node]]] = {}
    last_goal: dict[int, Node] = {}
    last_rings: dict[int, tuple[Sequence[Node], Sequence[list[Node]]]] = {}
    notJe = [dom & ~J for J in game.J_e]
    chain = alternate and all(nJ == bdd.false for nJ in notJe)
    passes = 0
    ncpre = 0
    while True:
        passes += 1
        Z_old = Z
        rings: list[tuple[Sequence[Node], Sequence[list[Node]]]] = []
        for j, Jj in enumerate(game.J_s):
            goal = Jj & game.cpre(Z)
            ncpre += 1
            if last_goal.get(j) == goal:
                # Z enters mu Y only through goal = J_s^j & cpre(Z): same goal, same Y_j, rings
                rings.append(last_rings[j])
                Z = Z & last_rings[j][0][-1]
                if early_stop and not game.init_ok(Z):
                    return Solution(Z, False, True, None, passes, ncpre)
                continue
            last_goal[j] = goal
            if chain:
                Yc, Xc, n = _rings_alternating(game, goal, len(notJe))
                ncpre += n
                rings.append((Yc, Xc))
                last_rings[j] = (Yc, Xc)
                Z = Z & Yc[-1]
                if early_stop and not game.init_ok(Z):
                    return Solution(Z, False, True, None, passes, ncpre)
                continue
            Y = bdd.false
            Ys: list[Node] = []
            Xs: list[list[Node]] = []
            old = memo.get(j) if recycle else None
            r = 0
            while True:
                start = goal | game.cpre(Y)
                ncpre += 1
                Y_new = Y
                Xr: list[Node] = []
                for i, nJ in enumerate(notJe):
                    if nJ == bdd.false:
                        # J_e^i = true (no assumption goal): nu X. start | false = start
                        Xr.append(start)
                        Y_new = Y_new | start
                        continue
                    X = dom if old is None else old[min(r, len(old) - 1)][i]
                    while True:
                        X_new = start | (nJ & game.cpre(X))
                        ncpre += 1
                        if X_new == X:
                            break
                        X = X_new
                    Xr.append(X)
                    Y_new = Y_new | X
                Ys.append(Y_new)
                Xs.append(Xr)
                if Y_new == Y:
                    break
                Y = Y_new
                r += 1
            memo[j] = Xs
            rings.append((Ys, Xs))
            last_rings[j] = (Ys, Xs)
            Z = Z & Y
            if early_stop and not game.init_ok(Z):
                return Solution(Z, False, True, None, passes, ncpre)
        if Z == Z_old:
            break
    return Solution(Z, game.init_ok(Z), False, rings, passes, ncpre)
