"""Finger Move's shared NLPs and its approach check before the solves.

References: a MoveNLP built for one finger and object alone (the shared one must return its
path), and the full fcl check (gaitopt.primitives.verify.verify_path) of the NLP's own
solutions (the approach check must reject only ends whose every solution fails it).
"""

from __future__ import annotations

import numpy as np
from test_prim_helpers import limit_states, setup

from gaitopt.core.hand import default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.primitives import GRASP_SELECT, GraspChoice, Trajectory
from gaitopt.primitives import finger_move as fm
from gaitopt.primitives.common import elbow_of
from gaitopt.primitives.verify import densify, verify_path


def test_one_nlp_serves_every_finger_and_object() -> None:
    _, hand, _ = setup()
    other = Ellipse(0.07, 0.08)
    hand2 = default_hand(other)
    assert not np.array_equal(hand.bases, hand2.bases)
    n1 = fm.shared_nlp(hand, "place", 20, 0)
    b = fm.nlp_builds()
    assert fm.shared_nlp(hand2, "place", 20, 0) is n1 and fm.nlp_builds() == b
    assert fm.shared_nlp(hand, "lift", 20, 0) is not n1


def test_the_shared_nlp_returns_the_path_of_a_fresh_one() -> None:
    """Moves for two objects through one process's shared NLPs equal the moves of NLPs built
    for that call alone (a solve depends only on its arguments)."""
    shape, hand, db = setup()
    gs = GRASP_SELECT.get("ours")(hand, shape, 45.0, database=db)
    ours = fm.OursFingerMove(hand, shape)
    n = 0
    for ls in limit_states(4):
        c = gs.select(ls.state, ls.stay, ls.aux, ls.direction)
        if not isinstance(c, GraspChoice):
            continue
        tr = ours.place(ls.state, ls.aux, c.u, c.elbow)
        if not isinstance(tr, Trajectory):
            continue
        fresh = fm.MoveNLP(hand, "place", ours.K, tr.info["nlp_n_static"])
        th0 = np.asarray(ls.state.theta[ls.aux], float)
        v, tK = tr.theta[-2], tr.theta[-1]
        guess = fm._guess(th0, v, tK, ours.K, "place")
        path, _, _ = fresh.solve(th0, v, tK, np.asarray(ls.state.pose, float),
                                 ours._near_segments(ls.state, ls.aux), tr.info["nlp_margin"],
                                 guess, fm._geometry(hand, shape, ls.aux))
        if tr.info["solves"] == 1:  # the first attempt passed: the same solve, the same path
            assert path is not None and np.array_equal(path, tr.theta)
            n += 1
    assert n >= 2


def test_the_approach_check_rejects_only_ends_that_fail_the_full_check() -> None:
    """With a large stated margin many approaches fail; for every place end pair the NLP is
    solved anyway and its solution checked in full: a rejected pair never has a passing
    solution, and a solution failing inside the approach interval was rejected first."""
    shape, hand, db = setup()
    gs = GRASP_SELECT.get("ours")(hand, shape, 45.0, database=db)
    ours = fm.OursFingerMove(hand, shape, margin=2.5e-3, nlp_margins=(3e-3,))
    rejected = passed = 0
    for ls in limit_states(6):
        c = gs.select(ls.state, ls.stay, ls.aux, ls.direction)
        if not isinstance(c, GraspChoice):
            continue
        finger = ls.aux
        th0 = np.asarray(ls.state.theta[finger], float)
        pose = np.asarray(ls.state.pose, float)
        statics = [(k, np.asarray(ls.state.theta[k])) for k in range(hand.M) if k != finger]
        static = ours._near_segments(ls.state, finger)
        nlp = ours._nlp("place", len(static))
        for u in c.u + np.linspace(-0.3, 0.3, 3):
            for e in (elbow_of(th0), -elbow_of(th0)):
                cfg = fm.approach_configs(hand, shape, finger, pose, float(u), e, ours.d_app)
                if cfg is None:
                    continue
                th_c, th_a = cfg
                via = fm._wrap_near(th_a, float(th0[0]))
                thK = fm._wrap_near(th_c, float(via[0]))
                ok = ours._approach_clear(ls.state, finger, via, thK, statics)
                path, _, _ = nlp.solve(th0, via, thK, pose, static, 3e-3,
                                       fm._guess(th0, via, thK, ours.K, "place"),
                                       ours._geom[finger])
                if path is None:
                    continue
                chk = verify_path(hand, shape, ours.scene, finger, path, pose, statics,
                                  "place", ours.margin)
                if not ok:
                    rejected += 1
                    assert not chk.ok
                else:
                    passed += 1
                    if not chk.ok:  # then not inside the approach interval
                        _, seg = densify(path, hand, 0.25 * hand.link_radius)
                        assert seg[chk.first_bad] != ours.K - 2
    assert rejected >= 3 and passed >= 3  # both verdicts were part of the comparison
