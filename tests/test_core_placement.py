"""Base-placement study (gaitopt.core.placement): the score's pieces against independent
computations, the facts that fix the search space, and the optimized placement vs the default."""

import math

import numpy as np
import pytest

from gaitopt.core import placement as P
from gaitopt.core.feasible import holdable
from gaitopt.core.hand import base_radius_window, default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError

# Table II geometries (a, b/a)
TABLE_II = [(0.06, 1.3), (0.07, 1.1), (0.08, 1.1), (0.065, 1.25), (0.08, 1.0)]


def test_margins_equal_primitives_closed_form():
    # placement restates limits.finger_margins (to keep cvxpy/casadi out of gaitopt.core)
    from gaitopt.primitives.limits import finger_margins

    E = Ellipse(0.065, 1.25 * 0.065)
    hand = default_hand(E)
    u = np.linspace(0.0, 2 * np.pi, 37)[:, None]
    phi = np.linspace(0.0, 2 * np.pi, 29)[None, :]
    for i in range(3):
        for elbow in (1, -1):
            ours = P._finger_margins(hand, i, elbow, u, phi, E.a, E.b, np.zeros(2))
            ref = finger_margins(hand, i, elbow, u, phi, E.a, E.b).total
            np.testing.assert_allclose(ours, ref, atol=1e-12)


def test_holdable_grid_agrees_with_feasible_holdable():
    E = Ellipse(0.07, 0.077)
    hand = default_hand(E)
    us, hold, _ = P._grids(E, hand, np.zeros(2), 60, 24)
    agree = total = 0
    for k in range(0, 24, 4):
        phi = 2 * np.pi * k / 24
        for i in range(3):
            ref = {round(uk, 9) for uk, _ in holdable(hand, i, E, us, (0.0, 0.0, phi))}
            for n, uk in enumerate(us):
                total += 1
                agree += (round(float(uk), 9) in ref) == bool(hold[i, n, k])
            assert hold[i, :, k].any()
    # continuous vs discretized links differ only at points within ~1e-6 of a limit
    assert agree / total > 0.99


def test_run_length_rotation_matches_rotation_until_limit():
    from gaitopt.primitives.limits import rotation_until_limit

    E = Ellipse(0.08, 0.088)
    hand = default_hand(E)
    n_u, n_phi = 48, 180
    us, hold, runs = P._grids(E, hand, np.zeros(2), n_u, n_phi)
    step = 2 * np.pi / n_phi
    checked = 0
    for i in range(3):
        for n in range(0, n_u, 3):
            k = (10 + 7 * n) % n_phi
            if not hold[i, n, k]:
                continue
            for d_idx, d in enumerate((1, -1)):
                grid = max(runs[i, d_idx, n, k] - 1, 0) * step
                exact = max(float(rotation_until_limit(hand, i, e, us[n], k * step, d, E.a, E.b,
                                                       horizon=np.pi))
                            for e in (1, -1))
                # the grid rounds down to a step (both elbows; the best kept)
                assert grid <= exact + 1e-9
                assert exact - grid < step + 1e-6
                checked += 1
    assert checked >= 10


def test_base_orientation_does_not_change_the_score():
    E = Ellipse(0.065, 0.065 * 1.25)
    lo, _ = base_radius_window(E)
    psi = np.radians([90.0, 210.0, 330.0])
    R = [lo + 0.004] * 3
    a = P.hand_from_params(E, psi, R)
    b = P.hand_from_params(E, psi, R, beta=[0.7, -1.9, 2.5])
    sa = P.placement_score(a, E, (20.0, 45.0), n_u=48, n_phi=90)
    sb = P.placement_score(b, E, (20.0, 45.0), n_u=48, n_phi=90)
    assert sa["score"] == pytest.approx(sb["score"], abs=1e-12)
    for mu in (20.0, 45.0):
        np.testing.assert_array_equal(sa["per_mu"][mu]["rotation_ccw"],
                                      sb["per_mu"][mu]["rotation_ccw"])


def test_default_hand_reproduces_hand_from_params():
    E = Ellipse(0.07, 0.077)
    lo, hi = base_radius_window(E)
    h = P.hand_from_params(E, np.pi / 2 + np.arange(3) * 2 * np.pi / 3, [0.5 * (lo + hi)] * 3)
    np.testing.assert_allclose(h.bases, default_hand(E).bases, atol=1e-15)


def test_base_clearance_constraint_enforced():
    E = Ellipse(0.06, 0.078)
    lo, _ = base_radius_window(E)
    with pytest.raises(InputError) as ei:
        P.hand_from_params(E, [0.0, 2.0, 4.0], [lo - 1e-4, lo, lo])
    assert ei.value.param == "R"
    h = P.hand_from_params(E, [0.0, 2.0, 4.0], [lo, lo, lo])
    assert np.all(P.base_clearance(h, E) >= -1e-12)


def test_bad_inputs_name_the_parameter():
    E = Ellipse(0.07, 0.077)
    hand = default_hand(E)
    with pytest.raises(InputError) as ei:
        P.placement_score(hand, E, 95.0)
    assert ei.value.param == "mu_deg"
    with pytest.raises(InputError) as ei:
        P.placement_score(hand, E, 30.0, n_u=3)
    assert ei.value.param == "n_u"
    with pytest.raises(InputError) as ei:
        P.optimized_hand(E, M=4)
    assert ei.value.param == "M"


def test_best_gait_dominates_greedy_and_45_deg_completes():
    E = Ellipse(0.07, 0.077)
    hand = default_hand(E)
    for mu in (30.0, 45.0):
        g = P.greedy_gait(hand, E, mu, n_u=60, n_phi=120)
        b = P.best_gait(hand, E, mu, n_u=60, n_phi=120)
        assert b["rotation"] >= g["rotation"] - 1e-12
    b45 = P.best_gait(hand, E, 45.0, n_u=60, n_phi=120)
    assert b45["complete"] and b45["switches"] > 0


def test_two_antipodal_fingers_cannot_gait():
    # the "two near-antipodal, one between" placement: one pair is never FC, the gait stalls
    E = Ellipse(0.07, 0.077)
    lo, hi = base_radius_window(E)
    R = [0.5 * (lo + hi)] * 3
    bad = P.hand_from_params(E, np.radians([90.0, 270.0, 0.0]), R)
    good = default_hand(E)
    assert not P.best_gait(bad, E, 35.0, n_u=60, n_phi=120)["complete"]
    assert P.best_gait(good, E, 35.0, n_u=60, n_phi=120)["complete"]


def test_no_gait_at_20_deg_but_a_full_turn_at_30_deg():
    # the study's finding for Table II's a = .08, b = a row (the paper fails at 20 and 25 deg):
    # with the default hand the best substitution sequence stalls at 20 deg after one grasp,
    # while at 30 deg it completes the turn
    E = Ellipse(0.08, 0.08)
    hand = default_hand(E)
    g20 = P.best_gait(hand, E, 20.0, n_u=120, n_phi=240)
    g30 = P.best_gait(hand, E, 30.0, n_u=120, n_phi=240)
    assert not g20["complete"] and g20["switches"] == 0 and g20["rotation"] < math.radians(20)
    assert g30["complete"]


@pytest.mark.slow
@pytest.mark.parametrize("a,k", TABLE_II)
def test_optimized_hand_not_worse_than_default(a, k):
    E = Ellipse(a, k * a)
    hand, info = P.optimize_placement(E)
    assert np.all(P.base_clearance(hand, E) >= -1e-12)
    # recomputed, both directions (the search compares ccw only, by mirror symmetry)
    s_opt = P.placement_score(hand, E)
    s_def = P.placement_score(default_hand(E), E)
    assert s_opt["score"] >= s_def["score"] - 1e-12
    assert info["score"] >= info["default_score"]
    assert s_opt["min_base_clearance"] >= -1e-12
