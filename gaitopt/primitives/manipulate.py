"""MANIPULATE (paper Algorithm 1): rotate the grasped object until a limit.

The two grasping fingers ``(i, j)`` keep their fingertips on body-fixed points (point contact
with friction, no slip) while the object turns about its centre with body twist
``V_b = [0, 0, phi_dot]``. The joint rates come from eq. (4), ``J_h(theta) theta_dot = G^T
V_b`` (:func:`gaitopt.core.grasp.solve_manipulation`, contact frames fixed to the body at the
start), integrated with scipy's ``solve_ivp`` (DOP853, rtol 1e-9).

Stopping events, located by ``solve_ivp``'s root finding on the dense output (well below the
required 0.01 deg; checked in the tests against bisection on the closed-form IK solution):

* WS_LIMIT of a grasping finger: ``|theta_2| = theta_preset`` or ``|theta_2| = theta2_max``;
* COLLISION_DETECT of a grasping finger: a link point enters the object, i.e. the minimum of
  ``Omega`` along link 1, or along link 2 up to the hand's last discretization point before the
  tip, crosses zero (closed form, :func:`gaitopt.primitives.limits.seg_omega_min`);
* the requested angle ``phi_stop``; a sector boundary (``sector_bounds = (lo, hi)``, rad);
* the safety horizon ``max_rotation`` (default one full turn).

After a limit event the object is left a hair (1e-6 rad, 6e-5 deg) past the event, so that the
hand's own WS_LIMIT / COLLISION_DETECT, which the executor reads from the measured state, see
it (the hand's collision test has a 1e-6 m tolerance, so exactly at the event it may still read
clear); the reported ``limits`` are those tests OR-ed with the finger whose event fired. A start
within 1e-9 of a limit counts as limited ("already_limited", the paper's loop does not run).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy.integrate import solve_ivp

from gaitopt.core import se2
from gaitopt.core.grasp import (
    SingularGrasp,
    contact_frames_from_tips,
    grasp_map,
    solve_manipulation,
)
from gaitopt.core.hand import Hand
from gaitopt.core.shapes import ConvexShape, Ellipse
from gaitopt.errors import InputError
from gaitopt.primitives.limits import seg_omega_min
from gaitopt.primitives.state import HandState, ManipulateResult, StopReason

__all__ = ["finger_limited", "manipulate"]

_SRC = "manipulate"
_PAST = 1e-6  #: rad past a limit event where Manipulate leaves the object


def finger_limited(hand: Hand, shape: ConvexShape, theta_i: np.ndarray, i: int,
                   pose: Sequence[float] | np.ndarray) -> bool:
    """The paper's ``l_i``: WS_LIMIT(theta_i) or COLLISION_DETECT(theta_i, phi) (hand's own
    tests). ``theta_i`` (2,) rad, ``pose`` (x, y, phi) of the object in P."""
    return bool(hand.ws_limit(theta_i) or hand.collision_detect(theta_i, i, shape, pose))


def _link_margin(hand: Hand, shape: Ellipse, theta_i: np.ndarray, i: int,
                 pose: np.ndarray) -> float:
    """Continuous COLLISION_DETECT margin (dimensionless Omega minimum over the links)."""
    seg = hand.capsules(theta_i, i)
    g_op = se2.g_inv(se2.g(float(pose[0]), float(pose[1]), float(pose[2])))
    sb = se2.transform(g_op, seg)
    n = 10
    m1 = seg_omega_min(sb[0, 0], sb[0, 1] - sb[0, 0], shape.a, shape.b, 1.0)
    m2 = seg_omega_min(sb[1, 0], sb[1, 1] - sb[1, 0], shape.a, shape.b, 1.0 - 1.0 / n)
    return float(min(m1, m2))


class _Kernel:
    """Eq. (4) and the COLLISION_DETECT event margin of one grasping pair, in scalar float
    arithmetic: the same math as :func:`gaitopt.core.grasp.hand_jacobian` /
    ``np.linalg.solve`` and :func:`_link_margin` (``manipulate`` checks the rates against
    :func:`gaitopt.core.grasp.solve_manipulation` at the start of every call, and the tests
    check both against those functions), without their per-call validation and array
    allocation, which dominated the integration (thousands of right-hand sides per call).

    ``J_h`` is block diagonal, one (2, 2) block per finger: with ``g_sc = g_ps^-1 g_po g_oc``
    (contact frame fixed to the body, object at angle ``phi`` about ``(cx, cy)``) and
    ``g_cs = g_sc^-1 = (R_cs, p_cs)``, ``B^T Ad(g_cs) J^s = [w, R_cs (q_y, -q_x) + w]`` with
    ``w = (p_cs_y, -p_cs_x)`` and ``q = len1 (cos theta_1, sin theta_1)`` the elbow in ``S_i``
    (:meth:`gaitopt.core.hand.Hand.jacobian_spatial`); each block is solved by Cramer's rule.
    """

    def __init__(self, hand: Hand, shape: Ellipse, fingers: tuple[int, int],
                 frames: list[np.ndarray], GtV: np.ndarray, center: tuple[float, float],
                 phi0: float, d: float, rate: float) -> None:
        self.l1, self.l2 = float(hand.len1), float(hand.len2)
        self.a, self.b = float(shape.a), float(shape.b)
        self.cx, self.cy = center
        self.phi0, self.d, self.rate = phi0, d, rate
        self.fingers = []
        for k, f in enumerate(fingers):
            g = hand.bases[f]
            fr = np.asarray(frames[k], float)
            self.fingers.append((
                float(g[0, 0]), float(g[0, 1]), float(g[1, 0]), float(g[1, 1]),  # R_ps
                float(g[0, 2]), float(g[1, 2]),  # o_s
                float(fr[0, 0]), float(fr[0, 1]), float(fr[1, 0]), float(fr[1, 1]),  # R_oc
                float(fr[0, 2]), float(fr[1, 2]),  # x_c (body frame)
                float(GtV[2 * k]), float(GtV[2 * k + 1]),
            ))

    def rates(self, s: float, y: np.ndarray) -> np.ndarray:
        """``d y / d s`` (4,): joint rates of both fingers per rad of rotation ``s``."""
        phi = self.phi0 + self.d * s
        cph, sph = math.cos(phi), math.sin(phi)
        yl = y.tolist()
        out = [0.0, 0.0, 0.0, 0.0]
        for k in range(2):
            (r00, r01, r10, r11, ox, oy, c00, c01, c10, c11, xc, yc, v0, v1) = self.fingers[k]
            # R_po R_oc and the contact point in P
            m00, m01 = cph * c00 - sph * c10, cph * c01 - sph * c11
            m10, m11 = sph * c00 + cph * c10, sph * c01 + cph * c11
            px = self.cx + cph * xc - sph * yc - ox
            py = self.cy + sph * xc + cph * yc - oy
            # g_sc = (R_ps^T M, R_ps^T (p - o_s))
            s00, s01 = r00 * m00 + r10 * m10, r00 * m01 + r10 * m11
            s10, s11 = r01 * m00 + r11 * m10, r01 * m01 + r11 * m11
            qx, qy = r00 * px + r10 * py, r01 * px + r11 * py
            # g_cs = (R_sc^T, -R_sc^T p_sc)
            pcx = -(s00 * qx + s10 * qy)
            pcy = -(s01 * qx + s11 * qy)
            w0, w1 = pcy, -pcx
            t1 = yl[2 * k]
            ex, ey = self.l1 * math.cos(t1), self.l1 * math.sin(t1)
            a01 = s00 * ey + s10 * (-ex) + w0
            a11 = s01 * ey + s11 * (-ex) + w1
            det = w0 * a11 - a01 * w1
            if det == 0.0 or not math.isfinite(det):
                raise np.linalg.LinAlgError("Singular matrix")
            out[2 * k] = (v0 * a11 - a01 * v1) / det / self.rate
            out[2 * k + 1] = (w0 * v1 - w1 * v0) / det / self.rate
        return np.array(out)

    def link_margin(self, k: int, t1: float, t2: float, s: float) -> float:
        """:func:`_link_margin` of finger ``k`` (0, 1 of the pair) at joint angles
        ``(t1, t2)`` (rad) and rotation ``s`` (rad)."""
        (r00, r01, r10, r11, ox, oy, *_rest) = self.fingers[k]
        phi = self.phi0 + self.d * s
        cph, sph = math.cos(phi), math.sin(phi)
        exs, eys = self.l1 * math.cos(t1), self.l1 * math.sin(t1)
        fxs = exs + self.l2 * math.cos(t1 + t2)
        fys = eys + self.l2 * math.sin(t1 + t2)
        pts = []
        for qx, qy in ((0.0, 0.0), (exs, eys), (fxs, fys)):
            wx = ox + r00 * qx + r01 * qy - self.cx
            wy = oy + r10 * qx + r11 * qy - self.cy
            pts.append((cph * wx + sph * wy, -sph * wx + cph * wy))
        m1 = _seg_omega_min_scalar(pts[0], pts[1], self.a, self.b, 1.0)
        m2 = _seg_omega_min_scalar(pts[1], pts[2], self.a, self.b, 1.0 - 1.0 / 10)
        return min(m1, m2)


def _seg_omega_min_scalar(p: tuple[float, float], q: tuple[float, float], a: float, b: float,
                          t_hi: float) -> float:
    """:func:`gaitopt.primitives.limits.seg_omega_min` for one segment ``p -> q`` (body
    frame, m): the minimum of ``Omega`` over ``t in [0, t_hi]`` (a convex quadratic)."""
    dx, dy = q[0] - p[0], q[1] - p[1]
    qa = (dx / a) ** 2 + (dy / b) ** 2
    qb = 2.0 * (p[0] * dx / a**2 + p[1] * dy / b**2)
    qc = (p[0] / a) ** 2 + (p[1] / b) ** 2 - 1.0
    t = -qb / (2.0 * qa) if qa > 0 else 0.0
    t = min(max(t, 0.0), t_hi)
    return qa * t**2 + qb * t + qc


def manipulate(
    hand: Hand,
    shape: Ellipse,
    state: HandState,
    fingers: tuple[int, int],
    phi_dot: float,
    phi_stop: float | None = None,
    sector_bounds: tuple[float, float] | None = None,
    max_rotation: float = 2 * math.pi,
    rtol: float = 1e-9,
    atol: float = 1e-11,
) -> ManipulateResult:
    """Rotate the object with the grasping ``fingers = (i, j)`` at ``phi_dot`` (rad/s, its sign
    is the direction; the magnitude only scales time) until the first of: a limit of finger i or
    j, ``phi = phi_stop`` (rad, absolute), ``phi`` leaving ``sector_bounds = (lo, hi)`` (rad,
    absolute, ``lo < hi``), or a rotation of ``max_rotation`` (rad).

    ``state``: the measured :class:`HandState` (both grasping fingers must have ``p`` True);
    the object rotates about its centre ``(x, y)``. Returns :class:`ManipulateResult` with the
    final joint angles (M, 2), the final ``phi``, the limits (M,), the reason, and the joint
    trajectory (K, M, 2) with ``phi`` along it (K,).
    """
    i, j = (int(f) for f in fingers)
    M = state.M
    if M != hand.M:
        raise InputError("state.theta", state.theta.shape, f"hand has {hand.M} fingers", _SRC)
    if i == j or not (0 <= i < M and 0 <= j < M):
        raise InputError("fingers", fingers, f"two distinct indices in 0..{M - 1}", _SRC)
    if not (state.p[i] and state.p[j]):
        raise InputError("fingers", fingers, f"both must be in contact (p = {state.p.tolist()})",
                         _SRC)
    if not (math.isfinite(phi_dot) and phi_dot != 0.0):
        raise InputError("phi_dot", phi_dot, "must be finite and non-zero (rad/s)", _SRC)
    d = 1.0 if phi_dot > 0 else -1.0
    phi0 = state.phi
    if phi_stop is not None:
        if not math.isfinite(phi_stop) or (phi_stop - phi0) * d < 0:
            raise InputError("phi_stop", phi_stop,
                             f"must lie ahead of phi = {phi0:.6g} in the direction of phi_dot",
                             _SRC)
    if sector_bounds is not None:
        lo, hi = (float(v) for v in sector_bounds)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InputError("sector_bounds", sector_bounds, "must be finite with lo < hi", _SRC)
    if not (math.isfinite(max_rotation) and max_rotation > 0):
        raise InputError("max_rotation", max_rotation, "must be > 0 (rad)", _SRC)

    theta0 = np.array(state.theta, dtype=float)
    pose0 = np.array(state.pose, dtype=float)
    cx, cy = float(pose0[0]), float(pose0[1])

    def pose_at(phi: float) -> np.ndarray:
        return np.array([cx, cy, phi])

    # already limited: the paper's loop body never runs (a margin within 1e-9 of a limit
    # counts, so a state Manipulate itself stopped at is never restarted into the limit)
    lim0 = np.zeros(M, dtype=bool)
    for f in (i, j):
        t2 = abs(math.atan2(math.sin(theta0[f][1]), math.cos(theta0[f][1])))
        near = (t2 - hand.theta_preset < 1e-9 or hand.theta2_max - t2 < 1e-9
                or _link_margin(hand, shape, theta0[f], f, pose0) < 1e-9)
        lim0[f] = near or finger_limited(hand, shape, theta0[f], f, pose0)
    if lim0.any():
        return ManipulateResult(theta0, phi0, lim0, "already_limited", theta0[None],
                                np.array([phi0]), state, 0.0)

    frames = contact_frames_from_tips(hand, theta0, [i, j], shape, pose0)
    V_b = np.array([0.0, 0.0, phi_dot])
    rate = abs(phi_dot)
    # integrate in the rotated angle s = d (phi - phi0) >= 0 (time = s / rate)
    s_end = max_rotation
    if phi_stop is not None:
        s_end = min(s_end, abs(phi_stop - phi0))

    # eq. (4): G^T V_b is constant (body-fixed contact frames, constant body twist), so it is
    # formed once; J_h(theta, phi) is re-formed at every stage. Same math as
    # gaitopt.core.grasp.solve_manipulation (checked once here), minus its per-call checks.
    GtV = grasp_map(frames).T @ V_b
    td0 = solve_manipulation(hand, theta0, [i, j], shape, pose0, V_b, g_ocs=frames)

    kern = _Kernel(hand, shape, (i, j), frames, GtV, (cx, cy), phi0, d, rate)
    rhs = kern.rates

    if not np.allclose(rhs(0.0, np.concatenate([theta0[i], theta0[j]])) * rate,
                       np.concatenate([td0[i], td0[j]]), rtol=1e-9, atol=1e-12):
        raise RuntimeError("manipulate: eq. (4) kernel disagrees with core")  # pragma: no cover

    events: list[Callable[..., float]] = []
    owners: list[int | None] = []
    for k, f in enumerate((i, j)):
        off = 2 * k

        def ev_ws_lo(s: float, y: np.ndarray, off: int = off) -> float:
            t2 = math.atan2(math.sin(y[off + 1]), math.cos(y[off + 1]))
            return abs(t2) - hand.theta_preset

        def ev_ws_hi(s: float, y: np.ndarray, off: int = off) -> float:
            t2 = math.atan2(math.sin(y[off + 1]), math.cos(y[off + 1]))
            return hand.theta2_max - abs(t2)

        def ev_col(s: float, y: np.ndarray, off: int = off, k: int = k) -> float:
            return kern.link_margin(k, float(y[off]), float(y[off + 1]), s)

        for ev in (ev_ws_lo, ev_ws_hi, ev_col):
            ev.terminal = True  # type: ignore[attr-defined]
            ev.direction = -1  # type: ignore[attr-defined]
            events.append(ev)
            owners.append(f)
    if sector_bounds is not None:
        lo, hi = (float(v) for v in sector_bounds)
        bound = hi if d > 0 else lo
        if (bound - phi0) * d <= 0:
            return ManipulateResult(theta0, phi0, lim0, "sector", theta0[None],
                                    np.array([phi0]), state, 0.0)

        def ev_sector(s: float, y: np.ndarray, bound: float = bound) -> float:
            return (bound - (phi0 + d * s)) * d

        ev_sector.terminal = True  # type: ignore[attr-defined]
        ev_sector.direction = -1  # type: ignore[attr-defined]
        events.append(ev_sector)
        owners.append(None)

    y_init = np.concatenate([theta0[i], theta0[j]])
    try:
        sol = solve_ivp(rhs, (0.0, s_end), y_init, method="DOP853", rtol=rtol, atol=atol,
                        events=events)
    except np.linalg.LinAlgError:
        # J_h singular (theta_2 = 0) can only be reached past WS_LIMIT, whose event stops first
        raise SingularGrasp(f"J_h singular while rotating with fingers {fingers}") from None
    ss = np.asarray(sol.t)
    ys = np.asarray(sol.y).T
    reason: StopReason = ("phi_stop" if phi_stop is not None and s_end < max_rotation
                          else "horizon")
    fired: int | None = None
    s_stop = float(ss[-1])
    if sol.status == 1:
        # earliest event
        best = math.inf
        for k, te in enumerate(sol.t_events):
            if len(te) and te[0] < best:
                best, fired = float(te[0]), k
        s_stop = best
        reason = "sector" if fired is not None and owners[fired] is None else "limit"
        ye = sol.y_events[fired][0] if fired is not None else ys[-1]
        if not np.isclose(ss[-1], s_stop):
            ss = np.append(ss, s_stop)
            ys = np.vstack([ys, ye])
        else:
            ys[-1] = ye
    traj = np.repeat(theta0[None], len(ss), axis=0)
    traj[:, i] = ys[:, :2]
    traj[:, j] = ys[:, 2:]
    theta_f = traj[-1].copy()
    phi_f = phi0 + d * s_stop
    limits = np.zeros(M, dtype=bool)
    if reason == "limit":
        # step a hair (1e-6 rad) past the event so that the hand's own tests, which the
        # executor reads from the measured state, see the limit the event located
        y_f = np.concatenate([theta_f[i], theta_f[j]])
        y_past = y_f + rhs(s_stop, y_f) * _PAST
        theta_f[i], theta_f[j] = y_past[:2], y_past[2:]
        s_stop += _PAST
        phi_f = phi0 + d * s_stop
        traj[-1] = theta_f
        ss[-1] = s_stop
    for f in (i, j):
        limits[f] = finger_limited(hand, shape, theta_f[f], f, pose_at(phi_f))
    if reason == "limit" and fired is not None:
        owner = owners[fired]
        if owner is not None:
            limits[owner] = True
    u_new = None
    if state.u is not None:
        u_new = state.u
    final = state.with_(theta=theta_f, pose=pose_at(phi_f), u=u_new)
    return ManipulateResult(theta_f, phi_f, limits, reason, traj, phi0 + d * ss, final,
                            d * s_stop)
