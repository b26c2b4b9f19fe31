"""GRASP_SELECT, ours: a convex program (cvxpy + Clarabel) for where the auxiliary finger lands.

Problem. The grasping fingers are ``stay`` and ``release`` (the limited one); the auxiliary
finger ``aux`` must be placed so that ``(stay, aux)`` is force closure and, after ``release``
lifts, the object can rotate as far as possible in the demanded direction before the next limit
of either grasping finger. The decision is the continuous contact parameter ``u`` of ``aux``.

Feasible set. ``u`` ranges over the FC target ranges of the database interval of the stay
finger's contact (:class:`gaitopt.core.database.GraspDatabase`: every pair in start x target is
certified FC, so FC holds by construction; the chosen grasp is re-checked with
:func:`gaitopt.core.fc.is_force_closure`), intersected with the placements the auxiliary
finger can make at the current pose (:func:`gaitopt.primitives.common.placement_feasible`:
reachable on an elbow branch, both branches considered; no WS_LIMIT / COLLISION_DETECT; links
clear of the object and of the other fingers with a margin). These constraints are evaluated
on a grid of step ``grid_step`` (default 1 deg) over every range; the maximal runs of
feasible grid points (same range, same elbow branch) are the *pieces* ``[lo_j, hi_j]``. The
margins are smooth in ``u``; restricting ``u`` to ``[lo_j, hi_j]`` between feasible samples is
their linearization between grid points (a margin that dips below zero between two feasible
samples less than a grid step apart is the approximation left, and fcl catches it downstream).

Objective and its expectation. The runtime's uncertainty is in the object estimate: the pose
``(x, y, phi)`` measured from the plant and the axes ``(a, b)`` it was given. We model it with
``S`` sampled scenarios (sample average approximation): scenario 0 is the nominal estimate, the
others perturb ``(x, y)`` by N(0, sigma_xy), ``phi`` by N(0, sigma_phi) and ``a, b`` by a
relative N(0, sigma_axes), truncated at 2 sigma, drawn once per selector from a fixed seed
(common random numbers: re-solves see the same scenarios, so choices do not flicker). Sampled
scenarios rather than a parametric distribution because the quantity to average, the first
hitting time of a limit, has no closed form in the perturbation; its sample average stays an LP
whose size is linear in ``S``. For every grid point and scenario the rotation until the
auxiliary finger's limit ``R_aux^s(u)`` and, once, the stay finger's ``R_stay^s`` are computed
by :func:`gaitopt.primitives.limits.rotation_until_limit` (closed-form IK of the body-fixed
contact along the rotation, first crossing bracketed, bisected and interpolated).

Convex approximation (derived in :mod:`gaitopt.primitives.surrogate`): per piece and scenario,
``R_aux^s`` is replaced by the concave envelope of its samples, the objective
``(1/S) sum_s min(R_stay^s, h^s(u))`` is concave piecewise linear, and one LP over all pieces at
once (separable) is re-solved with new parameter values at every call; one LP is compiled per
number of pieces ``1..P`` (:func:`gaitopt.primitives.surrogate.shared_lp`, shared by all
selectors of a process) and the call uses the one with exactly the pieces it has (the padded
LP has the same per-piece optimum, at 2-3x the solve time).

Speed (whole call, ``gaitopt bench primitives``): both elbow branches of a range are screened
and evaluated in one vectorized call each (per-point elbows), the finger-finger test runs only
where the cheaper tests passed, and :func:`gaitopt.primitives.limits.rotation_until_limit`
marches its grid in chunks for the points not yet limited (the same grid, bracket and bisection,
so the same numbers). The predicted rotation
of the returned grasp is the LP's value; the benchmark ``gaitopt bench primitives`` measures it
against the rotation Manipulate then achieves.

The fast path (``FAST``, default on; ``sims/bench_grasp_select.py`` times it against the
reference path and checks the outcomes are the same). Where the time went (cProfile on closed-loop
states): a cvxpy DPP re-solve costs about 3 ms CPU, of which Clarabel's own solve is 0.2-0.3 ms
(parameter validation, cvxpy's sparse assembly of the data and its inverse chain are the rest),
and the rotations until the limit were ~65% (about 7 small calls per viable selection, each
dominated by numpy's per-call overhead). Now: :class:`DirectLP` calls Clarabel directly on
cvxpy's canonicalization, cached once (the same convex program and data, bit for bit, checked at
construction); a :class:`SelectionMemo` per selection computes each nominal rotation and
placement test once, in as few vectorized calls as the data dependencies allow (the stay
finger's, the LP optima's together with the viable selector's snap contacts and annotations),
and :func:`~gaitopt.primitives.limits.rotation_until_limit` batches its march and bisection
for few points. Every number is the reference path's, bit for bit; only fewer calls are made.
"""

from __future__ import annotations

import math
import time
import warnings
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from gaitopt.core import se2
from gaitopt.core.database import GraspDatabase
from gaitopt.core.fc import check_mu_deg, is_force_closure
from gaitopt.core.hand import Hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError
from gaitopt.primitives.common import (
    TWO_PI,
    check_select_args,
    contact_u,
    elbow_of,
    placement_feasible,
    target_ranges,
)
from gaitopt.primitives.limits import rotation_until_limit
from gaitopt.primitives.registry import GRASP_SELECT
from gaitopt.primitives.state import GraspChoice, GraspFailure, HandState
from gaitopt.primitives.surrogate import LPSolution, SurrogateLP, concave_envelope, shared_lp

__all__ = ["DirectLP", "Judge", "OursGraspSelect", "SelectionMemo", "Snap",
           "UncertaintyModel", "direct_lp"]

_SRC = "GraspSelect(ours)"

#: candidate filter of :meth:`OursGraspSelect._select`: ``(u (n,) rad, elbow (n,) +1/-1,
#: R_aux (n,) rad, R_stay rad) -> allowed (n,) bool``
Judge = Callable[[np.ndarray, np.ndarray, np.ndarray, float], np.ndarray]
#: optimum mover of :meth:`OursGraspSelect._select`: ``(u_star, elbow, lo, hi) -> u | None``
Snap = Callable[[float, int, float, float], "float | None"]

#: the fast path: Clarabel called on the cached canonicalization (:class:`DirectLP`) and the
#: nominal rotations of one selection computed once (:class:`NominalRotations`). False is the
#: reference path (cvxpy's own re-solve, every rotation computed where it is used) that
#: ``sims/bench_grasp_select.py`` and the tests compare against: the same choices.
FAST = True


class DirectLP:
    """A :class:`~gaitopt.primitives.surrogate.SurrogateLP` re-solved by calling Clarabel on
    cvxpy's own canonicalization, cached once: cvxpy stays the modelling layer (the program,
    its DPP canonicalization and the parameter-to-data map are cvxpy's), only the per-call
    work around Clarabel is done here with numpy.

    Why: a cvxpy DPP re-solve of this LP costs about 3 ms CPU of which Clarabel's own solve is
    0.2 ms; the rest is parameter validation, scipy sparse assembly of ``A`` (cvxpy's
    ``apply_parameters``) and the inverse chain. Here the problem data is the same sparse
    product (cvxpy's reduced parameter tensor times the parameter vector) written into the
    fixed CSC pattern, Clarabel gets the same ``(P, q, A, b, cones, settings)`` cvxpy would
    give it (the same solver object updated in place, as cvxpy's solver cache does), and the
    solution is read off cvxpy's variable offsets. :meth:`matches_cvxpy` checks at
    construction that the data equals what cvxpy itself builds, exactly, for random
    parameters; when it does not (another cvxpy version), :func:`direct_lp` returns None and
    the selector uses ``lp.solve``."""

    def __init__(self, lp: SurrogateLP) -> None:
        from cvxpy import settings as cps
        from cvxpy.cvxcore.python import canonInterface
        from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import (
            CLARABEL,
            dims_to_solver_cones,
        )

        self.lp = lp
        self._cl = CLARABEL
        self._s = cps
        data, _, _ = lp.problem.get_problem_data(cp.CLARABEL)
        pp = data[cps.PARAM_PROB]
        pp.reduced_A.cache(False)
        self._R = sp.csr_array(pp.reduced_A.reduced_mat)
        indices, indptr, shape = pp.reduced_A.problem_data_index
        m, n1 = int(shape[0]), int(shape[1])
        n = n1 - 1
        self.m, self.n = m, n
        cut = int(indptr[n])
        # columns 0..n-1 are A, column n the offset b (cvxpy: A x + b in the cones, and the
        # solver gets -A)
        self._a_idx = np.asarray(indices[:cut], np.int64)
        self._a_ptr = np.asarray(indptr[: n + 1], np.int64)
        self._cut = cut
        self._b_rows = np.asarray(indices[cut:], np.int64)
        self._q = np.asarray(data[cps.C], float)
        self._P = sp.triu(sp.csc_array((n, n))).tocsc()
        self._A: sp.csc_array | None = None
        self._cones = dims_to_solver_cones(data[CLARABEL.DIMS])
        # where each parameter's column-major values go in the parameter vector
        self._plan: list[tuple[int, int, str]] = []
        names = {lp.lo.id: "lo", lp.hi.id: "hi", lp.alpha.id: "alpha", lp.beta.id: "beta",
                 lp.cap.id: "cap"}
        self._const_col = -1
        for pid, col in pp.param_id_to_col.items():
            if pid in names:
                self._plan.append((int(col), int(pp.param_id_to_size[pid]), names[pid]))
            else:
                self._const_col = int(col)
        self._n_param = int(pp.total_param_size) + 1
        self._canon = canonInterface
        self._u_col = int(pp.var_id_to_col[lp.u.id])
        self._t_col = int(pp.var_id_to_col[lp.t.id])
        # Clarabel's in-place update keeps the equilibration of the data the solver was built
        # with, so the solver's history is part of the result: build it, as cvxpy's cache
        # was, on the data of SurrogateLP's compiling solve (all parameters zero)
        import clarabel

        z = np.zeros(lp.P)
        A0, b0, _ = self.data(z, z, np.zeros((lp.P, lp.S, lp.K)), np.zeros((lp.P, lp.S, lp.K)),
                              np.zeros((lp.P, lp.S)))
        self._solver: Any = clarabel.DefaultSolver(self._P, self._q, A0, b0, self._cones,
                                                   CLARABEL.parse_solver_opts(False, {}))
        self._solver.solve()
        self._A = A0

    def _param_vec(self, values: dict[str, np.ndarray]) -> np.ndarray:
        vec = np.zeros(self._n_param)
        for col, size, name in self._plan:
            vec[col: col + size] = values[name].flatten(order="F")
        if self._const_col >= 0:
            vec[self._const_col] = 1.0
        return vec

    def data(self, lo: np.ndarray, hi: np.ndarray, alpha: np.ndarray, beta: np.ndarray,
             cap: np.ndarray) -> tuple[sp.csc_array, np.ndarray, dict[str, np.ndarray]]:
        """Clarabel's ``A`` (m, n) CSC and ``b`` (m,) for these parameters (the shapes of
        :meth:`SurrogateLP.solve`), and the parameter values as cvxpy stores them."""
        P, S, K = self.lp.P, self.lp.S, self.lp.K
        vals = {"lo": np.asarray(lo, float).reshape(P), "hi": np.asarray(hi, float).reshape(P),
                "alpha": np.asarray(alpha, float).reshape(P * S, K),
                "beta": np.asarray(beta, float).reshape(P * S, K),
                "cap": np.asarray(cap, float).reshape(P * S)}
        flat = self._R @ self._param_vec(vals)
        A = self._A
        if A is None:
            A = sp.csc_array((-flat[: self._cut], self._a_idx, self._a_ptr),
                             shape=(self.m, self.n))
        else:
            # the fixed pattern: new values in place (Clarabel copies what it is given)
            np.negative(flat[: self._cut], out=A.data)
        b = np.zeros(self.m)
        b[self._b_rows] = flat[self._cut:]
        return A, b, vals

    def matches_cvxpy(self, trials: int = 3, seed: int = 0) -> bool:
        """Whether :meth:`data` equals cvxpy's own Clarabel data (same pattern, same values,
        bit for bit) for random parameter values (some zero, as in padded slots)."""
        from cvxpy import settings as cps

        lp = self.lp
        rng = np.random.default_rng(seed)
        P, S, K = lp.P, lp.S, lp.K
        for _ in range(trials):
            vals = [rng.uniform(0, 3, P), rng.uniform(3, 6, P),
                    rng.standard_normal((P, S, K)), rng.standard_normal((P, S, K)),
                    rng.uniform(0, 2, (P, S))]
            vals[2][rng.random((P, S, K)) < 0.3] = 0.0
            A, b, v = self.data(*vals)
            for par, name in ((lp.lo, "lo"), (lp.hi, "hi"), (lp.alpha, "alpha"),
                              (lp.beta, "beta"), (lp.cap, "cap")):
                par.value = v[name]
            ref, _, _ = lp.problem.get_problem_data(cp.CLARABEL)
            Ar = sp.csc_array(ref[cps.A])
            if not (Ar.shape == A.shape and np.array_equal(Ar.indptr, A.indptr)
                    and np.array_equal(Ar.indices, A.indices)
                    and np.array_equal(Ar.data, A.data)
                    and np.array_equal(np.asarray(ref[cps.B], float), b)
                    and np.array_equal(np.asarray(ref[cps.C], float), self._q)):
                return False
        return True

    def solve(self, lo: np.ndarray, hi: np.ndarray, alpha: np.ndarray, beta: np.ndarray,
              cap: np.ndarray) -> LPSolution:
        """:meth:`SurrogateLP.solve` (same arguments, same :class:`LPSolution`; raises
        ``cvxpy.error.SolverError`` where cvxpy does)."""
        import clarabel

        s = self._s
        A, b, vals = self.data(lo, hi, alpha, beta, cap)
        t0 = time.perf_counter()
        # cvxpy's solver cache: the previous solver updated in place when Clarabel allows it
        solver = self._solver
        if solver is not None and solver.is_data_update_allowed():
            # (the pattern of A is fixed, so the update cvxpy may find refused cannot happen)
            settings = self._cl.parse_solver_opts(False, {}, solver.get_settings())
            solver.update(P=self._P, q=self._q, A=A, b=b, settings=settings)
        else:
            solver = None
        if solver is None:
            solver = clarabel.DefaultSolver(self._P, self._q, A, b, self._cones,
                                            self._cl.parse_solver_opts(False, {}))
        res = solver.solve()
        self._solver = solver
        solve_ms = (time.perf_counter() - t0) * 1e3
        status = self._cl.STATUS_MAP.get(str(res.status), s.SOLVER_ERROR)
        if status in s.INACCURATE:
            warnings.warn("Solution may be inaccurate. Try another solver, adjusting the "
                          "solver settings, or solve with verbose=True for more information.",
                          stacklevel=2)
        if status in s.ERROR:
            raise cp.error.SolverError(
                "Solver 'CLARABEL' failed. Try another solver, or solve with verbose=True "
                "for more information.")
        P, S = self.lp.P, self.lp.S
        if status not in s.SOLUTION_PRESENT:
            return LPSolution(np.full(P, np.nan), np.full(P, -np.inf), status, solve_ms, 0.0)
        x = np.asarray(res.x, float)
        u = np.clip(x[self._u_col: self._u_col + P], vals["lo"], vals["hi"])
        value = x[self._t_col: self._t_col + P * S].reshape(P, S).mean(axis=1)
        return LPSolution(u, value, status, solve_ms, 0.0)


_DIRECT: weakref.WeakKeyDictionary[SurrogateLP, DirectLP | None] = weakref.WeakKeyDictionary()


def direct_lp(lp: SurrogateLP) -> DirectLP | None:
    """The process-wide :class:`DirectLP` of ``lp`` (built and checked against cvxpy's own
    data on first request), or None if the check fails (then ``lp.solve`` is used)."""
    if lp not in _DIRECT:
        try:
            d: DirectLP | None = DirectLP(lp)
        except (AttributeError, KeyError, TypeError, ValueError):
            d = None  # cvxpy's internals differ from the version this was written for
        _DIRECT[lp] = d if d is not None and d.matches_cvxpy() else None
    return _DIRECT[lp]


class SelectionMemo:
    """What one selection evaluates at the measured state, each point once, in few calls.

    A selection needs, in several places (the LP's re-check, the viable selector's snap and
    its successor values), the nominal-scenario rotation until the limit (rad) of the stay
    finger's contact and of auxiliary-finger contacts at ``state.pose`` with the object's
    axes and horizon ``horizon`` (rad), and the placement test
    (:func:`~gaitopt.primitives.common.placement_feasible`) of auxiliary-finger contacts.
    Both are point-wise, so they are memoized per ``(finger, elbow, u)``: :meth:`rotations`
    and :meth:`placeable` evaluate the missing points, plus the points announced with
    :meth:`hint_rotations` / :meth:`hint_placeable`, in one vectorized call (numpy's per-call
    overhead, not the arithmetic, dominates these small evaluations). :meth:`put` stores a
    rotation computed elsewhere by the same arithmetic (the nominal row, scenario 0, of
    :meth:`OursGraspSelect.rotations`: zero perturbation, the same inputs bit for bit)."""

    def __init__(self, hand: Hand, shape: Ellipse, state: HandState, direction: int,
                 horizon: float) -> None:
        self.hand, self.shape, self.state = hand, shape, state
        self.direction, self.horizon = int(direction), float(horizon)
        x, y, phi = (float(v) for v in state.pose)
        self._pose = (x, y, phi)
        # memos: finger -> {(elbow, u): R} and (finger, others, clearance) -> {(elbow, u): ok}
        self._ranges: dict[tuple[int, float], tuple[GraspDatabase,
                                                     list[tuple[float, float]]]] = {}
        self._rot: dict[int, dict[tuple[int, float], float]] = {}
        self._rot_hint: dict[int, list[tuple[int, float]]] = {}
        self._place: dict[tuple[int, tuple[int, ...], float], dict[tuple[int, float], bool]] = {}
        self._place_hint: dict[tuple[int, tuple[int, ...], float], list[tuple[int, float]]] = {}
        self._placed: set[tuple[int, tuple[int, ...], float]] = set()

    @staticmethod
    def _pairs(elbow: np.ndarray | float, u: np.ndarray | float) -> list[tuple[int, float]]:
        ul = np.atleast_1d(np.asarray(u, float)).tolist()
        ea = np.asarray(elbow, float)
        if ea.ndim == 0:
            return [(1 if ea > 0 else -1, v) for v in ul]
        return list(zip(np.where(ea > 0, 1, -1).tolist(), ul, strict=True))

    @staticmethod
    def _todo(memo: dict[tuple[int, float], Any], pairs: list[tuple[int, float]],
              hints: dict[Any, list[tuple[int, float]]], key: Any) -> list[tuple[int, float]]:
        """The requested points not in ``memo`` plus, if there are any, the hinted ones."""
        miss = [p for p in pairs if p not in memo]
        if not miss:
            return miss
        miss += [p for p in hints.pop(key, []) if p not in memo]
        return list(dict.fromkeys(miss))

    def ranges(self, db: GraspDatabase, u_stay: float) -> list[tuple[float, float]]:
        """:func:`~gaitopt.primitives.common.target_ranges` of ``db`` at ``u_stay`` (rad),
        memoized (a copy: callers may keep their list)."""
        key = (id(db), float(u_stay))
        if key not in self._ranges:
            self._ranges[key] = (db, target_ranges(db, u_stay))
        return list(self._ranges[key][1])

    def put(self, finger: int, elbow: int, u: float, R: float) -> None:
        """Store the rotation ``R`` (rad) of ``finger`` holding ``x(u)`` on branch ``elbow``."""
        self._rot.setdefault(int(finger), {})[(1 if elbow > 0 else -1, float(u))] = float(R)

    def hint_rotations(self, finger: int, elbow: np.ndarray | float,
                       u: np.ndarray | float) -> None:
        """Announce rotations that will be asked for: computed with the next evaluation."""
        self._rot_hint.setdefault(int(finger), []).extend(self._pairs(elbow, u))

    def rotations(self, finger: int, elbow: np.ndarray | float,
                  u: np.ndarray | float) -> np.ndarray:
        """Nominal rotations (n,) rad of ``finger`` holding ``x(u)`` (u (n,) rad) on branches
        ``elbow`` (+1/-1, scalar or (n,))."""
        f = int(finger)
        pairs = self._pairs(elbow, u)
        memo = self._rot.setdefault(f, {})
        todo = self._todo(memo, pairs, self._rot_hint, f)
        if todo:
            x, y, phi = self._pose
            R = rotation_until_limit(self.hand, f, np.array([p[0] for p in todo], float),
                                     np.array([p[1] for p in todo]), phi, self.direction,
                                     self.shape.a, self.shape.b, (x, y), horizon=self.horizon)
            memo.update(zip(todo, R.tolist(), strict=True))
        return np.array([memo[p] for p in pairs])

    def hint_placeable(self, finger: int, elbow: np.ndarray | float, u: np.ndarray | float,
                       others: list[int], clearance: float) -> None:
        """Announce placement tests that will be asked for (see :meth:`placeable`)."""
        key = (int(finger), tuple(int(k) for k in others), float(clearance))
        self._place_hint.setdefault(key, []).extend(self._pairs(elbow, u))

    def placeable(self, finger: int, elbow: np.ndarray | float, u: np.ndarray | float,
                  others: list[int], clearance: float) -> np.ndarray:
        """``placement_feasible(hand, shape, state, finger, elbow, u, others,
        clearance)[0]`` (n,) bool, memoized."""
        key = (int(finger), tuple(int(k) for k in others), float(clearance))
        memo = self._place.setdefault(key, {})
        if key not in self._placed:
            self._placed.add(key)
            # first request (the selector's grid): evaluated with the hinted points, only
            # those kept (nothing asks for a grid point twice)
            hints = list(dict.fromkeys(self._place_hint.pop(key, [])))
            uu = np.atleast_1d(np.asarray(u, float))
            ee = np.broadcast_to(np.asarray(elbow, float), uu.shape)
            n = uu.size
            if hints:
                ee = np.concatenate([ee, [float(p[0]) for p in hints]])
                uu = np.concatenate([uu, [p[1] for p in hints]])
            ok, _ = placement_feasible(self.hand, self.shape, self.state, key[0], ee, uu,
                                       list(key[1]), key[2])
            memo.update(zip(hints, ok[n:].tolist(), strict=True))
            return np.asarray(ok[:n])
        pairs = self._pairs(elbow, u)
        todo = self._todo(memo, pairs, self._place_hint, key)
        if todo:
            ok, _ = placement_feasible(self.hand, self.shape, self.state, key[0],
                                       np.array([p[0] for p in todo], float),
                                       np.array([p[1] for p in todo]), list(key[1]), key[2])
            memo.update(zip(todo, ok.tolist(), strict=True))
        return np.array([memo[p] for p in pairs], dtype=bool)

@dataclass(frozen=True)
class UncertaintyModel:
    """Estimate-error model of the object: standard deviations of the centre ``sigma_xy``
    (m), the angle ``sigma_phi`` (rad), the axes ``sigma_axes`` (relative); ``n_scenarios``
    scenarios including the nominal one; ``seed`` of the fixed draw."""

    sigma_xy: float = 1e-3
    sigma_phi: float = math.radians(1.0)
    sigma_axes: float = 0.01
    n_scenarios: int = 8
    seed: int = 0

    def sample(self) -> np.ndarray:
        """(S, 5) perturbations ``[dx, dy, dphi, da/a, db/b]``; row 0 is zero (nominal)."""
        for name in ("sigma_xy", "sigma_phi", "sigma_axes"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(name, v, "must be finite and >= 0", "UncertaintyModel")
        if int(self.n_scenarios) != self.n_scenarios or self.n_scenarios < 1:
            raise InputError("n_scenarios", self.n_scenarios, "must be an integer >= 1",
                             "UncertaintyModel")
        rng = np.random.default_rng(self.seed)
        z = np.clip(rng.standard_normal((self.n_scenarios, 5)), -2.0, 2.0)
        z[0] = 0.0
        sig = np.array([self.sigma_xy, self.sigma_xy, self.sigma_phi, self.sigma_axes,
                        self.sigma_axes])
        return z * sig


class OursGraspSelect:
    """Our Grasp Select for one (hand, object, friction angle). ``mu_deg`` in degrees.

    Options: ``N`` database intervals; ``uncertainty`` (:class:`UncertaintyModel`);
    ``grid_step`` (rad) of the candidate grid; ``horizon`` (rad) cap on predicted rotations;
    ``clearance`` (m) extra link clearance at the placement; ``pieces`` and ``edges``: slots of
    the LP (at most that many pieces / hull edges per piece and scenario).
    """

    def __init__(
        self,
        hand: Hand,
        shape: Ellipse,
        mu_deg: float,
        N: int = 64,
        uncertainty: UncertaintyModel | None = None,
        grid_step: float = math.radians(1.0),
        horizon: float = math.radians(150.0),
        clearance: float = 5e-4,
        pieces: int = 6,
        edges: int = 8,
        database: GraspDatabase | None = None,
    ) -> None:
        if not isinstance(shape, Ellipse):
            raise InputError("shape", shape, "our Grasp Select supports Ellipse objects", _SRC)
        self.hand = hand
        self.shape = shape
        self.mu_deg = check_mu_deg(mu_deg, _SRC)
        if not (math.isfinite(grid_step) and 0 < grid_step <= math.radians(10)):
            raise InputError("grid_step", grid_step, "must be in (0, 10 deg] (rad)", _SRC)
        if not (math.isfinite(horizon) and horizon > 0):
            raise InputError("horizon", horizon, "must be > 0 (rad)", _SRC)
        self.grid_step = float(grid_step)
        self.horizon = float(horizon)
        self.clearance = float(clearance)
        self.db = database if database is not None else GraspDatabase(shape, self.mu_deg, N)
        self.uncertainty = uncertainty or UncertaintyModel()
        self.scen = self.uncertainty.sample()
        self.S = self.scen.shape[0]
        for name, v in (("pieces", pieces), ("edges", edges)):
            if int(v) != v or v < 1:
                raise InputError(name, v, "must be an integer >= 1", _SRC)
        self.P = int(pieces)
        self.K = int(edges)
        # one compiled LP per number of pieces 1..P (the LP is separable over pieces, so the
        # one with exactly the used pieces has the same per-piece optimum as the padded one, and
        # solves 2-3x faster); compiled once per process and shared (no shape data in them)
        self.lps = [shared_lp(p, self.S, self.K) for p in range(1, self.P + 1)]
        self.lp = self.lps[-1]

    # ------------------------------------------------------------------ helpers
    def _scenario_arrays(self, pose: np.ndarray) -> tuple[np.ndarray, ...]:
        sc = self.scen
        cx = pose[0] + sc[:, 0]
        cy = pose[1] + sc[:, 1]
        ph = pose[2] + sc[:, 2]
        a = self.shape.a * (1.0 + sc[:, 3])
        b = self.shape.b * (1.0 + sc[:, 4])
        return np.stack([cx, cy], axis=-1), ph, a, b

    def rotations(self, state: HandState, finger: int, elbow: int | np.ndarray, u: np.ndarray,
                  direction: int, horizon: float | None = None) -> np.ndarray:
        """``R^s(u)`` (S, n) rad: rotation in ``direction`` until finger ``finger`` (branch
        ``elbow``, +1/-1 or one per point (n,)) holding ``x(u)`` (u (n,) rad) is limited, per
        scenario."""
        c, ph, a, b = self._scenario_arrays(np.asarray(state.pose, float))
        uu = np.asarray(u, float)[None, :]
        ee = np.asarray(elbow, float)
        ee = ee[None, :] if ee.ndim == 1 else ee
        return rotation_until_limit(
            self.hand, finger, ee, uu, ph[:, None], direction, a[:, None], b[:, None],
            c[:, None, :], horizon=self.horizon if horizon is None else horizon)

    def _recheck(self, state: HandState, stay: int, aux: int, direction: int, u_star: float,
                 e: int, ug: np.ndarray, R: np.ndarray, R_stay: np.ndarray,
                 min_rotation: float | None, judge: Judge | None,
                 nominal: SelectionMemo | None = None) -> float:
        """``u_star`` if the filter and ``min_rotation`` accept it (its nominal rotation
        recomputed exactly, or read from ``nominal``), else the best grid point of its piece
        (all of which passed)."""
        if nominal is not None:
            Ra = nominal.rotations(aux, float(e), np.array([u_star]))
        else:
            Ra = self.rotations(state, aux, e, np.array([u_star]), direction)[0]
        Rm = min(float(R_stay[0]), float(Ra[0]))
        ok = min_rotation is None or Rm >= min_rotation
        if ok and judge is not None:
            ok = bool(judge(np.array([u_star]), np.array([float(e)]), Ra, float(R_stay[0]))[0])
        if ok:
            return u_star
        vals = np.minimum(R, R_stay[:, None]).mean(axis=0)
        return float(ug[int(np.argmax(vals))]) % TWO_PI

    # ------------------------------------------------------------------ select
    def select(self, state: HandState, stay: int, aux: int, direction: int,
               min_rotation: float | None = None) -> GraspChoice | GraspFailure:
        """Choose the contact of ``aux`` (see the module docstring). ``direction`` is the sign
        of the demanded ``omega_dem = phi_dot`` (+1 / -1); ``min_rotation`` (rad, >= 0, or
        None): only targets whose nominal rotation until the next limit is at least that
        much. Returns :class:`GraspChoice` or a :class:`GraspFailure` (``no_fc_target``,
        ``none_reachable``, ``stay_limited``, ``short_rotation``)."""
        return self._select(state, stay, aux, direction, min_rotation, None)

    def nominal(self, state: HandState, direction: int) -> SelectionMemo | None:
        """The memo of one selection at ``state`` (:class:`SelectionMemo`; None on the
        reference path, ``FAST`` False)."""
        if not FAST:
            return None
        return SelectionMemo(self.hand, self.shape, state, direction, self.horizon)

    def _select(self, state: HandState, stay: int, aux: int, direction: int,
                min_rotation: float | None, judge: Judge | None,
                snap: Snap | None = None, snap_required: bool = False,
                nominal: SelectionMemo | None = None,
                prepare: Callable[[int, float, float], None] | None = None
                ) -> GraspChoice | GraspFailure:
        """:meth:`select` with an optional candidate filter ``judge(u (n,), elbow (n,),
        R_aux (n,), R_stay) -> allowed (n,) bool`` (nominal-scenario rotations, rad), applied
        to the placeable grid points before the pieces are formed and re-applied to the LP's
        optimum (a rejected optimum is replaced by the piece's best allowed grid point).
        Everything the filter rejects is out of the LP; if it rejects every placeable point
        the failure is ``not_allowed``. ``snap(u_star, elbow, lo, hi) -> u | None`` moves the
        LP's optimum of the piece ``[lo, hi]`` to a point of the caller's own (None: keep the
        re-checked optimum, or with ``snap_required`` go on to the next-best piece).
        ``nominal``: the caller's memo of nominal rotations (:meth:`nominal`; one is made
        here when None and ``FAST``), filled with the stay finger's and the LP optima's
        rotations and the grid's placements, so that the caller's snap and annotations reuse
        them; ``prepare(elbow, lo, hi)`` is called with the best piece right after the LP so
        that the caller can hint (:meth:`SelectionMemo.hint_rotations`) what its snap will
        ask for, evaluated then together with the optima."""
        t_start = time.perf_counter()
        if nominal is None:
            nominal = self.nominal(state, direction)
        if min_rotation is not None and not (math.isfinite(min_rotation) and min_rotation >= 0):
            raise InputError("min_rotation", min_rotation, "must be finite and >= 0 (rad)",
                             _SRC)
        release = check_select_args(state, self.hand, stay, aux, direction, _SRC)
        hand, shape = self.hand, self.shape
        u_stay = contact_u(shape, hand, state, stay)
        ranges = (nominal.ranges(self.db, u_stay) if nominal is not None
                  else target_ranges(self.db, u_stay))
        if not ranges:
            return GraspFailure("no_fc_target",
                                f"no FC target in the database for the stay finger {stay} at "
                                f"u = {u_stay:.4f} rad (mu = {self.mu_deg} deg)", stay, aux)
        R_stay = self.rotations(state, stay, elbow_of(state.theta[stay]),
                                np.array([u_stay]), direction)[:, 0]
        if nominal is not None:
            nominal.put(stay, elbow_of(state.theta[stay]), u_stay, float(R_stay[0]))
        if R_stay[0] <= 0.0:
            return GraspFailure("stay_limited",
                                f"the stay finger {stay} is itself limited at u = {u_stay:.4f}",
                                stay, aux)
        # the objective saturates at R_stay: look a little past its largest value only
        h_aux = min(self.horizon, float(R_stay.max()) + math.radians(30.0))
        others = [stay, release]
        cands: list[tuple[np.ndarray, np.ndarray, int, int]] = []  # (u, R (S, n), elbow, range)
        n_placeable = n_long = 0
        for ri, (lo, hi) in enumerate(ranges):
            n = max(2, math.ceil((hi - lo) / self.grid_step) + 1)
            eps = 1e-6 * (hi - lo)
            ug = np.linspace(lo + eps, hi - eps, n)
            # both elbow branches in one vectorized evaluation (rows: +1 then -1)
            u2 = np.concatenate([ug, ug]) % TWO_PI
            e2 = np.repeat([1.0, -1.0], n)
            if nominal is not None:
                ok2 = nominal.placeable(aux, e2, u2, others, self.clearance)
            else:
                ok2, _ = placement_feasible(hand, shape, state, aux, e2, u2, others,
                                            self.clearance)
            R2 = np.full((self.S, 2 * n), -1.0)
            if ok2.any():
                R2[:, ok2] = self.rotations(state, aux, e2[ok2], u2[ok2], direction,
                                            horizon=h_aux)
            n_placeable += int(ok2.sum())
            if min_rotation is not None and ok2.any():
                ok2 &= np.minimum(R2[0], R_stay[0]) >= min_rotation
            n_long += int(ok2.sum())
            if judge is not None and ok2.any():
                sel = np.nonzero(ok2)[0]
                ok2[sel] = judge(u2[sel], e2[sel], R2[0, sel], float(R_stay[0]))
            per_elbow = [(ok2[:n], R2[:, :n]), (ok2[n:], R2[:, n:])]
            # per grid point the better branch (nominal-feasible, best mean capped rotation)
            score = []
            for ok, R in per_elbow:
                sc_ = np.minimum(R, R_stay[:, None]).mean(axis=0)
                score.append(np.where(ok, sc_, -np.inf))
            best_e = np.where(score[0] >= score[1], 0, 1)
            feas = np.isfinite(np.maximum(score[0], score[1]))
            # maximal runs with the same branch
            k = 0
            while k < n:
                if not feas[k]:
                    k += 1
                    continue
                e_idx = best_e[k]
                k0 = k
                while k + 1 < n and feas[k + 1] and best_e[k + 1] == e_idx:
                    k += 1
                sl = slice(k0, k + 1)
                R = np.maximum(per_elbow[e_idx][1][:, sl], 0.0)
                cands.append((ug[sl], R, (1, -1)[e_idx], ri))
                k += 1
        if not cands and n_placeable and not n_long:
            return GraspFailure("short_rotation",
                                f"no reachable FC target of stay finger {stay} allows "
                                f"{math.degrees(min_rotation or 0.0):.2f} deg of rotation "
                                f"(stay finger's own: {math.degrees(float(R_stay[0])):.2f} deg)",
                                stay, aux)
        if not cands and n_long:
            return GraspFailure("not_allowed",
                                f"the candidate filter rejects all {n_long} placeable targets "
                                f"of stay finger {stay}", stay, aux)
        if not cands:
            return GraspFailure("none_reachable",
                                f"no FC target of stay finger {stay} (u = {u_stay:.4f} rad) is "
                                f"reachable by finger {aux} with clear links "
                                f"({len(ranges)} target range(s))", stay, aux)
        # keep the P most promising pieces (best sampled value)
        cap = R_stay[:, None]
        best_sample = [float(np.minimum(R, cap).mean(axis=0).max()) for _, R, _, _ in cands]
        order = np.argsort(best_sample)[::-1][: self.P]
        P, S, K = len(order), self.S, self.K
        lo_p = np.zeros(P)
        hi_p = np.zeros(P)
        alpha = np.zeros((P, S, K))
        beta = np.zeros((P, S, K))
        caps = np.zeros((P, S))
        for slot, ci in enumerate(order):
            ug, R, _, _ = cands[ci]
            lo_p[slot], hi_p[slot] = ug[0], ug[-1]
            caps[slot] = R_stay
            for s in range(S):
                if ug.size == 1:
                    al, be = np.zeros(1), np.array([R[s, 0]])
                else:
                    al, be = concave_envelope(ug, R[s], K)
                alpha[slot, s, : al.size], beta[slot, s, : al.size] = al, be
                alpha[slot, s, al.size:], beta[slot, s, al.size:] = al[-1], be[-1]
        lp = self.lps[P - 1]
        fast = direct_lp(lp) if nominal is not None else None
        sol = (fast or lp).solve(lo_p, hi_p, alpha, beta, caps)
        if sol.status not in ("optimal", "optimal_inaccurate"):
            return GraspFailure("solver", f"Clarabel status {sol.status}", stay, aux)
        n_used = len(order)
        ranking = np.argsort(sol.value[:n_used])[::-1]
        if nominal is not None and (judge is not None or min_rotation is not None):
            # every nominal rotation the re-check and the caller's annotations can ask for,
            # in one call: the optimum of every piece and the best grid samples of the best
            cand = order[ranking[0]]
            vals0 = np.minimum(cands[cand][1], R_stay[:, None]).mean(axis=0)
            top = np.argsort(vals0)[::-1][:3]
            if prepare is not None:
                prepare(cands[cand][2], float(cands[cand][0][0]), float(cands[cand][0][-1]))
            nominal.rotations(aux, np.concatenate([[cands[order[sl]][2] for sl in range(n_used)],
                                                   np.full(top.size, cands[cand][2])]),
                              np.concatenate([sol.u[:n_used] % TWO_PI,
                                              cands[cand][0][top] % TWO_PI]))
        tried = []
        for slot in ranking:
            ci = order[slot]
            ug, R, e, _ = cands[ci]
            u_star = float(sol.u[slot]) % TWO_PI
            if judge is not None or min_rotation is not None:
                u_star = self._recheck(state, stay, aux, direction, u_star, e, ug, R, R_stay,
                                       min_rotation, judge, nominal)
            if snap is not None:
                got_u = snap(u_star, e, float(ug[0]), float(ug[-1]))
                if got_u is None and snap_required:
                    tried.append(u_star)
                    continue
                u_star = u_star if got_u is None else float(got_u) % TWO_PI
            if not is_force_closure(u_stay, u_star, shape, self.mu_deg):
                tried.append(u_star)
                continue
            point = se2.transform(se2.g(*state.pose), shape.point(u_star))
            th = hand.ik(point, aux, e)
            if th is None:
                tried.append(u_star)
                continue
            alts = []
            for other in ranking:
                if other == slot:
                    continue
                oc = order[other]
                alts.append((float(sol.u[other]) % TWO_PI, cands[oc][2]))
            # plus the best grid samples of the chosen piece, as cheap fall-backs
            vals = np.minimum(R, R_stay[:, None]).mean(axis=0)
            for kk in np.argsort(vals)[::-1][:3]:
                alts.append((float(ug[kk]) % TWO_PI, e))
            # the nominal scenario's surrogate value at the choice (scenario 0 is the estimate)
            h0 = float(np.min(alpha[slot, 0] * sol.u[slot] + beta[slot, 0]))
            pred_nominal = min(float(R_stay[0]), h0)
            total_ms = (time.perf_counter() - t_start) * 1e3
            return GraspChoice(
                aux=aux, stay=stay, release=release, u=u_star, point=point, elbow=e,
                theta_target=th, predicted_rotation=float(sol.value[slot]),
                alternatives=tuple(alts),
                info={"solve_ms": sol.solve_ms, "compile_ms": sol.compile_ms,
                      "total_ms": total_ms, "pieces": len(cands), "ranges": len(ranges),
                      "u_stay": u_stay, "R_stay_nominal": float(R_stay[0]),
                      "predicted_nominal": pred_nominal,
                      "rejected": tried},
            )
        return GraspFailure("none_reachable",
                            f"the LP optima {tried} failed the FC / IK re-check", stay, aux)


@GRASP_SELECT.register("ours_myopic")
@GRASP_SELECT.register("ours")
def _make_ours(hand: Hand, shape: Ellipse, mu_deg: float, **options: object) -> OursGraspSelect:
    return OursGraspSelect(hand, shape, mu_deg, **options)  # type: ignore[arg-type]
