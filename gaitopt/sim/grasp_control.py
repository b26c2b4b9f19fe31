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

#: the pybullet plant's grasp controllers of a squeezing pair, by name (value: a one-line
#: description; the plant implements each, :class:`gaitopt.sim.pybullet_plant.PybulletPlant`).
#: ``PlantConfig.grasp_control`` selects one; an unknown name lists the valid ones.
GRASP_CONTROLS: Registry[str] = Registry("grasp control")
GRASP_CONTROLS.add("grasp_force", "object impedance on a shaped reference, realized by "
                   "balanced contact forces inside the friction cones (J_c^T f), normal "
                   "damping; the squeeze is blended from the old pair to the new one while "
                   "three fingers touch (the default)")
#: the default grasp controller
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
