"""The hand: M two-link planar fingers on fixed bases (paper Section II, Algorithm 1).

Conventions:

* Finger ``i`` has base frame ``S_i`` with pose ``g_ps_i`` (3, 3) in the palm frame ``P``.
  Joint 1 sits at the origin of ``S_i``, joint 2 (the elbow) at ``len1`` along the first link.
  ``theta_i = [theta_1, theta_2]`` (rad); ``theta_1`` is measured from the x-axis of ``S_i``,
  ``theta_2`` relative to link 1 (``theta_2 = 0``: straight finger, a kinematic singularity).
* Fingertip in ``S_i``: ``f = len1 (c1, s1) + len2 (c12, s12)``. Elbow branch ``+1`` means
  ``theta_2 > 0``, ``-1`` means ``theta_2 < 0``.
* ``jacobian_spatial`` is the paper's ``J^s_{s f_i}`` (3, 2): the spatial twist of the fingertip
  frame relative to ``S_i``, expressed in ``S_i``, per unit joint rate. Column 1 is the twist of
  the revolute joint at the origin, ``[0, 0, 1]``; column 2 that of the elbow ``q``,
  ``[q_y, -q_x, 1]``. The velocity of the fingertip point is ``v + omega x f``.
* Links are segments (base -> elbow, elbow -> tip) with a capsule radius ``link_radius``
  (metres; fcl and pybullet use it). COLLISION_DETECT looks only at the segments.

WS_LIMIT (Algorithm 1): the paper declares a limit when ``|theta_2| < theta_preset`` (the finger
approaches the straight-finger singularity, where the 2x2 positional Jacobian, with determinant
``len1 len2 sin(theta_2)``, loses rank). Default ``theta_preset = 15 deg``: there the
manipulability ``len1 len2 |sin theta_2|`` is still 26 % of its maximum, so eq. (4) stays well
conditioned up to the limit, while the reach lost is only 0.2 mm (29.77 mm instead of 30 mm).
We add the symmetric fold-back limit ``|theta_2| > theta2_max`` (default 170 deg, reach
10.3 mm), where link 2 folds onto link 1 (they would collide with a real finger thickness).

COLLISION_DETECT (Algorithm 1): the links are discretized into points and a collision is
declared if any point is strictly inside the object. Because a fingertip in contact lies *on*
the boundary (up to integration error), "strictly inside" means a signed distance below
``-tol`` (default ``tol = 1e-6 m``, the accuracy our eq. (4) integration keeps): the test is
against the object shrunk by ``tol``, which never fires for a fingertip in contact but fires for
any real penetration deeper than 1 micrometre. ``link_clearance`` gives the exact minimum
signed distance of each link segment to the object (the signed distance of a convex set is a
convex function along the segment; for an ellipse its minimizer is one of a few candidate points
in closed form, :func:`segment_min_signed_distance`), for margin constraints.

Base placement (``default_hand``), the one design choice the paper leaves open: bases evenly
spaced (120 deg for M = 3, finger 0 at polar angle ``psi_0 = 90 deg``) on a circle of radius
``R`` about the object centre, each ``S_i`` x-axis pointing at the centre. The object turns
about its centre, so its boundary sweeps the disc of radius ``r_max = max(a, b)``; a finger must
also reach the boundary in its own direction whatever the orientation, i.e. at distance up to
``R - r_min``. So ``R`` must lie in the window ``[r_max + c, r_min + rho]`` with ``c =
link_radius + 1 mm`` (base joint clear of the swept disc, capsule included) and ``rho`` the
reach at ``theta_2 = 30 deg`` (29.09 mm; a margin of 15 deg above WS_LIMIT). We take the middle
of the window. For Table II (a in .06-.08 m, b = 1.0a-1.3a) the widest gap ``b - a`` is
0.024 m < ``rho - c`` = 26.1 mm, so the window is never empty (for a = .08, b = 1.3a:
R = b + 4.05 mm, contact at r_min needs reach 28.05 mm, theta_2 = 44 deg); a circle of radius a
gets R = a + 16.0 mm. An object whose window is empty raises ``InputError`` (the hand cannot
reach it). With this placement every Table II row, at its lowest friction angle, has a
holdable FC grasp at every orientation (tests/test_core_feasible.py; the smallest angular FC
margin over orientations is 5.0 deg, for a = .08, b = a, mu = 20 deg). Over the whole box
a in .06-.08, b = 1.0a-1.3a, every object with mu >= 25 deg is held (margin >= 0.8 deg), but
at mu = 20 deg the objects with b = 1.3a (and a = .08, b = 1.2a) have orientations without a
holdable FC pair; for a >= .07, b = 1.3a no base radius of this family helps: three evenly
spaced 3-cm fingers cannot reach contacts far enough apart (the paper also fails at 20-25 deg).

COLLISION_DETECT samples points (2 mm apart on link 1, 1 mm on link 2 by default), so a
penetration shallower than the sampling can slip between points; ``link_clearance`` is exact.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitopt.core import se2
from gaitopt.core.shapes import ConvexShape, Ellipse, check_positive
from gaitopt.errors import InputError

__all__ = [
    "DEFAULT_LEN1",
    "DEFAULT_LEN2",
    "DEFAULT_LINK_RADIUS",
    "DEFAULT_THETA2_MAX",
    "DEFAULT_THETA_PRESET",
    "Hand",
    "base_radius_window",
    "default_hand",
]

Array = NDArray[np.float64]

DEFAULT_LEN1 = 0.02  #: link 1 length (m), paper Section VI
DEFAULT_LEN2 = 0.01  #: link 2 length (m), paper Section VI
DEFAULT_THETA_PRESET = math.radians(15.0)  #: WS_LIMIT threshold on |theta_2| (rad)
DEFAULT_THETA2_MAX = math.radians(170.0)  #: fold-back limit on |theta_2| (rad)
DEFAULT_LINK_RADIUS = 0.002  #: capsule radius of the links (m)
BASE_GAP = 0.001  #: extra clearance (m) between the swept disc and a base capsule
REACH_MARGIN_THETA2 = math.radians(30.0)  #: reach used for the inner window edge (rad)


def _pose_matrix(pose: ArrayLike) -> Array:
    p = np.asarray(pose, dtype=float)
    if p.shape == (3, 3):
        return p
    if p.shape != (3,):
        raise InputError("pose", pose, "must be (x, y, phi) or a (3, 3) transform", "hand")
    return se2.g(float(p[0]), float(p[1]), float(p[2]))


def _finite_theta_i(theta_i: ArrayLike, source: str) -> Array:
    """``theta_i`` as a finite (2,) array (rad), else :class:`InputError`: a NaN joint angle
    would make WS_LIMIT and COLLISION_DETECT silently report "no limit"."""
    th = np.asarray(theta_i, dtype=float)
    if th.shape != (2,) or not np.all(np.isfinite(th)):
        raise InputError("theta_i", np.asarray(theta_i).tolist(),
                         "must be two finite joint angles (rad)", source)
    return th


class Hand:
    """M two-link planar fingers with fixed bases ``g_ps_i``.

    Parameters: ``bases`` (M, 3, 3) transforms ``g_ps_i`` of the finger base frames in the palm
    frame; ``len1``, ``len2`` link lengths (m); ``theta_preset`` WS_LIMIT threshold on
    ``|theta_2|`` (rad); ``theta2_max`` fold-back limit on ``|theta_2|`` (rad);
    ``link_radius`` capsule radius (m). Bad values raise :class:`InputError`.
    """

    def __init__(
        self,
        bases: ArrayLike,
        len1: float = DEFAULT_LEN1,
        len2: float = DEFAULT_LEN2,
        theta_preset: float = DEFAULT_THETA_PRESET,
        theta2_max: float = DEFAULT_THETA2_MAX,
        link_radius: float = DEFAULT_LINK_RADIUS,
    ) -> None:
        b = np.asarray(bases, dtype=float)
        if b.ndim != 3 or b.shape[1:] != (3, 3) or b.shape[0] < 1:
            raise InputError("bases", b.shape, "must have shape (M, 3, 3), M >= 1", "Hand")
        if not np.all(np.isfinite(b)):
            raise InputError("bases", "non-finite", "must be finite", "Hand")
        self.bases: Array = b.copy()
        self.len1 = check_positive("len1", len1, "Hand")
        self.len2 = check_positive("len2", len2, "Hand")
        tp = float(theta_preset)
        if not (math.isfinite(tp) and 0.0 <= tp < math.pi):
            raise InputError("theta_preset", theta_preset, "must be in [0, pi) rad", "Hand")
        t2 = float(theta2_max)
        if not (math.isfinite(t2) and tp < t2 <= math.pi):
            raise InputError("theta2_max", theta2_max, "must be in (theta_preset, pi]", "Hand")
        self.theta_preset = tp
        self.theta2_max = t2
        lr = float(link_radius)
        if not (math.isfinite(lr) and lr >= 0.0):
            raise InputError("link_radius", link_radius, "must be finite and >= 0", "Hand")
        self.link_radius = lr
        self._base_inv = np.stack([se2.g_inv(m) for m in self.bases])

    def __repr__(self) -> str:
        return f"Hand(M={self.M}, len1={self.len1}, len2={self.len2})"

    # ------------------------------------------------------------------ basics
    @property
    def M(self) -> int:
        """Number of fingers."""
        return int(self.bases.shape[0])

    @property
    def base_positions(self) -> Array:
        """Origins of the base frames ``S_i`` in P, (M, 2) (m)."""
        return self.bases[:, :2, 2].copy()

    @property
    def reach_min(self) -> float:
        """``|len1 - len2|`` (m): the closest a fingertip gets to its base (theta_2 = pi)."""
        return abs(self.len1 - self.len2)

    @property
    def reach_max(self) -> float:
        """``len1 + len2`` (m): the farthest a fingertip gets (straight finger)."""
        return self.len1 + self.len2

    def g_ps(self, i: int) -> Array:
        """Pose (3, 3) of base frame ``S_i`` in P."""
        return self.bases[self._check_i(i)].copy()

    def _check_i(self, i: int) -> int:
        ii = int(i)
        if not 0 <= ii < self.M:
            raise InputError("i", i, f"finger index must be in 0..{self.M - 1}", "Hand")
        return ii

    # ------------------------------------------------------------------ kinematics
    def fk_base(self, theta_i: ArrayLike) -> Array:
        """Fingertip in the base frame ``S_i``, (..., 2) (m), for ``theta_i`` (..., 2) (rad)."""
        th = np.asarray(theta_i, dtype=float)
        t1, t12 = th[..., 0], th[..., 0] + th[..., 1]
        return np.stack(
            [
                self.len1 * np.cos(t1) + self.len2 * np.cos(t12),
                self.len1 * np.sin(t1) + self.len2 * np.sin(t12),
            ],
            axis=-1,
        )

    def elbow_base(self, theta_i: ArrayLike) -> Array:
        """Elbow (joint 2) in ``S_i``, (..., 2) (m)."""
        th = np.asarray(theta_i, dtype=float)
        return np.stack(
            [self.len1 * np.cos(th[..., 0]), self.len1 * np.sin(th[..., 0])], axis=-1
        )

    def fk(self, theta_i: ArrayLike, i: int) -> Array:
        """Fingertip of finger ``i`` in the palm frame P, (..., 2) (m); ``theta_i`` (..., 2)."""
        return se2.transform(self.bases[self._check_i(i)], self.fk_base(theta_i))

    def elbow(self, theta_i: ArrayLike, i: int) -> Array:
        """Elbow of finger ``i`` in P, (..., 2) (m)."""
        return se2.transform(self.bases[self._check_i(i)], self.elbow_base(theta_i))

    def g_sf(self, theta_i: ArrayLike) -> Array:
        """Pose (3, 3) of the fingertip frame (origin at the tip, x along link 2) in ``S_i``."""
        th = np.asarray(theta_i, dtype=float)
        f = self.fk_base(th)
        return se2.g(float(f[0]), float(f[1]), float(th[0] + th[1]))

    def jacobian_spatial(self, theta_i: ArrayLike, i: int | None = None) -> Array:
        """Spatial Jacobian ``J^s_{s f_i}`` (3, 2) in ``S_i`` (rows vx, vy, omega; per rad/s).

        ``i`` is accepted for symmetry with the other methods; the Jacobian in ``S_i`` does not
        depend on the base placement.
        """
        if i is not None:
            self._check_i(i)
        th = np.asarray(theta_i, dtype=float)
        q = self.elbow_base(th)
        return np.array([[0.0, q[1]], [0.0, -q[0]], [1.0, 1.0]])

    def jacobian_point(self, theta_i: ArrayLike, i: int | None = None) -> Array:
        """Fingertip point Jacobian (2, 2) ``d f / d theta`` in ``S_i`` (m/rad).

        Rotate with ``g_ps_i`` for the palm frame: ``R_ps @ jacobian_point``.
        """
        if i is not None:
            self._check_i(i)
        th = np.asarray(theta_i, dtype=float)
        t1, t12 = th[0], th[0] + th[1]
        return np.array(
            [
                [-self.len1 * np.sin(t1) - self.len2 * np.sin(t12), -self.len2 * np.sin(t12)],
                [self.len1 * np.cos(t1) + self.len2 * np.cos(t12), self.len2 * np.cos(t12)],
            ]
        )

    def jacobian_point_palm(self, theta_i: ArrayLike, i: int) -> Array:
        """Fingertip point Jacobian (2, 2) in the palm frame P (m/rad)."""
        ii = self._check_i(i)
        return self.bases[ii, :2, :2] @ self.jacobian_point(theta_i)

    def ik(self, p: ArrayLike, i: int, elbow: int = 1) -> Array | None:
        """Closed-form inverse kinematics: joint angles (2,) (rad) putting the tip of finger
        ``i`` at ``p`` (2,) in P (m), on the elbow branch ``elbow`` (+1: ``theta_2 >= 0``,
        -1: ``theta_2 <= 0``). ``theta_1`` is wrapped to (-pi, pi]. Returns ``None`` if ``p`` is
        out of reach (farther than ``len1 + len2`` or closer than ``|len1 - len2|``).
        """
        if elbow not in (1, -1):
            raise InputError("elbow", elbow, "must be +1 or -1", "Hand.ik")
        ii = self._check_i(i)
        pp = np.asarray(p, dtype=float)
        if pp.shape != (2,) or not np.all(np.isfinite(pp)):
            raise InputError("p", p, "must be a finite point (2,)", "Hand.ik")
        ps = se2.transform(self._base_inv[ii], pp)
        r2 = float(ps @ ps)
        c2 = (r2 - self.len1**2 - self.len2**2) / (2.0 * self.len1 * self.len2)
        if c2 > 1.0 + 1e-12 or c2 < -1.0 - 1e-12:
            return None
        c2 = min(1.0, max(-1.0, c2))
        t2 = elbow * math.acos(c2)
        t1 = math.atan2(ps[1], ps[0]) - math.atan2(
            self.len2 * math.sin(t2), self.len1 + self.len2 * math.cos(t2)
        )
        t1 = math.atan2(math.sin(t1), math.cos(t1))
        return np.array([t1, t2])

    def reachable(self, p: ArrayLike, i: int) -> bool:
        """True if the point ``p`` (2,) in P (m) is within the annulus of finger ``i``."""
        ii = self._check_i(i)
        ps = se2.transform(self._base_inv[ii], np.asarray(p, dtype=float))
        r = float(np.hypot(ps[0], ps[1]))
        return self.reach_min - 1e-12 <= r <= self.reach_max + 1e-12

    # ------------------------------------------------------------------ limits
    def ws_limit(self, theta_i: ArrayLike) -> bool:
        """WS_LIMIT: True if ``|theta_2| < theta_preset`` (near the straight singularity) or
        ``|theta_2| > theta2_max`` (folded back). ``theta_i`` (2,) rad; ``theta_2`` is taken
        modulo 2 pi into (-pi, pi]. Non-finite angles raise :class:`InputError`."""
        th = _finite_theta_i(theta_i, "Hand.ws_limit")
        t2 = abs(math.atan2(math.sin(th[1]), math.cos(th[1])))
        return bool(t2 < self.theta_preset or t2 > self.theta2_max)

    # ------------------------------------------------------------------ links
    def capsules(self, theta_i: ArrayLike, i: int) -> Array:
        """The two link segments of finger ``i`` in P, (2, 2, 2): ``[link][start/end][xy]``
        (base -> elbow, elbow -> tip), metres. Their capsule radius is ``link_radius``."""
        ii = self._check_i(i)
        base = self.bases[ii, :2, 2]
        e = self.elbow(theta_i, ii)
        f = self.fk(theta_i, ii)
        return np.array([[base, e], [e, f]])

    def link_points(self, theta_i: ArrayLike, i: int, n_per_link: int = 10) -> Array:
        """DISCRETIZE LINKS: ``2 n_per_link + 1`` points along both links of finger ``i`` in P,
        (2 n + 1, 2) (m), from the base through the elbow to the fingertip (both included)."""
        n = int(n_per_link)
        if n < 1:
            raise InputError("n_per_link", n_per_link, "must be >= 1", "Hand.link_points")
        seg = self.capsules(theta_i, i)
        s = np.linspace(0.0, 1.0, n + 1)[:, None]
        l1 = seg[0, 0] + s[:-1] * (seg[0, 1] - seg[0, 0])
        l2 = seg[1, 0] + s * (seg[1, 1] - seg[1, 0])
        return np.vstack([l1, l2])

    def collision_detect(
        self,
        theta_i: ArrayLike,
        i: int,
        shape: ConvexShape,
        pose: ArrayLike = (0.0, 0.0, 0.0),
        tol: float = 1e-6,
        n_per_link: int = 10,
    ) -> bool:
        """COLLISION_DETECT: True if a discretized link point of finger ``i`` is strictly inside
        ``shape`` at ``pose`` ((x, y, phi) of O in P, or g_po (3, 3)), i.e. its signed distance
        is below ``-tol`` (m). A fingertip in contact (on the boundary) never fires it.
        ``theta_i`` (2,) rad; non-finite angles raise :class:`InputError`."""
        th = _finite_theta_i(theta_i, "Hand.collision_detect")
        pts = self.link_points(th, i, n_per_link)
        g_op = se2.g_inv(_pose_matrix(pose))
        pb = se2.transform(g_op, pts)
        om = shape.omega(pb)
        cand = om < 0.0
        if not np.any(cand):
            return False
        return bool(np.any(shape.signed_distance(pb[cand]) < -tol))

    def link_clearance(
        self,
        theta_i: ArrayLike,
        i: int,
        shape: ConvexShape,
        pose: ArrayLike = (0.0, 0.0, 0.0),
        exclude_tip: float = 0.0,
    ) -> Array:
        """Minimum signed distance (m) of each link segment of finger ``i`` to ``shape``, (2,)
        ``[link 1, link 2]``. The capsule radius is *not* subtracted (subtract
        ``link_radius`` for the capsule clearance). ``exclude_tip`` (m) drops that length at the
        fingertip end of link 2, so a finger in contact gets the clearance of the rest of it.

        Exact (to rounding) for an ellipse, by :func:`segment_min_signed_distance`; for other
        convex shapes to ~1e-9 m (sampling and golden-section search of the convex minimum).
        """
        th = _finite_theta_i(theta_i, "Hand.link_clearance")
        seg = se2.transform(se2.g_inv(_pose_matrix(pose)), self.capsules(th, i))
        ex = float(exclude_tip)
        if not (math.isfinite(ex) and 0.0 <= ex < self.len2):
            raise InputError("exclude_tip", exclude_tip, "must be in [0, len2)", "link_clearance")
        if ex > 0.0:
            d = seg[1, 1] - seg[1, 0]
            seg[1, 1] = seg[1, 0] + d * (1.0 - ex / self.len2)
        return segment_min_signed_distance(shape, seg)


def segment_min_signed_distance(shape: ConvexShape, seg: ArrayLike, n0: int = 16) -> Array:
    """Minimum over each segment of the shape's signed distance; ``seg`` (K, 2, 2) in the body
    frame (m) -> (K,) (m).

    For an :class:`~gaitopt.core.shapes.Ellipse` the minimum is found exactly from a few
    candidate points (one exact signed-distance evaluation each). The signed distance ``sd`` is
    convex along the segment, and it is differentiable except on the ellipse's medial axis (the
    segment ``|x| <= (a^2 - b^2) / a`` of the major axis, where a point has two closest boundary
    points). So the minimizer is an end of the segment, a medial-axis crossing, or a stationary
    point; at a stationary point the gradient ``(p - x*) / sd`` (``x*`` the closest boundary
    point) is normal to the segment, and it is also normal to the boundary at ``x*``, so the
    boundary tangent at ``x*`` is parallel to the segment: ``x*`` is one of the two support
    points ``x_+-`` of the directions normal to the segment, and ``p`` the foot of the
    perpendicular from it. The candidates are therefore ``t = 0, 1``, the feet ``t_+-`` and the
    crossing ``t_m`` of the major axis (clipped to ``[0, 1]``); every candidate is a point of the
    segment, so the least candidate value is the exact minimum. A segment whose line misses the
    ellipse needs only the facing foot (``sd`` outside is the distance, minimized along the line
    at the foot from the facing support point). Other shapes: ``n0 + 1`` samples, then
    golden-section search in the best bracket (exact to ~1e-9 m by convexity).
    """
    s = np.asarray(seg, dtype=float).reshape(-1, 2, 2)
    if not isinstance(shape, Ellipse) or len(s) == 0:
        return _segment_min_golden(shape, s, n0)
    p0, d = s[:, 0], s[:, 1] - s[:, 0]
    a, b = shape.a, shape.b
    dd = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
    moves = dd > 0.0
    # does the segment enter the ellipse? Omega(p0 + t d) = qa t^2 + qb t + qc
    qa = (d[:, 0] / a) ** 2 + (d[:, 1] / b) ** 2
    qb = 2.0 * (p0[:, 0] * d[:, 0] / a**2 + p0[:, 1] * d[:, 1] / b**2)
    qc = (p0[:, 0] / a) ** 2 + (p0[:, 1] / b) ** 2 - 1.0
    disc = qb * qb - 4.0 * qa * qc
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.maximum(disc, 0.0))
        t_in = (-qb - sq) / (2.0 * qa)  # chord of the line, when disc > 0
        t_out = (-qb + sq) / (2.0 * qa)
        enters = moves & (disc > 0.0) & (t_in < 1.0) & (t_out > 0.0)
        # support points in the two directions normal to the segment, and their feet
        nx, ny = -d[:, 1], d[:, 0]
        h = np.sqrt(a * a * nx * nx + b * b * ny * ny)
        xs, ys = a * a * nx / h, b * b * ny / h
        t_c = (p0[:, 0] * d[:, 0] + p0[:, 1] * d[:, 1]) / dd
        t_off = (xs * d[:, 0] + ys * d[:, 1]) / dd
        t_plus, t_minus = t_off - t_c, -t_off - t_c
        # the facing support point: on the side of the line (n . p0 has its sign)
        facing = np.where(nx * p0[:, 0] + ny * p0[:, 1] >= 0.0, t_plus, t_minus)
        # crossing of the major axis (the medial axis lies on it)
        if a >= b:
            t_m = -p0[:, 1] / d[:, 1]
        else:
            t_m = -p0[:, 0] / d[:, 0]
    # one candidate for a segment that stays outside: the facing foot (line misses the
    # ellipse), or the end nearer the chord (the line cuts it beyond an end of the segment)
    t_one = np.where(disc > 0.0, np.where(t_out <= 0.0, 0.0, 1.0), facing)
    t_one = np.where(moves & np.isfinite(t_one), t_one, 0.0).clip(0.0, 1.0)
    out = np.empty(len(s))
    one = ~enters
    if one.any():
        out[one] = shape.signed_distance(p0[one] + t_one[one, None] * d[one])
    if enters.any():
        # ends, both feet and the major-axis crossing
        n_e = int(enters.sum())
        ce = np.stack([np.zeros(n_e), np.ones(n_e), t_plus[enters], t_minus[enters],
                       t_m[enters]], axis=1)
        ce = np.where(np.isfinite(ce), ce, 0.0).clip(0.0, 1.0)
        pts = p0[enters, None, :] + ce[:, :, None] * d[enters, None, :]
        out[enters] = shape.signed_distance(pts).min(axis=1)
    return out


def _segment_min_golden(shape: ConvexShape, s: Array, n0: int = 16) -> Array:
    """:func:`segment_min_signed_distance` by sampling and golden-section search (any convex
    shape); ``s`` (K, 2, 2) body frame (m) -> (K,) (m)."""
    if len(s) == 0:
        return np.zeros(0)
    p0, d = s[:, 0], s[:, 1] - s[:, 0]
    ts = np.linspace(0.0, 1.0, n0 + 1)
    vals = shape.signed_distance(p0[:, None, :] + ts[None, :, None] * d[:, None, :])
    k = np.argmin(vals, axis=1)
    lo = ts[np.maximum(k - 1, 0)]
    hi = ts[np.minimum(k + 1, n0)]
    best = vals[np.arange(len(k)), k]
    gr = (math.sqrt(5.0) - 1.0) / 2.0
    c = hi - gr * (hi - lo)
    e = lo + gr * (hi - lo)
    fc = shape.signed_distance(p0 + c[:, None] * d)
    fe = shape.signed_distance(p0 + e[:, None] * d)
    for _ in range(36):
        left = fc < fe  # minimum in [lo, e]: drop (e, hi]
        hi = np.where(left, e, hi)
        lo = np.where(left, lo, c)
        keep_x = np.where(left, c, e)  # the interior point that survives
        keep_f = np.where(left, fc, fe)
        new_x = np.where(left, hi - gr * (hi - lo), lo + gr * (hi - lo))
        new_f = shape.signed_distance(p0 + new_x[:, None] * d)
        c = np.where(left, new_x, keep_x)
        fc = np.where(left, new_f, keep_f)
        e = np.where(left, keep_x, new_x)
        fe = np.where(left, keep_f, new_f)
    return np.asarray(np.minimum(best, np.minimum(fc, fe)))


def base_radius_window(
    shape: ConvexShape,
    len1: float = DEFAULT_LEN1,
    len2: float = DEFAULT_LEN2,
    link_radius: float = DEFAULT_LINK_RADIUS,
) -> tuple[float, float]:
    """The interval ``[R_lo, R_hi]`` (m) of admissible base-circle radii (module docstring):
    ``R_lo = r_max + link_radius + 1 mm``, ``R_hi = r_min + reach(theta_2 = 30 deg)``.
    Empty (``R_lo > R_hi``) when the hand cannot serve the object."""
    rho = math.sqrt(len1**2 + len2**2 + 2 * len1 * len2 * math.cos(REACH_MARGIN_THETA2))
    return shape.r_max + link_radius + BASE_GAP, shape.r_min + rho


def default_hand(
    shape: ConvexShape,
    M: int = 3,
    len1: float = DEFAULT_LEN1,
    len2: float = DEFAULT_LEN2,
    theta_preset: float = DEFAULT_THETA_PRESET,
    theta2_max: float = DEFAULT_THETA2_MAX,
    link_radius: float = DEFAULT_LINK_RADIUS,
    center: tuple[float, float] = (0.0, 0.0),
    psi0: float = math.pi / 2,
    R: float | None = None,
) -> Hand:
    """The object-dependent default hand: ``M`` bases evenly spaced (polar angles
    ``psi_i = psi0 + 2 pi i / M``, rad) on the circle of radius ``R`` (middle of
    :func:`base_radius_window`) about ``center`` (m, in P, where the object's centre sits), each
    ``S_i`` x-axis pointing at the centre. ``R`` (m) overrides the radius; it must lie in the
    window (``R`` near the window's low end widens each finger's angular reach, which helps FC
    at low friction, at the price of less elbow margin at ``r_min``). Raises
    :class:`InputError` (param ``shape``) if the window is empty: the hand cannot reach that
    object without its base being swept through; (param ``R``) if ``R`` is outside it."""
    m = int(M)
    if m < 1 or m != M:
        raise InputError("M", M, "must be an integer >= 1", "default_hand")
    l1 = check_positive("len1", len1, "default_hand")
    l2 = check_positive("len2", len2, "default_hand")
    lo, hi = base_radius_window(shape, l1, l2, link_radius)
    if lo > hi:
        raise InputError(
            "shape",
            shape,
            f"unreachable: a base clear of the swept disc (R >= {lo:.4g} m) is too far for the "
            f"finger to reach the boundary at r_min (R <= {hi:.4g} m); r_max - r_min = "
            f"{shape.r_max - shape.r_min:.4g} m exceeds "
            f"{(hi - shape.r_min) - (lo - shape.r_max):.4g} m",
            "default_hand",
        )
    if R is None:
        R = 0.5 * (lo + hi)
    else:
        R = float(R)
        if not (math.isfinite(R) and lo <= R <= hi):
            raise InputError(
                "R", R, f"base radius must be in [{lo:.4f}, {hi:.4f}] m", "default_hand"
            )
    cx, cy = float(center[0]), float(center[1])
    bases = []
    for k in range(m):
        psi = psi0 + 2.0 * math.pi * k / m
        bases.append(se2.g(cx + R * math.cos(psi), cy + R * math.sin(psi), psi + math.pi))
    return Hand(np.stack(bases), l1, l2, theta_preset, theta2_max, link_radius)
