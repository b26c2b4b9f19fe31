"""The fcl scene against an independent distance: the core's exact signed distance of the
ellipse minimized along the capsule axis (convex along a segment, golden section)."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from gaitopt.core.hand import segment_min_signed_distance
from gaitopt.core.shapes import Ellipse
from gaitopt.primitives.collision import GJK_TOL, FclScene
from gaitopt.primitives.geometry import segment_segment_distance

SHAPE = Ellipse(0.06, 0.078)
SCENE = FclScene(0.06, 0.078, 0.002)


@given(st.floats(0.0, 2 * np.pi), st.floats(0.0, 2 * np.pi), st.floats(0.004, 0.03),
       st.floats(0.0, 0.02), st.floats(-np.pi, np.pi))
def test_capsule_object_distance_matches_exact_signed_distance(ang, dirn, gap, length, phi):
    # a segment starting outside the object at a given gap along a radius, in any direction
    r0 = SHAPE.radius(ang) + gap + 0.002
    p0 = r0 * np.array([np.cos(ang), np.sin(ang)])
    p1 = p0 + length * np.array([np.cos(dirn), np.sin(dirn)])
    c, s = np.cos(phi), np.sin(phi)
    R = np.array([[c, -s], [s, c]])
    SCENE.set_object_pose((0.01, -0.02, phi))
    seg_p = np.stack([p0, p1]) @ R.T + np.array([0.01, -0.02])
    d_fcl, _ = SCENE.clearance(seg_p[None])
    exact = float(segment_min_signed_distance(SHAPE, np.stack([p0, p1])[None])[0]) - 0.002
    if 1e-4 < exact < 1e-3:  # the range where margins are decided: within GJK_TOL
        assert abs(d_fcl - exact) < GJK_TOL
    elif exact >= 1e-3:  # far: GJK's relative tolerance, never reported as contact
        assert exact - GJK_TOL <= d_fcl <= 1.2 * exact
    elif exact < -1e-4:
        assert d_fcl <= 0.0


@given(st.lists(st.floats(-0.05, 0.05), min_size=8, max_size=8))
def test_finger_distance_matches_dense_sampling(v):
    a0, a1, b0, b1 = (np.array(v[k:k + 2]) for k in range(0, 8, 2))
    d = float(segment_segment_distance(a0, a1, b0, b1))
    t = np.linspace(0, 1, 401)[:, None]
    pa = a0 + t * (a1 - a0)
    pb = b0 + t * (b1 - b0)
    brute = np.min(np.linalg.norm(pa[:, None] - pb[None], axis=-1))
    assert d <= brute + 1e-12
    assert brute - d < 0.1 * 0.05  # within the sampling resolution
    SCENE.set_object_pose((10.0, 10.0, 0.0))  # object far away
    SCENE.set_static(np.stack([b0, b1])[None])
    _, d_f = SCENE.clearance(np.stack([a0, a1])[None])
    if d > 0.005:
        assert abs(d_f - (d - 0.004)) < 1e-6
    SCENE.set_static(np.zeros((0, 2, 2)))


def test_verify_path_flags_a_path_through_the_object():
    from test_prim_helpers import limit_states, setup

    from gaitopt.core import se2
    from gaitopt.primitives.common import park_configuration
    from gaitopt.primitives.verify import verify_path

    shape, hand, _ = setup()
    ls = limit_states(6)[0]
    f = ls.aux
    park = park_configuration(hand, shape, f)
    g = se2.g(*ls.state.pose)
    base = hand.bases[f, :2, 2]
    us = np.linspace(0, 2 * np.pi, 181)
    pts = se2.transform(g, shape.point(us))
    k = int(np.argmin(np.linalg.norm(pts - base, axis=1)))
    inside = pts[k] + 0.004 * (se2.transform(g, np.zeros(2)) - pts[k]) / np.linalg.norm(
        se2.transform(g, np.zeros(2)) - pts[k])
    th_in = hand.ik(inside, f, 1) if hand.ik(inside, f, 1) is not None else hand.ik(inside, f, -1)
    assert th_in is not None
    path = np.stack([park, 0.5 * (park + th_in), th_in])
    others = [(j, np.asarray(ls.state.theta[j])) for j in range(hand.M) if j != f]
    chk = verify_path(hand, shape, FclScene(shape.a, shape.b, hand.link_radius), f, path,
                      np.asarray(ls.state.pose), others, "free", 5e-4, early_exit=False)
    assert not chk.ok and chk.first_bad >= 0 and chk.min_object <= 0.0
    # and the same path stopped well outside is clear
    chk2 = verify_path(hand, shape, FclScene(shape.a, shape.b, hand.link_radius), f,
                       np.stack([park, park]), np.asarray(ls.state.pose), others, "free", 5e-4)
    assert chk2.ok


def test_verify_path_skipping_agrees_with_the_dense_check():
    """The Lipschitz-skipping verifier returns the dense verifier's PathCheck (verdict,
    first failing sample, sample count; minima up to fcl's tolerance, in practice equal) on
    our planned paths, the paper's straight lines (many collide), and those paths pushed
    towards the object."""
    from test_prim_helpers import limit_states, setup

    from gaitopt.core import se2
    from gaitopt.primitives import FINGER_MOVE, GRASP_SELECT, GraspChoice, Trajectory
    from gaitopt.primitives.paper import cartesian_trajectory
    from gaitopt.primitives.verify import verify_path, verify_path_dense

    shape, hand, db = setup()
    ours = FINGER_MOVE.get("ours")(hand, shape)
    gs = GRASP_SELECT.get("ours")(hand, shape, 45.0, database=db)
    scene = FclScene(shape.a, shape.b, hand.link_radius)
    cases = []
    for ls in limit_states(6):
        others = [(j, np.asarray(ls.state.theta[j])) for j in range(hand.M) if j != ls.aux]
        pose = np.asarray(ls.state.pose)
        g_po = se2.g(*ls.state.pose)
        for u in np.linspace(0.0, 2 * np.pi, 7)[:-1]:
            line = cartesian_trajectory(hand, ls.aux, np.asarray(ls.state.theta[ls.aux]),
                                        se2.transform(g_po, shape.point(u)))
            if line is not None:
                cases.append((ls.aux, line, pose, others, "place"))
        c = gs.select(ls.state, ls.stay, ls.aux, ls.direction)
        if isinstance(c, GraspChoice):
            tr = ours.place(ls.state, ls.aux, c.u, c.elbow)
            if isinstance(tr, Trajectory):
                cases.append((ls.aux, tr.theta, pose, others, "place"))
                bent = tr.theta.copy()
                bent[1:-2, 1] *= 0.9  # towards the object: some samples come too close
                cases.append((ls.aux, bent, pose, others, "place"))
                cases.append((ls.aux, tr.theta[::-1].copy(), pose, others, "free"))
        tl = ours.lift(ls.state, ls.release)
        if isinstance(tl, Trajectory):
            oth = [(j, np.asarray(ls.state.theta[j])) for j in range(hand.M) if j != ls.release]
            cases.append((ls.release, tl.theta, pose, oth, "lift"))
    kinds = {c[4] for c in cases}
    assert {"place", "lift", "free"} <= kinds and len(cases) >= 15
    n_bad = 0
    for finger, path, pose, others, kind in cases:
        for early in (True, False):
            a = verify_path(hand, shape, scene, finger, path, pose, others, kind, 5e-4,
                            early_exit=early)
            b = verify_path_dense(hand, shape, scene, finger, path, pose, others, kind, 5e-4,
                                  early_exit=early)
            assert (a.ok, a.first_bad, a.samples) == (b.ok, b.first_bad, b.samples)
            assert abs(a.min_object - b.min_object) <= GJK_TOL
            assert abs(a.min_fingers - b.min_fingers) <= GJK_TOL or a.min_fingers == b.min_fingers
            # without exact minima (Finger Move's setting) the verdict is still the dense one;
            # the minima are those of the samples measured, never below the dense ones
            c = verify_path(hand, shape, scene, finger, path, pose, others, kind, 5e-4,
                            early_exit=early, exact_minima=False)
            assert (c.ok, c.first_bad, c.samples) == (b.ok, b.first_bad, b.samples)
            assert c.min_object >= b.min_object - GJK_TOL
            assert c.min_fingers >= b.min_fingers - GJK_TOL or c.min_fingers == b.min_fingers
            n_bad += not b.ok
    assert n_bad >= 4  # failing paths were part of the comparison


# ------------------------------------------------------------- the exact second check (#5)

def _random_segments(rng, shape, n):
    """Segments (n, 2, 2) in the body frame starting up to 8 mm outside ``shape`` (some
    inside), up to 2 cm long in any direction."""
    ang = rng.uniform(0.0, 2 * np.pi, n)
    r0 = shape.radius(ang) + rng.uniform(-0.003, 0.008, n)
    p0 = r0[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    dirn = rng.uniform(0.0, 2 * np.pi, n)
    p1 = p0 + rng.uniform(0.0, 0.02, n)[:, None] * np.stack([np.cos(dirn), np.sin(dirn)], 1)
    return np.stack([p0, p1], axis=1)


@given(st.floats(0.05, 0.09), st.floats(1.0, 1.4), st.integers(0, 2**32 - 1))
def test_clearance_lower_bound_never_exceeds_the_exact_distance(a, ba, seed):
    from gaitopt.primitives.collision import clearance_lower_bound

    shape = Ellipse(a, ba * a)
    seg = _random_segments(np.random.default_rng(seed), shape, 200)
    lb = clearance_lower_bound(shape, seg)
    exact = segment_min_signed_distance(shape, seg)
    out = np.isfinite(lb)
    assert np.all(lb[out] <= exact[out] + 1e-12)
    assert np.all(exact[out] > 0.0)  # a finite bound only for segments that stay outside
    # and it is tight within the aspect ratio: (rho - 1) b against a distance <= (rho - 1) a
    assert np.all(lb[out] >= exact[out] / max(ba, 1.0 / ba) - 1e-12)


@given(st.floats(0.05, 0.09), st.floats(0.7, 1.4), st.integers(0, 2**32 - 1),
       st.floats(0.0, 2e-3))
def test_certify_clearance_is_the_exact_comparison(a, ba, seed, need):
    from gaitopt.primitives.collision import certify_clearance

    shape = Ellipse(a, ba * a)
    rng = np.random.default_rng(seed)
    seg = _random_segments(rng, shape, 200)
    exact = segment_min_signed_distance(shape, seg) - 0.002
    needs = need + rng.uniform(-1e-4, 1e-4, 200)
    ok, lower = certify_clearance(shape, seg, 0.002, needs)
    assert np.array_equal(ok, exact >= needs)
    assert np.all(lower <= exact + 1e-12)
    assert np.allclose(lower[~ok], exact[~ok], rtol=0.0, atol=1e-12)  # rejected: exact value


class _NotAnEllipse:
    """A shape that is not an :class:`Ellipse` instance (the generic path of the exact check)."""

    def __init__(self, a, b):
        self._e = Ellipse(a, b)

    def signed_distance(self, p):
        return self._e.signed_distance(p)


def test_certify_clearance_generic_shape_is_conservative():
    from gaitopt.primitives.collision import GENERIC_TOL, certify_clearance

    shape = Ellipse(0.065, 0.08125)
    seg = _random_segments(np.random.default_rng(5), shape, 300)
    exact = segment_min_signed_distance(shape, seg) - 0.002
    ok, lower = certify_clearance(_NotAnEllipse(0.065, 0.08125), seg, 0.002, 5e-4)
    assert np.all(exact[ok] >= 5e-4)  # never clear when the exact clearance is short
    assert np.all(np.abs(lower - exact) < 1e-8)  # golden section: ~1e-9 m
    assert np.array_equal(ok, lower >= 5e-4 + GENERIC_TOL)


def test_certify_clearance_rejects_bad_input():
    import pytest

    from gaitopt.errors import InputError
    from gaitopt.primitives.collision import certify_clearance

    seg = np.array([[[0.1, 0.0], [0.1, 0.01]]])
    assert certify_clearance(SHAPE, seg, 0.002, 5e-4)[0].tolist() == [True]
    for bad in (np.zeros((3, 2)), np.zeros((1, 3, 2)), np.full((1, 2, 2), np.nan)):
        with pytest.raises(InputError):
            certify_clearance(SHAPE, bad, 0.002, 5e-4)
    with pytest.raises(InputError):
        certify_clearance(SHAPE, seg, -0.002, 5e-4)
    with pytest.raises(InputError):
        certify_clearance(SHAPE, seg, 0.002, np.nan)
