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
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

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
from gaitopt.primitives.surrogate import concave_envelope, shared_lp

__all__ = ["Judge", "OursGraspSelect", "Snap", "UncertaintyModel"]

_SRC = "GraspSelect(ours)"

#: candidate filter of :meth:`OursGraspSelect._select`: ``(u (n,) rad, elbow (n,) +1/-1,
#: R_aux (n,) rad, R_stay rad) -> allowed (n,) bool``
Judge = Callable[[np.ndarray, np.ndarray, np.ndarray, float], np.ndarray]
#: optimum mover of :meth:`OursGraspSelect._select`: ``(u_star, elbow, lo, hi) -> u | None``
Snap = Callable[[float, int, float, float], "float | None"]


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
                 min_rotation: float | None, judge: Judge | None) -> float:
        """``u_star`` if the filter and ``min_rotation`` accept it (its nominal rotation
        recomputed exactly), else the best grid point of its piece (all of which passed)."""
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

    def _select(self, state: HandState, stay: int, aux: int, direction: int,
                min_rotation: float | None, judge: Judge | None,
                snap: Snap | None = None, snap_required: bool = False
                ) -> GraspChoice | GraspFailure:
        """:meth:`select` with an optional candidate filter ``judge(u (n,), elbow (n,),
        R_aux (n,), R_stay) -> allowed (n,) bool`` (nominal-scenario rotations, rad), applied
        to the placeable grid points before the pieces are formed and re-applied to the LP's
        optimum (a rejected optimum is replaced by the piece's best allowed grid point).
        Everything the filter rejects is out of the LP; if it rejects every placeable point
        the failure is ``not_allowed``. ``snap(u_star, elbow, lo, hi) -> u | None`` moves the
        LP's optimum of the piece ``[lo, hi]`` to a point of the caller's own (None: keep the
        re-checked optimum, or with ``snap_required`` go on to the next-best piece)."""
        t_start = time.perf_counter()
        if min_rotation is not None and not (math.isfinite(min_rotation) and min_rotation >= 0):
            raise InputError("min_rotation", min_rotation, "must be finite and >= 0 (rad)",
                             _SRC)
        release = check_select_args(state, self.hand, stay, aux, direction, _SRC)
        hand, shape = self.hand, self.shape
        u_stay = contact_u(shape, hand, state, stay)
        ranges = target_ranges(self.db, u_stay)
        if not ranges:
            return GraspFailure("no_fc_target",
                                f"no FC target in the database for the stay finger {stay} at "
                                f"u = {u_stay:.4f} rad (mu = {self.mu_deg} deg)", stay, aux)
        R_stay = self.rotations(state, stay, elbow_of(state.theta[stay]),
                                np.array([u_stay]), direction)[:, 0]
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
            ok2, _ = placement_feasible(hand, shape, state, aux, e2, u2, others, self.clearance)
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
        sol = self.lps[P - 1].solve(lo_p, hi_p, alpha, beta, caps)
        if sol.status not in ("optimal", "optimal_inaccurate"):
            return GraspFailure("solver", f"Clarabel status {sol.status}", stay, aux)
        n_used = len(order)
        ranking = np.argsort(sol.value[:n_used])[::-1]
        tried = []
        for slot in ranking:
            ci = order[slot]
            ug, R, e, _ = cands[ci]
            u_star = float(sol.u[slot]) % TWO_PI
            if judge is not None or min_rotation is not None:
                u_star = self._recheck(state, stay, aux, direction, u_star, e, ug, R, R_stay,
                                       min_rotation, judge)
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
