"""The start of a run: the initial grasp and the parking pose of the free fingers.

The paper starts every gait with fingers 0 and 1 on the object (``p0 & p1 & !p2``, no limit)
but does not say where. We choose, over a 2-degree grid of contact parameters ``u`` and both
elbow branches, among the force-closure pairs (Proposition 1 at a fraction ``FC_MARGINS`` of
the run's friction angle, a margin inside the cones) that
can also turn ``BACK_MARGIN`` against the demanded direction (a grasp right at its backward
limit has a link tangent to the object, touching it), the one whose free rotations in the
demanded direction (until each finger is limited,
``gaitopt.primitives.limits.rotation_until_limit``), ``R_first <= R_second``, maximize
``min(R_first, R_second - R_first)``: the first Manipulate is long, *and* the finger that stays
at the first grasp switch still has room (two fingers limited at nearly the same angle would
force a second switch right after the first, a limit right after a gait). Free fingers are
parked by ``gaitopt.primitives.common.park_configuration`` (links farthest outside the disc
the turning object sweeps), where Finger Move parks a lifted finger.

Optionally (the run API does it) the choice looks one grasp switch ahead: the best-scored
candidates are tried in order and the first whose predicted first switch admits a Grasp Select
target *with a friction margin* is taken (a start grasp whose first switch can only reach grasps
at the friction-cone edge drops the object in pybullet). When no candidate of a friction fraction
passes, the next fraction's are tried (Table II's 5.2 has viable first switches only from
start grasps at the true mu); when none passes at all, the first fraction's best score is kept.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from gaitopt.core.fc import is_force_closure
from gaitopt.errors import InputError, NoStartGrasp
from gaitopt.primitives.common import park_configuration
from gaitopt.primitives.limits import finger_margins, rotation_until_limit
from gaitopt.primitives.state import HandState

#: ``first_switch(hs, stay, aux) -> bool`` (see :func:`initial_configuration`)
FirstSwitchCheck = Callable[[HandState, int, int], bool]
#: start candidates the first-switch lookahead tries, best score first
LOOKAHEAD = 40

#: grid of contact parameters (rad)
U_GRID = np.radians(np.arange(0.0, 360.0, 2.0))
#: the start grasp is force closure with the first of these fractions of the friction angle
#: that admits one (a margin inside the friction cones, so the simulated grasp does not start
#: at the edge of slipping; at low friction the margin shrinks to none)
FC_MARGINS = (0.7, 0.85, 1.0)
#: free rotation required against the demanded direction at the start (rad)
BACK_MARGIN = np.radians(3.0)


def ahead_finger(hand: Any, on: list[int], direction: int,
                 center: tuple[float, float] = (0.0, 0.0)) -> int:
    """Of the two fingers ``on``, the one whose base follows the other's in the demanded
    ``direction`` (+1 ccw, -1 cw) about ``center`` (m, P): the polar angle from the other's
    base to its base is less than 180 deg in that direction."""
    c = np.asarray(center, float)
    ang = [float(np.arctan2(*(hand.bases[i, :2, 2] - c)[::-1])) for i in on]
    d = (ang[1] - ang[0] + np.pi) % (2.0 * np.pi) - np.pi
    return int(on[1] if direction * d > 0 else on[0])


def initial_configuration(hand: Any, shape: Any, mu_deg: float, on: list[int],
                          direction: int = 1, pose0: tuple[float, float, float] = (0, 0, 0),
                          first_switch: FirstSwitchCheck | None = None,
                          early: float = 0.0, tie: float = 0.0,
                          park_of: Callable[[int, int | None], np.ndarray | None] | None
                          = None,
                          first_limited: int | None = None,
                          same_elbow: bool = False) -> np.ndarray:
    """Joint angles (M, 2) rad: fingers ``on`` (exactly two) holding the best FC pair (module
    docstring) of the object at ``pose0``, the others parked.

    ``first_switch(hs, stay, aux) -> bool``, when given, looks one grasp switch ahead: the
    candidates are tried best score first (at most ``LOOKAHEAD`` of them) and the first one
    whose predicted first switch it accepts is taken (the prediction: the object turned until
    the first finger's limit, less ``early`` rad, fingers on the closed-form body-fixed
    contacts, the auxiliary finger parked; ``stay`` the finger not limited; where the two
    fingers' rotations until a limit are within ``tie`` rad, either may be limited first in a
    physical plant, and the check must accept both). If it accepts
    none at one friction fraction, the next fraction's candidates are tried; if none at all,
    the best score of the first fraction with FC pairs is taken as without it.

    ``park_of(i, elbow)``, when given, is the parking configuration (2,) rad of free finger
    ``i`` (the primitive set's own, e.g. the paper set's straight-line park; ``elbow`` +1/-1
    the branch it must be on, or None: its own choice), or None for the default
    :func:`~gaitopt.primitives.common.park_configuration`. ``first_limited``, when
    given, keeps only the starts where that finger of ``on`` meets its limit first (the
    paper set's ``ahead_first`` start, :class:`gaitopt.primitives.paper.PaperSettings`).
    ``same_elbow``: only starts with both fingers on one elbow branch, the parked fingers
    parked on it too (where such a start exists; the paper set's ``elbow="same"``)."""
    if len(on) != 2:
        raise InputError("initial grasp", on, "needs exactly two fingers", "initial_configuration")
    a, b = float(shape.a), float(shape.b)
    center = np.asarray(pose0[:2], dtype=float)
    phi0 = float(pose0[2])
    theta = np.zeros((hand.M, 2))
    cands = []
    for i in on:
        us, rots, ths, els = [], [], [], []
        for elbow in (1, -1):
            m = finger_margins(hand, i, elbow, U_GRID, phi0, a, b, center)
            ok = m.total > 0.0
            # not at the limit behind us either (a link tangent to the object touches it)
            back = rotation_until_limit(hand, i, elbow, U_GRID, phi0, -direction, a, b, center,
                                        horizon=BACK_MARGIN)
            ok &= back >= BACK_MARGIN
            if not np.any(ok):
                continue
            us.append(U_GRID[ok])
            rots.append(rotation_until_limit(hand, i, elbow, U_GRID[ok], phi0, direction, a, b,
                                             center))
            ths.append(m.theta[ok])
            els.append(np.full(int(np.sum(ok)), elbow))
        if not us:
            raise NoStartGrasp("object", f"a={a}, b={b}", f"finger {i} cannot reach the object "
                               "without a limit", "initial_configuration")
        cands.append((np.concatenate(us), np.concatenate(rots), np.concatenate(ths),
                      np.concatenate(els)))
    (ui, ri, thi, ei), (uj, rj, thj, ej) = cands
    r_first = np.minimum(ri[:, None], rj[None, :])
    r_second = np.maximum(ri[:, None], rj[None, :])
    def parks(elbow: int | None) -> dict[int, np.ndarray]:
        out = {}
        for i in range(hand.M):
            if i in on:
                continue
            own = None if park_of is None else park_of(i, elbow)
            out[i] = np.asarray(own if own is not None else park_configuration(
                hand, shape, i, (float(center[0]), float(center[1]))), float)
        return out

    park_by = {e: parks(e) for e in (1, -1)} if same_elbow else {}
    park = parks(None)
    p = np.array([i in on for i in range(hand.M)])
    fallback: tuple[int, int] | None = None
    chosen: tuple[int, int] | None = None
    # the first fraction with FC pairs gives the fallback (its best score); with first_switch,
    # a fraction whose candidates the lookahead all reject hands over to the next one (at
    # Table II's 5.2 only start grasps at the true mu have a viable first switch)
    for margin in FC_MARGINS:
        fc = np.asarray(is_force_closure(ui[:, None], uj[None, :], shape, margin * mu_deg),
                        dtype=bool)
        if not np.any(fc):
            continue
        score = np.where(fc, np.minimum(r_first, r_second - r_first), -np.inf)
        if first_limited is not None:
            # only starts where finger ``first_limited`` meets its limit first
            first_is = np.where(ri[:, None] <= rj[None, :], on[0], on[1])
            score = np.where(first_is == first_limited, score, -np.inf)
        if same_elbow:
            # both start fingers on one elbow branch (the parked fingers take it too), if
            # such a start exists at this fraction
            same = np.where(ei[:, None] == ej[None, :], score, -np.inf)
            if np.isfinite(same).any():
                score = same
        if fallback is None:
            kf, mf = np.unravel_index(int(np.argmax(score)), score.shape)
            fallback = (int(kf), int(mf))
        if first_switch is None:
            break
        order = np.argsort(-score, axis=None, kind="stable")[:LOOKAHEAD]
        for flat in order:
            kk, mm = np.unravel_index(int(flat), score.shape)
            if not np.isfinite(score[kk, mm]):
                break
            first = 0 if ri[kk] <= rj[mm] else 1
            turn = max(0.0, float(min(ri[kk], rj[mm])) - early)
            phi1 = phi0 + direction * turn
            th1 = np.zeros((hand.M, 2))
            for f, (u, e) in enumerate(((ui[kk], ei[kk]), (uj[mm], ej[mm]))):
                th1[on[f]] = finger_margins(hand, on[f], int(e), u, phi1, a, b, center).theta
            for i, t in (park_by[int(ei[kk])] if same_elbow and ei[kk] == ej[mm]
                         else park).items():
                th1[i] = t
            if not np.all(np.isfinite(th1)):
                continue
            hs = HandState(th1, p, (float(center[0]), float(center[1]), phi1))
            firsts = [first, 1 - first] if abs(float(ri[kk] - rj[mm])) <= tie else [first]
            if all(first_switch(hs, on[1 - f1], min(park)) for f1 in firsts):
                chosen = (int(kk), int(mm))
                break
        if chosen is not None:
            break
    if fallback is None:
        raise NoStartGrasp("object", f"a={a}, b={b}, mu={mu_deg}",
                           f"fingers {on} have no reachable force-closure grasp at the start",
                           "initial_configuration")
    k, m_ = chosen if chosen is not None else fallback
    theta[on[0]], theta[on[1]] = thi[k], thj[m_]
    if same_elbow and ei[k] == ej[m_]:
        park = park_by[int(ei[k])]
    for i, t in park.items():
        theta[i] = t
    return theta
