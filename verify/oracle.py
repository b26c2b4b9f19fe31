"""An independent second verdict on a strategy, by a different algorithm than :mod:`.checker`.

The mutation score needs ground truth: a mutant that still satisfies the spec is *equivalent*
and must not count as missed. Deciding that with the checker itself would make the score
circular, so this module decides it another way:

* the reachable play graph is built by its own enumeration of environment valuations (every
  assignment of the environment domains, filtered by the conjunction of all ``env_safety``
  formulas, rather than the checker's clause-by-clause filter) and its own successor lookup;
* safety is the conjunction of all ``sys_safety`` formulas on each reachable transition;
* liveness is decided by the Emerson-Lei *fixpoint* (no strongly connected components): for
  each system goal ``g`` with goal-free set ``B`` and environment liveness sets ``J_1..J_n``,

      EG_fair B  =  nu Z. B & AND_j EX E[ B U (Z & J_j & B) ]

  (with no ``J`` it is ``nu Z. B & EX Z``); the strategy refutes ``GF g`` iff a reachable node
  lies in it.

It shares no code with :mod:`.checker` beyond input validation (:func:`.checker.load_strategy`).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from typing import Any

from gaitopt.spec.model import Spec, conj, evaluate

from .checker import NodeId, load_strategy

__all__ = ["oracle_verdict"]


def oracle_verdict(strategy: Mapping[str, Any], spec: Spec) -> tuple[bool, str]:
    """``(ok, reason)``: whether ``strategy`` satisfies ``spec``; ``reason`` is the first failed
    part (``"init"``, ``"unanswered"``, ``"safety"``, ``"liveness:<label>"``) or ``"ok"``."""
    st = load_strategy(strategy, spec, "oracle")
    env_names = [v.name for v in spec.env_vars]
    env_domain = [dict(zip(env_names, vals, strict=True))
                  for vals in itertools.product(*(v.values for v in spec.env_vars))]
    theta_e = conj(c.formula for c in spec.of_kind("env_init"))
    theta_s = conj(c.formula for c in spec.of_kind("sys_init"))
    rho_e = conj(c.formula for c in spec.of_kind("env_safety"))
    rho_s = conj(c.formula for c in spec.of_kind("sys_safety"))

    def env_of(state: Mapping[str, Any]) -> tuple[Any, ...]:
        return tuple(state[n] for n in env_names)

    # init: each allowed env valuation has an initial node; allowed initial nodes satisfy sys init
    roots = [n for n in st.initial if evaluate(theta_e, st.states[n])]
    if not all(evaluate(theta_s, st.states[n]) for n in roots):
        return False, "init"
    starts = {env_of(st.states[n]) for n in roots}
    for e in env_domain:
        if evaluate(theta_e, e) and env_of(e) not in starts:
            return False, "init"

    # reachable play graph
    succ: dict[NodeId, set[NodeId]] = {}
    todo = list(dict.fromkeys(roots))
    seen = set(todo)
    while todo:
        n = todo.pop()
        cur = st.states[n]
        succ[n] = set()
        for e in env_domain:
            if not evaluate(rho_e, cur, e):
                continue
            answers = [m for m in set(st.succ[n]) if env_of(st.states[m]) == env_of(e)]
            if len(answers) != 1:
                return False, "unanswered"
            m = answers[0]
            if not evaluate(rho_s, cur, st.states[m]):
                return False, "safety"
            succ[n].add(m)
            if m not in seen:
                seen.add(m)
                todo.append(m)

    nodes = set(succ)

    def ex(target: set[NodeId]) -> set[NodeId]:
        return {n for n in nodes if succ[n] & target}

    def eu(hold: set[NodeId], target: set[NodeId]) -> set[NodeId]:
        y = set(target)
        while True:
            y2 = y | (hold & ex(y))
            if y2 == y:
                return y
            y = y2

    fair = [{n for n in nodes if evaluate(c.formula, st.states[n])}
            for c in spec.of_kind("env_liveness")]
    for goal in spec.of_kind("sys_liveness"):
        b = {n for n in nodes if not evaluate(goal.formula, st.states[n])}
        z = set(b)
        while True:
            if fair:
                z2 = set(b)
                for j in fair:
                    z2 &= ex(eu(b, z & j & b))
            else:
                z2 = b & ex(z)
            if z2 == z:
                break
            z = z2
        if z:
            return False, f"liveness:{goal.label}"
    return True, "ok"
