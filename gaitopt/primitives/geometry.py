"""Small vectorized planar geometry helpers the primitives need and core does not (yet) have.

# TODO(core): move to gaitopt.core (segment distances belong with the hand's capsules).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["point_segment_distance", "segment_segment_distance"]

Array = NDArray[np.float64]


def point_segment_distance(p: Array, a: Array, b: Array) -> Array:
    """Euclidean distance (m) from points ``p`` to segments ``a -> b``; all (..., 2),
    broadcast; returns (...)."""
    ab = b - a
    den = np.sum(ab * ab, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(den > 0, np.sum((p - a) * ab, axis=-1) / den, 0.0)
    t = np.clip(t, 0.0, 1.0)
    q = a + t[..., None] * ab
    return np.asarray(np.linalg.norm(p - q, axis=-1))


def _cross(o: Array, a: Array, b: Array) -> Array:
    return np.asarray((a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1])
                      - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0]))


def segment_segment_distance(a0: Array, a1: Array, b0: Array, b1: Array) -> Array:
    """Distance (m) between planar segments ``a0 -> a1`` and ``b0 -> b1`` (all (..., 2),
    broadcast): zero if they cross, else the least of the four endpoint-to-segment distances
    (in the plane the minimum of two non-crossing segments is attained at an endpoint)."""
    d1 = _cross(b0, b1, a0)
    d2 = _cross(b0, b1, a1)
    d3 = _cross(a0, a1, b0)
    d4 = _cross(a0, a1, b1)
    crossing = (d1 * d2 < 0) & (d3 * d4 < 0)
    d = np.minimum(
        np.minimum(point_segment_distance(a0, b0, b1), point_segment_distance(a1, b0, b1)),
        np.minimum(point_segment_distance(b0, a0, a1), point_segment_distance(b1, a0, a1)),
    )
    return np.asarray(np.where(crossing, 0.0, d))
