"""The GR(1) fixpoint on BDDs (Piterman, Pnueli and Sa'ar 2006; Bloem et al., JCSS 2012).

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
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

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
    rings: list[tuple[list[Node], list[list[Node]]]] | None
    passes: int
    cpres: int


def solve(game: Game, early_stop: bool = True, recycle: bool = True) -> Solution:
    """Run the GR(1) fixpoint on ``game``; see the module docstring for the formula and tricks.

    ``early_stop`` returns as soon as the initial condition is lost (then ``rings`` is None and
    ``Z`` only over-approximates the winning region); ``recycle`` turns fixpoint recycling on.
    """
    enc = game.enc
    bdd = enc.backend.bdd
    dom = enc.dom
    Z = dom
    memo: dict[int, list[list[Node]]] = {}
    last_goal: dict[int, Node] = {}
    last_rings: dict[int, tuple[list[Node], list[list[Node]]]] = {}
    notJe = [dom & ~J for J in game.J_e]
    passes = 0
    ncpre = 0
    while True:
        passes += 1
        Z_old = Z
        rings: list[tuple[list[Node], list[list[Node]]]] = []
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
