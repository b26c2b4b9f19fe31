"""Recovery from assumption violations (``on_violation="recover"``): the paper's future work.

When the measured environment makes a move the strategy has no answer for (an assumption
broke: the paper's Gait Planner 2 stalled at t2 after a limit right after a gait, A5), the
executor asks :meth:`Recovery.recover` for a strategy and a node to go on from. The kinds are
tried in order (``kinds``, default :data:`KINDS`), the first that succeeds is used:

1. ``resync``: a node of the current strategy that agrees with the measured state (the
   environment, the contacts ``p`` and, for the planners, the measured sector ``t``), with the
   flag down, and winning (its state in the winning region ``Z`` of the spec).
2. ``resynth``: re-synthesis of the same spec with the measured state as its initial condition
   (:func:`gaitopt.synth.patch.from_state_spec`; the flag down, the torques the system's
   choice); milliseconds at the paper's sizes, so an online step.
3. ``patch``: the game gains the moves that broke the assumptions so far
   (:func:`gaitopt.synth.patch.relax_spec`) and the spec's strategy is patched locally around
   the states that lack an answer (:func:`gaitopt.synth.patch.patch_strategy`, Livingston et
   al., ICRA 2013); the run goes on from the patched strategy's answer to the broken move. The
   record gives the nodes changed by the patch and by a full re-synthesis of the relaxed spec.
4. ``weaken``: the clause that broke is replaced by the environment liveness "limits clear
   eventually" (:func:`gaitopt.synth.patch.weaken`), synthesized from the measured state;
   the record says whether that spec is realizable and, if not, gives its minimal core. A
   realizable weakening whose strategy can keep the new liveness false on its own (it holds a
   limited finger for ever, which A1 keeps limited) is won vacuously: it is reported
   (``vacuous``) and not used.

Each attempt is timed (wall clock, ms); :class:`Outcome` carries the kind used, the total
latency from the violation to the new node, and every attempt.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from gaitopt.errors import GaitoptError, InputError
from gaitopt.sim.strategy import StrategyTable
from gaitopt.spec.model import Spec

#: the recovery kinds, in escalation order
KINDS = ("resync", "resynth", "patch", "weaken")
#: system variables a re-synthesis from the measured state leaves to the system
SYS_FREE = ("tau_r", "tau_l")


@dataclass
class Outcome:
    """What :meth:`Recovery.recover` did: ``kind`` used (None: every kind failed),
    ``table`` and ``node`` to go on from (None on failure), ``latency_ms`` from the call to
    the answer, ``attempts`` (``{"kind", "ok", "ms", "detail"}`` per kind tried) and ``info``
    (patch sizes, weakening verdict and core)."""

    kind: str | None
    table: StrategyTable | None
    node: int | None
    latency_ms: float
    attempts: list[dict[str, Any]] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "latency_ms": self.latency_ms, "attempts": self.attempts,
                **self.info}


class Recovery:
    """The recovery ladder for runs of ``spec`` (see the module docstring).

    ``kinds``: the kinds to try, in order (a subset of :data:`KINDS`); ``max_radius``: the
    largest neighbourhood a patch may use (sectors either side of the broken one);
    ``compare``: also re-synthesize the relaxed spec after a patch, to report the nodes a full
    re-synthesis changes (adds its time to the record, not to the latency); ``drop_check``:
    when the weakening is vacuous, also report whether the spec without the clause at all is
    realizable, with its minimal core if not (not part of the latency either). The spec is
    solved once here (before the run: not part of any latency), for the winning region and
    the unminimized strategy the patches start from.
    """

    def __init__(self, spec: Spec, kinds: Sequence[str] = KINDS, max_radius: int = 3,
                 compare: bool = True, drop_check: bool = True) -> None:
        if not isinstance(spec, Spec):
            raise InputError("spec", type(spec).__name__, "expected a gaitopt Spec", "Recovery")
        kinds = tuple(kinds)
        bad = [k for k in kinds if k not in KINDS]
        if bad or not kinds:
            raise InputError("recovery", ",".join(kinds),
                             f"valid kinds: {', '.join(KINDS)} (at least one)", "Recovery")
        from gaitopt.synth.encode import Encoding
        from gaitopt.synth.solver import Game, solve
        from gaitopt.synth.strategy import extract_strategy

        self.spec, self.kinds, self.max_radius = spec, kinds, max_radius
        self.compare, self.drop_check = compare, drop_check
        self.enc = Encoding.build(spec)
        self.game = Game.from_encoding(self.enc)
        self.sol = solve(self.game, early_stop=False)
        if not self.sol.realizable:
            raise InputError("spec", spec.name, "is unrealizable: nothing to recover to",
                             "Recovery")
        self.base = extract_strategy(self.game, self.sol, minimize=False)
        #: the broken moves seen so far: (full state, environment's next values)
        self.changes: list[tuple[dict[str, Any], dict[str, Any]]] = []
        self.names = [v.name for v in spec.vars]

    def reset(self) -> None:
        """Forget the broken moves seen (a new run)."""
        self.changes = []

    # ------------------------------------------------------------------ helpers
    def winning(self, state: Mapping[str, Any]) -> bool:
        """Whether the valuation ``state`` lies in the spec's winning region."""
        bdd = self.enc.backend.bdd
        bits = self.enc.assignment({n: state[n] for n in self.names})
        return bdd.let(bits, self.sol.Z) == bdd.true

    def measured_state(self, env: Mapping[str, Any], p: Sequence[bool],
                       t: int | None) -> dict[str, Any]:
        """The valuation to recover at: ``env``, the contacts ``p``, the sector ``t``, the
        flag down, no torque."""
        st: dict[str, Any] = {}
        for v in self.spec.vars:
            if v.name in env:
                st[v.name] = bool(env[v.name])
            elif v.name.startswith("p") and v.name[1:].isdigit():
                st[v.name] = bool(p[int(v.name[1:])])
            elif v.name == "t":
                st[v.name] = int(t) if t is not None else 0
            else:
                st[v.name] = False if v.kind == "bool" else v.lo
        return st

    # ------------------------------------------------------------------ the ladder
    def recover(self, table: StrategyTable, node: int, env: Mapping[str, Any],
                p: Sequence[bool], t: int | None, clause: str) -> Outcome:
        """Recover after the move from ``node`` of ``table`` to the environment ``env`` broke
        assumption ``clause``, with contacts ``p`` and sector ``t`` measured."""
        t0 = time.perf_counter()
        measured = self.measured_state(env, p, t)
        prev = {n: table.state(node)[n] for n in self.names}
        change = (prev, {k: bool(env[k]) for k in table.env})
        if change not in self.changes:
            self.changes.append(change)
        attempts: list[dict[str, Any]] = []
        ngoals = max(1, len(self.spec.of_kind("sys_liveness")))
        goal = table.goal(node, ngoals)
        info: dict[str, Any] = {"goal": goal}
        def ms(since: float) -> float:
            # wall time, without the reporting extras (comparison re-synthesis, drop check)
            return 1000.0 * (time.perf_counter() - since - info.get("_extra_s", 0.0))

        for kind in self.kinds:
            ta = time.perf_counter()
            info["_extra_s"] = 0.0
            try:
                got = getattr(self, f"_{kind}")(table, node, measured, clause, info)
                detail = "" if got is not None else f"no {kind} answer"
            except GaitoptError as exc:
                got, detail = None, f"{type(exc).__name__}: {exc}"
            attempts.append({"kind": kind, "ok": got is not None, "ms": ms(ta),
                             "detail": detail})
            extra = info.pop("_extra_s", 0.0)
            t0 += extra  # the total latency excludes the extras too
            if got is not None:
                new_table, new_node = got
                return Outcome(kind, new_table, new_node,
                               1000.0 * (time.perf_counter() - t0), attempts, info)
        return Outcome(None, None, None, 1000.0 * (time.perf_counter() - t0), attempts, info)

    def _resync(self, table: StrategyTable, node: int, measured: dict[str, Any], clause: str,
                info: dict[str, Any]) -> tuple[StrategyTable, int] | None:
        # among the consistent nodes: the goal the run was pursuing, then no torque
        ngoals = max(1, len(self.spec.of_kind("sys_liveness")))
        best = None
        for nid in sorted(table.nodes):
            sv = table.state(nid)
            if any(sv[k] != measured[k] for k in measured
                   if k in table.env or (k.startswith("p") and k[1:].isdigit()) or k == "t"):
                continue
            if sv.get("flag", False):
                continue
            score = (int(info["goal"] is not None and table.goal(nid, ngoals) != info["goal"]),
                     int(bool(sv.get("tau_r")) or bool(sv.get("tau_l"))))
            if best is None or score < best[0]:
                best = (score, nid)
        if best is None or not self.winning(table.state(best[1])):
            return None
        return table, best[1]

    def _resynth(self, table: StrategyTable, node: int, measured: dict[str, Any], clause: str,
                 info: dict[str, Any]) -> tuple[StrategyTable, int] | None:
        from gaitopt.synth.api import synthesize
        from gaitopt.synth.patch import from_state_spec

        first = info["goal"] or 0
        spec = from_state_spec(self.spec, measured, SYS_FREE, first)
        res = synthesize(spec, counterstrategy=False, core=False)
        if not res.realizable or res.strategy is None:
            return None
        new = StrategyTable(res.strategy.to_json(), f"re-synthesized {self.spec.name} from "
                                                    "the measured state")
        new.goal_offset = first
        return new, new.initial({k: measured[k] for k in new.env})

    def _patch(self, table: StrategyTable, node: int, measured: dict[str, Any], clause: str,
               info: dict[str, Any]) -> tuple[StrategyTable, int] | None:
        from gaitopt.synth.patch import nodes_changed, patch_strategy, relax_spec

        relaxed, labels = relax_spec(self.spec, self.changes)
        pr = patch_strategy(self.base, self.game, self.sol, relaxed, self.changes,
                            radius=1, max_radius=self.max_radius)
        info["patch"] = {"relaxed": labels, "affected": pr.affected, "replaced": pr.replaced,
                         "added": pr.added, "nodes_changed": pr.nodes_changed,
                         "radius": pr.radius, "nodes": len(pr.strategy)}
        new = StrategyTable(pr.strategy.to_json(), f"patched {self.spec.name}")
        prev, env_next = self.changes[-1]
        key = tuple(prev[n] for n in self.names)
        ngoals = max(1, len(self.spec.of_kind("sys_liveness")))
        starts = sorted((nid for nid in new.nodes
                         if tuple(new.state(nid)[n] for n in self.names) == key),
                        key=lambda nid: (new.goal(nid, ngoals) != info["goal"], nid))
        for nid in starts:
            succ = new.successors(nid, env_next)
            if succ:
                if self.compare:
                    from gaitopt.synth.api import synthesize

                    tc = time.perf_counter()
                    full = synthesize(relaxed, counterstrategy=False, core=False,
                                      minimize=False)
                    if full.strategy is not None:
                        info["patch"]["resynth_nodes_changed"] = nodes_changed(
                            self.base, full.strategy)
                    info["patch"]["resynth_ms"] = 1000.0 * (time.perf_counter() - tc)
                    info["_extra_s"] = info.get("_extra_s", 0.0) + time.perf_counter() - tc
                return new, succ[0]
        return None

    def _weaken(self, table: StrategyTable, node: int, measured: dict[str, Any], clause: str,
                info: dict[str, Any]) -> tuple[StrategyTable, int] | None:
        from gaitopt.synth.patch import weaken

        try:
            self.spec.clause(clause)
        except KeyError:
            info["weaken"] = {"clause": clause, "realizable": None,
                              "detail": "not a clause of the spec"}
            return None
        first = info["goal"] or 0
        w = weaken(self.spec, clause, measured, SYS_FREE, first)
        info["weaken"] = {"clause": clause, "replaced_by": f"W_{clause}: GF !l_some",
                          "realizable": w.realizable, "core": w.core,
                          "vacuous": w.vacuous, "trapped_nodes": w.trapped}
        if w.vacuous and self.drop_check:
            # the stronger weakening: the clause dropped outright, from the measured state
            from gaitopt.synth.api import synthesize
            from gaitopt.synth.patch import from_state_spec

            td = time.perf_counter()
            d = synthesize(from_state_spec(self.spec.without([clause]), measured, SYS_FREE,
                                           first), counterstrategy=False, core=True)
            info["_extra_s"] = info.get("_extra_s", 0.0) + time.perf_counter() - td
            info["weaken"]["dropped"] = {"realizable": d.realizable, "core": None if d.core
                                         is None else [c.label for c in d.core]}
        if not w.realizable or w.strategy is None or w.vacuous:
            return None  # (a vacuous win would hold a limit for ever instead of gaiting)
        new = StrategyTable(w.strategy.to_json(), f"{self.spec.name} with {clause} weakened")
        new.goal_offset = first
        return new, new.initial({k: measured[k] for k in new.env})


def on_violation(ex: Any, step: int, st: Any, env: dict[str, bool], run: Any,
                 t_meas: int | None) -> int | None:
    """The executor's ``on_violation="recover"`` (its loop calls this right after recording
    the violation): run ``ex.recovery``'s ladder, record the outcome on the violation (and in
    ``RunRecord.recoveries``), switch ``ex`` to the strategy recovered to (its nodes are
    checked against the mapping), resume the monitor from the new node's state, and return
    the node to go on from (None: every kind failed, the run stops)."""
    viol = ex.rec.assumption_violations[-1]
    out = ex.recovery.recover(ex.strat, run.node, env, [bool(x) for x in st.p], t_meas,
                              str(viol["clause"]))
    entry = {"step": step, "clause": viol["clause"], **out.to_json()}
    viol["recovery"] = out.kind
    viol["recovery_ms"] = out.latency_ms
    ex.rec.recoveries.append(entry)
    if out.table is None or out.node is None:
        return None
    if out.table is not ex.strat:
        ex.mapping.check_strategy({"nodes": list(out.table.nodes.values())}, ex.M,
                                  out.table.source)
        ex.strat = out.table
    if ex.monitor is not None:
        state = dict(ex.strat.state(out.node))
        if t_meas is not None and "t" in state:
            state["t"] = t_meas
        ex.monitor.resume(state, st.time)
    return out.node


# ---------------------------------------------------------------------------- discrete runs

#: a scripted environment: ``(step, state of the current node, the move the assumptions
#: leave) -> the environment's next values`` (return the third argument to keep them)
EnvScript = Any


@dataclass
class DiscreteRecord:
    """What :func:`discrete_run` saw: the node states in order (``trace``), the violations
    (``{"step", "clause", "recovery", "recovery_ms"}``), the recoveries (``Outcome.to_json``
    plus ``step``), the Gait Planner 2 alternations, and why it stopped."""

    trace: list[dict[str, Any]] = field(default_factory=list)
    violations: list[dict[str, Any]] = field(default_factory=list)
    recoveries: list[dict[str, Any]] = field(default_factory=list)
    alternations: int = 0
    stop_reason: str = "running"


def lawful_move(spec: Spec, state: Mapping[str, Any]) -> dict[str, bool]:
    """The environment move the paper's A1-A4 leave when nothing new happens: a limited
    finger that stays on stays limited, every other finger is clear."""
    M = sum(1 for v in spec.env_vars)
    return {f"l{i}": bool(state.get(f"l{i}")) and bool(state.get(f"p{i}")) for i in range(M)}


def scripted_breaks(spec: Spec, strategy: Any) -> list[tuple[str, dict[str, Any],
                                                               dict[str, bool]]]:
    """Every single-step break of A4 and A5 from the nodes of ``strategy`` (a
    :class:`gaitopt.synth.strategy.Strategy`): ``(clause, state, env_next)`` for A5, a limit on
    a grasping finger right after a gait (a node with the flag and a torque); for A4, a new
    limit on an unlimited finger in contact while a limit is present (never all fingers, so A3
    holds). Distinct (clause, state, move) only, in node order."""
    out: list[tuple[str, dict[str, Any], dict[str, bool]]] = []
    seen: set[Any] = set()
    M = len(spec.env_vars)
    for n in strategy.nodes:
        s = dict(n.state)
        on = [i for i in range(M) if s[f"p{i}"]]
        lawful = lawful_move(spec, s)
        cands = []
        if s.get("flag") and (s.get("tau_r") or s.get("tau_l")):
            cands += [("A5", f) for f in on]
        if any(s[f"l{i}"] for i in range(M)):
            cands += [("A4", f) for f in on
                      if not lawful[f"l{f}"] and sum(lawful.values()) + 1 < M]
        for clause, f in cands:
            e = dict(lawful, **{f"l{f}": True})
            key = (clause, tuple(sorted(s.items())), tuple(sorted(e.items())))
            if key not in seen:
                seen.add(key)
                out.append((clause, s, e))
    return out


def discrete_run(spec: Spec, table: StrategyTable, env: EnvScript, steps: int,
                 recovery: Recovery | None = None, alternations: int | None = None
                 ) -> DiscreteRecord:
    """The strategy ``table`` against the scripted environment ``env`` on the abstract
    states (no plant: the sector is the strategy's own ``t``, which GP1/GP2 tie to the torques
    and limits), for at most ``steps`` steps. A move without a successor is an assumption
    violation (named by the first broken ``env_safety`` clause): without ``recovery`` the run
    stops there (the paper's stall); with it, the run goes on from the recovered node
    (the measured contacts and sector are the current node's: a step that meets a limit leaves
    them unchanged). Gait Planner 2's alternations (``T_A -> T_B -> T_A``) are counted and
    the run stops after ``alternations`` of them when given."""
    from gaitopt.synth.patch import broken_env_clauses

    rec = DiscreteRecord()
    goals = ([int(spec.params["T_A"]), int(spec.params["T_B"])]
             if "T_A" in spec.params and "T_B" in spec.params else None)
    node = table.initial({k: False for k in table.env})
    rec.trace.append(dict(table.state(node)))
    half = False
    for step in range(steps):
        state = table.state(node)
        e = dict(env(step, dict(state), lawful_move(spec, state)))
        succ = table.successors(node, e)
        if not succ:
            labels = broken_env_clauses(spec, state, e)
            clause = labels[0] if labels else "unknown"
            entry: dict[str, Any] = {"step": step, "clause": clause}
            rec.violations.append(entry)
            if recovery is None:
                rec.stop_reason = "assumption violation"
                return rec
            M = sum(1 for n in table.sys if n.startswith("p") and n[1:].isdigit())
            out = recovery.recover(table, node, e, [bool(state[f"p{i}"]) for i in range(M)],
                                   state.get("t"), clause)
            entry["recovery"], entry["recovery_ms"] = out.kind, out.latency_ms
            rec.recoveries.append({"step": step, **out.to_json()})
            if out.table is None or out.node is None:
                rec.stop_reason = "assumption violation"
                return rec
            table, node = out.table, out.node
        else:
            node = succ[0]
        cur = table.state(node)
        rec.trace.append(dict(cur))
        if goals is not None:
            if cur["t"] == goals[1]:
                half = True
            elif cur["t"] == goals[0] and half:
                half = False
                rec.alternations += 1
                if alternations is not None and rec.alternations >= alternations:
                    rec.stop_reason = "alternations done"
                    return rec
    rec.stop_reason = "max steps"
    return rec


def paper_failure_env(spec: Spec, persistent: bool = True) -> EnvScript:
    """The scripted environment of the paper's Gait Planner 2 failure (Section V): a limit
    arises at the first torque step in every sector entered (a gait per sector, as the
    assumptions allow), and once the run has gone ``t0 -> T_B -> T_A`` a limit arises *right
    after a gait* in sector 2 (the paper's t2) while turning towards ``T_B``: A5 broken. With
    ``persistent`` that happens again on every later pass through sector 2 towards ``T_B``
    (the assumption keeps breaking), else only once. Each call returns a fresh environment
    (it keeps its own memory of the sectors seen)."""
    t_a, t_b = int(spec.params["T_A"]), int(spec.params["T_B"])
    t_break = 2 * int(spec.params.get("N", 8)) // 8
    mem: dict[str, Any] = {"t": None, "limited": False, "a_visits": 0, "b_seen": False,
                           "broken": False}

    def env(step: int, state: dict[str, Any], lawful: dict[str, bool]) -> dict[str, bool]:
        t = state["t"]
        if t != mem["t"]:
            mem["t"], mem["limited"] = t, False
            if t == t_a:
                mem["a_visits"] += 1
            if t == t_b:
                mem["b_seen"] = True
                if persistent:
                    mem["broken"] = False
        torque = bool(state.get("tau_r") or state.get("tau_l"))
        if not torque or any(lawful.values()) or any(state[k] for k in lawful):
            return lawful
        on = [i for i in range(len(lawful)) if state[f"p{i}"]]
        hit = dict(lawful, **{f"l{on[0]}": True})
        if state.get("flag"):
            if (t == t_break and state.get("tau_r") and mem["b_seen"]
                    and mem["a_visits"] >= 2 and not mem["broken"]):
                mem["broken"] = True
                return hit  # a limit right after a gait: A5 broken
            return lawful
        if not mem["limited"]:
            mem["limited"] = True
            return hit
        return lawful

    return env
