"""Counterstrategies: how the environment defeats an unrealizable spec.

The environment's winning region is computed with the rank-1 Rabin fixpoint of Koenighofer
(2009) (the form omega's ``solve_rabin_game`` and JTLV use for counterstrategies):

    E = mu Z. OR_j nu Y. AND_i mu X. epre(Z) | (!J_s^j & ((J_e^i & epre(Y)) | epre(X)))

with ``epre`` the environment's forcing predecessor (:meth:`Game.epre`). Every state of ``E``
is won by the explicit environment machine extracted below, and ``E`` equals the complement of
the system's winning region (``CounterStrategy.complete`` records that check for each run).

The machine is Moore for the environment, Mealy for the system: a node is a full valuation; the
environment's next values are fixed by the node (all successors carry the same ``e'``), and the
node has one successor for every answer ``s'`` the system's safety allows (none at all when the
system is left without an allowed answer: it has broken its safety). Memory ``(level, j, i)``:
the rank of ``Z``, the system goal ``j`` the environment keeps false for ever, and the
environment goal ``i`` it is visiting next. Moves, in order of priority:

1. into the lower ``Z`` level when that can be forced (memory re-derived from the new state);
2. at a ``J_e^i`` state, into ``Y_j`` (then ``i := i + 1``);
3. otherwise one ``X`` ring down toward such a state.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from gaitopt.errors import GaitoptError, InputError
from gaitopt.synth.backend import Node
from gaitopt.synth.solver import Game
from gaitopt.synth.strategy import (
    Strategy,
    StrategyNode,
    Value,
    minimize_machine,
    project_out,
)


@dataclass
class CounterStrategy(Strategy):
    """An explicit environment strategy (same JSON as :class:`Strategy` plus ``"player": "env"``).

    ``goal`` of a node is the system liveness clause index the environment denies there;
    ``initial_env`` the initial environment valuation it plays;
    ``complete`` is True when the environment's computed winning region equals the complement
    of the system's (checked on every construction).
    """

    complete: bool = True
    initial_env: dict[str, Value] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """The strategy-file dict with ``"player": "env"`` and ``"initial_env"`` (the initial
        environment valuation it picks; kept even when the system has no allowed initial
        answer at all and there are no initial nodes)."""
        d = super().to_json()
        d["player"] = "env"
        d["initial_env"] = dict(self.initial_env)
        return d

    def step(self, node_id: int, sys_values: Mapping[str, Any]) -> int:
        """The successor of ``node_id`` after the system answers ``sys_values`` (next values)."""
        n = self.node(node_id)
        missing = [v for v in self.sys if v not in sys_values]
        if missing:
            raise InputError("sys_values", dict(sys_values), f"missing {missing}",
                             "CounterStrategy.step")
        for k in n.succ:
            if all(self.nodes[k].state[v] == sys_values[v] for v in self.sys):
                return k
        raise InputError("sys_values", dict(sys_values),
                         f"not an answer the system's safety allows from node {node_id}",
                         "CounterStrategy.step")


@dataclass
class EnvSolution:
    """The environment fixpoint: ``E`` and its rings ``Zs``, ``levels[L][j] = (Y, X[i][m])``."""

    E: Node
    Zs: list[Node]
    levels: list[list[tuple[Node, list[list[Node]]]]]


def solve_env(game: Game) -> EnvSolution:
    """Compute the environment's winning region with rings (formula in the module docstring)."""
    enc = game.enc
    bdd = enc.backend.bdd
    dom = enc.dom
    Z = bdd.false
    Zs = [Z]
    levels: list[list[tuple[Node, list[list[Node]]]]] = []
    while True:
        eZ = game.epre(Z)
        level: list[tuple[Node, list[list[Node]]]] = []
        Z_new = Z
        for Js in game.J_s:
            nJ = dom & ~Js
            Y = dom
            while True:
                eY = game.epre(Y)
                Y_new = dom
                Xall: list[list[Node]] = []
                for Je in game.J_e:
                    base = eZ | (nJ & Je & eY)
                    X = bdd.false
                    Xr: list[Node] = []
                    while True:
                        X_new = X | base | (nJ & game.epre(X))
                        Xr.append(X_new)
                        if X_new == X:
                            break
                        X = X_new
                    Xall.append(Xr)
                    Y_new &= X
                if Y_new == Y:
                    break
                Y = Y_new
            level.append((Y, Xall))
            Z_new = Z_new | Y
        if Z_new == Z:
            break
        levels.append(level)
        Z = Z_new
        Zs.append(Z)
    return EnvSolution(Z, Zs, levels)


def extract_counterstrategy(game: Game, W: Node, minimize: bool = True,
                            max_nodes: int = 50_000) -> CounterStrategy:
    """The explicit environment strategy of an unrealizable game whose system winning region is
    ``W`` (exact, not an early-stopped over-approximation). Raises :class:`GaitoptError` if the
    spec is realizable or the machine exceeds ``max_nodes`` nodes."""
    enc = game.enc
    bdd = enc.backend.bdd
    spec = enc.spec
    evars, svars = spec.env_vars, spec.sys_vars
    allv = evars + svars
    sol = solve_env(game)
    complete = sol.E == (enc.dom & ~W)
    E = sol.E
    n_e = len(game.J_e)

    def let(bits: dict[str, bool], u: Node) -> Node:
        # a player without variables gives an empty assignment (dd warns on an empty let)
        return bdd.let(bits, u) if bits else u

    def holds(u: Node, cur: dict[str, bool]) -> bool:
        return let(cur, u) == bdd.true

    def derive(cur: dict[str, bool]) -> tuple[int, int, int]:
        for L, level in enumerate(sol.levels):
            for j, (Y, _) in enumerate(level):
                if holds(Y, cur):
                    return (L, j, 0)
        raise GaitoptError("extract_counterstrategy: state outside the env region (bug)")

    # initial environment valuation: for every allowed system answer, the state is env-winning
    good_e0 = bdd.forall(enc.sys_cur, ~enc.dom_sys | (game.theta_e & (~game.theta_s | E)))
    good_e0 &= enc.dom_env
    e0 = enc.backend.pick(good_e0, enc.env_cur)
    if e0 is None:
        raise GaitoptError("extract_counterstrategy: the environment cannot win from the initial "
                           "condition (the spec is realizable)")
    nodes: dict[tuple[tuple[Value, ...], tuple[int, int, int]], int] = {}
    order: list[tuple[dict[str, Value], tuple[int, int, int], bool]] = []
    succ: list[list[int]] = []
    queue: deque[int] = deque()

    def add(vals: dict[str, Value], mem: tuple[int, int, int] | None, initial: bool) -> int:
        if mem is None:
            mem = derive(enc.assignment(vals))
        key = (tuple(vals[v.name] for v in allv), mem)
        if key in nodes:
            return nodes[key]
        if len(order) >= max_nodes:
            raise GaitoptError(f"extract_counterstrategy: more than max_nodes={max_nodes} nodes")
        nodes[key] = len(order)
        order.append((vals, mem, initial))
        succ.append([])
        queue.append(nodes[key])
        return nodes[key]

    sys0 = let(e0, game.theta_s & enc.dom_sys)
    for s0 in enc.backend.pick_iter(sys0, enc.sys_cur):
        add(enc.decode(e0, evars) | enc.decode(s0, svars), None, True)

    while queue:
        k = queue.popleft()
        vals, (L, j, i), _ = order[k]
        cur = enc.assignment(vals)
        Y, Xall = sol.levels[L][j]
        eZ = game.epre(sol.Zs[L])
        if holds(eZ, cur):
            target, mem = sol.Zs[L], None
        elif holds(game.J_e[i], cur) and not holds(game.J_s[j], cur) and holds(game.epre(Y), cur):
            target, mem = Y, (L, j, (i + 1) % n_e)
        else:
            Xr = Xall[i]
            m = next((r for r, X in enumerate(Xr) if holds(X, cur)), None)
            if m is None:
                raise GaitoptError("extract_counterstrategy: state outside X (bug)")
            target, mem = (Xr[m - 1] if m >= 1 else bdd.false), (L, j, i)
        rho_s = let(cur, game.rho_s)
        escape = enc.backend.and_exists(rho_s, ~enc.prime(target), enc.sys_next)
        moves = let(cur, game.rho_e) & ~escape
        stay = bdd.cube(enc.assignment(vals, evars, nxt=True))
        pick_from = moves & stay if (moves & stay) != bdd.false else moves
        e1 = enc.backend.pick(pick_from, enc.env_next)
        if e1 is None:
            raise GaitoptError(f"extract_counterstrategy: no forcing move from {vals} (bug)")
        answers = let(e1, rho_s)
        evals = enc.decode(e1, evars, True)
        for s1 in enc.backend.pick_iter(answers, enc.sys_next):
            nvals = evals | enc.decode(s1, svars, True)
            succ[k].append(add(nvals, mem, False))

    raw = [StrategyNode(k, vals, mem[1], ini, sorted(set(succ[k])))
           for k, (vals, mem, ini) in enumerate(order)]
    cs = CounterStrategy(spec.name, dict(spec.params), [v.name for v in evars],
                         [v.name for v in svars], raw)
    cs = project_out(cs, enc.aux)
    if minimize:
        cs = minimize_machine(cs)
    cs.complete = complete
    cs.initial_env = enc.decode(e0, evars)
    cs.transition_goals = {label: name for name, label in enc.aux.items()}
    return cs
