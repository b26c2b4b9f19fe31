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
