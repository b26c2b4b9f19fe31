"""GRASP_SELECT restricted to the viability kernel (``"ours_viable"``).

The convex program of :class:`gaitopt.primitives.grasp_select.OursGraspSelect` (cvxpy +
Clarabel, DPP, expected rotation until the next limit over the scenarios) is kept unchanged;
only its decision set shrinks. Of the placeable FC targets on its grid (1 deg), a grid point
``(u, elbow)`` stays in the program only if the switch state it leads to is in the viability
kernel of :mod:`gaitopt.primitives.viability`: with the nominal rotations ``R_aux(u)`` and
``R_stay`` the selector computes anyway, the executor's stop ``stop(min(R_stay, R_aux))`` (the
1.5 deg early declaration and the 0.5 deg re-sampling, exactly), the finger that limits first
(released next), and so the next switch state ``(roles, elbow, u, phi + d stop)``, looked up in
the kernel. The pieces (maximal runs of allowed grid points) are the LP's intervals as before,
so the LP's optimum lies between allowed samples; it is re-checked exactly and, if its own
successor is not viable, replaced by the best allowed grid point of its piece. Finally the
optimum is *snapped* to the nearest contact of the kernel's grid (2 deg) in its piece that is
placeable (exact check, finger-finger included) and whose own successor is viable: the decision
stays the LP's up to one kernel cell (a piece holding no such contact is passed over for the
next-best piece), and every contact the closed loop holds is then exactly a kernel contact
(:mod:`gaitopt.primitives.viability`, "contacts on the grid"), so the kernel's prediction of
the next switch has no error in ``u``, only that of ``phi`` between grid angles. What the kernel
cannot see is checked exactly at the real switch by the inner selector: finger-finger
clearance of the placement (against the stay and the release finger at their measured angles),
reachability on the chosen branch, FC by Proposition 1.

Kernel contacts the LP's grid misses. The snap looks for kernel contacts one selector grid step
(1 deg) past either end of a piece (a piece ends at its last allowed grid point; Table II 5.2
had a one-point piece 1.2e-6 rad short of the only viable contact). When the LP has no piece
holding a viable contact at all (at the end of a database range every grid sample can fall in
the kernel cell below the last viable contact: Table II 2.3, fine non-robust kernel), the
selector picks directly among the kernel contacts (FC at its ``mu_deg``, placeable with the
other fingers, reachable, viable successor) the one with the largest expected rotation until
the next limit over the scenarios (``info["viability"] == "viable_direct"``).

Friction margins. The kernel is built with the targets of the true friction angle
(``kernel_mu_deg``); the executor's cascade (``gaitopt.sim.prims.FC_MARGINS``) calls this
selector at each fraction in ``mode="viable"`` first, so a viable target at the safer 0.7 mu is
preferred, a viable one at mu is taken over a non-viable one at 0.7 mu.

Fallback (``mode="fallback"``, or ``"auto"`` when nothing viable exists): the targets whose
rotation still achievable ``stop + W(next)`` (:class:`~gaitopt.primitives.viability.
ViabilityKernel` values: the longest path to a dead end) is within ``fallback_tol`` of the best,
then the same LP (the myopic choice restricted to the longest-surviving targets; with an empty
kernel this delays the stall as far as the model allows).

Database resolution. The grasp database of the selector and of the kernel has ``N = 180``
intervals (2 deg, the kernel's ``u`` grid), not the myopic selector's 64: a database target
range is certified FC for the whole interval of the stay contact, and at 64 intervals (5.6 deg)
those ranges are narrower than the pointwise FC set by enough that, for a = .065, b = 1.25a,
mu = 35 deg, no infinite gait is left in the model (0 viable states; 15 741 with 180).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gaitopt.core import se2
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
)
from gaitopt.primitives.grasp_select import Judge, OursGraspSelect, SelectionMemo, Snap
from gaitopt.primitives.limits import rotation_until_limit
from gaitopt.primitives.registry import GRASP_SELECT
from gaitopt.primitives.state import GraspChoice, GraspFailure, HandState
from gaitopt.primitives.viability import ViabilityKernel, viability_kernel

__all__ = ["ViableGraspSelect"]

_SRC = "GraspSelect(ours_viable)"
MODES = ("auto", "viable", "fallback")
#: offset (rad) that puts a snapped contact inside its database interval
_INSIDE = 1e-7
#: tolerance (rad) below a piece's lower end for a snapped contact
_LO_TOL = 1e-5


class ViableGraspSelect:
    """Our Grasp Select restricted to the viability kernel (module docstring), for one (hand,
    object, friction angle ``mu_deg`` in degrees).

    Options: ``kernel_mu_deg`` (deg) friction angle of the kernel's targets (default
    ``mu_deg``); ``limit_early``, ``resample``, ``min_advance`` (rad) of the executor model;
    ``n_u``, ``n_phi`` kernel grid; ``robust``: a choice needs both grid angles around its
    successor's angle viable (kernel and lookup); ``limit_tie`` (rad): where the two fingers'
    rotations until a limit are within it, the successor of either limit must be viable
    (:func:`~gaitopt.primitives.viability.viability_kernel`'s ``tie``; 0: the model's);
    ``aux_policy`` (M > 3): which auxiliary fingers the kernel must serve (the kernel's);
    ``fallback_tol`` (rad); ``N`` database intervals (selector and kernel); the rest goes to the
    inner :class:`OursGraspSelect`.
    """

    def __init__(self, hand: Hand, shape: Ellipse, mu_deg: float,
                 kernel_mu_deg: float | None = None, limit_early: float = math.radians(1.5),
                 resample: float = math.radians(0.5), min_advance: float = math.radians(1.0),
                 n_u: int = 180, n_phi: int = 360, robust: bool = True,
                 fallback_tol: float = math.radians(5.0), N: int = 180,
                 limit_tie: float = 0.0, aux_policy: Any = "any",
                 **inner_options: Any) -> None:
        self.hand, self.shape = hand, shape
        self.mu_deg = check_mu_deg(mu_deg, _SRC)
        self.kernel_mu_deg = self.mu_deg if kernel_mu_deg is None else check_mu_deg(
            kernel_mu_deg, _SRC)
        for name, v in (("limit_early", limit_early), ("resample", resample),
                        ("min_advance", min_advance), ("fallback_tol", fallback_tol),
                        ("limit_tie", limit_tie)):
            if not (math.isfinite(v) and v >= 0):
                raise InputError(name, v, "must be finite and >= 0 (rad)", _SRC)
        self.early, self.resample = float(limit_early), float(resample)
        self.min_advance, self.fallback_tol = float(min_advance), float(fallback_tol)
        self.limit_tie = float(limit_tie)
        #: which fingers the strategy may place (M > 3; the kernel's ``aux_policy``)
        self.aux_policy = aux_policy
        self.n_u, self.n_phi, self.robust, self.N = int(n_u), int(n_phi), bool(robust), int(N)
        self.inner = OursGraspSelect(hand, shape, self.mu_deg, N=self.N, **inner_options)
        self.db = self.inner.db
        self.clearance = self.inner.clearance
        self._kernels: dict[int, ViabilityKernel] = {}

    def kernel(self, direction: int) -> ViabilityKernel:
        """The (process-cached) kernel for ``direction`` (+1/-1)."""
        k = self._kernels.get(direction)
        if k is None:
            k = self._kernels[direction] = self._kernel(direction)
        return k

    def _kernel(self, direction: int) -> ViabilityKernel:
        return viability_kernel(self.hand, self.shape, self.kernel_mu_deg, direction,
                                early=self.early, resample=self.resample,
                                min_advance=self.min_advance, clearance=self.clearance,
                                n_u=self.n_u, n_phi=self.n_phi, n_db=self.N,
                                robust=self.robust, tie=self.limit_tie,
                                aux_policy=self.aux_policy)

    def successors(self, state: HandState, stay: int, aux: int, direction: int,
                   u: np.ndarray, elbow: np.ndarray,
                   R_aux: np.ndarray | None = None,
                   nominal: SelectionMemo | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(stop, W_next)`` (n,) rad for landing ``aux`` on ``(u, elbow)`` (n,) at ``state``
        (nominal rotations computed when ``R_aux`` is not given, read from the selection's
        memo ``nominal`` when given)."""
        k = self.kernel(direction)
        u_s = contact_u(self.shape, self.hand, state, stay)
        e_s = elbow_of(state.theta[stay])
        x, y, phi = (float(v) for v in state.pose)
        uu = np.asarray(u, float)
        ee = np.asarray(elbow, float)
        if nominal is not None:
            R_s = float(nominal.rotations(stay, float(e_s), u_s)[0])
            if R_aux is None:
                R_aux = nominal.rotations(aux, ee, uu)
            return k.successor_value(stay, aux, e_s, u_s, phi, ee, uu, R_s,
                                     np.asarray(R_aux), self.robust)
        R_s = float(rotation_until_limit(self.hand, stay, e_s, u_s, phi, direction,
                                         self.shape.a, self.shape.b, (x, y),
                                         horizon=self.inner.horizon))
        if R_aux is None:
            R_aux = rotation_until_limit(self.hand, aux, ee, uu, phi, direction, self.shape.a,
                                         self.shape.b, (x, y), horizon=self.inner.horizon)
        return k.successor_value(stay, aux, e_s, u_s, phi, ee, uu, R_s, np.asarray(R_aux),
                                 self.robust)

    def select(self, state: HandState, stay: int, aux: int, direction: int,
               min_rotation: float | None = None, mode: str = "auto"
               ) -> GraspChoice | GraspFailure:
        """Grasp Select restricted to the kernel; same contract as
        :meth:`OursGraspSelect.select` plus ``mode``: ``"viable"`` (only targets with a viable
        successor; else the failure ``not_viable``), ``"fallback"`` (the longest-surviving
        targets), ``"auto"`` (viable, else fallback)."""
        if mode not in MODES:
            raise InputError("mode", mode, f"valid: {', '.join(MODES)}", _SRC)
        release = check_select_args(state, self.hand, stay, aux, direction, _SRC)
        k = self.kernel(direction)
        u_s = contact_u(self.shape, self.hand, state, stay)
        e_s = elbow_of(state.theta[stay])
        phi = float(state.pose[2])
        best_j = [-np.inf]
        # nominal rotations of this selection, shared by the LP's re-check, the snap and the
        # annotations (None: the reference path recomputes them where they are used)
        nominal = self.inner.nominal(state, direction)

        def values(u: np.ndarray, e: np.ndarray, Ra: np.ndarray, Rs: float) -> np.ndarray:
            stop, W = k.successor_value(stay, aux, e_s, u_s, phi, e, u, Rs, Ra, self.robust)
            J = np.where(stop >= self.min_advance, stop + W, -np.inf)
            fin = J[np.isfinite(J)]
            if fin.size:
                best_j[0] = max(best_j[0], float(fin.max()))
            return np.asarray(J)

        def viable(u: np.ndarray, e: np.ndarray, Ra: np.ndarray, Rs: float) -> np.ndarray:
            return np.asarray(np.isposinf(values(u, e, Ra, Rs)))

        du = TWO_PI / k.n_u
        x0, y0 = float(state.pose[0]), float(state.pose[1])
        release_ = release
        others = [stay, release]

        def kernel_contacts(lo: float, hi: float) -> np.ndarray:
            # the kernel's contacts in [lo, hi] (just inside their database interval),
            # widened by one step of the selector's grid on both sides: a piece ends at its
            # last allowed grid point, and the kernel contact next to it can lie a hair
            # outside (a one-point piece at 180 - 1.2e-6 rad held no contact at all, Table II
            # 5.2)
            tol = _LO_TOL + self.inner.grid_step
            ks = np.arange(math.ceil((lo - tol) / du), math.floor((hi + tol - _INSIDE) / du) + 1)
            return np.asarray((ks * du + _INSIDE) % TWO_PI)

        prepare = None
        if nominal is not None:
            memo = nominal
            # the snap's placement tests join the grid's (every kernel contact of the target
            # ranges, both branches), its rotations the LP optima's (the best piece's
            # placeable kernel contacts): one vectorized call each instead of one more
            for lo_r, hi_r in memo.ranges(self.db, u_s):
                uk = kernel_contacts(lo_r, hi_r)
                memo.hint_placeable(aux, np.repeat([1.0, -1.0], uk.size), np.concatenate([uk, uk]),
                                    others, self.clearance)

            def prepare(e: int, lo: float, hi: float) -> None:
                uk = kernel_contacts(lo, hi)
                if uk.size:
                    uk = uk[memo.placeable(aux, float(e), uk, others, self.clearance)]
                    memo.hint_rotations(aux, float(e), uk)

        def snapper(judge: Judge) -> Snap:
            def snap(u_star: float, e: int, lo: float, hi: float) -> float | None:
                # the kernel's contacts in the piece (kernel_contacts), each re-checked
                # exactly: placement and the judge here, FC by the caller
                uk = kernel_contacts(lo, hi)
                if uk.size == 0:
                    return None
                if nominal is not None:
                    ok = nominal.placeable(aux, float(e), uk, others, self.clearance)
                else:
                    ok, _ = placement_feasible(self.hand, self.shape, state, aux,
                                               np.full(uk.size, float(e)),
                                               np.asarray(uk, float), [stay, release_],
                                               self.clearance)
                uk = uk[ok]
                if uk.size == 0:
                    return None
                if nominal is not None:
                    Ra = nominal.rotations(aux, float(e), uk)
                    Rs = float(nominal.rotations(stay, float(e_s), u_s)[0])
                else:
                    Ra = rotation_until_limit(self.hand, aux, float(e), uk, phi, direction,
                                              self.shape.a, self.shape.b, (x0, y0),
                                              horizon=self.inner.horizon)
                    Rs = float(rotation_until_limit(self.hand, stay, e_s, u_s, phi, direction,
                                                    self.shape.a, self.shape.b, (x0, y0),
                                                    horizon=self.inner.horizon))
                good = judge(uk, np.full(uk.size, float(e)), Ra, Rs)
                if min_rotation is not None:
                    good &= np.minimum(Ra, Rs) >= min_rotation
                if not good.any():
                    return None
                cand = uk[good]
                dist = np.abs((cand - u_star + math.pi) % TWO_PI - math.pi)
                return float(cand[int(np.argmin(dist))])
            return snap

        got: GraspChoice | GraspFailure
        kind = "viable"
        if mode in ("auto", "viable"):
            got = self.inner._select(state, stay, aux, direction, min_rotation, viable,
                                     snapper(viable), snap_required=True, nominal=nominal,
                                     prepare=prepare)
            if isinstance(got, GraspFailure) and (
                    got.reason == "not_allowed" or (got.reason == "none_reachable"
                                                    and "re-check" in got.detail)):
                # the LP's pieces hold no viable contact; the kernel's own contacts may (at
                # the end of a target range the selector's grid samples fall in the kernel
                # cell below the last viable contact)
                direct = self._direct(state, stay, aux, release, direction, min_rotation, viable)
                got = direct if direct is not None else GraspFailure(
                    "not_viable", f"no target of stay finger {stay} leads to a viable switch "
                    f"state ({got.detail})", stay, aux)
                if direct is not None:
                    kind = "viable_direct"
            if mode == "viable" or isinstance(got, GraspChoice) or got.reason != "not_viable":
                return self._finish(got, state, stay, aux, release, direction, kind, k,
                                    nominal)
        kind = "fallback"
        if mode == "fallback":
            # one pass to find the best value, nothing allowed (no LP solve)
            def record(u: np.ndarray, e: np.ndarray, Ra: np.ndarray, Rs: float) -> np.ndarray:
                values(u, e, Ra, Rs)
                return np.zeros(u.shape, dtype=bool)

            self.inner._select(state, stay, aux, direction, min_rotation, record,
                               nominal=nominal)
        thr = best_j[0] - self.fallback_tol

        def longest(u: np.ndarray, e: np.ndarray, Ra: np.ndarray, Rs: float) -> np.ndarray:
            return np.asarray(values(u, e, Ra, Rs) >= thr)

        if not np.isfinite(thr):
            got = self.inner._select(state, stay, aux, direction, min_rotation, None,
                                     nominal=nominal)
        else:
            got = self.inner._select(state, stay, aux, direction, min_rotation, longest,
                                     snapper(longest), nominal=nominal, prepare=prepare)
        return self._finish(got, state, stay, aux, release, direction, kind, k, nominal)

    def _direct(self, state: HandState, stay: int, aux: int, release: int, direction: int,
                min_rotation: float | None, judge: Judge) -> GraspChoice | None:
        """The best kernel contact (grid ``u_k`` + a hair, both elbows) that is FC with the
        stay contact (Proposition 1 at this selector's ``mu_deg``), placeable with the other
        fingers at their measured angles, reachable by IK, and accepted by ``judge``
        (viable successor, ``min_advance``), ranked by the expected rotation until the next
        limit over the scenarios (the LP's objective on a finite set); None if there is
        none. Used only when the LP's pieces hold no viable contact."""
        k = self.kernel(direction)
        u_s = contact_u(self.shape, self.hand, state, stay)
        uk = np.concatenate([k.us, k.us]) + _INSIDE
        ek = np.repeat([1.0, -1.0], k.n_u)
        fc = np.asarray(is_force_closure(u_s, uk, self.shape, self.mu_deg), dtype=bool)
        if not fc.any():
            return None
        uk, ek = uk[fc], ek[fc]
        ok, _ = placement_feasible(self.hand, self.shape, state, aux, ek, uk, [stay, release],
                                   self.clearance)
        if not ok.any():
            return None
        uk, ek = uk[ok], ek[ok]
        e_s = elbow_of(state.theta[stay])
        R_stay = self.inner.rotations(state, stay, e_s, np.array([u_s]), direction)[:, 0]
        R_aux = self.inner.rotations(state, aux, ek, uk, direction)
        good = np.asarray(judge(uk, ek, R_aux[0], float(R_stay[0])), dtype=bool)
        if min_rotation is not None:
            good &= np.minimum(R_aux[0], R_stay[0]) >= min_rotation
        if not good.any():
            return None
        val = np.where(good, np.minimum(R_aux, R_stay[:, None]).mean(axis=0), -np.inf)
        x, y, phi = (float(v) for v in state.pose)
        for i in np.argsort(-val, kind="stable"):
            if not np.isfinite(val[i]):
                break
            e = int(ek[i])
            point = se2.transform(se2.g(x, y, phi), self.shape.point(float(uk[i])))
            th = self.hand.ik(point, aux, e)
            if th is None:
                continue
            alts = tuple((float(uk[j]), int(ek[j])) for j in np.argsort(-val, kind="stable")
                         if j != i and np.isfinite(val[j]))[:5]
            return GraspChoice(aux=aux, stay=stay, release=release, u=float(uk[i]),
                               point=point, elbow=e, theta_target=th,
                               predicted_rotation=float(val[i]), alternatives=alts,
                               info={"u_stay": u_s, "R_stay_nominal": float(R_stay[0]),
                                     "predicted_nominal": float(min(R_aux[0, i], R_stay[0])),
                                     "direct_candidates": int(good.sum())})
        return None

    def _finish(self, got: GraspChoice | GraspFailure, state: HandState, stay: int, aux: int,
                release: int, direction: int, kind: str, k: ViabilityKernel,
                nominal: SelectionMemo | None = None) -> GraspChoice | GraspFailure:
        """Annotate a choice: the value of its successor, alternatives re-ordered with the
        viable ones first (Finger Move tries them in order when a placement fails);
        ``nominal``: the selection's memo of nominal rotations."""
        if not isinstance(got, GraspChoice):
            return got
        alts = list(got.alternatives)
        u = np.array([got.u] + [float(a[0]) for a in alts])
        e = np.array([float(got.elbow)] + [float(a[1]) for a in alts])
        stop, W = self.successors(state, stay, aux, direction, u, e, nominal=nominal)
        u_s = contact_u(self.shape, self.hand, state, stay)
        if nominal is not None:
            # one vectorized FC test (the same point-wise arithmetic as the scalar one)
            fc = np.zeros(u.size, dtype=bool)
            fc[1:] = np.asarray(is_force_closure(u_s, u[1:], self.shape, self.mu_deg), dtype=bool)
            good = [i for i in range(1, u.size)
                    if np.isposinf(W[i]) and stop[i] >= self.min_advance and fc[i]]
        else:
            good = [i for i in range(1, u.size) if np.isposinf(W[i])
                    and stop[i] >= self.min_advance
                    and is_force_closure(u_s, float(u[i]), self.shape, self.mu_deg)]
        rest = [i for i in range(1, u.size) if i not in good]
        new_alts = tuple(alts[i - 1] for i in good + rest)
        info = dict(got.info)
        info.update({"viability": kind, "next_value_deg": math.degrees(float(W[0])),
                     "predicted_stop_deg": math.degrees(float(stop[0])),
                     "kernel_build_s": k.build_s, "kernel_viable": k.stats.get("viable", 0),
                     "viable_alternatives": len(good)})
        return GraspChoice(got.aux, got.stay, got.release, got.u, got.point, got.elbow,
                           got.theta_target, got.predicted_rotation, new_alts, info)


@GRASP_SELECT.register("ours_viable")
def _make_viable(hand: Hand, shape: Ellipse, mu_deg: float,
                 **options: Any) -> ViableGraspSelect:
    return ViableGraspSelect(hand, shape, mu_deg, **options)
