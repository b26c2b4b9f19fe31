"""Which boundary points a finger can hold, and a force-closure grasp the hand can actually form.

A finger ``i`` can *hold* boundary parameter ``u`` (rad) of the object at pose ``(x, y, phi)``
when some elbow branch of the closed-form IK puts its tip on ``x(u)`` with no WS_LIMIT and no
COLLISION_DETECT (:mod:`gaitopt.core.hand`). :func:`find_fc_grasp` searches the boundary,
sampled at ``n_u`` points, for the pair of fingers and the pair of held points with the largest
angular force-closure margin (:func:`gaitopt.core.fc.fc_angle_margin`; friction angle
``mu_deg`` in degrees, coefficient ``tan(mu_deg)``). It is what the executor uses for an initial
grasp, and the test that the default hand serves every Table II object.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from itertools import combinations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitopt.core import se2
from gaitopt.core.fc import check_mu_deg, fc_angle_margin
from gaitopt.core.hand import Hand, _pose_matrix
from gaitopt.core.shapes import ConvexShape
from gaitopt.errors import InputError

__all__ = ["FCGrasp", "find_fc_grasp", "holdable"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FCGrasp:
    """A two-finger FC grasp the hand can form: fingers ``(i, j)``, boundary parameters
    ``u = (u_i, u_j)`` (rad, body frame), joint angles ``theta = (theta_i, theta_j)`` ((2,) rad
    each) and the angular FC margin (rad, > 0)."""

    fingers: tuple[int, int]
    u: tuple[float, float]
    theta: tuple[Array, Array]
    margin: float


def holdable(
    hand: Hand,
    i: int,
    shape: ConvexShape,
    u: ArrayLike,
    pose: ArrayLike = (0.0, 0.0, 0.0),
    tol: float = 1e-6,
) -> list[tuple[float, Array]]:
    """The boundary parameters among ``u`` (K,) (rad) finger ``i`` can hold at ``pose`` and a
    joint vector (2,) (rad) for each: a list of ``(u_k, theta_i)`` sorted by ``u_k``; the elbow
    branch whose link points keep the larger clearance is kept when both work. ``tol`` (m) is
    the COLLISION_DETECT shrink tolerance."""
    g_po = _pose_matrix(pose)
    g_op = se2.g_inv(g_po)
    cands: list[tuple[float, Array]] = []
    for uk in np.atleast_1d(np.asarray(u, dtype=float)):
        p = se2.transform(g_po, shape.point(float(uk)))
        for elbow in (1, -1):
            th = hand.ik(p, i, elbow)
            if th is not None and not hand.ws_limit(th):
                cands.append((float(uk), th))
    if not cands:
        return []
    # COLLISION_DETECT for all candidates in one signed-distance call (same points and
    # tolerance as Hand.collision_detect); the clearance ignores the fingertip point itself
    pts = np.stack([hand.link_points(th, i) for _, th in cands])
    sd = shape.signed_distance(se2.transform(g_op, pts))
    free = ~np.any(sd < -tol, axis=1)
    clear = np.min(sd[:, :-1], axis=1)
    best: dict[float, tuple[float, Array]] = {}
    for k, (uk, th) in enumerate(cands):
        if free[k] and (uk not in best or clear[k] > best[uk][0]):
            best[uk] = (float(clear[k]), th)
    return [(uk, best[uk][1]) for uk in sorted(best)]


def find_fc_grasp(
    hand: Hand,
    shape: ConvexShape,
    mu_deg: float,
    pose: ArrayLike = (0.0, 0.0, 0.0),
    fingers: tuple[int, int] | None = None,
    n_u: int = 180,
    refine: int = 4,
) -> FCGrasp | None:
    """The holdable two-finger grasp with the largest angular FC margin at ``pose`` ((x, y, phi)
    of O in P), over ``n_u`` boundary samples and every finger pair (or just ``fingers``).
    ``mu_deg``: friction angle in degrees. ``None`` if no holdable pair is FC.

    If the grid finds no FC pair, the cells next to each held sample are resampled ``refine``
    times finer (1: the plain grid only; a pair the grid finds is returned as before).
    Without it a None depended on the grid: for a = .065, b = 1.25a at mu = 20 deg a
    4 deg grid (n_u = 90) found no holdable FC pair at 4 of 31 orientations in [0, 60] deg,
    a 2 deg grid at none (the placement study's 2 deg grid agrees with this function at every
    orientation on the same grid; the two never disagreed, their grids did)."""
    check_mu_deg(mu_deg, "find_fc_grasp")
    if int(n_u) < 4:
        raise InputError("n_u", n_u, "must be >= 4", "find_fc_grasp")
    if isinstance(refine, bool) or not isinstance(refine, numbers.Integral) or refine < 1:
        raise InputError("refine", refine, "must be an integer >= 1", "find_fc_grasp")
    step = 2.0 * np.pi / int(n_u)
    us = np.arange(int(n_u)) * step
    pairs = [fingers] if fingers is not None else list(combinations(range(hand.M), 2))
    held = {i: holdable(hand, i, shape, us, pose) for p in pairs for i in p}
    best = _best_pair(held, pairs, shape, mu_deg)
    if best is None and int(refine) > 1:
        # the FC band at low friction is narrow and lies at the ends of the held arcs (the
        # contacts as far apart as the reach allows): sample the cells next to every held grid
        # point ``refine`` times finer, so a band between two grid points is not missed
        off = np.arange(-int(refine) + 1, int(refine)) * (step / int(refine))
        for i in held:
            if held[i]:
                cand = np.unique(np.round((np.array([h[0] for h in held[i]])[:, None]
                                           + off[None, :]).ravel() % (2.0 * np.pi), 12))
                held[i] = holdable(hand, i, shape, cand, pose)
        best = _best_pair(held, pairs, shape, mu_deg)
    return best


def _best_pair(held: dict[int, list[tuple[float, Array]]], pairs: list[tuple[int, int]],
               shape: ConvexShape, mu_deg: float) -> FCGrasp | None:
    """The pair of held points (``held[i]``: ``(u, theta)`` lists of :func:`holdable`) with the
    largest angular FC margin over the finger ``pairs``; None if none is FC."""
    best: FCGrasp | None = None
    for i, j in pairs:
        if not held[i] or not held[j]:
            continue
        ui = np.array([h[0] for h in held[i]])
        uj = np.array([h[0] for h in held[j]])
        marg = fc_angle_margin(ui[:, None], uj[None, :], shape, mu_deg)
        a, b = np.unravel_index(int(np.argmax(marg)), marg.shape)
        m = float(marg[a, b])
        if m > 0.0 and (best is None or m > best.margin):
            best = FCGrasp((i, j), (float(ui[a]), float(uj[b])), (held[i][a][1], held[j][b][1]), m)
    return best
