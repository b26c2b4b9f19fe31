"""Explicit Mealy strategies: extraction from the GR(1) rings, minimization, the JSON file format.

A :class:`Strategy` node is a Mealy output state: ``state`` is the current valuation of every
variable, ``goal`` the goal counter ``j`` (the index of the system liveness clause pursued),
``succ`` the nodes the strategy may move to. For every environment move ``e'`` allowed by the
assumptions from ``state``, exactly one successor carries ``e'``; moves that break the
environment's safety need no answer. ``initial`` nodes cover every allowed initial environment
valuation.

Extraction (Bloem et al. 2012, sec. 5) from node ``(s, j)`` for each allowed ``e'``:

1. ``s`` in ``J_s^j``: move into ``Z`` and advance the counter to ``j + 1`` (mod the goal count);
2. otherwise, with ``r`` the least ring of ``Y_j`` holding ``s``: move into ``Y_j^{r-1}`` when
   that is possible for this ``e'`` (progress toward goal ``j``);
3. otherwise stay in ``X_j^{r,i}`` for the least ``i`` with ``s`` in it (``s`` violates
   ``J_e^i``, so staying there for ever violates the assumptions).

Among the allowed answers, one leading to a node already built is preferred, then one keeping
the system's values unchanged (both give fewer distinct states). States unreachable from the
initial ones are never built (breadth-first construction) and equivalent states are merged by
partition refinement: two nodes are equivalent when they carry the same valuation and, for every
environment move, equivalent successors (the goal counter is internal memory and is not part of
the observable behaviour).
"""

from __future__ import annotations

import json
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Self, TypeVar

from gaitopt.errors import GaitoptError, InputError
from gaitopt.synth.backend import Node
from gaitopt.synth.encode import Encoding
from gaitopt.synth.solver import Game, Solution

Value = bool | int
S = TypeVar("S", bound="Strategy")


@dataclass
class StrategyNode:
    """One node: ``id``, the valuation ``state`` ``{name: value}``, goal counter, successors."""

    id: int
    state: dict[str, Value]
    goal: int
    initial: bool
    succ: list[int]


@dataclass
class Strategy:
    """An explicit Mealy strategy for the system (see the module docstring and the JSON format).

    ``env``/``sys`` list the variable names of each player (declaration order).
    ``transition_goals`` maps the label of each goal over transitions to the auxiliary variable
    the solver reduced it with (:func:`gaitopt.spec.gr1.reduce_transition_goals`); the nodes
    speak only of the spec's own variables (the auxiliary ones are projected out).
    """

    spec: str
    params: dict[str, int]
    env: list[str]
    sys: list[str]
    nodes: list[StrategyNode]
    _index: dict[tuple[int, tuple[Value, ...]], int] = field(default_factory=dict, repr=False)
    transition_goals: dict[str, str] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.nodes)

    # ------------------------------------------------------------------ queries
    def node(self, node_id: int) -> StrategyNode:
        """The node with id ``node_id`` (ids are 0..len-1)."""
        if not isinstance(node_id, int) or not 0 <= node_id < len(self.nodes):
            raise InputError("node_id", node_id,
                             f"no such strategy node (0..{len(self.nodes) - 1})", "Strategy.node")
        return self.nodes[node_id]

    def _env_key(self, values: Mapping[str, Any], source: str) -> tuple[Value, ...]:
        missing = [n for n in self.env if n not in values]
        if missing:
            raise InputError("env_values", dict(values), f"missing {', '.join(missing)}", source)
        return tuple(_norm(values[n]) for n in self.env)

    def _build_index(self) -> None:
        self._index = {}
        for n in self.nodes:
            for k in n.succ:
                key = (n.id, tuple(_norm(self.nodes[k].state[e]) for e in self.env))
                self._index[key] = k

    def step(self, node_id: int, env_values: Mapping[str, Any]) -> int:
        """The successor of node ``node_id`` carrying the environment's next values ``env_values``.

        Raises :class:`InputError` when the node does not exist or ``env_values`` is not a move
        the assumptions allow from it (the environment broke its safety).
        """
        self.node(node_id)
        if not self._index:
            self._build_index()
        key = (node_id, self._env_key(env_values, "Strategy.step"))
        if key not in self._index:
            raise InputError("env_values", dict(env_values),
                             f"not an environment move the assumptions allow from node {node_id}",
                             "Strategy.step")
        return self._index[key]

    def initial_node(self, env_values: Mapping[str, Any]) -> int:
        """The initial node carrying the initial environment valuation ``env_values``."""
        key = self._env_key(env_values, "Strategy.initial_node")
        for n in self.nodes:
            if n.initial and tuple(_norm(n.state[e]) for e in self.env) == key:
                return n.id
        raise InputError("env_values", dict(env_values),
                         "not an initial environment valuation the assumptions allow",
                         "Strategy.initial_node")

    # ------------------------------------------------------------------ JSON
    def to_json(self) -> dict[str, Any]:
        """The strategy-file dict (``docs/ARCHITECTURE.md``): spec, params, env, sys, nodes;
        with goals over transitions also ``"transition_goals"`` and a ``"note"`` saying how
        the solver reduced them."""
        out: dict[str, Any] = {
            "spec": self.spec,
            "params": dict(self.params),
            "env": list(self.env),
            "sys": list(self.sys),
            "nodes": [
                {"id": n.id, "state": dict(n.state), "goal": n.goal, "initial": n.initial,
                 "succ": list(n.succ)}
                for n in self.nodes
            ],
        }
        if self.transition_goals:
            out["transition_goals"] = dict(self.transition_goals)
            out["note"] = (
                "goals over transitions (" + ", ".join(self.transition_goals) + ") were reduced "
                "to state goals, each with one auxiliary system variable aux and the clause "
                "G (next(aux) <-> goal); the auxiliary variables are projected out of the nodes, "
                "which carry only the spec's variables")
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any], source: str = "strategy") -> Self:
        """Rebuild a strategy from :meth:`to_json` output, validating keys, ids and states."""
        if not isinstance(data, Mapping):
            raise InputError("strategy", type(data).__name__, "expected a JSON object", source)
        for key in ("spec", "params", "env", "sys", "nodes"):
            if key not in data:
                raise InputError(key, None, "missing key", source)
        names = list(data["env"]) + list(data["sys"])
        nodes = []
        for k, nd in enumerate(data["nodes"]):
            for key in ("id", "state", "goal", "initial", "succ"):
                if key not in nd:
                    raise InputError(f"nodes[{k}].{key}", None, "missing key", source)
            if nd["id"] != k:
                raise InputError(f"nodes[{k}].id", nd["id"], "ids must be 0..n-1 in order", source)
            miss = [n for n in names if n not in nd["state"]]
            if miss:
                raise InputError(f"nodes[{k}].state", nd["state"], f"missing {miss}", source)
            count = len(data["nodes"])
            bad = [s for s in nd["succ"] if not (isinstance(s, int) and 0 <= s < count)]
            if bad:
                raise InputError(f"nodes[{k}].succ", bad, "unknown node ids", source)
            nodes.append(StrategyNode(int(nd["id"]), {n: _norm(nd["state"][n]) for n in names},
                                      int(nd["goal"]), bool(nd["initial"]),
                                      [int(s) for s in nd["succ"]]))
        out = cls(str(data["spec"]), dict(data["params"]), list(data["env"]),
                  list(data["sys"]), nodes)
        tg = data.get("transition_goals", {})
        if not isinstance(tg, Mapping) or not all(isinstance(k, str) and isinstance(v, str)
                                                  for k, v in tg.items()):
            raise InputError("transition_goals", tg, "must map goal labels to names", source)
        out.transition_goals = dict(tg)
        return out


def _norm(v: Any) -> Value:
    if isinstance(v, bool):
        return v
    if isinstance(v, int):
        return int(v)
    raise InputError("value", v, "strategy values are booleans or integers", "strategy")


def save_strategy(strategy: Strategy, path: str | Path) -> None:
    """Write ``strategy`` as JSON to ``path`` (atomically: a temporary file, then a rename)."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    try:
        tmp.write_text(json.dumps(strategy.to_json(), indent=1) + "\n")
        tmp.replace(p)
    except OSError as exc:
        raise InputError("path", str(p), f"cannot write: {exc.strerror}",
                         "save_strategy") from None


def load_strategy(path: str | Path) -> Strategy:
    """Read a strategy JSON file written by :func:`save_strategy` (a file with
    ``"player": "env"`` comes back as a :class:`~gaitopt.synth.counter.CounterStrategy`)."""
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except OSError as exc:
        raise InputError("path", str(p), f"cannot read: {exc.strerror}", "load_strategy") from None
    except json.JSONDecodeError as exc:
        raise InputError("path", str(p), f"not JSON (line {exc.lineno}: {exc.msg})",
                         "load_strategy") from None
    if isinstance(data, dict) and data.get("player") == "env":
        from gaitopt.synth.counter import CounterStrategy

        cs = CounterStrategy.from_json(data, source=str(p))
        cs.initial_env = {k: _norm(v) for k, v in dict(data.get("initial_env", {})).items()}
        return cs
    return Strategy.from_json(data, source=str(p))


# ---------------------------------------------------------------------------- extraction


class _Cofactor:
    """Fast membership and cofactor helpers on one encoding."""

    def __init__(self, enc: Encoding) -> None:
        self.enc = enc
        self.bdd = enc.backend.bdd

    def at(self, u: Node, bits: dict[str, bool]) -> Node:
        # a player without variables gives an empty assignment (dd warns on an empty let)
        return self.bdd.let(bits, u) if bits else u

    def holds(self, u: Node, bits: dict[str, bool]) -> bool:
        return self.at(u, bits) == self.bdd.true


def extract_strategy(game: Game, sol: Solution, minimize: bool = True,
                     max_nodes: int = 200_000, reuse_candidates: int = 64) -> Strategy:
    """The explicit Mealy strategy of a realizable ``sol`` (see the module docstring).

    ``max_nodes`` bounds the explicit construction (a :class:`GaitoptError` beyond it).
    """
    if not sol.realizable or sol.rings is None:
        raise GaitoptError("extract_strategy: the spec is not realizable (no strategy exists)")
    enc = game.enc
    bdd = enc.backend.bdd
    cf = _Cofactor(enc)
    spec = enc.spec
    evars, svars = spec.env_vars, spec.sys_vars
    allv = evars + svars
    ngoals = len(game.J_s)
    Zp = enc.prime(sol.Z)
    primed: dict[int, Node] = {}

    def p(u: Node) -> Node:
        key = id(u)
        if key not in primed:
            primed[key] = enc.prime(u)
        return primed[key]

    rings = sol.rings

    def targets(cur: dict[str, bool], j: int) -> tuple[list[Node], int]:
        if cf.holds(game.J_s[j], cur):
            return [Zp], (j + 1) % ngoals
        Ys, Xs = rings[j]
        r = next((k for k, Y in enumerate(Ys) if cf.holds(Y, cur)), None)
        if r is None:
            raise GaitoptError(f"extract_strategy: state outside Y_{j} (solver bug)")
        out = [p(Ys[r - 1])] if r >= 1 else []
        for i, X in enumerate(Xs[r]):
            if cf.holds(X, cur) and not cf.holds(game.J_e[i], cur):
                out.append(p(X))
                break
        return out, j

    def key_of(vals: dict[str, Value]) -> tuple[Value, ...]:
        return tuple(vals[v.name] for v in allv)

    # initial nodes: one per allowed initial environment valuation
    nodes: dict[tuple[tuple[Value, ...], int], int] = {}
    order: list[tuple[dict[str, Value], int, bool]] = []
    succ: list[list[int]] = []
    queue: deque[int] = deque()

    def add(vals: dict[str, Value], j: int, initial: bool) -> int:
        key = (key_of(vals), j)
        if key in nodes:
            k = nodes[key]
            if initial and not order[k][2]:
                order[k] = (order[k][0], j, True)
            return k
        if len(order) >= max_nodes:
            raise GaitoptError(f"extract_strategy: more than max_nodes={max_nodes} nodes")
        nodes[key] = len(order)
        order.append((vals, j, initial))
        succ.append([])
        queue.append(nodes[key])
        return nodes[key]

    env_init = bdd.exist(enc.sys_cur, game.theta_e & enc.dom) & enc.dom_env
    win_init = game.theta_e & game.theta_s & sol.Z & enc.dom
    for e0 in enc.backend.pick_iter(env_init, enc.env_cur):
        cand = cf.at(win_init, e0)
        s0 = enc.backend.pick(cand, enc.sys_cur)
        if s0 is None:
            raise GaitoptError("extract_strategy: initial environment valuation not won (bug)")
        vals = enc.decode(e0, evars) | enc.decode(s0, svars)
        add(vals, 0, True)

    def choose(c: Node, stay: Node, evals: dict[str, Value], j_next: int) -> dict[str, bool]:
        # prefer an answer that leads to a node built already, then one that keeps the system's
        # values, then any (a few candidates only: the answer sets here are small)
        first = None
        for k, cand in enumerate(enc.backend.pick_iter(c, enc.sys_next)):
            if first is None:
                first = cand
            vals = evals | enc.decode(cand, svars, True)
            if (key_of(vals), j_next) in nodes:
                return cand
            if k >= reuse_candidates:
                break
        kept = enc.backend.pick(c & stay, enc.sys_next)
        if kept is not None:
            return kept
        if first is None:  # the caller passes a non-empty answer set
            raise GaitoptError("extract_strategy: empty answer set (bug)")
        return first

    while queue:
        k = queue.popleft()
        vals, j, _ = order[k]
        cur = enc.assignment(vals)
        tgts, j_next = targets(cur, j)
        rho_s = cf.at(game.rho_s, cur)
        moves = cf.at(game.rho_e, cur)
        stay = bdd.cube(enc.assignment(vals, svars, nxt=True))
        t_rel = [rho_s & t for t in tgts]
        for e1 in enc.backend.pick_iter(moves, enc.env_next):
            s1 = None
            for rel in t_rel:
                c = cf.at(rel, e1)
                if c == bdd.false:
                    continue
                s1 = choose(c, stay, enc.decode(e1, evars, True), j_next)
                break
            if s1 is None:
                raise GaitoptError(f"extract_strategy: no answer to {enc.decode(e1, evars, True)} "
                                   f"from {vals} (solver bug)")
            nvals = enc.decode(e1, evars, True) | enc.decode(s1, svars, True)
            succ[k].append(add(nvals, j_next, False))

    raw = [StrategyNode(k, vals, j, ini, sorted(set(succ[k])))
           for k, (vals, j, ini) in enumerate(order)]
    strat = Strategy(spec.name, dict(spec.params), [v.name for v in evars],
                     [v.name for v in svars], raw)
    strat = project_out(strat, enc.aux)
    out = minimize_machine(strat) if minimize else renumber(strat)
    out.transition_goals = {label: name for name, label in enc.aux.items()}
    return out


def project_out(strat: S, aux: Mapping[str, str]) -> S:
    """``strat`` with the auxiliary variables ``aux`` (names) removed from every node.

    Exact for the auxiliary variables of :func:`gaitopt.spec.gr1.reduce_transition_goals`: an
    auxiliary variable's next value is a function of the step, so two successors of one node
    never differ in it alone, and the projected machine answers every move exactly as before.
    """
    if not aux:
        return strat
    nodes = [StrategyNode(n.id, {k: v for k, v in n.state.items() if k not in aux}, n.goal,
                          n.initial, list(n.succ)) for n in strat.nodes]
    return type(strat)(strat.spec, strat.params, strat.env,
                       [v for v in strat.sys if v not in aux], nodes)


def minimize_machine(strat: S) -> S:
    """Merge equivalent nodes (same valuation, equivalent successors) by partition refinement.

    Returns a new strategy with nodes renumbered breadth-first from the initial ones.
    """
    names = strat.env + strat.sys
    labels = [tuple(n.state[v] for v in names) for n in strat.nodes]
    block = _ids(labels)
    while True:
        sig = [(block[n.id], tuple(sorted({block[s] for s in n.succ}))) for n in strat.nodes]
        new = _ids(sig)
        if max(new, default=-1) == max(block, default=-1):
            break
        block = new
    rep: dict[int, StrategyNode] = {}
    initial: set[int] = set()
    for n in strat.nodes:
        rep.setdefault(block[n.id], n)
        if n.initial:
            initial.add(block[n.id])
    merged = [
        StrategyNode(b, dict(n.state), n.goal, b in initial, sorted({block[s] for s in n.succ}))
        for b, n in sorted(rep.items())
    ]
    return renumber(type(strat)(strat.spec, strat.params, strat.env, strat.sys, merged))


def renumber(strat: S) -> S:
    """Renumber nodes breadth-first from the initial nodes (unreachable nodes dropped)."""
    seen: dict[int, int] = {}
    queue: deque[int] = deque()
    for n in strat.nodes:
        if n.initial:
            seen[n.id] = len(seen)
            queue.append(n.id)
    byid = {n.id: n for n in strat.nodes}
    while queue:
        k = queue.popleft()
        for s in byid[k].succ:
            if s not in seen:
                seen[s] = len(seen)
                queue.append(s)
    out: list[StrategyNode | None] = [None] * len(seen)
    for old, new in seen.items():
        n = byid[old]
        out[new] = StrategyNode(new, dict(n.state), n.goal, n.initial,
                                sorted(seen[s] for s in n.succ))
    return type(strat)(strat.spec, strat.params, strat.env, strat.sys,
                       [n for n in out if n is not None])


def _ids(items: Sequence[Any]) -> list[int]:
    table: dict[Any, int] = {}
    return [table.setdefault(x, len(table)) for x in items]
