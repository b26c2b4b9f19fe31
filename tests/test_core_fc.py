"""Proposition 1 (four inequalities) vs an independent LP force-closure check, and references."""

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from gaitopt.core.fc import (
    edge_wrenches,
    fc_angle_margin,
    fc_inequalities,
    fc_lipschitz,
    fc_margin_lp,
    friction_coefficient,
    is_force_closure,
    is_force_closure_lp,
)
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError

U = st.floats(0.0, 2 * math.pi)
MU = st.floats(5.0, 85.0)
AXES = st.tuples(st.floats(0.03, 0.1), st.floats(0.7, 1.5))


@given(U, U, MU, AXES)
def test_four_inequalities_agree_with_lp_away_from_boundary(u1, u2, mu, ab):
    E = Ellipse(ab[0], ab[0] * ab[1])
    g = fc_inequalities(u1, u2, E, mu)
    chord = float(np.linalg.norm(E.point(u1) - E.point(u2)))
    # stay away from the measure-zero boundary: each |g_k| / (|chord| |edge|) >= 1e-3
    assume(chord > 1e-3)
    assume(np.min(np.abs(g)) / (chord * math.hypot(1, friction_coefficient(mu))) > 1e-3)
    pts, nrm = E.point([u1, u2]), E.normal([u1, u2])
    assert is_force_closure(u1, u2, E, mu) == is_force_closure_lp(pts, nrm, mu)
    assert (fc_angle_margin(u1, u2, E, mu) > 0) == is_force_closure(u1, u2, E, mu)


def test_lp_agrees_on_a_grid_with_both_outcomes():
    E = Ellipse(0.06, 0.078)
    n_fc = n_not = 0
    for u1 in np.linspace(0.05, 6.2, 23):
        for u2 in np.linspace(0.1, 6.25, 23):
            g = fc_inequalities(u1, u2, E, 30.0)
            if np.min(np.abs(g)) < 1e-5:
                continue
            a = bool(is_force_closure(u1, u2, E, 30.0))
            assert a == is_force_closure_lp(E.point([u1, u2]), E.normal([u1, u2]), 30.0)
            n_fc += int(a)
            n_not += int(not a)
    assert n_fc > 50 and n_not > 50


@pytest.mark.parametrize("mu", [20.0, 30.0, 45.0, 60.0])
def test_circle_reference(mu):
    # on a circle the chord between contacts Delta apart makes (pi - Delta)/2 with each normal,
    # so the grasp is FC iff (pi - Delta)/2 < mu
    C = Ellipse(0.08, 0.08)
    for u1 in np.linspace(0, 2 * np.pi, 7):
        for delta in np.linspace(0.05, np.pi, 40):
            expect = (np.pi - delta) / 2 < math.radians(mu)
            if abs((np.pi - delta) / 2 - math.radians(mu)) < 1e-6:
                continue
            assert is_force_closure(u1, u1 + delta, C, mu) == expect
            assert fc_angle_margin(u1, u1 + delta, C, mu) == pytest.approx(
                math.radians(mu) - (np.pi - delta) / 2, abs=1e-9
            )


def test_inequality_geometry_in_contact_coordinates():
    # g1 = d_t + mu d_n, g2 = mu d_n - d_t for the chord d = d_t t1 + d_n n1 (module docstring)
    E = Ellipse(0.06, 0.078)
    mu = friction_coefficient(35.0)
    rng = np.random.default_rng(5)
    for u1, u2 in rng.uniform(0, 2 * np.pi, (50, 2)):
        d = E.point(u2) - E.point(u1)
        dt, dn = d @ E.tangent(u1), d @ E.normal(u1)
        g = fc_inequalities(u1, u2, E, 35.0)
        np.testing.assert_allclose(g[:2], [dt + mu * dn, mu * dn - dt], atol=1e-15)
    # swapping the contacts swaps (g1, g2) with (g3, g4)
    g12 = fc_inequalities(1.0, 4.0, E, 35.0)
    g21 = fc_inequalities(4.0, 1.0, E, 35.0)
    np.testing.assert_allclose(g12, g21[[2, 3, 0, 1]], atol=1e-15)


@given(U, U, MU, AXES, st.floats(-1e-3, 1e-3), st.floats(-1e-3, 1e-3))
def test_lipschitz_bounds_hold(u1, u2, mu, ab, d1, d2):
    E = Ellipse(ab[0], ab[0] * ab[1])
    L_own, L_other = fc_lipschitz(E, mu)
    g0 = fc_inequalities(u1, u2, E, mu)
    g1 = fc_inequalities(u1 + d1, u2, E, mu)
    g2 = fc_inequalities(u1, u2 + d2, E, mu)
    # g1, g2 are "own" in u1; g3, g4 in u2
    tol = 1e-15
    assert np.all(np.abs(g1 - g0)[:2] <= L_own * abs(d1) + tol)
    assert np.all(np.abs(g1 - g0)[2:] <= L_other * abs(d1) + tol)
    assert np.all(np.abs(g2 - g0)[:2] <= L_other * abs(d2) + tol)
    assert np.all(np.abs(g2 - g0)[2:] <= L_own * abs(d2) + tol)


def test_lp_three_contacts_and_degenerate():
    E = Ellipse(0.06, 0.078)
    us = np.array([0.0, 2.1, 4.2])
    assert is_force_closure_lp(E.point(us), E.normal(us), 30.0)
    # one contact never gives force closure; W has 2 columns
    assert fc_margin_lp(E.point([0.0]), E.normal([0.0]), 45.0) == -math.inf
    assert edge_wrenches(E.point(us), E.normal(us), 30.0).shape == (3, 6)


@pytest.mark.parametrize("mu", [0.0, 90.0, -5.0, float("nan"), float("inf"), "abc"])
def test_bad_friction_angle(mu):
    with pytest.raises(InputError) as ei:
        is_force_closure(0.0, 3.0, Ellipse(0.06, 0.078), mu)
    assert ei.value.param == "mu_deg"
    assert "degrees" in str(ei.value)


def test_lp_check_rejects_malformed_contacts():
    E = Ellipse(0.06, 0.078)
    us = np.array([0.0, 3.0])
    with pytest.raises(InputError, match="must be finite"):
        fc_margin_lp([[0.06, 0.0], [np.nan, 0.0]], E.normal(us), 45.0)
    with pytest.raises(InputError, match="one normal per contact"):
        edge_wrenches(E.point(us), E.normal(us[:1]), 45.0)
