"""fcl verification of a finger's joint path (used by both Finger Moves and the tests).

The path between knots is the linear interpolation in joint space; it is sampled so that no
point of the finger moves more than ``step`` between checked configurations (a point's
displacement is at most ``|d theta_1| (len1 + len2) + |d theta_2| len2``).

The fingertip contact is excluded by design on the *approach segment*, the knot interval where
the tip travels between the contact and a point ``d_app`` outside it:

* ``place`` (last interval): link 1 must clear the object by ``margin``; link 2 is checked as a
  capsule shortened by ``tip_exclusion`` (default ``2 link_radius``) at the tip, for
  non-contact only (distance >= 0); the tip point itself must not be inside (``Omega >=
  -1e-9``);
* ``lift`` (first interval, the *retreat*): the finger starts from whatever contact it has,
  often a COLLISION_DETECT limit with a link lying against the object, so its capsules may
  start overlapping the object. The interval must obey the retreat rule of
  :mod:`gaitopt.primitives.retreat` (each link's exact signed clearance never falls below the
  best it has reached until it is ``margin`` clear, so no overlap deeper than the start's and
  the link axes never enter the object), the hand's COLLISION_DETECT must stay false, and the
  retreat knot at the end of the interval must clear with ``margin`` in full (fcl).

Everywhere else every capsule must clear the object by ``margin``, and on the whole path the
finger must clear the other fingers by ``margin`` (fcl distances are compared with ``margin +
GJK_TOL``, see :data:`gaitopt.primitives.collision.GJK_TOL`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gaitopt.core import se2
from gaitopt.core.hand import Hand
from gaitopt.core.shapes import Ellipse
from gaitopt.primitives.collision import GJK_TOL, FclScene
from gaitopt.primitives.retreat import link_clearances, retreat_rule

__all__ = ["PathCheck", "densify", "verify_path"]


@dataclass(frozen=True)
class PathCheck:
    """Result of :func:`verify_path`: ``ok``; ``min_object`` / ``min_fingers`` smallest fcl
    distances (m; the excluded tip region not counted); ``samples`` checked configurations;
    ``first_bad`` index of the first failing sample (-1 if none)."""

    ok: bool
    min_object: float
    min_fingers: float
    samples: int
    first_bad: int


def densify(path: np.ndarray, hand: Hand, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample the joint-space polyline ``path`` (K, 2) rad so that finger points move at most
    ``step`` (m) between samples. Returns ``(theta (N, 2), seg (N,))`` with ``seg[n]`` the knot
    interval a sample belongs to (the last knot gets ``K - 2``)."""
    th = np.asarray(path, float)
    out = [th[:1]]
    segs = [np.array([0])]
    for k in range(len(th) - 1):
        d = th[k + 1] - th[k]
        disp = abs(d[0]) * (hand.len1 + hand.len2) + abs(d[1]) * hand.len2
        n = max(1, math.ceil(disp / step))
        s = np.arange(1, n + 1)[:, None] / n
        out.append(th[k] + s * d)
        segs.append(np.full(n, k))
    return np.vstack(out), np.concatenate(segs)


def verify_path(
    hand: Hand,
    shape: Ellipse,
    scene: FclScene,
    finger: int,
    path: np.ndarray,
    pose: np.ndarray,
    static_fingers: list[tuple[int, np.ndarray]],
    kind: str,
    margin: float,
    step: float | None = None,
    tip_exclusion: float | None = None,
    early_exit: bool = True,
) -> PathCheck:
    """Check the path (K, 2) of ``finger`` against the object at ``pose`` (x, y, phi) and the
    fingers ``static_fingers`` [(index, theta (2,)), ...] with python-fcl. ``kind`` is
    ``"place"`` (approach segment last), ``"lift"`` (approach segment first) or ``"free"``
    (no contact at either end). ``margin`` (m) as in the module docstring. With ``early_exit``
    the check stops at the first failing sample (the minima then cover the samples up to it).
    ``samples`` counts the configurations of the dense sampling."""
    r = hand.link_radius
    step = 0.25 * r if step is None else step
    need = margin + GJK_TOL  # fcl may over-report small distances by up to GJK_TOL
    ex = 2.0 * r if tip_exclusion is None else tip_exclusion
    th, seg = densify(path, hand, step)
    K = len(path)
    approach = {"place": K - 2, "lift": 0}.get(kind, -1)
    scene.set_object_pose([float(v) for v in pose])
    statics = [hand.capsules(t, k) for k, t in static_fingers]
    scene.set_static(np.concatenate(statics) if statics else np.zeros((0, 2, 2)))
    g_op = se2.g_inv(se2.g(*(float(v) for v in pose)))
    min_obj, min_fin = math.inf, math.inf
    first_bad = -1
    retreat_bad = -1
    if kind == "lift":
        # the retreat interval (samples 0 .. n_r, n_r the retreat knot): the monotone rule on
        # the exact signed clearances; fcl cannot measure depth inside an overlap
        n_r = int(np.count_nonzero(seg == 0)) - 1
        c = link_clearances(hand, shape, finger, th[: n_r + 1], np.asarray(pose, float))
        retreat_bad = retreat_rule(c, margin)
        if retreat_bad == n_r:  # only the knot short of margin: the full check below says so
            retreat_bad = -1
    for n in range(len(th)):
        caps = hand.capsules(th[n], finger)
        in_approach = seg[n] == approach
        if in_approach and kind == "lift" and n < len(th) - 1 and seg[n + 1] == approach:
            # leaving a (possibly limited) contact: the retreat rule and the hand's
            # COLLISION_DETECT; the retreat knot itself is checked in full below
            ok = n != retreat_bad and not hand.collision_detect(th[n], finger, shape, pose)
            d_obj, d_fin = scene.clearance(caps)
            ok = ok and d_fin >= need
            min_fin = min(min_fin, d_fin)
            if not ok and first_bad < 0:
                first_bad = n
                if early_exit:
                    break
            continue
        if in_approach and kind == "place":
            l2 = caps[1].copy()
            l2[1] = l2[0] + (l2[1] - l2[0]) * (1.0 - ex / hand.len2)
            d1, f1 = scene.clearance(caps[:1])
            d2, f2 = scene.clearance(l2[None])
            tip_b = se2.transform(g_op, caps[1, 1])
            ok = (d1 >= need and d2 >= GJK_TOL and float(shape.omega(tip_b)) >= -1e-9
                  and min(f1, f2) >= need)
            d_obj, d_fin = min(d1, d2), min(f1, f2)
        else:
            d_obj, d_fin = scene.clearance(caps)
            ok = d_obj >= need and d_fin >= need
        min_obj = min(min_obj, d_obj)
        min_fin = min(min_fin, d_fin)
        if not ok and first_bad < 0:
            first_bad = n
            if early_exit:
                break
    return PathCheck(first_bad < 0, min_obj, min_fin, len(th), first_bad)
