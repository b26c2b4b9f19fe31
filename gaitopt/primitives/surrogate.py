"""The convex program inside our Grasp Select, and the concave surrogate it maximizes.

Formulation (derivation; see :mod:`gaitopt.primitives.grasp_select` for where the data comes
from). For an auxiliary-finger contact ``u`` and an uncertainty scenario ``s`` let

* ``R_aux^s(u)`` be the rotation (rad, in the demanded direction) until the auxiliary finger,
  holding body point ``x(u)``, reaches a limit (WS_LIMIT or COLLISION_DETECT), and
* ``R_stay^s`` the same for the finger that stays (it does not depend on ``u``).

The next limit of either grasping finger comes after ``R^s(u) = min(R_stay^s, R_aux^s(u))``;
we maximize the sample average ``(1/S) sum_s R^s(u)`` (sample average approximation over
scenarios of the pose/axes estimate error). ``u`` ranges over the union of the FC target
intervals of the stay finger's contact intersected with the set where the auxiliary finger can
be placed (reachable, links clear of the object and of the other fingers): a union of disjoint
*pieces* ``[lo_j, hi_j]``.

Non-convexities and how each is removed:

1. ``R_aux^s(u)`` is not concave (it is a first-hitting time of a non-linear limit function).
   On every piece it is replaced by its **concave envelope from samples**: given exact values
   ``R_k`` at grid points ``u_k`` of the piece, ``h^s(u) = min_e (alpha_e u + beta_e)`` over the
   edges ``e`` of the upper concave hull of the points ``(u_k, R_k)``. This is the smallest
   concave function above the samples, so (i) at every sample it is exact where the sample is
   a hull vertex, (ii) its maximum equals the best sample (no optimism at the maximizer when
   it is a vertex), and (iii) between samples it can over-predict; that over-prediction is the
   approximation error, measured by the benchmark as predicted minus Manipulate-achieved.
2. ``min(R_stay^s, h^s(u))`` is concave (a minimum of concave functions) and is written with an
   epigraph variable ``t_s <= R_stay^s``, ``t_s <= alpha_e u + beta_e``: linear constraints.
3. The union of pieces is not convex. Because the objective is *separable over pieces*, one LP
   holds a copy ``(u_j, t_j)`` of the decision for every piece and maximizes the sum of the
   per-piece objectives: its optimum is every piece's own optimum at once (the pieces share no
   variable), and the best piece is picked after the solve. This keeps one convex program and one
   Clarabel call per selection, with a fixed number ``P`` of piece slots (unused slots get a
   zero-width interval and zero surrogate).

A small secondary term ``lambda * mean_s w_s`` with ``w_s <= h^s(u)`` (uncapped) breaks the
ties that the cap ``R_stay`` creates: among contacts that all reach the stay finger's limit
first, prefer the one that leaves the auxiliary finger the most room for the following cycle.

The problem is built once with cvxpy ``Parameter`` objects (bounds, hull coefficients, caps),
is DPP (``is_dcp(dpp=True)``), and each selection only assigns parameter values and re-solves
with Clarabel, so cvxpy reuses its cached canonicalization (no recompilation per call).
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from gaitopt.errors import InputError

__all__ = ["SurrogateLP", "concave_envelope", "envelope_eval", "shared_lp"]


def concave_envelope(u: np.ndarray, r: np.ndarray, max_edges: int) -> tuple[np.ndarray, np.ndarray]:
    """Upper concave hull of samples ``(u_k, r_k)`` as at most ``max_edges`` affine pieces.

    ``u``: (n,) strictly increasing abscissae (rad); ``r``: (n,) values (rad). Returns
    ``(alpha, beta)`` each (E,), ``E <= max_edges``, with ``h(u) = min_e alpha_e u + beta_e``
    concave, ``h(u_k) >= r_k`` for every sample kept as a vertex and ``h = r`` at the vertices.
    With more hull edges than ``max_edges``, evenly spaced hull vertices are kept (the result is
    still concave and through hull vertices, hence never below the samples it keeps).
    A single sample gives one constant piece.
    """
    u = np.asarray(u, float)
    r = np.asarray(r, float)
    if u.ndim != 1 or u.shape != r.shape or u.size == 0:
        raise InputError("u, r", (u.shape, r.shape), "must be equal-length 1-D arrays",
                         "concave_envelope")
    if u.size == 1:
        return np.zeros(1), np.array([r[0]])
    # Andrew's monotone chain, upper hull only
    hull: list[int] = []
    for k in range(u.size):
        while len(hull) >= 2:
            i, j = hull[-2], hull[-1]
            cross = (u[j] - u[i]) * (r[k] - r[i]) - (r[j] - r[i]) * (u[k] - u[i])
            if cross >= 0.0:  # j is on or below the chord i-k: not a vertex of the upper hull
                hull.pop()
            else:
                break
        hull.append(k)
    if len(hull) - 1 > max_edges:
        idx = np.unique(np.round(np.linspace(0, len(hull) - 1, max_edges + 1)).astype(int))
        hull = [hull[i] for i in idx]
    hv = np.asarray(hull)
    du = np.diff(u[hv])
    alpha = np.diff(r[hv]) / du
    beta = r[hv[:-1]] - alpha * u[hv[:-1]]
    return alpha, beta


def envelope_eval(alpha: np.ndarray, beta: np.ndarray, u: np.ndarray | float) -> np.ndarray:
    """Evaluate ``min_e alpha_e u + beta_e`` at ``u`` (any shape), rad."""
    uu = np.asarray(u, float)
    return np.min(np.multiply.outer(uu, alpha) + beta, axis=-1)


@dataclass
class LPSolution:
    """Per-piece optimum: ``u`` (P,) rad, ``value`` (P,) the surrogate objective (mean capped
    rotation, rad) at ``u``, ``status`` the solver status, ``solve_ms`` the wall time of the
    re-solve (parameter assignment excluded), ``compile_ms`` cvxpy's compilation time of that
    call (0 when the cached canonicalization was reused)."""

    u: np.ndarray
    value: np.ndarray
    status: str
    solve_ms: float
    compile_ms: float


class SurrogateLP:
    """The per-selection LP, built once with ``P`` piece slots, ``S`` scenarios and at most ``K``
    hull edges per (piece, scenario).

    Variables ``u`` (P,), ``t`` (P*S,), ``w`` (P*S,); parameters ``lo, hi`` (P,), ``alpha, beta``
    (P*S, K), ``cap`` (P*S,). Maximize ``sum_j (1/S) sum_s (t_js + lambda w_js)`` subject to
    ``lo <= u <= hi``, ``t <= cap``, ``t <= w``, ``w <= alpha_k * u + beta_k`` for every k.
    """

    def __init__(self, P: int, S: int, K: int, tie_weight: float = 0.05) -> None:
        for name, v in (("P", P), ("S", S), ("K", K)):
            if int(v) != v or v < 1:
                raise InputError(name, v, "must be a positive integer", "SurrogateLP")
        self.P, self.S, self.K = int(P), int(S), int(K)
        self.u = cp.Variable(P)
        self.t = cp.Variable(P * S)
        self.w = cp.Variable(P * S)
        self.lo = cp.Parameter(P)
        self.hi = cp.Parameter(P)
        self.alpha = cp.Parameter((P * S, K))
        self.beta = cp.Parameter((P * S, K))
        self.cap = cp.Parameter(P * S)
        rep = np.kron(np.eye(P), np.ones((S, 1)))  # (P*S, P): u_j repeated per scenario
        ur = rep @ self.u
        cons = [self.u >= self.lo, self.u <= self.hi, self.t <= self.cap, self.t <= self.w]
        for k in range(K):
            cons.append(self.w <= cp.multiply(self.alpha[:, k], ur) + self.beta[:, k])
        self._rep = rep
        obj = cp.Maximize((cp.sum(self.t) + tie_weight * cp.sum(self.w)) / S)
        self.problem = cp.Problem(obj, cons)
        if not self.problem.is_dcp(dpp=True):  # type: ignore[call-arg]  # pragma: no cover
            raise RuntimeError("surrogate LP is not DPP")
        # compile once now (cvxpy canonicalizes on the first solve), so no selection pays it
        z = np.zeros(P)
        self.solve(z, z, np.zeros((P, S, K)), np.zeros((P, S, K)), np.zeros((P, S)))

    def solve(
        self,
        lo: np.ndarray,
        hi: np.ndarray,
        alpha: np.ndarray,
        beta: np.ndarray,
        cap: np.ndarray,
    ) -> LPSolution:
        """Re-solve with new data. ``lo, hi`` (P,) rad; ``alpha, beta`` (P, S, K); ``cap`` (P, S)
        rad. Returns the per-piece optimum (see :class:`LPSolution`)."""
        import time

        P, S, K = self.P, self.S, self.K
        self.lo.value = np.asarray(lo, float).reshape(P)
        self.hi.value = np.asarray(hi, float).reshape(P)
        self.alpha.value = np.asarray(alpha, float).reshape(P * S, K)
        self.beta.value = np.asarray(beta, float).reshape(P * S, K)
        self.cap.value = np.asarray(cap, float).reshape(P * S)
        t0 = time.perf_counter()
        self.problem.solve(solver=cp.CLARABEL)
        solve_ms = (time.perf_counter() - t0) * 1e3
        status = str(self.problem.status)
        compile_ms = float(getattr(self.problem, "compilation_time", 0.0) or 0.0) * 1e3
        if self.u.value is None or self.t.value is None:
            return LPSolution(np.full(P, np.nan), np.full(P, -np.inf), status, solve_ms,
                              compile_ms)
        u = np.clip(np.asarray(self.u.value, float), self.lo.value, self.hi.value)
        value = np.asarray(self.t.value, float).reshape(P, S).mean(axis=1)
        return LPSolution(u, value, status, solve_ms, compile_ms)


_SHARED: dict[tuple[int, int, int, float], SurrogateLP] = {}


def shared_lp(P: int, S: int, K: int, tie_weight: float = 0.05) -> SurrogateLP:
    """The process-wide :class:`SurrogateLP` of these sizes, compiled on first request (an LP
    holds no shape or hand data, only its sizes, so selectors can share it)."""
    key = (int(P), int(S), int(K), float(tie_weight))
    lp = _SHARED.get(key)
    if lp is None:
        lp = _SHARED[key] = SurrogateLP(P, S, K, tie_weight)
    return lp
