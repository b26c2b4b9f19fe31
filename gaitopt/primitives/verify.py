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
  the link axes never enter the object), the hand's COLLISION_DETECT must stay false once it
  is false (a measured start may sit just past the limit), and the
  retreat knot at the end of the interval must clear with ``margin`` in full (fcl).

Everywhere else every capsule must clear the object by ``margin``, and on the whole path the
finger must clear the other fingers by ``margin`` (fcl distances are compared with ``margin +
GJK_TOL``, see :data:`gaitopt.primitives.collision.GJK_TOL`).

Exact second check. fcl's GJK sometimes over-reports a capsule-object distance by far more than
``GJK_TOL`` (1.08 mm for 0.28 mm, see ``GJK_TOL``), so every link-object test that fcl passes
must also pass :func:`gaitopt.primitives.collision.certify_clearance` (exact segment-ellipse
distance behind a closed-form screen) at the same sample: capsules clear by ``margin``, the
shortened link 2 of the place approach by ``0`` (the retreat samples of a lift are decided by
the exact retreat rule already). It is evaluated for all samples in one batch, before the fcl
loop, so no sample is skipped. Hence a path is accepted only if the *exact* clearance of every
checked configuration is at least the margin; fcl stays the independent check that
the exact geometry and the frames agree (and the finger-finger check, where fcl's
capsule-capsule distance is exact to ~1e-6 m). The reported minima remain fcl's.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import fcl
import numpy as np

from gaitopt.core import se2
from gaitopt.core.hand import Hand
from gaitopt.core.shapes import Ellipse
from gaitopt.primitives.collision import GJK_TOL, FclScene, certify_clearance
from gaitopt.primitives.retreat import link_clearances, retreat_rule

__all__ = ["PathCheck", "densify", "verify_path", "verify_path_dense"]


@dataclass(frozen=True)
class PathCheck:
    """Result of :func:`verify_path`: ``ok``; ``min_object`` / ``min_fingers`` smallest fcl
    distances (m; the excluded tip region not counted); ``samples`` checked configurations;
    ``first_bad`` index of the first failing sample (-1 if none), by fcl or by the exact check
    (so ``ok`` may be false with ``min_object`` above the margin: fcl over-reported)."""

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


def _exact_object_ok(hand: Hand, shape: Ellipse, finger: int, theta: np.ndarray,
                    pose: np.ndarray, margin: float, approach: np.ndarray,
                    skip: np.ndarray, tip_exclusion: float) -> np.ndarray:
    """The exact second check of the link-object tests at the samples ``theta`` (N, 2) rad of
    ``finger``, the object at ``pose`` (x, y, phi) (m, rad): (N,) bool, true where every tested
    capsule's exact clearance passes. Samples with ``approach`` (N,) bool test link 1 against
    ``margin`` (m) and link 2 shortened by ``tip_exclusion`` (m) at the tip against 0 (as the
    place approach's fcl test); ``skip`` (N,) bool samples test nothing (true); all others test
    both links against ``margin``."""
    th = np.asarray(theta, float).reshape(-1, 2)
    n = len(th)
    base = np.broadcast_to(hand.bases[finger, :2, 2], (n, 2))
    e = hand.elbow(th, finger).reshape(-1, 2)
    f = hand.fk(th, finger).reshape(-1, 2)
    # link 2 shortened at the tip where the tip contact is excluded
    cut = np.where(approach, 1.0 - tip_exclusion / hand.len2, 1.0)[:, None]
    segs = np.stack([np.stack([base, e], 1), np.stack([e, e + cut * (f - e)], 1)], 1)
    need = np.stack([np.full(n, float(margin)), np.where(approach, 0.0, float(margin))], 1)
    test = ~np.asarray(skip, bool)
    ok = np.ones((n, 2), dtype=bool)
    if np.any(test):
        g_op = se2.g_inv(se2.g(*(float(v) for v in pose)))
        body = se2.transform(g_op, segs[test].reshape(-1, 2)).reshape(-1, 2, 2)
        ok_t, _ = certify_clearance(shape, body, hand.link_radius, need[test].reshape(-1))
        ok[test] = ok_t.reshape(-1, 2)
    return np.asarray(ok.all(axis=1))


def verify_path_dense(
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
    ``samples`` counts the configurations of the dense sampling.

    This is the reference implementation: every sample, every capsule pair through fcl.
    :func:`verify_path` returns the same :class:`PathCheck` with far fewer fcl queries."""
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
    cd_seen: list[bool] = []
    if kind == "lift":
        # the retreat interval (samples 0 .. n_r, n_r the retreat knot): the monotone rule on
        # the exact signed clearances; fcl cannot measure depth inside an overlap
        n_r = int(np.count_nonzero(seg == 0)) - 1
        c = link_clearances(hand, shape, finger, th[: n_r + 1], np.asarray(pose, float))
        retreat_bad = retreat_rule(c, margin)
        if retreat_bad == n_r:  # only the knot short of margin: the full check below says so
            retreat_bad = -1
    # the exact second check of every link-object test below (fcl may over-report)
    idx = np.arange(len(th))
    in_retreat = (seg == approach) & (kind == "lift") & (idx < len(th) - 1)
    in_retreat &= np.concatenate([seg[1:] == approach, [False]])
    exact_ok = _exact_object_ok(hand, shape, finger, th, np.asarray(pose, float), margin,
                               (seg == approach) & (kind == "place"), in_retreat, ex)
    for n in range(len(th)):
        caps = hand.capsules(th[n], finger)
        in_approach = seg[n] == approach
        if in_approach and kind == "lift" and n < len(th) - 1 and seg[n + 1] == approach:
            # leaving a (possibly limited) contact: the retreat rule and the hand's
            # COLLISION_DETECT; the retreat knot itself is checked in full below
            ok = n != retreat_bad and not _cd_after_clear(hand, shape, finger, th, pose, n,
                                                            cd_seen)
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
                  and min(f1, f2) >= need and bool(exact_ok[n]))
            d_obj, d_fin = min(d1, d2), min(f1, f2)
        else:
            d_obj, d_fin = scene.clearance(caps)
            ok = d_obj >= need and d_fin >= need and bool(exact_ok[n])
        min_obj = min(min_obj, d_obj)
        min_fin = min(min_fin, d_fin)
        if not ok and first_bad < 0:
            first_bad = n
            if early_exit:
                break
    return PathCheck(first_bad < 0, min_obj, min_fin, len(th), first_bad)


def _cd_after_clear(hand: Hand, shape: Ellipse, finger: int, th: np.ndarray, pose: np.ndarray,
                    n: int, seen: list[bool]) -> bool:
    """Whether retreat sample ``n`` (of the configurations ``th`` (N, 2) rad, visited in
    order) breaks the retreat's COLLISION_DETECT rule: the limit, once clear, stays clear.
    A lift starts from the measured contact, which a physical plant can leave a fraction of
    a millimetre past the model's limit (the early declaration notwithstanding); there the
    retreat rule alone (no overlap deeper than the start's) governs until the limit clears.
    ``seen`` keeps whether an earlier sample was clear (one list per path)."""
    cd = bool(hand.collision_detect(th[n], finger, shape, pose))
    if not cd:
        seen.append(True)
        return False
    return bool(seen)


#: fcl usually over-reports distances by less than ``GJK_TOL`` below 1 mm, 4e-5 m at 1-3 mm and
#: ~13 % farther; the skipping bound assumes 20 %. These are typical values, not bounds (GJK's
#: sporadic misses reach 1.08 mm for 0.28 mm, 9.0 mm for 6.9 mm, see
#: :data:`gaitopt.primitives.collision.GJK_TOL`): the skipping only decides which fcl queries are
#: made, the link-object verdict's safety rests on the exact check, which skips no sample
FCL_OVER_REPORT = 0.2


def fcl_lower_bound(d: float) -> float:
    """A lower bound (m) on the true distance behind an fcl distance ``d`` (m):
    ``d / (1 + FCL_OVER_REPORT) - GJK_TOL``, below all of fcl's measured over-reporting."""
    return d / (1.0 + FCL_OVER_REPORT) - GJK_TOL if d > 0 else d - GJK_TOL


def _placements(hand: Hand, finger: int,
                th: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """fcl placements of both links of ``finger`` at the configurations ``th`` (N, 2) rad:
    rotations (N, 2, 3, 3), translations (N, 2, 3) (m) and lengths (N, 2) (m), the values
    :func:`gaitopt.primitives.collision.capsule_transform` gives for :meth:`Hand.capsules`,
    computed for all samples at once with the same floating-point operations (a stacked
    ``matmul`` runs the per-row kernel of the single-configuration ``se2.transform``; a plain
    2-D ``matmul`` would not, and fcl's GJK is sensitive to the last bit)."""
    g = hand.bases[finger]
    RT = g[:2, :2].T
    e = (hand.elbow_base(th)[:, None, :] @ RT)[:, 0] + g[:2, 2]
    f = (hand.fk_base(th)[:, None, :] @ RT)[:, 0] + g[:2, 2]
    base = np.broadcast_to(g[:2, 2], e.shape)
    p0 = np.stack([base, e], axis=1)  # (N, 2 links, 2)
    p1 = np.stack([e, f], axis=1)
    d = p1 - p0
    n = np.hypot(d[..., 0], d[..., 1])
    ok = n >= 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        cx = np.where(ok, d[..., 0] / n, 1.0)
        cy = np.where(ok, d[..., 1] / n, 0.0)
    rot = np.zeros((*n.shape, 3, 3))
    rot[..., 0, 1], rot[..., 0, 2] = -cy, cx
    rot[..., 1, 1], rot[..., 1, 2] = cx, cy
    rot[..., 2, 0] = -1.0
    rot[~ok] = np.eye(3)
    mid = 0.5 * (p0 + p1)
    trans = np.concatenate([mid, np.zeros((*n.shape, 1))], axis=-1)
    return rot, trans, np.linalg.norm(d, axis=-1)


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
    exact_minima: bool = True,
) -> PathCheck:
    """:func:`verify_path_dense` (same arguments, same :class:`PathCheck`: verdict, minima,
    ``samples``, ``first_bad``) with fcl queried only where its answer can matter.

    Skipping rule, per *channel* (one link of the moving finger against the object, or
    against one static capsule): a channel last measured by fcl at sample ``n'`` with distance
    ``D`` is at sample ``n`` at least ``LB = fcl_lower_bound(D) - disp_l(n', n)`` away
    (:func:`fcl_lower_bound` undoes fcl's over-reporting, ``GJK_TOL`` near, ~13 % far), where
    ``disp_l`` sums the joint steps' displacement bound of the link's points (link 1:
    ``|d theta_1| len1``; link 2: ``|d theta_1| (len1 + len2) + |d theta_2| len2``, the bound
    :func:`densify` samples by), since a distance is 1-Lipschitz in the points and fcl never
    under-reports. fcl at ``n`` would report at least
    ``LB``, so the channel skips sample ``n`` when ``LB >= margin + GJK_TOL`` (the verdict
    there is "clear", as fcl's would be) *and* ``LB`` exceeds the smallest distance measured so
    far in the channel's group (object / fingers), so the reported minima are the dense ones
    (minima only decrease). The samples that are measured are placed exactly as the dense check
    places them (same arithmetic; fcl's GJK answer can move by ~1e-6 m under 1e-18 m input
    changes), and the samples of the approach segment (the place approach, the lift retreat)
    are checked exactly as in the dense version. The exact second check (module docstring) is
    the dense version's, at every sample; a sample it rejects is never skipped.

    ``exact_minima`` False drops the second skipping condition: the verdict, ``first_bad`` and
    ``samples`` are still the dense ones, the minima are those of the samples fcl measured
    (never below the dense minima, and at least ``margin`` on a passing path). Finger Move
    uses it: it acts on the verdict only, and the condition costs most of the fcl queries
    (proving that no other sample comes closer than the smallest distance measured needs most
    samples measured; on Table II row 1's gait, 140,836 queries with it, 2,661 without)."""
    r = hand.link_radius
    step = 0.25 * r if step is None else step
    need = margin + GJK_TOL
    ex = 2.0 * r if tip_exclusion is None else tip_exclusion
    th, seg = densify(path, hand, step)
    N = len(th)
    K = len(path)
    approach = {"place": K - 2, "lift": 0}.get(kind, -1)
    scene.set_object_pose([float(v) for v in pose])
    statics = [hand.capsules(t, k) for k, t in static_fingers]
    scene.set_static(np.concatenate(statics) if statics else np.zeros((0, 2, 2)))
    n_st = scene.n_static
    g_op = se2.g_inv(se2.g(*(float(v) for v in pose)))
    dth = np.abs(np.diff(th, axis=0))
    cum_l = [np.concatenate([[0.0], np.cumsum(dth[:, 0] * hand.len1)]).tolist(),
             np.concatenate([[0.0], np.cumsum(dth[:, 0] * (hand.len1 + hand.len2)
                                              + dth[:, 1] * hand.len2)]).tolist()]
    rot, trans, lengths = _placements(hand, finger, th)
    placed: dict[tuple[int, int], fcl.Transform] = {}

    def placement(n: int, link: int) -> fcl.Transform:
        """The fcl placement of ``link`` at sample ``n`` (as :meth:`FclScene.clearance`)."""
        tf = placed.get((n, link))
        if tf is None:
            tf = placed[(n, link)] = fcl.Transform(rot[n, link], trans[n, link])
        return tf

    n_tg = 1 + n_st  # channel ch: link ch // n_tg, target ch % n_tg (0: object, j: static j-1)
    n_ch = 2 * n_tg
    nxt = [0] * n_ch  # the first sample at which each channel is due
    min_obj, min_fin = math.inf, math.inf
    first_bad = -1
    retreat_bad = -1
    cd_seen: list[bool] = []
    special = np.zeros(N, dtype=bool)  # samples checked as in the dense version
    if kind == "lift":
        n_r = int(np.count_nonzero(seg == 0)) - 1
        special[:n_r] = True
        c = link_clearances(hand, shape, finger, th[: n_r + 1], np.asarray(pose, float))
        retreat_bad = retreat_rule(c, margin)
        if retreat_bad == n_r:
            retreat_bad = -1
    elif kind == "place":
        special[seg == approach] = True
    spec_idx = np.nonzero(special)[0].tolist()
    # the exact second check, for all samples at once (the same as the dense version's); the
    # samples it rejects are visited whatever fcl's skipping says
    retreat = special if kind == "lift" else np.zeros(N, dtype=bool)
    exact_ok = _exact_object_ok(hand, shape, finger, th, np.asarray(pose, float), margin,
                               special & (kind == "place"), retreat, ex)
    bad_idx = np.nonzero(~exact_ok)[0].tolist()

    def measure(n: int, ch: int) -> float:
        """fcl distance of channel ``ch`` at sample ``n``; schedules when it is next due."""
        link, tgt = divmod(ch, n_tg)
        obj = scene.moving(link, lengths[n, link], placement(n, link))
        d = scene.dist_object(obj) if tgt == 0 else scene.dist_static(obj, tgt - 1)
        # skip m while LB(m) = lower(d) - (cum[m] - cum[n]) >= need and > the group
        # minimum (the minimum before n is used: it is no smaller than any later one)
        cum = cum_l[link]
        budget = fcl_lower_bound(d) + cum[n]
        m = bisect.bisect_right(cum, budget - need)
        group_min = min_obj if tgt == 0 else min_fin
        if not exact_minima:
            pass  # the verdict alone: skip wherever the bound proves the sample clear
        elif group_min < math.inf:
            m = min(m, bisect.bisect_left(cum, budget - group_min))
        else:
            m = n + 1
        nxt[ch] = max(n + 1, m)
        return d

    n = 0
    while n < N:
        if not special[n]:
            due = [ch for ch in range(n_ch) if nxt[ch] <= n]
            if not due and exact_ok[n]:
                # every channel provably clear here: jump to the next due, special or
                # exactly-rejected sample
                k = bisect.bisect_left(spec_idx, n)
                j = bisect.bisect_left(bad_idx, n)
                n = min(min(nxt), spec_idx[k] if k < len(spec_idx) else N,
                        bad_idx[j] if j < len(bad_idx) else N)
                continue
            d_obj = min((measure(n, ch) for ch in due if ch % n_tg == 0), default=math.inf)
            d_fin = min((measure(n, ch) for ch in due if ch % n_tg), default=math.inf)
            ok = d_obj >= need and d_fin >= need and bool(exact_ok[n])
        elif kind == "lift":
            # leaving a (possibly limited) contact: the retreat rule, the hand's
            # COLLISION_DETECT and the other fingers (the retreat knot is checked in full)
            ok = n != retreat_bad and not _cd_after_clear(hand, shape, finger, th, pose, n,
                                                            cd_seen)
            d_obj = math.inf
            d_fin = min((measure(n, ch) for ch in range(n_ch) if ch % n_tg and nxt[ch] <= n),
                        default=math.inf)
            ok = ok and d_fin >= need
        else:
            cp = hand.capsules(th[n], finger)
            l2 = cp[1].copy()
            l2[1] = l2[0] + (l2[1] - l2[0]) * (1.0 - ex / hand.len2)
            d1, f1 = scene.clearance(cp[:1])
            d2, f2 = scene.clearance(l2[None])
            tip_b = se2.transform(g_op, cp[1, 1])
            ok = (d1 >= need and d2 >= GJK_TOL and float(shape.omega(tip_b)) >= -1e-9
                  and min(f1, f2) >= need and bool(exact_ok[n]))
            d_obj, d_fin = min(d1, d2), min(f1, f2)
        min_obj = min(min_obj, d_obj)
        min_fin = min(min_fin, d_fin)
        if not ok and first_bad < 0:
            first_bad = n
            if early_exit:
                break
        n += 1
    return PathCheck(first_bad < 0, min_obj, min_fin, N, first_bad)
