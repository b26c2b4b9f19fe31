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


# ----------------------------------------------------------------- low friction (issue 6)
def _brute_force_window(hand, i, E, elbow, n_theta2=40000):
    """Contact angles (deg, relative to the base direction) finger ``i`` of ``hand`` can hold
    on the circle ``E`` on branch ``elbow``, by sampling theta_2 over its WS-free range,
    putting the tip on the circle (circle-circle intersection, no IK) and keeping the
    configurations without COLLISION_DETECT as the paper defines it (points of the
    discretized links, 10 per link as in Hand.collision_detect, strictly inside: distance to
    the centre below r - 1e-6). Independent of the closed form (segment minima of Omega) that
    contact_arcs uses. Returns the longest run of hit angles without a gap over 0.3 deg (near
    the base direction the contact angle moves fast with theta_2), as (lo, hi) deg."""
    r = E.a
    base = hand.base_positions[i]
    psi = math.atan2(base[1], base[0])
    l1, l2 = hand.len1, hand.len2
    t2 = elbow * np.linspace(hand.theta_preset, hand.theta2_max, n_theta2)
    rho = np.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * np.cos(t2))
    D = np.linalg.norm(base)
    cos_g = (D**2 + r**2 - rho**2) / (2 * D * r)  # tip on both circles
    ok = np.abs(cos_g) <= 1.0
    g = np.concatenate([np.arccos(cos_g[ok]), -np.arccos(cos_g[ok])])
    t2 = np.concatenate([t2[ok], t2[ok]])
    tip = r * np.stack([np.cos(psi + g), np.sin(psi + g)], axis=-1)
    q = (tip - base) @ hand.bases[i][:2, :2]  # tip in S_i
    t1 = np.arctan2(q[:, 1], q[:, 0]) - np.arctan2(l2 * np.sin(t2), l1 + l2 * np.cos(t2))
    th = np.stack([t1, t2], axis=-1)
    np.testing.assert_allclose(hand.fk(th, i), tip, atol=1e-12)
    elb = hand.elbow(th, i)
    s = np.linspace(0.0, 1.0, 11)[None, :, None]
    pts = np.concatenate([base + s[:, :-1] * (elb - base)[:, None, :],
                          elb[:, None, :] + s * (tip - elb)[:, None, :]], axis=1)
    free = np.all(np.linalg.norm(pts, axis=-1) >= r - 1e-6, axis=1)
    hits = np.sort(np.degrees(g[free]))
    gaps = np.nonzero(np.diff(hits) > 0.3)[0]
    starts = np.concatenate([[0], gaps + 1])
    ends = np.concatenate([gaps, [len(hits) - 1]])
    k = int(np.argmax(hits[ends] - hits[starts]))
    return float(hits[starts[k]]), float(hits[ends[k]])


@pytest.mark.parametrize("D_mm", [16.05, 19.0, 21.56, 24.0])
def test_contact_window_matches_brute_force_joint_sampling(D_mm):
    E = Ellipse(0.08, 0.08)
    hand = default_hand(E, R=0.08 + D_mm / 1000)
    arcs = P.contact_arcs(hand, 0, E, n=7200)
    for elbow in (1, -1):
        lo, hi = np.degrees(arcs[elbow]["window"])
        blo, bhi = _brute_force_window(hand, 0, E, elbow)
        assert abs(lo - blo) < 0.25 and abs(hi - bhi) < 0.25, (elbow, lo, hi, blo, bhi)
    # the branches mirror each other (the hand and the circle are symmetric)
    np.testing.assert_allclose(np.degrees(arcs[1]["window"]),
                               -np.degrees(arcs[-1]["window"])[::-1], atol=0.06)


def test_contact_window_limits_separate():
    # default hand, a = b = .08: COLLISION_DETECT (not WS_LIMIT) cuts each branch's window
    E = Ellipse(0.08, 0.08)
    hand = default_hand(E)
    arcs = P.contact_arcs(hand, 0, E, n=3600)
    a = arcs[1]
    ang = np.degrees(arcs["angle"])
    ws_free = ang[a["ws"]]
    assert ws_free.min() < -16.0 and ws_free.max() > 16.0  # WS alone: about +-16.4 deg
    lo, hi = np.degrees(a["window"])
    assert 0.5 < lo < 2.0 and 16.0 < hi < 17.0  # both limits: [1.2, 16.45] deg
    inside = (ang > -10.0) & (ang < 0.0)
    assert np.all(a["ws"][inside] & ~a["collision"][inside])


@pytest.mark.parametrize("mu", [22.0, 25.0, 28.0])
def test_window_model_search_agrees_with_the_threshold(mu):
    c = P.circle_gait_threshold_deg(mu)
    assert c == pytest.approx(60.0 - 2.0 * mu)
    for x, expect in ((c + 1.0, True), (c - 1.0, False)):
        w = [[(-x, x), (-x, x)]] * 3
        r = P.window_gait([90.0, 210.0, 330.0], w, mu, delta_deg=0.25, n_switch=60)
        assert r["sustained"] is expect, (mu, x, r)
        if expect:  # at most x per grasp on average, and close to it
            assert x - 1.0 < r["per_switch_deg"] <= x + 1e-9


def test_window_model_branch_split_windows_do_not_gait():
    # the union of the branches [-16.45, 16.45] would gait at mu = 25; one branch at a time
    # (what a held finger is bound to) does not
    union = [[(-16.45, 16.45)]] * 3
    split = [[(1.2, 16.45), (-16.45, -1.2)]] * 3
    assert P.window_gait([90.0, 210.0, 330.0], union, 25.0, n_switch=40)["sustained"]
    assert not P.window_gait([90.0, 210.0, 330.0], split, 25.0, n_switch=40)["sustained"]


@pytest.mark.parametrize("D_mm", [16.05, 19.0, 21.56])
def test_best_gait_agrees_with_the_window_model(D_mm):
    # the kinematic exhaustive search against the window model fed with the brute-force-checked
    # windows; D = 19 mm is where the elbow-merged grid (before the fix) "completed" the turn
    E = Ellipse(0.08, 0.08)
    hand = default_hand(E, R=0.08 + D_mm / 1000)
    arcs = P.contact_arcs(hand, 0, E, n=3600)
    w = [[tuple(np.degrees(arcs[e]["window"])) for e in (1, -1)]] * 3
    model = P.window_gait([90.0, 210.0, 330.0], w, 25.0, delta_deg=0.25, n_switch=60)
    grid = P.best_gait(hand, E, 25.0, n_u=120, n_phi=240)
    assert grid["complete"] == model["sustained"], (D_mm, grid, model)
    if not model["sustained"]:
        assert math.degrees(grid["rotation"]) <= model["rotation_deg"] + 2.0


def test_bad_window_model_inputs():
    with pytest.raises(InputError) as ei:
        P.window_gait([0.0, 120.0], [[(-10, 10)]] * 3, 25.0)
    assert ei.value.param == "psi_deg/windows_deg"
    with pytest.raises(InputError) as ei:
        P.window_gait([0.0, 120.0, 240.0], [[(-10, 10)]] * 3, 25.0, delta_deg=0.0)
    assert ei.value.param == "delta_deg"
    with pytest.raises(InputError) as ei:
        P.best_gait(default_hand(Ellipse(0.08, 0.08)), Ellipse(0.08, 0.08), 25.0,
                    start_fingers=(1, 1))
    assert ei.value.param == "start_fingers"


@pytest.mark.parametrize("n_switch", [0, 1, -5, 2.5])
def test_window_gait_rejects_too_few_switches(n_switch):
    # with fewer than 2 switches there is no "last half" to measure growth on: the search
    # answered sustained=False for any windows (a gait that is sustained at 60 switches)
    w = [[(-20.0, 20.0), (-20.0, 20.0)]] * 3
    assert P.window_gait([90.0, 210.0, 330.0], w, 25.0, n_switch=60)["sustained"]
    with pytest.raises(InputError) as ei:
        P.window_gait([90.0, 210.0, 330.0], w, 25.0, n_switch=n_switch)
    assert ei.value.param == "n_switch"


@pytest.mark.parametrize("n", ["many", None, 100.5])
def test_contact_arcs_rejects_bad_sample_count(n):
    E = Ellipse(0.08, 0.08)
    with pytest.raises(InputError) as ei:
        P.contact_arcs(default_hand(E), 0, E, n=n)
    assert ei.value.param == "n"
