"""Hand kinematics: FK/IK, spatial Jacobian vs finite differences, limits, collisions, bases."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gaitopt.core import se2
from gaitopt.core.hand import Hand, base_radius_window, default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError

E = Ellipse(0.06, 0.078)
H = default_hand(E)
ang = st.floats(-math.pi, math.pi)

# Table II objects (a, b) and the box of the issue (a in .06-.08, b = 1.0a-1.3a)
TABLE_II = [(0.06, 1.3), (0.07, 1.1), (0.08, 1.1), (0.065, 1.25), (0.08, 1.0)]
BOX = [(a, k) for a in (0.06, 0.07, 0.08) for k in (1.0, 1.15, 1.3)]


@given(ang, ang)
def test_spatial_jacobian_matches_finite_differences(t1, t2):
    th = np.array([t1, t2])
    J = H.jacobian_spatial(th, 0)
    h = 1e-6
    for k in range(2):
        d = np.zeros(2)
        d[k] = h
        dg = (H.g_sf(th + d) - H.g_sf(th - d)) / (2 * h)
        xi = se2.vee(dg @ se2.g_inv(H.g_sf(th)))  # spatial twist: g_dot g^-1
        np.testing.assert_allclose(J[:, k], xi, atol=1e-8)
    # and the point Jacobian (tip velocity) = v + omega x f
    f = H.fk_base(th)
    Jp = J[:2] + np.outer([-f[1], f[0]], J[2])
    np.testing.assert_allclose(Jp, H.jacobian_point(th), atol=1e-14)
    fd = np.column_stack([(H.fk(th + dd, 1) - H.fk(th - dd, 1)) / (2 * h) for dd in np.eye(2) * h])
    np.testing.assert_allclose(H.jacobian_point_palm(th, 1), fd, atol=1e-8)


@given(ang, st.floats(0.05, math.pi - 0.05), st.sampled_from([0, 1, 2]))
def test_ik_inverts_fk_on_both_branches(t1, t2abs, i):
    for elbow in (1, -1):
        th = np.array([t1, elbow * t2abs])
        p = H.fk(th, i)
        sol = H.ik(p, i, elbow)
        assert sol is not None
        np.testing.assert_allclose(H.fk(sol, i), p, atol=1e-12)
        assert sol[1] * elbow > 0
        np.testing.assert_allclose(
            [math.cos(sol[0] - th[0]), sol[1]], [1.0, th[1]], atol=1e-7
        )


def test_ik_out_of_reach_and_bad_elbow():
    base = H.base_positions[0]
    far = base + np.array([0.0, 0.0305])
    near = base + np.array([0.0, 0.005])
    assert H.ik(far, 0) is None and not H.reachable(far, 0)
    assert H.ik(near, 0) is None and not H.reachable(near, 0)
    assert H.reachable(base + np.array([0.0, 0.02]), 0)
    with pytest.raises(InputError, match="elbow"):
        H.ik(base, 0, elbow=0)
    with pytest.raises(InputError, match="i=5"):
        H.fk([0.0, 0.0], 5)


def test_ws_limit_thresholds():
    tp = H.theta_preset
    assert H.ws_limit([0.3, 0.5 * tp]) and H.ws_limit([0.3, -0.5 * tp])
    assert not H.ws_limit([0.3, 1.5 * tp]) and not H.ws_limit([0.3, -1.5 * tp])
    assert H.ws_limit([0.0, math.radians(175)])
    assert not H.ws_limit([0.0, math.radians(160)])
    assert math.degrees(tp) == pytest.approx(15.0)


def test_collision_detect_contact_vs_penetration():
    u = math.radians(200)
    for i in range(3):
        for du in np.linspace(-0.6, 0.6, 25):
            uu = math.atan2(H.base_positions[i][1] / E.b, H.base_positions[i][0] / E.a) + du
            p = E.point(uu)
            for elbow in (1, -1):
                th = H.ik(p, i, elbow)
                if th is None:
                    continue
                pts = H.link_points(th, i)
                deepest = float(np.min(E.signed_distance(pts)))
                # the Algorithm-1 check with the shrink tolerance == brute-force of its points
                assert H.collision_detect(th, i, E) == (deepest < -1e-6)
                clear = H.link_clearance(th, i, E)
                assert clear[1] <= 1e-12  # the tip is on the boundary
                if not H.collision_detect(th, i, E):
                    assert deepest > -1e-12
    # a finger pushed 1 mm into the object collides
    th = H.ik(E.point(u) * 0.98, 1, 1)
    assert th is not None and H.collision_detect(th, 1, E)
    # a finger whose tip is exactly on the boundary does not
    p = H.fk(th, 1)
    assert E.relative_location(p) == "inside"


@given(ang, ang, st.sampled_from([0, 1, 2]), st.floats(0, 2 * math.pi))
def test_link_clearance_matches_dense_sampling(t1, t2, i, phi):
    th = np.array([t1, t2])
    pose = (0.001, -0.002, phi)
    clear = H.link_clearance(th, i, E, pose)
    seg = se2.transform(se2.g_inv(se2.g(*pose)), H.capsules(th, i))
    s = np.linspace(0, 1, 4001)[:, None]
    for k in range(2):
        pts = seg[k, 0] + s * (seg[k, 1] - seg[k, 0])
        dense = float(np.min(E.signed_distance(pts)))
        assert clear[k] <= dense + 1e-12
        assert clear[k] >= dense - 1e-8  # sampling step 5e-6 m, |grad sd| = 1


@pytest.mark.parametrize("a,k", sorted(set(TABLE_II + BOX)))
def test_default_hand_bases_clear_of_swept_disc_and_within_reach(a, k):
    shape = Ellipse(a, k * a)
    hand = default_hand(shape)
    r = np.linalg.norm(hand.base_positions, axis=1)
    lo, hi = base_radius_window(shape)
    assert lo <= hi
    # never swept through, with the capsule radius and a gap
    assert np.all(r - hand.link_radius > shape.r_max)
    # every orientation: the boundary along the base direction is reachable with margin
    for phi in np.linspace(0, 2 * np.pi, 73):
        for i in range(3):
            c = hand.base_positions[i]
            psi = math.atan2(c[1], c[0]) - phi
            gap = np.linalg.norm(c) - float(shape.radius(psi))
            assert hand.link_radius < gap < hand.reach_max - 0.0005
    # first joint axes on the circle, x axes pointing at the centre
    for i in range(3):
        xdir = hand.g_ps(i)[:2, 0]
        np.testing.assert_allclose(xdir, -hand.base_positions[i] / r[i], atol=1e-12)


def test_unreachable_objects_and_bad_hands_raise():
    with pytest.raises(InputError, match="unreachable"):
        default_hand(Ellipse(0.03, 0.09))
    with pytest.raises(InputError, match="M"):
        default_hand(E, M=0)
    with pytest.raises(InputError, match="len1"):
        Hand(H.bases, len1=-0.02)
    with pytest.raises(InputError, match="bases"):
        Hand(np.zeros((3, 2, 2)))
    with pytest.raises(InputError, match="theta_preset"):
        Hand(H.bases, theta_preset=float("nan"))


def test_explicit_base_radius_must_be_in_window():
    lo, hi = base_radius_window(E)
    hand = default_hand(E, R=lo)
    np.testing.assert_allclose(np.linalg.norm(hand.base_positions, axis=1), lo)
    with pytest.raises(InputError, match="R="):
        default_hand(E, R=hi + 0.001)


@pytest.mark.parametrize("bad", [[float("nan"), 0.5], [0.2, float("inf")], [0.1, 0.2, 0.3]])
def test_limits_reject_non_finite_joint_angles(bad):
    # before: NaN angles gave ws_limit False and collision_detect False ("no limit, no
    # collision"), so a diverged integration would never stop at a limit
    with pytest.raises(InputError, match="theta_i"):
        H.ws_limit(bad)
    with pytest.raises(InputError, match="theta_i"):
        H.collision_detect(bad, 0, E)
    with pytest.raises(InputError, match="theta_i"):
        H.link_clearance(bad, 0, E)


# ---------------------------------------------------------------- segment_min_signed_distance
# The closed-form candidate minimum (ellipses) against the numerical reference it replaced
# (samples + golden section, exact to ~1e-9 m by convexity) and a brute-force scan.

_seg_shapes = [Ellipse(0.06, 0.078), Ellipse(0.08, 0.08), Ellipse(0.08, 0.07)]


@given(st.integers(0, 2), st.floats(0.0, 2 * math.pi), st.floats(-0.006, 0.02),
       st.floats(0.0, 2 * math.pi), st.floats(0.0, 0.03))
def test_segment_min_signed_distance_matches_golden_reference(k, ang, gap, dirn, length):
    from gaitopt.core.hand import _segment_min_golden, segment_min_signed_distance

    shape = _seg_shapes[k]
    p0 = (shape.radius(ang) + gap) * np.array([math.cos(ang), math.sin(ang)])
    p1 = p0 + length * np.array([math.cos(dirn), math.sin(dirn)])
    seg = np.stack([p0, p1])[None]
    fast = float(segment_min_signed_distance(shape, seg)[0])
    ref = float(_segment_min_golden(shape, seg)[0])
    # both are values of the signed distance at points of the segment: the exact one is never
    # above the numerical one, and the numerical one is within its ~1e-9 m of it
    assert fast <= ref + 1e-12
    assert ref - fast < 2e-9
    t = np.linspace(0.0, 1.0, 4001)[:, None]
    brute = float(np.min(shape.signed_distance(p0 + t * (p1 - p0))))
    assert fast <= brute + 1e-12


def test_segment_min_signed_distance_cases_by_hand():
    from gaitopt.core.hand import segment_min_signed_distance

    E = Ellipse(0.06, 0.078)
    segs = np.array([
        [[0.07, -0.01], [0.07, 0.01]],  # vertical line missing the ellipse: min at x = a
        [[0.0, -0.1], [0.0, 0.1]],  # through the centre along the major axis: depth a
        [[-0.1, 0.0], [0.1, 0.0]],  # along the minor axis through the centre: depth a
        [[0.1, 0.1], [0.1, 0.1]],  # a point
        [[0.0, 0.09], [0.0, 0.12]],  # pointing away: the near end
    ])
    d = segment_min_signed_distance(E, segs)
    np.testing.assert_allclose(d[:3], [0.01, -0.06, -0.06], atol=1e-12)
    np.testing.assert_allclose(d[3], E.signed_distance(np.array([0.1, 0.1])), atol=1e-15)
    np.testing.assert_allclose(d[4], 0.09 - 0.078, atol=1e-12)
