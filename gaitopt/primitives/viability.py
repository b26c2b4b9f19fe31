"""Viability kernel of the finger gait: which grasp switches lead to a gait that never stalls.

Why. The myopic Grasp Select (:mod:`gaitopt.primitives.grasp_select`) maximizes the rotation
until the *next* limit; a grasp can be the best for that and leave the hand, at the next
switch, with no force-closure target the free finger can reach (``none_reachable``: the gait
stops). This module decides, once per (hand, object, friction angle, direction), which switch
states admit an infinite gait, and how much rotation the others still allow.

Model (M >= 3 fingers, object centre fixed at ``center``, rotation in ``direction``).

* *Switch state* ``z = (s, x, e_s, u_s, phi)``: finger ``s`` stays, holding the body point
  ``x(u_s)`` (rad) on elbow branch ``e_s`` (+1/-1); finger ``x`` has just been declared limited
  and will be released; an auxiliary finger ``a`` (for M = 3 the third finger; for M > 3 any
  of the ``M - 2`` fingers off the object, ``aux_policy``) is placed now; ``phi`` (rad) is the
  object angle.
* *Cells*: a grid value ``u_k`` stands for the cell ``[u_k, u_k+1)`` (the database interval
  whose target ranges its contact has); the cell's rotation until the limit is the smaller of
  the values at its two ends and it is placeable only if both ends are (conservative: the
  rotation moves by more than a degree per degree of ``u`` near a limit; the cell start alone
  made the kernel promise a 3.5 deg switch that was 0.9 deg in the closed loop, Table II 2.2).
* *Choices at z*: an auxiliary finger ``a`` and a landing point ``(e_a, u_a)`` of ``a``:
  ``u_a`` in the FC target ranges of
  ``u_s`` (:class:`gaitopt.core.database.GraspDatabase` at the true friction angle ``mu_deg``,
  the largest set the executor's friction-margin cascade ever uses), placeable at ``phi``
  (:func:`gaitopt.primitives.common.placement_feasible`: reachable, no WS_LIMIT /
  COLLISION_DETECT, links clear of the object with the selector's clearance), and the stay
  finger not limited at ``phi``.
* *Transition* (deterministic): Manipulate with body-fixed contacts turns the object by
  ``R = min(R_s, R_a)``, the rotation until the first limit of either finger (closed form,
  :func:`gaitopt.primitives.limits.rotation_until_limit`). The executor declares the limit
  early: its Manipulate trajectory is re-sampled in ``n = ceil(R / resample)`` equal steps
  (``gaitopt.sim.prims.RESAMPLE_DEG``) and cut ``early`` rad before its end
  (``gaitopt.sim.api.LIMIT_EARLY_DEG``), so the object stops after exactly
  ``stop(R) = floor((R - early) / h) h``, ``h = R / n`` (:func:`executor_stop`). The finger
  that limits is released next (``a`` if ``R_a <= R_s``): the successor is
  ``(s, a, e_s, u_s, phi + d stop)`` or ``(a, s, e_a, u_a, phi + d stop)``. A switch must turn
  the object by at least ``min_advance`` (so an infinite path is an unbounded rotation, not a
  loop of switches in place).
* *Which auxiliary finger* (M > 3). The strategy, not Grasp Select, names the finger that is
  placed. ``aux_policy="any"`` (the default) lets the kernel choose it: a state is viable if
  *some* off finger has a landing into the kernel, the hand's best case.
  ``aux_policy="all"`` asks it of *every* off finger: a state is viable only if whichever
  finger the strategy places has a landing into the kernel (sound for any strategy).
  ``aux_policy`` a mapping ``{(s, x): (a, ...)}``: the fingers the strategy may place after
  ``x`` limits next to ``s`` (:meth:`gaitopt.sim.strategy.StrategyTable.aux_choices`), each
  of which must have a landing into the kernel (roles the mapping does not name: ``"all"``).
  The three coincide at M = 3. The selector always judges the landings of the finger it is
  given.

Discretization. ``u`` on ``n_u`` points (default 180: 2 deg), ``phi`` on ``n_phi`` points
(default 360: 1 deg); the successor angle is rounded to the nearest grid angle (error at most
half a step, 0.5 deg, below the executor's 1.5 deg early margin: a state rounded forward is
still short of the limit it was declared for, so the rounding never turns a limited finger into
a free one by more than the margin the closed loop keeps anyway). Rotations are evaluated
exactly at the grid states (not read off the grid), so the stop rule above is applied to the
true ``R``; only the successor is snapped.

Computation. The graph (states ``M (M - 1) x 2 x n_u x n_phi``, one edge per choice, duplicates of
the same successor merged) is built with numpy in chunks of angles. The viability kernel is the
greatest fixed point ``V = {z : some choice at z leads into V}``, computed by layered removal
(reverse-edge counting: a state is removed once all its successors are removed; layer ``k`` is
what the ``k``-th sweep removes). States not in ``V`` form a DAG in removal order, on which the
*rotation still achievable* ``W(z)`` (rad; +inf in ``V``) is the longest path: ``W = 0`` at a
dead end, ``W(z) = max (adv + W(z'))`` over the successors, capped at ``cap``.

What the model leaves out, and where it is made up for. Finger-finger collisions are not in the
graph (the released finger's contact is not part of the state); the selector checks them
exactly at every real switch (:class:`gaitopt.primitives.viable.ViableGraspSelect`) and only
the *next* state is judged by the kernel. The friction-margin cascade (``FC_MARGINS``): the
kernel uses the targets of the true ``mu`` (the cascade's last resort), the selector prefers
viable targets at the smaller fractions first. Grid vs continuous states: a lookup takes the
grid contact (exact: the selector snaps its landings to it) at the two grid angles around the
continuous angle (``robust``, the default: a choice of the graph is good only if *both* grid
states around its successor's angle are viable, and a lookup takes the worse of the two; the
nearest angle alone made the kernel promise, for a = .065, b = 1.25a, mu = 35, a continuation
that the 0.44 deg between the real angle and the grid angle had cut below ``min_advance``).

Build time (``gaitopt bench``-free figure, 2-core machine, a = .065, b = 1.25a): about 2-4 s
CPU per (hand, object, mu, direction), dominated by the rotation grid; kernels are cached per
process (:func:`viability_kernel`) and on disk (:mod:`gaitopt.cache`, ``viability/``: loading
one takes milliseconds; the key holds every argument and the source of the modules the build
runs, so a code change rebuilds).
"""

from __future__ import annotations

import math
import os
import tempfile
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitopt import cache
from gaitopt.core.database import GraspDatabase
from gaitopt.core.fc import check_mu_deg
from gaitopt.core.hand import Hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError
from gaitopt.primitives.common import TWO_PI, placement_feasible, target_ranges
from gaitopt.primitives.limits import rotation_until_limit
from gaitopt.primitives.state import HandState

__all__ = ["ViabilityKernel", "executor_stop", "viability_kernel"]

Array = NDArray[np.float64]
_SRC = "ViabilityKernel"

#: how a kernel for M > 3 treats the strategy's choice of auxiliary finger (module docstring;
#: or a mapping ``{(stay, release): (aux, ...)}``)
AUX_POLICIES = ("any", "all")


def aux_groups(M: int, policy: Any) -> dict[tuple[int, int], list[list[int]]]:
    """Per (stay, release) role of ``M`` fingers, the choice groups of the kernel: lists of
    auxiliary fingers, OR inside a group, AND over the groups (module docstring). ``policy``:
    ``"any"``, ``"all"`` or a mapping / pair sequence ``{(s, x): (a, ...)}``; an aux finger
    that is ``s`` or ``x`` or out of range raises :class:`InputError`."""
    out: dict[tuple[int, int], list[list[int]]] = {}
    table: dict[tuple[int, int], tuple[int, ...]] | None = None
    if not isinstance(policy, str):
        table = {(int(k[0]), int(k[1])): tuple(int(a) for a in v)
                 for k, v in (policy.items() if hasattr(policy, "items") else policy)}
    elif policy not in AUX_POLICIES:
        raise InputError("aux_policy", policy, f"valid: {', '.join(AUX_POLICIES)} or a "
                         "mapping (stay, release) -> aux fingers", _SRC)
    for s, x in roles(M):
        off = [f for f in range(M) if f not in (s, x)]
        if policy == "any":
            out[(s, x)] = [off]
            continue
        chosen = table.get((s, x)) if table is not None else None
        if chosen:
            bad = [a for a in chosen if a not in off]
            if bad:
                raise InputError("aux_policy", {(s, x): chosen},
                                 f"aux finger {bad[0]} is not one of the off fingers {off}", _SRC)
            out[(s, x)] = [[a] for a in sorted(set(chosen))]
        else:
            out[(s, x)] = [[a] for a in off]
    return out


def roles(M: int) -> tuple[tuple[int, int], ...]:
    """The ``M (M - 1)`` (stay, release) roles of ``M`` fingers, in state-index order."""
    return tuple((s, x) for s in range(M) for x in range(M) if s != x)


#: the six (stay, release) roles of three fingers, in state-index order
ROLES: tuple[tuple[int, int], ...] = roles(3)
_RIDX = {r: k for k, r in enumerate(ROLES)}


def executor_stop(R: Array | float, early: float, resample: float) -> Array:
    """Rotation (rad, >= 0) the executor actually turns for a planned rotation ``R`` (rad) to a
    limit: the trajectory re-sampled every ``resample`` rad at most (``n = ceil(R/resample)``
    equal steps ``h``) and cut ``early`` rad before its end (the last sample with at most
    ``R - early`` done is kept). Fewer than 2 steps: ``max(R - early, 0)``. ``early`` 0: the
    executor does not truncate, the stop is ``R`` exactly. Any shape."""
    RR = np.asarray(R, float)
    n = np.ceil(RR / resample)
    h = RR / np.maximum(n, 1.0)
    lim = RR - early
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.floor(lim / np.where(h > 0, h, 1.0))
    # the executor compares the samples k h (numpy's linspace arithmetic) with R - early
    k = np.where((k + 1) * h <= lim, k + 1, k)
    k = np.where(k * h > lim, k - 1, k)
    fine = np.maximum(k, 0.0) * h
    if early <= 0.0:
        # no early declaration: the executor keeps the whole plan (no truncation); the sample
        # arithmetic above can lose the last step to one ulp (k h > R by rounding)
        return np.asarray(np.maximum(RR, 0.0))
    return np.asarray(np.where(n >= 2, fine, np.maximum(RR - early, 0.0)))


@dataclass
class ViabilityKernel:
    """The viability kernel and the value ``W`` over switch states (module docstring).

    Arrays: ``us`` (n_u,) rad, ``phis`` (n_phi,) rad; ``R`` (M, 2, n_u, n_phi) rad rotation
    until the limit of finger f on elbow (+1 at index 0, -1 at 1) holding ``x(u)`` from ``phi``;
    ``place`` (M, 2, n_u, n_phi) bool placeable; ``fc`` (n_u, n_u) bool target mask;
    ``value`` (M (M - 1), 2, n_u, n_phi) rad (+inf: viable), roles in :func:`roles` order;
    ``layer`` (same) removal sweep (-1: viable). ``build_s`` CPU seconds of the build;
    ``stats`` counts."""

    hand: Hand
    shape: Ellipse
    mu_deg: float
    direction: int
    n_u: int
    n_phi: int
    early: float
    resample: float
    min_advance: float
    clearance: float
    cap: float
    center: tuple[float, float] = (0.0, 0.0)
    n_db: int = 180
    conservative: bool = False
    robust: bool = True
    tie: float = 0.0
    aux_policy: Any = "any"
    us: Array = field(init=False, repr=False)
    phis: Array = field(init=False, repr=False)
    R: Array = field(init=False, repr=False)
    place: NDArray[np.bool_] = field(init=False, repr=False)
    fc: NDArray[np.bool_] = field(init=False, repr=False)
    value: Array = field(init=False, repr=False)
    layer: NDArray[np.int64] = field(init=False, repr=False)
    edges: tuple[NDArray[np.int64], NDArray[np.int64], Array] = field(init=False, repr=False)
    #: (src (C,), dst (4, C), adv (C,) rad) of the choices
    grp: NDArray[np.int64] = field(init=False, repr=False)
    roles: tuple[tuple[int, int], ...] = field(init=False, repr=False)
    groups: dict[tuple[int, int], list[list[int]]] = field(init=False, repr=False)
    ridx: dict[tuple[int, int], int] = field(init=False, repr=False)
    build_s: float = field(init=False, default=0.0)
    stats: dict[str, Any] = field(init=False, default_factory=dict)

    # ------------------------------------------------------------------ build
    def _index_roles(self) -> None:
        """The roles (stay, release) of this hand, their indices, and the off fingers each
        may place (:func:`roles`, :func:`aux_groups`): what a built or a loaded kernel reads
        its arrays by."""
        M = self.hand.M
        self.groups = aux_groups(M, self.aux_policy)
        self.roles = roles(M)
        self.ridx = {r: k for k, r in enumerate(self.roles)}

    def build(self) -> ViabilityKernel:
        """Compute the grids, the graph, the kernel and the values (module docstring)."""
        t0 = time.process_time()
        M = self.hand.M
        if M < 3:
            raise InputError("hand", M, "the viability kernel needs M >= 3 fingers", _SRC)
        self._index_roles()
        n_u, n_phi, d = self.n_u, self.n_phi, self.direction
        self.us = np.arange(n_u, dtype=np.float64) * (TWO_PI / n_u)
        self.phis = np.arange(n_phi, dtype=np.float64) * (TWO_PI / n_phi)
        a, b = self.shape.a, self.shape.b
        E = np.array([1.0, -1.0])
        R = np.zeros((M, 2, n_u, n_phi))
        for f in range(M):
            R[f] = rotation_until_limit(self.hand, f, E[:, None, None], self.us[None, :, None],
                                        self.phis[None, None, :], d, a, b, self.center,
                                        horizon=math.pi)
        # a state's u stands for its whole cell [u_k, u_k+1) (the database interval whose
        # targets it has): its rotation is the smaller of the two ends (the rotation moves by
        # more than a degree per degree of u near a limit, so the cell start alone is
        # optimistic for half of the cell)
        self.R = np.minimum(R, np.roll(R, -1, axis=2)) if self.conservative else R
        place = np.zeros((M, 2, n_u, n_phi), dtype=bool)
        theta0 = np.zeros((M, 2))
        u2 = np.concatenate([self.us, self.us])
        e2 = np.repeat(E, n_u)
        for k, ph in enumerate(self.phis):
            st = HandState(theta0, np.zeros(M, bool), (self.center[0], self.center[1], float(ph)))
            for f in range(M):
                ok, _ = placement_feasible(self.hand, self.shape, st, f, e2, u2, [],
                                           self.clearance)
                place[f, :, :, k] = ok.reshape(2, n_u)
        # conservative: placeable at both cell ends
        self.place = place & np.roll(place, -1, axis=2) if self.conservative else place
        db = GraspDatabase(self.shape, self.mu_deg, self.n_db)
        fc = np.zeros((n_u, n_u), dtype=bool)
        for i, u in enumerate(self.us):
            for lo, hi in target_ranges(db, float(u)):
                w = (self.us - lo) % TWO_PI
                fc[i] |= w <= (hi - lo) + 1e-12
        self.fc = fc
        t_grid = time.process_time() - t0
        src, dst, adv = self._graph()
        t_graph = time.process_time() - t0 - t_grid
        self.edges = (src, dst, adv)
        self._fixed_point(src, dst, adv)
        self.build_s = time.process_time() - t0
        nv = int(np.isinf(self.value).sum())
        self.stats.update({"edges": int(src.size), "states": int(self.value.size),
                           "viable": nv, "grid_s": t_grid, "graph_s": t_graph,
                           "build_s": self.build_s})
        return self

    def index(self, role: int | NDArray[np.int64], eu: NDArray[np.int64],
              ip: NDArray[np.int64]) -> NDArray[np.int64]:
        """Flat state index of (role, elbow-and-u index ``e * n_u + iu``, angle index)."""
        return np.asarray((np.asarray(role) * (2 * self.n_u) + eu) * self.n_phi + ip)

    @property
    def groups_per_state(self) -> int:
        """Choice groups per state, at most (:func:`aux_groups`): 1 under
        ``aux_policy="any"`` (one OR over every off finger's landings), up to ``M - 2`` else."""
        return max(len(g) for g in self.groups.values())

    def _graph(self) -> tuple[NDArray[np.int64], NDArray[np.int64], Array]:
        """Edges ``(src, dst, adv)``: flat state indices and the grid advance (rad). ``dst``
        (4, C): the successor at the two grid angles around the stop (equal when not robust),
        for the finger the model says limits first and, where the two rotations until a limit
        are within ``tie`` of each other, for the other one (else the same again). Sets
        ``self.grp`` (C,): the choice group of each edge (``src * groups_per_state + k``, k
        the rank of the aux finger's group in :func:`aux_groups`)."""
        n_u, n_phi, d = self.n_u, self.n_phi, self.direction
        G = self.groups_per_state
        dphi = TWO_PI / n_phi
        n2 = 2 * n_u
        fc2 = np.tile(self.fc, (2, 2))  # (2 n_u stay eu, 2 n_u aux eu): elbow-independent
        srcs: list[NDArray[np.int64]] = []
        grps: list[NDArray[np.int64]] = []
        dsts: list[NDArray[np.int64]] = []
        dsts2: list[NDArray[np.int64]] = []
        dsts3: list[NDArray[np.int64]] = []
        dsts4: list[NDArray[np.int64]] = []
        advs: list[Array] = []
        # per angle only the few holdable stay rows and placeable aux columns matter (a finger
        # reaches a small arc of the boundary: about 5 % of the (elbow, u) cells)
        for s, x in self.roles:
            r0 = self.ridx[(s, x)]
            Rs_all = self.R[s].reshape(n2, n_phi)
            for k_aux, a in ((k, a) for k, g in enumerate(self.groups[(s, x)]) for a in g):
                r_same, r_swap = self.ridx[(s, a)], self.ridx[(a, s)]
                Ra_all = self.R[a].reshape(n2, n_phi)
                pa_all = self.place[a].reshape(n2, n_phi)
                for ip in range(n_phi):
                    rows = np.nonzero(Rs_all[:, ip] > 0.0)[0]
                    cols = np.nonzero(pa_all[:, ip])[0]
                    if rows.size == 0 or cols.size == 0:
                        continue
                    ok = fc2[np.ix_(rows, cols)]
                    Rs = Rs_all[rows, ip][:, None]
                    Ra = Ra_all[cols, ip][None, :]
                    Rm = np.minimum(Rs, Ra)
                    stop = executor_stop(Rm, self.early, self.resample)
                    ok &= stop >= self.min_advance
                    ii, jj = np.nonzero(ok)
                    if ii.size == 0:
                        continue
                    st = stop[ii, jj]
                    # the successor's angle lies between two grid angles: both must be viable
                    # (robust) or the nearest (not robust)
                    fl = np.floor(st / dphi + 1e-9).astype(np.int64)
                    if self.robust:
                        c1, c2 = fl, np.where(st / dphi - fl > 1e-9, fl + 1, fl)
                    else:
                        c1 = c2 = np.rint(st / dphi).astype(np.int64)
                    aux_lim = Ra[0, jj] <= Rs[ii, 0]
                    # a limit physics may fire first instead: the other finger's, when the two
                    # rotations are within tie (its successor must be viable too)
                    alt = np.where(np.abs(Ra[0, jj] - Rs[ii, 0]) <= self.tie, ~aux_lim, aux_lim)
                    src_k = self.index(r0, rows[ii], np.full(ii.size, ip))
                    srcs.append(src_k)
                    grps.append(src_k * G + k_aux)
                    for cc, out, lim in ((c1, dsts, aux_lim), (c2, dsts2, aux_lim),
                                         (c1, dsts3, alt), (c2, dsts4, alt)):
                        ipn = (ip + d * cc) % n_phi
                        out.append(np.where(lim, self.index(r_same, rows[ii], ipn),
                                            self.index(r_swap, cols[jj], ipn)))
                    advs.append(st)
        if not srcs:
            # no switch has a choice (e.g. no FC target anywhere at this friction): no edges,
            # so the kernel is empty and every state keeps only its own rotation
            empty = np.zeros(0, dtype=np.int64)
            self.grp = empty
            return empty, np.zeros((4, 0), dtype=np.int64), np.zeros(0)
        src = np.concatenate(srcs)
        grp = np.concatenate(grps)
        dst = np.stack([np.concatenate(x) for x in (dsts, dsts2, dsts3, dsts4)])
        adv = np.concatenate(advs)
        # merge duplicate choices (aux-limited choices share their successors)
        _, first = np.unique(np.vstack([grp[None], dst]), axis=1, return_index=True)
        self.grp = grp[first]
        return src[first], dst[:, first], adv[first]

    def _fixed_point(self, src: NDArray[np.int64], dst: NDArray[np.int64], adv: Array) -> None:
        """Greatest fixed point by layered removal, then the longest-path values.

        ``src`` (C,) the state of each choice, ``dst`` (K, C) its successor states
        (:meth:`_graph`), ``adv`` (C,) rad; ``self.grp`` (C,) its choice group. A choice dies
        when any successor is removed; a group dies when its last choice dies; a state is
        removed when one of its groups dies (one group per state under ``aux_policy="any"``:
        its last choice)."""
        G = self.groups_per_state
        nS = len(self.roles) * 2 * self.n_u * self.n_phi
        nG = nS * G
        grp = self.grp
        C = src.size
        cnt = np.bincount(grp, minlength=nG)
        # groups a role does not have never die (a role with fewer groups than G)
        n_groups = np.array([len(self.groups[r]) for r in self.roles])
        k_of = np.arange(nG) % G
        role_of = (np.arange(nG) // G) // (2 * self.n_u * self.n_phi)
        absent = k_of >= n_groups[role_of]
        cnt[absent] = np.iinfo(np.int64).max // 2
        alive = np.ones(C, dtype=bool)
        # choices by successor state (each choice listed under both of its successors)
        ch = np.tile(np.arange(C), dst.shape[0])
        dd = dst.reshape(-1)
        order_d = ch[np.argsort(dd, kind="stable")]
        ptr_d = np.concatenate([[0], np.cumsum(np.bincount(dd, minlength=nS))])
        layer = np.full(nS, -1, dtype=np.int64)
        frontier = np.unique(np.nonzero(cnt == 0)[0] // G)
        layer[frontier] = 0
        k = 0
        while frontier.size:
            k += 1
            lo, hi = ptr_d[frontier], ptr_d[frontier + 1]
            n_in = hi - lo
            tot = int(n_in.sum())
            if tot == 0:
                break
            idx = np.repeat(lo - np.cumsum(np.concatenate([[0], n_in[:-1]])), n_in) + \
                np.arange(tot)
            e = np.unique(order_d[idx])
            e = e[alive[e]]
            alive[e] = False
            dec = np.bincount(grp[e], minlength=nG)
            cnt -= dec
            dead_g = np.nonzero((cnt == 0) & (dec > 0))[0]
            new = np.unique(dead_g // G)
            new = new[layer[new] < 0]
            layer[new] = k
            frontier = new
        self.layer = layer.reshape(len(self.roles), 2, self.n_u, self.n_phi)
        # longest rotation on the removed states, layer by layer (a choice's value is that
        # of its worse successor as known when its state is processed; a state's value is its
        # worst group's best choice)
        W = np.full(nS, np.inf)
        removed = layer >= 0
        W[removed] = 0.0
        order_g = np.argsort(grp, kind="stable")
        ptr_g = np.concatenate([[0], np.cumsum(np.bincount(grp, minlength=nG))])
        by_layer = np.argsort(layer[removed], kind="stable")
        ids = np.nonzero(removed)[0][by_layer]
        lays = layer[ids]
        bounds = np.concatenate([[0], np.nonzero(np.diff(lays))[0] + 1, [ids.size]])
        for q in range(1, bounds.size - 1):
            sts = ids[bounds[q]: bounds[q + 1]]
            gg = (sts[:, None] * G + np.arange(G)[None, :]).reshape(-1)
            lo, hi = ptr_g[gg], ptr_g[gg + 1]
            n_out = hi - lo
            Wg = np.where(absent[gg], np.inf, 0.0)
            has = n_out > 0
            if has.any():
                lo_h, n_h = lo[has], n_out[has]
                idx = np.repeat(lo_h - np.cumsum(np.concatenate([[0], n_h[:-1]])), n_h) + \
                    np.arange(int(n_h.sum()))
                e = order_g[idx]
                val = adv[e] + W[dst[:, e]].min(axis=0)
                starts = np.concatenate([[0], np.cumsum(n_h)[:-1]])
                Wg[has] = np.maximum.reduceat(val, starts)
            W[sts] = np.minimum(Wg.reshape(-1, G).min(axis=1), self.cap)
        self.value = W.reshape(len(self.roles), 2, self.n_u, self.n_phi)

    # ------------------------------------------------------------------ lookups
    def lookup(self, stay: int, release: int, elbow: NDArray[Any] | int, u: NDArray[Any] | float,
               phi: NDArray[Any] | float, robust: bool | None = None) -> Array:
        """``W`` (rad, +inf viable) of switch states (broadcast over ``elbow``, ``u`` rad,
        ``phi`` rad) with roles ``(stay, release)``: the grid contact whose database interval
        holds ``u`` (exact for the snapped contacts of the closed loop) at the two grid angles
        around ``phi`` (the smaller value; ``robust`` False: the nearest angle). ``robust``
        None: the kernel's own setting."""
        rob = self.robust if robust is None else bool(robust)
        r = self.ridx[(int(stay), int(release))]
        ee = np.where(np.asarray(elbow) > 0, 0, 1)
        fu = (np.asarray(u, float) % TWO_PI) / (TWO_PI / self.n_u)
        fp = (np.asarray(phi, float) % TWO_PI) / (TWO_PI / self.n_phi)
        iu = np.floor(fu + 1e-9).astype(np.int64) % self.n_u
        V = self.value[r]
        if not rob:
            ip = np.rint(fp).astype(np.int64) % self.n_phi
            return np.asarray(V[ee, iu, ip])
        i0 = np.floor(fp + 1e-9).astype(np.int64)
        i1 = np.where(fp - i0 > 1e-9, i0 + 1, i0)
        return np.asarray(np.minimum(V[ee, iu, i0 % self.n_phi], V[ee, iu, i1 % self.n_phi]))

    def successor_value(self, stay: int, aux: int, e_stay: int, u_stay: float, phi: float,
                        e_aux: Array, u_aux: Array, R_stay: float, R_aux: Array,
                        robust: bool | None = None) -> tuple[Array, Array]:
        """For candidate landings ``(e_aux, u_aux)`` (n,) of finger ``aux`` next to ``stay``
        (contact ``u_stay`` rad, branch ``e_stay``) at angle ``phi`` with rotations until the
        limits ``R_stay`` (rad) and ``R_aux`` (n,) rad: ``(stop, W_next)`` (n,) rad, the
        rotation the executor turns and the value of the next switch state."""
        Ra = np.asarray(R_aux, float)
        Rm = np.minimum(float(R_stay), Ra)
        stop = executor_stop(Rm, self.early, self.resample)
        phin = phi + self.direction * stop
        aux_lim = Ra <= float(R_stay)
        w_same = self.lookup(stay, aux, e_stay, u_stay, phin, robust)
        w_swap = self.lookup(aux, stay, np.asarray(e_aux), np.asarray(u_aux, float), phin, robust)
        w = np.where(aux_lim, w_same, w_swap)
        # within tie, either finger's limit may fire first: the worse successor counts
        tied = np.abs(Ra - float(R_stay)) <= self.tie
        return stop, np.asarray(np.where(tied, np.minimum(w_same, w_swap), w))


_CACHE: dict[tuple[Any, ...], ViabilityKernel] = {}


def viability_kernel(hand: Hand, shape: Ellipse, mu_deg: float, direction: int,
                     early: float = math.radians(1.5), resample: float = math.radians(0.5),
                     min_advance: float = math.radians(1.0), clearance: float = 5e-4,
                     n_u: int = 180, n_phi: int = 360, cap: float = 4 * math.pi,
                     center: tuple[float, float] = (0.0, 0.0),
                     n_db: int = 180, conservative: bool = False,
                     robust: bool = True, tie: float = 0.0,
                     aux_policy: Any = "any") -> ViabilityKernel:
    """The process-wide cached :class:`ViabilityKernel` for these arguments (built on first
    request). ``mu_deg`` in degrees; ``direction`` +1 (ccw) / -1 (cw); ``early``, ``resample``,
    ``min_advance`` rad; ``clearance`` m; ``cap`` rad caps the values of non-viable states;
    ``n_db`` intervals of the grasp database whose target ranges are the choices (the
    selector's own, so that the kernel and the runtime see the same target sets);
    ``conservative``: cells instead of grid contacts; ``robust``: a choice needs both grid
    angles around its successor's angle viable (module docstring); ``tie`` (rad): where the
    two fingers' rotations until a limit are within ``tie``, a choice needs the successor of
    either limit viable (a physical plant may fire the one the model does not expect);
    ``aux_policy`` (M > 3): ``"any"`` or ``"all"`` off finger, or those a mapping
    ``{(stay, release): (aux, ...)}`` names, must have a landing into the kernel (module
    docstring, :func:`aux_groups`)."""
    mu = check_mu_deg(mu_deg, _SRC)
    groups = aux_groups(hand.M, aux_policy)
    if direction not in (1, -1):
        raise InputError("direction", direction, "must be +1 or -1", _SRC)
    if not isinstance(shape, Ellipse):
        raise InputError("shape", shape, "the viability kernel supports Ellipse objects", _SRC)
    for name, v in (("n_u", n_u), ("n_phi", n_phi), ("n_db", n_db)):
        if int(v) != v or v < 8:
            raise InputError(name, v, "must be an integer >= 8", _SRC)
    for name, f in (("early", early), ("resample", resample), ("min_advance", min_advance),
                    ("clearance", clearance), ("cap", cap), ("tie", tie)):
        if not (math.isfinite(f) and f >= 0):
            raise InputError(name, f, "must be finite and >= 0", _SRC)
    key = (hand.bases.tobytes(), hand.len1, hand.len2, hand.theta_preset, hand.theta2_max,
           hand.link_radius, shape.a, shape.b, mu, int(direction), float(early), float(resample),
           float(min_advance), float(clearance), int(n_u), int(n_phi), float(cap),
           tuple(float(c) for c in center), int(n_db), bool(conservative), bool(robust),
           float(tie), hand.M, tuple(sorted((r, tuple(map(tuple, g))) for r, g in groups.items())))
    k = _CACHE.get(key)
    if k is None:
        k = ViabilityKernel(hand, shape, mu, int(direction), int(n_u), int(n_phi), float(early),
                            float(resample), float(min_advance), float(clearance), float(cap),
                            (float(center[0]), float(center[1])), int(n_db),
                            bool(conservative), bool(robust), float(tie), aux_policy)
        path = _disk_path(key)
        if path is None or not _load(k, path):
            k.build()
            if path is not None:
                _save(k, path)
        _CACHE[key] = k
    return k


#: the modules whose code the kernel build runs: their source is part of the disk key
_BUILD_MODULES = ("gaitopt.primitives.viability", "gaitopt.primitives.limits",
                  "gaitopt.primitives.common", "gaitopt.primitives.geometry",
                  "gaitopt.core.database", "gaitopt.core.fc", "gaitopt.core.hand",
                  "gaitopt.core.shapes", "gaitopt.core.se2")
#: the arrays of a built kernel, as stored on disk
_ARRAYS = ("us", "phis", "R", "place", "fc", "value", "layer")
_STATS = ("edges", "states", "viable", "grid_s", "graph_s", "build_s")


def _disk_path(key: tuple[Any, ...]) -> Path | None:
    d = cache.cache_dir("viability")
    if d is None:
        return None
    return d / f"kernel-{cache.key_digest(key, _BUILD_MODULES)}.npz"


def _save(k: ViabilityKernel, path: Path) -> None:
    """Write ``k``'s arrays to ``path`` (temporary file, then an atomic rename); a cache that
    cannot be written (read-only home, full disk) only costs the next process a rebuild."""
    src, dst, adv = k.edges
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            np.savez_compressed(fh, src=src, dst=dst, adv=adv,
                                stats=np.array([float(k.stats[s]) for s in _STATS]),
                                **{a: getattr(k, a) for a in _ARRAYS})
        os.replace(tmp, path)
    except OSError:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


def _load(k: ViabilityKernel, path: Path) -> bool:
    """Fill ``k`` from the entry at ``path``; False (and ``k`` untouched) when there is none
    or it does not load."""
    t0 = time.process_time()
    try:
        with np.load(path) as z:
            got = {a: z[a] for a in (*_ARRAYS, "src", "dst", "adv", "stats")}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return False
    k._index_roles()
    M, n_roles = k.hand.M, len(k.roles)
    if got["R"].shape != (M, 2, k.n_u, k.n_phi) or got["value"].shape != (n_roles, 2, k.n_u,
                                                                          k.n_phi):
        return False
    for a in _ARRAYS:
        setattr(k, a, got[a])
    k.edges = (got["src"], got["dst"], got["adv"])
    k.stats.update({s: (int(v) if s in ("edges", "states", "viable") else float(v))
                    for s, v in zip(_STATS, got["stats"].tolist(), strict=True)})
    k.build_s = float(k.stats["build_s"])
    k.stats["load_s"] = time.process_time() - t0
    return True
