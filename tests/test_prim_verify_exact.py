"""verify_path's exact second check: fcl's GJK over-reports link-object distances, so a path
fcl calls clear may penetrate the margin; the exact segment-ellipse clearance must veto it."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitopt.core import se2
from gaitopt.core.hand import Hand, default_hand, segment_min_signed_distance
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError
from gaitopt.primitives.collision import GJK_TOL, FclScene
from gaitopt.primitives.verify import densify, verify_path, verify_path_dense

MARGIN = 5e-4

# Found by a seeded random search (default_rng(0), 20000 configurations of the default hand)
# and a hill climb towards the object: link 1 of finger 2 lies 0.28 mm from the a = .05,
# b = .07 ellipse, fcl reports 1.08 mm (python-fcl 0.7.0.11). fcl's error is local in theta_1
# (~3e-5 rad wide) but link 1 does not depend on theta_2, so the whole distal sweep below has it.
BAD_SHAPE = (0.05, 0.07)
BAD_FINGER = 2
BAD_TH1 = 1.5712589863319608
BAD_POSE = np.array([0.006664609103343655, -0.0014584511832620077, -1.8234578600921025])
BAD_PATH = np.array([[BAD_TH1, -1.2], [BAD_TH1, -0.3]])


def _exact_link_clearances(hand, shape, finger, theta, pose):
    """Exact capsule clearances (N, 2) (m) of ``finger`` at ``theta`` (N, 2), object at pose."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    out = []
    for th in theta:
        caps = hand.capsules(th, finger) - pose[:2]
        body = caps @ np.array([[c, -s], [s, c]])  # R^T p as row vectors
        out.append(segment_min_signed_distance(shape, body) - hand.link_radius)
    return np.array(out)


def test_fcl_over_report_case_is_rejected():
    shape = Ellipse(*BAD_SHAPE)
    hand = default_hand(shape)
    scene = FclScene(shape.a, shape.b, hand.link_radius)
    th, _ = densify(BAD_PATH, hand, 0.25 * hand.link_radius)
    exact = _exact_link_clearances(hand, shape, BAD_FINGER, th, BAD_POSE)
    assert exact[:, 0].max() < MARGIN  # link 1 penetrates the margin at every sample
    assert exact[:, 1].min() > MARGIN  # link 2 is clear
    scene.set_object_pose(BAD_POSE)
    d_fcl = min(scene.clearance(hand.capsules(t, BAD_FINGER))[0] for t in th)
    # the case exercises the bug: fcl alone calls every sample clear
    assert d_fcl >= MARGIN + GJK_TOL, f"fcl now gets this case right ({d_fcl}): find a new one"
    for fn in (verify_path, verify_path_dense):
        for early in (True, False):
            chk = fn(hand, shape, scene, BAD_FINGER, BAD_PATH, BAD_POSE, [], "free", MARGIN,
                     early_exit=early)
            assert not chk.ok and chk.first_bad == 0, (fn.__name__, early, chk)


# ---------------------------------------------------------------- property: clear => exact clear

N_BOUNDARY = 20_000


def _sampled_clearance(a, b, radius, seg_body):
    """Independent capsule clearance (m) of segments ``seg_body`` (S, 2, 2) in the body frame:
    ``N_BOUNDARY`` boundary points ``(a cos u, b sin u)``, brute-force point-segment distance,
    minus ``radius``; ``-inf`` when an end lies inside the ellipse. The boundary points are a
    subset of the boundary, so for a segment outside this is never below the true clearance and
    at most ``h / 2`` above it, ``h = 2 pi max(a, b) / N_BOUNDARY`` <= 4e-5 m the largest gap
    between neighbouring points: it can only miss a violation shallower than ``h / 2``."""
    u = np.linspace(0.0, 2.0 * np.pi, N_BOUNDARY, endpoint=False)
    q = np.stack([a * np.cos(u), b * np.sin(u)], axis=-1)  # (B, 2)
    p0, p1 = seg_body[:, 0], seg_body[:, 1]
    d = p1 - p0
    dd = np.maximum(np.einsum("si,si->s", d, d), 1e-300)
    t = np.clip(np.einsum("sbi,si->sb", q[None] - p0[:, None], d) / dd[:, None], 0.0, 1.0)
    foot = p0[:, None] + t[..., None] * d[:, None]
    dist = np.linalg.norm(q[None] - foot, axis=-1).min(axis=1) - radius
    ends = np.concatenate([p0, p1])
    inside = (ends[:, 0] / a) ** 2 + (ends[:, 1] / b) ** 2 < 1.0
    inside = inside[: len(p0)] | inside[len(p0):]
    return np.where(inside, -np.inf, dist)


def _hand(shape):
    """The default hand, or where the object is too elongated for one (``b - a`` above ~26 mm)
    the same layout with the bases 10 mm outside the swept disc (the verifier needs no reach)."""
    try:
        return default_hand(shape)
    except InputError:
        R = shape.r_max + 0.01
        psi = np.pi / 2 + 2 * np.pi * np.arange(3) / 3
        return Hand(np.stack([se2.g(R * np.cos(p), R * np.sin(p), p + np.pi) for p in psi]))


def _near_path(a, ba, finger, th1, th2, dth1, dth2, phi, gap):
    """A two-knot path of ``finger`` of :func:`_hand` of the ellipse ``(a, ba a)``, the object
    at angle ``phi`` translated so that the first knot's nearer link has exact clearance
    ``gap`` (m): moved along the outward normal at the closest boundary point, which changes
    that distance by the move. Returns ``(shape, hand, path (2, 2), pose (3,))``."""
    shape = Ellipse(a, ba * a)
    hand = _hand(shape)
    th = np.array([th1, th2])
    c, s = np.cos(phi), np.sin(phi)
    R = np.array([[c, -s], [s, c]])
    body = hand.capsules(th, finger) @ R  # R^T p: the object at (0, 0, phi)
    ts = np.linspace(0.0, 1.0, 401)
    pts = body[:, :1] + ts[None, :, None] * (body[:, 1:] - body[:, :1])  # (2, T, 2)
    sd = shape.signed_distance(pts)
    k = np.unravel_index(np.argmin(sd), sd.shape)
    _, u = shape.closest_point(pts[k])
    out = -shape.normal(u) @ R.T  # outward normal, palm frame
    shift = (sd[k] - hand.link_radius - gap) * out
    pose = np.array([shift[0], shift[1], phi])
    return shape, hand, np.stack([th, th + np.array([dth1, dth2])]), pose


def _check_clear_implies_exact(a, ba, finger, th1, th2, dth1, dth2, phi, gap):
    shape, hand, path, pose = _near_path(a, ba, finger, th1, th2, dth1, dth2, phi, gap)
    scene = FclScene(shape.a, shape.b, hand.link_radius)
    verdicts = [fn(hand, shape, scene, finger, path, pose, [], "free", MARGIN).ok
                for fn in (verify_path, verify_path_dense)]
    assert verdicts[0] == verdicts[1]
    if verdicts[0]:
        th, _ = densify(path, hand, 0.25 * hand.link_radius)
        c, s = np.cos(pose[2]), np.sin(pose[2])
        caps = np.stack([hand.capsules(t, finger) for t in th]) - pose[:2]
        body = (caps @ np.array([[c, -s], [s, c]])).reshape(-1, 2, 2)
        indep = _sampled_clearance(shape.a, shape.b, hand.link_radius, body)
        assert indep.min() >= MARGIN, (indep.min(), pose, path)


_ARGS = (st.floats(0.05, 0.09), st.floats(1.0, 1.4), st.integers(0, 2),
         st.floats(-np.pi, np.pi), st.floats(-2.8, 2.8), st.floats(-0.3, 0.3),
         st.floats(-0.3, 0.3), st.floats(-np.pi, np.pi), st.floats(-2e-4, 2e-3))


@given(*_ARGS)
def test_clear_verdict_implies_exact_clearance(a, ba, finger, th1, th2, dth1, dth2, phi, gap):
    _check_clear_implies_exact(a, ba, finger, th1, th2, dth1, dth2, phi, gap)


@pytest.mark.slow
@settings(max_examples=3000)
@given(*_ARGS)
def test_clear_verdict_implies_exact_clearance_many(a, ba, finger, th1, th2, dth1, dth2, phi,
                                                    gap):
    _check_clear_implies_exact(a, ba, finger, th1, th2, dth1, dth2, phi, gap)
