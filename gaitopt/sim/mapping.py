"""The mapping function (the paper's Table I) as data: strategy node -> primitive.

The rules live in ``gaitopt/sim/mapping.json`` (see its ``doc``). Each rule has a ``label``
(``T1``...), the paper's predicate as text, a ``when`` condition and a ``primitive`` name. A
condition tests three features of a node's state:

* ``contacts``: ``"partial"`` (at least two fingers on, not all), ``"all"`` (every finger on),
  ``"pair"`` (exactly two: one minimal grasp), ``"more"`` (more than two: a superposition of
  minimal grasps), ``"any"``;
* ``limit``: ``l_some`` (some ``l_i`` true);
* ``torque``: ``tau_r | tau_l`` when the strategy has those variables; always true for the Gait
  Controller (it always rotates in its configured direction).

A missing key matches anything. The first matching rule wins. :func:`load_mapping` validates
the file and names the bad key; :meth:`Mapping.check_strategy` makes sure every node of a
strategy is mapped before a run starts.
"""

from __future__ import annotations

import json
from collections.abc import Mapping as MappingABC
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from gaitopt.errors import InputError

PRIMITIVES = ("manipulate", "grasp_select", "finger_move", "hold")
CONTACTS = ("partial", "all", "pair", "more", "any")
_WHEN_KEYS = {"contacts", "limit", "torque"}


@dataclass(frozen=True)
class Rule:
    """One row of the mapping function."""

    label: str
    paper: str
    contacts: str
    limit: bool | None
    torque: bool | None
    primitive: str

    def matches(self, n_on: int, M: int, limit: bool, torque: bool) -> bool:
        """Whether a node with ``n_on`` of ``M`` fingers on, ``l_some = limit`` and a demanded
        torque ``torque`` satisfies this rule's condition."""
        if self.contacts == "partial" and not (2 <= n_on < M):
            return False
        if self.contacts == "all" and n_on != M:
            return False
        if self.contacts == "pair" and n_on != 2:
            return False
        if self.contacts == "more" and n_on <= 2:
            return False
        if self.limit is not None and self.limit != limit:
            return False
        return not (self.torque is not None and self.torque != torque)


def node_features(state: MappingABC[str, Any], M: int) -> tuple[int, bool, bool]:
    """``(n_on, l_some, torque)`` of a strategy state with fingers ``p0..p{M-1}``."""
    n_on = sum(bool(state[f"p{i}"]) for i in range(M))
    l_some = any(bool(state.get(f"l{i}", False)) for i in range(M))
    if "tau_r" in state or "tau_l" in state:
        torque = bool(state.get("tau_r", False)) or bool(state.get("tau_l", False))
    else:
        torque = True
    return n_on, l_some, torque


@dataclass(frozen=True)
class Mapping:
    """A validated mapping function."""

    name: str
    rules: tuple[Rule, ...]
    source: str

    def rule_for(self, state: MappingABC[str, Any], M: int) -> Rule | None:
        """The first rule matching ``state`` (a strategy node's ``state`` dict), or None."""
        n_on, l_some, torque = node_features(state, M)
        for r in self.rules:
            if r.matches(n_on, M, l_some, torque):
                return r
        return None

    def check_strategy(self, strategy: MappingABC[str, Any], M: int, source: str) -> None:
        """Raise :class:`InputError` naming the first node no rule maps."""
        for node in strategy["nodes"]:
            if self.rule_for(node["state"], M) is None:
                on = [k for k, v in node["state"].items() if v is True]
                raise InputError(f"nodes[id={node['id']}]", on,
                                 f"no rule of mapping {self.name!r} ({self.source}) maps this "
                                 "node's state", source)


def _parse(data: Any, source: str) -> Mapping:
    if not isinstance(data, dict):
        raise InputError("<root>", type(data).__name__, "must be a JSON object", source)
    for key in ("name", "rules"):
        if key not in data:
            raise InputError(key, None, "missing", source)
    rules_raw = data["rules"]
    if not isinstance(rules_raw, list) or not rules_raw:
        raise InputError("rules", rules_raw, "must be a non-empty list", source)
    rules = []
    seen: set[str] = set()
    for k, r in enumerate(rules_raw):
        where = f"rules[{k}]"
        if not isinstance(r, dict):
            raise InputError(where, r, "must be an object", source)
        for key in ("label", "when", "primitive"):
            if key not in r:
                raise InputError(f"{where}.{key}", None, "missing", source)
        label = r["label"]
        if not isinstance(label, str) or not label or label in seen:
            raise InputError(f"{where}.label", label, "must be a unique non-empty string", source)
        seen.add(label)
        if r["primitive"] not in PRIMITIVES:
            raise InputError(f"{where}.primitive", r["primitive"],
                             f"unknown primitive; valid: {', '.join(PRIMITIVES)}", source)
        when = r["when"]
        if not isinstance(when, dict):
            raise InputError(f"{where}.when", when, "must be an object", source)
        extra = set(when) - _WHEN_KEYS
        if extra:
            raise InputError(f"{where}.when.{sorted(extra)[0]}", when[sorted(extra)[0]],
                             f"unknown condition key; valid: {', '.join(sorted(_WHEN_KEYS))}",
                             source)
        contacts = when.get("contacts", "any")
        if contacts not in CONTACTS:
            raise InputError(f"{where}.when.contacts", contacts,
                             f"valid: {', '.join(CONTACTS)}", source)
        flags: dict[str, bool | None] = {}
        for key in ("limit", "torque"):
            v = when.get(key)
            if v is not None and not isinstance(v, bool):
                raise InputError(f"{where}.when.{key}", v, "must be true, false or absent", source)
            flags[key] = v
        rules.append(Rule(label, str(r.get("paper", "")), contacts, flags["limit"],
                          flags["torque"], r["primitive"]))
    return Mapping(str(data["name"]), tuple(rules), source)


def load_mapping(path: str | Path | None = None) -> Mapping:
    """Load and validate a mapping file (default: the packaged ``mapping.json``).

    Raises :class:`InputError` naming the file and the bad key for a malformed file.
    """
    if path is None:
        text = resources.files("gaitopt.sim").joinpath("mapping.json").read_text()
        source = "gaitopt/sim/mapping.json"
    else:
        source = str(path)
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise InputError("mapping", str(path), f"cannot read: {exc.strerror}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError("<json>", exc.msg, f"line {exc.lineno} col {exc.colno}", source) from None
    return _parse(data, source)
