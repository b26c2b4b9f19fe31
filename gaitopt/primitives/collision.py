"""Independent collision verification with python-fcl.

The optimizer of Finger Move works with smooth surrogates of the clearance (a conservative
implicit-function distance to the ellipse, point-to-segment distances to other fingers). Every
trajectory it returns is re-checked here with exact geometry and a different algorithm (GJK in
fcl):

* each link is an ``fcl.Capsule`` (radius = the hand's link radius) lying in the plane z = 0;
* the object is its true shape: an ``fcl.Ellipsoid(a, b, c)`` whose cross-section with the
  plane z = 0 is exactly the ellipse (fcl has no ellipse or elliptic-cylinder primitive). Every
  capsule lies in z = 0 and both shapes are symmetric about that plane, so the nearest points
  are in it and the distance is the planar one whatever ``c``; we take ``c = min(a, b)``
  because a long z axis (we tried ``20 max(a, b)``) made fcl's GJK misreport capsule distances
  by up to a millimetre for rotated objects;
* other fingers are capsules too (finger-finger clearance).

The check is a dense sampling of the joint path: consecutive knots are subdivided so that no
point of any link moves more than ``step`` (default a quarter of the link radius) between two
checked configurations, so a penetration deeper than ``step`` cannot slip between samples.

fcl's GJK over-reports capsule-ellipsoid distances (never under-reports), mostly by less than
:data:`GJK_TOL` but not always (see there), so a link-object verdict never rests on fcl alone:
:func:`certify_clearance` is the exact second check. It decides "capsule clears the object by
``need``" from the capsule's axis segment in the body frame, in two stages:

* a closed-form screen (:func:`clearance_lower_bound`): ``Omega`` minimized along the segment
  (:func:`gaitopt.primitives.limits.seg_omega_min`, a quadratic in the segment parameter) puts
  the segment outside the scaled ellipse ``rho E``, ``rho = sqrt(1 + Omega_min)``, and
  ``E + disc((rho - 1) min(a, b))`` lies inside ``rho E`` (support functions:
  ``h_E + delta <= rho h_E`` iff ``delta <= (rho - 1) min h_E``), so the segment is at least
  ``(rho - 1) min(a, b)`` from ``E``. Links this certifies cost a few array operations;
* the exact distance for the rest: :func:`gaitopt.core.hand.segment_min_signed_distance`
  (exact to rounding for an :class:`~gaitopt.core.shapes.Ellipse`; for other convex shapes
  sampling and golden section to ~1e-9 m, checked with :data:`GENERIC_TOL` added).

:class:`FclScene` works in the palm frame ``P``; :func:`certify_clearance` and
:func:`clearance_lower_bound` take segments in the object's body frame ``O``; metres throughout.
"""

from __future__ import annotations

from collections.abc import Sequence

import fcl
import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitopt.core.hand import segment_min_signed_distance
from gaitopt.core.shapes import ConvexShape, Ellipse
from gaitopt.errors import InputError
from gaitopt.primitives.limits import seg_omega_min

__all__ = ["GENERIC_TOL", "GJK_TOL", "SCREEN_SLACK", "FclScene", "capsule_transform",
           "certify_clearance", "clearance_lower_bound"]

Array = NDArray[np.float64]

#: fcl's GJK stops at a tolerance on curved shapes (python-fcl exposes no setting for it). Against
#: the exact distance (core's signed distance minimized along the axis) it never under-reported.
#: Measured over-reports below 1 mm: 3.2e-5 m in a hypothesis run of
#: tests/test_prim_collision.py (0.45 mm true clearance, a = .06, b = .078), and 3000 random
#: capsules per object with true clearance 0.1-1 mm gave at most 4.3e-5 (a = .06, b = .078),
#: 5.5e-5 (.065/.08125), 8.4e-5 (.08 circle), 8.9e-5 (.07/.077) m.
#: Every fcl clearance test adds this tolerance. It is not a bound: on larger or more elongated
#: objects fcl's over-report exceeds it (.05/.07: 1.4e-4 m; one .09-circle sample 1.6e-3 m; a
#: seeded search on the default hand of a .05/.07 ellipse found 1.08 mm reported for 0.28 mm,
#: tests/test_prim_verify_exact.py; random capsules gave 15.1 mm for 3.2 mm on the .07/.077
#: Table II object and 9.0 mm for 6.9 mm on .064/.081). GJK's misses are sporadic and local (the
#: 0.28 mm case is ~3e-5 rad wide in the link angle), so no fcl threshold is safe: the
#: link-object verdicts of :mod:`gaitopt.primitives.verify` also require
#: :func:`certify_clearance` at every sample.
GJK_TOL = 1e-4

#: Accuracy (m) added to the required clearance when the exact distance comes from sampling and
#: golden-section search (shapes other than :class:`~gaitopt.core.shapes.Ellipse`; ~1e-9 m).
GENERIC_TOL = 1e-8

#: Rounding slack (m) of the closed-form screen: it certifies a link only with this much to spare
#: (its terms are O(1e-1) m, rounded at ~1e-17 m), otherwise the exact distance decides.
SCREEN_SLACK = 1e-9


def _segments(seg: ArrayLike, source: str) -> Array:
    s = np.asarray(seg, dtype=float)
    if s.ndim < 2 or s.shape[-2:] != (2, 2):
        raise InputError("seg", s.shape, "must have shape (..., 2, 2): [start, end] x [x, y]",
                         source)
    if not np.all(np.isfinite(s)):
        raise InputError("seg", "non-finite", "segment coordinates must be finite", source)
    return s


def clearance_lower_bound(shape: Ellipse, seg: ArrayLike) -> Array:
    """Closed-form lower bound (m) on the distance from each segment to the ellipse ``shape``.

    ``seg`` (..., 2, 2): ``[start, end]`` points in the body frame ``O`` (m). Returns (...): m,
    ``(sqrt(1 + Omega_min) - 1) min(a, b)`` where the segment stays outside (``Omega_min > 0``,
    see the module docstring), ``-inf`` where it touches or enters the ellipse (no bound). Exact
    for a segment ending on the minor axis' tangent line, up to ``a/b`` times too small on the
    major axis.
    """
    s = _segments(seg, "clearance_lower_bound")
    p0, d = s[..., 0, :], s[..., 1, :] - s[..., 0, :]
    om = seg_omega_min(p0, d, shape.a, shape.b, 1.0)
    rho = np.sqrt(1.0 + np.maximum(om, 0.0))
    return np.asarray(np.where(om > 0.0, (rho - 1.0) * min(shape.a, shape.b), -np.inf))


def certify_clearance(shape: ConvexShape, seg: ArrayLike, radius: float,
                      need: ArrayLike) -> tuple[NDArray[np.bool_], Array]:
    """Exact test that capsules clear the object ``shape`` by ``need``.

    ``seg`` (K, 2, 2): the capsules' axis segments ``[start, end]`` in the body frame ``O`` (m);
    ``radius`` (m) their radius; ``need`` (m, scalar or (K,)) the required clearance (capsule
    surface to object boundary). Returns ``(ok (K,) bool, lower (K,) m)``: ``ok`` is true iff
    the exact clearance (axis-segment minimum signed distance minus ``radius``) is at least
    ``need`` (for non-ellipse shapes at least ``need + GENERIC_TOL``); ``lower`` is a lower
    bound on it, the exact value wherever the screen could not certify the capsule. A capsule
    overlapping the object has a negative clearance (its penetration depth, negated).
    """
    s = _segments(seg, "certify_clearance").reshape(-1, 2, 2)
    r = float(radius)
    if not (np.isfinite(r) and r >= 0.0):
        raise InputError("radius", radius, "must be a non-negative length in metres",
                         "certify_clearance")
    nd = np.broadcast_to(np.asarray(need, dtype=float), (len(s),))
    if not np.all(np.isfinite(nd)):
        raise InputError("need", need, "must be finite (m)", "certify_clearance")
    lower = np.full(len(s), -np.inf)
    todo = np.ones(len(s), dtype=bool)
    if isinstance(shape, Ellipse):
        lower = clearance_lower_bound(shape, s) - r
        todo = lower < nd + SCREEN_SLACK
        slack = 0.0
    else:
        slack = GENERIC_TOL
    if np.any(todo):
        # one batched call: the exact distance costs ~0.6 ms per call, ~5 us per segment
        lower[todo] = segment_min_signed_distance(shape, s[todo]) - r
    ok = np.where(todo, lower >= nd + slack, True)
    return ok, lower


def capsule_transform(p0: np.ndarray, p1: np.ndarray) -> fcl.Transform:
    """fcl transform placing a z-axis capsule centred at the origin onto the planar segment
    ``p0 -> p1`` (each (2,), palm frame, m) in the plane z = 0."""
    d = np.asarray(p1, float) - np.asarray(p0, float)
    n = float(np.hypot(d[0], d[1]))
    if n < 1e-12:
        rot = np.eye(3)
    else:
        cx, cy = d[0] / n, d[1] / n
        # columns: images of x, y, z; z (capsule axis) -> (cx, cy, 0)
        rot = np.array([[0.0, -cy, cx], [0.0, cx, cy], [-1.0, 0.0, 0.0]])
    mid = 0.5 * (np.asarray(p0, float) + np.asarray(p1, float))
    return fcl.Transform(rot, np.array([mid[0], mid[1], 0.0]))


class FclScene:
    """An fcl scene: one elliptical object and capsule links.

    ``a``, ``b``: ellipse semi-axes (body x, body y), m. ``radius``: capsule radius of every
    link, m. Objects are created once; queries only move them (``setTransform``).
    """

    def __init__(self, a: float, b: float, radius: float) -> None:
        for name, v in (("a", a), ("b", b)):
            if not (np.isfinite(v) and v > 0):
                raise InputError(name, v, "must be a positive finite length in metres",
                                 "FclScene")
        if not (np.isfinite(radius) and radius >= 0):
            raise InputError("radius", radius, "must be a non-negative length in metres",
                             "FclScene")
        self.a, self.b, self.radius = float(a), float(b), float(radius)
        c = min(a, b)
        self._obj = fcl.CollisionObject(fcl.Ellipsoid(self.a, self.b, c), fcl.Transform())
        self._caps: dict[float, fcl.CollisionObject] = {}
        self._static: list[fcl.CollisionObject] = []
        self._req = fcl.DistanceRequest()

    def _capsule(self, length: float, key: int) -> fcl.CollisionObject:
        # one cached capsule per (rounded length, slot); lengths of a finger's links are fixed
        k = round(length, 9) + key * 1e3
        obj = self._caps.get(k)
        if obj is None:
            obj = fcl.CollisionObject(fcl.Capsule(self.radius, max(length, 1e-9)),
                                      fcl.Transform())
            self._caps[k] = obj
        return obj

    def set_object_pose(self, pose: Sequence[float]) -> None:
        """Place the object at pose ``(x, y, phi)`` (palm frame, m, rad)."""
        x, y, phi = (float(v) for v in pose)
        c, s = np.cos(phi), np.sin(phi)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self._obj.setTransform(fcl.Transform(rot, np.array([x, y, 0.0])))

    def set_static(self, segments: np.ndarray) -> None:
        """Set the capsules of the fingers that do not move: ``segments`` (S, 2, 2), each row
        ``[start, end]`` in the palm frame, m."""
        segs = np.asarray(segments, float).reshape(-1, 2, 2)
        self._static = []
        for s in segs:
            length = float(np.linalg.norm(s[1] - s[0]))
            obj = fcl.CollisionObject(fcl.Capsule(self.radius, max(length, 1e-9)),
                                      capsule_transform(s[0], s[1]))
            self._static.append(obj)

    @property
    def n_static(self) -> int:
        """Number of static capsules (:meth:`set_static`)."""
        return len(self._static)

    def moving(self, slot: int, length: float, tf: fcl.Transform) -> fcl.CollisionObject:
        """The moving capsule of ``slot`` (the link index, as in :meth:`clearance`) with the
        given ``length`` (m), placed at ``tf`` (:func:`capsule_transform`)."""
        cap = self._capsule(float(length), slot)
        cap.setTransform(tf)
        return cap

    def dist_object(self, cap: fcl.CollisionObject) -> float:
        """fcl distance (m) of a placed capsule to the object."""
        return self._dist(cap, self._obj)

    def dist_static(self, cap: fcl.CollisionObject, j: int) -> float:
        """fcl distance (m) of a placed capsule to static capsule ``j``."""
        return self._dist(cap, self._static[j])

    def _dist(self, o1: fcl.CollisionObject, o2: fcl.CollisionObject) -> float:
        res = fcl.DistanceResult()
        return float(fcl.distance(o1, o2, self._req, res))

    def clearance(self, segments: np.ndarray) -> tuple[float, float]:
        """Smallest fcl distance of the capsules ``segments`` (L, 2, 2) (palm frame, m) to the
        object and to the static capsules; negative or zero means contact (fcl reports a
        non-positive distance for overlapping shapes). Returns ``(d_object, d_fingers)``, m
        (``inf`` when there are no static capsules)."""
        segs = np.asarray(segments, float).reshape(-1, 2, 2)
        d_obj, d_fin = np.inf, np.inf
        for k, s in enumerate(segs):
            length = float(np.linalg.norm(s[1] - s[0]))
            cap = self._capsule(length, k)
            cap.setTransform(capsule_transform(s[0], s[1]))
            d_obj = min(d_obj, self._dist(cap, self._obj))
            for st in self._static:
                d_fin = min(d_fin, self._dist(cap, st))
        return d_obj, d_fin

    def path_clearance(self, seg_path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clearances along a sampled path: ``seg_path`` (N, L, 2, 2) -> two (N,) arrays of the
        distance to the object and to the static fingers, m."""
        sp = np.asarray(seg_path, float)
        n = sp.shape[0]
        d_obj = np.empty(n)
        d_fin = np.empty(n)
        for k in range(n):
            d_obj[k], d_fin[k] = self.clearance(sp[k])
        return d_obj, d_fin
