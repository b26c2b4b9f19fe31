"""Finger Move lift from an exact link-collision limit (the retreat rule).

The state below is the one the closed-loop executor reached at step 10 of
``run(RunConfig(plant="kinematic", limit_early_deg=0.0))``: finger 2 is released at its exact
COLLISION_DETECT limit (link 2's centre-line touches the ellipse, so its capsule overlaps the
object along a stretch of the link). Before the retreat rule every lift path from it failed the
fcl check ("collides"). The checks here use the core's exact signed distance
(``Hand.link_clearance``) on a sampling four times denser than the verifier's, and fcl through
the trajectory's own verdict.
"""

import numpy as np
import pytest
from test_prim_helpers import setup

from gaitopt.core import se2
from gaitopt.core.hand import segment_min_signed_distance
from gaitopt.primitives import FINGER_MOVE, HandState, Trajectory
from gaitopt.primitives.common import contact_u, elbow_of
from gaitopt.primitives.finger_move import approach_configs
from gaitopt.primitives.retreat import retreat_rule
from gaitopt.primitives.verify import densify, verify_path

THETA = [[1.0675057850670933, -0.6649314353638197], [-5.740330861822724, -1.199519768286152],
         [-5.448579483262488, -2.224626618888657]]
POSE = (0.0, 0.0, 0.34251827684004166)
U = [0.7853965926011216, 3.2269279342072985, 5.474605392060506]
FINGER = 2


@pytest.fixture(scope="module")
def limit_case():
    shape, hand, _ = setup()
    state = HandState(np.array(THETA), np.ones(3, bool), POSE, np.array(U))
    return shape, hand, state


def test_the_state_is_at_an_exact_link_collision_limit(limit_case):
    shape, hand, state = limit_case
    c = hand.link_clearance(state.theta[FINGER], FINGER, shape, state.pose)
    # link 2's centre-line touches the object (within a few micrometres), and link 1 passes
    # closer than a radius: both capsules overlap the object at the start of any lift
    assert abs(c[1]) < 1e-5 and 0.0 < c[0] < hand.link_radius


def test_lift_from_a_link_collision_limit_retreats_monotonically(limit_case):
    shape, hand, state = limit_case
    ours = FINGER_MOVE.get("ours")(hand, shape)
    tr = ours.lift(state, FINGER)
    assert isinstance(tr, Trajectory), tr
    assert tr.collision_free and tr.min_clearance >= tr.margin
    assert np.allclose(tr.theta[0], state.theta[FINGER])
    r = hand.link_radius
    # the retreat interval, 4x denser than the verifier samples it
    step = 0.25 * r / 4
    th, _ = densify(tr.theta[:2], hand, step)
    c = np.array([hand.link_clearance(t, FINGER, shape, state.pose) for t in th]) - r
    best = np.maximum.accumulate(c, axis=0)
    # never below the best reached so far (or margin) by more than the verifier's resolution:
    # the verifier's samples are <= r/4 of finger motion apart, and the distance is 1-Lipschitz
    assert np.all(c[1:] >= np.minimum(best[:-1], tr.margin) - 0.125 * r - 1e-9)
    # the link axes never go deeper than they started (no pushing into the object)
    assert np.all(c[:, 1] + r >= min(c[0, 1] + r, 0.0) - 0.125 * r - 1e-9)
    assert np.all(c[-1] >= tr.margin - 1e-9)  # the retreat knot is clear
    # from the retreat knot on, every capsule clears the object by the margin (exact distance)
    th2, _ = densify(tr.theta[1:], hand, 0.25 * r)
    g_op = se2.g_inv(se2.g(*state.pose))
    segs = np.concatenate([hand.capsules(t, FINGER) for t in th2])
    d = segment_min_signed_distance(shape, se2.transform(g_op, segs)) - r
    assert float(d.min()) >= tr.margin - 1e-6


def test_the_straight_normal_retreat_breaks_the_rule(limit_case):
    """The old retreat (along the contact normal) swings link 2's axis into the object: the
    verifier must reject it inside the retreat interval, and the rule on exact clearances too."""
    shape, hand, state = limit_case
    ours = FINGER_MOVE.get("ours")(hand, shape)
    th0 = state.theta[FINGER]
    u = contact_u(shape, hand, state, FINGER)
    cfg = approach_configs(hand, shape, FINGER, np.asarray(state.pose), u, elbow_of(th0),
                           ours.d_app)
    assert cfg is not None
    path = np.array([th0, cfg[1], ours.park(FINGER)])
    others = [(k, state.theta[k]) for k in range(3) if k != FINGER]
    chk = verify_path(hand, shape, ours.scene, FINGER, path, np.asarray(state.pose), others,
                      "lift", ours.margin)
    n_retreat = int(np.count_nonzero(densify(path, hand, 0.25 * hand.link_radius)[1] == 0))
    assert not chk.ok and 0 < chk.first_bad < n_retreat
    th, _ = densify(path[:2], hand, 0.25 * hand.link_radius)
    c = np.array([hand.link_clearance(t, FINGER, shape, state.pose) for t in th])
    assert c[:, 1].min() < c[0, 1] - 1e-6  # the axis does go deeper than it started
    assert retreat_rule(c - hand.link_radius, ours.margin) > 0


def test_retreat_rule_by_hand():
    m = 1e-3
    ok = np.array([[-2e-3, 5e-3], [-1e-3, 5e-3], [0.5e-3, 4e-3], [2e-3, 3e-3]])
    assert retreat_rule(ok, m) == -1
    dip = ok.copy()
    dip[2, 0] = -1.5e-3  # back deeper than the best reached (-1e-3)
    assert retreat_rule(dip, m) == 2
    relapse = np.array([[0.0, 5e-3], [2e-3, 5e-3], [0.5e-3, 5e-3], [2e-3, 5e-3]])
    assert retreat_rule(relapse, m) == 2  # was clear (>= m), fell below m
    short = ok.copy()
    short[-1, 0] = 0.9e-3
    assert retreat_rule(short, m) == len(short) - 1  # only the end is short of the margin
