"""Object shapes behind a small :class:`ConvexShape` protocol; :class:`Ellipse` is the paper's.

Conventions:

* Everything here is in the object body frame ``O`` (metres). The object's pose in the palm
  frame ``P`` is ``(x, y, phi)``; convert points with :func:`gaitopt.core.se2.transform`.
* The boundary is parameterized by ``u`` in ``[0, 2 pi)``, counter-clockwise. For the ellipse
  ``u`` is the standard parameter, ``x(u) = (a cos u, b sin u)`` (``a`` along body x, ``b``
  along body y), *not* the polar angle.
* ``tangent(u)`` is the unit vector along ``dx/du`` (counter-clockwise); ``normal(u)`` is the
  unit *inward* normal, ``normal = rot(+90 deg) tangent``, so ``(tangent, normal)`` is a
  right-handed frame (the contact frame ``C`` of :mod:`gaitopt.core.grasp` uses it).
* ``omega(p)`` is the paper's RELATIVE_LOCATION value ``x^2/a^2 + y^2/b^2 - 1`` (negative
  inside, zero on, positive outside). It is not a distance; ``signed_distance(p)`` is the true
  Euclidean signed distance to the boundary (metres, negative inside), computed from the
  closest-point problem on Eberly's robust bracket (to ~1e-13 m or better; the axes and the
  evolute are handled, see :meth:`Ellipse.closest_point`).
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitopt.errors import InputError

__all__ = ["ConvexShape", "Ellipse", "check_positive"]

Array = NDArray[np.float64]


def check_positive(name: str, value: float, source: str) -> float:
    """``value`` as a float if finite and > 0, else :class:`InputError` naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(name, value, "must be a number", source) from None
    if not math.isfinite(v):
        raise InputError(name, value, "must be finite", source)
    if v <= 0.0:
        raise InputError(name, value, "must be > 0", source)
    return v


@runtime_checkable
class ConvexShape(Protocol):
    """A planar convex object with a smooth boundary parameterized by ``u`` in ``[0, 2 pi)``.

    All points are in the body frame (m); ``u`` broadcasts (any shape ``S`` gives ``S + (2,)``).
    """

    @property
    def r_max(self) -> float:
        """Radius (m) of the smallest centred disc containing the shape (what rotation sweeps)."""
        ...

    @property
    def r_min(self) -> float:
        """Radius (m) of the largest centred disc inside the shape."""
        ...

    def point(self, u: ArrayLike) -> Array:
        """Boundary point x(u), shape ``(..., 2)``."""
        ...

    def d_point(self, u: ArrayLike) -> Array:
        """Derivative dx/du, shape ``(..., 2)`` (m/rad)."""
        ...

    def tangent(self, u: ArrayLike) -> Array:
        """Unit tangent along dx/du, shape ``(..., 2)``."""
        ...

    def normal(self, u: ArrayLike) -> Array:
        """Unit inward normal, shape ``(..., 2)``."""
        ...

    def omega(self, p_body: ArrayLike) -> Array:
        """Level-set value: < 0 inside, 0 on, > 0 outside; shape ``p.shape[:-1]``."""
        ...

    def relative_location(self, p_body: ArrayLike, tol: float = 0.0) -> str | NDArray[np.str_]:
        """``"inside"``, ``"on"`` or ``"outside"`` (paper's RELATIVE_LOCATION)."""
        ...

    def signed_distance(self, p_body: ArrayLike) -> Array:
        """Euclidean signed distance (m), negative inside; shape ``p.shape[:-1]``."""
        ...

    def closest_point(self, p_body: ArrayLike) -> tuple[Array, Array]:
        """Closest boundary point ``(..., 2)`` and its parameter ``u`` ``(...)``."""
        ...

    def param_of(self, p_body: ArrayLike) -> Array:
        """Parameter ``u`` in ``[0, 2 pi)`` of a boundary point (or of its radial projection)."""
        ...

    def curvature(self, u: ArrayLike) -> Array:
        """Curvature (1/m) at x(u)."""
        ...


class Ellipse:
    """Ellipse with semi-axis ``a`` along body x and ``b`` along body y (metres, > 0, finite).

    Implements :class:`ConvexShape`. Raises :class:`gaitopt.errors.InputError` for bad axes.
    """

    def __init__(self, a: float, b: float) -> None:
        self.a = check_positive("a", a, "Ellipse")
        self.b = check_positive("b", b, "Ellipse")

    def __repr__(self) -> str:
        return f"Ellipse(a={self.a!r}, b={self.b!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Ellipse) and (self.a, self.b) == (other.a, other.b)

    def __hash__(self) -> int:
        return hash(("Ellipse", self.a, self.b))

    @property
    def r_max(self) -> float:
        """max(a, b) (m): the disc the boundary sweeps when the ellipse turns about its centre."""
        return max(self.a, self.b)

    @property
    def r_min(self) -> float:
        """min(a, b) (m)."""
        return min(self.a, self.b)

    # ------------------------------------------------------------------ boundary
    def point(self, u: ArrayLike) -> Array:
        """``x(u) = (a cos u, b sin u)``, shape ``u.shape + (2,)`` (m, body frame)."""
        uu = np.asarray(u, dtype=float)
        return np.stack([self.a * np.cos(uu), self.b * np.sin(uu)], axis=-1)

    def d_point(self, u: ArrayLike) -> Array:
        """``dx/du = (-a sin u, b cos u)``, shape ``u.shape + (2,)`` (m/rad)."""
        uu = np.asarray(u, dtype=float)
        return np.stack([-self.a * np.sin(uu), self.b * np.cos(uu)], axis=-1)

    def tangent(self, u: ArrayLike) -> Array:
        """Unit tangent along dx/du (counter-clockwise), shape ``u.shape + (2,)``."""
        d = self.d_point(u)
        # hypot, not sqrt(x^2 + y^2): no overflow or underflow for very large or small axes
        return d / np.hypot(d[..., 0], d[..., 1])[..., None]

    def normal(self, u: ArrayLike) -> Array:
        """Unit inward normal ``-(b cos u, a sin u)/|.|`` = tangent rotated by +90 deg."""
        t = self.tangent(u)
        return np.stack([-t[..., 1], t[..., 0]], axis=-1)

    def curvature(self, u: ArrayLike) -> Array:
        """Curvature ``ab / (a^2 sin^2 u + b^2 cos^2 u)^(3/2)`` (1/m), shape ``u.shape``."""
        uu = np.asarray(u, dtype=float)
        q = self.a**2 * np.sin(uu) ** 2 + self.b**2 * np.cos(uu) ** 2
        return np.asarray(self.a * self.b / q**1.5)

    def param_of(self, p_body: ArrayLike) -> Array:
        """``u = atan2(y/b, x/a)`` in ``[0, 2 pi)``: exact for boundary points, shape ``(...)``.

        For other points it is the parameter of the boundary point on the same ray through the
        centre (use :meth:`closest_point` for the Euclidean projection).
        """
        p = np.asarray(p_body, dtype=float)
        return np.asarray(np.mod(np.arctan2(p[..., 1] / self.b, p[..., 0] / self.a), 2 * np.pi))

    def radius(self, psi: ArrayLike) -> Array:
        """Distance (m) from the centre to the boundary along the polar direction ``psi`` (rad)."""
        ps = np.asarray(psi, dtype=float)
        return np.asarray(
            1.0 / np.sqrt((np.cos(ps) / self.a) ** 2 + (np.sin(ps) / self.b) ** 2)
        )

    # ------------------------------------------------------------------ location
    def omega(self, p_body: ArrayLike) -> Array:
        """Paper's ``Omega = x^2/a^2 + y^2/b^2 - 1`` (dimensionless), shape ``p.shape[:-1]``."""
        p = np.asarray(p_body, dtype=float)
        return np.asarray((p[..., 0] / self.a) ** 2 + (p[..., 1] / self.b) ** 2 - 1.0)

    def relative_location(self, p_body: ArrayLike, tol: float = 0.0) -> str | NDArray[np.str_]:
        """RELATIVE_LOCATION: ``"outside"`` if Omega > tol, ``"inside"`` if Omega < -tol, else
        ``"on"``. A single point (2,) gives a ``str``; ``(..., 2)`` gives a string array."""
        om = self.omega(p_body)
        out = np.where(om > tol, "outside", np.where(om < -tol, "inside", "on"))
        if out.ndim == 0:
            return str(out)
        return out

    def closest_point(self, p_body: ArrayLike) -> tuple[Array, Array]:
        """Euclidean closest boundary point to ``p_body`` (..., 2) and its parameter ``u`` (...).

        Eberly's robust method: reflect into the first quadrant, orient so the first axis is the
        major one, then solve the monotone secular function of the Lagrange multiplier (no
        initial guess, no divergence). Points on an axis inside the ellipse are handled in
        closed form (the closest point may leave the axis there). A coordinate within 1e-10
        (relative to the semi-axis) of an axis is put on it, so near the axes the closest point
        is exact to ~1e-9 ``r_max`` while the distance stays exact to ~1e-13 m.
        """
        p = np.asarray(p_body, dtype=float)
        shape = p.shape[:-1]
        q = p.reshape(-1, 2)
        swap = self.b > self.a
        e0, e1 = (self.b, self.a) if swap else (self.a, self.b)
        y0 = np.abs(q[:, 1] if swap else q[:, 0])
        y1 = np.abs(q[:, 0] if swap else q[:, 1])
        x0, x1 = _eberly_first_quadrant(e0, e1, y0, y1)
        s0 = np.where((q[:, 1] if swap else q[:, 0]) < 0, -1.0, 1.0)
        s1 = np.where((q[:, 0] if swap else q[:, 1]) < 0, -1.0, 1.0)
        x0 = x0 * s0
        x1 = x1 * s1
        cp = np.stack([x1, x0], axis=-1) if swap else np.stack([x0, x1], axis=-1)
        u = self.param_of(cp)
        return cp.reshape((*shape, 2)), np.asarray(u).reshape(shape)

    def signed_distance(self, p_body: ArrayLike) -> Array:
        """True Euclidean signed distance (m) to the boundary, negative inside, ``p.shape[:-1]``."""
        p = np.asarray(p_body, dtype=float)
        cp, _ = self.closest_point(p)
        d = np.linalg.norm(p - cp, axis=-1)
        return np.asarray(np.where(self.omega(p) < 0.0, -d, d))


def _eberly_first_quadrant(
    e0: float, e1: float, y0: Array, y1: Array, iters: int = 200
) -> tuple[Array, Array]:
    """Closest point on ``(x0/e0)^2 + (x1/e1)^2 = 1`` (e0 >= e1) to ``(y0, y1) >= 0``.

    D. Eberly, "Distance from a point to an ellipse" (2013): the same secular function and
    bracket, solved by bracket-guarded monotone Newton (vectorized) instead of pure bisection.
    Returns the closest point's coordinates ``(x0, x1)``, both >= 0.
    """
    x0 = np.empty_like(y0)
    x1 = np.empty_like(y1)
    # coordinates within 1e-10 of an axis (relative) are put on it: the distance moves by at most
    # that much and the secular function's pole at s = -1 stays away from rounding
    y0 = np.where(y0 < 1e-10 * e0, 0.0, y0)
    y1 = np.where(y1 < 1e-10 * e1, 0.0, y1)
    gen = (y1 > 0) & (y0 > 0)
    # general position: solve for s where G(s) = (r0 z0/(s + r0))^2 + (z1/(s + 1))^2 - 1
    if np.any(gen):
        z0 = y0[gen] / e0
        z1 = y1[gen] / e1
        gval = z0**2 + z1**2 - 1.0
        r0 = (e0 / e1) ** 2
        n0 = r0 * z0
        s_lo = z1 - 1.0
        s_hi = np.where(gval < 0.0, 0.0, np.hypot(n0, z1) - 1.0)
        # G is convex and decreasing on (-1, inf): a Newton step from a point left of the root
        # (G > 0) lands left of the root again, so the left end ``lo`` of the bracket climbs
        # monotonically (quadratically near the root). Where Newton is not usable (G infinite
        # at the pole s = -1 by rounding, or the step leaves the bracket) we bisect instead.
        # by convexity one Newton step from *any* point lands left of the root; taken from the
        # right end it usually lands close to the root, far from the pole at s = -1
        hi = s_hi.copy()
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            r0h = n0 / (hi + r0)
            r1h = z1 / (hi + 1.0)
            g_h = r0h**2 + r1h**2 - 1.0
            start = hi + g_h / (2.0 * (r0h**2 / (hi + r0) + r1h**2 / (hi + 1.0)))
            g_start = (n0 / (start + r0)) ** 2 + (z1 / (start + 1.0)) ** 2 - 1.0
        good = np.isfinite(start) & (start > s_lo) & (start < hi) & (g_start > 0.0)
        lo = np.where(good, start, np.where(gval > 0.0, np.maximum(s_lo, 0.0), s_lo))
        for _ in range(iters):
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                d0 = lo + r0
                d1 = lo + 1.0
                ratio0 = n0 / d0
                ratio1 = z1 / d1
                g_lo = ratio0**2 + ratio1**2 - 1.0
                dg = -2.0 * (ratio0**2 / d0 + ratio1**2 / d1)
                cand = lo - g_lo / dg
            usable = np.isfinite(cand) & (cand > lo) & (cand < hi)
            # Newton from the left converges monotonically: a step at rounding level is the end
            converged = (g_lo <= 0.0) | (usable & (cand - lo <= 4e-16 * (1.0 + np.abs(lo))))
            cand = np.where(usable, cand, 0.5 * (lo + hi))
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                g_c = (n0 / (cand + r0)) ** 2 + (z1 / (cand + 1.0)) ** 2 - 1.0
            right = g_c > 0.0
            new_lo = np.where(right, cand, lo)
            new_hi = np.where(right, hi, cand)
            done = (
                converged
                | ((new_lo == lo) & (new_hi == hi))
                | (new_hi - new_lo <= 1e-13 * (1 + np.abs(lo)))  # s to 1e-13: x to ~1e-14 m
            )
            lo = np.where(converged, lo, new_lo)
            hi = np.where(converged, hi, new_hi)
            if np.all(done):
                break
        s = np.where(hi - lo <= 1e-13 * (1 + np.abs(lo)), 0.5 * (lo + hi), lo)
        s = np.where(gval == 0.0, 0.0, s)
        x0[gen] = r0 * y0[gen] / (s + r0)
        x1[gen] = y1[gen] / (s + 1.0)
    on_y1_axis = (y1 > 0) & ~(y0 > 0)
    x0[on_y1_axis] = 0.0
    x1[on_y1_axis] = e1
    on_y0_axis = ~(y1 > 0)
    if np.any(on_y0_axis):
        yy0 = y0[on_y0_axis]
        numer0 = e0 * yy0
        denom0 = e0**2 - e1**2
        inner = numer0 < denom0
        xde0 = np.where(inner, numer0 / denom0 if denom0 > 0 else 1.0, 1.0)
        xde0 = np.clip(xde0, 0.0, 1.0)
        x0[on_y0_axis] = np.where(inner, e0 * xde0, e0)
        x1[on_y0_axis] = np.where(inner, e1 * np.sqrt(1.0 - xde0**2), 0.0)
    return x0, x1
