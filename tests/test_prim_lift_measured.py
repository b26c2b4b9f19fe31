"""A lift from a measured contact that sits just past the model's link-collision limit.

A physical plant leaves a finger a fraction of a millimetre off the model's geometry, so a
finger stopped 1.5 deg before its COLLISION_DETECT limit can still measure as past it. The
state below is the one pybullet measured on Table II 6.1 (mu = 30 deg, a = b = .08 m, the
default hand) when finger 0 was to be lifted at 11.9 deg: COLLISION_DETECT holds at the start
(link capsules 1.5 and 2.0 mm into the object: link 2's axis touches it). The retreat may not
leave the limit at once; it must not go deeper (the retreat rule) and, once clear, stay clear.
"""

from __future__ import annotations

import numpy as np

from gaitopt.core.hands import HANDS
from gaitopt.core.shapes import Ellipse
from gaitopt.primitives.collision import FclScene
from gaitopt.primitives.finger_move import OursFingerMove
from gaitopt.primitives.retreat import link_clearances
from gaitopt.primitives.state import HandState, Trajectory
from gaitopt.primitives.verify import verify_path_dense

SHAPE = Ellipse(0.08, 0.08)
THETA = np.array([[0.5973285407578315, -2.195768365285237],
                  [-5.152961390246198, -1.0268241469631583],
                  [-5.20661463814419, -1.8746032380367577]])
POSE = np.array([0.0001707908768042372, -0.0002065435510216965, 0.20788406101234794])
U = np.array([1.3493900798342138, 3.212538364071384, 5.421920836104765])


def test_a_lift_from_just_past_the_collision_limit_retreats_and_stays_clear():
    hand = HANDS.get("default")(SHAPE, 3, 30.0)
    state = HandState(THETA, np.ones(3, dtype=bool), POSE, U)
    # the premise: the measured start is past the model's limit, by overlap of the capsules
    assert hand.collision_detect(THETA[0], 0, SHAPE, POSE)
    c0 = link_clearances(hand, SHAPE, 0, THETA[:1], POSE)[0]
    assert np.all(c0 < 0) and np.all(c0 > -hand.link_radius - 1e-4)
    traj = OursFingerMove(hand, SHAPE).lift(state, 0)
    assert isinstance(traj, Trajectory), traj
    path = np.asarray(traj.theta)
    # an independent check of the path: the dense fcl reference clears it
    others = [(k, THETA[k]) for k in (1, 2)]
    scene = FclScene(SHAPE.a, SHAPE.b, hand.link_radius)
    chk = verify_path_dense(hand, SHAPE, scene, 0, path, POSE, others, "lift", 5e-4,
                            early_exit=False)
    assert chk.ok
    # once the limit clears it stays clear, and the clearance never falls below the start's
    from gaitopt.primitives.verify import densify
    th, _ = densify(path, hand, 0.25 * hand.link_radius)
    cd = np.array([hand.collision_detect(t, 0, SHAPE, POSE) for t in th])
    first_clear = int(np.argmin(cd))
    assert not cd[first_clear] and not cd[first_clear:].any()
    c = link_clearances(hand, SHAPE, 0, th, POSE)
    assert np.all(c.min(axis=1) >= c0.min() - 1e-9)


#: the state pybullet measured on Table II 2.1 (mu = 40 deg, a = .07, b = .077 m, the default
#: hand) when finger 2 was to be lifted at 380.6 deg: its start is clear (link 1 at +1.1 mm),
#: but every 20-knot path IPOPT returns cuts the object between knots
THETA_21 = np.array([[1.078803906412597, -0.6633222692240656],
                     [-5.34040430509062, -1.4170067054083975],
                     [-5.39052910804829, -2.2005920792481306]])
POSE_21 = np.array([0.00015239539419357803, -4.202008714438182e-05, 6.6418364796674085])
U_21 = np.array([0.8714185184141947, 3.138485479199016, 5.366248054327157])


def test_a_lift_whose_coarse_paths_cut_the_object_between_knots_is_solved_finer():
    """With the 20-knot NLP alone (``K_fine=None``) every solution fails the fcl check; with
    the finer retry the lift returns a path that the dense fcl reference clears."""
    shape = Ellipse(0.07, 0.077)
    hand = HANDS.get("default")(shape, 3, 40.0)
    state = HandState(THETA_21, np.ones(3, dtype=bool), POSE_21, U_21)
    coarse = OursFingerMove(hand, shape, K_fine=None).lift(state, 2)
    assert not isinstance(coarse, Trajectory) and coarse.reason == "collides"
    fine = OursFingerMove(hand, shape).lift(state, 2)
    assert isinstance(fine, Trajectory), fine
    assert fine.info["nlp_K"] == 40
    scene = FclScene(shape.a, shape.b, hand.link_radius)
    chk = verify_path_dense(hand, shape, scene, 2, np.asarray(fine.theta), POSE_21,
                            [(k, THETA_21[k]) for k in (0, 1)], "lift", 5e-4, early_exit=False)
    assert chk.ok
