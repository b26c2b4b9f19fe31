"""Runtime monitor: the GR(1) assumptions and guarantees checked online on an abstracted trace.

An execution (from either plant) is abstracted to one valuation of the spec's propositions per
discrete step (``l_i`` from COLLISION_DETECT / WS_LIMIT, ``p_i`` from the contacts, ``t`` from the
measured ``phi``, ``tau_r``/``tau_l``/``flag`` from the strategy node executed), each with its time
in seconds. :class:`Monitor` receives them one at a time and checks, as each step arrives:

* step 0: every ``env_init`` clause (assumptions), then every ``sys_init`` clause (guarantees);
* step k > 0: every ``env_safety`` clause on ``(state_{k-1}, state_k)`` (assumptions), then every
  ``sys_safety`` clause on the same pair (guarantees).

The first violation is kept (:attr:`Monitor.first`); every violation is listed
(:attr:`Monitor.violations`). An assumption violation means the environment (the continuous
system, for the discrete controller) left the model: e.g. the paper's Gait Planner 2 failure,
a limit right after a gait, is an ``A5`` violation. In the strict-realizability reading the
guarantees are owed only while the assumptions hold, so guarantee violations at or after the
first assumption violation are marked ``excused``.

Liveness (``GF`` clauses) cannot be violated by a finite trace: :meth:`Monitor.liveness`
reports each one as ``"pending"`` with the step it last held and the steps since then (or
``"never seen"``), which is what a monitor can honestly say.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

from gaitopt.errors import InputError
from gaitopt.spec.model import Spec, refs

from .checker import CompiledSpec, normalize_state

__all__ = ["Monitor", "Violation", "check_trace"]


@dataclass(frozen=True)
class Violation:
    """A broken clause: its ``clause`` label, the 0-based ``step`` and the ``time`` (s) it broke.

    ``kind`` is ``"assumption"`` (env_init / env_safety) or ``"guarantee"`` (sys_init /
    sys_safety); ``clause_kind`` is the clause's kind; ``excused`` marks a guarantee broken at or
    after the first assumption violation (no longer owed).
    """

    clause: str
    step: int
    time: float
    message: str
    kind: str = "assumption"
    clause_kind: str = ""
    excused: bool = False

    def to_json(self) -> dict[str, Any]:
        """The violation as a JSON-ready dict."""
        return asdict(self)


class Monitor:
    """Online monitor of ``spec``'s init and safety clauses; see the module docstring.

    ``Monitor(spec).step(state, time)`` for each step in order; ``state`` maps every variable
    of the spec to its value (bool or int in range), ``time`` is in seconds and non-decreasing.
    """

    #: every violation seen, in order
    violations: list[Violation]

    def __init__(self, spec: Spec) -> None:
        if not isinstance(spec, Spec):
            raise InputError("spec", type(spec).__name__, "Monitor needs a gaitopt Spec",
                             "Monitor")
        self.spec = spec
        self.violations = []
        self.steps = 0
        self._prev: dict[str, bool | int] | None = None
        self._prev_time = -math.inf
        self._cs = CompiledSpec.of(spec)
        self._live = [*self._cs.kinds["env_liveness"], *self._cs.kinds["sys_liveness"]]
        self._last_seen: dict[str, int | None] = {c.label: None for c, _ in self._live}
        self._over_step = [any(nx for _, nx in refs(c.formula)) for c, _ in self._live]

    @property
    def first(self) -> Violation | None:
        """The first violation seen, or None."""
        return self.violations[0] if self.violations else None

    def violations_list(self) -> list[Violation]:
        """A copy of :attr:`violations`."""
        return list(self.violations)

    @property
    def assumptions_broken(self) -> bool:
        """Whether some assumption has been violated so far."""
        return any(v.kind == "assumption" for v in self.violations)

    def step(self, state: Mapping[str, Any], time: float) -> Violation | None:
        """Check the next step of the trace; return the first clause it breaks, or None.

        Assumptions are checked before guarantees, each in file order; every broken clause of
        the step is appended to :attr:`violations`, the first is returned.
        """
        k = self.steps
        if isinstance(time, bool) or not isinstance(time, (int, float)) or math.isnan(time):
            raise InputError("time", time, "needs a number of seconds", f"Monitor.step {k}")
        if time < self._prev_time:
            raise InputError("time", time, f"goes back (previous step at {self._prev_time} s)",
                             f"Monitor.step {k}")
        cur = normalize_state(self.spec, state, f"Monitor.step {k}")
        prev = self._prev
        if prev is None:
            groups = [("assumption", "env_init"), ("guarantee", "sys_init")]
            nxt = None
            base = cur
        else:
            groups = [("assumption", "env_safety"), ("guarantee", "sys_safety")]
            nxt = cur
            base = prev
        found: list[Violation] = []
        excused = self.assumptions_broken
        for kind, ckind in groups:
            for c in self._cs.broken(ckind, base, nxt):
                excused = excused or kind == "assumption"
                found.append(Violation(
                    c.label, k, float(time),
                    f"step {k} (t = {time:.3f} s): {c.kind} clause {c.label} broken"
                    + (f" [{c.text}]" if c.text else ""),
                    kind, c.kind, excused and kind == "guarantee"))
        for item, over_step in zip(self._live, self._over_step, strict=True):
            if over_step:  # a goal over transitions holds at a step, read on (previous, this)
                if prev is not None and self._cs.holds(item, prev, cur):
                    self._last_seen[item[0].label] = k
            elif self._cs.holds(item, cur, None):
                self._last_seen[item[0].label] = k
        self.violations.extend(found)
        self._prev = cur
        self._prev_time = float(time)
        self.steps += 1
        return found[0] if found else None

    def resume(self, state: Mapping[str, Any], time: float) -> None:
        """Go on from ``state`` without checking the step into it: after a recovery from an
        assumption violation (already recorded at the step that broke it) the controller
        continues from a state of its choosing, and the trace from there on is checked as
        usual. Liveness bookkeeping counts ``state`` as a step."""
        k = self.steps
        cur = normalize_state(self.spec, state, f"Monitor.resume {k}")
        if isinstance(time, bool) or not isinstance(time, (int, float)) or math.isnan(time):
            raise InputError("time", time, "needs a number of seconds", f"Monitor.resume {k}")
        for item in self._live:
            if self._cs.holds(item, cur, None):
                self._last_seen[item[0].label] = k
        self._prev = cur
        self._prev_time = max(self._prev_time, float(time))
        self.steps += 1

    def liveness(self) -> dict[str, dict[str, Any]]:
        """Every liveness clause's status on the finite trace so far (always ``pending``).

        ``{label: {"status": "pending", "kind", "last_seen": step | None,
        "steps_since": int | None, "note": str}}``.
        """
        out: dict[str, dict[str, Any]] = {}
        for c, _ in self._live:
            seen = self._last_seen[c.label]
            since = None if seen is None else self.steps - 1 - seen
            out[c.label] = {
                "status": "pending",
                "kind": c.kind,
                "last_seen": seen,
                "steps_since": since,
                "note": "never seen" if seen is None else f"last held {since} step(s) ago",
            }
        return out

    def report(self) -> dict[str, Any]:
        """``{"ok", "steps", "first", "violations", "liveness"}`` (JSON-ready)."""
        return {
            "ok": not self.violations,
            "steps": self.steps,
            "first": self.first.to_json() if self.first else None,
            "violations": [v.to_json() for v in self.violations],
            "liveness": self.liveness(),
        }


def check_trace(spec: Spec, states: Iterable[Mapping[str, Any]],
                times: Iterable[float] | None = None) -> Monitor:
    """Run a :class:`Monitor` over a whole trace (``times`` default to the step numbers)."""
    mon = Monitor(spec)
    ts = iter(times) if times is not None else None
    for k, s in enumerate(states):
        mon.step(s, float(next(ts)) if ts is not None else float(k))
    return mon
