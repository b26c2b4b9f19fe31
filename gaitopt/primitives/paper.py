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
  contact to the parking point (``lift``; the paper does not say where a lifted finger goes,
  so it goes where ours parks it, :func:`gaitopt.primitives.common.park_configuration`). It is
  returned whatever it hits, as the paper executes it; the fcl check of
  :mod:`gaitopt.primitives.verify` is run and reported in ``Trajectory.collision_free`` so the
  benchmark can count collisions.
"""

from __future__ import annotations

import math
import time

import numpy as np

from gaitopt.core import se2
from gaitopt.core.database import GraspDatabase
from gaitopt.core.fc import check_mu_deg
from gaitopt.core.hand import Hand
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
from gaitopt.primitives.registry import FINGER_MOVE, GRASP_SELECT
from gaitopt.primitives.state import GraspChoice, GraspFailure, HandState, MoveFailure, Trajectory
from gaitopt.primitives.verify import verify_path

__all__ = [
    "PaperFingerMove",
    "PaperGraspSelect",
    "batch_cartesian_ik",
    "cartesian_trajectory",
    "lspb",
    "paper_stay",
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


class PaperGraspSelect:
    """Algorithm 3 for one (hand, object, friction angle ``mu_deg`` in degrees).
    ``n_per_rad``: target discretization; ``n_traj``: samples per Cartesian trajectory."""

    def __init__(self, hand: Hand, shape: Ellipse, mu_deg: float, N: int = 64,
                 n_per_rad: float = 180.0 / math.pi, n_traj: int = 50,
                 database: GraspDatabase | None = None, **_: object) -> None:
        if not isinstance(shape, Ellipse):
            raise InputError("shape", shape, "must be an Ellipse", "GraspSelect(paper)")
        self.hand, self.shape = hand, shape
        self.mu_deg = check_mu_deg(mu_deg, "GraspSelect(paper)")
        self.db = database if database is not None else GraspDatabase(shape, self.mu_deg, N)
        self.n_per_rad = float(n_per_rad)
        self.n_traj = int(n_traj)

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
            return np.zeros(0), np.zeros((0, 2)), np.zeros(0, bool)
        us = np.concatenate(us_l)
        # one stacked matmul per point: the arithmetic of se2.transform on a single point
        xs = (self.shape.point(us)[:, None, :] @ g_po[:2, :2].T)[:, 0] + g_po[:2, 2]
        th = batch_cartesian_ik(self.hand, aux, th_aux, xs, self.n_traj)  # (U, n, 2)
        ok = np.all(np.isfinite(th[..., 0]), axis=1)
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
        return us, xs, ok

    def select(self, state: HandState, stay: int, aux: int,
               direction: int) -> GraspChoice | GraspFailure:
        """Algorithm 3 with GET_FEASIBLE (see the module docstring). ``direction`` is the sign
        of ``omega_dem``."""
        t0 = time.perf_counter()
        release = check_select_args(state, self.hand, stay, aux, direction, "GraspSelect(paper)")
        us, pts, ok = self._feasible(state, stay, aux)
        if not ok.any():
            return GraspFailure("none_reachable",
                                f"empty feasible list for aux finger {aux} (stay {stay})",
                                stay, aux)
        idx = np.nonzero(ok)[0]
        xs = pts[idx, 0]
        k = int(idx[int(np.argmin(xs)) if direction > 0 else int(np.argmax(xs))])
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
                 **_: object) -> None:
        self.hand, self.shape = hand, shape
        self.n_traj = int(n_traj)
        self.margin = float(margin)
        self.scene = FclScene(shape.a, shape.b, hand.link_radius)
        self._park: dict[int, np.ndarray] = {}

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
        if finger not in self._park:
            self._park[finger] = park_configuration(self.hand, self.shape, finger,
                                                    (float(state.pose[0]), float(state.pose[1])))
        x = self.hand.fk(self._park[finger], finger)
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
