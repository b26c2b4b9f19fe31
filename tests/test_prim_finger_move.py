"""Finger Move, ours (casadi/IPOPT + fcl) and the paper's straight line.

Every returned path of ours is re-checked here independently of fcl: the exact signed distance
of the core (Eberly closest point, minimized along each link) at every knot and at three
points inside every knot interval, the approach segment excluded as in the verifier.
"""

import math

import numpy as np
import pytest
from test_prim_helpers import limit_states, setup

from gaitopt.core import se2
from gaitopt.core.hand import segment_min_signed_distance
from gaitopt.errors import InputError
from gaitopt.primitives import FINGER_MOVE, GRASP_SELECT, GraspChoice, MoveFailure, Trajectory
from gaitopt.primitives.paper import cartesian_trajectory, lspb
from gaitopt.primitives.verify import densify


@pytest.fixture(scope="module")
def movers():
    shape, hand, db = setup()
    return (FINGER_MOVE.get("ours")(hand, shape), FINGER_MOVE.get("paper")(hand, shape),
            GRASP_SELECT.get("ours")(hand, shape, 45.0, database=db))


def _exact_check(hand, shape, tr, state, margin):
    """Independent clearance check with the core's exact signed distance (not fcl)."""
    # spot checks: every knot and three points inside every knot interval (fcl did the dense one)
    th, seg = densify(tr.theta, hand, math.inf)
    fr = np.array([0.25, 0.5, 0.75])[:, None]
    inner = [tr.theta[k] + fr * (tr.theta[k + 1] - tr.theta[k]) for k in range(len(tr.theta) - 1)]
    th = np.vstack([th, *inner])
    seg = np.concatenate([seg, np.repeat(np.arange(len(tr.theta) - 1), 3)])
    approach = {"place": len(tr.theta) - 2, "lift": 0}[tr.kind]
    r = hand.link_radius
    keep = seg != approach
    g_op = se2.g_inv(se2.g(*state.pose))
    segs = np.concatenate([hand.capsules(t, tr.finger) for t in th[keep]])  # (2N, 2, 2)
    d = segment_min_signed_distance(shape, se2.transform(g_op, segs)) - r  # one batched call
    worst = float(d.min())
    return worst >= margin - 1e-6, worst


def test_place_and_lift_are_clear_and_end_where_asked(movers):
    shape, hand, _ = setup()
    ours, _, gs = movers
    n_place = n_lift = 0
    for ls in limit_states(6):
        if n_lift >= 3:
            break
        c = gs.select(ls.state, ls.stay, ls.aux, ls.direction)
        if not isinstance(c, GraspChoice):
            continue
        tr = ours.place(ls.state, ls.aux, c.u, c.elbow)
        assert isinstance(tr, Trajectory), tr
        n_place += 1
        assert tr.collision_free and tr.min_clearance >= tr.margin
        assert np.allclose(tr.theta[0], ls.state.theta[ls.aux])
        x = se2.transform(se2.g(*ls.state.pose), shape.point(c.u))
        assert np.allclose(hand.fk(tr.end, ls.aux), x, atol=1e-9)
        ok, worst = _exact_check(hand, shape, tr, ls.state, tr.margin)
        assert ok, worst
        # three-finger grasp, then lift the released finger
        th = np.array(ls.state.theta)
        th[ls.aux] = tr.end
        p = np.array(ls.state.p)
        p[ls.aux] = True
        u = np.array(ls.state.u)
        u[ls.aux] = c.u
        st3 = ls.state.with_(theta=th, p=p, u=u)
        tl = ours.lift(st3, ls.release)
        if isinstance(tl, MoveFailure):
            assert tl.reason in ("collides", "infeasible", "unreachable") and tl.detail
            continue
        n_lift += 1
        assert np.allclose(tl.theta[0], st3.theta[ls.release])
        dpark = tl.end - ours.park(ls.release)
        assert np.allclose(np.arctan2(np.sin(dpark), np.cos(dpark)), 0.0, atol=1e-9)
        assert not hand.ws_limit(tl.end)
        ok, worst = _exact_check(hand, shape, tl, st3, tl.margin)
        assert ok, worst
    assert n_place >= 3 and n_lift >= 2
    # the NLPs were built once per (finger, kind, nearby segments) and re-solved
    assert len(ours._nlps) <= 2 * hand.M * 5


def test_unreachable_target_is_a_typed_failure(movers):
    shape, hand, _ = setup()
    ours, paper, _ = movers
    ls = limit_states(6)[0]
    # the point of the object farthest from the aux finger's base
    base = hand.bases[ls.aux, :2, 2]
    g = se2.g(*ls.state.pose)
    us = np.linspace(0, 2 * np.pi, 73)
    far = us[np.argmax(np.linalg.norm(se2.transform(g, shape.point(us)) - base, axis=1))]
    res = ours.place(ls.state, ls.aux, float(far))
    assert isinstance(res, MoveFailure) and res.reason == "unreachable"
    res = paper.place(ls.state, ls.aux, float(far))
    assert isinstance(res, MoveFailure) and res.reason == "unreachable"
    with pytest.raises(InputError, match="elbow"):
        ours.place(ls.state, ls.aux, 0.0, elbow=2)
    with pytest.raises(InputError, match="finger"):
        ours.lift(ls.state, ls.aux)  # not in contact


def test_paper_cartesian_trajectory_is_a_straight_lspb_line():
    _, hand, _ = setup()
    s = lspb(50)
    assert s[0] == 0 and s[-1] == pytest.approx(1.0) and np.all(np.diff(s) >= 0)
    # trapezoid: constant speed in the middle third
    v = np.diff(s)
    assert np.allclose(v[20:28], v[24], rtol=1e-9)
    th0 = np.array([0.3, 1.2])
    p0 = hand.fk(th0, 0)
    base = hand.bases[0, :2, 2]
    p1 = base + 0.85 * (p0 - base) + np.array([0.001, -0.001])  # toward the base: in reach
    traj = cartesian_trajectory(hand, 0, th0, p1, 50)
    assert traj is not None
    pts = np.array([hand.fk(t, 0) for t in traj])
    d = p1 - p0
    cross = (pts[:, 0] - p0[0]) * d[1] - (pts[:, 1] - p0[1]) * d[0]
    assert np.allclose(cross, 0.0, atol=1e-12)
    assert np.allclose(traj[0], th0) and np.allclose(pts[-1], p1)
    assert np.all(traj[:, 1] > 0)  # kept the initial elbow branch


def test_fast_nlp_build_is_the_same_nlp():
    """MoveNLP built through the per-configuration SX function (the default) against the
    scalar-by-scalar build it replaces: the same constraint and objective values, and IPOPT
    returns the same path from the same problem."""
    from gaitopt.primitives.finger_move import MoveNLP, approach_configs

    shape, hand, db = setup()
    gs = GRASP_SELECT.get("ours")(hand, shape, 45.0, database=db)
    for ls in limit_states(6):
        c = gs.select(ls.state, ls.stay, ls.aux, ls.direction)
        if isinstance(c, GraspChoice):
            break
    assert isinstance(c, GraspChoice)
    static = np.concatenate([hand.capsules(ls.state.theta[j], j) for j in range(hand.M)
                             if j != ls.aux])
    from gaitopt.primitives.finger_move import _geometry

    fast = MoveNLP(hand, "place", 20, len(static), fast_build=True)
    slow = MoveNLP(hand, "place", 20, len(static), fast_build=False)
    assert fast.lbg.shape == slow.lbg.shape
    rng = np.random.default_rng(0)
    geom = _geometry(hand, shape, ls.aux)
    pv = np.concatenate([rng.normal(size=10), geom, static.reshape(-1)])
    for _ in range(5):
        xv = rng.normal(size=2 * fast.nf)
        np.testing.assert_allclose(np.asarray(fast.g_fun(xv, pv)), np.asarray(slow.g_fun(xv, pv)),
                                   rtol=1e-13, atol=1e-12)
        assert float(fast.f_fun(xv, pv)) == pytest.approx(float(slow.f_fun(xv, pv)), rel=1e-14)
    th0 = np.asarray(ls.state.theta[ls.aux])
    cfg = approach_configs(hand, shape, ls.aux, np.asarray(ls.state.pose), c.u, c.elbow,
                           hand.link_radius + 2e-3)
    assert cfg is not None
    th_c, th_a = cfg
    s = np.linspace(0.0, 1.0, 19)[:, None]
    guess = np.vstack([th0 + s * (th_a - th0), th_c[None]])
    a = fast.solve(th0, th_a, th_c, np.asarray(ls.state.pose), static, 1e-3, guess, geom)
    b = slow.solve(th0, th_a, th_c, np.asarray(ls.state.pose), static, 1e-3, guess, geom)
    assert a[1] == b[1]
    assert (a[0] is None) == (b[0] is None)
    if a[0] is not None:
        np.testing.assert_allclose(a[0], b[0], atol=1e-9)


def test_shared_nlp_is_built_once_per_link_geometry():
    """The NLP's graph holds only the links (lengths, radius, fold-back limit): every finger
    and object shares it, other links get their own."""
    from gaitopt.core.hand import Hand, default_hand
    from gaitopt.core.shapes import Ellipse
    from gaitopt.primitives.finger_move import nlp_builds, shared_nlp

    _, hand, _ = setup()
    n0 = nlp_builds()
    a = shared_nlp(hand, "lift", 20, 2)
    other = Ellipse(0.07, 0.077)
    b = shared_nlp(default_hand(other), "lift", 20, 2)
    assert a is b  # another object and base placement: the same NLP
    longer = Hand(hand.bases, len1=hand.len1 * 1.1, len2=hand.len2)
    c = shared_nlp(longer, "lift", 20, 2)
    assert c is not a
    assert nlp_builds() - n0 <= 2
