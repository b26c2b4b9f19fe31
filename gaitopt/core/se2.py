"""Planar rigid-body kinematics in SE(2), as pure numpy functions (Murray, Li, Sastry ch. 2).

Conventions (used everywhere in gaitopt):

* A pose ``g_ab`` is the (3, 3) homogeneous transform of frame ``b`` expressed in frame ``a``:
  ``[[R, p], [0, 0, 1]]`` with ``R`` the rotation by ``theta`` (radians, counter-clockwise) and
  ``p`` the origin of ``b`` in ``a`` (metres). A point ``q_b`` in ``b`` is ``q_a = g_ab q_b``.
* Twists are ``[vx, vy, omega]`` (m/s, m/s, rad/s), wrenches ``[fx, fy, tau]`` (N, N, N m).
  The twist ``xi`` corresponds to the matrix ``xi^ = [[omega^, v], [0, 0]]`` with
  ``omega^ = [[0, -omega], [omega, 0]]``.
* ``Ad(g)`` maps twists by ``xi_a = Ad(g_ab) xi_b`` (``xi_a^ = g xi_b^ g^-1``), so that
  ``V^s = Ad(g_sb) V^b``; for ``g = (p, R)`` it is ``[[R, [p_y, -p_x]^T], [0, 0, 1]]``.
  Wrenches transform with the transpose: ``F_b = Ad(g_ab)^T F_a``.

All functions broadcast over leading axes where it is cheap to do so; shapes are given per call.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitopt.errors import InputError

__all__ = [
    "Ad",
    "Ad_inv",
    "g",
    "g_inv",
    "hat",
    "pose_of",
    "rot",
    "transform",
    "transform_vector",
    "vee",
]

Array = NDArray[np.float64]


def rot(theta: float) -> Array:
    """Rotation matrix (2, 2) of angle ``theta`` (rad, counter-clockwise)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def g(x: float, y: float, theta: float) -> Array:
    """Homogeneous transform (3, 3) of a frame at origin ``(x, y)`` (m), angle ``theta`` (rad)."""
    vals = np.array([x, y, theta], dtype=float)
    if not np.all(np.isfinite(vals)):
        raise InputError("(x, y, theta)", (x, y, theta), "must be finite", "se2.g")
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def pose_of(g_ab: ArrayLike) -> tuple[float, float, float]:
    """The ``(x, y, theta)`` (m, m, rad in (-pi, pi]) of a (3, 3) transform."""
    m = np.asarray(g_ab, dtype=float)
    return float(m[0, 2]), float(m[1, 2]), float(np.arctan2(m[1, 0], m[0, 0]))


def g_inv(g_ab: ArrayLike) -> Array:
    """Inverse (3, 3) of a homogeneous transform: ``g_ba = g_ab^-1 = [[R^T, -R^T p], [0, 1]]``."""
    m = np.asarray(g_ab, dtype=float)
    R = m[:2, :2]
    p = m[:2, 2]
    out = np.eye(3)
    out[:2, :2] = R.T
    out[:2, 2] = -R.T @ p
    return out


def Ad(g_ab: ArrayLike) -> Array:
    """Planar adjoint (3, 3) of ``g_ab``: twists ``[vx, vy, omega]`` in b -> in a."""
    m = np.asarray(g_ab, dtype=float)
    out = np.eye(3)
    out[:2, :2] = m[:2, :2]
    out[0, 2] = m[1, 2]
    out[1, 2] = -m[0, 2]
    return out


def Ad_inv(g_ab: ArrayLike) -> Array:
    """``Ad(g_ab)^-1 = Ad(g_ab^-1)`` (3, 3): twists in a -> in b."""
    return Ad(g_inv(g_ab))


def transform(g_ab: ArrayLike, p_b: ArrayLike) -> Array:
    """Points ``p_b`` (..., 2) in frame b (m) -> the same points in frame a, (..., 2)."""
    m = np.asarray(g_ab, dtype=float)
    p = np.asarray(p_b, dtype=float)
    return p @ m[:2, :2].T + m[:2, 2]


def transform_vector(g_ab: ArrayLike, v_b: ArrayLike) -> Array:
    """Free vectors ``v_b`` (..., 2) in frame b -> frame a (rotation only), (..., 2)."""
    m = np.asarray(g_ab, dtype=float)
    return np.asarray(v_b, dtype=float) @ m[:2, :2].T


def hat(xi: ArrayLike) -> Array:
    """Twist ``[vx, vy, omega]`` (3,) -> its (3, 3) matrix ``[[omega^, v], [0, 0]]``."""
    v = np.asarray(xi, dtype=float)
    return np.array([[0.0, -v[2], v[0]], [v[2], 0.0, v[1]], [0.0, 0.0, 0.0]])


def vee(xi_hat: ArrayLike) -> Array:
    """Inverse of :func:`hat`: (3, 3) twist matrix -> ``[vx, vy, omega]`` (3,)."""
    m = np.asarray(xi_hat, dtype=float)
    return np.array([m[0, 2], m[1, 2], m[1, 0]])
