"""Grasp Select, ours and the paper's: FC by the independent LP check, reachability, the
re-solve without recompilation, optimality against a brute force measured by Manipulate."""

import math

import numpy as np
import pytest
from test_prim_helpers import limit_states, setup

from gaitopt.bench.primitives import brute_force_best, measured_rotation
from gaitopt.core import se2
from gaitopt.core.fc import is_force_closure, is_force_closure_lp
from gaitopt.errors import InputError
from gaitopt.primitives import GRASP_SELECT, GraspChoice, GraspFailure
from gaitopt.primitives.grasp_select import UncertaintyModel
from gaitopt.primitives.paper import paper_stay


@pytest.fixture(scope="module")
def selectors():
    shape, hand, db = setup()
    return (GRASP_SELECT.get("ours")(hand, shape, 45.0, database=db),
            GRASP_SELECT.get("paper")(hand, shape, 45.0, database=db))


def test_every_choice_is_fc_reachable_and_near_the_brute_force_best(selectors):
    shape, hand, db = setup()
    ours, paper = selectors
    progs = [lp.problem._cache.param_prog for lp in ours.lps]
    assert all(p is not None for p in progs)  # every LP size compiled up front
    got, best_all, n_choice = [], [], 0
    for ls in limit_states(6):
        for gs in (ours, paper):
            c = gs.select(ls.state, ls.stay, ls.aux, ls.direction)
            if not isinstance(c, GraspChoice):
                assert isinstance(c, GraspFailure) and c.reason
                continue
            n_choice += 1
            assert (c.aux, c.stay, c.release) == (ls.aux, ls.stay, ls.release)
            # FC: Proposition 1 and the independent LP test of core
            assert is_force_closure(ls.u_stay, c.u, shape, 45.0)
            pts = np.stack([shape.point(ls.u_stay), shape.point(c.u)])
            nrm = np.stack([shape.normal(ls.u_stay), shape.normal(c.u)])
            assert is_force_closure_lp(pts, nrm, 45.0)
            # the joint target puts the fingertip on the chosen body point
            x = se2.transform(se2.g(*ls.state.pose), shape.point(c.u))
            assert np.allclose(hand.fk(c.theta_target, c.aux), x, atol=1e-9)
            assert np.allclose(c.point, x, atol=1e-12)
        c = ours.select(ls.state, ls.stay, ls.aux, ls.direction)
        best, n = brute_force_best(hand, shape, db, ls, math.radians(1.0), 8)
        if n == 0:
            continue
        best_all.append(best)
        got.append(measured_rotation(hand, shape, ls, c.u, c.theta_target)
                   if isinstance(c, GraspChoice) else 0.0)
    assert n_choice >= 4
    # cvxpy reused the same canonicalization for every selection (no recompilation)
    assert all(lp.problem._cache.param_prog is p for lp, p in zip(ours.lps, progs, strict=True))
    got_a, best_a = np.array(got), np.array(best_all)
    assert len(got_a) >= 3
    assert np.all(got_a <= best_a + math.radians(0.05))  # brute force really is an upper bound
    assert np.mean(got_a / best_a) >= 0.9


def test_typed_failures_and_bad_input(selectors):
    shape, hand, _ = setup()
    ours, _ = selectors
    ls = limit_states(6)[0]
    with pytest.raises(InputError, match="aux"):
        ours.select(ls.state, ls.stay, ls.stay, ls.direction)
    with pytest.raises(InputError, match="direction"):
        ours.select(ls.state, ls.stay, ls.aux, 0)
    with pytest.raises(InputError, match="aux"):
        ours.select(ls.state, ls.stay, ls.release, 1)  # release is in contact
    # the stay finger limited itself (the release finger's side of the limit): typed failure
    c = ours.select(ls.state, ls.release, ls.aux, ls.direction)
    assert isinstance(c, GraspFailure) and c.reason in ("stay_limited", "none_reachable",
                                                         "no_fc_target")
    # friction so low that the database has no target at all
    low = GRASP_SELECT.get("ours")(hand, shape, 2.0)
    c = low.select(ls.state, ls.stay, ls.aux, ls.direction)
    assert isinstance(c, GraspFailure) and c.reason == "no_fc_target"
    assert "mu = 2.0" in c.detail


def test_uncertainty_model_is_fixed_and_validated():
    a = UncertaintyModel(n_scenarios=5, seed=3).sample()
    b = UncertaintyModel(n_scenarios=5, seed=3).sample()
    assert np.array_equal(a, b) and np.all(a[0] == 0.0) and a.shape == (5, 5)
    with pytest.raises(InputError, match="sigma_phi"):
        UncertaintyModel(sigma_phi=-1.0).sample()


def test_paper_heuristic_takes_leftmost_or_rightmost(selectors):
    _, paper = selectors
    for ls in limit_states(6):
        feas = paper.feasible_list(ls.state, ls.stay, ls.aux)
        c = paper.select(ls.state, ls.stay, ls.aux, ls.direction)
        if not feas:
            assert isinstance(c, GraspFailure)
            continue
        xs = [f[1][0] for f in feas]
        want = min(xs) if ls.direction > 0 else max(xs)
        assert c.point[0] == pytest.approx(want)
    assert paper_stay(np.array([True, True, False]), (0, 1)) == 1
    assert paper_stay(np.array([True, False, False]), (0, 1)) == 1
    assert paper_stay(np.array([False, True, False]), (0, 1)) == 0
