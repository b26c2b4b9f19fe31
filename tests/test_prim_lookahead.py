"""Lookahead Grasp Select (gaitopt.primitives.lookahead): FC by an independent LP check, and the
escape from a dead end recorded on the kinematic plant (Table II row 1: a = .06, b = 1.3a,
mu = 45 deg; the myopic choice at that state leads to ``none_reachable`` at the next switch,
which is where the closed loop stopped)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gaitopt.core.fc import is_force_closure_lp
from gaitopt.core.hand import default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.primitives.grasp_select import OursGraspSelect
from gaitopt.primitives.lookahead import LookaheadGraspSelect
from gaitopt.primitives.manipulate import manipulate
from gaitopt.primitives.state import GraspChoice, HandState

MU = 45.0
PLAN_MU = 0.7 * MU  # the executor's first friction fraction (gaitopt.sim.prims.FC_MARGINS)
CHAIN = (0.7 * MU, 0.85 * MU, MU)
EARLY = math.radians(1.5)

# measured states of the kinematic run (grasp-select calls 11 and 12 of Table II row 1);
# (theta, p, pose, u, stay, aux, release, direction)
STATES = {
    "call11": ([[-5.69975996831863, -1.1376614265630156],
                [-13.435217923648292, 0.7757357591291477],
                [-3.141592653589793, 0.5235987755982988]],
               [True, True, False], [0.0, 0.0, 1.3727190972260188],
               [0.0787438950981264, 2.6622701258043744, math.nan], 0, 2, 1, 1),
    "dead_end": ([[-6.296118865921138, -0.9711231826027675],
                  [-15.707963267948966, 0.5235987755982988],
                  [-5.582258960934359, -2.339991809023251]],
                 [True, False, True], [0.0, 0.0, 1.6118627663193599],
                 [0.07874389509812643, math.nan, 3.978964118865696], 0, 1, 2, 1),
}


@pytest.fixture(scope="module")
def setup() -> tuple[object, Ellipse, LookaheadGraspSelect, dict[float, OursGraspSelect]]:
    shape = Ellipse(0.06, 0.078)
    hand = default_hand(shape)
    la = LookaheadGraspSelect(hand, shape, PLAN_MU, next_mu_deg=CHAIN)
    myopic = {mu: OursGraspSelect(hand, shape, mu) for mu in CHAIN}
    return hand, shape, la, myopic


def _state(name: str) -> tuple[HandState, int, int, int, int]:
    th, p, pose, u, stay, aux, rel, d = STATES[name]
    return HandState(np.array(th), np.array(p), np.array(pose), np.array(u)), stay, aux, rel, d


def _next_switch_ok(hand, shape, myopic, hs, stay, aux, rel, d, u, elbow) -> bool:
    """Independent of the lookahead's own prediction: place ``aux`` by IK, run Manipulate to
    the limit, re-run Manipulate from the start to ``EARLY`` before it (instead of the closed
    form), release the limited finger and call the myopic selector down the friction chain."""
    point = shape.point(u)
    c, s = math.cos(hs.phi), math.sin(hs.phi)
    tip = np.array([c * point[0] - s * point[1], s * point[0] + c * point[1]]) + hs.pose[:2]
    th_aux = hand.ik(tip, aux, elbow)
    assert th_aux is not None
    theta = np.array(hs.theta)
    theta[aux] = th_aux
    p = np.array(hs.p)
    p[aux], p[rel] = True, False
    placed = HandState(theta, p, hs.pose)  # u recovered from the fingertips
    full = manipulate(hand, shape, placed, (stay, aux), float(d))
    assert full.reason == "limit"
    # the executor keeps at least the first sample of a plan shorter than EARLY
    ahead = max(abs(full.rotation) - EARLY, 0.0)
    part_state = placed if ahead <= 1e-9 else manipulate(
        hand, shape, placed, (stay, aux), float(d), phi_stop=hs.phi + d * ahead).state
    limited = [f for f in (stay, aux) if full.limits[f]]
    rel2 = max(limited)
    stay2 = aux if rel2 == stay else stay
    for mu in CHAIN:
        if isinstance(myopic[mu].select(part_state, stay2, rel, d), GraspChoice):
            return True
    return False


@pytest.mark.parametrize("name", sorted(STATES))
def test_lookahead_grasp_is_force_closure_by_lp(setup, name: str) -> None:
    hand, shape, la, _ = setup
    hs, stay, aux, _, d = _state(name)
    # down the executor's friction chain, as gaitopt.sim.prims does (call 11 needs 0.85 mu)
    for mu in CHAIN:
        sel = la if mu == PLAN_MU else LookaheadGraspSelect(
            hand, shape, mu, next_mu_deg=[m for m in CHAIN if m >= mu])
        got = sel.select(hs, stay, aux, d)
        if isinstance(got, GraspChoice):
            break
    assert isinstance(got, GraspChoice)
    assert hs.u is not None
    u_stay = float(hs.u[stay])
    for u, _e in ((got.u, got.elbow), *got.alternatives):
        pts = shape.point(np.array([u_stay, u]))
        nrm = shape.normal(np.array([u_stay, u]))
        assert is_force_closure_lp(pts, nrm, mu), (name, mu, u)
    # the target is where the finger's tip lands (same pose, body point x(u))
    assert np.allclose(hand.fk(got.theta_target, aux), got.point, atol=1e-9)


def test_lookahead_escapes_recorded_dead_end(setup) -> None:
    hand, shape, la, myopic = setup
    hs, stay, aux, rel, d = _state("dead_end")
    my = myopic[PLAN_MU].select(hs, stay, aux, d)
    assert isinstance(my, GraspChoice)
    # the myopic choice is a dead end: the switch after it has no reachable target
    assert not _next_switch_ok(hand, shape, myopic, hs, stay, aux, rel, d, my.u, my.elbow)
    got = la.select(hs, stay, aux, d)
    assert isinstance(got, GraspChoice)
    assert got.info["lookahead"] == "changed"
    assert not math.isclose(got.u, my.u, abs_tol=1e-6)
    assert _next_switch_ok(hand, shape, myopic, hs, stay, aux, rel, d, got.u, got.elbow)
    # deterministic: the same state gives the same choice
    again = la.select(hs, stay, aux, d)
    assert isinstance(again, GraspChoice) and again.u == got.u and again.elbow == got.elbow


def test_bad_options_are_named(setup) -> None:
    from gaitopt.errors import InputError

    hand, shape, _, _ = setup
    with pytest.raises(InputError, match="k"):
        LookaheadGraspSelect(hand, shape, MU, k=0)
    with pytest.raises(InputError, match="spread"):
        LookaheadGraspSelect(hand, shape, MU, spread=-1)
