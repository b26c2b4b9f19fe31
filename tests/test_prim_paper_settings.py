"""The paper set's named settings (docs/reproduction.md): the straight-line park, GET_FEASIBLE's
left / right, the settings' validation and how a run picks them."""

import math

import numpy as np
import pytest
from test_prim_helpers import limit_states

from gaitopt.core.hand import default_hand
from gaitopt.core.hands import make_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError
from gaitopt.primitives.common import elbow_of, link_points_batch, park_configuration
from gaitopt.primitives.limits import finger_margins
from gaitopt.primitives.paper import (
    PAPER_SETTINGS,
    PaperFingerMove,
    PaperGraspSelect,
    PaperSettings,
    cartesian_trajectory,
    straight_line_park,
)
from gaitopt.primitives.state import GraspChoice
from gaitopt.sim.api import RunConfig, paper_settings_used, run

ROW1 = (0.06, 0.078, 45.0)


def _contacts(hand, finger, e, a, b):
    """Joint angles (K, 2) of holdable contacts of ``finger`` on branch ``e``: a 5 deg grid
    of u and object angle offset from the park's own 6 deg grid, every 7th point."""
    grid = np.radians(np.arange(2.5, 360.0, 5.0))
    U, PH = np.meshgrid(grid, grid)
    m = finger_margins(hand, finger, e, U, PH, a, b)
    ok = np.nonzero(m.total.ravel() > 0)[0][::7]
    return m.theta.reshape(-1, 2)[ok]


def _reached(hand, finger, thetas, x):
    return float(np.mean([cartesian_trajectory(hand, finger, th, x) is not None
                          for th in thetas]))


@pytest.mark.parametrize("finger,e", [(0, 1), (2, -1)])
def test_clear_park_is_out_of_the_straight_lines_reach_and_the_straight_line_park_is_not(
        finger, e):
    # the failing case of the paper set on every Table II cell with mu >= 35 before the
    # reproduction settings: a lift to gaitopt's park (pointing away from the object, behind
    # the base) crosses the unreachable disc about the base from most contacts
    a, b, mu = ROW1
    shape = Ellipse(a, b)
    hand = make_hand("paper2012", shape, 3, mu)
    thetas = _contacts(hand, finger, e, a, b)
    assert len(thetas) > 20
    clear = hand.fk(park_configuration(hand, shape, finger), finger)
    assert _reached(hand, finger, thetas, clear) <= 0.3
    th, _ = straight_line_park(hand, shape, finger, e)
    assert _reached(hand, finger, thetas, hand.fk(th, finger)) >= 0.97


@pytest.mark.parametrize("a,b", [(0.06, 0.078), (0.08, 0.08)])
def test_straight_line_park_is_clear_of_the_swept_disc_and_reached_from_the_contacts(a, b):
    shape = Ellipse(a, b)
    hand = make_hand("paper2012", shape, 3, 45.0)
    for finger, e in ((0, 1), (2, -1)):
        th, frac = straight_line_park(hand, shape, finger, e)
        assert elbow_of(th) == e
        pts = link_points_batch(hand, th[None], finger, 10)[0]
        assert np.linalg.norm(pts, axis=1).min() >= shape.r_max + hand.link_radius
        # an independent check on another grid, with the scalar Cartesian trajectory: the
        # line from (almost) every holdable contact of that branch to the park exists
        thetas = _contacts(hand, finger, e, a, b)
        assert len(thetas) > 20
        assert _reached(hand, finger, thetas, hand.fk(th, finger)) >= 0.97 and frac >= 0.97


def test_get_feasible_finger_view_is_left_as_the_aux_finger_sees_it():
    # the feasible list is the same in both readings; palm_x takes the smallest palm x, and
    # finger_view the largest component along the aux finger's left (its view direction
    # turned +90 deg), computed here independently
    n_checked = 0
    shape = Ellipse(0.06, 0.078)
    hand = default_hand(shape)
    for ls in limit_states(24):
        sel_p = PaperGraspSelect(hand, shape, 45.0, get_feasible="palm_x")
        sel_f = PaperGraspSelect(hand, shape, 45.0, get_feasible="finger_view")
        feas = sel_p.feasible_list(ls.state, ls.stay, ls.aux)
        if len(feas) < 2:
            continue
        pts = np.array([f[1] for f in feas])
        view = -hand.bases[ls.aux, :2, 2] / np.linalg.norm(hand.bases[ls.aux, :2, 2])
        left = np.array([-view[1], view[0]])
        cp = sel_p.select(ls.state, ls.stay, ls.aux, ls.direction)
        cf = sel_f.select(ls.state, ls.stay, ls.aux, ls.direction)
        assert isinstance(cp, GraspChoice) and isinstance(cf, GraspChoice)
        kp = np.argmin(pts[:, 0]) if ls.direction > 0 else np.argmax(pts[:, 0])
        kf = np.argmax(pts @ left) if ls.direction > 0 else np.argmin(pts @ left)
        assert np.allclose(cp.point, pts[kp]) and np.allclose(cf.point, pts[kf])
        n_checked += 1
    assert n_checked >= 3


@pytest.mark.parametrize("kw,param", [({"park": "behind"}, "park"),
                                      ({"get_feasible": "first"}, "get_feasible"),
                                      ({"fc_fractions": (0.7,)}, "fc_fractions"),
                                      ({"fc_fractions": ()}, "fc_fractions"),
                                      ({"database_N": 2}, "database_N"),
                                      ({"database_N": 6.5}, "database_N"),
                                      ({"start": "late"}, "start"),
                                      ({"elbow": "up"}, "elbow"),
                                      ({"measure_limits": "never"}, "measure_limits")])
def test_paper_settings_reject_bad_values_by_name(kw, param):
    with pytest.raises(InputError) as ei:
        PaperSettings("x", **kw)
    assert ei.value.param == param


def test_paper2012_settings_and_hand_are_the_documented_ones():
    s = PAPER_SETTINGS["paper2012"]
    assert (s.park, s.fc_fractions, s.get_feasible, s.database_N, s.start, s.elbow,
            s.measure_limits) == ("straight_line", (1.0,), "finger_view", 256, "ahead_first",
                                  "same", "in_manipulate")
    g = PAPER_SETTINGS["gaitopt"]
    assert (g.park, g.fc_fractions, g.get_feasible, g.database_N, g.start, g.elbow,
            g.measure_limits) == ("clear", (0.7, 0.85, 1.0), "palm_x", 64, "gaitopt", "any",
                                  "always")
    shape = Ellipse(0.065, 0.08125)
    h = make_hand("paper2012", shape, 3, 35.0)
    d = default_hand(shape)
    assert np.array_equal(h.bases, d.bases)  # theta_preset does not move the bases
    assert (h.len1, h.len2, h.theta2_max) == (0.02, 0.01, math.pi)
    assert h.theta_preset == pytest.approx(math.radians(3.0))
    # the same hand at every friction angle: nothing per cell
    assert np.array_equal(make_hand("paper2012", shape, 3, 45.0).bases, h.bases)


def test_run_config_picks_the_paper_settings_and_rejects_unknown_ones():
    assert paper_settings_used(RunConfig(hand="paper2012")) == "paper2012"
    assert paper_settings_used(RunConfig(hand="default")) == "gaitopt"
    assert paper_settings_used(RunConfig(hand="paper2012", paper_settings="gaitopt")) == "gaitopt"
    with pytest.raises(InputError) as ei:
        RunConfig(paper_settings="paper2013").validate()
    assert ei.value.param == "paper_settings"


def test_paper2012_run_records_its_settings_and_switches_grasps():
    # row 1 with the paper set: the gaitopt settings stop at the first lift (0 switches),
    # paper2012 lifts and switches
    a, b, mu = ROW1
    before = run(RunConfig(a=a, b=b, mu_deg=mu, plant="kinematic", primitives="paper",
                           rotation_deg=720, frames=False)).summary()
    assert before["grasp_switches"] == 0
    assert "lift finger" in before["primitive_failures"][-1]["detail"]
    rec = run(RunConfig(a=a, b=b, mu_deg=mu, plant="kinematic", primitives="paper",
                        hand="paper2012", rotation_deg=720, frames=False))
    s = rec.summary()
    assert s["config"]["paper_settings_used"] == "paper2012"
    assert s["grasp_switches"] >= 1


def test_paper_finger_move_parks_by_its_rule():
    a, b, mu = ROW1
    shape = Ellipse(a, b)
    hand = make_hand("paper2012", shape, 3, mu)
    fm = PaperFingerMove(hand, shape, park="straight_line")
    for e in (1, -1):
        assert np.array_equal(fm.park(1, e), straight_line_park(hand, shape, 1, e)[0])
    fr = {e: straight_line_park(hand, shape, 2, e)[1] for e in (1, -1)}
    assert elbow_of(fm.initial_park(2)) == (1 if fr[1] >= fr[-1] else -1)
    clear = PaperFingerMove(hand, shape, park="clear")
    assert np.array_equal(clear.park(1, -1), park_configuration(hand, shape, 1))
    with pytest.raises(InputError) as ei:
        PaperFingerMove(hand, shape, park="behind")
    assert ei.value.param == "park"


def test_in_manipulate_reads_a_placed_fingers_limit_only_from_the_next_manipulate():
    from gaitopt.primitives.manipulate import manipulate
    from gaitopt.primitives.state import HandState
    from gaitopt.sim.api import strategy_table
    from gaitopt.sim.executor import Executor, ExecutorSettings, _Run
    from gaitopt.sim.mapping import load_mapping
    from gaitopt.sim.plant import PlantConfig, hand_geometry, make_plant
    from gaitopt.sim.prims import make_primitives
    from gaitopt.sim.record import RunRecord
    from gaitopt.sim.setup import initial_configuration

    a, b, mu = ROW1
    shape = Ellipse(a, b)
    hand = make_hand("paper2012", shape, 3, mu)
    th0 = initial_configuration(hand, shape, mu, [0, 1], 1)
    res = manipulate(hand, shape, HandState(th0, np.array([True, True, False]), (0, 0, 0)),
                     (0, 1), 0.8)
    assert res.reason == "limit"
    f = int(np.nonzero(res.limits)[0][0])
    plant = make_plant("kinematic")
    st = plant.reset(hand_geometry(hand), shape, PlantConfig(mu_deg=mu), res.theta,
                     np.array([0.0, 0.0, res.phi]))
    for mode, expect in (("always", True), ("in_manipulate", False)):
        cfg = ExecutorSettings(mu_deg=mu, frames=False, measure_limits=mode)
        ex = Executor(hand, shape, strategy_table("gait_controller"), load_mapping(), plant,
                      make_primitives("paper", hand, shape, mu), cfg, RunRecord(config={}))
        run_ = _Run(node=0, pair=(0, 1), latched=np.zeros(3, dtype=bool))
        assert bool(ex.limits(st, run_)[f]) is True  # not placed during a gait: measured
        run_ = _Run(node=0, pair=(0, 1), latched=np.zeros(3, dtype=bool))
        if mode == "in_manipulate":
            run_.unmeasured.add(f)  # what _place records for a finger it placed
        assert bool(ex.limits(st, run_)[f]) is (True if mode == "always" else expect)


def test_ahead_finger_is_the_one_the_rotation_reaches_next():
    from gaitopt.sim.setup import ahead_finger

    hand = default_hand(Ellipse(0.06, 0.078))  # bases at 90, 210, 330 deg
    assert ahead_finger(hand, [0, 1], 1) == 1 and ahead_finger(hand, [0, 1], -1) == 0
    assert ahead_finger(hand, [1, 0], 1) == 1 and ahead_finger(hand, [0, 2], 1) == 0
    assert ahead_finger(hand, [2, 0], -1) == 2
