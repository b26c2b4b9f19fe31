"""Explicit-state model checker for synthesized strategies.

A strategy (the JSON format of ``docs/ARCHITECTURE.md``) is a finite Mealy machine: each node
carries a full valuation ``state`` of the spec's variables and a list of successor node ids.
:func:`check_strategy` decides, by explicit enumeration of every environment move the
assumptions allow and by a graph search for fair cycles, whether every play of the strategy
against an environment that keeps its assumptions satisfies the spec's guarantees:

1. **init** -- for every environment valuation allowed by the ``env_init`` clauses, some
   ``initial`` node carries it, and every initial node whose environment part is allowed
   satisfies every ``sys_init`` clause;
2. **answered** -- from every reachable node, for every next environment valuation ``e'`` that
   the ``env_safety`` clauses allow from the node's state, exactly one successor carries ``e'``;
3. **safety** -- every reachable transition whose environment part the assumptions allow
   satisfies every ``sys_safety`` clause;
4. **liveness** -- for every ``sys_liveness`` clause ``g``: no reachable cycle that visits every
   ``env_liveness`` set avoids ``g`` for ever. A goal over transitions (one that reads next
   values) is met by a step, not a node: then every edge ``n -> m`` is subdivided by a node
   standing for the step, where such a goal is evaluated on ``(state n, state m)``. The check
   restricts the reachable graph to the nodes where ``g`` is false and computes the strongly
   connected components of *that* subgraph (the Emerson-Lei decomposition for generalized
   Buechi emptiness): a non-trivial component meeting every ``env_liveness`` set carries a
   fair, goal-free cycle. Testing only "every fair SCC of the whole graph contains a goal
   node" would be wrong: a component can contain a goal node and still a fair cycle that never
   passes through it.

A failure carries a counterexample: a path of node ids from an initial node (``prefix``) and,
for liveness, the ``cycle`` repeated for ever, together with the states of the nodes on them.

This module shares no code with the BDD synthesizer (``gaitopt.synth``); clauses are evaluated
explicitly, compiled once into closures (:mod:`.evalc`, equal to
:func:`gaitopt.spec.model.evaluate`).
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import networkx as nx

from gaitopt.errors import InputError
from gaitopt.spec.model import CLAUSE_KINDS, Clause, Spec, Var, refs

from .evalc import Compiled, compile_expr

__all__ = [
    "CheckResult",
    "CompiledSpec",
    "Strategy",
    "check_strategy",
    "env_moves",
    "load_strategy",
    "normalize_state",
]

Value = bool | int
NodeId = Hashable


@dataclass(frozen=True)
class CheckResult:
    """The verdict of :func:`check_strategy`.

    ``ok`` is True when the strategy satisfies the spec. Otherwise ``clause`` names what broke:
    a clause label (``P1``, ``GP5``, ``goal``...), ``"unanswered"`` (an allowed environment move
    has no successor), ``"nondeterministic"`` (an allowed move has several) or
    ``"unanswered_init"`` (an allowed initial environment valuation has no initial node); and
    ``counterexample`` is a dict with at least ``kind`` (``init``, ``unanswered``,
    ``nondeterministic``, ``safety``, ``liveness``), ``prefix`` (node ids from an initial node,
    in order), ``cycle`` (node ids of the repeated cycle, empty except for liveness: the last
    node of ``cycle`` steps back to its first), ``states`` (``{str(id): state}`` for every node
    named) and ``message``. ``stats`` counts what was checked.
    """

    ok: bool
    clause: str | None
    counterexample: dict[str, Any] | None
    stats: dict[str, int] = field(default_factory=dict, compare=False)

    def to_json(self) -> dict[str, Any]:
        """``{"ok", "clause", "counterexample"}`` (the ``gaitopt verify --json`` output)."""
        return {"ok": self.ok, "clause": self.clause, "counterexample": self.counterexample}


# ----------------------------------------------------------------------------- input checking


def normalize_state(
    spec: Spec, state: Any, where: str, allow_partial: bool = False
) -> dict[str, Value]:
    """Validate ``state`` (a ``{name: value}`` mapping) against ``spec``'s variables.

    Booleans must be JSON booleans (``0``/``1`` are accepted and converted), integers must be
    ints within ``[lo, hi]``. Unknown names and (unless ``allow_partial``) missing names raise
    :class:`~gaitopt.errors.InputError` naming ``where`` (e.g. ``"node 12"``).
    """
    if not isinstance(state, Mapping):
        raise InputError("state", state, "must be a {variable: value} object", where)
    known = {v.name: v for v in spec.vars}
    unknown = sorted(set(state) - set(known))
    if unknown:
        raise InputError(
            "state", unknown, f"variables not declared in spec {spec.name!r}", where
        )
    out: dict[str, Value] = {}
    for name, var in known.items():
        if name not in state:
            if allow_partial:
                continue
            raise InputError("state", name, "variable missing from the state", where)
        out[name] = _coerce(var, state[name], where)
    return out


def _coerce(var: Var, value: Any, where: str) -> Value:
    if var.kind == "bool":
        if isinstance(value, bool):
            return value
        if isinstance(value, int) and value in (0, 1):
            return bool(value)
        raise InputError(var.name, value, "boolean variable needs true/false", where)
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(var.name, value, f"integer variable needs an int in [{var.lo}, {var.hi}]",
                         where)
    if not var.lo <= value <= var.hi:
        raise InputError(var.name, value, f"out of range [{var.lo}, {var.hi}]", where)
    return value


@dataclass
class Strategy:
    """A validated strategy: ``nodes`` id -> state, ``succ`` id -> successor ids, ``initial``.

    ``order`` keeps the file order of the nodes (counterexamples are deterministic).
    """

    spec_name: str | None
    params: dict[str, int]
    states: dict[NodeId, dict[str, Value]]
    succ: dict[NodeId, list[NodeId]]
    initial: list[NodeId]
    goal: dict[NodeId, Any]
    order: list[NodeId]


def load_strategy(strategy: Any, spec: Spec, source: str = "strategy") -> Strategy:
    """Validate a strategy dict (the JSON format) against ``spec`` and index it.

    Raises :class:`~gaitopt.errors.InputError` (naming ``source`` and the node) for a malformed
    file: missing keys, duplicate or unknown node ids, states that do not match the spec's
    variables, ``env``/``sys`` lists that disagree with the spec's ownership, or ``params``
    that contradict the spec's.
    """
    if not isinstance(strategy, Mapping):
        raise InputError("strategy", type(strategy).__name__, "must be a JSON object", source)
    nodes = strategy.get("nodes")
    if not isinstance(nodes, list):
        raise InputError("nodes", nodes, "strategy needs a list of nodes", source)
    params = strategy.get("params") or {}
    if not isinstance(params, Mapping):
        raise InputError("params", params, "must be an object", source)
    for k, v in params.items():
        if k in spec.params and spec.params[k] != v:
            raise InputError(
                f"params.{k}", v, f"strategy was made for {k}={v}, spec has {k}={spec.params[k]}",
                source,
            )
    for owner in ("env", "sys"):
        listed = strategy.get(owner)
        if listed is None:
            continue
        if not isinstance(listed, list):
            raise InputError(owner, listed, "must be a list of variable names", source)
        for name in listed:
            try:
                var = spec.var(name)
            except KeyError:
                raise InputError(owner, name, f"not a variable of spec {spec.name!r}",
                                 source) from None
            if var.owner != owner:
                raise InputError(owner, name, f"spec {spec.name!r} gives it to {var.owner}",
                                 source)
    states: dict[NodeId, dict[str, Value]] = {}
    succ: dict[NodeId, list[NodeId]] = {}
    goal: dict[NodeId, Any] = {}
    initial: list[NodeId] = []
    order: list[NodeId] = []
    for k, node in enumerate(nodes):
        if not isinstance(node, Mapping) or "id" not in node:
            raise InputError(f"nodes[{k}]", node, "a node needs an 'id'", source)
        nid = node["id"]
        if not isinstance(nid, (int, str)) or isinstance(nid, bool):
            raise InputError(f"nodes[{k}].id", nid, "node ids are ints or strings", source)
        where = f"{source}: node {nid!r}"
        if nid in states:
            raise InputError("id", nid, "duplicate node id", source)
        states[nid] = normalize_state(spec, node.get("state"), where)
        s = node.get("succ", [])
        if not isinstance(s, list):
            raise InputError("succ", s, "must be a list of node ids", where)
        succ[nid] = list(s)
        init = node.get("initial", False)
        if not isinstance(init, bool):
            raise InputError("initial", init, "must be true/false", where)
        if init:
            initial.append(nid)
        goal[nid] = node.get("goal")
        order.append(nid)
    for nid, ss in succ.items():
        for m in ss:
            if m not in states:
                raise InputError("succ", m, "no node has this id", f"{source}: node {nid!r}")
    name = strategy.get("spec")
    return Strategy(
        spec_name=name if isinstance(name, str) else None,
        params=dict(params),
        states=states,
        succ=succ,
        initial=initial,
        goal=goal,
        order=order,
    )


# ----------------------------------------------------------------------------- evaluation


def _valuations(variables: Sequence[Var]) -> list[dict[str, Value]]:
    names = [v.name for v in variables]
    return [dict(zip(names, vals, strict=True))
            for vals in itertools.product(*(v.values for v in variables))]


class CompiledSpec:
    """A spec's clauses compiled once (:func:`.evalc.compile_expr`), grouped by kind.

    ``holds``/``first_broken``/``broken`` evaluate clauses on ``(cur, nxt)``; a clause that
    reads a variable the state does not give (e.g. env safety reading a system next value)
    raises :class:`~gaitopt.errors.InputError` naming the clause and its source location.
    """

    _cache: dict[int, tuple[Spec, CompiledSpec]] = {}  # noqa: RUF012 -- a shared memo

    @classmethod
    def of(cls, spec: Spec) -> CompiledSpec:
        """The compiled form of ``spec``, memoized by identity (a few recent specs are kept)."""
        hit = cls._cache.get(id(spec))
        if hit is not None and hit[0] is spec:
            return hit[1]
        cs = cls(spec)
        if len(cls._cache) >= 16:
            cls._cache.pop(next(iter(cls._cache)))
        cls._cache[id(spec)] = (spec, cs)
        return cs

    def __init__(self, spec: Spec) -> None:
        self.spec = spec
        self.kinds: dict[str, list[tuple[Clause, Compiled]]] = {
            k: [(c, compile_expr(c.formula)) for c in spec.of_kind(k)] for k in CLAUSE_KINDS}
        self.env_all = _valuations(spec.env_vars)

    @staticmethod
    def holds(item: tuple[Clause, Compiled], cur: Mapping[str, Value],
              nxt: Mapping[str, Value] | None) -> bool:
        """Whether the compiled clause ``item`` holds on ``(cur, nxt)``."""
        clause, fn = item
        try:
            return bool(fn(cur, nxt))
        except KeyError as exc:
            raise InputError(
                "clause", clause.label, f"reads {exc.args[0]!r}, which the state does not give"
                f" ({clause.kind} may not read it)", str(clause.loc)
            ) from None
        except ValueError as exc:
            raise InputError("clause", clause.label, str(exc), str(clause.loc)) from None

    def first_broken(self, kind: str, cur: Mapping[str, Value],
                     nxt: Mapping[str, Value] | None) -> Clause | None:
        """The first clause of ``kind`` (file order) broken on ``(cur, nxt)``, or None."""
        for item in self.kinds[kind]:
            if not self.holds(item, cur, nxt):
                return item[0]
        return None

    def broken(self, kind: str, cur: Mapping[str, Value],
               nxt: Mapping[str, Value] | None) -> list[Clause]:
        """Every clause of ``kind`` broken on ``(cur, nxt)``, in file order."""
        return [it[0] for it in self.kinds[kind] if not self.holds(it, cur, nxt)]

    def env_moves(self, cur: Mapping[str, Value] | None) -> list[dict[str, Value]]:
        """See :func:`env_moves`."""
        if cur is None:
            return [e for e in self.env_all if self.first_broken("env_init", e, None) is None]
        return [e for e in self.env_all if self.first_broken("env_safety", cur, e) is None]


def env_moves(spec: Spec | CompiledSpec,
              cur: Mapping[str, Value] | None) -> list[dict[str, Value]]:
    """Every environment valuation the assumptions allow.

    With ``cur=None``: the valuations of the environment variables satisfying every
    ``env_init`` clause. With a state ``cur`` (all variables): the next environment valuations
    ``e'`` satisfying every ``env_safety`` clause read on ``(cur, e')``. Enumerates the product
    of the environment domains (the spec's environment is small: M limit bits). Pass a
    :class:`CompiledSpec` to avoid recompiling the clauses on every call.
    """
    cs = spec if isinstance(spec, CompiledSpec) else CompiledSpec.of(spec)
    return cs.env_moves(cur)


# ----------------------------------------------------------------------------- the check


def _path(parent: Mapping[NodeId, NodeId | None], nid: NodeId) -> list[NodeId]:
    out = [nid]
    while parent[out[-1]] is not None:
        out.append(parent[out[-1]])
    return out[::-1]


def _cx(st: Strategy, kind: str, message: str, prefix: list[NodeId],
        cycle: list[NodeId] | None = None, **extra: Any) -> dict[str, Any]:
    cyc = cycle or []
    named = list(dict.fromkeys([*prefix, *cyc]))
    return {
        "kind": kind,
        "message": message,
        "prefix": prefix,
        "cycle": cyc,
        "states": {str(n): st.states[n] for n in named},
        **extra,
    }


def check_strategy(strategy: Mapping[str, Any] | Strategy, spec: Spec) -> CheckResult:
    """Model-check ``strategy`` against ``spec`` (see the module docstring for what is checked).

    ``strategy`` is the JSON dict (or an already loaded :class:`Strategy`). Returns a
    :class:`CheckResult`; the first failure found is reported, in the order init, answered /
    safety (breadth-first from the initial nodes, clauses in file order), liveness (sys
    liveness clauses in file order). Raises :class:`~gaitopt.errors.InputError` for a
    malformed strategy (see :func:`load_strategy`).
    """
    st = strategy if isinstance(strategy, Strategy) else load_strategy(strategy, spec)
    cs = CompiledSpec.of(spec)
    env_names = [v.name for v in spec.env_vars]
    env_init = spec.of_kind("env_init")
    stats = {"nodes": len(st.states), "reachable": 0, "env_moves": 0, "transitions": 0}

    def ekey(state: Mapping[str, Value]) -> tuple[Value, ...]:
        return tuple(state[n] for n in env_names)

    # 1. initial condition: for all env init, exists an initial node satisfying sys init
    roots: list[NodeId] = []
    covered: set[tuple[Value, ...]] = set()
    for nid in st.initial:
        s = st.states[nid]
        if cs.first_broken("env_init", s, None) is not None:
            continue  # never entered: the environment cannot start there
        bad = cs.first_broken("sys_init", s, None)
        if bad is not None:
            return CheckResult(False, bad.label, _cx(
                st, "init", f"initial node {nid!r} breaks {bad.label}", [nid]), stats)
        roots.append(nid)
        covered.add(ekey(s))
    for e in cs.env_moves(None):
        if ekey(e) not in covered:
            return CheckResult(False, "unanswered_init", {
                "kind": "init", "prefix": [], "cycle": [], "states": {},
                "env_move": e, "clauses": [c.label for c in env_init],
                "message": f"no initial node for the initial environment valuation {e}"
                           f" allowed by {', '.join(c.label for c in env_init) or 'no env_init'}",
            }, stats)

    # 2 + 3. answered and safe, breadth-first over the reachable part
    env_safety_labels = [c.label for c in spec.of_kind("env_safety")]
    parent: dict[NodeId, NodeId | None] = {r: None for r in roots}
    queue = deque(roots)
    graph = nx.DiGraph()
    graph.add_nodes_from(roots)
    while queue:
        n = queue.popleft()
        cur = st.states[n]
        by_env: dict[tuple[Value, ...], list[NodeId]] = {}
        for m in dict.fromkeys(st.succ[n]):
            by_env.setdefault(ekey(st.states[m]), []).append(m)
        for e in cs.env_moves(cur):
            stats["env_moves"] += 1
            answers = by_env.get(ekey(e), [])
            if not answers:
                return CheckResult(False, "unanswered", _cx(
                    st, "unanswered",
                    f"node {n!r} has no successor for the environment move {e}, which "
                    f"{', '.join(env_safety_labels) or 'no env_safety clause'} allow(s)",
                    _path(parent, n), env_move=e, clauses=env_safety_labels), stats)
            if len(answers) > 1:
                return CheckResult(False, "nondeterministic", _cx(
                    st, "nondeterministic",
                    f"node {n!r} has {len(answers)} successors {answers} for the environment "
                    f"move {e}", _path(parent, n), env_move=e, answers=answers), stats)
            m = answers[0]
            stats["transitions"] += 1
            bad = cs.first_broken("sys_safety", cur, st.states[m])
            if bad is not None:
                return CheckResult(False, bad.label, _cx(
                    st, "safety", f"transition {n!r} -> {m!r} breaks {bad.label}",
                    [*_path(parent, n), m], env_move=e), stats)
            graph.add_edge(n, m)
            if m not in parent:
                parent[m] = n
                queue.append(m)
    stats["reachable"] = len(parent)

    # 4. liveness: a fair cycle inside the goal-free subgraph refutes the goal
    env_live = [it[0] for it in cs.kinds["env_liveness"]]
    live = cs.kinds["env_liveness"] + cs.kinds["sys_liveness"]
    if any(nx_ for it in live for _, nx_ in refs(it[0].formula)):
        # goals over transitions: every edge n -> m becomes n -> (n, m) -> m, and a goal that
        # reads next values holds at the edge node (n, m) when it holds on (state n, state m);
        # cycles of the two graphs correspond, and so do their visits to each goal
        graph = _subdivide(graph)

    def holds_at(item: tuple[Clause, Compiled], x: NodeId) -> bool:
        over_edge = any(nx_ for _, nx_ in refs(item[0].formula))
        if isinstance(x, _Edge):
            return over_edge and cs.holds(item, st.states[x.src], st.states[x.dst])
        return not over_edge and cs.holds(item, st.states[x], None)

    env_sets = [{n for n in graph if holds_at(it, n)} for it in cs.kinds["env_liveness"]]
    for goal_item in cs.kinds["sys_liveness"]:
        goal = goal_item[0]
        free = [n for n in graph if not holds_at(goal_item, n)]
        sub = graph.subgraph(free)
        for comp in nx.strongly_connected_components(sub):
            if len(comp) == 1:
                (only,) = comp
                if not sub.has_edge(only, only):
                    continue  # a trivial component carries no cycle
            if all(comp & js for js in env_sets):
                cycle = _fair_cycle(sub, comp, env_sets)
                if any(isinstance(x, _Edge) for x in cycle):
                    k = next(i for i, x in enumerate(cycle) if not isinstance(x, _Edge))
                    cycle = [x for x in cycle[k:] + cycle[:k] if not isinstance(x, _Edge)]
                prefix = _path(parent, cycle[0])[:-1]
                return CheckResult(False, goal.label, _cx(
                    st, "liveness",
                    f"a cycle of {len(cycle)} node(s) that keeps every env liveness clause "
                    f"({', '.join(c.label for c in env_live) or 'none'}) never reaches "
                    f"{goal.label}", prefix, cycle), stats)
    return CheckResult(True, None, None, stats)


@dataclass(frozen=True)
class _Edge:
    """The node that stands for the transition ``src -> dst`` in a subdivided graph."""

    src: NodeId
    dst: NodeId


def _subdivide(graph: nx.DiGraph) -> nx.DiGraph:
    """``graph`` with every edge ``n -> m`` replaced by ``n -> _Edge(n, m) -> m``."""
    out = nx.DiGraph()
    out.add_nodes_from(graph.nodes)
    for n, m in graph.edges:
        out.add_edge(n, _Edge(n, m))
        out.add_edge(_Edge(n, m), m)
    return out


def _fair_cycle(sub: nx.DiGraph, comp: set[NodeId], env_sets: list[set[NodeId]]) -> list[NodeId]:
    """A cycle inside the strongly connected ``comp`` visiting every set of ``env_sets``.

    Returns node ids ``[c0, ..., ck]`` with edges ``ci -> ci+1`` and ``ck -> c0``.
    """
    inner = sub.subgraph(comp)
    targets = [min(comp & js, key=repr) for js in env_sets]
    start = targets[0] if targets else min(comp, key=repr)
    walk = [start]
    for t in targets[1:]:
        if t != walk[-1]:
            walk.extend(nx.shortest_path(inner, walk[-1], t)[1:])
    if walk[-1] != start:
        walk.extend(nx.shortest_path(inner, walk[-1], start)[1:-1])
    elif len(walk) == 1 and not inner.has_edge(start, start):
        # a shortest non-trivial cycle through start (comp is strongly connected, |comp| > 1)
        back = min((nx.shortest_path(inner, m, start) for m in inner.successors(start)), key=len)
        walk.extend(back[:-1])
    elif len(walk) > 1:
        walk.pop()  # the last target was the start itself: the walk closed already
    return walk
