"""Base-placement study for the M-finger hand: a cheap score and an optimized placement.

:func:`gaitopt.core.hand.default_hand` puts the bases evenly on one circle, each ``S_i``
x-axis towards the object centre. This module scores any placement on the two quantities that
decide whether a gait works, and searches the placements the paper allows (M fixed bases, the
paper's links, no base inside the disc swept by the rotating object plus clearance, one
placement per run, possibly object-dependent) for better ones. It is an opt-in alternative:
``default_hand`` is unchanged.

Score (:func:`placement_score`), on a grid of object angles ``phi_k`` (``n_phi`` points on
[0, 2 pi)) and boundary parameters ``u`` (``n_u`` points on [0, 2 pi), ellipse parameter, body
frame), object centre ``center`` (m, palm frame P):

* a finger ``i`` *holds* ``x(u)`` at ``phi_k`` if, on some elbow branch, the closed-form
  IK reaches it with no WS_LIMIT and no COLLISION_DETECT: the combined margin of
  :func:`gaitopt.primitives.limits.finger_margins` is positive (the continuous-link form of
  :func:`gaitopt.core.feasible.holdable`; the tests check they agree);
* ``fc_fraction``: the fraction of the ``phi_k`` at which some finger pair holds two points that
  are force closure (:func:`gaitopt.core.fc.fc_angle_margin` > 0, friction angle ``mu_deg`` in
  degrees, coefficient ``tan(mu_deg)``);
* ``rotation`` (rad, per ``phi_k`` and direction +1 ccw / -1 cw): the largest rotation, over
  the holdable FC pairs at ``phi_k`` and the elbow branches, before either finger of the pair
  (holding its body-fixed point, the exact solution of eq. (4)) reaches a limit (margins:
  the closed form of :func:`gaitopt.primitives.limits.finger_margins`, restated here so that
  ``gaitopt.core`` does not load cvxpy/casadi through ``gaitopt.primitives``). It is read off
  the margin grid (consecutive limit-free grid angles, rounded down to the grid: accurate to one
  step ``2 pi / n_phi``; the tests check it against
  :func:`gaitopt.primitives.limits.rotation_until_limit`), capped at ``horizon``;
  ``median_rotation`` is its median over ``phi_k`` (0 where no FC pair is held) and directions.
  Grasp switches per turn are about ``2 pi / median_rotation``.

What the score leaves out: finger-finger collisions (the off-object finger is free to move out
of the way; for Table II hands they cannot happen at all), and whether the *auxiliary* finger
can reach an FC target at the limit state (the
real gait also needs that: :func:`best_gait` searches, on the same grid, the best sequence of
finger substitutions, and the score includes its rotation over a full turn and its rotation
per grasp; :func:`greedy_gait` is the one-step-greedy version).

Two facts fix the search space (they are checked in the tests):

* **Base orientation is irrelevant.** WS_LIMIT bounds only ``|theta_2|`` and collisions depend
  only on the link positions; ``theta_1`` is unbounded, so turning ``S_i`` about its origin by
  ``beta`` maps every finger configuration to ``theta_1 - beta`` with the same links. Base
  orientations "not pointing at the centre" therefore change nothing; we keep them pointing at
  the centre.
* **All three finger pairs are needed** for a sustained gait with M = 3: a finger released
  must be replaced with the other two holding, so every finger is released some time and every
  pair must be force closure some time. Spacings like "two antipodal and one between" (90, 270,
  0 deg) put two pairs only 90 deg apart, FC only at high friction: for a = .07, b = 1.1a the
  best gait stalls after 12 deg at mu = 35 deg (the default completes the turn) and only
  completes at 45 deg (``best_gait``; tests).

Search (:func:`optimize_placement`, :func:`optimized_hand`): a mirror-symmetric family
(finger 0 at ``psi0``, fingers 1, 2 at ``psi0 +- Delta``; radii ``R0``, ``R12`` anywhere in
:func:`gaitopt.core.hand.base_radius_window`) on a grid with ``scipy.optimize.brute``; the
winner is kept only if its fine-grid score is not below the default's. A global turn of the
hand only shifts ``phi`` and is not searched.

Low friction (issue 6; ``sims/studies/low_friction.py`` prints the figures):

* **A held finger keeps its elbow branch** (the branches meet only at ``theta_2 = 0``, a
  WS_LIMIT). Grids that merge the branches per cell would let :func:`best_gait` continue a
  stay finger on the other branch's run after a switch (optimistic: at a = b = .08,
  R = r + 19 mm such a grid "completes" the mu = 25 turn; branch-consistent: 20 deg), so the
  multi-grasp searches run on (branch, point) options (:func:`_grids_split`).
* **Per-branch windows** (:func:`contact_arcs`): at the default radius (a = b = .08, D = R - r
  = 16 mm) a branch holds [1.2, 16.45] deg about the base direction (COLLISION_DETECT: link 2
  of the folded finger cuts the surface on the other side), not the +-16.45 deg of the union.
  From D = 20.6 mm (:func:`clear_base_radius`) the links clear the object everywhere the reach
  allows and a branch holds +-13.75 deg, shrinking as D grows (+-10.1 at 25 mm).
* **The periodic-gait condition** on a circle with evenly spaced fingers is ``x >= 60 - 2 mu``
  deg for the branch windows' half-width ``x`` (:func:`circle_gait_threshold_deg`; checked
  against the exhaustive window model :func:`window_gait` and against :func:`best_gait`):
  10 deg at mu = 25 (met for D in [20.6, ~25] mm: the ``table2`` hand of
  :mod:`gaitopt.core.hands`), 20 deg at mu = 20 (no branch window of the paper's fingers
  reaches it: mu = 20 is not gaitable by any placement, spacing or theta_preset >= 3 deg).
* Where our primitives may *land* a finger is narrower than where it may hold (capsule
  clearance, :func:`_place_ok`); ``best_gait(place_clearance=...)`` searches with that rule.
* Finger-finger collisions cannot occur for the Table II hands (bases more than
  ``2 (len1 + len2 + link_radius)`` apart, :func:`fingers_never_collide`).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from itertools import combinations
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitopt.core import se2
from gaitopt.core.fc import check_mu_deg, fc_angle_margin
from gaitopt.core.hand import (
    BASE_GAP,
    DEFAULT_LEN1,
    DEFAULT_LEN2,
    DEFAULT_LINK_RADIUS,
    DEFAULT_THETA2_MAX,
    DEFAULT_THETA_PRESET,
    Hand,
    base_radius_window,
    default_hand,
)
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError

__all__ = [
    "MU_TABLE_II",
    "base_clearance",
    "best_gait",
    "circle_gait_threshold_deg",
    "clear_base_radius",
    "contact_arcs",
    "fingers_never_collide",
    "greedy_gait",
    "hand_from_params",
    "optimize_placement",
    "optimized_hand",
    "placement_score",
    "window_gait",
]

Array = NDArray[np.float64]
AnyArr = NDArray[Any]  # bool / int grids of the private helpers
MU_TABLE_II = (20.0, 25.0, 30.0, 45.0)  #: friction angles (deg) of Table II
_ROT_SCALE = math.radians(30.0)  #: rotation that counts as much as full FC coverage (rad)


def _seg_omega_min(p0: Array, d: Array, a: float, b: float, t_hi: float) -> Array:
    """``min_{t in [0, t_hi]} Omega(p0 + t d)`` for body-frame segments (..., 2): exact, as
    ``Omega`` is a convex quadratic in ``t``."""
    qa = (d[..., 0] / a) ** 2 + (d[..., 1] / b) ** 2
    qb = 2.0 * (p0[..., 0] * d[..., 0] / a**2 + p0[..., 1] * d[..., 1] / b**2)
    qc = (p0[..., 0] / a) ** 2 + (p0[..., 1] / b) ** 2 - 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = np.clip(np.where(qa > 0, -qb / (2.0 * qa), 0.0), 0.0, t_hi)
    return np.asarray(qa * ts**2 + qb * ts + qc)


def _place_ok(hand: Hand, i: int, elbow: int, u: AnyArr, phi: AnyArr, a: float, b: float,
              center: AnyArr, clearance: float) -> AnyArr:
    """Where finger ``i`` on ``elbow`` may *land* on body point ``x(u)`` at ``phi`` (broadcast):
    holdable (:func:`_finger_margins` > 0) and the capsules clear of the object as our Finger
    Move / Grasp Select demand (:func:`gaitopt.primitives.common.placement_feasible`, restated
    without the finger-finger part): link 1 by ``link_radius + clearance`` (m), link 2 without
    its last ``2 link_radius`` by ``link_radius``, distances from the conservative ``(sqrt(1 +
    Omega) - 1) min(a, b)``."""
    m = _finger_margins(hand, i, elbow, u, phi, a, b, center, parts=True)
    ok, m1, m2 = m[0] > 0.0, m[1], m[2]
    r = hand.link_radius

    def dist(om: Array) -> Array:
        return np.asarray((np.sqrt(np.maximum(om + 1.0, 0.0)) - 1.0) * min(a, b))

    return np.asarray(ok & (dist(m1) >= r + clearance) & (dist(m2) >= r))


def _finger_margins(hand: Hand, i: int, elbow: int, u: AnyArr, phi: AnyArr, a: float, b: float,
                    center: AnyArr, n_per_link: int = 10, parts: bool = False) -> Array:
    """Combined limit margin (< 0: WS_LIMIT or COLLISION_DETECT; -1: unreachable) of finger
    ``i`` on elbow ``elbow`` holding body point ``x(u)`` at object angle ``phi`` (broadcast).

    The same closed form as :func:`gaitopt.primitives.limits.finger_margins` (the tests check
    equality); repeated here because importing ``gaitopt.primitives`` loads cvxpy and casadi,
    which ``gaitopt.core`` must not."""
    xb, yb = a * np.cos(u), b * np.sin(u)
    cp, sp = np.cos(phi), np.sin(phi)
    cx, cy = float(center[0]), float(center[1])
    wx, wy = cx + cp * xb - sp * yb, cy + sp * xb + cp * yb
    g = hand.bases[i]
    dx, dy = wx - g[0, 2], wy - g[1, 2]
    px = g[0, 0] * dx + g[1, 0] * dy
    py = g[0, 1] * dx + g[1, 1] * dy
    l1, l2 = hand.len1, hand.len2
    c2 = (px**2 + py**2 - l1**2 - l2**2) / (2.0 * l1 * l2)
    reach = np.abs(c2) <= 1.0
    t2 = elbow * np.arccos(np.clip(c2, -1.0, 1.0))
    t1 = np.arctan2(py, px) - np.arctan2(l2 * np.sin(t2), l1 + l2 * np.cos(t2))
    at2 = np.abs(t2)
    ws = np.minimum(at2 - hand.theta_preset, hand.theta2_max - at2)
    ex = g[0, 2] + l1 * (g[0, 0] * np.cos(t1) + g[0, 1] * np.sin(t1))
    ey = g[1, 2] + l1 * (g[1, 0] * np.cos(t1) + g[1, 1] * np.sin(t1))

    def to_body(qx: Array, qy: Array) -> Array:
        rx, ry = qx - cx, qy - cy
        return np.stack(np.broadcast_arrays(cp * rx + sp * ry, -sp * rx + cp * ry), axis=-1)

    base_b = to_body(np.full_like(ex, g[0, 2]), np.full_like(ey, g[1, 2]))
    elbow_b = to_body(ex, ey)
    tip_b = np.broadcast_to(np.stack(np.broadcast_arrays(xb, yb), axis=-1), elbow_b.shape)
    m1 = _seg_omega_min(base_b, elbow_b - base_b, a, b, 1.0)
    m2 = _seg_omega_min(elbow_b, tip_b - elbow_b, a, b, 1.0 - 1.0 / n_per_link)
    total = np.asarray(np.where(reach, np.minimum(ws, np.minimum(m1, m2)), -1.0))
    if not parts:
        return total
    # for _place_ok: link 1's Omega minimum and link 2's without its last 2 link_radius
    t_hi = max(0.0, 1.0 - 2.0 * hand.link_radius / l2)
    m2p = _seg_omega_min(elbow_b, tip_b - elbow_b, a, b, t_hi)
    return np.stack(np.broadcast_arrays(total, m1, m2p))


def base_clearance(hand: Hand, shape: Ellipse, center: ArrayLike = (0.0, 0.0)) -> Array:
    """Per base, distance (m) from the base origin to the object centre minus
    ``r_max + link_radius + BASE_GAP``: (M,); all >= 0 means no base capsule is ever swept
    by the rotating object (with 1 mm to spare)."""
    c = np.asarray(center, dtype=float)
    d = np.linalg.norm(hand.base_positions - c[None, :], axis=1)
    return np.asarray(d - (shape.r_max + hand.link_radius + BASE_GAP))


def _run_lengths(ok: AnyArr, direction: int) -> AnyArr:
    """For a boolean array (..., K) on a circular angle grid: the number of consecutive True
    cells starting at each cell and going in ``direction`` (+1: increasing index); K if all."""
    K = ok.shape[-1]
    x = ok if direction > 0 else ok[..., ::-1]
    xx = np.concatenate([x, x], axis=-1).astype(np.int64)
    # backward cumulative run length: r[k] = (r[k+1] + 1) * x[k]
    out = np.zeros_like(xx)
    run = np.zeros(xx.shape[:-1], dtype=np.int64)
    for k in range(2 * K - 1, -1, -1):
        run = (run + 1) * xx[..., k]
        out[..., k] = run
    r = np.minimum(out[..., :K], K)
    return r if direction > 0 else r[..., ::-1]


def _grids(shape: Ellipse, hand: Hand, center: AnyArr, n_u: int, n_phi: int
           ) -> tuple[AnyArr, AnyArr, AnyArr]:
    """Holdable mask (M, n_u, n_phi) and run lengths (M, 2 dirs, n_u, n_phi) (cells), both
    merged over the elbow branches (the best branch per cell). Right for one grasp (the finger
    picks its branch when it lands); for a sequence of grasps use :func:`_grids_split`."""
    us, hold2, runs2 = _grids_split(shape, hand, center, n_u, n_phi)
    hold = hold2[:, :n_u] | hold2[:, n_u:]
    runs = np.maximum(runs2[:, :, :n_u], runs2[:, :, n_u:])
    return us[:n_u], hold, runs


def _grids_split(shape: Ellipse, hand: Hand, center: AnyArr, n_u: int, n_phi: int
                 ) -> tuple[AnyArr, AnyArr, AnyArr]:
    """The grids of :func:`_grids` with the elbow branch kept: a contact *option* ``o = e n_u +
    n`` is boundary point ``us[n]`` held on elbow ``+1`` (``e = 0``) or ``-1`` (``e = 1``).
    Returns ``us`` (2 n_u,) rad (the point of each option), holdable (M, 2 n_u, n_phi) and run
    lengths (M, 2 dirs, 2 n_u, n_phi) (cells).

    A finger holding a body point cannot change branch: the branches meet only at
    ``theta_2 = 0`` (WS_LIMIT) and the other branch puts the elbow elsewhere. A run length
    merged over the branches per cell (what :func:`_grids` gives) lets a held finger continue
    on the other branch's run after a switch: for a = b = .08 at R = r + 19 mm the merged grid
    "completes" a turn at mu = 25 deg that no branch-consistent gait can (the study in
    ``sims/studies/low_friction.py``)."""
    us = np.arange(n_u) * (2.0 * math.pi / n_u)
    ph = np.arange(n_phi) * (2.0 * math.pi / n_phi)
    U, P = us[:, None], ph[None, :]
    hold = np.zeros((hand.M, 2 * n_u, n_phi), dtype=bool)
    runs = np.zeros((hand.M, 2, 2 * n_u, n_phi), dtype=np.int64)
    for i in range(hand.M):
        for e_idx, elbow in enumerate((1, -1)):
            sl = slice(e_idx * n_u, (e_idx + 1) * n_u)
            ok = _finger_margins(hand, i, elbow, U, P, shape.a, shape.b, center) > 0.0
            hold[i, sl] = ok
            for d_idx, d in enumerate((1, -1)):
                runs[i, d_idx, sl] = _run_lengths(ok, d)
    return np.concatenate([us, us]), hold, runs


def _place_grid(shape: Ellipse, hand: Hand, center: AnyArr, n_u: int, n_phi: int,
                clearance: float) -> AnyArr:
    """The landing mask (M, 2 n_u, n_phi) of :func:`_place_ok` on the options of
    :func:`_grids_split` (``clearance`` m)."""
    us = np.arange(n_u) * (2.0 * math.pi / n_u)
    ph = np.arange(n_phi) * (2.0 * math.pi / n_phi)
    place = np.zeros((hand.M, 2 * n_u, n_phi), dtype=bool)
    for i in range(hand.M):
        for e_idx, elbow in enumerate((1, -1)):
            place[i, e_idx * n_u:(e_idx + 1) * n_u] = _place_ok(
                hand, i, elbow, us[:, None], ph[None, :], shape.a, shape.b, center, clearance)
    return place


def placement_score(
    hand: Hand,
    shape: Ellipse,
    mu_deg: float | Sequence[float] = MU_TABLE_II,
    center: Sequence[float] = (0.0, 0.0),
    n_u: int = 180,
    n_phi: int = 360,
    horizon: float = math.pi,
    gait: bool = True,
    directions: Sequence[int] = (1, -1),
    turn: float = 2.0 * math.pi,
    n_gait: tuple[int, int] | None = None,
) -> dict[str, Any]:
    """Score a base placement for ``shape`` centred at ``center`` (m, P) (module docstring).

    ``mu_deg``: one friction angle or several (degrees). Returns ``{"per_mu": {mu: {
    "fc_fraction", "median_rotation" (rad), "median_rotation_deg", "rotation_ccw" (n_phi,)
    rad, "rotation_cw" (n_phi,) rad, and with ``gait`` (M = 3): "gait_rotation_deg" (mean over
    ``directions`` of :func:`best_gait`'s rotation, up to ``turn`` rad), "gait_switches" (per
    direction), "gait_complete", "gait_per_grasp_deg" (gait rotation / grasps), "gait_term"}},
    "score", "min_base_clearance" (m), "n_u", "n_phi"}``. The gait runs on its own grid
    ``n_gait = (n_u, n_phi)`` (``None``: the score's grid). The default grid (2 deg in ``u``,
    1 deg in ``phi``) is needed at low friction: at mu = 20 deg the FC band is narrow enough
    that a 4 deg ``u`` grid misses it at some orientations (``fc_fraction`` 0.87 instead of 1.0
    for a = .065, b = 1.25a with the default hand).

    ``score = mean over mu of [fc_fraction + gait_rotation / turn + min(1, per_grasp / 30
    deg)]``, the last term only when the gait completes the turn in every direction (without
    ``gait``: ``fc_fraction + median_rotation / 30 deg``): each term in [0, 1]; force closure
    everywhere, a complete turn, and 30 deg per grasp would score 3.
    """
    if not isinstance(shape, Ellipse):
        raise InputError("shape", shape, "placement score is implemented for ellipses",
                         "placement_score")
    mus = [mu_deg] if isinstance(mu_deg, (int, float)) else list(mu_deg)
    if not mus:
        raise InputError("mu_deg", mu_deg, "need at least one friction angle", "placement_score")
    mus = [check_mu_deg(m, "placement_score") for m in mus]
    for name, v in (("n_u", n_u), ("n_phi", n_phi)):
        if int(v) != v or v < 8:
            raise InputError(name, v, "must be an integer >= 8", "placement_score")
    if hand.M < 2:
        raise InputError("hand", hand, "needs at least two fingers", "placement_score")
    c = np.asarray(center, dtype=float)
    us2, hold2, runs2 = _grids_split(shape, hand, c, int(n_u), int(n_phi))
    us = us2[:n_u]
    hold = hold2[:, :n_u] | hold2[:, n_u:]  # one grasp: the best branch per cell
    runs = np.maximum(runs2[:, :, :n_u], runs2[:, :, n_u:])
    step = 2.0 * math.pi / n_phi
    # rotation (rad) a finger allows from each cell: full cells after the start, capped
    rot = np.minimum(np.maximum(runs - 1, 0) * step, horizon)  # (M, 2, n_u, n_phi)
    pairs = list(combinations(range(hand.M), 2))
    per_mu: dict[float, dict[str, Any]] = {}
    for mu in mus:
        fc = fc_angle_margin(us[:, None], us[None, :], shape, mu) > 0.0  # (n_u, n_u)
        has = np.zeros(n_phi, dtype=bool)
        best = np.full((2, n_phi), -1.0)
        for i, j in pairs:
            hi = hold[i].T  # (n_phi, n_u)
            hj = hold[j].T
            ok = hi[:, :, None] & fc[None] & hj[:, None, :]  # (n_phi, n_u, n_u)
            has |= ok.any(axis=(1, 2))
            for d in range(2):
                ri = rot[i, d].T[:, :, None]
                rj = rot[j, d].T[:, None, :]
                val = np.where(ok, np.minimum(ri, rj), -1.0)
                best[d] = np.maximum(best[d], val.max(axis=(1, 2)))
        best = np.maximum(best, 0.0)
        med = float(np.median(best))
        entry: dict[str, Any] = {
            "fc_fraction": float(has.mean()),
            "median_rotation": med,
            "median_rotation_deg": math.degrees(med),
            "rotation_ccw": best[0],
            "rotation_cw": best[1],
        }
        if gait and hand.M == 3:
            if n_gait is None:
                g_us, g_hold, g_runs = us2, hold2, runs2
            else:
                g_us, g_hold, g_runs = _grids_split(shape, hand, c, n_gait[0], n_gait[1])
            gs = [_best_gait(g_us, g_hold, g_runs, shape, mu, d, turn) for d in directions]
            rot_g = float(np.mean([g["rotation"] for g in gs]))
            per_grasp = float(np.mean([g["rotation"] / (g["switches"] + 1) for g in gs]))
            entry.update({
                "gait_rotation_deg": math.degrees(rot_g),
                "gait_switches": [g["switches"] for g in gs],
                "gait_complete": all(g["complete"] for g in gs),
                "gait_per_grasp_deg": math.degrees(per_grasp),
                # rotation per grasp only counts for a gait that completes the turn
                "gait_term": rot_g / turn + (min(1.0, per_grasp / _ROT_SCALE)
                                             if all(g["complete"] for g in gs) else 0.0),
            })
        per_mu[mu] = entry
    score = float(np.mean([v["fc_fraction"] + v.get("gait_term", v["median_rotation"]
                                                     / _ROT_SCALE) for v in per_mu.values()]))
    return {"per_mu": per_mu, "score": score,
            "min_base_clearance": float(base_clearance(hand, shape, c).min()),
            "n_u": int(n_u), "n_phi": int(n_phi)}


def hand_from_params(
    shape: Ellipse,
    psi: ArrayLike,
    R: ArrayLike,
    center: Sequence[float] = (0.0, 0.0),
    beta: ArrayLike | None = None,
    **hand_kw: Any,
) -> Hand:
    """A hand with base ``i`` at polar angle ``psi[i]`` (rad) and radius ``R[i]`` (m) about
    ``center`` (m, P), its x-axis turned by ``beta[i]`` (rad, default 0) from the direction
    towards the centre. ``hand_kw`` go to :class:`Hand`. Raises :class:`InputError` (param
    ``R``) if a base would be swept by the object (radius below ``r_max + link_radius + 1 mm``).
    """
    ps = np.asarray(psi, dtype=float)
    rs = np.asarray(R, dtype=float)
    bs = np.zeros_like(ps) if beta is None else np.asarray(beta, dtype=float)
    if ps.ndim != 1 or ps.shape != rs.shape or ps.shape != bs.shape or len(ps) < 1:
        raise InputError("psi/R/beta", (ps.shape, rs.shape, bs.shape),
                         "need one polar angle, radius and turn per finger", "hand_from_params")
    if not (np.all(np.isfinite(ps)) and np.all(np.isfinite(rs)) and np.all(np.isfinite(bs))):
        raise InputError("psi/R/beta", "non-finite", "must be finite", "hand_from_params")
    lr = float(hand_kw.get("link_radius", DEFAULT_LINK_RADIUS))
    r_lo = shape.r_max + lr + BASE_GAP
    if np.any(rs < r_lo - 1e-12):
        raise InputError("R", rs.tolist(), f"every base radius must be >= {r_lo:.5f} m "
                         "(clear of the disc swept by the object)", "hand_from_params")
    cx, cy = float(center[0]), float(center[1])
    bases = [se2.g(cx + r * math.cos(p), cy + r * math.sin(p), p + math.pi + bb)
             for p, r, bb in zip(ps, rs, bs, strict=True)]
    return Hand(np.stack(bases), **hand_kw)


def _hand_kw(len1: float, len2: float, theta_preset: float, theta2_max: float,
             link_radius: float) -> dict[str, Any]:
    return {"len1": len1, "len2": len2, "theta_preset": theta_preset,
            "theta2_max": theta2_max, "link_radius": link_radius}


def optimize_placement(
    shape: Ellipse,
    M: int = 3,
    mu_deg: float | Sequence[float] = MU_TABLE_II,
    center: tuple[float, float] = (0.0, 0.0),
    psi0: float = math.pi / 2,
    len1: float = DEFAULT_LEN1,
    len2: float = DEFAULT_LEN2,
    theta_preset: float = DEFAULT_THETA_PRESET,
    theta2_max: float = DEFAULT_THETA2_MAX,
    link_radius: float = DEFAULT_LINK_RADIUS,
    Ns: int = 3,
) -> tuple[Hand, dict[str, Any]]:
    """The base placement maximizing :func:`placement_score` for ``shape`` (module docstring).

    Only ``M = 3`` is searched (the paper's hand), in the mirror-symmetric family: finger 0
    at polar angle ``psi0`` (rad) and radius ``R0``, fingers 1 and 2 at ``psi0 +- Delta`` and
    radius ``R12``, x-axes towards the centre (orientation is irrelevant, module docstring).
    ``Delta`` in [110, 130] deg, ``R0`` and ``R12`` over the whole of
    :func:`gaitopt.core.hand.base_radius_window` (m; not only its lower half: closer bases
    reach a wider arc in union over the elbow branches, but COLLISION_DETECT cuts each
    branch's window to one side, :func:`contact_arcs`, and the mu = 25 circle gaits only from
    R = r + 20.6 mm out, in the upper half), searched
    by ``scipy.optimize.brute`` on an ``Ns``-point grid per parameter with the coarse score
    (``n_u = 72``, ``n_phi = 120``, ccw gait only: the family and the ellipse are mirror
    symmetric, so cw is the mirror image). That grid is coarse (it only ranks candidates).
    ``mu_deg`` (degrees) are the friction angles the score averages over. The winner is kept
    only if its :func:`placement_score` on the fine default grid (ccw, by the same symmetry) is
    not below :func:`default_hand`'s, else the default is returned. Returns the hand and
    ``{"psi" (3,) rad, "R" (3,) m, "score", "default_score", "from_default" (bool)}``.
    """
    from scipy.optimize import brute

    if int(M) != M or M != 3:
        raise InputError("M", M, "the placement search is implemented for M = 3", "optimized_hand")
    if int(Ns) != Ns or Ns < 2:
        raise InputError("Ns", Ns, "must be an integer >= 2", "optimized_hand")
    kw = _hand_kw(len1, len2, theta_preset, theta2_max, link_radius)
    base = default_hand(shape, 3, center=center, psi0=psi0, **kw)  # raises if unreachable
    lo, hi = base_radius_window(shape, len1, len2, link_radius)
    mid = 0.5 * (lo + hi)

    def make(x: Array) -> Hand:
        d, r0, r12 = float(x[0]), float(x[1]), float(x[2])
        return hand_from_params(shape, [psi0, psi0 + d, psi0 - d], [r0, r12, r12], center, **kw)

    def cost(x: Array) -> float:
        sc = placement_score(make(x), shape, mu_deg, center, n_u=72, n_phi=120,
                             directions=(1,), n_gait=None)
        return -float(sc["score"])

    ranges = ((math.radians(110.0), math.radians(130.0)), (lo, hi), (lo, hi))
    x = np.asarray(brute(cost, ranges, Ns=int(Ns), finish=None), dtype=float)
    cand = make(x)
    s_c = placement_score(cand, shape, mu_deg, center, directions=(1,))["score"]
    s_d = placement_score(base, shape, mu_deg, center, directions=(1,))["score"]
    from_default = s_c < s_d
    hand = cand
    if from_default:
        hand, s_c = base, s_d
        x = np.array([2.0 * math.pi / 3.0, mid, mid])
    info = {"psi": np.array([psi0, psi0 + x[0], psi0 - x[0]]), "R": np.array([x[1], x[2], x[2]]),
            "score": s_c, "default_score": s_d, "from_default": from_default}
    return hand, info


def optimized_hand(shape: Ellipse, M: int = 3, mu_deg: float | Sequence[float] = MU_TABLE_II,
                   **kw: Any) -> Hand:
    """The hand of :func:`optimize_placement` (same arguments) without the search record."""
    return optimize_placement(shape, M, mu_deg, **kw)[0]


def greedy_gait(
    hand: Hand,
    shape: Ellipse,
    mu_deg: float,
    direction: int = 1,
    turn: float = 2.0 * math.pi,
    center: Sequence[float] = (0.0, 0.0),
    n_u: int = 120,
    n_phi: int = 360,
    max_switches: int = 200,
) -> dict[str, Any]:
    """A grid-level finger-substitution gait, to see whether a placement can gait at all.

    From ``phi = 0`` the holdable FC pair with the longest rotation in ``direction`` (+1 ccw)
    is taken; the object turns until a grasping finger limits; the other (stay) finger keeps its
    body point, the third finger must be placed at a holdable point FC with it (friction angle
    ``mu_deg``, deg), chosen for the longest next rotation; repeat until ``turn`` (rad) or
    stuck. Ignores finger-finger collisions and the aux finger's path. Returns ``{"rotation"
    (rad), "switches", "stuck" (bool), "per_grasp" (list, rad)}``.
    """
    check_mu_deg(mu_deg, "greedy_gait")
    if hand.M != 3:
        raise InputError("hand", hand, "greedy_gait needs M = 3", "greedy_gait")
    c = np.asarray(center, dtype=float)
    us, hold, runs = _grids_split(shape, hand, c, n_u, n_phi)  # options: (elbow, point)
    n_u = len(us)
    d_idx = 0 if direction > 0 else 1
    R = np.maximum(runs[:, d_idx] - 1, 0)  # (M, n_u, n_phi) cells of rotation
    fc = fc_angle_margin(us[:, None], us[None, :], shape, mu_deg) > 0.0
    step = 2.0 * math.pi / n_phi
    sgn = 1 if direction > 0 else -1
    k = 0
    best = (-1, 0, 0, 0, 0)
    for i, j in combinations(range(3), 2):
        ri0, rj0 = R[i][:, k][:, None], R[j][:, k][None, :]
        # longest rotation; ties go to the pair whose other finger keeps the most (to stay)
        val = np.where(hold[i][:, k][:, None] & fc & hold[j][:, k][None, :],
                       np.minimum(ri0, rj0) * (n_phi + 1) + np.maximum(ri0, rj0), -1)
        a_, b_ = np.unravel_index(int(np.argmax(val)), val.shape)
        if val[a_, b_] > best[0]:
            best = (int(val[a_, b_]), i, int(a_), j, int(b_))
    if best[0] < n_phi + 1:
        return {"rotation": 0.0, "switches": 0, "stuck": True, "per_grasp": []}
    _, fi, ui, fj, uj = best
    total = 0
    per: list[float] = []
    switches = 0
    need = round(turn / step)
    idle = 0  # switches in a row without rotation (both fingers limited together: a rewind)
    while total < need and switches <= max_switches and idle <= 3:
        ri, rj = int(R[fi][ui, k]), int(R[fj][uj, k])
        adv = min(ri, rj, need - total)
        idle = idle + 1 if adv == 0 else 0
        total += adv
        if adv > 0:
            per.append(adv * step)
        k = (k + sgn * adv) % n_phi
        if total >= need:
            break
        # the finger that limits first is released; the other keeps its body point
        stay, us_ = (fj, uj) if ri <= rj else (fi, ui)
        aux = 3 - fi - fj
        cand = hold[aux][:, k] & fc[us_] if hold[stay][us_, k] else np.zeros(n_u, dtype=bool)
        if not cand.any():
            break
        val = np.where(cand, np.minimum(R[aux][:, k], R[stay][us_, k]) * (n_phi + 1)
                       + R[aux][:, k], -1)
        ua = int(np.argmax(val))
        fi, ui, fj, uj = stay, us_, aux, ua
        switches += 1
    return {"rotation": total * step, "switches": switches, "stuck": total < need,
            "per_grasp": per}


def best_gait(
    hand: Hand,
    shape: Ellipse,
    mu_deg: float,
    direction: int = 1,
    turn: float = 2.0 * math.pi,
    center: Sequence[float] = (0.0, 0.0),
    n_u: int = 90,
    n_phi: int = 180,
    start_fingers: tuple[int, int] | None = None,
    place_clearance: float | None = None,
) -> dict[str, Any]:
    """The best grid-level finger-substitution gait (dynamic programming, not greedy).

    Same model as :func:`greedy_gait` (holdable points, FC at friction angle ``mu_deg`` deg,
    body-fixed contacts between switches, the first finger to limit is released and the third
    finger must be placed FC with the one that stays), but every choice of contacts is
    searched: backward induction over the rotation done so far (grid cells of ``2 pi / n_phi``
    in ``direction``, up to ``turn`` rad) maximizes the rotation reached, then minimizes the
    grasp switches. Start at ``phi = 0`` with any holdable FC pair. A stay finger already at its
    limit gets one zero-rotation switch (the paper's rewind). A held finger keeps its elbow
    branch (the state carries it: :func:`_grids_split`). Returns ``{"rotation" (rad),
    "switches", "complete" (bool: ``turn`` reached), "start": {"fingers" (i, j), "u" (rad, body
    frame), "elbow" (+1/-1 each)} or None}`` (the optimal start; ``start_fingers`` restricts it
    to one pair). ``place_clearance`` (m): the auxiliary finger (and the second start finger)
    may land only where our primitives place a finger (capsules clear of the object,
    :func:`_place_ok`, 5e-4 in Grasp Select); None: wherever it could hold (the paper's model:
    COLLISION_DETECT on the link centre lines). Ignores the aux finger's path and
    finger-finger collisions (for Table II hands these cannot occur: the bases are more than
    ``2 (len1 + len2 + link_radius)`` apart, :func:`fingers_never_collide`), so it is an upper
    bound on what any Grasp Select can do.
    """
    check_mu_deg(mu_deg, "best_gait")
    if hand.M != 3:
        raise InputError("hand", hand, "best_gait needs M = 3", "best_gait")
    if start_fingers is not None:
        sf = tuple(int(f) for f in start_fingers)
        if len(sf) != 2 or sf[0] == sf[1] or not all(0 <= f < 3 for f in sf):
            raise InputError("start_fingers", start_fingers, "need two distinct fingers of 0..2",
                             "best_gait")
    c = np.asarray(center, dtype=float)
    us, hold, runs = _grids_split(shape, hand, c, n_u, n_phi)
    place = (None if place_clearance is None
             else _place_grid(shape, hand, c, n_u, n_phi, float(place_clearance)))
    return _best_gait(us, hold, runs, shape, mu_deg, direction, turn,
                      start_fingers=None if start_fingers is None else (sf[0], sf[1]),
                      place=place)


def _best_gait(us: AnyArr, hold: AnyArr, runs: AnyArr, shape: Ellipse, mu_deg: float,
               direction: int, turn: float, split: bool = True,
               start_fingers: tuple[int, int] | None = None,
               place: AnyArr | None = None) -> dict[str, Any]:
    """:func:`best_gait` on precomputed grids (:func:`_grids_split`; ``split``: the options are
    (elbow, point) pairs, elbow +1 first, so the start can name its branch; ``place``: where
    the auxiliary finger may land, same shape as ``hold``, default ``hold``)."""
    n_u, n_phi = hold.shape[1], hold.shape[2]
    land = hold if place is None else place
    d_idx = 0 if direction > 0 else 1
    R = np.maximum(runs[:, d_idx] - 1, 0)  # (3, n_u, n_phi) cells
    fc = fc_angle_margin(us[:, None], us[None, :], shape, mu_deg) > 0.0
    step = 2.0 * math.pi / n_phi
    T = round(turn / step)
    sgn = 1 if direction > 0 else -1
    BIG = 10_000  # value = cells * BIG - switches
    roles = [(s, x) for s in range(3) for x in range(3) if s != x]
    ridx = {r: n for n, r in enumerate(roles)}
    # V[role, u_s, t]: value from a switch state (stay s holds u_s, x just limited) at cell t
    V = np.full((len(roles), n_u, T + 1), -BIG * (T + 10), dtype=np.int64)
    V[:, :, T] = 0
    iu = np.arange(n_u)

    def edge_values(s: int, a: int, t: int, Vt: NDArray[np.int64]) -> NDArray[np.int64]:
        """(n_u stay, n_u aux) value of placing aux ``a`` next to stay ``s`` at cell ``t``."""
        k = (sgn * t) % n_phi
        rs, ra = R[s][:, k][:, None], R[a][None, :, k]
        ok = hold[s][:, k][:, None] & land[a][None, :, k] & fc
        adv = np.minimum(np.minimum(rs, ra), T - t)
        tn = t + adv
        s_stays = ra <= rs  # aux limits first (or both): s keeps holding, aux is released
        nxt_same = Vt[ridx[(s, a)]][iu[:, None], tn]
        nxt_swap = Vt[ridx[(a, s)]][iu[None, :], tn]
        val = adv * BIG + np.where(s_stays, nxt_same, nxt_swap)
        return np.asarray(np.where(ok & (adv > 0), val, -BIG * (T + 10)), dtype=np.int64)

    for t in range(T - 1, -1, -1):
        for s, x in roles:
            a = 3 - s - x
            best = edge_values(s, a, t, V).max(axis=1) - 1
            # rewind: the stay finger is at its limit: place aux, release s (no rotation)
            k = (sgn * t) % n_phi
            at_lim = hold[s][:, k] & (R[s][:, k] == 0)
            if at_lim.any():
                ok = hold[s][:, k][:, None] & land[a][None, :, k] & fc
                rew = np.where(ok, edge_values(a, x, t, V).max(axis=1)[None, :] - 2, -BIG * T)
                best = np.where(at_lim, np.maximum(best, rew.max(axis=1)), best)
            V[ridx[(s, x)], :, t] = np.maximum(best, 0)  # stuck: no further rotation
    start = 0
    first: tuple[int, int, int, int] | None = None
    pairs = [start_fingers] if start_fingers is not None else list(combinations(range(3), 2))
    for i, j in pairs:
        # an initial pair (i, j) behaves like a switch state with i staying and j placed
        ev = edge_values(i, j, 0, V)
        oi, oj = np.unravel_index(int(np.argmax(ev)), ev.shape)
        if int(ev[oi, oj]) > start:
            start, first = int(ev[oi, oj]), (i, int(oi), j, int(oj))
    cells = start // BIG + (1 if start % BIG else 0)
    sw = cells * BIG - start
    out: dict[str, Any] = {"rotation": cells * step, "switches": int(sw),
                           "complete": cells >= T, "start": None}
    if first is not None:
        half = n_u // 2  # options of a split grid: elbow +1 points, then elbow -1 points
        f0, o0, f1, o1 = first
        out["start"] = {"fingers": (f0, f1), "u": (float(us[o0]), float(us[o1])),
                        "elbow": tuple((1, -1)[o // half] if split else 0 for o in (o0, o1))}
    return out


# --------------------------------------------------------------------------- reachable arcs
def contact_arcs(
    hand: Hand,
    i: int,
    shape: Ellipse,
    phi: float = 0.0,
    center: Sequence[float] = (0.0, 0.0),
    n: int = 7200,
) -> dict[str, Any]:
    """Where on the object finger ``i`` can hold, per elbow branch and per limit.

    The boundary of ``shape`` at orientation ``phi`` (rad, object centre at ``center``, m, P) is
    sampled at ``n`` boundary parameters; each sample is labelled by its palm-frame polar angle
    about the centre *relative to the base direction* ``psi_i`` (rad, wrapped to (-pi, pi]).
    Returns ``{"angle" (n,) rad, and per elbow e in (1, -1): {"reach", "ws", "collision", "ok"}
    (n,) bool masks (closed-form IK reaches; no WS_LIMIT; no COLLISION_DETECT of the link
    segments; all three), "window": (lo, hi) rad, the longest contiguous run of ``ok`` in
    angle (or None)}``. While it holds a body point the finger stays on one branch (the branches
    meet only at ``theta_2 = 0``), so the rotation one grasp allows is bounded by its window's
    width, not by the union over branches.
    """
    ii = int(i)
    if not 0 <= ii < hand.M:
        raise InputError("i", i, f"finger index must be in 0..{hand.M - 1}", "contact_arcs")
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 16:
        raise InputError("n", n, "must be an integer >= 16", "contact_arcs")
    c = np.asarray(center, dtype=float)
    u = np.arange(int(n)) * (2.0 * math.pi / int(n))
    pts = se2.transform(se2.g(float(c[0]), float(c[1]), float(phi)), shape.point(u))
    base = hand.base_positions[ii]
    psi = math.atan2(base[1] - c[1], base[0] - c[0])
    ang = np.angle(np.exp(1j * (np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0]) - psi)))
    order = np.argsort(ang)
    out: dict[Any, Any] = {"angle": ang[order]}
    for elbow in (1, -1):
        # WS_LIMIT alone and COLLISION_DETECT alone from the same closed form
        m_all = _finger_margins(hand, ii, elbow, u[order], np.array(phi), shape.a, shape.b, c)
        loose = Hand(hand.bases, hand.len1, hand.len2, 0.0, math.pi, hand.link_radius)
        m_col = _finger_margins(loose, ii, elbow, u[order], np.array(phi), shape.a, shape.b, c)
        reach = m_all > -1.0
        ok = m_all > 0.0
        collision_free = reach & (m_col > 0.0)
        ws = reach & _ws_ok(hand, ii, elbow, pts[order])
        out[elbow] = {"reach": reach, "ws": ws, "collision": collision_free, "ok": ok,
                      "window": _longest_run(ok, ang[order])}
    return out


def _ws_ok(hand: Hand, i: int, elbow: int, p: Array) -> AnyArr:
    """No WS_LIMIT for finger ``i`` on branch ``elbow`` with its tip at ``p`` (K, 2) (P)."""
    ps = se2.transform(se2.g_inv(hand.bases[i]), p)
    c2 = (np.sum(ps**2, axis=-1) - hand.len1**2 - hand.len2**2) / (2.0 * hand.len1 * hand.len2)
    t2 = np.arccos(np.clip(c2, -1.0, 1.0))
    return (np.abs(c2) <= 1.0) & (t2 >= hand.theta_preset) & (t2 <= hand.theta2_max)


def _longest_run(ok: AnyArr, ang: Array) -> tuple[float, float] | None:
    """``(lo, hi)`` (rad) of the longest run of True in ``ok`` over the sorted ``ang``."""
    best, start, run_lo = 0, -1, 0
    for k, v in enumerate(ok):
        if v:
            if start < 0:
                start = k
            if k - start + 1 > best:
                best, run_lo = k - start + 1, start
        else:
            start = -1
    if best == 0:
        return None
    return float(ang[run_lo]), float(ang[run_lo + best - 1])


# --------------------------------------------------------------------------- the window model
def circle_gait_threshold_deg(mu_deg: float, spacing_deg: float = 120.0) -> float:
    """The smallest per-branch contact window half-width ``x`` (deg) at which three evenly
    spaced fingers can gait a circle forever by rotation alone: ``x = 180 - 2 mu - spacing``
    (``60 - 2 mu`` for 120 deg; 0 means any window works).

    Derivation (all angles in degrees, palm frame, contacts moving ccw). Two contacts on a
    circle are force closure iff their angular separation is at least ``s = 180 - 2 mu``
    (the chord meets each normal at ``(180 - sep) / 2``). Write each contact as ``psi_i + y_i``
    with ``y_i`` in the finger's window ``[-x, x]`` (same for both elbow branches). In a grasp
    of neighbours T (trailing) and L = T + 120 the FC condition is ``y_L - y_T >= c = s - 120``,
    so L limits first (at ``y_L = x``) with ``y_T = z <= x - c``; T stays, the third finger is
    placed behind T at ``y_A <= z - c``, ``y_A >= -x``: feasible iff ``z >= c - x``. Hence a
    switch is possible forever iff ``c - x <= x - c``, i.e. ``x >= c``; the mean rotation per
    grasp is then at most ``x`` (the contacts' windows are each travelled once per two grasps).
    :func:`window_gait` searches the same model exhaustively (any windows, spacings, both
    branches, either finger released); the tests check they agree.
    """
    m = check_mu_deg(mu_deg, "circle_gait_threshold_deg")
    return max(0.0, 180.0 - 2.0 * m - float(spacing_deg))


def window_gait(
    psi_deg: ArrayLike,
    windows_deg: Sequence[Sequence[tuple[float, float] | None]],
    mu_deg: float,
    delta_deg: float = 0.25,
    n_switch: int = 120,
) -> dict[str, Any]:
    """Exhaustive search of the circle's rotation-only gaits in the window model (ccw).

    Three fingers with bases at palm polar angles ``psi_deg`` (3,) (deg); finger ``i`` on
    branch ``e`` holds contacts at palm angles ``psi_i + y`` with ``y`` in
    ``windows_deg[i][e] = (lo, hi)`` (deg, relative to the base direction; None: the branch
    holds nothing), snapped inwards to a ``delta_deg`` grid. FC: the contacts' angular
    separation exceeds ``s = 180 - 2 mu_deg``. Between switches the contacts turn together;
    the first to reach its window's ``hi`` is released (either, on a tie, and a zero-rotation
    release of a stay finger at its limit), the third finger lands anywhere FC with the one
    that stays, on either branch; a held finger keeps its branch. Value iteration over
    ``n_switch`` switches gives the largest rotation any sequence achieves. Returns
    ``{"rotation_deg"`` (best over starts, after ``n_switch`` switches or getting stuck),
    ``"per_switch_deg"`` (growth over the last half of the switches: > 0 iff a sustained
    gait exists), ``"sustained"`` (bool)}``. Independent of the hand's kinematics: the windows
    come from :func:`contact_arcs` (circle, which turns about its centre, so they do not depend
    on ``phi``).
    """
    m = check_mu_deg(mu_deg, "window_gait")
    ps = np.asarray(psi_deg, dtype=float)
    if ps.shape != (3,) or len(windows_deg) != 3:
        raise InputError("psi_deg/windows_deg", (ps.shape, len(windows_deg)),
                         "need three base angles and three window lists", "window_gait")
    dlt = float(delta_deg)
    if not (math.isfinite(dlt) and dlt > 0.0):
        raise InputError("delta_deg", delta_deg, "must be > 0", "window_gait")
    # "sustained" is measured as the growth over the last half of the switches: it needs two
    if isinstance(n_switch, bool) or not isinstance(n_switch, numbers.Integral) or n_switch < 2:
        raise InputError("n_switch", n_switch, "must be an integer >= 2", "window_gait")
    s = 180.0 - 2.0 * m
    # options per finger: (branch, grid position) -> (y, hi)
    opts: list[list[tuple[int, float, float]]] = []
    for i in range(3):
        lst = []
        for e, w in enumerate(windows_deg[i]):
            if w is None:
                continue
            lo, hi = math.ceil(w[0] / dlt - 1e-9), math.floor(w[1] / dlt + 1e-9)
            lst += [(e, k * dlt, hi * dlt) for k in range(lo, hi + 1)]
        opts.append(lst)
    index = {}
    states: list[tuple[int, int, int]] = []  # (stay S, option of S, released F)
    for S in range(3):
        for o in range(len(opts[S])):
            for F in range(3):
                if F != S:
                    index[(S, o, F)] = len(states)
                    states.append((S, o, F))
    pos = [{(e, round(y / dlt)): k for k, (e, y, _) in enumerate(opts[i])} for i in range(3)]
    rot: list[Array] = []
    nxt: list[NDArray[np.int64]] = []
    for S, o, F in states:
        A = 3 - S - F
        eS, yS, hS = opts[S][o]
        r_l: list[float] = []
        n_l: list[int] = []
        for eA, yA, hA in opts[A]:
            sep = abs((ps[S] + yS - ps[A] - yA + 180.0) % 360.0 - 180.0)
            if sep <= s + 1e-9:
                continue
            rS, rA = hS - yS, hA - yA
            r = min(rS, rA)
            if rA <= rS + 1e-9:  # aux limits first (or together): S keeps holding
                r_l.append(r)
                n_l.append(index[(S, pos[S][(eS, round((yS + r) / dlt))], A)])
            if rS <= rA + 1e-9:  # S limits first (or together, or at once: a rewind)
                r_l.append(r)
                n_l.append(index[(A, pos[A][(eA, round((yA + r) / dlt))], S)])
        rot.append(np.asarray(r_l, dtype=float))
        nxt.append(np.asarray(n_l, dtype=np.int64))
    V = np.zeros(len(states))
    hist = []
    for _ in range(int(n_switch)):
        V = np.array([max(0.0, float((r + V[x]).max())) if len(r) else 0.0
                      for r, x in zip(rot, nxt, strict=True)])
        hist.append(float(V.max()) if len(V) else 0.0)
    half = len(hist) // 2
    per = (hist[-1] - hist[half - 1]) / (len(hist) - half) if half >= 1 else 0.0
    return {"rotation_deg": hist[-1] if hist else 0.0, "per_switch_deg": per,
            "sustained": per > 1e-9}


def clear_base_radius(
    shape: Ellipse,
    len1: float = DEFAULT_LEN1,
    len2: float = DEFAULT_LEN2,
    theta_preset: float = DEFAULT_THETA_PRESET,
    theta2_max: float = DEFAULT_THETA2_MAX,
    link_radius: float = DEFAULT_LINK_RADIUS,
    n: int = 3600,
    n_phi: int = 1,
    tol: float = 1e-5,
) -> float | None:
    """The smallest base radius ``R`` (m, from the object centre) at which COLLISION_DETECT
    never binds inside a finger's reachable, WS-limit-free arc, on either elbow branch, so each
    branch holds the whole arc its reach allows (:func:`contact_arcs`); None if no ``R`` in
    ``[r_max + link_radius + 1 mm, r_min + reach(theta_preset))`` does.

    Closer bases reach a wider arc in union over the branches, but the folded finger's link 2
    meets the surface steeply from one side, and COLLISION_DETECT cuts each branch's window to
    one side of the base direction (default hand, a = b = .08: each branch holds only about
    15 deg). Past this radius the window is symmetric and as wide as the reach allows.
    Checked over ``n`` boundary samples and ``n_phi`` object angles in [0, pi) (1 suffices for
    a circle); found by bisection (to ``tol`` m) and checked at the result.
    """
    kw = _hand_kw(len1, len2, theta_preset, theta2_max, link_radius)
    lo = shape.r_max + link_radius + BASE_GAP
    # the farthest base that still reaches the boundary beyond WS_LIMIT (0.1 mm to spare)
    rho = math.sqrt(len1**2 + len2**2 + 2.0 * len1 * len2 * math.cos(theta_preset))
    hi = shape.r_min + rho - 1e-4

    def clear(R: float) -> bool:
        hand = hand_from_params(shape, [math.pi / 2], [R], **kw)
        for phi in np.arange(int(n_phi)) * (math.pi / int(n_phi)):
            arcs: dict[Any, Any] = contact_arcs(hand, 0, shape, float(phi), n=n)
            for e in (1, -1):
                a = arcs[e]
                if np.any(a["ws"] & ~a["collision"]) or not np.any(a["ok"]):
                    return False
        return True

    if not clear(hi):
        return None
    if clear(lo):
        return lo
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if clear(mid) else (mid, hi)
    return hi


def fingers_never_collide(hand: Hand) -> bool:
    """True if no two fingers of ``hand`` can touch in any configuration: every pair of base
    origins is more than ``2 (len1 + len2 + link_radius)`` apart (each finger's capsules lie
    in the disc of radius ``len1 + len2 + link_radius`` about its base). Then finger-finger
    collisions cannot constrain a gait, and :func:`best_gait` ignoring them is exact on
    that point."""
    p = hand.base_positions
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
    d = d[~np.eye(hand.M, dtype=bool)]
    return bool(np.all(d > 2.0 * (hand.len1 + hand.len2 + hand.link_radius)))
