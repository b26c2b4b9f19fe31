"""Hypothesis stateful machines that play the environment against a strategy.

:func:`strategy_machine` builds a :class:`~hypothesis.stateful.RuleBasedStateMachine` whose
single rule is an environment move drawn among those the assumptions allow from the current
strategy node; the strategy answers (its unique successor carrying that move); invariants check
every system safety clause on the transition just taken, and a *bounded-response* check covers
liveness.

**The response bound.** For a system goal ``g`` let ``B`` be the reachable nodes where ``g``
is false and ``L_g`` the number of strongly connected components on the longest path of the
condensation of the subgraph on ``B``. Count, along a goal-free stretch of the play, the
*rounds* of environment liveness: a round is complete at the step where every
``env_liveness`` set has been visited since the previous round ended (with no env liveness
clause, every step completes a round). A round that starts inside a component ``C`` of ``B``
can complete inside ``C`` only if ``C`` meets every env liveness set; if the strategy is
correct no non-trivial goal-free component does, so such a round must leave ``C``, and the
condensation is acyclic: at most one round completes per component visited. Hence, for a
correct strategy, **at most ``L_g`` rounds complete in any goal-free stretch**: when the
environment keeps its liveness, ``g`` recurs within ``L_g`` rounds. A strategy with a fair
goal-free cycle lets the environment complete rounds for ever there, and the check fails.

:func:`assumption_breaking_machine` builds a second machine whose moves may break the
environment's safety; after the first break the controller has no answer and the system's
values stay frozen (the paper's stagnation). Each step is fed to a
:class:`~gaitopt_verify.monitor.Monitor`, and the invariant is that the monitor's first
violation is exactly the first broken assumption (its label in file order, its step, its time),
computed here independently from the drawn moves.

Failures raise :class:`MachineViolation` (not ``assert``), carrying the clause.

:func:`recovery_machine` builds a third machine for ``on_violation="recover"``
(:mod:`gaitopt.sim.recovery`): lawful environment moves, and rules that break A4 (a new limit
during a gait) and A5 (a limit right after a gait) at steps hypothesis picks. After each break
the recovery must find a strategy and a node; the invariants: P1 holds on every transition,
the recovery ones included, and after each recovery the play returns to every system goal
within a bound, the environment playing lawfully meanwhile (moves hypothesis draws).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from typing import Any

import networkx as nx
from hypothesis import HealthCheck, Phase, settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
    run_state_machine_as_test,
)

from gaitopt.spec.model import Spec, evaluate

from .checker import CompiledSpec, Strategy, load_strategy
from .monitor import Monitor

__all__ = [
    "MachineViolation",
    "assumption_breaking_machine",
    "recovery_machine",
    "response_bounds",
    "run_machine",
    "strategy_machine",
]


class MachineViolation(Exception):
    """A stateful machine found the strategy (or the monitor) wrong: ``clause`` and message."""

    def __init__(self, clause: str, message: str) -> None:
        self.clause = clause
        super().__init__(f"{clause}: {message}")


def _play_graph(st_: Strategy, cs: CompiledSpec) -> nx.DiGraph:
    env = [v.name for v in cs.spec.env_vars]
    g = nx.DiGraph()
    todo = [n for n in st_.initial if cs.first_broken("env_init", st_.states[n], None) is None]
    g.add_nodes_from(todo)
    while todo:
        n = todo.pop()
        for e in cs.env_moves(st_.states[n]):
            for m in st_.succ[n]:
                if all(st_.states[m][k] == e[k] for k in env):
                    if m not in g:
                        todo.append(m)
                    g.add_edge(n, m)
    return g


def response_bounds(strategy: Mapping[str, Any] | Strategy, spec: Spec) -> dict[str, int]:
    """``{goal label: L_g}``: the most env-liveness rounds a goal-free stretch can complete.

    ``L_g`` is the number of SCCs on the longest path of the condensation of the reachable
    goal-free subgraph (see the module docstring); 0 when the goal holds at every reachable
    node.
    """
    st_ = strategy if isinstance(strategy, Strategy) else load_strategy(strategy, spec)
    cs = CompiledSpec.of(spec)
    g = _play_graph(st_, cs)
    out: dict[str, int] = {}
    for item in cs.kinds["sys_liveness"]:
        goal = item[0]
        free = [n for n in g if not cs.holds(item, st_.states[n], None)]
        if not free:
            out[goal.label] = 0
            continue
        cond = nx.condensation(g.subgraph(free))
        out[goal.label] = nx.dag_longest_path_length(cond) + 1
    return out


def strategy_machine(strategy: Mapping[str, Any], spec: Spec) -> type[RuleBasedStateMachine]:
    """A machine playing allowed environment moves against ``strategy`` (see module docstring)."""
    st_ = load_strategy(strategy, spec, "strategy_machine")
    cs = CompiledSpec.of(spec)
    env = [v.name for v in spec.env_vars]
    env_live = cs.kinds["env_liveness"]
    goals = cs.kinds["sys_liveness"]
    bounds = response_bounds(st_, spec)
    roots = [n for n in st_.initial if cs.first_broken("env_init", st_.states[n], None) is None]
    # memo tables (filled on first visit; the machine stays a plain play of the strategy)
    moves_of: dict[Any, list[dict[str, Any]]] = {}
    broken_on: dict[tuple[Any, Any], str | None] = {}

    class StrategyMachine(RuleBasedStateMachine):
        node: Any = None
        prev: Any = None

        @initialize(data=st.data())
        def start(self, data: st.DataObject) -> None:
            if not roots:
                raise MachineViolation("unanswered_init", "no initial node is allowed")
            self.node = data.draw(st.sampled_from(roots), label="initial node")
            self.prev = None
            self.visited: set[int] = set()
            self.rounds = {g.label: 0 for g, _ in goals}
            self._account()

        def _account(self) -> None:
            s = st_.states[self.node]
            hit = {k for k, it in enumerate(env_live) if cs.holds(it, s, None)}
            self.visited |= hit
            done = len(self.visited) == len(env_live)
            if done:
                self.visited = set()
            for item in goals:
                label = item[0].label
                if cs.holds(item, s, None):
                    self.rounds[label] = 0
                elif done:
                    self.rounds[label] += 1

        @precondition(lambda self: self.node is not None)
        @rule(data=st.data())
        def env_move(self, data: st.DataObject) -> None:
            if self.node not in moves_of:
                moves_of[self.node] = cs.env_moves(st_.states[self.node])
            moves = moves_of[self.node]
            if not moves:
                return  # the environment has no allowed move: it has lost, nothing to check
            e = data.draw(st.sampled_from(moves), label="env move")
            answers = [m for m in dict.fromkeys(st_.succ[self.node])
                       if all(st_.states[m][k] == e[k] for k in env)]
            if len(answers) != 1:
                raise MachineViolation("unanswered" if not answers else "nondeterministic",
                                       f"node {self.node!r}, env move {e}: answers {answers}")
            self.prev, self.node = self.node, answers[0]
            self._account()

        @invariant()
        def sys_safety_holds(self) -> None:
            if self.prev is None:
                return
            edge = (self.prev, self.node)
            if edge not in broken_on:
                bad = cs.first_broken("sys_safety", st_.states[self.prev], st_.states[self.node])
                broken_on[edge] = None if bad is None else bad.label
            label = broken_on[edge]
            if label is not None:
                raise MachineViolation(label, f"transition {self.prev!r} -> {self.node!r} "
                                       "breaks it")

        @invariant()
        def goals_recur_within_bound(self) -> None:
            if self.node is None:
                return
            for g, _ in goals:
                if self.rounds[g.label] > bounds[g.label]:
                    raise MachineViolation(
                        g.label, f"{self.rounds[g.label]} env-liveness rounds without the goal"
                        f" (bound {bounds[g.label]})")

    StrategyMachine.__name__ = f"StrategyMachine_{spec.name}"
    return StrategyMachine


def assumption_breaking_machine(strategy: Mapping[str, Any],
                                spec: Spec) -> type[RuleBasedStateMachine]:
    """A machine whose environment may break its safety; checks the monitor names the break."""
    st_ = load_strategy(strategy, spec, "assumption_breaking_machine")
    cs = CompiledSpec.of(spec)
    env = [v.name for v in spec.env_vars]
    all_env = [dict(zip(env, vals, strict=True))
               for vals in itertools.product(*(v.values for v in spec.env_vars))]
    roots = [n for n in st_.initial if cs.first_broken("env_init", st_.states[n], None) is None]
    env_safety = spec.of_kind("env_safety")

    class BreakingMachine(RuleBasedStateMachine):
        @initialize(data=st.data())
        def start(self, data: st.DataObject) -> None:
            self.node: Any = data.draw(st.sampled_from(roots), label="initial node")
            self.state: dict[str, Any] = dict(st_.states[self.node])
            self.time = 0.0
            self.k = 0
            self.expected: tuple[str, int, float] | None = None
            self.monitor = Monitor(spec)
            self.got = self.monitor.step(self.state, self.time)

        @precondition(lambda self: hasattr(self, "monitor"))
        @rule(data=st.data(), dt=st.floats(0.0, 2.0, allow_nan=False))
        def move(self, data: st.DataObject, dt: float) -> None:
            e = data.draw(st.sampled_from(all_env), label="env move (maybe breaking)")
            # the reference evaluator, not the monitor's compiled clauses: an independent answer
            broken = [c.label for c in env_safety if not evaluate(c.formula, self.state, e)]
            answers = [] if self.node is None else [
                m for m in st_.succ[self.node] if all(st_.states[m][k] == e[k] for k in env)]
            if broken and self.expected is None:
                self.expected = (broken[0], self.k + 1, self.time + dt)
            if answers and not broken:
                self.node = answers[0]
                nxt = dict(st_.states[self.node])
            else:
                self.node = None  # off the strategy: the system's values stay as they were
                nxt = {**self.state, **e}
            self.state, self.time, self.k = nxt, self.time + dt, self.k + 1
            self.monitor.step(self.state, self.time)

        @invariant()
        def monitor_names_the_first_break(self) -> None:
            if not hasattr(self, "monitor"):
                return
            first = next((v for v in self.monitor.violations if v.kind == "assumption"), None)
            got = None if first is None else (first.clause, first.step, first.time)
            if got != self.expected:
                raise MachineViolation(
                    "monitor", f"expected first assumption violation {self.expected}, got {got}")

    BreakingMachine.__name__ = f"BreakingMachine_{spec.name}"
    return BreakingMachine


def recovery_machine(spec: Spec, table_factory: Any, recovery_factory: Any,
                     response_steps: int = 200,
                     log: list[tuple[str, int, str]] | None = None
                     ) -> type[RuleBasedStateMachine]:
    """A machine that breaks A4 and A5 and recovers (see the module docstring).

    ``table_factory()``: a fresh :class:`gaitopt.sim.strategy.StrategyTable` of ``spec``;
    ``recovery_factory()``: a fresh :class:`gaitopt.sim.recovery.Recovery`; ``response_steps``:
    the lawful steps within which every system goal must recur after a recovery; ``log``:
    every break is appended as ``(clause, step, recovery kind)``.
    """
    from gaitopt.sim.recovery import lawful_move

    M = len(spec.env_vars)
    p1 = spec.clause("P1")
    goals = spec.of_kind("sys_liveness")

    def env_of(state: Mapping[str, Any]) -> dict[str, bool]:
        return {f"l{i}": bool(state[f"l{i}"]) for i in range(M)}

    class RecoveryMachine(RuleBasedStateMachine):
        @initialize()
        def start(self) -> None:
            self.table = table_factory()
            self.recovery = recovery_factory()
            self.node = self.table.initial({f"l{i}": False for i in range(M)})
            self.state = dict(self.table.state(self.node))
            self.breaks: list[tuple[str, int, str]] = []
            self.k = 0

        def _go(self, node: int) -> None:
            nxt = dict(self.table.state(node))
            if not evaluate(p1.formula, self.state, nxt):
                raise MachineViolation("P1", f"step {self.k}: {self.state} -> {nxt}")
            self.node, self.state, self.k = node, nxt, self.k + 1

        def _lawful(self, data: st.DataObject) -> None:
            moves = [dict(self.table.state(m)) for m in self.table.nodes[self.node]["succ"]]
            e = data.draw(st.sampled_from(sorted({tuple(sorted(env_of(m).items()))
                                                  for m in moves})), label="lawful env move")
            self._go(self.table.successors(self.node, dict(e))[0])

        def _break(self, clause: str, env: dict[str, bool], data: st.DataObject) -> None:
            answer = self.table.successors(self.node, env)
            if answer:
                # only a patched strategy answers a breaking move: one the patch made legal
                if not self.breaks or "patch" not in {k for _, _, k in self.breaks}:
                    raise MachineViolation(clause, f"the strategy answers a move breaking "
                                           f"{clause} without having been patched")
                self.breaks.append((clause, self.k, "answered by the patch"))
                if log is not None:
                    log.append(self.breaks[-1])
                self._go(answer[0])
            else:
                out = self.recovery.recover(self.table, self.node, env,
                                            [bool(self.state[f"p{i}"]) for i in range(M)],
                                            self.state.get("t"), clause)
                if out.table is None or out.node is None:
                    raise MachineViolation("recovery", f"no recovery from {clause} at step "
                                           f"{self.k}: {out.attempts}")
                self.breaks.append((clause, self.k, str(out.kind)))
                if log is not None:
                    log.append(self.breaks[-1])
                self.table = out.table
                self._go(out.node)
            seen = {c.label for c in goals if evaluate(c.formula, self.state, None)}
            for _ in range(response_steps):
                if len(seen) == len(goals):
                    return
                self._lawful(data)
                seen |= {c.label for c in goals if evaluate(c.formula, self.state, None)}
            if len(seen) < len(goals):
                missing = sorted({c.label for c in goals} - seen)
                raise MachineViolation(missing[0], f"goals {missing} not reached within "
                                       f"{response_steps} steps of the recovery from {clause}")

        @precondition(lambda self: hasattr(self, "table"))
        @rule(data=st.data())
        def lawful(self, data: st.DataObject) -> None:
            self._lawful(data)

        @precondition(lambda self: hasattr(self, "table") and any(
            self.state[f"l{i}"] for i in range(M)) and sum(
            bool(self.state[f"l{i}"]) for i in range(M)) + 1 < M and any(
            self.state[f"p{i}"] and not self.state[f"l{i}"] for i in range(M)))
        @rule(data=st.data())
        def break_a4(self, data: st.DataObject) -> None:
            """A new limit on a finger in contact during a gait."""
            free = [i for i in range(M) if self.state[f"p{i}"] and not self.state[f"l{i}"]]
            f = data.draw(st.sampled_from(free), label="A4: finger newly limited")
            self._break("A4", dict(lawful_move(spec, self.state), **{f"l{f}": True}), data)

        @precondition(lambda self: hasattr(self, "table") and bool(self.state.get("flag")))
        @rule(data=st.data())
        def break_a5(self, data: st.DataObject) -> None:
            """A limit on a grasping finger right after a gait."""
            on = [i for i in range(M) if self.state[f"p{i}"]]
            f = data.draw(st.sampled_from(on), label="A5: finger limited after the gait")
            self._break("A5", dict(lawful_move(spec, self.state), **{f"l{f}": True}), data)

    RecoveryMachine.__name__ = f"RecoveryMachine_{spec.name}"
    return RecoveryMachine


def run_machine(machine: type[RuleBasedStateMachine], max_examples: int = 50,
                steps: int = 50, seed: int | None = 0) -> MachineViolation | None:
    """Run ``machine`` as a test; return the :class:`MachineViolation` it finds, or None.

    ``seed`` is not None: derandomized exploration (the same result for the same arguments);
    ``None``: hypothesis's own randomness. No example database, no shrinking.
    """
    # no shrinking: the verdict is what is wanted here, not a minimal example
    cfg = settings(max_examples=max_examples, stateful_step_count=steps, deadline=None,
                   database=None, derandomize=seed is not None, print_blob=False,
                   phases=[Phase.generate], suppress_health_check=list(HealthCheck))
    try:
        run_state_machine_as_test(machine, settings=cfg)
    except MachineViolation as exc:
        return exc
    return None
