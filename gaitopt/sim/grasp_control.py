"""Grasp control math (pure numpy): contact forces of a squeezing pair, reference shaping, and
the registry of the pybullet plant's grasp controllers.

Frames and units: everything in the palm frame ``P`` (metres, newtons, seconds). A planar wrench
on the object is ``[fx, fy, tau]`` (N, N, N m) with the torque about the object centre; a
contact force is the force (2,) the fingertip exerts *on the object*. Friction: ``mu`` is the
Coulomb coefficient ``tan(mu_deg)`` (not the angle).

Contact forces of a pair (:func:`pair_forces`). Two contacts at ``c_0``, ``c_1`` with inward
unit normals ``n_0``, ``n_1``. Every solution of ``G f = W`` (``G`` the (3, 4) planar grasp map
of point contacts with friction, eq. (2) of the paper, here in ``P``) is ``f_W + s z``: ``f_W``
the least-norm solution and ``z = (d, -d)`` the internal force along the unit chord ``d`` from
``c_0`` to ``c_1`` (the null space of ``G``). Each friction-cone face ``(mu_e n_k +- t_k) . f_k
>= 0`` and the least normal force ``n_k . f_k >= f_min`` is linear in ``s``, so the feasible
``s`` of the scaled wrench ``alpha W`` is an interval: the forces take ``s`` closest to the
demanded squeeze in it, with ``alpha = 1`` when possible, else the largest feasible ``alpha``
(the object gets less wrench than asked, the contacts stay in their cones). ``mu_e`` is
``friction_use * mu`` (a margin below the Coulomb limit, which a stiff contact solver realizes
only approximately). A force-closure pair whose chord lies outside that margin cone (a grasp
near its cone edge; Grasp Select can return those) gets the margin shrunk to half the chord's
remaining slack: its forces stay balanced (``alpha W`` plus a squeeze along the chord) rather
than being projected into the smaller cones one by one, which would leave an unbalanced wrench
that spins the free object up. A pair that is not force closure gets the bare squeeze.

Reference shaping (:func:`shape_reference`): Manipulate's plan starts and stops the object
with velocity steps; realized literally they demand unbounded contact forces. The object-level
reference is the plan passed through a critically damped second-order filter (bandwidth
``w_r``), whose acceleration is bounded by ``w_r^2`` times the step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gaitopt.registry import Registry

Array = NDArray[np.float64]

#: the default grasp controller (:data:`GRASP_CONTROLS`, registered below its class)
DEFAULT_GRASP_CONTROL = "grasp_force"


@dataclass(frozen=True)
class GraspForceGains:
    """The ``grasp_force`` controller's gains and thresholds (units: rad/s, s, m, kg, N as a
    multiple of the squeeze; :class:`gaitopt.sim.pybullet_plant.PybulletPlant` uses them).

    ``object_bandwidth``: the object pose loop on the shaped reference; ``reference_bandwidth``:
    the reference filter (bounds the plan's acceleration, :func:`shape_reference`);
    ``hold_home``: the object reference keeps the centre at its reset position (the paper's
    model keeps it fixed) instead of the plan's; ``recentre_s``, ``recentre_tol_m``,
    ``recentre_tol_rad``: the hold after a Manipulate that brings centre and yaw back (its
    longest duration, 0 for none, and the tolerances at which it ends); ``sensed_normals``:
    friction cones about Bullet's contact normals instead of the object's;
    ``stiff_deg``: grasping fingers with ``|theta_2|`` below this (deg) stay on their position
    motor (0: none); ``stiff_latch``: a grasping finger that straightens past ``stiff_deg``
    during a segment other than a Manipulate joins them for the rest of it; ``mass_cap``: cap on
    the contact point's operational-space mass in the
    slip damping; ``approach_speed``: a placed tip that does not touch yet closes in at this
    speed; ``max_squeeze``: the largest internal force of a pair, as a multiple of the squeeze;
    ``blend_s``: the squeeze blend from the old pair to the new one at a switch;
    ``friction_use``: the contact forces' cones are ``friction_use tan(mu)`` (a margin below
    Coulomb's); ``landing_gap_m``: a tip further than this from the object has not landed;
    ``min_normal_fraction``: least normal force of a grasping contact, as a fraction of the
    squeeze; ``max_margin``: each pair's internal force maximizes the smallest cone margin
    within the joint torque limit (:func:`pair_forces`), instead of the squeeze nearest the
    nominal one."""

    object_bandwidth: float = 60.0
    reference_bandwidth: float = 30.0
    hold_home: bool = True
    recentre_s: float = 0.15
    recentre_tol_m: float = 2e-4
    recentre_tol_rad: float = math.radians(0.05)
    sensed_normals: bool = False
    stiff_deg: float = 35.0
    stiff_latch: bool = True
    mass_cap: float = 0.02
    approach_speed: float = 0.02
    max_squeeze: float = 2.0
    blend_s: float = 0.03
    friction_use: float = 0.9
    landing_gap_m: float = 2e-4
    min_normal_fraction: float = 0.2
    max_margin: bool = False


def _tangent(n: Array) -> Array:
    """Counter-clockwise unit tangents (..., 2) of inward unit normals ``n`` (..., 2)."""
    return np.stack([-n[..., 1], n[..., 0]], axis=-1)


def grasp_map_points(c: Array, center: Array) -> Array:
    """Planar grasp map (3, 2k) in ``P``: forces (k, 2) at points ``c`` (k, 2) flattened to
    (2k,) -> wrench ``[fx, fy, tau]`` with the torque about ``center`` (2,)."""
    c = np.asarray(c, dtype=float).reshape(-1, 2)
    r = c - np.asarray(center, dtype=float).reshape(2)
    k = c.shape[0]
    G = np.zeros((3, 2 * k))
    for i in range(k):
        G[0, 2 * i] = 1.0
        G[1, 2 * i + 1] = 1.0
        G[2, 2 * i] = -r[i, 1]
        G[2, 2 * i + 1] = r[i, 0]
    return G


def wrench_of(forces: Array, c: Array, center: Array) -> Array:
    """Net wrench (3,) ``[fx, fy, tau about center]`` of forces (k, 2) N at points ``c`` (k, 2)."""
    return np.asarray(grasp_map_points(c, center) @ np.asarray(forces, dtype=float).reshape(-1))


def chord_ratio(c: Array, n: Array) -> float:
    """The friction coefficient a pure squeeze between contacts ``c`` (2, 2) with inward unit
    normals ``n`` (2, 2) needs: ``max_k |t_k . d_k| / (n_k . d_k)`` with ``d_0 = c_1 - c_0``,
    ``d_1 = -d_0`` (``inf`` when a chord points out of its object)."""
    d = np.asarray(c[1] - c[0], dtype=float)
    t = _tangent(np.asarray(n, dtype=float))
    worst = 0.0
    for k, dk in ((0, d), (1, -d)):
        dn = float(n[k] @ dk)
        if dn <= 0.0:
            return float("inf")
        worst = max(worst, abs(float(t[k] @ dk)) / dn)
    return worst


def pair_forces(c: Array, n: Array, center: Array, wrench: Array, squeeze: float, mu: float,
                friction_use: float = 0.9, f_min: float = 0.0,
                max_squeeze: float = np.inf, max_margin: bool = False,
                J_c: Array | list[list[list[float]]] | None = None,
                tau_max: float = np.inf) -> tuple[Array, float]:
    """Contact forces (2, 2) N on the object at ``c`` (2, 2) m with inward unit normals ``n``
    (2, 2), realizing ``alpha * wrench`` (3,) (torque about ``center`` (2,)) on top of an
    internal squeeze closest to ``squeeze`` (N), inside cones ``|t . f| <= mu_e n . f`` with
    ``n . f >= f_min`` and an internal force ``s <= max(max_squeeze, squeeze)``; and ``alpha``
    in [0, 1] (module docstring; ``mu`` the Coulomb coefficient, ``mu_e = friction_use mu`` or
    less for a pair near its cone edge). Near a cone edge a wrench is carried only by a large
    squeeze (the chord turns toward the cone axis as the squeeze grows): ``max_squeeze`` caps
    it, and the wrench is scaled down instead.

    ``max_margin``: of the internal forces that carry the whole wrench, take the one that
    maximizes the smallest angular margin of the two forces inside their Coulomb cones (the
    internal-force choice of Boyd and Wegbreit, T-RO 2007, on the one-dimensional null space of
    a pair): the cone half-angle the forces use is bisected down from ``atan(mu_e)`` to where
    the feasible internal forces shrink to a point; with ``J_c`` (2, 2, 2), the contact
    points' Jacobians, the joint torques ``J_c[k]^T f_k`` of the contact forces stay within
    ``+-tau_max`` (N m) as further linear bounds on ``s``. When no internal force carries the
    whole wrench, the nearest-squeeze rule above applies.

    Scalar arithmetic throughout: the pybullet plant calls this for every squeezing pair at
    every physics step."""
    c0x, c0y, c1x, c1y = (float(v) for v in np.asarray(c, dtype=float).reshape(4))
    n0x, n0y, n1x, n1y = (float(v) for v in np.asarray(n, dtype=float).reshape(4))
    ox, oy = (float(v) for v in np.asarray(center, dtype=float).reshape(2))
    wx, wy, wt = (float(v) for v in np.asarray(wrench, dtype=float).reshape(3))
    dx, dy = c1x - c0x, c1y - c0y
    nd = math.hypot(dx, dy)
    if nd < 1e-12:
        return np.zeros((2, 2)), 0.0
    dx, dy = dx / nd, dy / nd
    # z = (d, -d): the internal force; normals n_k, counter-clockwise tangents t_k = rot90(n_k)
    zs = ((dx, dy), (-dx, -dy))
    ns = ((n0x, n0y), (n1x, n1y))
    need = 0.0
    for (nx, ny), (zx, zy) in zip(ns, zs, strict=True):
        dn = nx * zx + ny * zy
        if dn <= 0.0:
            need = math.inf
            break
        need = max(need, abs(-ny * zx + nx * zy) / dn)
    if not need < mu:
        # not force closure: nothing balanced is inside the cones; the bare squeeze
        sq = max(squeeze, f_min)
        return np.array([[sq * dx, sq * dy], [-sq * dx, -sq * dy]]), 0.0
    mu_e = friction_use * mu
    if need >= mu_e:
        mu_e = need + 0.5 * (mu - need)
    # least-norm forces of the wrench, f_w = G^T (G G^T)^-1 W, with G's rows
    # [1 0 1 0], [0 1 0 1], [-r0y r0x -r1y r1x] (r_k = c_k - center)
    r0x, r0y, r1x, r1y = c0x - ox, c0y - oy, c1x - ox, c1y - oy
    sy, sx = r0y + r1y, r0x + r1x
    q = r0x * r0x + r0y * r0y + r1x * r1x + r1y * r1y
    # G G^T = [[2, 0, -sy], [0, 2, sx], [-sy, sx, q]]: eliminate the first two unknowns
    den = q - 0.5 * (sx * sx + sy * sy)
    y2 = (wt + 0.5 * sy * wx - 0.5 * sx * wy) / den
    y0 = 0.5 * (wx + sy * y2)
    y1 = 0.5 * (wy - sx * y2)
    fw = ((y0 - r0y * y2, y1 + r0x * y2), (y0 - r1y * y2, y1 + r1x * y2))
    # the rows a . f_k >= b as (a . z_k, a . f_w_k, b): coef * s + alpha * af >= b
    fixed = []
    for (nx, ny), (zx, zy), (fx, fy) in zip(ns, zs, fw, strict=True):
        fixed.append((nx * zx + ny * zy, nx * fx + ny * fy, f_min))
    if J_c is not None and math.isfinite(tau_max):
        for k, ((zx, zy), (fx, fy)) in enumerate(zip(zs, fw, strict=True)):
            for j in range(2):
                jx, jy = float(J_c[k][0][j]), float(J_c[k][1][j])
                jz, jf = jx * zx + jy * zy, jx * fx + jy * fy
                fixed += [(-jz, -jf, -tau_max), (jz, jf, -tau_max)]

    def cone_rows(m: float) -> list[tuple[float, float, float]]:
        rows = list(fixed)
        for (nx, ny), (zx, zy), (fx, fy) in zip(ns, zs, fw, strict=True):
            tx, ty = -ny, nx
            for ax, ay in ((m * nx + tx, m * ny + ty), (m * nx - tx, m * ny - ty)):
                rows.append((ax * zx + ay * zy, ax * fx + ay * fy, 0.0))
        return rows

    rows = cone_rows(mu_e)
    s_max = max(float(max_squeeze), float(squeeze))

    def interval(alpha: float) -> tuple[float, float]:
        return _interval(rows, alpha, s_max)

    alpha = 1.0
    lo, hi = interval(1.0)
    if max_margin and lo <= hi:
        # bisect the smallest cone half-angle (largest margin) that still carries the wrench
        # (the forces can sit closer to their normals than the chord does: down to 0)
        g_lo, g_hi = 0.0, math.atan(mu_e)
        for _ in range(30):
            mid = 0.5 * (g_lo + g_hi)
            m_lo, m_hi = _interval(cone_rows(math.tan(mid)), 1.0, s_max)
            if m_lo <= m_hi:
                g_hi, lo, hi = mid, m_lo, m_hi
            else:
                g_lo = mid
    if lo > hi:
        # alpha = 0 is feasible (the chord is inside the mu_e cones): bisect the largest alpha
        a_lo, a_hi = 0.0, 1.0
        for _ in range(24):
            mid = 0.5 * (a_lo + a_hi)
            m_lo, m_hi = interval(mid)
            if m_lo <= m_hi:
                a_lo = mid
            else:
                a_hi = mid
        alpha = a_lo
        lo, hi = interval(alpha)
    s = min(max(float(squeeze), lo), hi)
    return np.array([[alpha * fw[0][0] + s * dx, alpha * fw[0][1] + s * dy],
                     [alpha * fw[1][0] - s * dx, alpha * fw[1][1] - s * dy]]), alpha


def _interval(rows: list[tuple[float, float, float]], alpha: float,
              s_max: float) -> tuple[float, float]:
    """The internal forces ``s`` with ``coef s + alpha af >= b`` for every row and ``s <=
    s_max``, as ``(lo, hi)`` (empty when ``lo > hi``)."""
    lo, hi = -math.inf, s_max
    for coef, af, b in rows:
        rhs = b - alpha * af
        if abs(coef) < 1e-12:
            if rhs > 1e-12:
                return math.inf, -math.inf
        elif coef > 0.0:
            lo = max(lo, rhs / coef)
        else:
            hi = min(hi, rhs / coef)
    return lo, hi


def shape_reference(q_r: Array, v_r: Array, q_d: Array, v_d: Array, w_r: float,
                    dt: float) -> tuple[Array, Array, Array]:
    """One step ``dt`` (s) of the critically damped reference filter (module docstring).

    ``q_r``, ``v_r`` (3,): the shaped reference pose ``(x, y, phi)`` and rate; ``q_d``, ``v_d``
    (3,): the plan at this instant; ``w_r`` bandwidth (rad/s). Returns the new ``(q_r, v_r,
    a_r)`` (semi-implicit Euler; ``a_r`` the reference acceleration used)."""
    a_r = w_r * w_r * (np.asarray(q_d) - q_r) + 2.0 * w_r * (np.asarray(v_d) - v_r)
    # exact for the velocity part of the damping: keeps the filter stable for dt w_r <= 1
    v_new = v_r + dt * a_r
    q_new = q_r + dt * v_new
    return np.asarray(q_new), np.asarray(v_new), np.asarray(a_r)


def contact_jacobian(J_tip: Array, offset: Array) -> Array:
    """(2, 2) Jacobian (m/rad) of the link-2 point at ``offset`` (2,) m from the fingertip
    centre, from the tip-centre Jacobian ``J_tip`` (2, 2): both joints turn link 2, so
    ``v = J_tip theta' + (theta_1' + theta_2') rot90(offset)``."""
    ox, oy = float(offset[0]), float(offset[1])
    J = np.array(J_tip, dtype=float)
    J[0, :] -= oy
    J[1, :] += ox
    return J


def ellipse_closest(a: float, b: float, p: Array, u0: float,
                    iters: int = 4) -> tuple[float, Array, float]:
    """Closest point of the ellipse ``(a cos u, b sin u)`` (semi-axes ``a``, ``b`` m, body
    frame) to ``p`` (2,) m near it, by Newton's method on ``f(u) = (x(u) - p) . x'(u)`` from
    the guess ``u0`` (rad; the last step's parameter: the tip moves a few micrometres per
    physics step, so a few iterations converge to machine precision). Returns ``u`` (rad),
    the inward unit normal (2,) at ``x(u)`` and the signed distance (m, negative inside).
    Scalar ``math``: this runs for every grasping finger at every physics step."""
    import math

    px, py = float(p[0]), float(p[1])
    u = float(u0)
    k = b * b - a * a
    for _ in range(iters):
        s, c = math.sin(u), math.cos(u)
        f = k * s * c + a * px * s - b * py * c
        fp = k * (c * c - s * s) + a * px * c + b * py * s
        if fp <= 0.0:
            break  # far from the boundary (not a local minimum's basin): stop
        u -= f / fp
    s, c = math.sin(u), math.cos(u)
    nx, ny = -b * c, -a * s
    nn = math.hypot(nx, ny)
    nx, ny = nx / nn, ny / nn
    dx, dy = px - a * c, py - b * s
    dist = math.hypot(dx, dy)
    if dx * nx + dy * ny > 0.0:
        dist = -dist
    return u, np.array([nx, ny]), dist


def finger_mass_matrix(len1: float, len2: float, m: float, theta_2: float) -> np.ndarray:
    """Joint-space mass matrix (2, 2) kg m^2 of a planar 2R finger of two uniform rods of
    lengths ``len1``, ``len2`` (m) and mass ``m`` (kg) each, at elbow angle ``theta_2`` (rad)."""
    i1 = m * len1 * len1 / 12.0
    i2 = m * len2 * len2 / 12.0
    c1, c2 = 0.5 * len1, 0.5 * len2
    k = m * len1 * c2 * math.cos(theta_2)
    m22 = i2 + m * c2 * c2
    m12 = m22 + k
    m11 = i1 + m * c1 * c1 + m22 + m * len1 * len1 + 2.0 * k
    return np.array([[m11, m12], [m12, m22]])


def capped_inverse_2x2(a: float, b: float, c: float, floor: float) -> np.ndarray:
    """``V diag(1 / max(w_k, floor)) V^T`` (2, 2) for the symmetric matrix ``[[a, b], [b, c]]``
    with eigenpairs ``(w_k, v_k)``: its inverse with the eigenvalues floored at ``floor``."""
    mid = 0.5 * (a + c)
    d = math.hypot(0.5 * (a - c), b)
    out = np.zeros((2, 2))
    for w in (mid - d, mid + d):
        # an eigenvector of w: (b, w - a) or (w - c, b), whichever is the longer
        v1 = (b, w - a)
        v2 = (w - c, b)
        vx, vy = v1 if abs(v1[0]) + abs(v1[1]) >= abs(v2[0]) + abs(v2[1]) else v2
        nv = math.hypot(vx, vy)
        if nv < 1e-300:
            vx, vy, nv = (1.0, 0.0, 1.0) if w == mid - d else (0.0, 1.0, 1.0)
        vx, vy = vx / nv, vy / nv
        inv = 1.0 / max(w, floor)
        out[0, 0] += inv * vx * vx
        out[0, 1] += inv * vx * vy
        out[1, 1] += inv * vy * vy
    out[1, 0] = out[0, 1]
    return out

@dataclass(frozen=True)
class FingerMeasurement:
    """One torque-controlled finger at a control step, in the palm frame ``P``: fingertip
    centre ``x`` (2,) m and tip Jacobian ``J`` (2, 2) m/rad with ``det = |det J|``
    (:meth:`gaitopt.sim.plant.HandGeometry.tip_kinematics`), joint rates ``dtheta`` (2,)
    rad/s, the object's inward unit normal ``n`` (2,) at the boundary point nearest the tip
    and the tip's distance ``gap`` (m) from it, and the joint-space mass matrix ``M`` (2, 2)
    kg m^2."""

    x: Array
    J: Array
    det: float
    dtheta: Array
    n: Array
    gap: float
    M: Array


@dataclass(frozen=True)
class GraspMeasurement:
    """What the grasp controller reads at a control step: the object's pose ``(x, y, phi)``
    and rate (3,) in ``P`` (m, rad, m/s, rad/s), the torque-mode ``fingers`` by index, the
    object's mass and yaw inertia ``m_o`` (3,) (kg, kg, kg m^2), the palm's viscous friction on
    its joints ``damping`` (3,), the Coulomb coefficient ``mu``, the nominal squeeze ``squeeze``
    (N), the tip radius ``rho`` (m; the contact lies ``rho`` from the tip centre along ``n``),
    the contact damping bandwidth ``track_bandwidth`` (rad/s), the number of fingers ``M`` and
    the joint torque limit ``tau_max`` (N m)."""

    pose: Array
    vel: Array
    fingers: dict[int, FingerMeasurement]
    m_o: Array
    damping: Array
    mu: float
    squeeze: float
    rho: float
    track_bandwidth: float
    M: int
    tau_max: float = math.inf


class GraspForceController:
    """``grasp_force``: object impedance on a shaped reference, realized by balanced contact
    forces inside the friction cones (``J_c^T f``), with the contacts' sliding damped. Its
    gains are a frozen :class:`GraspForceGains`.

    The object wrench is ``W = M_o (a_r + w^2 (q_r - q) + 2 w (v_r - q')) + c v_r`` on the
    *measured* pose ``q`` (``w = gains.object_bandwidth``, ``c`` the palm damping); each pair
    realizes its weight's share of ``W`` and of the squeeze with balanced forces inside its
    friction cones (:func:`pair_forces`), applied at the contact points by ``J_c^T f``. Each
    torque-mode finger also gets a damping of its contact point's velocity relative to the
    object's material point there (operational-space mass, capped at ``gains.mass_cap``,
    times ``2 track_bandwidth``): zero while the tip sticks and rolls, so it never drags the
    object (joint gains toward a planned trajectory do, and push a near-edge contact out of
    its cone); it stops sliding and bouncing. A tip of a pair that has not landed is servoed
    toward the object at ``gains.approach_speed`` instead (a velocity servo: a force would
    also accelerate the tip sideways, along the finger's anisotropic mobility ``J M^-1 J^T``).
    Scalar arithmetic: the pybullet plant calls it at every physics step."""

    def __init__(self, gains: GraspForceGains) -> None:
        self.gains = gains

    def torques(self, m: GraspMeasurement, pairs: list[tuple[tuple[int, int], float]],
                q_r: Array, v_r: Array, a_r: Array) -> Array:
        """Joint torques (M, 2) N m (zero rows for fingers not in ``m.fingers``).

        ``pairs``: the squeezing pairs with their weights (summing to 1; two pairs while a
        squeeze is blended from the old grasp to the new one). ``q_r``, ``v_r``, ``a_r`` (3,):
        the shaped object reference (pose, rate, acceleration; :func:`shape_reference`)."""
        gains = self.gains
        tau = np.zeros((m.M, 2))
        pose, vel, fm = m.pose, m.vel, m.fingers
        w = gains.object_bandwidth
        wrench = m.m_o * (a_r + w * w * (q_r - pose) + 2.0 * w * (v_r - vel))
        wrench = wrench + m.damping * v_r
        mu, sq, rho = m.mu, m.squeeze, m.rho
        landed = [all(fm[f].gap <= gains.landing_gap_m for f in pair) for pair, _ in pairs]
        # pairs that hold share the wrench and the squeeze; a pair with a tip still off the
        # object (just placed, not pressing) only brings that tip in (approaching)
        total = sum(wt for (_, wt), on in zip(pairs, landed, strict=True) if on)
        approaching: set[int] = set()
        # per finger: the contact point's Jacobian J_c (2, 2) and the force it exerts (2,)
        J_c = {f: contact_jacobian(fm[f].J, rho * fm[f].n) for f in fm}
        force = {f: [0.0, 0.0] for f in fm}
        for (pair, weight), on in zip(pairs, landed, strict=True):
            if not on:
                approaching |= {f for f in pair if fm[f].gap > gains.landing_gap_m}
                continue
            if weight <= 0.0 or min(fm[f].det for f in pair) < 1e-12:
                continue
            share = weight / total
            n = np.array([fm[f].n for f in pair])
            c = np.array([fm[f].x for f in pair]) + rho * n
            forces, _ = pair_forces(c, n, pose[:2], share * wrench, share * sq, mu,
                                    gains.friction_use, share * gains.min_normal_fraction * sq,
                                    share * gains.max_squeeze * sq, gains.max_margin,
                                    [J_c[f].tolist() for f in pair] if gains.max_margin
                                    else None, m.tau_max)
            for k, f in enumerate(pair):
                force[f][0] += float(forces[k, 0])
                force[f][1] += float(forces[k, 1])
        wd = 2.0 * float(m.track_bandwidth)
        px, py, w_o = float(pose[0]), float(pose[1]), float(vel[2])
        vx_o, vy_o = float(vel[0]), float(vel[1])
        floor = 1.0 / gains.mass_cap
        for f, fi in fm.items():
            nx, ny = float(fi.n[0]), float(fi.n[1])
            (j00, j01), (j10, j11) = J_c[f].tolist()
            # the link-2 point at the contact and the object's material point there
            rx = float(fi.x[0]) + rho * nx - px
            ry = float(fi.x[1]) + rho * ny - py
            d0, d1 = float(fi.dtheta[0]), float(fi.dtheta[1])
            sx = j00 * d0 + j01 * d1 - (vx_o - w_o * ry)
            sy = j10 * d0 + j11 * d1 - (vy_o + w_o * rx)
            if f in approaching:
                sx -= gains.approach_speed * nx
                sy -= gains.approach_speed * ny
            # the contact point's operational-space mass (J_c M^-1 J_c^T)^-1, its eigenvalues
            # capped at gains.mass_cap: near the straight-finger singularity it grows without
            # bound along the finger, and so would the damping force (from the mobility
            # J_c M^-1 J_c^T, which stays finite at the singularity)
            m11, m12, m22 = float(fi.M[0, 0]), float(fi.M[0, 1]), float(fi.M[1, 1])
            det_m = m11 * m22 - m12 * m12
            i11, i12, i22 = m22 / det_m, -m12 / det_m, m11 / det_m
            # A = J_c M^-1, mob = A J_c^T
            a00 = j00 * i11 + j01 * i12
            a01 = j00 * i12 + j01 * i22
            a10 = j10 * i11 + j11 * i12
            a11 = j10 * i12 + j11 * i22
            Lam = capped_inverse_2x2(a00 * j00 + a01 * j01, a00 * j10 + a01 * j11,
                                     a10 * j10 + a11 * j11, floor)
            # the contact's relative velocity damped (zero while the tip sticks or rolls: it
            # acts only when the tip slides or bounces, and never pulls the object along),
            # plus the pair's contact force, both through J_c^T
            fx = force[f][0] - wd * (float(Lam[0, 0]) * sx + float(Lam[0, 1]) * sy)
            fy = force[f][1] - wd * (float(Lam[1, 0]) * sx + float(Lam[1, 1]) * sy)
            tau[f, 0] += j00 * fx + j10 * fy
            tau[f, 1] += j01 * fx + j11 * fy
        return tau


#: the pybullet plant's grasp controllers of a squeezing pair, by name: a class taking its
#: gains, whose ``torques`` maps a :class:`GraspMeasurement` to joint torques.
#: ``PlantConfig.grasp_control`` selects one; an unknown name lists the valid ones.
GRASP_CONTROLS: Registry[type[GraspForceController]] = Registry("grasp control")
GRASP_CONTROLS.add(DEFAULT_GRASP_CONTROL, GraspForceController)
