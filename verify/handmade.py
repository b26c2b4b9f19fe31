"""Hand-built reference specs and strategies, independent of the parser and the synthesizer.

The harness must be testable without trusting the code it checks, so this module writes the
paper's clauses (Section IV-A) directly as :mod:`gaitopt.spec.model` trees, and builds strategies
from hand-written *policies* (the Figure 3 behaviour: a limit brings the auxiliary finger down,
the limited finger is lifted, manipulation resumes) by exploring every environment move the
assumptions allow. They are test fixtures and a cross-check, not the project's specs (those are
``specs/*.gr1``, issue 3). Where the printed clauses are ambiguous this module reads them as
follows (the spec files may decide otherwise; the checker does not care):

* minimal grasps are the finger *pairs* in contact (``min_ij = p_i & p_j``, every two-finger
  antipodal grasp is minimal, the three-finger grasp is their superposition), so P1 is
  "next, some pair is in contact" and P2 "after a superposition, one of its pairs remains";
* P3 (which minimal grasps exist) is that definition, so it is not a separate clause here;
* ``P4`` (ours): a finger is never placed while another is lifted in the same step, so a grasp
  switch passes through the superposition, as Figure 3 does;
* the sector ``t`` (planners) is a system integer ``0..N-1``; GP1 shifts it modulo ``N``.

Every clause keeps its paper label (A1-A5, P1-P3, GP1-GP8, goal labels ``G_free``, ``G_t3``,
``G_t1``).
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Callable, Hashable, Mapping
from typing import Any

from gaitopt.errors import InputError
from gaitopt.spec.model import (
    Arith,
    Clause,
    Cmp,
    Const,
    Expr,
    Implies,
    Not,
    Ref,
    Spec,
    Var,
    conj,
    disj,
)

from .checker import CompiledSpec

__all__ = [
    "controller_policy",
    "controller_spec",
    "figure3_strategy",
    "planner_spec",
    "planner_strategy",
    "strategy_from_policy",
]

State = dict[str, bool | int]
#: policy(state, memory, env_next) -> (sys_next, memory_next)
Policy = Callable[[Mapping[str, Any], Hashable, Mapping[str, Any]], tuple[State, Hashable]]


def _r(name: str, nxt: bool = False) -> Ref:
    return Ref(name, nxt)


def _l_some(M: int, nxt: bool = False) -> Expr:
    return disj(_r(f"l{i}", nxt) for i in range(M))


def _check_mn(M: int, N: int | None = None) -> None:
    if isinstance(M, bool) or not isinstance(M, int) or M < 3:
        raise InputError("M", M, "needs an int >= 3 (fingers)", "gaitopt_verify.handmade")
    if N is not None and (isinstance(N, bool) or not isinstance(N, int) or N < 5):
        raise InputError("N", N, "needs an int >= 5 (sectors; t = 4 must exist)",
                         "gaitopt_verify.handmade")


def _controller_vars(M: int) -> list[Var]:
    return [Var(f"l{i}", "env") for i in range(M)] + [Var(f"p{i}", "sys") for i in range(M)]


def _controller_clauses(M: int, goal: bool = True) -> list[Clause]:
    fingers = range(M)
    pairs = list(itertools.combinations(fingers, 2))

    def pair(i: int, j: int, nxt: bool = False) -> Expr:
        return conj([_r(f"p{i}", nxt), _r(f"p{j}", nxt)])

    cl = [
        Clause("init_env", "env_init", Not(_l_some(M))),
        Clause("init_sys", "sys_init", conj(
            [_r("p0"), _r("p1"), *(Not(_r(f"p{i}")) for i in range(2, M))])),
        Clause("A1", "env_safety", conj(
            Implies(conj([_r(f"p{i}"), _r(f"l{i}")]), _r(f"l{i}", True)) for i in fingers)),
        Clause("A2", "env_safety", conj(
            Implies(Not(_r(f"p{i}")), Not(_r(f"l{i}", True))) for i in fingers)),
        Clause("A3", "env_safety", Not(conj(_r(f"l{i}", True) for i in fingers))),
        Clause("A4", "env_safety", conj(
            Implies(conj([_l_some(M), Not(_r(f"l{i}"))]), Not(_r(f"l{i}", True)))
            for i in fingers)),
        Clause("P1", "sys_safety", disj(pair(i, j, True) for i, j in pairs)),
        # P2: the pairs true now, if more than one, keep one of them next
        Clause("P2", "sys_safety", conj(
            Implies(conj(_r(f"p{i}") for i in sub),
                    disj(pair(i, j, True) for i, j in itertools.combinations(sub, 2)))
            for sub in (s for k in range(3, M + 1) for s in itertools.combinations(fingers, k)))),
        Clause("P4", "sys_safety", conj(
            Not(conj([Not(_r(f"p{i}")), _r(f"p{i}", True), _r(f"p{j}"), Not(_r(f"p{j}", True))]))
            for i in fingers for j in fingers if i != j)),
    ]
    if goal:
        cl.append(Clause("G_free", "sys_liveness", Not(_l_some(M))))
    return cl


def controller_spec(M: int = 3) -> Spec:
    """The Gait Controller (A1-A4, P1-P4, goal ``GF !l_some``) for ``M`` fingers, hand-built."""
    _check_mn(M)
    return Spec("gait_controller", tuple(_controller_vars(M)), tuple(_controller_clauses(M)),
                {"M": M}, "gaitopt_verify.handmade")


def planner_spec(which: int = 1, M: int = 3, N: int = 8) -> Spec:
    """Gait Planner 1 (goal ``GF t=3``) or 2 (GP8 ``G !t=4``, goals ``GF t=1``, ``GF t=3``).

    Variables: ``l0..l{M-1}`` (env), ``p0..p{M-1}``, ``tau_r``, ``tau_l``, ``flag`` (sys bool),
    ``t`` (sys int ``0..N-1``).
    """
    _check_mn(M, N)
    if which not in (1, 2):
        raise InputError("which", which, "Gait Planner 1 or 2", "gaitopt_verify.handmade")
    t, tn = _r("t"), _r("t", True)
    tau = disj([_r("tau_r"), _r("tau_l")])
    tau_n = disj([_r("tau_r", True), _r("tau_l", True)])
    ls, ls_n = _l_some(M), _l_some(M, True)
    vs = [*_controller_vars(M), Var("tau_r", "sys"), Var("tau_l", "sys"), Var("flag", "sys"),
          Var("t", "sys", "int", 0, N - 1)]
    cl = _controller_clauses(M, goal=False)
    cl[1] = Clause("init_sys", "sys_init", conj(
        [cl[1].formula, Cmp("=", t, Const(0)), Not(_r("flag"))]))
    cl[6:6] = [Clause("A5", "env_safety", Implies(_r("flag"), Not(ls_n)))]
    cl += [
        Clause("GP1", "sys_safety", conj([
            Implies(conj([_r("tau_r"), Not(ls_n)]),
                    Cmp("=", tn, Arith("%", Arith("+", t, Const(1)), Const(N)))),
            Implies(conj([_r("tau_l"), Not(ls_n)]),
                    Cmp("=", tn, Arith("%", Arith("-", t, Const(1)), Const(N)))),
        ])),
        Clause("GP2", "sys_safety", Implies(conj([tau, ls_n]), Cmp("=", tn, t))),
        Clause("GP3", "sys_safety", Not(conj([ls_n, tau_n]))),
        Clause("GP4", "sys_safety", Implies(Not(tau), Cmp("=", tn, t))),
        Clause("GP5", "sys_safety", Implies(conj([ls, Not(ls_n)]), _r("flag", True))),
        Clause("GP6", "sys_safety", conj([
            Implies(tau, Not(_r("flag", True))),
            Implies(conj([Not(ls), Not(ls_n)]), Not(_r("flag", True))),
        ])),
        Clause("GP7", "sys_safety", Not(conj([tau_n, *(_r(f"p{i}", True) for i in range(M))]))),
    ]
    if which == 2:
        cl.append(Clause("GP8", "sys_safety", Cmp("!=", tn, Const(4))))
        cl.append(Clause("G_t1", "sys_liveness", Cmp("=", t, Const(1))))
    cl.append(Clause("G_t3", "sys_liveness", Cmp("=", t, Const(3))))
    return Spec(f"gait_planner_{which}", tuple(vs), tuple(cl), {"M": M, "N": N},
                "gaitopt_verify.handmade")


# ----------------------------------------------------------------------------- strategies


def strategy_from_policy(
    spec: Spec,
    init: Callable[[Mapping[str, Any]], tuple[State, Hashable]],
    policy: Policy,
    max_nodes: int = 200_000,
) -> dict[str, Any]:
    """Explore a policy against every environment move the assumptions allow.

    ``init(env0) -> (sys0, mem0)`` answers each allowed initial environment valuation;
    ``policy(state, mem, env_next) -> (sys_next, mem_next)`` answers each allowed move. Nodes
    are ``(state, mem)`` pairs; ``mem`` (the policy's memory, e.g. the goal it pursues) is
    written as the node's ``goal``. Returns the strategy JSON dict.
    """
    env_names = [v.name for v in spec.env_vars]
    order = [v.name for v in spec.vars]
    ids: dict[tuple[tuple[Any, ...], Hashable], int] = {}
    nodes: list[dict[str, Any]] = []
    queue: deque[int] = deque()

    def node_for(state: Mapping[str, Any], mem: Hashable, initial: bool = False) -> int:
        key = (tuple(state[n] for n in order), mem)
        if key not in ids:
            if len(nodes) >= max_nodes:
                raise InputError("max_nodes", max_nodes, "policy explores more nodes",
                                 "strategy_from_policy")
            ids[key] = len(nodes)
            nodes.append({"id": len(nodes), "state": {n: state[n] for n in order},
                          "goal": mem, "initial": False, "succ": []})
            queue.append(ids[key])
        nid = ids[key]
        nodes[nid]["initial"] = nodes[nid]["initial"] or initial
        return nid

    cs = CompiledSpec.of(spec)
    for e0 in cs.env_moves(None):
        s0, m0 = init(e0)
        node_for({**e0, **s0}, m0, initial=True)
    while queue:
        nid = queue.popleft()
        cur, mem = nodes[nid]["state"], nodes[nid]["goal"]
        for e in cs.env_moves(cur):
            s, m = policy(cur, mem, e)
            succ = node_for({**e, **s}, m)
            if succ not in nodes[nid]["succ"]:
                nodes[nid]["succ"].append(succ)
    return {"spec": spec.name, "params": dict(spec.params), "env": env_names,
            "sys": [v.name for v in spec.sys_vars], "nodes": nodes}


def controller_policy(M: int) -> Policy:
    """Figure 3's reaction to limits, for ``M`` fingers, as a policy on the ``p`` variables.

    No limit next: keep the grasp. A limit on a finger in contact: if lifting it leaves at least
    two fingers in contact, lift it (the highest-numbered limited one first); otherwise bring
    every finger down (the superposition) first.
    """

    def policy(cur: Mapping[str, Any], mem: Hashable, e: Mapping[str, Any]) -> tuple[State,
                                                                                    Hashable]:
        on = [i for i in range(M) if cur[f"p{i}"]]
        limited = [i for i in on if e[f"l{i}"]]
        p: State = {f"p{i}": bool(cur[f"p{i}"]) for i in range(M)}
        if limited:
            if len(on) - 1 >= 2:
                p[f"p{max(limited)}"] = False
            else:
                p = {f"p{i}": True for i in range(M)}
        return p, mem

    return policy


def _controller_init(M: int) -> Callable[[Mapping[str, Any]], tuple[State, Hashable]]:
    def init(e0: Mapping[str, Any]) -> tuple[State, Hashable]:
        return {f"p{i}": i < 2 for i in range(M)}, 0

    return init


def figure3_strategy(M: int = 3) -> dict[str, Any]:
    """The Gait Controller strategy of Figure 3 (finger rewind), built from its policy."""
    spec = controller_spec(M)
    return strategy_from_policy(spec, _controller_init(M), controller_policy(M))


def planner_strategy(which: int = 1, M: int = 3, N: int = 8) -> dict[str, Any]:
    """A winning strategy for :func:`planner_spec` built from a hand-written policy.

    The memory is the index of the goal sector pursued (``3`` for Planner 1; ``1, 3``
    alternately for Planner 2). The torque points at it, through sectors ``0..3`` only (so
    ``t = 4`` is never entered), and is withheld while a limit or the superposition is on.
    """
    spec = planner_spec(which, M, N)
    goals = [3] if which == 1 else [1, 3]
    finger = controller_policy(M)

    def init(e0: Mapping[str, Any]) -> tuple[State, Hashable]:
        s, _ = _controller_init(M)(e0)
        return {**s, "tau_r": True, "tau_l": False, "flag": False, "t": 0}, 0

    def policy(cur: Mapping[str, Any], mem: Hashable, e: Mapping[str, Any]) -> tuple[State,
                                                                                    Hashable]:
        ls = any(cur[f"l{i}"] for i in range(M))
        ls_n = any(e[f"l{i}"] for i in range(M))
        t = int(cur["t"])
        if cur["tau_r"] and not ls_n:
            t = (t + 1) % N
        elif cur["tau_l"] and not ls_n:
            t = (t - 1) % N
        k = int(mem)  # type: ignore[call-overload]
        if t == goals[k]:
            k = (k + 1) % len(goals)
        p, _ = finger(cur, mem, e)
        hold = ls_n or all(p.values())
        target = goals[k]
        return {**p, "tau_r": not hold and t < target, "tau_l": not hold and t > target,
                "flag": ls and not ls_n, "t": t}, k

    return strategy_from_policy(spec, init, policy)
