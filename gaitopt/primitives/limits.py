"""Vectorized limit margins of a finger that holds a body-fixed contact point.

Manipulate (:mod:`gaitopt.primitives.manipulate`) integrates eq. (4) and stops on the hand's
exact COLLISION_DETECT / WS_LIMIT. Grasp Select needs the same limits for many candidate
contacts and scenarios at once, so this module evaluates them in closed form, vectorized over any
broadcast shape:

* a finger whose tip sticks to the body point ``x(u)`` while the object turns about its centre
  has, at object angle ``phi``, the joint angles ``theta = IK(c + R(phi) x(u))`` on its elbow
  branch (the branch cannot change without passing ``theta_2 = 0``, which WS_LIMIT forbids);
  this is the exact solution of eq. (4) for a body-fixed contact, without integration error;
* WS_LIMIT margin: ``min(|theta_2| - theta_preset, theta2_max - |theta_2|)`` (rad);
* COLLISION_DETECT margin: the minimum of the ellipse implicit function
  ``Omega(p) = x^2/a^2 + y^2/b^2 - 1`` over each link segment, in closed form (``Omega`` along a
  segment is a quadratic in the segment parameter), with link 2 cut before the fingertip at the
  hand's last discretization point (``1 - 1/n_per_link`` of its length; the tip itself is on
  the boundary by construction). ``Omega < 0`` is "inside" exactly as RELATIVE_LOCATION;
* unreachable points get margin ``-1``.

The combined margin ``min(ws, Omega_link1, Omega_link2)`` is negative exactly when the
hand's WS_LIMIT or COLLISION_DETECT fires (up to the hand's 1e-6 m tolerance and the continuous
vs discretized link, both far below the 0.01 deg event accuracy of Manipulate on the rotation).

All positions in metres, angles in radians; the object centre is ``center`` (2,) in the palm
frame, ``a, b`` its semi-axes (they may carry a scenario axis through broadcasting).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitopt.core.hand import Hand

__all__ = ["FingerMargins", "finger_margins", "rotation_until_limit", "seg_omega_min"]

Array = NDArray[np.float64]


class FingerMargins(NamedTuple):
    """Margins of a finger holding a body point (see module docstring); all of the broadcast
    shape ``S``. ``total`` is the combined margin (< 0: limited), ``theta`` (S + (2,)) the joint
    angles (nan where unreachable)."""

    total: Array
    ws: Array
    link1: Array
    link2: Array
    theta: Array


def seg_omega_min(p0: Array, d: Array, a: ArrayLike, b: ArrayLike, t_hi: float = 1.0) -> Array:
    """``min_{t in [0, t_hi]} Omega(p0 + t d)`` for segments in the body frame.

    ``p0``, ``d``: (..., 2) start and direction (m); ``a``, ``b``: semi-axes (m, broadcast to
    ``...``). Returns (...) dimensionless. Exact: ``Omega`` is a convex quadratic in ``t``.
    """
    aa = np.asarray(a, float)
    bb = np.asarray(b, float)
    qa = (d[..., 0] / aa) ** 2 + (d[..., 1] / bb) ** 2
    qb = 2.0 * (p0[..., 0] * d[..., 0] / aa**2 + p0[..., 1] * d[..., 1] / bb**2)
    qc = (p0[..., 0] / aa) ** 2 + (p0[..., 1] / bb) ** 2 - 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = np.where(qa > 0, -qb / (2.0 * qa), 0.0)
    ts = np.clip(ts, 0.0, t_hi)
    return np.asarray(qa * ts**2 + qb * ts + qc)


def finger_margins(
    hand: Hand,
    i: int,
    elbow: ArrayLike,
    u: ArrayLike,
    phi: ArrayLike,
    a: ArrayLike,
    b: ArrayLike,
    center: ArrayLike = (0.0, 0.0),
    n_per_link: int = 10,
) -> FingerMargins:
    """Limit margins of finger ``i`` (elbow branch ``elbow`` = +1/-1, or an array of them that
    broadcasts with ``u``) whose tip holds the body
    point ``x(u) = (a cos u, b sin u)`` when the object (centre ``center`` (..., 2) in P, m)
    is at angle ``phi`` (rad). ``u``, ``phi``, ``a``, ``b`` and ``center[..., k]`` broadcast
    together to a shape ``S``; returns :class:`FingerMargins` of shape ``S``."""
    uu = np.asarray(u, float)
    ph = np.asarray(phi, float)
    aa = np.asarray(a, float)
    bb = np.asarray(b, float)
    c = np.asarray(center, float)
    cx, cy = c[..., 0], c[..., 1]
    # body point and its palm-frame position
    xb, yb = aa * np.cos(uu), bb * np.sin(uu)
    cp, sp = np.cos(ph), np.sin(ph)
    wx = cx + cp * xb - sp * yb
    wy = cy + sp * xb + cp * yb
    g = hand.bases[i]
    # into the base frame S_i: R^T (w - o)
    dx, dy = wx - g[0, 2], wy - g[1, 2]
    px = g[0, 0] * dx + g[1, 0] * dy
    py = g[0, 1] * dx + g[1, 1] * dy
    l1, l2 = hand.len1, hand.len2
    c2 = (px**2 + py**2 - l1**2 - l2**2) / (2.0 * l1 * l2)
    reach = np.abs(c2) <= 1.0
    t2 = np.asarray(elbow, float) * np.arccos(np.clip(c2, -1.0, 1.0))
    t1 = np.arctan2(py, px) - np.arctan2(l2 * np.sin(t2), l1 + l2 * np.cos(t2))
    t1 = np.arctan2(np.sin(t1), np.cos(t1))
    at2 = np.abs(t2)
    ws = np.minimum(at2 - hand.theta_preset, hand.theta2_max - at2)
    # elbow in P
    ex_s, ey_s = l1 * np.cos(t1), l1 * np.sin(t1)
    ex = g[0, 2] + g[0, 0] * ex_s + g[0, 1] * ey_s
    ey = g[1, 2] + g[1, 0] * ex_s + g[1, 1] * ey_s
    # to the body frame: R(phi)^T (p - c)
    def to_body(qx: Array, qy: Array) -> Array:
        rx, ry = qx - cx, qy - cy
        return np.stack([cp * rx + sp * ry, -sp * rx + cp * ry], axis=-1)

    base_b = to_body(np.broadcast_to(g[0, 2], ex.shape), np.broadcast_to(g[1, 2], ey.shape))
    elbow_b = to_body(ex, ey)
    tip_b = np.stack(np.broadcast_arrays(xb, yb), axis=-1)
    tip_b = np.broadcast_to(tip_b, elbow_b.shape)
    m1 = seg_omega_min(base_b, elbow_b - base_b, aa, bb, 1.0)
    m2 = seg_omega_min(elbow_b, tip_b - elbow_b, aa, bb, 1.0 - 1.0 / n_per_link)
    total = np.minimum(ws, np.minimum(m1, m2))
    total = np.where(reach, total, -1.0)
    theta = np.stack([t1, t2], axis=-1)
    theta = np.where(reach[..., None], theta, np.nan)
    return FingerMargins(total, ws, m1, m2, theta)


def _total_margin(hand: Hand, i: int, E: Array, U: Array, PH: Array, A: Array, B: Array,
                  CX: Array, CY: Array, n_per_link: int = 10) -> Array:
    """:func:`finger_margins` ``.total`` for same-shape arrays, without building the other
    outputs (the same arithmetic, component-wise: no stacking or broadcasting copies)."""
    xb, yb = A * np.cos(U), B * np.sin(U)
    cp, sp = np.cos(PH), np.sin(PH)
    wx = CX + cp * xb - sp * yb
    wy = CY + sp * xb + cp * yb
    g = hand.bases[i]
    dx, dy = wx - g[0, 2], wy - g[1, 2]
    px = g[0, 0] * dx + g[1, 0] * dy
    py = g[0, 1] * dx + g[1, 1] * dy
    l1, l2 = hand.len1, hand.len2
    c2 = (px**2 + py**2 - l1**2 - l2**2) / (2.0 * l1 * l2)
    reach = np.abs(c2) <= 1.0
    t2 = E * np.arccos(np.clip(c2, -1.0, 1.0))
    t1 = np.arctan2(py, px) - np.arctan2(l2 * np.sin(t2), l1 + l2 * np.cos(t2))
    t1 = np.arctan2(np.sin(t1), np.cos(t1))
    at2 = np.abs(t2)
    ws = np.minimum(at2 - hand.theta_preset, hand.theta2_max - at2)
    ex_s, ey_s = l1 * np.cos(t1), l1 * np.sin(t1)
    ex = g[0, 2] + g[0, 0] * ex_s + g[0, 1] * ey_s
    ey = g[1, 2] + g[1, 0] * ex_s + g[1, 1] * ey_s
    rx, ry = g[0, 2] - CX, g[1, 2] - CY
    b0x, b0y = cp * rx + sp * ry, -sp * rx + cp * ry
    rx, ry = ex - CX, ey - CY
    e0x, e0y = cp * rx + sp * ry, -sp * rx + cp * ry

    def seg_min(p0x: Array, p0y: Array, ddx: Array, ddy: Array, t_hi: float) -> Array:
        qa = (ddx / A) ** 2 + (ddy / B) ** 2
        qb = 2.0 * (p0x * ddx / A**2 + p0y * ddy / B**2)
        qc = (p0x / A) ** 2 + (p0y / B) ** 2 - 1.0
        with np.errstate(divide="ignore", invalid="ignore"):
            ts = np.where(qa > 0, -qb / (2.0 * qa), 0.0)
        ts = np.clip(ts, 0.0, t_hi)
        return np.asarray(qa * ts**2 + qb * ts + qc)

    m1 = seg_min(b0x, b0y, e0x - b0x, e0y - b0y, 1.0)
    m2 = seg_min(e0x, e0y, xb - e0x, yb - e0y, 1.0 - 1.0 / n_per_link)
    return np.asarray(np.where(reach, np.minimum(ws, np.minimum(m1, m2)), -1.0))


def rotation_until_limit(
    hand: Hand,
    i: int,
    elbow: ArrayLike,
    u: ArrayLike,
    phi0: ArrayLike,
    direction: int,
    a: ArrayLike,
    b: ArrayLike,
    center: ArrayLike = (0.0, 0.0),
    horizon: float = np.pi,
    step: float = np.radians(2.0),
    refine: int = 6,
    first_chunk: int = 4,
) -> Array:
    """Rotation (rad, >= 0) in ``direction`` (+1 counter-clockwise, -1 clockwise) from ``phi0``
    until finger ``i`` holding body point ``x(u)`` on branch ``elbow`` (+1/-1, or an array of
    them) is limited (combined margin < 0), capped at ``horizon``. Broadcast shape ``S`` of
    (elbow, u, phi0, a, b, center) -> (S,). Zero if the finger is limited (or cannot reach) at
    ``phi0``. The first crossing is bracketed on a grid of ``step`` (rad), bisected ``refine``
    times and finished by one linear interpolation of the margin in the last bracket (of width
    ``step / 2**refine``).

    The grid is marched in chunks (``first_chunk`` steps, then doubling), each evaluated only
    for the points not yet limited: the same grid, bracket and bisection as evaluating the
    whole grid at once, without the work past each point's first crossing (most contacts are
    limited long before the horizon)."""
    n = int(np.ceil(horizon / step))
    ks = np.minimum(np.arange(n + 1) * step, horizon)
    d = float(np.sign(direction))
    cc = np.asarray(center, float)
    shape = np.broadcast_shapes(np.shape(elbow), np.shape(u), np.shape(phi0), np.shape(a),
                                np.shape(b), cc.shape[:-1])
    flat = [np.broadcast_to(np.asarray(v, float), shape).ravel()
            for v in (elbow, u, phi0, a, b, cc[..., 0], cc[..., 1])]
    E, U, P0, A, B, CX, CY = flat
    N = U.size
    out = np.full(N, float(horizon))
    # bracket of every point that crosses: grid indices k - 1, k and the margins there
    b_idx = np.zeros(N, int)
    b_lo = np.zeros(N)
    b_hi = np.zeros(N)
    crossed = np.zeros(N, bool)
    pend = np.arange(N)
    m_last = np.zeros(N)  # margin at the last evaluated grid index of each pending point
    k0, chunk = 0, max(1, int(first_chunk))
    while pend.size and k0 <= n:
        kc = ks[k0: k0 + chunk]
        shp = (pend.size, kc.size)
        Ep, Up, Ap, Bp, Xp, Yp = (np.broadcast_to(v[pend, None], shp)
                                  for v in (E, U, A, B, CX, CY))
        m = _total_margin(hand, i, Ep, Up, P0[pend, None] + d * kc, Ap, Bp, Xp, Yp)
        bad = m < 0.0
        hit = bad.any(axis=1)
        if hit.any():
            j = np.argmax(bad[hit], axis=1)
            g = pend[hit]
            kg = k0 + j
            at0 = kg == 0
            out[g[at0]] = 0.0
            mh = m[hit]
            prev = np.where(j > 0, mh[np.arange(len(j)), np.maximum(j - 1, 0)], m_last[g])
            cr = ~at0
            crossed[g[cr]] = True
            b_idx[g[cr]] = kg[cr]
            b_lo[g[cr]] = prev[cr]
            b_hi[g[cr]] = mh[np.arange(len(j)), j][cr]
        keep = ~hit
        pend = pend[keep]
        m_last[pend] = m[keep, -1]
        k0 += chunk
        chunk *= 2
    idx = np.nonzero(crossed)[0]
    if idx.size:
        lo = ks[b_idx[idx] - 1]
        hi = ks[b_idx[idx]]
        m_lo, m_hi = b_lo[idx], b_hi[idx]
        Ei, Ui, Pi, Ai, Bi, Xi, Yi = (v[idx] for v in (E, U, P0, A, B, CX, CY))
        for _ in range(refine):
            mid = 0.5 * (lo + hi)
            mm = _total_margin(hand, i, Ei, Ui, Pi + d * mid, Ai, Bi, Xi, Yi)
            lim = mm < 0.0
            hi = np.where(lim, mid, hi)
            m_hi = np.where(lim, mm, m_hi)
            lo = np.where(lim, lo, mid)
            m_lo = np.where(lim, m_lo, mm)
        # last bracket: linear interpolation of the margin (regula falsi step)
        w = np.clip(m_lo / np.maximum(m_lo - m_hi, 1e-300), 0.0, 1.0)
        out[idx] = lo + w * (hi - lo)
    return np.asarray(out).reshape(shape)
