"""Strategy files as the executor reads them (format: docs/ARCHITECTURE.md, "Strategy files").

:class:`StrategyTable` validates a strategy JSON dict (or file), indexes every node's
successors by their environment valuation, and answers the executor's question: "from node
``n``, the environment did ``e'``; where does the strategy go?" A missing answer means the
environment broke an assumption (the strategy owes no answer there).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gaitopt.errors import InputError

Value = bool | int


class StrategyTable:
    """A validated explicit Mealy strategy.

    ``data``: the strategy JSON dict ``{"spec", "params", "env", "sys", "nodes": [...]}``;
    ``source``: where it came from (for error messages).
    """

    def __init__(self, data: Mapping[str, Any], source: str = "strategy") -> None:
        self.source = source
        for key in ("spec", "env", "sys", "nodes"):
            if key not in data:
                raise InputError(key, None, "missing from the strategy", source)
        self.spec = str(data["spec"])
        self.params: dict[str, int] = dict(data.get("params") or {})
        self.env: list[str] = list(data["env"])
        self.sys: list[str] = list(data["sys"])
        nodes = data["nodes"]
        if not isinstance(nodes, list) or not nodes:
            raise InputError("nodes", type(nodes).__name__, "must be a non-empty list", source)
        names = set(self.env) | set(self.sys)
        self.nodes: dict[int, dict[str, Any]] = {}
        for k, n in enumerate(nodes):
            for key in ("id", "state", "succ"):
                if key not in n:
                    raise InputError(f"nodes[{k}].{key}", None, "missing", source)
            missing = names - set(n["state"])
            if missing:
                raise InputError(f"nodes[{k}].state", sorted(missing)[0], "variable missing",
                                 source)
            nid = int(n["id"])
            if nid in self.nodes:
                raise InputError(f"nodes[{k}].id", nid, "duplicate node id", source)
            self.nodes[nid] = {"id": nid, "state": dict(n["state"]),
                               "initial": bool(n.get("initial", False)),
                               "succ": [int(s) for s in n["succ"]],
                               "goal": n.get("goal")}
        for nid, n in self.nodes.items():
            for s in n["succ"]:
                if s not in self.nodes:
                    raise InputError(f"nodes[id={nid}].succ", s, "no node with this id", source)
        if not any(n["initial"] for n in self.nodes.values()):
            raise InputError("nodes", "no initial node", "some node must be initial", source)
        #: a node's ``goal`` (the goal counter, when the file has it) is the spec goal
        #: ``(goal + goal_offset) % goals``: a strategy synthesized with its goals rotated
        #: (:mod:`gaitopt.sim.recovery`) sets the offset
        self.goal_offset = 0
        self._by_env: dict[int, dict[tuple[Value, ...], list[int]]] = {}
        for nid, n in self.nodes.items():
            table: dict[tuple[Value, ...], list[int]] = {}
            for s in n["succ"]:
                table.setdefault(self.env_key(self.nodes[s]["state"]), []).append(s)
            self._by_env[nid] = table

    @classmethod
    def load(cls, path: str | Path) -> StrategyTable:
        """Read a strategy JSON file."""
        try:
            data = json.loads(Path(path).read_text())
        except OSError as exc:
            raise InputError("strategy", str(path), f"cannot read: {exc.strerror}") from None
        except json.JSONDecodeError as exc:
            raise InputError("strategy", str(path), f"invalid JSON: {exc.msg} (line {exc.lineno})"
                             ) from None
        return cls(data, str(path))

    @property
    def M(self) -> int:
        """Number of fingers (count of ``p`` variables)."""
        return sum(1 for n in self.sys if n.startswith("p") and n[1:].isdigit())

    @property
    def has_sectors(self) -> bool:
        return "t" in self.sys or "t" in self.env

    def env_key(self, values: Mapping[str, Any]) -> tuple[Value, ...]:
        """The environment valuation of ``values`` as a tuple in ``self.env`` order."""
        return tuple(values[n] for n in self.env)

    def initial(self, env: Mapping[str, Any], prefer: Mapping[str, Any] | None = None) -> int:
        """An initial node carrying the environment valuation ``env``; among several, the one
        agreeing most with ``prefer`` (e.g. the measured contacts). Raises
        :class:`~gaitopt.errors.InputError` when there is none (:meth:`initial_or_none`
        returns None instead)."""
        nid = self.initial_or_none(env, prefer)
        if nid is None:
            raise InputError("initial environment", dict(env),
                             "no initial strategy node carries it", self.source)
        return nid

    def initial_or_none(self, env: Mapping[str, Any],
                        prefer: Mapping[str, Any] | None = None) -> int | None:
        """:meth:`initial`, or None when no initial node carries ``env`` (the environment
        broke its initial assumption)."""
        key = self.env_key(env)
        cands = [nid for nid, n in self.nodes.items()
                 if n["initial"] and self.env_key(n["state"]) == key]
        if not cands:
            return None
        if prefer:
            cands.sort(key=lambda nid: -sum(self.nodes[nid]["state"].get(k) == v
                                           for k, v in prefer.items()))
        return cands[0]

    def successors(self, node: int, env: Mapping[str, Any]) -> list[int]:
        """Successors of ``node`` carrying the environment valuation ``env`` (may be empty)."""
        return list(self._by_env[node].get(self.env_key(env), []))

    def state(self, node: int) -> dict[str, Any]:
        return self.nodes[node]["state"]

    def goal(self, node: int, goals: int) -> int | None:
        """The spec goal (index among ``goals`` liveness clauses) ``node`` pursues, or None
        when the file carries no goal counters."""
        g = self.nodes[node].get("goal")
        return None if g is None else (int(g) + self.goal_offset) % goals

    def aux_choices(self) -> dict[tuple[int, int], tuple[int, ...]]:
        """Which fingers the strategy places at a grasp switch: ``{(stay, release): (aux,
        ...)}`` over every node that holds exactly two fingers ``{stay, release}`` with
        ``release`` the only limited one and a successor placing ``aux``. The viability kernel
        of ``ours_viable`` must serve exactly these fingers
        (:func:`gaitopt.primitives.viability.aux_groups`): for M > 3 the strategy, not Grasp
        Select, names the finger that lands. Nodes with both fingers limited (the kernel's
        ties, which it does not model at ``tie = 0``) and roles no node shows are absent."""
        M = self.M
        out: dict[tuple[int, int], set[int]] = {}
        for n in self.nodes.values():
            st = n["state"]
            on = [i for i in range(M) if bool(st[f"p{i}"])]
            if len(on) != 2:
                continue
            limited = [i for i in on if bool(st.get(f"l{i}", False))]
            if len(limited) != 1:
                continue
            for m in n["succ"]:
                sm = self.nodes[m]["state"]
                placed = [i for i in range(M) if bool(sm[f"p{i}"]) and i not in on]
                for x in limited:
                    s = on[0] if x == on[1] else on[1]
                    out.setdefault((s, x), set()).update(placed)
        return {k: tuple(sorted(v)) for k, v in sorted(out.items()) if v}


class RelabeledStrategy:
    """A :class:`StrategyTable` seen through a permutation of the fingers.

    Why: the paper's specs treat the fingers symmetrically (every clause quantifies over all
    ``i``; only the initial grasp names fingers 0 and 1), so a winning strategy with two
    fingers' labels exchanged is again winning from every state after the start. For M > 3 a
    synthesized strategy names the finger it places at each switch, and that one may have no
    useful landing when another off finger has one (``ours_viable``'s kernel says which). The
    executor then exchanges the two labels (:meth:`swap`) at a node whose state the exchange
    leaves unchanged (both fingers off, neither limited): the physical trace so far is the same
    under either labelling, and every later step is a step of the relabelled strategy, so the
    monitor, fed the physical states, checks the same GR(1) assumptions and guarantees.

    ``perm[i]`` is the strategy finger that physical finger ``i`` plays. :meth:`state`,
    :meth:`successors` and :meth:`initial_or_none` take and return physical valuations; every
    other attribute is the table's.
    """

    def __init__(self, table: StrategyTable) -> None:
        self.table = table
        self.perm = list(range(table.M))
        self._names = [(f"p{i}", f"l{i}") for i in range(table.M)]
        self._cache: dict[tuple[int, tuple[int, ...]], dict[str, Any]] = {}

    def __getattr__(self, key: str) -> Any:
        if key == "table":
            raise AttributeError(key)
        return getattr(self.table, key)

    @property
    def identity(self) -> bool:
        return self.perm == list(range(len(self.perm)))

    def _to_physical(self, values: Mapping[str, Any]) -> dict[str, Any]:
        out = dict(values)
        for i, j in enumerate(self.perm):
            for k in (0, 1):
                name_j = self._names[j][k]
                if name_j in values:
                    out[self._names[i][k]] = values[name_j]
        return out

    def _to_strategy(self, values: Mapping[str, Any]) -> dict[str, Any]:
        out = dict(values)
        for i, j in enumerate(self.perm):
            for k in (0, 1):
                name_i = self._names[i][k]
                if name_i in values:
                    out[self._names[j][k]] = values[name_i]
        return out

    def state(self, node: int) -> dict[str, Any]:
        """The physical valuation of ``node``'s state."""
        key = (node, tuple(self.perm))
        got = self._cache.get(key)
        if got is None:
            got = self._cache[key] = self._to_physical(self.table.state(node))
        return dict(got)

    def successors(self, node: int, env: Mapping[str, Any]) -> list[int]:
        return self.table.successors(node, self._to_strategy(env))

    def initial_or_none(self, env: Mapping[str, Any],
                        prefer: Mapping[str, Any] | None = None) -> int | None:
        return self.table.initial_or_none(self._to_strategy(env),
                                          None if prefer is None else self._to_strategy(prefer))

    def initial(self, env: Mapping[str, Any], prefer: Mapping[str, Any] | None = None) -> int:
        return self.table.initial(self._to_strategy(env),
                                  None if prefer is None else self._to_strategy(prefer))

    def swappable(self, node: int, a: int, b: int) -> bool:
        """Whether exchanging physical fingers ``a`` and ``b`` leaves ``node``'s state as it
        is (both off and not limited), so the exchange changes nothing that has happened."""
        st = self.state(node)
        return all(not bool(st.get(n, False)) for n in (f"p{a}", f"p{b}", f"l{a}", f"l{b}"))

    def swap(self, a: int, b: int) -> None:
        """Exchange the strategy roles of physical fingers ``a`` and ``b``."""
        self.perm[a], self.perm[b] = self.perm[b], self.perm[a]
