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
