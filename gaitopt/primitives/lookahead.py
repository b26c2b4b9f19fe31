"""GRASP_SELECT with a one-switch lookahead around our convex selector (``"ours_lookahead"``).

Why. :class:`gaitopt.primitives.grasp_select.OursGraspSelect` is myopic: it maximizes the
rotation until the *next* limit. A grasp can be the best for that rotation and still leave the
hand, at that next limit, with no force-closure target the free finger can reach (a dead end:
``none_reachable`` at the following switch, which stops the gait).

Formulation. Let ``C`` be the candidate contacts of the auxiliary finger: the inner (myopic)
choice followed by its ``alternatives`` (best first), at most ``k`` of them, plus ``spread``
contacts evenly spaced over the placeable FC targets (the alternatives cluster round the myopic
optimum; Table II row 1's dead end is escaped only from another part of the target set), each
re-checked at
the current state (FC by Proposition 1 with the selector's ``mu_deg``; reachable on its elbow
branch with clear links, :func:`gaitopt.primitives.common.placement_feasible`). For every
candidate ``c``:

1. *predict the switch*: ``aux`` on ``x(u_c)``, ``release`` off;
2. *simulate Manipulate* (:func:`gaitopt.primitives.manipulate.manipulate`, eq. (4)) with
   ``(stay, aux)`` in the demanded direction until a limit: rotation ``R1_c``;
3. *predict the next measured state*: ``limit_early`` (rad) of rotation before that limit
   (the executor declares a planned limit that early, ``gaitopt.sim.api.LIMIT_EARLY_DEG``), the
   fingertips on their body-fixed contacts (the closed-form solution of eq. (4),
   :func:`gaitopt.primitives.limits.finger_margins`);
4. *next switch*: the limited finger of ``(stay, aux)`` is released, the other stays, the
   finger released now is the next auxiliary; the inner selector is called on that state
   (with the friction angles ``next_mu_deg`` in order, the first that admits a target, as the
   executor's friction-margin fall-back does): feasible iff it returns a
   :class:`GraspChoice`, with predicted rotation ``R2_c``.

Depth. With ``depth = d > 1`` the next switch is judged by a lookahead of depth ``d - 1``
(``deep_k`` alternatives and ``deep_spread`` spread candidates per level): feasible iff that
selector finds a target whose own next switch is feasible. The cost multiplies per level.

Choice: among the candidates with a feasible next switch, the largest two-step rotation
``J_c = (R1_c - limit_early) + R2_c`` (ties: the earlier candidate in the inner ranking). If
no candidate has a feasible next switch, the myopic choice (unchanged). A Manipulate that ends
on its horizon without a limit counts as feasible with ``R2 = 0``. Everything is
deterministic (the inner selector's scenarios are drawn from a fixed seed; no randomness here).

Cost. One inner selection plus, per candidate, one Manipulate (DOP853 with event location)
and up to ``len(next_mu_deg)`` inner selections: about ``(k + spread + 1) x`` the myopic
time plus ``k + spread`` Manipulates. The info dict carries ``lookahead_ms`` and the
per-candidate outcome.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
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
    target_ranges,
)
from gaitopt.primitives.grasp_select import OursGraspSelect
from gaitopt.primitives.limits import finger_margins
from gaitopt.primitives.manipulate import manipulate
from gaitopt.primitives.registry import GRASP_SELECT
from gaitopt.primitives.state import GraspChoice, GraspFailure, HandState

__all__ = ["LookaheadGraspSelect", "Outlook"]

_SRC = "GraspSelect(ours_lookahead)"


@dataclass(frozen=True)
class Outlook:
    """What the lookahead predicts for one candidate ``(u, elbow)`` (rad, +1/-1).

    ``theta_target`` (2,) rad of the auxiliary finger; ``rotation`` ``R1`` (rad, >= 0) until
    the next limit by Manipulate; ``reason`` Manipulate's stop reason; ``next_ok`` whether the
    following switch has a target; ``next_rotation`` ``R2`` (rad; 0 when not ok);
    ``next_reason`` ``"ok"`` or the inner selector's failure reason; ``next_state`` the
    predicted state of the next switch with its ``(stay, aux)`` (None when Manipulate hit its
    horizon)."""

    u: float
    elbow: int
    theta_target: np.ndarray
    rotation: float
    reason: str
    next_ok: bool
    next_rotation: float
    next_reason: str
    next_state: HandState | None
    next_roles: tuple[int, int] | None

    def score(self, early: float) -> float:
        """Two-step rotation ``max(R1 - early, 0) + R2`` (rad)."""
        return max(self.rotation - early, 0.0) + self.next_rotation


class LookaheadGraspSelect:
    """Our Grasp Select with a one-switch lookahead (module docstring) for one (hand, object,
    friction angle ``mu_deg`` in degrees).

    Options: ``k`` candidates looked at (>= 1); ``limit_early`` (rad) how early the executor
    declares a limit; ``next_mu_deg`` friction angles (deg) tried in order for the next
    switch (default: ``(mu_deg,)``); ``max_rotation`` (rad) Manipulate's horizon; the remaining
    options go to the inner :class:`OursGraspSelect`.
    """

    def __init__(self, hand: Hand, shape: Ellipse, mu_deg: float, k: int = 6,
                 limit_early: float = math.radians(1.5),
                 next_mu_deg: Sequence[float] | None = None,
                 max_rotation: float = 2 * math.pi, spread: int = 8, depth: int = 1,
                 deep_k: int = 2, deep_spread: int = 4, **inner_options: Any) -> None:
        self.hand, self.shape = hand, shape
        self.mu_deg = check_mu_deg(mu_deg, _SRC)
        if int(k) != k or k < 1:
            raise InputError("k", k, "must be an integer >= 1", _SRC)
        if not (math.isfinite(limit_early) and limit_early >= 0):
            raise InputError("limit_early", limit_early, "must be finite and >= 0 (rad)", _SRC)
        if not (math.isfinite(max_rotation) and max_rotation > 0):
            raise InputError("max_rotation", max_rotation, "must be > 0 (rad)", _SRC)
        for name, v in (("depth", depth), ("deep_k", deep_k)):
            if int(v) != v or v < 1:
                raise InputError(name, v, "must be an integer >= 1", _SRC)
        if int(deep_spread) != deep_spread or deep_spread < 0:
            raise InputError("deep_spread", deep_spread, "must be an integer >= 0", _SRC)
        self.depth, self.deep_k, self.deep_spread = int(depth), int(deep_k), int(deep_spread)
        if int(spread) != spread or spread < 0:
            raise InputError("spread", spread, "must be an integer >= 0", _SRC)
        self.k = int(k)
        self.spread = int(spread)
        self.early = float(limit_early)
        self.max_rotation = float(max_rotation)
        self._inner_options = inner_options
        self.inner = OursGraspSelect(hand, shape, self.mu_deg, **inner_options)
        mus = [self.mu_deg] if next_mu_deg is None else [
            check_mu_deg(m, _SRC) for m in next_mu_deg]
        if not mus:
            raise InputError("next_mu_deg", next_mu_deg, "must name at least one angle", _SRC)
        self.check_mus = tuple(mus)
        self._checkers: dict[float, Any] = {}
        self.clearance = self.inner.clearance

    # ------------------------------------------------------------------ pieces
    def _checker(self, mu: float) -> Any:
        """The selector that judges the next switch at friction angle ``mu``: the inner one
        (depth 1) or a lookahead of depth ``depth - 1`` with ``deep_k`` / ``deep_spread``."""
        if mu not in self._checkers:
            if self.depth > 1:
                self._checkers[mu] = LookaheadGraspSelect(
                    self.hand, self.shape, mu, k=self.deep_k, limit_early=self.early,
                    next_mu_deg=self.check_mus, max_rotation=self.max_rotation,
                    spread=self.deep_spread, depth=self.depth - 1, deep_k=self.deep_k,
                    deep_spread=self.deep_spread, **self._inner_options)
            elif mu == self.mu_deg:
                self._checkers[mu] = self.inner
            else:
                self._checkers[mu] = OursGraspSelect(self.hand, self.shape, mu,
                                                     **self._inner_options)
        return self._checkers[mu]

    def next_switch(self, state: HandState, stay: int, aux: int,
                    direction: int) -> GraspChoice | GraspFailure:
        """The judging selector (:meth:`_checker`) at the friction angles ``next_mu_deg`` in
        order, as the executor's fall-back does: the first that returns a choice decides
        (depth > 1: a choice that is itself a dead end is the failure ``dead_end``), else the
        last failure."""
        got: GraspChoice | GraspFailure = GraspFailure("no_fc_target", "no angle", stay, aux)
        for mu in self.check_mus:
            got = self._checker(mu).select(state, stay, aux, direction)
            if isinstance(got, GraspChoice):
                if got.info.get("lookahead") == "fallback_myopic":
                    # depth > 1: a target exists but every one leads to a dead end
                    return GraspFailure("dead_end", "every target's next switch fails",
                                        stay, aux)
                return got
            if got.reason not in ("no_fc_target", "none_reachable"):
                return got
        return got

    def outlook(self, state: HandState, stay: int, aux: int, release: int, direction: int,
                u: float, elbow: int) -> Outlook | None:
        """Predict candidate ``(u, elbow)`` (module docstring, steps 1-4); None if it is not
        FC or not placeable at ``state``."""
        hand, shape = self.hand, self.shape
        u = float(u) % TWO_PI
        u_stay = contact_u(shape, hand, state, stay)
        if not is_force_closure(u_stay, u, shape, self.mu_deg):
            return None
        ok, _ = placement_feasible(hand, shape, state, aux, np.array([float(elbow)]),
                                   np.array([u]), [stay, release], self.clearance)
        if not ok[0]:
            return None
        point = se2.transform(se2.g(*state.pose), shape.point(u))
        th = hand.ik(point, aux, int(elbow))
        if th is None:
            return None
        M = state.M
        theta = np.array(state.theta, float)
        theta[aux] = th
        p = np.array(state.p, bool)
        p[aux], p[release] = True, False
        us = np.full(M, np.nan) if state.u is None else np.array(state.u, float)
        us[stay], us[aux], us[release] = u_stay, u, np.nan
        placed = HandState(theta=theta, p=p, pose=state.pose, u=us)
        res = manipulate(hand, shape, placed, (stay, aux), float(direction),
                         max_rotation=self.max_rotation)
        R1 = abs(float(res.rotation))
        if res.reason != "limit":
            return Outlook(u, int(elbow), th, R1, res.reason, True, 0.0, "no_limit", None, None)
        # the next measured state: limit_early before the limit, contacts body-fixed
        phi_e = state.phi + direction * max(R1 - self.early, 0.0)
        theta_e = np.array(theta)
        for f in (stay, aux):
            m = finger_margins(hand, f, elbow_of(theta[f]), us[f], phi_e, shape.a, shape.b,
                               np.asarray(state.pose[:2], float))
            if not np.all(np.isfinite(m.theta)):
                return Outlook(u, int(elbow), th, R1, res.reason, False, 0.0, "unreachable",
                               None, None)
            theta_e[f] = m.theta
        nxt_state = HandState(theta=theta_e, p=p,
                              pose=(float(state.pose[0]), float(state.pose[1]), phi_e), u=us)
        limited = [f for f in (stay, aux) if res.limits[f]]
        # the executor releases the limited finger (the larger index if both are limited)
        rel2 = max(limited) if limited else aux
        stay2 = aux if rel2 == stay else stay
        got = self.next_switch(nxt_state, stay2, release, direction)
        if isinstance(got, GraspChoice):
            return Outlook(u, int(elbow), th, R1, res.reason, True,
                           float(got.predicted_rotation), "ok", nxt_state, (stay2, release))
        return Outlook(u, int(elbow), th, R1, res.reason, False, 0.0, got.reason, nxt_state,
                       (stay2, release))

    def spread_candidates(self, state: HandState, stay: int, aux: int,
                          release: int) -> list[tuple[float, int]]:
        """``spread`` contacts (u rad, elbow) evenly spaced (by rank) over the placeable
        points of the FC target ranges of ``stay``, on the inner selector's grid: the
        myopic alternatives all sit near the myopic optimum, and the escape from a dead end
        can lie in another part of the target set."""
        if self.spread == 0:
            return []
        u_stay = contact_u(self.shape, self.hand, state, stay)
        ug_all = []
        for lo, hi in target_ranges(self.inner.db, u_stay):
            n = max(2, math.ceil((hi - lo) / self.inner.grid_step) + 1)
            eps = 1e-6 * (hi - lo)
            ug_all.append(np.linspace(lo + eps, hi - eps, n))
        if not ug_all:
            return []
        ug = np.concatenate(ug_all) % TWO_PI
        u2 = np.concatenate([ug, ug])
        e2 = np.repeat([1.0, -1.0], ug.size)
        ok, _ = placement_feasible(self.hand, self.shape, state, aux, e2, u2, [stay, release],
                                   self.clearance)
        idx = np.nonzero(ok)[0]
        if idx.size == 0:
            return []
        pick = np.unique(np.round(np.linspace(0, idx.size - 1, min(self.spread, idx.size))))
        return [(float(u2[idx[int(j)]]), int(e2[idx[int(j)]])) for j in pick]

    # ------------------------------------------------------------------ select
    def select(self, state: HandState, stay: int, aux: int, direction: int,
               min_rotation: float | None = None) -> GraspChoice | GraspFailure:
        """Grasp Select with lookahead (module docstring); same contract as
        :meth:`OursGraspSelect.select` (``min_rotation`` rad: only candidates whose predicted
        rotation ``R1`` is at least that, else ``short_rotation``)."""
        t0 = time.perf_counter()
        release = check_select_args(state, self.hand, stay, aux, direction, _SRC)
        first = self.inner.select(state, stay, aux, direction, min_rotation=min_rotation)
        if not isinstance(first, GraspChoice):
            return first
        cands: list[tuple[float, int]] = []
        seen: set[tuple[float, int]] = set()
        for u, e in ((first.u, first.elbow), *first.alternatives):
            key = (round(float(u) % TWO_PI, 6), int(e))
            if key not in seen:
                seen.add(key)
                cands.append((float(u) % TWO_PI, int(e)))
            if len(cands) >= self.k:
                break
        for u, e in self.spread_candidates(state, stay, aux, release):
            key = (round(u, 6), e)
            if key not in seen:
                seen.add(key)
                cands.append((u, e))
        looks: list[Outlook] = []
        for u, e in cands:
            o = self.outlook(state, stay, aux, release, direction, u, e)
            if o is not None and (min_rotation is None or o.rotation >= min_rotation):
                looks.append(o)
        if not looks:
            return GraspFailure("short_rotation", "no candidate turns the object by "
                                f"min_rotation = {math.degrees(min_rotation or 0.0):.2f} deg",
                                stay, aux)
        good = [o for o in looks if o.next_ok]
        summary = [{"u": o.u, "elbow": o.elbow, "R1": o.rotation, "R2": o.next_rotation,
                    "next": o.next_reason} for o in looks]
        info = dict(first.info)
        info.update({"lookahead_candidates": summary, "myopic_u": first.u})
        if not good:
            info.update({"lookahead": "fallback_myopic",
                         "lookahead_ms": (time.perf_counter() - t0) * 1e3})
            return GraspChoice(first.aux, first.stay, first.release, first.u, first.point,
                               first.elbow, first.theta_target, first.predicted_rotation,
                               first.alternatives, info)
        # largest two-step rotation; ties keep the inner ranking (stable max)
        best = max(good, key=lambda o: o.score(self.early))
        rest = [(o.u, o.elbow) for o in sorted(good, key=lambda o: -o.score(self.early))
                if o is not best]
        used = {(round(o.u, 6), o.elbow) for o in good}
        rest += [(float(u), int(e)) for u, e in first.alternatives
                 if (round(float(u) % TWO_PI, 6), int(e)) not in used]
        point = se2.transform(se2.g(*state.pose), self.shape.point(best.u))
        same = best is looks[0] and math.isclose(best.u, first.u % TWO_PI, abs_tol=1e-9)
        info.update({"lookahead": "myopic" if same else "changed",
                     "two_step_rotation": best.score(self.early),
                     "lookahead_ms": (time.perf_counter() - t0) * 1e3})
        return GraspChoice(aux, stay, release, best.u, point, best.elbow, best.theta_target,
                           best.rotation, tuple(rest), info)


@GRASP_SELECT.register("ours_lookahead")
def _make_lookahead(hand: Hand, shape: Ellipse, mu_deg: float,
                    **options: Any) -> LookaheadGraspSelect:
    return LookaheadGraspSelect(hand, shape, mu_deg, **options)
