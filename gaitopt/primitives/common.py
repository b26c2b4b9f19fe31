"""Pieces shared by our primitives and the paper's: contacts from a measured state, target
ranges from the grasp database, vectorized link points and placement feasibility.

Frames: palm ``P``; object body ``O`` at ``state.pose``; contacts by the body parameter ``u``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from gaitopt.core import se2
from gaitopt.core.database import GraspDatabase
from gaitopt.core.hand import Hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError
from gaitopt.primitives.geometry import segment_segment_distance
from gaitopt.primitives.limits import finger_margins, seg_omega_min
from gaitopt.primitives.state import HandState

__all__ = [
    "TWO_PI",
    "check_select_args",
    "contact_u",
    "elbow_of",
    "link_points_batch",
    "placement_feasible",
    "surrogate_distance",
    "target_ranges",
]

Array = NDArray[np.float64]
TWO_PI = 2.0 * math.pi


def contact_u(shape: Ellipse, hand: Hand, state: HandState, finger: int) -> float:
    """Body parameter ``u`` (rad, [0, 2 pi)) of finger ``finger``'s contact: ``state.u`` when
    given, else the closest boundary point to its fingertip (body frame)."""
    if state.u is not None and math.isfinite(float(state.u[finger])):
        return float(state.u[finger]) % TWO_PI
    tip = hand.fk(state.theta[finger], finger)
    g_op = se2.g_inv(se2.g(*state.pose))
    _, u = shape.closest_point(se2.transform(g_op, tip))
    return float(u) % TWO_PI


def elbow_of(theta_i: np.ndarray) -> int:
    """Elbow branch (+1 if ``theta_2 >= 0`` else -1) of a finger's joint angles (2,) rad."""
    t2 = math.atan2(math.sin(float(theta_i[1])), math.cos(float(theta_i[1])))
    return 1 if t2 >= 0.0 else -1


def target_ranges(db: GraspDatabase, u_stay: float) -> list[tuple[float, float]]:
    """FC target ranges (rad) of the database interval holding ``u_stay``, with a range split at
    2 pi by the database re-joined (its upper end may then exceed 2 pi)."""
    rs = db.targets(db.index_of(u_stay))
    if len(rs) >= 2 and rs[0][0] == 0.0 and math.isclose(rs[-1][1], TWO_PI):
        first = rs.pop(0)
        last = rs.pop()
        rs.append((last[0], first[1] + TWO_PI))
    return rs


def check_select_args(state: HandState, hand: Hand, stay: int, aux: int, direction: int,
                      src: str) -> int:
    """Validate the arguments of ``select`` and return the finger to release (the other
    grasping finger). Raises :class:`InputError` naming the bad argument."""
    M = hand.M
    if state.M != M:
        raise InputError("state.theta", state.theta.shape, f"hand has {M} fingers", src)
    for name, v in (("stay", stay), ("aux", aux)):
        if not (isinstance(v, int | np.integer) and 0 <= int(v) < M):
            raise InputError(name, v, f"must be a finger index in 0..{M - 1}", src)
    if stay == aux:
        raise InputError("aux", aux, "must differ from stay", src)
    if not state.p[stay]:
        raise InputError("stay", stay, "the finger that stays must be in contact", src)
    if state.p[aux]:
        raise InputError("aux", aux, "the auxiliary finger must be off the object", src)
    if direction not in (1, -1):
        raise InputError("direction", direction, "must be +1 (ccw) or -1 (cw)", src)
    others = [k for k in range(M) if k not in (stay, aux) and state.p[k]]
    if len(others) != 1:
        raise InputError("state.p", state.p.tolist(),
                         "Grasp Select needs exactly two grasping fingers (stay and one more)",
                         src)
    return others[0]


def link_points_batch(hand: Hand, theta: Array, i: int, n_per_link: int = 10) -> Array:
    """The hand's DISCRETIZE LINKS points for many configurations: ``theta`` (N, 2) rad ->
    (N, 2 n + 1, 2) palm-frame points (m), the same points as ``Hand.link_points``."""
    th = np.asarray(theta, float)
    base = hand.bases[i, :2, 2]
    e = hand.elbow(th, i)
    f = hand.fk(th, i)
    s = np.linspace(0.0, 1.0, n_per_link + 1)
    l1 = base[None, None, :] + s[None, :-1, None] * (e - base)[:, None, :]
    l2 = e[:, None, :] + s[None, :, None] * (f - e)[:, None, :]
    return np.concatenate([l1, l2], axis=1)


def surrogate_distance(omega: Array, shape: Ellipse) -> Array:
    """A lower bound (m) on the distance to the ellipse from its implicit value
    ``Omega = rho^2 - 1``: ``(rho - 1) min(a, b)`` (the point lies on the scaled ellipse
    ``rho E``, and the gap between ``E`` and ``rho E`` is at least ``(rho - 1)`` times the
    smallest support value ``min(a, b)``). Negative inside."""
    rho = np.sqrt(np.maximum(np.asarray(omega, float) + 1.0, 0.0))
    return np.asarray((rho - 1.0) * min(shape.a, shape.b))


def placement_feasible(
    hand: Hand,
    shape: Ellipse,
    state: HandState,
    aux: int,
    elbow: int | Array,
    u: Array,
    others: list[int],
    clearance: float,
) -> tuple[NDArray[np.bool_], Array]:
    """Can finger ``aux`` hold body point ``x(u)`` (u (n,) rad) at the current pose on branch
    ``elbow`` (+1/-1, or one per point (n,))? Needs: reachable, no WS_LIMIT /
    COLLISION_DETECT, link 1 clear of the object by ``link_radius + clearance`` and link 2
    (without its last ``2 link_radius`` at the tip, which touches by design) by
    ``link_radius`` (both by the conservative :func:`surrogate_distance`), and both links
    clear of the fingers ``others`` (at their current angles) by ``2 link_radius +
    clearance``. Returns ``(ok (n,), theta (n, 2))``."""
    x, y, phi = (float(v) for v in state.pose)
    fm = finger_margins(hand, aux, elbow, u, phi, shape.a, shape.b, (x, y))
    ok = fm.total > 0.0
    th = np.where(ok[:, None], fm.theta, 0.0)
    r = hand.link_radius
    g_op = se2.g_inv(se2.g(x, y, phi))
    base = np.broadcast_to(hand.bases[aux, :2, 2], (len(u), 2))
    e = hand.elbow(th, aux)
    f = hand.fk(th, aux)
    bb, eb, fb = (se2.transform(g_op, q) for q in (base, e, f))
    t_hi = max(0.0, 1.0 - 2.0 * r / hand.len2)
    d1 = surrogate_distance(seg_omega_min(bb, eb - bb, shape.a, shape.b, 1.0), shape)
    d2 = surrogate_distance(seg_omega_min(eb, fb - eb, shape.a, shape.b, t_hi), shape)
    ok &= (d1 >= r + clearance) & (d2 >= r)
    if others and ok.any():
        # only where everything else holds (the finger-finger test is the costly one)
        caps = np.concatenate([hand.capsules(state.theta[k], k) for k in others])  # (L, 2, 2)
        sel = np.nonzero(ok)[0]
        own0 = np.stack([base[sel], e[sel]], axis=1)[:, :, None, :]  # (n_ok, 2 links, 1, 2)
        own1 = np.stack([e[sel], f[sel]], axis=1)[:, :, None, :]
        dd = segment_segment_distance(own0, own1, caps[None, None, :, 0], caps[None, None, :, 1])
        ok[sel] = dd.reshape(len(sel), -1).min(axis=1) >= 2 * r + clearance
    return ok, np.where(ok[:, None], fm.theta, np.nan)


def park_configuration(hand: Hand, shape: Ellipse, finger: int,
                       center: tuple[float, float] = (0.0, 0.0), n: int = 73) -> Array:
    """Parking joint angles (2,) rad of ``finger``: on a grid of ``n x n`` configurations with
    ``|theta_2|`` at least 15 deg inside both WS limits (so a parked finger never reads
    WS_LIMIT, assumption A2), the one whose links stay farthest outside the disc of radius
    ``r_max`` about ``center`` (m, P) that the turning object sweeps."""
    t1 = np.linspace(-math.pi, math.pi, n)
    lo = hand.theta_preset + math.radians(15.0)
    hi = hand.theta2_max - math.radians(15.0)
    t2 = np.concatenate([np.linspace(lo, hi, n // 2), -np.linspace(lo, hi, n // 2)])
    T1, T2 = np.meshgrid(t1, t2, indexing="ij")
    th = np.stack([T1.ravel(), T2.ravel()], axis=-1)
    pts = link_points_batch(hand, th, finger, 5)
    d = np.linalg.norm(pts - np.asarray(center, float), axis=-1).min(axis=1) - shape.r_max
    return th[int(np.argmax(d))].copy()
