"""Named hands (gaitopt.core.hands): the ``table2`` design keeps the paper's constraints and
does what its docstring says (independent checks: brute-force window, exhaustive search)."""

import math
from typing import Any

import numpy as np
import pytest

from gaitopt.core import placement as P
from gaitopt.core.hand import base_radius_window, default_hand
from gaitopt.core.hands import HANDS, make_hand, table2_design, table2_radius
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
    # contact_arcs is keyed by elbow (+1/-1) although annotated dict[str, Any]
    arcs: Any = P.contact_arcs(h, 0, E, n=3600)
    for elbow in (1, -1):
        lo, hi = np.degrees(arcs[elbow]["window"])
        assert lo < -12.5 and hi > 12.5
        assert min(-lo, hi) > P.circle_gait_threshold_deg(25.0) + 2.5
    # 1 mm closer, the window of each branch is cut to one side of the base direction
    closer = P.hand_from_params(E, [math.pi / 2], [R - 0.0015])
    arcs_c: Any = P.contact_arcs(closer, 0, E, n=3600)
    lo, hi = np.degrees(arcs_c[1]["window"])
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


def _cell_shape(a, k):
    return Ellipse(a, k * a)


@pytest.mark.parametrize("mu,a,k", [c for c in CELLS if c != (30.0, 0.07, 1.1)
                                    and not (c[2] == 1.0 and c[0] < 30.0)])
def test_table2_is_the_default_hand_for_the_other_cells(mu, a, k):
    # the cells that gait with the default hand keep it exactly (bases, limits, radius)
    E = _cell_shape(a, k)
    h, d = make_hand("table2", E, 3, mu), default_hand(E)
    np.testing.assert_array_equal(h.bases, d.bases)
    assert (h.theta_preset, h.theta2_max, h.link_radius) == (d.theta_preset, d.theta2_max,
                                                             d.link_radius)


def test_table2_design_for_cell_2_3_only_below_its_friction():
    E = _cell_shape(0.07, 1.1)
    assert table2_design(E, 30.0) == (0.097, math.radians(3.0))
    assert table2_design(E, 25.0) == (0.097, math.radians(3.0))
    # rows 2.1 and 2.2 (same ellipse, mu 40 and 35) keep the default hand
    assert table2_design(E, 35.0) is None and table2_design(E, 40.0) is None
    assert table2_design(Ellipse(0.07, 0.08), 30.0) is None


def test_table2_kernel_for_cell_2_3_is_non_empty_where_the_default_is_empty():
    # the design criterion, on the grid the selector uses at early 0 (VIABLE_FINE: 1 deg
    # contacts and database intervals): the failing case (default hand) first
    from gaitopt.primitives.viability import viability_kernel
    from gaitopt.sim.prims import VIABLE_FINE

    E = _cell_shape(0.07, 1.1)
    kw = {"early": 0.0, "n_u": VIABLE_FINE["n_u"], "n_db": VIABLE_FINE["N"]}
    d = viability_kernel(default_hand(E), E, 30.0, +1, **kw)
    t = viability_kernel(make_hand("table2", E, 3, 30.0), E, 30.0, +1, **kw)
    assert d.stats["viable"] == 0
    assert t.stats["viable"] > 10_000


@pytest.mark.slow
def test_table2_cell_2_3_kinematic_closed_loop_turns_720_deg():
    # what run() sees: the default hand's kernel is empty at every early limit it tries,
    # the table2 hand's is not at 0 deg; then the closed loop completes the turn
    from gaitopt.sim.api import LIMIT_EARLY_DEG, LIMIT_EARLY_FALLBACK_DEG, RunConfig, run
    from gaitopt.sim.prims import make_primitives

    E = _cell_shape(0.07, 1.1)
    d0 = LIMIT_EARLY_DEG["kinematic"]
    earlies = (d0, *(e for e in LIMIT_EARLY_FALLBACK_DEG if e < d0))
    assert 0.0 in earlies

    def viable(hand, early):
        prims: Any = make_primitives("ours", hand, E, 30.0, limit_early_deg=early)
        return prims.kernel_viable_states(1)

    for e in earlies:
        assert viable(default_hand(E), e) == 0
    assert viable(make_hand("table2", E, 3, 30.0), 0.0) > 0
    r = run(RunConfig(plant="kinematic", a=0.07, b=0.077, mu_deg=30, rotation_deg=720,
                      hand="table2", frames=False)).summary()
    assert r["works"] and r["net_rotation_deg"] >= 720.0 - 1e-6
    assert not r["primitive_failures"] and not r["guarantee_violations"]
