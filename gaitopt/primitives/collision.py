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

All coordinates are in the palm frame ``P``, metres.
"""

from __future__ import annotations

from collections.abc import Sequence

import fcl
import numpy as np

from gaitopt.errors import InputError

__all__ = ["GJK_TOL", "FclScene", "capsule_transform"]

#: fcl's GJK stops at a tolerance on curved shapes (python-fcl exposes no setting for it). Against
#: the exact distance (core's signed distance minimized along the axis) it never under-reported.
#: Session 1 measured over-reports below 1 mm of at most 2.4e-6 m on 3000 capsules; a hypothesis
#: run of tests/test_prim_collision.py later found 3.2e-5 m (0.45 mm true clearance, a = .06,
#: b = .078), and 3000 random capsules per object with true clearance 0.1-1 mm gave at most
#: 4.3e-5 (a = .06, b = .078), 5.5e-5 (.065/.08125), 8.4e-5 (.08 circle), 8.9e-5 (.07/.077) m.
#: Every clearance test adds this tolerance. Open: on larger or more elongated objects (.05/.07:
#: 1.4e-4 m; one .09-circle sample 1.6e-3 m) fcl's over-report exceeds it; the exact core
#: distance as a second check is the fix.
GJK_TOL = 1e-4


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
