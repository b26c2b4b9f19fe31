"""The default hand can hold every Table II object in force closure, at every orientation."""

import math

import numpy as np
import pytest

from gaitopt.core.fc import fc_angle_margin, is_force_closure_lp
from gaitopt.core.feasible import find_fc_grasp, holdable
from gaitopt.core.hand import default_hand
from gaitopt.core.shapes import Ellipse

# Table II rows: (a, b/a, lowest friction angle of the row, deg)
TABLE_II = [(0.06, 1.3, 45.0), (0.07, 1.1, 30.0), (0.08, 1.1, 45.0), (0.065, 1.25, 35.0),
            (0.08, 1.0, 20.0)]


@pytest.mark.parametrize("a,k,mu", TABLE_II)
def test_table_ii_objects_have_a_holdable_fc_grasp(a, k, mu):
    E = Ellipse(a, k * a)
    hand = default_hand(E)
    # by symmetry of the 3-finger hand (120 deg) and the ellipse (180 deg) 0..60 deg covers all
    for phi in np.radians([0.0, 20.0, 40.0, 60.0]):
        pose = (0.0, 0.0, phi)
        g = find_fc_grasp(hand, E, mu, pose, n_u=90)
        assert g is not None, f"no FC grasp at phi={math.degrees(phi)}"
        assert g.margin > math.radians(0.5)
        # independently: the LP says FC, and the joint angles put the tips on the points
        u = np.array(g.u)
        assert is_force_closure_lp(E.point(u), E.normal(u), mu)
        c, s = math.cos(phi), math.sin(phi)
        for f, th, uu in zip(g.fingers, g.theta, g.u, strict=True):
            p_body = E.point(uu)
            p = np.array([c * p_body[0] - s * p_body[1], s * p_body[0] + c * p_body[1]])
            np.testing.assert_allclose(hand.fk(th, f), p, atol=1e-12)
            assert not hand.ws_limit(th)
            assert not hand.collision_detect(th, f, E, pose)
        assert fc_angle_margin(u[0], u[1], E, mu) == pytest.approx(g.margin)


def test_holdable_agrees_with_collision_detect():
    E = Ellipse(0.065, 0.08125)
    hand = default_hand(E)
    pose = (0.0, 0.0, 0.3)
    us = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    held = dict(holdable(hand, 1, E, us, pose))
    assert held  # some points are held
    c, s = math.cos(0.3), math.sin(0.3)
    for u in us:
        pb = E.point(u)
        p = np.array([c * pb[0] - s * pb[1], s * pb[0] + c * pb[1]])
        ok = []
        for elbow in (1, -1):
            th = hand.ik(p, 1, elbow)
            ok.append(th is not None and not hand.ws_limit(th)
                      and not hand.collision_detect(th, 1, E, pose))
        assert (u in held) == any(ok)


def test_low_friction_has_no_grasp_for_a_fixed_pair_far_apart():
    # fingers 120 deg apart on a circle cannot beat the geometry if mu is tiny
    E = Ellipse(0.08, 0.08)
    hand = default_hand(E)
    assert find_fc_grasp(hand, E, 2.0, fingers=(0, 1), n_u=90) is None


@pytest.mark.slow
@pytest.mark.parametrize("a", [0.06, 0.07, 0.08])
@pytest.mark.parametrize("k", [1.0, 1.1, 1.2, 1.3])
def test_table_ii_box_at_25_degrees_every_orientation(a, k):
    # the documented extent of the default hand: mu >= 25 deg over the whole box
    E = Ellipse(a, k * a)
    hand = default_hand(E)
    for phi in np.radians(np.arange(0.0, 61.0, 5.0)):
        g = find_fc_grasp(hand, E, 25.0, (0.0, 0.0, phi), n_u=120)
        assert g is not None and g.margin > 0.0


@pytest.mark.slow
def test_documented_failure_at_20_degrees_for_b_13a():
    E = Ellipse(0.08, 0.104)
    hand = default_hand(E)
    phis = np.radians(np.arange(0.0, 61.0, 5.0))
    assert any(find_fc_grasp(hand, E, 20.0, (0.0, 0.0, p), n_u=120) is None for p in phis)


def test_refinement_finds_the_narrow_band_a_coarse_grid_misses():
    # a = .065, b = 1.25a at mu = 20 deg, phi = 28 deg: the plain 4 deg grid finds no holdable
    # FC pair (the failing case), the refined search finds one; a plain 0.5 deg grid agrees
    E = Ellipse(0.065, 0.065 * 1.25)
    hand = default_hand(E)
    pose = (0.0, 0.0, math.radians(28.0))
    assert find_fc_grasp(hand, E, 20.0, pose, n_u=90, refine=1) is None
    g = find_fc_grasp(hand, E, 20.0, pose, n_u=90)
    fine = find_fc_grasp(hand, E, 20.0, pose, n_u=720, refine=1)
    assert g is not None and fine is not None
    assert 0.0 < g.margin <= fine.margin + 1e-9
    u = np.array(g.u)
    assert is_force_closure_lp(E.point(u), E.normal(u), 20.0)
    for f, th in zip(g.fingers, g.theta, strict=True):
        assert not hand.ws_limit(th) and not hand.collision_detect(th, f, E, pose)


def test_refine_must_be_positive():
    from gaitopt.errors import InputError

    E = Ellipse(0.07, 0.077)
    with pytest.raises(InputError) as ei:
        find_fc_grasp(default_hand(E), E, 30.0, refine=0)
    assert ei.value.param == "refine"


@pytest.mark.parametrize("refine", [2.5, "4", None])
def test_refine_must_be_an_integer(refine):
    # 2.5 used to be truncated to 2 silently, "4" / None raised from int()
    from gaitopt.errors import InputError

    E = Ellipse(0.07, 0.077)
    with pytest.raises(InputError) as ei:
        find_fc_grasp(default_hand(E), E, 30.0, refine=refine)
    assert ei.value.param == "refine"
