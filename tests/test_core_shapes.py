"""Ellipse boundary, RELATIVE_LOCATION and the Euclidean signed distance (vs brute force)."""

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from gaitopt.core.shapes import ConvexShape, Ellipse
from gaitopt.errors import InputError


def brute_signed_distance(E: Ellipse, P: np.ndarray, n: int = 200_000) -> np.ndarray:
    """Dense boundary sampling plus local refinement by a fine second sampling."""
    U = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    B = E.point(U)
    out = []
    for p in P:
        k = int(np.argmin(np.sum((B - p) ** 2, axis=1)))
        uu = np.linspace(U[k] - 4 * np.pi / n, U[k] + 4 * np.pi / n, 4001)
        out.append(np.min(np.linalg.norm(E.point(uu) - p, axis=1)))
    return np.array(out) * np.sign(E.omega(P))


@pytest.mark.parametrize("a,b", [(0.06, 0.078), (0.08, 0.08), (0.07, 0.05), (0.065, 0.08125)])
def test_signed_distance_matches_brute_force(a, b):
    E = Ellipse(a, b)
    rng = np.random.default_rng(7)
    P = rng.uniform(-1.6 * E.r_max, 1.6 * E.r_max, (150, 2))
    P[:10, 1] = 0.0  # on the x axis (inside points can have off-axis closest points)
    P[10:20, 0] = 0.0
    P[20] = 0.0
    P[21:30] = rng.uniform(-1e-3, 1e-3, (9, 2))  # near the centre / evolute
    np.testing.assert_allclose(E.signed_distance(P), brute_signed_distance(E, P), atol=1e-10)


def test_signed_distance_circle_and_vertices_exact():
    C = Ellipse(0.08, 0.08)
    P = np.random.default_rng(0).uniform(-0.2, 0.2, (500, 2))
    np.testing.assert_allclose(C.signed_distance(P), np.linalg.norm(P, axis=1) - 0.08, atol=1e-15)
    E = Ellipse(0.06, 0.078)
    assert E.signed_distance([0.0, 0.0]) == pytest.approx(-0.06)
    assert E.signed_distance([0.1, 0.0]) == pytest.approx(0.04)
    assert E.signed_distance([0.0, -0.1]) == pytest.approx(0.022)


@given(st.floats(0.0, 2 * math.pi), st.floats(-0.03, 0.03))
@example(u=1e-10, s=-0.015625)  # found by hypothesis: a coordinate 7e-12 m off the axis
def test_closest_point_of_normal_offset(u, s):
    # moving along the normal by less than the radius of curvature keeps the foot point
    E = Ellipse(0.06, 0.078)
    p = E.point(u) - s * E.normal(u)  # s > 0: outside
    if s < 0 and -s >= 0.9 / float(E.curvature(u)):
        return
    cp, uu = E.closest_point(p)
    # the foot point is exact to ~1e-10 r_max near the axes (closest_point puts coordinates
    # within 1e-10 relative of an axis on it), the distance to 1e-12 m
    np.testing.assert_allclose(cp, E.point(u), atol=1e-10 * E.r_max * 10)
    assert E.signed_distance(p) == pytest.approx(s, abs=1e-12)
    assert math.cos(float(uu) - u) == pytest.approx(1.0)


@given(st.floats(0.0, 2 * math.pi))
def test_frame_tangent_normal(u):
    E = Ellipse(0.065, 0.08125)
    t, n = E.tangent(u), E.normal(u)
    assert np.linalg.norm(t) == pytest.approx(1.0)
    assert t @ n == pytest.approx(0.0, abs=1e-15)
    assert t[0] * n[1] - t[1] * n[0] == pytest.approx(1.0)  # right-handed (t, n)
    h = 1e-6
    fd = (E.point(u + h) - E.point(u - h)) / (2 * h)
    np.testing.assert_allclose(fd / np.linalg.norm(fd), t, atol=1e-8)
    assert E.point(u) @ n < 0.0  # inward
    assert E.omega(E.point(u)) == pytest.approx(0.0, abs=1e-14)
    du = float(E.param_of(E.point(u))) - u
    assert math.cos(du) == pytest.approx(1.0) and math.sin(du) == pytest.approx(0.0, abs=1e-12)


def test_relative_location_and_omega():
    E = Ellipse(0.06, 0.078)
    assert E.relative_location([0.0, 0.0]) == "inside"
    assert E.relative_location([0.0, 0.1]) == "outside"
    assert E.relative_location([0.06, 0.0]) == "on"
    assert E.omega([0.06, 0.0]) == 0.0
    np.testing.assert_array_equal(
        E.relative_location(np.array([[0, 0], [0.06, 0.0], [1, 1]])), ["inside", "on", "outside"]
    )
    assert isinstance(E, ConvexShape)
    assert E.r_max == 0.078 and E.r_min == 0.06
    assert E.radius(0.0) == pytest.approx(0.06) and E.radius(math.pi / 2) == pytest.approx(0.078)


@pytest.mark.parametrize("a,b,bad", [(0.0, 1.0, "a"), (-1.0, 1.0, "a"), (1.0, float("nan"), "b"),
                                     (float("inf"), 1.0, "a"), ("x", 1.0, "a")])
def test_bad_axes_raise_input_error(a, b, bad):
    with pytest.raises(InputError) as ei:
        Ellipse(a, b)
    assert ei.value.param == bad
    assert bad + "=" in str(ei.value)
