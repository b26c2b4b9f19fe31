"""Named hands (gaitopt.core.hands): the ``table2`` design keeps the paper's constraints and
does what its docstring says (independent checks: brute-force window, exhaustive search)."""

import math

import numpy as np
import pytest

from gaitopt.core import placement as P
from gaitopt.core.hand import base_radius_window, default_hand
from gaitopt.core.hands import HANDS, make_hand, table2_radius
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import UnknownNameError

# Table II cells (mu deg, a, b/a)
CELLS = [(45.0, 0.06, 1.3), (40.0, 0.07, 1.1), (35.0, 0.07, 1.1), (30.0, 0.07, 1.1),
         (45.0, 0.08, 1.1), (45.0, 0.065, 1.25), (35.0, 0.065, 1.25), (30.0, 0.08, 1.0),
         (25.0, 0.08, 1.0), (20.0, 0.08, 1.0)]


def test_unknown_hand_lists_the_valid_names():
    with pytest.raises(UnknownNameError) as ei:
        make_hand("tabel2", Ellipse(0.08, 0.08))
    assert "table2" in str(ei.value) and "default" in str(ei.value)
    assert {"default", "table2"} <= set(HANDS.names())


@pytest.mark.parametrize("mu,a,k", CELLS)
def test_table2_hand_keeps_the_papers_constraints(mu, a, k):
    E = Ellipse(a, k * a)
    h = make_hand("table2", E, 3, mu)
    assert h.M == 3 and h.len1 == 0.02 and h.len2 == 0.01
    assert math.radians(3.0) - 1e-12 <= h.theta_preset <= math.radians(15.0) + 1e-12
    assert h.link_radius >= 0.001
    # bases outside the disc the object sweeps (capsule and 1 mm included), evenly spaced
    assert np.all(P.base_clearance(h, E) >= -1e-12)
    R = np.linalg.norm(h.base_positions, axis=1)
    lo, hi = base_radius_window(E)
    assert np.all((R >= lo - 1e-12) & (R <= hi + 1e-12))
    ang = np.sort(np.degrees(np.arctan2(h.base_positions[:, 1], h.base_positions[:, 0])))
    np.testing.assert_allclose(np.diff(ang), [120.0, 120.0], atol=1e-9)
    # finger-finger collisions are impossible: best_gait ignoring them loses nothing
    assert P.fingers_never_collide(h)
    if table2_radius(E, mu) is None:
        np.testing.assert_allclose(h.bases, default_hand(E).bases, atol=0)


def test_table2_circle_radius_is_past_the_collision_threshold():
    E = Ellipse(0.08, 0.08)
    R = table2_radius(E, 25.0)
    assert R is not None
    h = make_hand("table2", E, 3, 25.0)
    # independently of clear_base_radius: at the chosen radius no branch loses any of its
    # WS-free arc to COLLISION_DETECT (exact signed distance along the links, not Omega)
    for elbow in (1, -1):
        for d in np.linspace(-14.0, 14.0, 57):
            p = E.point(math.pi / 2 + math.radians(d))
            th = h.ik(p, 0, elbow)
            if th is None or h.ws_limit(th):
                continue
            assert not h.collision_detect(th, 0, E)
            assert h.link_clearance(th, 0, E, exclude_tip=5e-4).min() > 0.0
    # the branch windows are symmetric and wide enough for mu = 25 (x >= 60 - 2 mu = 10 deg)
    arcs = P.contact_arcs(h, 0, E, n=3600)
    for elbow in (1, -1):
        lo, hi = np.degrees(arcs[elbow]["window"])
        assert lo < -12.5 and hi > 12.5
        assert min(-lo, hi) > P.circle_gait_threshold_deg(25.0) + 2.5
    # 1 mm closer, the window of each branch is cut to one side of the base direction
    closer = P.hand_from_params(E, [math.pi / 2], [R - 0.0015])
    lo, hi = np.degrees(P.contact_arcs(closer, 0, E, n=3600)[1]["window"])
    assert lo > -8.0


@pytest.mark.slow
def test_table2_makes_mu_25_circle_gaitable_where_default_stalls():
    # the exhaustive (branch-consistent) search: the failing case first
    E = Ellipse(0.08, 0.08)
    d = P.best_gait(default_hand(E), E, 25.0, n_u=120, n_phi=240)
    t = P.best_gait(make_hand("table2", E, 3, 25.0), E, 25.0, n_u=120, n_phi=240)
    assert not d["complete"] and d["rotation"] < math.radians(25.0)
    assert t["complete"] and t["switches"] >= 20


@pytest.mark.parametrize("kw, param", [({"mu_deg": float("nan")}, "mu_deg"),
                                       ({"mu_deg": 95.0}, "mu_deg"),
                                       ({"M": "three"}, "M"),
                                       ({"M": 2.5}, "M")])
def test_make_hand_rejects_bad_friction_and_finger_count(kw, param):
    # table2 decides the base radius from mu_deg: a NaN friction angle must not pick a design
    from gaitopt.errors import InputError

    with pytest.raises(InputError) as ei:
        make_hand("table2", Ellipse(0.08, 0.08), **kw)
    assert ei.value.param == param
