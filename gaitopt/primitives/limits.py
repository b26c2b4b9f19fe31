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

import math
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


#: evaluations (points x angles) that cost about as much as the overhead of one vectorized
#: margin call (about 100 numpy calls on small arrays, measured on a 2-core machine): the march
#: and the bisection of :func:`rotation_until_limit` batch more angles per call for few points
BATCH = 256


class _Points(NamedTuple):
    """Per-point invariants of :func:`_total_margin` for finger ``i``, each (N, 1): branch,
    body point of the contact (m, body frame), semi-axes and their squares (m, m^2), object
    centre (m, P) and the finger's base minus the centre (m, P)."""

    E: Array
    xb: Array
    yb: Array
    A: Array
    B: Array
    A2: Array
    B2: Array
    CX: Array
    CY: Array
    RX: Array
    RY: Array

    def take(self, idx: NDArray[np.intp]) -> _Points:
        return _Points(*(v[idx] for v in self))


def _points(hand: Hand, i: int, E: Array, U: Array, A: Array, B: Array, CX: Array,
            CY: Array) -> _Points:
    """:class:`_Points` of flat (N,) inputs (branch, contact u rad, semi-axes m, centre m)."""
    e, u, a, b, cx, cy = (v[:, None] for v in (E, U, A, B, CX, CY))
    g = hand.bases[i]
    return _Points(e, a * np.cos(u), b * np.sin(u), a, b, a**2, b**2, cx, cy, g[0, 2] - cx,
                   g[1, 2] - cy)


def _total_margin(hand: Hand, i: int, q: _Points, PH: Array, n_per_link: int = 10,
                  trig: tuple[Array, Array] | None = None) -> Array:
    """:func:`finger_margins` ``.total`` of the points ``q`` ((N, 1) columns) at object angles
    ``PH`` (N, k) rad -> (N, k), without building the other outputs: the same arithmetic,
    element by element (so the same numbers bit for bit), with the angle-independent terms
    precomputed in ``q`` and both links' segment minima in one stacked evaluation (these
    arrays are small: the number of numpy calls, not the arithmetic, is the cost).
    ``trig``: ``(cos PH, sin PH)`` when the caller has them (the same values)."""
    A, B, A2, B2, CX, CY = q.A, q.B, q.A2, q.B2, q.CX, q.CY
    xb, yb = q.xb, q.yb
    cp, sp = (np.cos(PH), np.sin(PH)) if trig is None else trig
    wx = CX + cp * xb - sp * yb
    wy = CY + sp * xb + cp * yb
    g = hand.bases[i]
    dx, dy = wx - g[0, 2], wy - g[1, 2]
    px = g[0, 0] * dx + g[1, 0] * dy
    py = g[0, 1] * dx + g[1, 1] * dy
    l1, l2 = hand.len1, hand.len2
    c2 = (px**2 + py**2 - l1**2 - l2**2) / (2.0 * l1 * l2)
    reach = np.abs(c2) <= 1.0
    t2 = q.E * np.arccos(np.minimum(np.maximum(c2, -1.0), 1.0))
    t1 = np.arctan2(py, px) - np.arctan2(l2 * np.sin(t2), l1 + l2 * np.cos(t2))
    t1 = np.arctan2(np.sin(t1), np.cos(t1))
    at2 = np.abs(t2)
    ws = np.minimum(at2 - hand.theta_preset, hand.theta2_max - at2)
    ex_s, ey_s = l1 * np.cos(t1), l1 * np.sin(t1)
    ex = g[0, 2] + g[0, 0] * ex_s + g[0, 1] * ey_s
    ey = g[1, 2] + g[1, 0] * ex_s + g[1, 1] * ey_s
    # segment starts p0 (base, elbow) and directions d (to the elbow, to the tip) of both
    # links in the body frame, stacked on a leading axis of 2
    nsp = -sp
    p0x = np.empty((2, *cp.shape))
    p0y = np.empty_like(p0x)
    np.add(cp * q.RX, sp * q.RY, out=p0x[0])
    np.add(nsp * q.RX, cp * q.RY, out=p0y[0])
    rx, ry = ex - CX, ey - CY
    np.add(cp * rx, sp * ry, out=p0x[1])
    np.add(nsp * rx, cp * ry, out=p0y[1])
    ddx = np.empty_like(p0x)
    ddy = np.empty_like(p0x)
    np.subtract(p0x[1], p0x[0], out=ddx[0])
    np.subtract(xb, p0x[1], out=ddx[1])
    np.subtract(p0y[1], p0y[0], out=ddy[0])
    np.subtract(yb, p0y[1], out=ddy[1])
    # min over t in [0, t_hi] of the quadratic Omega(p0 + t d) (the caller silences 0/0);
    # link 2 is cut before the tip (module docstring)
    t_hi = np.array([1.0, 1.0 - 1.0 / n_per_link]).reshape((2,) + (1,) * cp.ndim)
    qa = (ddx / A) ** 2 + (ddy / B) ** 2
    qb = 2.0 * (p0x * ddx / A2 + p0y * ddy / B2)
    qc = (p0x / A) ** 2 + (p0y / B) ** 2 - 1.0
    ts = np.where(qa > 0, -qb / (2.0 * qa), 0.0)
    ts = np.minimum(np.maximum(ts, 0.0), t_hi)  # np.clip, without its call overhead
    m = qa * ts**2 + qb * ts + qc
    return np.asarray(np.where(reach, np.minimum(ws, np.minimum(m[0], m[1])), -1.0))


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
    batch: int | None = None,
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
    limited long before the horizon). ``batch`` (the overhead of a margin call in
    evaluations, 0: off; None: :data:`BATCH`) sizes the calls for few points: a chunk holds
    at least ``batch / points`` grid angles, and several bisection levels are evaluated in one
    call when that is cheaper by this cost model (every midpoint of the dyadic sub-grid they
    can visit, computed by the bisection's own formula, then the bisection walks it).
    Neither changes a number: the margin is evaluated point-wise by the same arithmetic at the
    same angles, only fewer numpy calls are made."""
    n = int(np.ceil(horizon / step))
    ks = np.minimum(np.arange(n + 1) * step, horizon)
    d = float(np.sign(direction))
    cc = np.asarray(center, float)
    shape = np.broadcast_shapes(np.shape(elbow), np.shape(u), np.shape(phi0), np.shape(a),
                                np.shape(b), cc.shape[:-1])
    N = math.prod(shape)

    def flat(v: ArrayLike) -> Array:
        # (N,) copy of an input broadcast to ``shape`` (scalars without numpy's broadcast_to)
        x = np.asarray(v, float)
        if x.ndim == 0:
            return np.full(N, float(x))
        return np.asarray(np.broadcast_to(x, shape).ravel())

    E, U, P0, A, B, CX, CY = (flat(v) for v in (elbow, u, phi0, a, b, cc[..., 0], cc[..., 1]))
    out = np.full(N, float(horizon))
    batch = max(0, int(BATCH if batch is None else batch))
    with np.errstate(divide="ignore", invalid="ignore"):
        q_all = _points(hand, i, E, U, A, B, CX, CY)
        # bracket of every point that crosses: grid indices k - 1, k and the margins there
        b_idx = np.zeros(N, int)
        b_lo = np.zeros(N)
        b_hi = np.zeros(N)
        crossed = np.zeros(N, bool)
        pend = np.arange(N)
        m_last = np.zeros(N)  # margin at the last evaluated grid index of each pending point
        P0u, inv = np.unique(P0, return_inverse=True)
        n_ph = P0u.size
        k0, chunk = 0, max(1, int(first_chunk))
        while pend.size and k0 <= n:
            if batch:
                chunk = max(chunk, batch // pend.size)
            kc = ks[k0: k0 + chunk]
            allp = pend.size == N  # nothing limited yet: no gathers
            q = q_all if allp else q_all.take(pend)
            if n_ph * 4 <= pend.size:
                # few distinct start angles (scenarios, or one nominal angle): the grid's
                # angles and their cos / sin once per start angle, gathered per point
                iv = inv if allp else inv[pend]
                PHu = P0u[:, None] + d * kc
                cu, su = np.cos(PHu), np.sin(PHu)
                m = _total_margin(hand, i, q, PHu[iv], trig=(cu[iv], su[iv]))
            else:
                m = _total_margin(hand, i, q,
                                  (P0[:, None] if allp else P0[pend, None]) + d * kc)
            bad = m < 0.0
            hit = bad.any(axis=1)
            if hit.any():
                g = pend[hit]
                mh = m[hit]
                j = np.argmax(bad[hit], axis=1)
                r = np.arange(j.size)
                kg = k0 + j
                out[g[kg == 0]] = 0.0
                cr = kg > 0
                gc = g[cr]
                crossed[gc] = True
                b_idx[gc] = kg[cr]
                jc, rc = j[cr], r[cr]
                # the margin one grid step before the crossing: this chunk's, or the last one's
                b_lo[gc] = np.where(jc > 0, mh[rc, np.maximum(jc - 1, 0)], m_last[gc])
                b_hi[gc] = mh[rc, jc]
                keep = ~hit
                pend = pend[keep]
                m_last[pend] = m[keep, -1]
            else:
                m_last[pend] = m[:, -1]
            k0 += chunk
            chunk *= 2
        idx = np.nonzero(crossed)[0]
        if idx.size:
            lo = ks[b_idx[idx] - 1]
            hi = ks[b_idx[idx]]
            m_lo, m_hi = b_lo[idx], b_hi[idx]
            q = q_all.take(idx)
            Pi = P0[idx, None]
            nc = idx.size
            rows = np.arange(nc)
            left = int(refine)
            while left > 0:
                # levels per margin call: a call costs about ``batch`` evaluations of
                # overhead, L levels at once evaluate 2^L - 1 midpoints per point
                L = 1
                if batch:
                    L = min(range(1, left + 1),
                            key=lambda k: -(-left // k) * (batch + (2**k - 1) * nc))
                # the dyadic sub-grid of the bracket, level by level, each midpoint by the
                # bisection's own formula from its two neighbours
                w = 2**L
                grid = np.empty((nc, w + 1))
                grid[:, 0], grid[:, w] = lo, hi
                for lev in range(L):
                    st = w >> lev
                    grid[:, st // 2: w: st] = 0.5 * (grid[:, 0: w: st] + grid[:, st: w + 1: st])
                mm_all = _total_margin(hand, i, q, Pi + d * grid[:, 1:w])
                # the bisection's walk through the sub-grid (margins padded with the bracket's)
                ext = np.empty((nc, w + 1))
                ext[:, 0], ext[:, w], ext[:, 1:w] = m_lo, m_hi, mm_all
                if nc * L <= 64:
                    # few points: a Python walk is cheaper than numpy calls on tiny arrays
                    neg = (mm_all < 0.0).tolist()
                    ia_l, ib_l = [], []
                    for row in neg:
                        ia, ib = 0, w
                        for _ in range(L):
                            ic = (ia + ib) // 2
                            if row[ic - 1]:
                                ib = ic
                            else:
                                ia = ic
                        ia_l.append(ia)
                        ib_l.append(ib)
                    ia_a, ib_a = np.array(ia_l), np.array(ib_l)
                else:
                    ia_a = np.zeros(nc, int)
                    ib_a = np.full(nc, w)
                    for _ in range(L):
                        ic = (ia_a + ib_a) // 2
                        lim = mm_all[rows, ic - 1] < 0.0
                        ib_a = np.where(lim, ic, ib_a)
                        ia_a = np.where(lim, ia_a, ic)
                lo, hi = grid[rows, ia_a], grid[rows, ib_a]
                m_lo, m_hi = ext[rows, ia_a], ext[rows, ib_a]
                left -= L
            # last bracket: linear interpolation of the margin (regula falsi step)
            wt = np.minimum(np.maximum(m_lo / np.maximum(m_lo - m_hi, 1e-300), 0.0), 1.0)
            out[idx] = lo + wt * (hi - lo)
    return np.asarray(out).reshape(shape)
