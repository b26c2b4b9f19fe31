"""The retreat that starts a lift: leaving a contact, possibly at a link-collision limit.

Why a lift needs its own first segment. A finger that is lifted has its tip on the object, so its
link-2 capsule (radius ``r``) overlaps the object by ``r`` at the tip from the start. At a
COLLISION_DETECT limit the link's centre-line touches the ellipse as well, so a whole stretch of
the capsule overlaps by up to ``r``; a retreat straight along the contact normal can then swing
the link's centre-line *into* the object (the tip moves out, the link rotates about it), and no
path that starts there passes an "every capsule clear by ``margin``" check.

The retreat rule (used by :func:`gaitopt.primitives.verify.verify_path` on the first interval of
a ``lift`` and by :func:`plan_retreat` to choose its end knot). Let ``c_l(s)`` be the exact
signed clearance of link ``l`` (its centre-line's minimum signed distance to the ellipse, minus
``r``; negative = the capsule overlaps by ``-c_l``) at the dense samples ``s_0 .. s_N`` of the
interval. The interval is accepted iff for both links and every ``n >= 1``

    ``c_l(s_n) >= min(max_{k < n} c_l(s_k), margin) - tol``

and ``c_l(s_N) >= margin`` (the retreat knot is clear, also by fcl). In words: each link may
start overlapping the object by what the start state already has, its clearance never goes back
below the best it has reached until it is ``margin`` clear, and once clear it stays clear.

Why this is safe (the argument, for the planar capsule model):

* no new penetration: the overlap of each link is at every sample at most its overlap at the
  start (the tip contact: ``-c_2(s_0) >= r`` only because the tip point is on the boundary, i.e.
  the centre-line is at most touching). Since ``c_2(s_0) <= -r`` whenever the tip is on the
  boundary, the rule implies that the centre-line's signed distance never drops below the start
  value, so the centre-line never enters the object (COLLISION_DETECT stays false, up to
  ``tol``) and the finger never pushes into it: it only moves out of the contact;
* no slip between samples: the samples are :func:`gaitopt.primitives.verify.densify`'s, so no
  finger point moves more than ``step`` between two of them, and the signed distance is
  1-Lipschitz in the point, so between samples the clearance is at least the smaller sample
  value minus ``step / 2`` (the same resolution the dense fcl check has everywhere else);
* the exception is confined to the first interval; from its end knot on, every capsule must
  clear the object by ``margin`` (fcl) as on any other path, and the other fingers must be
  cleared by ``margin`` everywhere including the retreat (fcl).

fcl reports only "overlapping" (a non-positive distance) for intersecting shapes, with no depth,
so the monotonicity inside the overlap is measured with the core's exact signed distance
(:func:`gaitopt.core.hand.segment_min_signed_distance`: Eberly closest point at the few
candidate points where a link's minimum can be); fcl independently checks the retreat knot and
the finger-finger clearances.

Units: metres and radians; palm frame ``P``; the object at ``pose = (x, y, phi)``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from gaitopt.core import se2
from gaitopt.core.hand import Hand, segment_min_signed_distance
from gaitopt.core.shapes import Ellipse
from gaitopt.primitives.geometry import segment_segment_distance

__all__ = ["RETREAT_TOL", "link_clearances", "plan_retreat", "retreat_rule"]

Array = NDArray[np.float64]

#: slack (m) of the monotonicity test: the exact distance is exact to ~1e-9 m
RETREAT_TOL = 1e-8


def link_clearances(hand: Hand, shape: Ellipse, finger: int, theta: Array,
                    pose: Array) -> Array:
    """Exact signed capsule clearances (N, 2) ``[link 1, link 2]`` (m; negative: overlap depth)
    of ``finger`` at configurations ``theta`` (N, 2) rad, the object at ``pose``."""
    th = np.asarray(theta, float).reshape(-1, 2)
    base = np.broadcast_to(hand.bases[finger, :2, 2], (len(th), 2))
    e = hand.elbow(th, finger).reshape(-1, 2)
    f = hand.fk(th, finger).reshape(-1, 2)
    segs = np.stack([np.stack([base, e], 1), np.stack([e, f], 1)], 1)  # (N, 2, 2, 2)
    g_op = se2.g_inv(se2.g(*(float(v) for v in pose)))
    sb = se2.transform(g_op, segs.reshape(-1, 2)).reshape(-1, 2, 2)
    d = segment_min_signed_distance(shape, sb).reshape(len(th), 2)
    return np.asarray(d - hand.link_radius)


def retreat_rule(c: Array, margin: float, tol: float = RETREAT_TOL) -> int:
    """Index of the first sample of ``c`` (N, L) clearances violating the retreat rule (module
    docstring), ``N - 1`` if only the end is not ``margin`` clear, ``-1`` if the rule holds."""
    cc = np.asarray(c, float)
    best = np.maximum.accumulate(cc, axis=0)
    floor = np.minimum(best[:-1], margin) - tol
    bad = np.any(cc[1:] < floor, axis=1)
    if bad.any():
        return int(np.argmax(bad)) + 1
    if np.any(cc[-1] < margin - tol):
        return len(cc) - 1
    return -1


def plan_retreat(hand: Hand, shape: Ellipse, finger: int, th0: Array, pose: Array,
                 target: float, margin: float, others: Array | None = None,
                 candidates: tuple[Array, ...] = (), step: float | None = None,
                 n_dir: int = 32, reach: float = 0.02) -> Array | None:
    """End knot (2,) rad of a retreat from ``th0`` that obeys :func:`retreat_rule` with
    ``margin`` and ends with both links ``target`` (m, >= margin) clear of the object; ``None``
    if there is none.

    ``candidates`` (each (2,) rad) are tried first, in order, as the whole straight interval
    (e.g. the retreat along the contact normal). Then straight joint-space rays from ``th0`` in
    ``n_dir`` directions are marched in steps of ``step`` (m of finger-point displacement,
    default ``r / 4``) up to ``reach`` (m); on each ray the first sample where both links are
    ``target`` clear ends it, provided the rule held up to there, ``|theta_2| <= theta2_max``
    and the links keep ``2 r + margin`` from the other fingers' segments ``others`` (S, 2, 2);
    the shortest such ray wins."""
    r = hand.link_radius
    step = 0.25 * r if step is None else float(step)
    th0 = np.asarray(th0, float)
    oth = np.zeros((0, 2, 2)) if others is None else np.asarray(others, float).reshape(-1, 2, 2)

    def fingers_ok(th: Array) -> NDArray[np.bool_]:
        if not len(oth):
            return np.ones(len(th), bool)
        base = np.broadcast_to(hand.bases[finger, :2, 2], (len(th), 2))
        e = hand.elbow(th, finger).reshape(-1, 2)
        f = hand.fk(th, finger).reshape(-1, 2)
        a0 = np.stack([base, e], 1)[:, :, None, :]
        a1 = np.stack([e, f], 1)[:, :, None, :]
        dd = segment_segment_distance(a0, a1, oth[None, None, :, 0], oth[None, None, :, 1])
        return np.asarray(dd.reshape(len(th), -1).min(axis=1) >= 2 * r + margin)

    def disp(d: Array) -> float:
        return abs(float(d[0])) * (hand.len1 + hand.len2) + abs(float(d[1])) * hand.len2

    def interval_ok(end: Array) -> bool:
        # the samples verify_path takes (densify's count for this interval)
        d = np.asarray(end, float) - th0
        n = max(1, math.ceil(disp(d) / step))
        th = th0 + (np.arange(n + 1)[:, None] / n) * d
        c = link_clearances(hand, shape, finger, th, pose)
        return bool(retreat_rule(c, margin) < 0 and np.all(c[-1] >= target)
                    and np.all(np.abs(th[:, 1]) <= hand.theta2_max) and fingers_ok(th).all())

    for cand in candidates:
        if interval_ok(cand):
            return np.asarray(cand, float).copy()
    # rays: direction psi in the (theta_1, theta_2) plane, scaled to unit displacement per m
    psi = np.linspace(0.0, 2 * math.pi, n_dir, endpoint=False)
    dirs = np.stack([np.cos(psi), np.sin(psi)], 1)
    dirs /= (np.abs(dirs[:, 0]) * (hand.len1 + hand.len2) + np.abs(dirs[:, 1]) * hand.len2)[:, None]
    ns = max(2, math.ceil(reach / step))
    s = np.arange(ns + 1) * step  # (ns + 1,) m
    th = th0 + s[None, :, None] * dirs[:, None, :]  # (n_dir, ns + 1, 2)
    c = link_clearances(hand, shape, finger, th.reshape(-1, 2), pose).reshape(n_dir, ns + 1, 2)
    okf = fingers_ok(th.reshape(-1, 2)).reshape(n_dir, ns + 1)
    okw = np.abs(th[..., 1]) <= hand.theta2_max
    found: list[tuple[float, Array]] = []
    for k in range(n_dir):
        clear = np.all(c[k] >= target, axis=1)
        if not clear.any():
            continue
        j = int(np.argmax(clear))
        if j == 0 or not (okf[k, : j + 1].all() and okw[k, : j + 1].all()):
            continue
        if retreat_rule(c[k, : j + 1], margin) >= 0:
            continue
        found.append((float(s[j]), th[k, j].copy()))
    # shortest first, re-validated on exactly the samples the verifier will take
    for _, end in sorted(found, key=lambda t: t[0]):
        if interval_ok(end):
            return end
    return None
