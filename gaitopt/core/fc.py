"""Force closure of two-finger antipodal grasps: Proposition 1 and an independent LP check.

Friction is given everywhere as a **friction angle** ``mu_deg`` in degrees (Table II), strictly
between 0 and 90; the Coulomb coefficient is ``mu = tan(mu_deg)``. A contact at boundary
parameter ``u`` (rad) has the friction cone ``{n + s t : |s| <= mu}`` (positive multiples),
spanned by the edge directions ``n - mu t`` and ``n + mu t``, with ``n`` the unit inward normal
and ``t`` the unit counter-clockwise tangent (:mod:`gaitopt.core.shapes`: ``n = rot90(t)``).

Proposition 1 (Murray et al. Thm 5.6): the grasp at ``x1 = x(u1)``, ``x2 = x(u2)`` is force
closure iff the chord ``x2 - x1`` lies (strictly) inside cone 1 and ``x1 - x2`` inside cone 2.
The paper writes the four inequalities with ``x1 + n1 - mu t1``, i.e. the *point* at the tip of
the cone edge drawn from ``x1``; the cross product that decides on which side of the edge the
chord lies uses the edge *direction* ``(x1 + n1 - mu t1) - x1 = n1 - mu t1``:

    g1 = (x2 - x1) x (n1 - mu t1) > 0     g2 = -(x2 - x1) x (n1 + mu t1) > 0
    g3 = (x1 - x2) x (n2 - mu t2) > 0     g4 = -(x1 - x2) x (n2 + mu t2) > 0

With ``a x b = a_x b_y - a_y b_x`` and the right-handed (t, n) frame, write the chord in contact
coordinates ``d = d_t t + d_n n``: then ``g1 = d_t + mu d_n`` and ``g2 = mu d_n - d_t``; both
positive iff ``d_n > 0`` and ``|d_t| < mu d_n``, exactly "the chord is strictly inside the
cone" (``mu_deg < 90`` keeps the cone pointed). Boundary cases (an inequality = 0, the chord on
a cone edge) are measure-zero and treated as not FC (strict inequalities).

The independent check (:func:`fc_margin_lp`) does not use Proposition 1: it builds the four
cone-edge wrenches ``[f; p x f]`` and solves an LP for the largest ``t`` such that a convex
combination with every weight ``>= t`` sums to the zero wrench. The edge wrenches positively
span the wrench space (force closure: the contact forces, inside their cones, resist every
wrench) iff they span R^3 and such a strictly positive combination exists (``t > 0``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitopt.core.shapes import ConvexShape, Ellipse
from gaitopt.errors import InputError

__all__ = [
    "check_mu_deg",
    "edge_wrenches",
    "fc_angle_margin",
    "fc_area_fraction",
    "fc_inequalities",
    "fc_lipschitz",
    "fc_margin_lp",
    "fc_region",
    "friction_coefficient",
    "is_force_closure",
    "is_force_closure_lp",
]

Array = NDArray[np.float64]


def check_mu_deg(mu_deg: float, source: str = "mu_deg") -> float:
    """Validate a friction angle in degrees: finite, strictly in (0, 90). Returns it (float)."""
    try:
        m = float(mu_deg)
    except (TypeError, ValueError):
        raise InputError(
            "mu_deg", mu_deg, "friction angle must be a number (degrees)", source
        ) from None
    if not math.isfinite(m) or not 0.0 < m < 90.0:
        raise InputError("mu_deg", mu_deg, "friction angle must be in (0, 90) degrees", source)
    return m


def friction_coefficient(mu_deg: float) -> float:
    """Coulomb coefficient ``tan(mu_deg)`` of a friction angle ``mu_deg`` (degrees, (0, 90))."""
    return math.tan(math.radians(check_mu_deg(mu_deg, "friction_coefficient")))


def _cross(a: Array, b: Array) -> Array:
    return np.asarray(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0])


def fc_inequalities(u1: ArrayLike, u2: ArrayLike, shape: ConvexShape, mu_deg: float) -> Array:
    """The four Proposition-1 functions ``[g1, g2, g3, g4]`` (m) at boundary parameters
    ``u1``, ``u2`` (rad, broadcast together to shape S) -> (S + (4,)); FC iff all > 0.

    ``mu_deg``: friction angle in degrees (coefficient ``tan(mu_deg)``).
    """
    mu = friction_coefficient(mu_deg)
    # boundary quantities on the un-broadcast inputs (a grid costs n, not n^2, trig calls)
    a1, a2 = np.asarray(u1, dtype=float), np.asarray(u2, dtype=float)
    x1, x2 = shape.point(a1), shape.point(a2)
    t1, t2 = shape.tangent(a1), shape.tangent(a2)
    n1, n2 = shape.normal(a1), shape.normal(a2)
    d = x2 - x1
    shp = d.shape
    x1, x2, t1, t2, n1, n2 = (np.broadcast_to(v, shp) for v in (x1, x2, t1, t2, n1, n2))
    return np.stack(
        [
            _cross(d, n1 - mu * t1),
            -_cross(d, n1 + mu * t1),
            _cross(-d, n2 - mu * t2),
            -_cross(-d, n2 + mu * t2),
        ],
        axis=-1,
    )


def is_force_closure(
    u1: ArrayLike, u2: ArrayLike, shape: ConvexShape, mu_deg: float
) -> bool | NDArray[np.bool_]:
    """Proposition 1: True where the contacts at ``u1``, ``u2`` (rad) form a force-closure
    grasp with friction angle ``mu_deg`` (degrees). Scalars give a ``bool``, arrays an array."""
    ok = np.all(fc_inequalities(u1, u2, shape, mu_deg) > 0.0, axis=-1)
    if np.ndim(ok) == 0:
        return bool(ok)
    return np.asarray(ok)


def fc_lipschitz(shape: ConvexShape, mu_deg: float) -> tuple[float, float]:
    """Bounds ``(L_own, L_other)`` (m/rad) on ``|dg/du|`` of each Proposition-1 function.

    ``g1, g2`` depend on ``u1`` through ``x1`` and the cone edge ``e1 = n1 -+ mu t1`` ("own")
    and on ``u2`` only through ``x2`` ("other"); ``g3, g4`` the other way round. With
    ``R = r_max``, ``r = r_min``, ``|dx/du| <= R``, ``|x2 - x1| <= 2R``, ``|e| = sqrt(1 + mu^2)``
    and ``|de/du| = |dx/du| kappa |e|`` where, for an ellipse, ``|dx/du| kappa = ab/(a^2 sin^2 u +
    b^2 cos^2 u) <= R/r``:

        |dg/du_own|   <= sqrt(1 + mu^2) (R + 2 R^2 / r)
        |dg/du_other| <= sqrt(1 + mu^2) R

    The ``|dx/du| kappa <= R/r`` step is specific to ellipses, so other shapes raise
    :class:`InputError` until they provide their own bound.
    """
    if not isinstance(shape, Ellipse):
        raise InputError("shape", shape, "Lipschitz bound is derived for ellipses only", "fc")
    mu = friction_coefficient(mu_deg)
    R, r = shape.r_max, shape.r_min
    e = math.sqrt(1.0 + mu * mu)
    return e * (R + 2.0 * R * (R / r)), e * R  # R (R / r): no overflow of R^2 for huge R


def fc_region(shape: ConvexShape, mu_deg: float, n: int = 512) -> tuple[Array, NDArray[np.bool_]]:
    """FC region on the (u1, u2) torus sampled at cell centres: ``u`` (n,) rad and the mask
    (n, n) with ``mask[i, j] = FC(u[i], u[j])``; ``mu_deg`` in degrees."""
    nn = int(n)
    if nn < 2:
        raise InputError("n", n, "must be >= 2", "fc_region")
    u = np.asarray((np.arange(nn) + 0.5) * (2.0 * np.pi / nn), dtype=np.float64)
    mask = np.zeros((nn, nn), dtype=bool)
    rows = max(1, 2**18 // nn)
    for s in range(0, nn, rows):
        mask[s : s + rows] = is_force_closure(u[s : s + rows, None], u[None, :], shape, mu_deg)
    return u, mask


def fc_area_fraction(shape: ConvexShape, mu_deg: float, n: int = 1024) -> float:
    """Fraction of the (u1, u2) torus ``[0, 2 pi)^2`` that is FC (midpoint rule, ``n^2`` cells)."""
    _, mask = fc_region(shape, mu_deg, n)
    return float(mask.mean())


def edge_wrenches(points: ArrayLike, normals: ArrayLike, mu_deg: float) -> Array:
    """Cone-edge wrenches (3, 2k) ``[f; p x f]`` for contacts at ``points`` (k, 2) (m) with
    unit inward ``normals`` (k, 2), edges ``f = n -+ tan(mu_deg) t`` with ``t = rot(-90) n``.
    Torques are about the mean contact point, in units of the contacts' spread (scale-free)."""
    mu = friction_coefficient(mu_deg)
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    nrm = np.asarray(normals, dtype=float).reshape(-1, 2)
    if p.shape != nrm.shape or len(p) == 0:
        raise InputError("normals", nrm.shape, f"need one normal per contact point {p.shape}",
                         "edge_wrenches")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(nrm))):
        raise InputError("points/normals", "non-finite", "must be finite", "edge_wrenches")
    t = np.stack([nrm[:, 1], -nrm[:, 0]], axis=-1)
    c = p.mean(axis=0)
    scale = max(float(np.max(np.linalg.norm(p - c, axis=1))), 1e-12)
    q = (p - c) / scale
    cols = []
    for k in range(len(p)):
        for sgn in (-1.0, 1.0):
            f = nrm[k] + sgn * mu * t[k]
            cols.append([f[0], f[1], q[k, 0] * f[1] - q[k, 1] * f[0]])
    return np.array(cols).T


def fc_margin_lp(points: ArrayLike, normals: ArrayLike, mu_deg: float) -> float:
    """LP force-closure margin: the largest ``t`` with ``W lam = 0``, ``sum lam = 1``,
    ``lam >= t`` for the cone-edge wrenches ``W`` (:func:`edge_wrenches`); ``-inf`` if they do
    not span R^3. Force closure iff the result is > 0 (scipy HiGHS)."""
    # imported here: scipy.optimize takes ~0.7 s to import and only this check needs it
    from scipy.optimize import linprog

    W = edge_wrenches(points, normals, mu_deg)
    sv = np.linalg.svd(W, compute_uv=False)
    if sv[-1] <= 1e-9 * sv[0] or W.shape[1] < 4:
        return -math.inf
    m = W.shape[1]
    c = np.zeros(m + 1)
    c[-1] = -1.0
    A_eq = np.zeros((4, m + 1))
    A_eq[:3, :m] = W
    A_eq[3, :m] = 1.0
    b_eq = np.array([0.0, 0.0, 0.0, 1.0])
    A_ub = np.hstack([-np.eye(m), np.ones((m, 1))])  # t - lam_i <= 0
    b_ub = np.zeros(m)
    bounds = [(0.0, None)] * m + [(None, None)]
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs")
    if res.status == 2:  # infeasible: 0 is not in the convex hull of the edge wrenches
        return -math.inf
    if res.status != 0:
        raise RuntimeError(f"force-closure LP failed: {res.message}")
    return float(-res.fun)


def is_force_closure_lp(
    points: ArrayLike, normals: ArrayLike, mu_deg: float, tol: float = 1e-9
) -> bool:
    """Independent force-closure test (LP, :func:`fc_margin_lp` > ``tol``) for point contacts
    with friction at ``points`` (k, 2) with inward unit ``normals`` (k, 2); ``mu_deg`` degrees."""
    return fc_margin_lp(points, normals, mu_deg) > tol


def fc_angle_margin(u1: ArrayLike, u2: ArrayLike, shape: ConvexShape, mu_deg: float) -> Array:
    """Angular force-closure margin (rad) at ``(u1, u2)`` (rad, broadcast to shape S) -> (S):
    ``mu - max_i |angle(chord_i, n_i)|`` with ``mu = radians(mu_deg)`` (friction angle,
    degrees), ``chord_1 = x2 - x1``, ``chord_2 = x1 - x2``. FC (Proposition 1) iff > 0; its value
    is how far each chord could turn before leaving its friction cone."""
    m = math.radians(check_mu_deg(mu_deg, "fc_angle_margin"))
    a1, a2 = np.broadcast_arrays(np.asarray(u1, dtype=float), np.asarray(u2, dtype=float))
    x1, x2 = shape.point(a1), shape.point(a2)
    d = x2 - x1
    ang1 = np.arctan2(np.sum(d * shape.tangent(a1), -1), np.sum(d * shape.normal(a1), -1))
    ang2 = np.arctan2(np.sum(-d * shape.tangent(a2), -1), np.sum(-d * shape.normal(a2), -1))
    out = m - np.maximum(np.abs(ang1), np.abs(ang2))
    # coincident contacts: no chord, no force closure
    return np.asarray(np.where(np.linalg.norm(d, axis=-1) > 0.0, out, -np.pi))
