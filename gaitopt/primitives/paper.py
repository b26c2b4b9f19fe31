"""The paper's primitives, as Algorithms 2 and 3 print them (registered as ``"paper"``).

* ``Cartesian_Trajectory`` is Corke's ``ctraj``: the fingertip moves on the straight line
  between the two end points with the ``lspb`` (trapezoidal velocity) time scaling, ``n``
  samples, and the joint angles are the inverse kinematics of every sample. Corke's numerical
  ``ikine`` warm-starts each point from the previous one, so it stays on the elbow branch it
  starts on; we use the closed-form IK on the branch of the initial configuration, which is
  the same solution. A point out of reach makes the trajectory undefined (``None``).
* GRASP_SELECT (Algorithm 3): every database target range of the stay finger's interval is
  discretized (``n_per_rad`` points per radian, at least 2 per range); for each target point
  ``x_final`` the Cartesian trajectory of the auxiliary finger from where it is to
  ``x_final`` is computed, and the point enters the feasible list iff every configuration of
  the trajectory has no discretized link point inside the object (RELATIVE_LOCATION !=
  inside, i.e. the hand's COLLISION_DETECT). GET_FEASIBLE takes the leftmost point of the
  feasible list when ``omega_dem > 0``, else the rightmost; left/right are the palm-frame x
  coordinate of the contact point (the paper's figures are drawn in the palm frame).
  Nothing else is checked (in particular not WS_LIMIT at the target, nor the capsule radius):
  that is the heuristic whose 'suboptimal' grasps Section VI reports.
* FINGER_MOVE (Algorithm 2): the Cartesian trajectory to the target (``place``) or from the
  contact to the parking point (``lift``; the paper does not say where a lifted finger goes:
  ``park="clear"`` parks it where ours does, :func:`gaitopt.primitives.common.park_configuration`,
  ``park="straight_line"`` where a straight line reaches it, :func:`straight_line_park`;
  :class:`PaperSettings`). It is returned whatever it hits, as the paper executes it; the fcl
  check of
  :mod:`gaitopt.primitives.verify` is run and reported in ``Trajectory.collision_free`` so the
  benchmark can count collisions.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from gaitopt.core import se2
from gaitopt.core.database import GraspDatabase
from gaitopt.core.fc import check_mu_deg
from gaitopt.core.hand import BASE_GAP, Hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError
from gaitopt.primitives.collision import FclScene
from gaitopt.primitives.common import (
    TWO_PI,
    check_select_args,
    contact_u,
    elbow_of,
    link_points_batch,
    park_configuration,
    target_ranges,
)
from gaitopt.primitives.limits import finger_margins
from gaitopt.primitives.registry import FINGER_MOVE, GRASP_SELECT
from gaitopt.primitives.state import GraspChoice, GraspFailure, HandState, MoveFailure, Trajectory
from gaitopt.primitives.verify import verify_path

__all__ = [
    "PAPER_SETTINGS",
    "PaperFingerMove",
    "PaperGraspSelect",
    "PaperSettings",
    "batch_cartesian_ik",
    "cartesian_trajectory",
    "lspb",
    "paper_stay",
    "straight_line_park",
    "trajectory_collides",
]


def lspb(n: int) -> np.ndarray:
    """Corke's ``lspb(0, 1, n)``: (n,) path parameter in [0, 1] with a trapezoidal velocity
    profile (cruise velocity 1.5, blends of a third of the time each)."""
    if int(n) != n or n < 2:
        raise InputError("n", n, "must be an integer >= 2", "lspb")
    t = np.linspace(0.0, 1.0, int(n))
    V, tb = 1.5, 1.0 / 3.0
    a = V / tb
    return np.where(t <= tb, 0.5 * a * t**2,
                    np.where(t <= 1.0 - tb, -0.25 + V * t, 1.0 - 0.5 * a * (1.0 - t) ** 2))


def cartesian_trajectory(hand: Hand, finger: int, theta_init: np.ndarray,
                         p_final: np.ndarray, n: int = 50) -> np.ndarray | None:
    """``Cartesian_Trajectory``: joint angles (n, 2) rad moving the tip of ``finger`` on the
    straight line from its current position (``theta_init`` (2,) rad) to ``p_final`` (2,) in
    P (m), lspb-timed, IK on the initial elbow branch; ``None`` if a point is out of reach."""
    p0 = hand.fk(theta_init, finger)
    s = lspb(n)[:, None]
    pts = p0 + s * (np.asarray(p_final, float) - p0)
    e = elbow_of(theta_init)
    out = np.empty((int(n), 2))
    for k, q in enumerate(pts):
        th = hand.ik(q, finger, e)
        if th is None:
            return None
        out[k] = th
    # unwrap theta_1 so the joint path is continuous (ikine's warm start does the same)
    out[:, 0] = np.unwrap(out[:, 0])
    out[:, 0] += theta_init[0] - out[0, 0] + 2 * math.pi * round((out[0, 0] - theta_init[0])
                                                                 / (2 * math.pi))
    return out


def batch_cartesian_ik(hand: Hand, finger: int, theta_init: np.ndarray, p_final: np.ndarray,
                       n: int = 50) -> np.ndarray:
    """Joint angles (U, n, 2) rad of the :func:`cartesian_trajectory` lines of ``finger``
    from ``theta_init`` (2,) to each of ``p_final`` (U, 2) in P (m), batched; a line with a
    point out of reach is all NaN. ``theta_1`` is left wrapped to (-pi, pi] (the link points
    do not care); use :func:`cartesian_trajectory` for the continuous joint path."""
    p0 = hand.fk(theta_init, finger)
    s = lspb(n)[None, :, None]
    pts = p0 + s * (np.asarray(p_final, float)[:, None, :] - p0)  # (U, n, 2)
    g = hand.bases[finger]
    d = pts - g[:2, 2]
    px = g[0, 0] * d[..., 0] + g[1, 0] * d[..., 1]  # R^T (p - o) in S_finger
    py = g[0, 1] * d[..., 0] + g[1, 1] * d[..., 1]
    l1, l2 = hand.len1, hand.len2
    c2 = (px * px + py * py - l1**2 - l2**2) / (2.0 * l1 * l2)
    reach = (c2 <= 1.0 + 1e-12) & (c2 >= -1.0 - 1e-12)
    t2 = elbow_of(theta_init) * np.arccos(np.clip(c2, -1.0, 1.0))
    t1 = np.arctan2(py, px) - np.arctan2(l2 * np.sin(t2), l1 + l2 * np.cos(t2))
    t1 = np.arctan2(np.sin(t1), np.cos(t1))
    th = np.stack([t1, t2], axis=-1)
    th[~reach.all(axis=1)] = np.nan
    return th


def trajectory_collides(hand: Hand, shape: Ellipse, finger: int, traj: np.ndarray,
                        pose: np.ndarray, tol: float = 1e-6) -> bool:
    """Algorithm 3's test: True if some configuration of ``traj`` (n, 2) has a discretized link
    point inside the object at ``pose`` (signed distance < -``tol`` m, as COLLISION_DETECT)."""
    pts = link_points_batch(hand, traj, finger, 10)
    pb = se2.transform(se2.g_inv(se2.g(*(float(v) for v in pose))), pts)
    om = shape.omega(pb)
    cand = om < 0.0
    if not np.any(cand):
        return False
    return bool(np.any(shape.signed_distance(pb[cand]) < -tol))


def paper_stay(limits: np.ndarray, grasping: tuple[int, int]) -> int:
    """Algorithm 3's choice of the finger that stays: if both grasping fingers are limited, the
    highest-index one (``max_i (l_i == true)``); else the one that is not limited."""
    i, j = grasping
    li, lj = bool(limits[i]), bool(limits[j])
    if li and lj:
        return max(i, j)
    return j if li else i


#: grid step (m) of the candidate parking tips of :func:`straight_line_park`
PARK_GRID_M = 0.001
#: grid step (deg) of the contacts (``u`` and object angle) a parking tip must serve
PARK_CONTACT_DEG = 6.0
#: samples per straight line in :func:`straight_line_park`'s reach test
PARK_LINE_SAMPLES = 25

_PARK_CACHE: dict[tuple[object, ...], tuple[np.ndarray, float]] = {}


def straight_line_park(hand: Hand, shape: Ellipse, finger: int, elbow: int,
                       center: tuple[float, float] = (0.0, 0.0)) -> tuple[np.ndarray, float]:
    """A parking configuration (2,) rad of ``finger`` on elbow branch ``elbow`` (+1/-1) that
    the paper's straight-line FINGER_MOVE can reach, and the fraction (0..1) of the finger's
    holdable contacts it serves.

    The paper's Finger Move is one Cartesian straight line on the finger's own elbow branch
    (Corke's ``ctraj`` + ``ikine``), so a lift can only end where a straight line from the
    contact stays inside the finger's reach annulus ``[|len1 - len2|, len1 + len2]`` about its
    base, and the next placement starts there. The candidates are the tips on a
    :data:`PARK_GRID_M` grid of the annulus (base frame ``S_i``) whose configuration on
    ``elbow`` keeps every link point at least ``link_radius + BASE_GAP`` outside the disc
    of radius ``r_max`` about ``center`` (m, P) that the turning object sweeps (the parked
    finger is never touched, whatever the object angle). Each is scored by the fraction of the
    finger's holdable contacts on that branch (a :data:`PARK_CONTACT_DEG` grid of body
    parameter ``u`` and object angle, combined limit margin > 0,
    :func:`gaitopt.primitives.limits.finger_margins`) whose straight line to it stays in the
    annulus (:data:`PARK_LINE_SAMPLES` samples); the best fraction wins, ties going to the
    candidate whose lines keep the most room to the annulus edges (the largest smallest
    margin). Deterministic and object-generic; cached per (hand, object, finger, branch,
    centre). Raises :class:`InputError` when no configuration is clear of the swept disc."""
    e = 1 if int(elbow) >= 0 else -1
    key = (hand.bases.tobytes(), hand.len1, hand.len2, hand.theta_preset, hand.theta2_max,
           hand.link_radius, shape.a, shape.b, int(finger), e, float(center[0]),
           float(center[1]))
    if key in _PARK_CACHE:
        th0, frac0 = _PARK_CACHE[key]
        return th0.copy(), frac0
    g = hand.bases[int(finger)]
    c = np.asarray(center, float)
    # holdable contacts of this branch, in the base frame S_i
    grid = np.radians(np.arange(0.0, 360.0, PARK_CONTACT_DEG))
    U, PH = np.meshgrid(grid, grid)
    m = finger_margins(hand, int(finger), e, U, PH, shape.a, shape.b, c)
    ok = m.total > 0.0
    u, ph = U[ok], PH[ok]
    xb, yb = shape.a * np.cos(u), shape.b * np.sin(u)
    w = np.stack([c[0] + np.cos(ph) * xb - np.sin(ph) * yb,
                  c[1] + np.sin(ph) * xb + np.cos(ph) * yb], axis=-1)
    C = se2.transform(se2.g_inv(g), w)  # (K, 2)
    # candidate tips of the annulus, clear of the swept disc on this branch
    r_lo, r_hi = hand.reach_min, hand.reach_max
    xs = np.arange(-r_hi, r_hi + 1e-12, PARK_GRID_M)
    X, Y = np.meshgrid(xs, xs)
    P = np.stack([X.ravel(), Y.ravel()], axis=-1)
    rr = np.hypot(P[:, 0], P[:, 1])
    P = P[(rr > r_lo + 1e-4) & (rr < r_hi - 1e-4)]
    l1, l2 = hand.len1, hand.len2
    c2 = (np.einsum("ij,ij->i", P, P) - l1**2 - l2**2) / (2.0 * l1 * l2)
    t2 = e * np.arccos(np.clip(c2, -1.0, 1.0))
    t1 = np.arctan2(P[:, 1], P[:, 0]) - np.arctan2(l2 * np.sin(t2), l1 + l2 * np.cos(t2))
    th = np.stack([np.arctan2(np.sin(t1), np.cos(t1)), t2], axis=-1)
    pts = link_points_batch(hand, th, int(finger), 5)
    clear = (np.linalg.norm(pts - c, axis=-1).min(axis=1)
             >= shape.r_max + hand.link_radius + BASE_GAP)
    if not np.any(clear):
        raise InputError("hand", f"finger {finger}, elbow {e}", "no configuration keeps the "
                         "links clear of the disc the turning object sweeps", "straight_line_park")
    P, th = P[clear], th[clear]
    if len(C) == 0:
        k = 0
        frac = 0.0
    else:
        t = np.linspace(0.0, 1.0, PARK_LINE_SAMPLES)
        best_f, best_m, k = -1.0, -np.inf, 0
        for j0 in range(0, len(P), 64):  # chunks bound the (chunk, K, samples) array
            Pj = P[j0:j0 + 64]
            L = C[None, :, None, :] + t[None, None, :, None] * (Pj[:, None, None, :]
                                                                  - C[None, :, None, :])
            d = np.linalg.norm(L, axis=-1)
            marg = np.minimum(d.min(axis=-1) - r_lo, r_hi - d.max(axis=-1))  # (chunk, K)
            f = (marg > 0.0).mean(axis=1)
            mm = np.where(marg > 0.0, marg, np.inf).min(axis=1)
            for q in range(len(Pj)):
                if f[q] > best_f + 1e-12 or (abs(f[q] - best_f) <= 1e-12 and mm[q] > best_m):
                    best_f, best_m, k = float(f[q]), float(mm[q]), j0 + q
        frac = best_f
    _PARK_CACHE[key] = (th[k].copy(), frac)
    return th[k].copy(), frac


@dataclass(frozen=True)
class PaperSettings:
    """How the paper's primitives fill in what Algorithms 2 and 3 leave open
    (``docs/reproduction.md`` argues each value; :data:`PAPER_SETTINGS` names them).

    * ``park``: where FINGER_MOVE's lift ends. ``"clear"``:
      :func:`gaitopt.primitives.common.park_configuration` (the links farthest outside the
      swept disc, where our Finger Move parks; a straight line from a contact to it passes
      through the unreachable hole about the base). ``"straight_line"``:
      :func:`straight_line_park` on the finger's elbow branch.
    * ``fc_fractions``: fractions of ``mu`` Grasp Select plans with, in order (the first with
      a feasible target wins). ``(0.7, 0.85, 1.0)`` is gaitopt's friction-margin cascade
      (:data:`gaitopt.sim.prims.FC_MARGINS`); ``(1.0,)`` is Algorithm 3's database at ``mu``.
    * ``get_feasible``: GET_FEASIBLE's "leftmost / rightmost". ``"palm_x"``: the palm-frame x
      coordinate of the target. ``"finger_view"``: left and right as the auxiliary finger sees
      them, looking from its base at the object centre (the same as ``palm_x`` for a finger
      below the object; for every finger, "leftmost" at ``omega_dem > 0`` is then the target
      the turning object carries longest across the finger's reach).
    * ``database_N``: subintervals of the grasp database (Section II, step 3).
    * ``start``: the start grasp (the paper starts with fingers 0 and 1 on, no limit, and does
      not say where). ``"gaitopt"``: :func:`gaitopt.sim.setup.initial_configuration`'s
      rule. ``"ahead_first"``: the same rule among the starts whose first limit falls on the
      finger ahead in the direction of rotation (:func:`gaitopt.sim.setup.ahead_finger`), so
      that at every switch the auxiliary finger is the one behind the stay finger: the only
      order in which GET_FEASIBLE's placement at the upstream end of the reach keeps the next
      pair force closure below mu of about 38 deg (``docs/reproduction.md``).
    * ``elbow``: the elbow branches at the start. ``"any"``: each start finger's own best;
      ``"same"``: the start fingers on one branch and the parked finger parked on it. Every
      later move is a Cartesian line, which keeps a finger's branch, so this fixes the branch
      of every finger for the whole run.
    * ``measure_limits``: when the executor reads ``l_i``
      (:class:`gaitopt.sim.executor.ExecutorSettings`): ``"always"``, or ``"in_manipulate"``
      (a finger placed at a limit shows it at the next Manipulate, as Algorithm 1 sets it).
    """

    name: str
    park: str = "clear"
    fc_fractions: tuple[float, ...] = (0.7, 0.85, 1.0)
    get_feasible: str = "palm_x"
    database_N: int = 64
    start: str = "gaitopt"
    elbow: str = "any"
    measure_limits: str = "always"

    def __post_init__(self) -> None:
        src = f"PaperSettings({self.name})"
        if self.park not in ("clear", "straight_line"):
            raise InputError("park", self.park, "valid: clear, straight_line", src)
        if self.get_feasible not in ("palm_x", "finger_view"):
            raise InputError("get_feasible", self.get_feasible, "valid: finger_view, palm_x", src)
        if self.measure_limits not in ("always", "in_manipulate"):
            raise InputError("measure_limits", self.measure_limits,
                             "valid: always, in_manipulate", src)
        if self.elbow not in ("any", "same"):
            raise InputError("elbow", self.elbow, "valid: any, same", src)
        if self.start not in ("gaitopt", "ahead_first"):
            raise InputError("start", self.start, "valid: ahead_first, gaitopt", src)
        fr = tuple(float(f) for f in self.fc_fractions)
        if not fr or any(not (0.0 < f <= 1.0) for f in fr) or fr[-1] != 1.0:
            raise InputError("fc_fractions", self.fc_fractions,
                             "must be fractions in (0, 1] ending with 1.0", src)
        if isinstance(self.database_N, bool) or int(self.database_N) != self.database_N or (
                self.database_N < 4):
            raise InputError("database_N", self.database_N, "must be an integer >= 4", src)


#: the named settings of the paper's primitives (``RunConfig.paper_settings``): ``gaitopt``
#: (the choices the paper set was first built with) and ``paper2012`` (the reproduction
#: configuration, ``docs/reproduction.md``)
PAPER_SETTINGS: dict[str, PaperSettings] = {
    "gaitopt": PaperSettings("gaitopt"),
    "paper2012": PaperSettings("paper2012", park="straight_line", fc_fractions=(1.0,),
                               get_feasible="finger_view", database_N=256,
                               start="ahead_first", elbow="same",
                               measure_limits="in_manipulate"),
}


class PaperGraspSelect:
    """Algorithm 3 for one (hand, object, friction angle ``mu_deg`` in degrees).
    ``n_per_rad``: target discretization; ``n_traj``: samples per Cartesian trajectory."""

    def __init__(self, hand: Hand, shape: Ellipse, mu_deg: float, N: int = 64,
                 n_per_rad: float = 180.0 / math.pi, n_traj: int = 50,
                 database: GraspDatabase | None = None, get_feasible: str = "palm_x",
                 **_: object) -> None:
        if not isinstance(shape, Ellipse):
            raise InputError("shape", shape, "must be an Ellipse", "GraspSelect(paper)")
        if get_feasible not in ("palm_x", "finger_view"):
            raise InputError("get_feasible", get_feasible, "valid: finger_view, palm_x",
                             "GraspSelect(paper)")
        self.hand, self.shape = hand, shape
        self.mu_deg = check_mu_deg(mu_deg, "GraspSelect(paper)")
        self.db = database if database is not None else GraspDatabase(shape, self.mu_deg, N)
        self.n_per_rad = float(n_per_rad)
        self.n_traj = int(n_traj)
        self.get_feasible = get_feasible
        self.last_counts = (0, 0, 0)

    def feasible_list(self, state: HandState, stay: int,
                      aux: int) -> list[tuple[float, np.ndarray, np.ndarray]]:
        """The feasible list: ``[(u, point (2,) in P, theta_final (2,)), ...]`` in database
        order."""
        us, xs, ok = self._feasible(state, stay, aux)
        th_aux = np.asarray(state.theta[aux], float)
        out = []
        for k in np.nonzero(ok)[0]:
            traj = cartesian_trajectory(self.hand, aux, th_aux, xs[k], self.n_traj)
            if traj is not None:  # reachable by the batched test, so always
                out.append((float(us[k]) % TWO_PI, xs[k], traj[-1]))
        return out

    def _feasible(self, state: HandState, stay: int,
                  aux: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Algorithm 3's feasibility test for every discretized target at once: the target
        parameters ``u`` (U,) rad, their points (U, 2) in P (m, the same values as transforming
        each on its own) and the mask (U,) of targets whose Cartesian trajectory stays in
        reach and has no link point inside the object (:func:`cartesian_trajectory` +
        :func:`trajectory_collides`, all trajectories in one batch: the same test, up to the
        rounding of the batched inverse kinematics)."""
        u_stay = contact_u(self.shape, self.hand, state, stay)
        pose = np.asarray(state.pose, float)
        g_po = se2.g(*(float(v) for v in pose))
        th_aux = np.asarray(state.theta[aux], float)
        us_l = []
        for lo, hi in target_ranges(self.db, u_stay):
            n = max(2, math.ceil((hi - lo) * self.n_per_rad) + 1)
            eps = 1e-6 * (hi - lo)
            us_l.append(np.linspace(lo + eps, hi - eps, n))
        if not us_l:
            self.last_counts = (0, 0, 0)
            return np.zeros(0), np.zeros((0, 2)), np.zeros(0, bool)
        us = np.concatenate(us_l)
        # one stacked matmul per point: the arithmetic of se2.transform on a single point
        xs = (self.shape.point(us)[:, None, :] @ g_po[:2, :2].T)[:, 0] + g_po[:2, 2]
        th = batch_cartesian_ik(self.hand, aux, th_aux, xs, self.n_traj)  # (U, n, 2)
        ok = np.all(np.isfinite(th[..., 0]), axis=1)
        n_reach = int(ok.sum())
        if ok.any():
            hit = np.zeros(len(us), bool)
            sel = np.nonzero(ok)[0]
            pts = link_points_batch(self.hand, th[sel].reshape(-1, 2), aux, 10)
            pb = se2.transform(se2.g_inv(g_po), pts)
            om = self.shape.omega(pb)
            cand = om < 0.0
            if np.any(cand):
                inside = np.zeros(om.shape, bool)
                inside[cand] = self.shape.signed_distance(pb[cand]) < -1e-6
                hit[sel] = inside.reshape(len(sel), -1).any(axis=1)
            ok &= ~hit
        #: (targets, lines in reach, lines also collision-free) of the last call
        self.last_counts = (len(us), n_reach, int(ok.sum()))
        return us, xs, ok

    def select(self, state: HandState, stay: int, aux: int,
               direction: int) -> GraspChoice | GraspFailure:
        """Algorithm 3 with GET_FEASIBLE (see the module docstring). ``direction`` is the sign
        of ``omega_dem``."""
        t0 = time.perf_counter()
        release = check_select_args(state, self.hand, stay, aux, direction, "GraspSelect(paper)")
        us, pts, ok = self._feasible(state, stay, aux)
        if not ok.any():
            n, n_reach, _ = self.last_counts
            return GraspFailure("none_reachable",
                                f"empty feasible list for aux finger {aux} (stay {stay}): "
                                f"{n} targets, {n - n_reach} out of reach on the line, "
                                f"{n_reach} lines collide", stay, aux)
        idx = np.nonzero(ok)[0]
        if self.get_feasible == "palm_x":
            # leftmost = smallest palm-frame x
            left = -pts[idx, 0]
        else:
            # left as seen from the aux finger's base looking at the object centre
            v = np.asarray(state.pose[:2], float) - self.hand.bases[aux, :2, 2]
            v = v / np.linalg.norm(v)
            left = pts[idx] @ np.array([-v[1], v[0]])
        k = int(idx[int(np.argmax(left)) if direction > 0 else int(np.argmin(left))])
        u, x = float(us[k]) % TWO_PI, pts[k]
        traj = cartesian_trajectory(self.hand, aux, np.asarray(state.theta[aux], float), x,
                                    self.n_traj)
        if traj is None:  # pragma: no cover - reachable by the batched test
            return GraspFailure("none_reachable", f"target u = {u:.4f} left the workspace",
                                stay, aux)
        th = traj[-1]
        feas = idx
        return GraspChoice(aux=aux, stay=stay, release=release, u=u, point=x,
                           elbow=elbow_of(th), theta_target=th, predicted_rotation=float("nan"),
                           info={"total_ms": (time.perf_counter() - t0) * 1e3,
                                 "solve_ms": (time.perf_counter() - t0) * 1e3,
                                 "feasible": len(feas)})


class PaperFingerMove:
    """Algorithm 2 (Cartesian straight line), with the fcl check reported, not enforced.
    ``margin`` (m) is the clearance the check uses (the same as ours, for comparison)."""

    def __init__(self, hand: Hand, shape: Ellipse, n_traj: int = 50, margin: float = 5e-4,
                 park: str = "clear", **_: object) -> None:
        if park not in ("clear", "straight_line"):
            raise InputError("park", park, "valid: clear, straight_line", "FingerMove(paper)")
        self.hand, self.shape = hand, shape
        self.n_traj = int(n_traj)
        self.margin = float(margin)
        self.park_rule = park
        self.scene = FclScene(shape.a, shape.b, hand.link_radius)
        self._park: dict[tuple[int, int], np.ndarray] = {}

    def park(self, finger: int, elbow: int,
             center: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """The parking configuration (2,) rad of ``finger`` (elbow branch ``elbow``, used by
        the ``straight_line`` rule only) for the object centred at ``center`` (m, P)."""
        key = (int(finger), 1 if elbow >= 0 else -1)
        if key not in self._park:
            if self.park_rule == "clear":
                self._park[key] = park_configuration(self.hand, self.shape, finger, center)
            else:
                self._park[key] = straight_line_park(self.hand, self.shape, finger, key[1],
                                                     center)[0]
        return self._park[key].copy()

    def initial_park(self, finger: int, center: tuple[float, float] = (0.0, 0.0),
                     elbow: int | None = None) -> np.ndarray:
        """Where ``finger`` is parked at the start of a run: for ``straight_line`` on branch
        ``elbow`` if given, else the branch whose park serves more of the finger's contacts
        (ties: +1); the finger keeps that branch (every later move is a Cartesian line)."""
        if self.park_rule == "clear":
            return self.park(finger, 1, center)
        if elbow is not None:
            return self.park(finger, elbow, center)
        fr = {e: straight_line_park(self.hand, self.shape, finger, e, center)[1]
              for e in (1, -1)}
        return self.park(finger, 1 if fr[1] >= fr[-1] else -1, center)

    def _finish(self, state: HandState, finger: int, kind: str, traj: np.ndarray,
                t0: float) -> Trajectory:
        others = [(k, np.asarray(state.theta[k])) for k in range(self.hand.M) if k != finger]
        ms = (time.perf_counter() - t0) * 1e3
        chk = verify_path(self.hand, self.shape, self.scene, finger, traj,
                          np.asarray(state.pose, float), others, kind, self.margin)
        return Trajectory(finger, kind, traj, traj[-1].copy(), self.margin,  # type: ignore[arg-type]
                          min(chk.min_object, chk.min_fingers), chk.ok,
                          {"solve_ms": ms, "fcl_samples": chk.samples})

    def place(self, state: HandState, finger: int, target_u: float,
              elbow: int | None = None) -> Trajectory | MoveFailure:
        """Straight Cartesian line from the current tip to ``x(target_u)`` (rad). ``elbow`` is
        ignored: the line keeps the branch the finger is on, as ``ikine`` does."""
        t0 = time.perf_counter()
        x = se2.transform(se2.g(*state.pose), self.shape.point(float(target_u)))
        traj = cartesian_trajectory(self.hand, finger, np.asarray(state.theta[finger]), x,
                                    self.n_traj)
        if traj is None:
            return MoveFailure("unreachable", f"the straight line to u = {target_u:.4f} leaves "
                               f"finger {finger}'s workspace", finger)
        return self._finish(state, finger, "place", traj, t0)

    def lift(self, state: HandState, finger: int) -> Trajectory | MoveFailure:
        """Straight Cartesian line from the contact to the parking point."""
        t0 = time.perf_counter()
        th_park = self.park(finger, elbow_of(np.asarray(state.theta[finger], float)),
                            (float(state.pose[0]), float(state.pose[1])))
        x = self.hand.fk(th_park, finger)
        traj = cartesian_trajectory(self.hand, finger, np.asarray(state.theta[finger]), x,
                                    self.n_traj)
        if traj is None:
            return MoveFailure("unreachable", f"the straight line to the parking point leaves "
                               f"finger {finger}'s workspace", finger)
        return self._finish(state, finger, "lift", traj, t0)


@GRASP_SELECT.register("paper")
def _make_paper_gs(hand: Hand, shape: Ellipse, mu_deg: float,
                   **options: object) -> PaperGraspSelect:
    return PaperGraspSelect(hand, shape, mu_deg, **options)  # type: ignore[arg-type]


@FINGER_MOVE.register("paper")
def _make_paper_fm(hand: Hand, shape: Ellipse, **options: object) -> PaperFingerMove:
    return PaperFingerMove(hand, shape, **options)  # type: ignore[arg-type]
