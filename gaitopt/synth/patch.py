"""Recovery on the synthesis side: specs rebuilt around a broken assumption, and local patching.

When the environment makes a move its assumptions forbid (the paper's Gait Planner 2 failure:
a limit right after a gait, A5), the strategy has no answer. Three synthesis-side remedies:

* :func:`from_state_spec`: the same spec with the measured state as its initial condition
  (re-synthesis from where the system is);
* :func:`relax_spec` and :func:`patch_strategy`: the game graph gains the environment moves that
  happened (each broken ``env_safety`` clause ``c`` becomes ``c | (state = s & next(env) = e')``)
  and the strategy is repaired *locally* around the states that now lack an answer, following
  Livingston, Prabhakar, Jose and Murray, "Patching task-level robot controllers based on a
  local mu-calculus formula" (ICRA 2013), as gr1c's ``patch_localfixpoint`` does;
* :func:`weaken_spec`: the clause that keeps breaking is dropped and replaced by an environment
  liveness ("limits clear eventually", ``GF !l_some``); :func:`weaken` reports whether the
  weakened spec is realizable and, if not, a minimal core.

The patch (per goal mode ``j``, i.e. the strategy nodes pursuing system goal ``j``):

1. ``N``, the neighbourhood: every state whose integer variables are within ``radius`` of the
   broken state's (cyclically over the variable's domain, since the planners' sector ``t``
   wraps); booleans are free. In the planners that is the sectors next to the one where the
   break happened, the analogue of the workspace cells next to a changed one in the paper.
2. ``U_j``: the nodes of mode ``j`` whose state lost an answer (the affected nodes). The reach
   annotation ``rgrad`` of a node is the least ring ``r`` of the original solution's ``Y_j``
   holding its state (along a strategy edge of mode ``j`` it never grows).
3. ``R_j``, the nodes the patch replaces, and ``Entry_j``, where plays enter them: by default
   ``R_j = Entry_j = U_j``; with ``replace="neighbourhood"`` (gr1c's choice) ``R_j`` is every
   node of mode ``j`` in ``N`` that is not an Exit, and ``Entry_j`` those of them entered from
   outside ``R_j`` (or initial), with ``U_j``. ``Exit_j``: the nodes of mode ``j`` in ``N``
   with ``rgrad`` below the least ``rgrad`` of ``Entry_j``.
4. The local mu-calculus formula: the attractor of the Exit states inside ``N`` in the relaxed
   game, ``mu Y. T | OR_i nu X. (N & cpre(Y)) | (N & !J_e^i & cpre(X))``. Every Entry state must
   lie in it, else the patch fails (:class:`PatchFailure`) and the caller escalates.
5. A local strategy is extracted from the Entry states (moves into lower rings, or staying in
   ``X_i`` while the environment withholds its liveness ``i``); a move into ``T`` links to the
   Exit node of that state. Edges into ``R_j`` are redirected to the local node of the same
   state, ``R_j`` is dropped. An Exit node's ``rgrad`` is below every replaced node's and does
   not grow along the original edges, so a play never returns from an Exit node into the
   patch: goal ``j`` is still reached (the paper's argument).

:func:`nodes_changed` counts how much a strategy changed: nodes whose (state, goal mode,
successor states and modes) appear in one strategy and not in the other; the same count is
taken for a patch and for a full re-synthesis of the relaxed spec.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from gaitopt.errors import GaitoptError, InputError
from gaitopt.spec.model import (
    And,
    Clause,
    Cmp,
    Const,
    Expr,
    Not,
    Or,
    Ref,
    SourceLoc,
    Spec,
    Var,
    conj,
    disj,
    evaluate,
)
from gaitopt.synth.backend import Node
from gaitopt.synth.encode import Encoding
from gaitopt.synth.solver import Game, Solution
from gaitopt.synth.strategy import Strategy, StrategyNode, renumber

Value = bool | int

#: the environment liveness that replaces a weakened assumption: "limits clear eventually"
LIMITS_CLEAR = "GF !l_some"


class PatchFailure(GaitoptError):
    """The local game around the broken transitions has no solution (an Entry state outside
    the local attractor): the caller escalates (a larger radius, re-synthesis, weakening)."""


# ---------------------------------------------------------------------------- specs


def _eq(v: Var, value: Value, nxt: bool = False) -> Expr:
    return Cmp("=", Ref(v.name, nxt), Const(bool(value) if v.kind == "bool" else int(value)))


def _state_is(vars_: Sequence[Var], state: Mapping[str, Any], nxt: bool = False) -> Expr:
    return conj(_eq(v, state[v.name], nxt) for v in vars_)


def broken_env_clauses(spec: Spec, state: Mapping[str, Any],
                       env_next: Mapping[str, Any]) -> list[str]:
    """Labels of the ``env_safety`` clauses that the move ``state -> env_next`` breaks."""
    cur = {v.name: state[v.name] for v in spec.vars}
    nxt = {v.name: env_next[v.name] for v in spec.env_vars}
    return [c.label for c in spec.of_kind("env_safety") if not evaluate(c.formula, cur, nxt)]


def relax_spec(spec: Spec, changes: Sequence[tuple[Mapping[str, Any], Mapping[str, Any]]]
               ) -> tuple[Spec, list[str]]:
    """``spec`` whose environment may also make each move ``(state, env_next)`` of
    ``changes``: every ``env_safety`` clause the move breaks becomes ``clause | (state = s &
    next(env) = e')``, keeping its label (the monitors still name it elsewhere). Returns the
    relaxed spec and the labels relaxed (file order). ``state`` is a full valuation,
    ``env_next`` the environment's next values."""
    extra: dict[str, list[Expr]] = {}
    for state, env_next in changes:
        for name in [v.name for v in spec.vars]:
            if name not in state:
                raise InputError("state", dict(state), f"missing {name}", "relax_spec")
        for label in broken_env_clauses(spec, state, env_next):
            extra.setdefault(label, []).append(
                And((_state_is(spec.vars, state), _state_is(spec.env_vars, env_next, True))))
    clauses = []
    for c in spec.clauses:
        if c.kind == "env_safety" and c.label in extra:
            c = Clause(c.label, c.kind, Or((c.formula, disj(extra[c.label]))), c.loc,
                       f"{c.note} (relaxed at {len(extra[c.label])} broken move(s))".strip(),
                       c.text)
        clauses.append(c)
    return spec.with_clauses(clauses), [c.label for c in spec.clauses if c.label in extra
                                        and c.kind == "env_safety"]


def from_state_spec(spec: Spec, state: Mapping[str, Any],
                    sys_free: Sequence[str] = (), first_goal: int = 0) -> Spec:
    """``spec`` with the measured ``state`` as its initial condition: the ``env_init`` clauses
    become ``I_env: env = state`` and the ``sys_init`` clauses ``I_sys: sys = state`` over every
    system variable in ``state`` and not in ``sys_free`` (those the system may choose). The
    system goals are rotated so that goal ``first_goal`` (file order) comes first: a strategy
    starts with goal counter 0, and this one goes on with the goal the run was pursuing."""
    loc = SourceLoc(spec.file, 0, 0)
    env = _state_is(spec.env_vars, state)
    sys_vars = [v for v in spec.sys_vars if v.name in state and v.name not in sys_free]
    clauses = [Clause("I_env", "env_init", env, loc, "the measured state"),
               Clause("I_sys", "sys_init", _state_is(sys_vars, state), loc,
                      "the measured state")]
    rest = [c for c in spec.clauses if c.kind not in ("env_init", "sys_init")]
    goals = [c for c in rest if c.kind == "sys_liveness"]
    if goals:
        k = first_goal % len(goals)
        goals = goals[k:] + goals[:k]
    clauses += [c for c in rest if c.kind != "sys_liveness"] + goals
    return spec.with_clauses(clauses)


def weaken_spec(spec: Spec, label: str, liveness: Expr | None = None) -> Spec:
    """``spec`` without the assumption ``label``, with the environment liveness ``W_label``
    (``liveness``, default ``GF !l_some``: limits clear eventually) instead."""
    try:
        c = spec.clause(label)
    except KeyError:
        raise InputError("clause", label, f"not a clause of {spec.name}", "weaken_spec") from None
    if c.kind not in ("env_safety", "env_init", "env_liveness"):
        raise InputError("clause", label, f"is a {c.kind} clause, not an assumption",
                         "weaken_spec")
    if liveness is None:
        limits = [Ref(v.name) for v in spec.env_vars if v.kind == "bool"]
        liveness = Not(disj(limits))
    w = Clause(f"W_{label}", "env_liveness", liveness, c.loc,
               f"replaces {label}: {LIMITS_CLEAR} (limits clear eventually)")
    clauses = [x for x in spec.clauses if x.label != label]
    return spec.with_clauses([*clauses, w])


@dataclass
class WeakenResult:
    """:func:`weaken`: the weakened ``spec``, its verdict, the strategy (realizable) or the
    minimal core labels (unrealizable), ``trapped``: the strategy's nodes from which the
    *system* keeps the new environment liveness false for ever (:func:`liveness_trap`; a
    realizable weakening with ``trapped > 0`` is won vacuously), and the wall time (s)."""

    spec: Spec
    label: str
    realizable: bool
    strategy: Strategy | None
    core: list[str] | None
    seconds: float
    trapped: int = 0

    @property
    def vacuous(self) -> bool:
        """Realizable only because the system can falsify the environment's liveness."""
        return self.realizable and self.trapped > 0


def liveness_trap(strategy: Strategy, spec: Spec) -> int:
    """Reachable nodes of ``strategy`` from which every play, whatever the environment does
    (the strategy answers every allowed move), avoids some ``env_liveness`` set of ``spec``
    for ever: the greatest set of nodes outside that set closed under successors. Such a
    strategy wins by making the environment break its liveness (e.g. ``GF !l_some`` against
    A1: a limited finger kept on stays limited), not by reaching its goals."""
    byid = {n.id: n for n in strategy.nodes}
    names = strategy.env + strategy.sys
    worst = 0
    for c in spec.of_kind("env_liveness"):
        bad = {n.id for n in strategy.nodes
               if not evaluate(c.formula, {v: n.state[v] for v in names}, None)}
        while True:
            keep = {k for k in bad if all(s in bad for s in byid[k].succ)}
            if keep == bad:
                break
            bad = keep
        worst = max(worst, len(bad))
    return worst


def weaken(spec: Spec, label: str, state: Mapping[str, Any] | None = None,
           sys_free: Sequence[str] = (), first_goal: int = 0) -> WeakenResult:
    """Weaken assumption ``label`` (:func:`weaken_spec`), from ``state`` if given
    (:func:`from_state_spec`, goals rotated to ``first_goal``), and synthesize: a strategy,
    or a minimal core."""
    from gaitopt.synth.api import synthesize

    t0 = time.perf_counter()
    w = weaken_spec(spec, label)
    if state is not None:
        w = from_state_spec(w, state, sys_free, first_goal)
    res = synthesize(w, counterstrategy=False, core=True)
    core = None if res.core is None else [c.label for c in res.core]
    trapped = 0 if res.strategy is None else liveness_trap(res.strategy, w)
    return WeakenResult(w, label, res.realizable, res.strategy, core,
                        time.perf_counter() - t0, trapped)


# ---------------------------------------------------------------------------- patching


@dataclass
class PatchResult:
    """:func:`patch_strategy`: the patched ``strategy`` (for ``spec``, the relaxed spec),
    how many nodes were affected, replaced and added, :func:`nodes_changed` against the
    original, the neighbourhood radius and size (states), and the wall time (s)."""

    strategy: Strategy
    spec: Spec
    affected: int
    replaced: int
    added: int
    nodes_changed: int
    radius: int
    neighbourhood_states: int
    seconds: float
    modes: list[int] = field(default_factory=list)


def _holds(enc: Encoding, u: Node, state: Mapping[str, Any]) -> bool:
    return enc.backend.bdd.let(enc.assignment(dict(state)), u) == enc.backend.bdd.true


def _state_bdd(enc: Encoding, state: Mapping[str, Any]) -> Node:
    return enc.backend.bdd.cube(enc.assignment(dict(state)))


def neighbourhood(enc: Encoding, states: Sequence[Mapping[str, Any]], radius: int) -> Node:
    """The states whose integer variables are each within ``radius`` (cyclic over the domain)
    of one of ``states``; booleans free."""
    bdd = enc.backend.bdd
    out = bdd.false
    for s in states:
        u = enc.dom
        for v in enc.spec.vars:
            if v.kind != "int":
                continue
            span = v.hi - v.lo + 1
            w = bdd.false
            for val in range(v.lo, v.hi + 1):
                d = abs(val - int(s[v.name]))
                if min(d, span - d) <= radius:
                    w |= enc.value_cube(v, val)
            u &= w
        out |= u
    return out


def _count(enc: Encoding, u: Node) -> int:
    return sum(1 for _ in enc.backend.pick_iter(u, enc.env_cur + enc.sys_cur))


def _rgrad(base_enc: Encoding, sol: Solution, state: Mapping[str, Any], j: int) -> int:
    if sol.rings is None:  # (the caller checks it)
        raise InputError("base_sol", "no rings", "needs a fully solved game", "patch_strategy")
    Ys = sol.rings[j][0]
    for r, Y in enumerate(Ys):
        if _holds(base_enc, Y, state):
            return r
    return len(Ys)  # outside Y_j (a node of another game): never an Exit


def patch_strategy(strategy: Strategy, base_game: Game, base_sol: Solution, relaxed: Spec,
                   changes: Sequence[tuple[Mapping[str, Any], Mapping[str, Any]]],
                   radius: int = 1, max_radius: int | None = None, backend: str = "cudd",
                   replace: str = "affected", reuse_candidates: int = 64) -> PatchResult:
    """Patch ``strategy`` (extracted from ``base_sol`` of ``base_game``, *unminimized*, so
    that each node's ``goal`` is its goal mode) for the ``relaxed`` spec (:func:`relax_spec`
    of the same ``changes``): see the module docstring. The neighbourhood grows from
    ``radius`` to ``max_radius`` (default: ``radius``) until the local game is solved; raises
    :class:`PatchFailure` when it is not solved at ``max_radius``. ``replace``: which nodes
    of an affected goal mode the local strategy replaces: ``"affected"`` (default) only the
    affected ones, ``"neighbourhood"`` every node of the mode in ``N`` that is not an Exit
    (gr1c's choice; more nodes change)."""
    t0 = time.perf_counter()
    if base_sol.rings is None:
        raise InputError("base_sol", "no rings", "needs a realizable, fully solved game",
                         "patch_strategy")
    top = radius if max_radius is None else max_radius
    if replace not in ("affected", "neighbourhood"):
        raise InputError("replace", replace, "valid: affected, neighbourhood", "patch_strategy")
    if not isinstance(radius, int) or radius < 0 or not isinstance(top, int) or top < radius:
        raise InputError("radius", (radius, max_radius),
                         "must be integers 0 <= radius <= max_radius", "patch_strategy")
    enc = Encoding.build(relaxed, backend)
    game = Game.from_encoding(enc)
    err: PatchFailure | None = None
    for r in range(radius, top + 1):
        try:
            res = _patch(strategy, base_game, base_sol, relaxed, changes, r, enc, game,
                         replace, reuse_candidates)
        except PatchFailure as exc:
            err = exc
            continue
        res.seconds = time.perf_counter() - t0
        return res
    raise err if err is not None else PatchFailure("patch_strategy: no radius tried")


def _patch(strategy: Strategy, base_game: Game, base_sol: Solution, relaxed: Spec,
           changes: Sequence[tuple[Mapping[str, Any], Mapping[str, Any]]], radius: int,
           enc: Encoding, game: Game, replace: str, reuse_candidates: int) -> PatchResult:
    t0 = time.perf_counter()
    bdd = enc.backend.bdd
    names = [v.name for v in relaxed.vars]
    evars, svars = relaxed.env_vars, relaxed.sys_vars

    def key(state: Mapping[str, Any]) -> tuple[Value, ...]:
        return tuple(state[n] for n in names)

    broken = {key(s) for s, _ in changes}
    N = neighbourhood(enc, [s for s, _ in changes], radius)
    nodes: dict[int, StrategyNode] = {n.id: StrategyNode(n.id, dict(n.state), n.goal, n.initial,
                                                          list(n.succ)) for n in strategy.nodes}
    in_N = {nid: _holds(enc, N, n.state) for nid, n in nodes.items()}
    affected = [nid for nid, n in nodes.items() if key(n.state) in broken]
    if not affected:
        raise PatchFailure("patch_strategy: no strategy node carries a broken state")
    modes = sorted({nodes[nid].goal for nid in affected})
    ngoals = len(base_game.J_s)
    next_id = max(nodes) + 1
    replaced_total = added_total = 0
    notJe = [enc.dom & ~J for J in game.J_e]
    for j in modes:
        if not 0 <= j < ngoals:  # (a strategy of another game)
            raise InputError("strategy", j, "goal mode outside the game's goals",
                             "patch_strategy")
        U = [nid for nid in affected if nid in nodes and nodes[nid].goal == j]
        rg = {nid: _rgrad(base_game.enc, base_sol, n.state, j)
              for nid, n in nodes.items() if n.goal == j and in_N[nid]}
        preds: dict[int, set[int]] = {nid: set() for nid in nodes}
        for nid, n in nodes.items():
            for s in n.succ:
                preds[s].add(nid)
        inside = set(rg)
        if replace == "neighbourhood":
            entry = {nid for nid in inside
                     if nodes[nid].initial or any(p not in inside for p in preds[nid])} | set(U)
        else:
            entry = set(U)
        low = min(rg[nid] for nid in entry)
        exits = {nid for nid in inside if rg[nid] < low}
        R = inside - exits if replace == "neighbourhood" else set(U)
        entry &= R
        T = bdd.false
        exit_of: dict[tuple[Value, ...], int] = {}
        for nid in exits:
            T |= _state_bdd(enc, nodes[nid].state)
            exit_of[key(nodes[nid].state)] = nid
        # the local mu-calculus formula: attractor of T inside N (with the env's liveness)
        Ys: list[Node] = []
        Xs: list[list[Node]] = []
        Y = bdd.false
        while True:
            start = T | (N & game.cpre(Y))
            Y_new = start
            Xr: list[Node] = []
            for nJ in notJe:
                if nJ == bdd.false:
                    Xr.append(start)
                    continue
                X = N
                while True:
                    X_new = start | (N & nJ & game.cpre(X))
                    if X_new == X:
                        break
                    X = X_new
                Xr.append(X)
                Y_new = Y_new | X
            Ys.append(Y_new)
            Xs.append(Xr)
            if Y_new == Y:
                break
            Y = Y_new
        missing = [nid for nid in entry if not _holds(enc, Y, nodes[nid].state)]
        if missing:
            raise PatchFailure(
                f"patch_strategy: {len(missing)} entry state(s) of goal mode {j} lie outside "
                f"the local attractor (radius {radius}); e.g. {nodes[missing[0]].state}")
        # local strategy from the Entry states
        local: dict[tuple[Value, ...], int] = {}
        queue: deque[int] = deque()

        def add_local(state: dict[str, Value], initial: bool,
                      local: dict[tuple[Value, ...], int] = local,
                      queue: deque[int] = queue, j: int = j) -> int:
            nonlocal next_id
            k = key(state)
            if k in local:
                nid = local[k]
                nodes[nid].initial = nodes[nid].initial or initial
                return nid
            nid = next_id
            next_id += 1
            nodes[nid] = StrategyNode(nid, dict(state), j, initial, [])
            local[k] = nid
            queue.append(nid)
            return nid

        for nid in sorted(entry):
            add_local(nodes[nid].state, nodes[nid].initial)
        Tp = enc.prime(T)
        primed = [enc.prime(y) for y in Ys]
        primed_x = [[enc.prime(x) for x in row] for row in Xs]
        while queue:
            nid = queue.popleft()
            cur = nodes[nid].state
            bits = enc.assignment(cur)
            r = next(k for k, y in enumerate(Ys) if _holds(enc, y, cur))
            tgts = [primed[r - 1] | Tp] if r >= 1 else [Tp]
            for i, X in enumerate(Xs[r]):
                if _holds(enc, X, cur) and not _holds(enc, game.J_e[i], cur):
                    tgts.append(primed_x[r][i])
                    break
            rho_s = bdd.let(bits, game.rho_s)
            moves = bdd.let(bits, game.rho_e)
            stay = bdd.cube(enc.assignment(cur, svars, nxt=True))
            succ: list[int] = []
            for e1 in enc.backend.pick_iter(moves, enc.env_next):
                evals = enc.decode(e1, evars, True)
                chosen = None
                for tgt in tgts:
                    c = bdd.let(e1, rho_s & tgt)
                    if c == bdd.false:
                        continue
                    first = fallback = None
                    for n_c, cand in enumerate(enc.backend.pick_iter(c, enc.sys_next)):
                        vals = evals | enc.decode(cand, svars, True)
                        if first is None:
                            first = vals
                        if key(vals) in exit_of:
                            chosen = vals
                            break
                        if fallback is None and key(vals) in local:
                            fallback = vals
                        if n_c >= reuse_candidates:
                            break
                    if chosen is None:
                        kept = enc.backend.pick(c & stay, enc.sys_next)
                        chosen = fallback or (evals | enc.decode(kept, svars, True)
                                              if kept is not None else first)
                    break
                if chosen is None:
                    raise PatchFailure(f"patch_strategy: no answer to {evals} from {cur} "
                                       "inside the local attractor (bug)")
                k = key(chosen)
                succ.append(exit_of[k] if k in exit_of else add_local(chosen, False))
            nodes[nid].succ = sorted(set(succ))
        # splice: edges into R go to the local node of the same state; R is dropped
        for nid, n in nodes.items():
            if nid in R:
                continue
            n.succ = sorted({local.get(key(nodes[s].state), s) if s in R else s
                             for s in n.succ})
        for nid in R:
            del nodes[nid]
        for nid in local.values():
            in_N[nid] = True
        replaced_total += len(R)
        added_total += len(local)
    patched = renumber(Strategy(strategy.spec, dict(strategy.params), list(strategy.env),
                                list(strategy.sys), list(nodes.values())))
    return PatchResult(patched, relaxed, len(affected), replaced_total, added_total,
                       nodes_changed(strategy, patched), radius, _count(enc, N),
                       time.perf_counter() - t0, modes)


def nodes_changed(old: Strategy, new: Strategy) -> int:
    """Nodes whose behaviour differs between ``old`` and ``new``: a node's behaviour is its
    state, goal mode and the (state, goal mode) of each successor; counted are the nodes of
    either strategy whose behaviour the other has not."""

    def keys(s: Strategy) -> set[Any]:
        byid = {n.id: n for n in s.nodes}
        names = s.env + s.sys

        def sk(n: StrategyNode) -> tuple[Any, ...]:
            return (tuple(n.state[v] for v in names), n.goal)

        return {(sk(n), tuple(sorted(sk(byid[k]) for k in n.succ))) for n in s.nodes}

    a, b = keys(old), keys(new)
    return len(a - b) + len(b - a)
