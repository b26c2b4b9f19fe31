"""The paper's Grasp Select, batched (all target lines in one IK and collision batch), against
Algorithm 3 evaluated line by line with the scalar Cartesian_Trajectory and COLLISION_DETECT
test it replaced: the same feasible list (targets, points, final angles) and the same choice."""

import math

import numpy as np
import pytest
from test_prim_helpers import limit_states, setup

from gaitopt.core import se2
from gaitopt.primitives.common import TWO_PI, contact_u, target_ranges
from gaitopt.primitives.paper import (
    PaperGraspSelect,
    batch_cartesian_ik,
    cartesian_trajectory,
    trajectory_collides,
)
from gaitopt.primitives.state import GraspChoice, GraspFailure


def _reference_feasible(sel, state, stay, aux):
    """Algorithm 3's loop as printed: one line per discretized target."""
    u_stay = contact_u(sel.shape, sel.hand, state, stay)
    pose = np.asarray(state.pose, float)
    g_po = se2.g(*(float(v) for v in pose))
    th_aux = np.asarray(state.theta[aux], float)
    out = []
    for lo, hi in target_ranges(sel.db, u_stay):
        n = max(2, math.ceil((hi - lo) * sel.n_per_rad) + 1)
        eps = 1e-6 * (hi - lo)
        for u in np.linspace(lo + eps, hi - eps, n):
            x = se2.transform(g_po, sel.shape.point(u))
            traj = cartesian_trajectory(sel.hand, aux, th_aux, x, sel.n_traj)
            if traj is None:
                continue
            if not trajectory_collides(sel.hand, sel.shape, aux, traj, pose):
                out.append((float(u) % TWO_PI, x, traj[-1]))
    return out


@pytest.mark.parametrize("cell", [(0.06, 1.3, 45.0), (0.07, 1.1, 40.0), (0.08, 1.1, 45.0)])
def test_batched_paper_grasp_select_matches_the_line_by_line_algorithm(cell):
    a, ba, mu = cell
    shape, hand, db = setup(a, ba, mu)
    sel = PaperGraspSelect(hand, shape, mu, database=db)
    n_feas = n_choice = 0
    for ls in limit_states(8, a, ba, mu):
        ref = _reference_feasible(sel, ls.state, ls.stay, ls.aux)
        got = sel.feasible_list(ls.state, ls.stay, ls.aux)
        assert [f[0] for f in got] == [f[0] for f in ref]
        for g, r in zip(got, ref, strict=True):
            assert np.array_equal(g[1], r[1]) and np.array_equal(g[2], r[2])
        n_feas += len(ref)
        c = sel.select(ls.state, ls.stay, ls.aux, ls.direction)
        if not ref:
            assert isinstance(c, GraspFailure) and c.reason == "none_reachable"
            continue
        xs = [f[1][0] for f in ref]
        k = int(np.argmin(xs)) if ls.direction > 0 else int(np.argmax(xs))
        assert isinstance(c, GraspChoice)
        assert c.u == ref[k][0] and np.array_equal(c.point, ref[k][1])
        assert np.array_equal(c.theta_target, ref[k][2]) and c.info["feasible"] == len(ref)
        n_choice += 1
    assert n_feas > 0 and n_choice > 0


def test_batch_ik_matches_the_scalar_line():
    shape, hand, _ = setup()
    ls = limit_states(2)[0]
    th0 = np.asarray(ls.state.theta[ls.aux], float)
    us = np.linspace(0.0, 2 * np.pi, 40)
    xs = se2.transform(se2.g(*ls.state.pose), shape.point(us))
    th = batch_cartesian_ik(hand, ls.aux, th0, xs, 50)
    n_ok = 0
    for k, x in enumerate(xs):
        line = cartesian_trajectory(hand, ls.aux, th0, x, 50)
        assert (line is None) == bool(np.isnan(th[k]).any())
        if line is not None:
            n_ok += 1
            d1 = np.angle(np.exp(1j * (th[k, :, 0] - line[:, 0])))  # theta_1 modulo 2 pi
            assert np.abs(d1).max() < 1e-12 and np.abs(th[k, :, 1] - line[:, 1]).max() < 1e-12
    assert 0 < n_ok < len(xs)
