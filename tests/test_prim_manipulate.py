"""Manipulate (Algorithm 1) against independent computations.

The reference for where a limit occurs is a bisection on the object angle using only the core's
closed-form IK of the body-fixed contacts and the hand's own WS_LIMIT / COLLISION_DETECT (no
ODE, no event function of ours).
"""

import math

import numpy as np
import pytest
from test_prim_helpers import limit_states, setup

from gaitopt.core import se2
from gaitopt.errors import InputError
from gaitopt.primitives import manipulate
from gaitopt.primitives.manipulate import finger_limited


def _start_state(ls):
    """The limit state's grasp (stay, release), rewound: a fresh grasp before any limit."""
    return ls


def _ik_limit_angle(hand, shape, st, fingers, d, elbows, us, lo, hi):
    """Bisection on the rotation s in [lo, hi] (lo clear, hi limited) using IK + hand checks."""
    x, y, phi0 = (float(v) for v in st.pose)

    def limited(s):
        pose = (x, y, phi0 + d * s)
        g = se2.g(*pose)
        for f in fingers:
            th = hand.ik(se2.transform(g, shape.point(us[f])), f, elbows[f])
            if th is None or finger_limited(hand, shape, th, f, pose):
                return True
        return False

    assert not limited(lo) and limited(hi)
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if limited(mid) else (mid, hi)
    return hi


@pytest.mark.parametrize("k", range(4))
def test_manipulate_stops_at_the_independent_limit_within_001_deg(k):
    shape, hand, _ = setup()
    ls = limit_states(4)[k]
    # restart from the grasp the sampler began with: rotate back by the recorded rotation
    st = ls.state
    fingers = (ls.stay, ls.release)
    elbows = {f: (1 if st.theta[f][1] >= 0 else -1) for f in fingers}
    us = {f: float(st.u[f]) for f in fingers}
    x, y, phi_lim = (float(v) for v in st.pose)
    d = ls.direction
    start_phi = phi_lim - d * ls.rotation * 0.5
    g = se2.g(x, y, start_phi)
    theta = np.array(st.theta)
    for f in fingers:
        theta[f] = hand.ik(se2.transform(g, shape.point(us[f])), f, elbows[f])
    st0 = st.with_(theta=theta, pose=(x, y, start_phi))
    res = manipulate(hand, shape, st0, fingers, 0.7 * d)
    assert res.reason == "limit"
    s_ref = _ik_limit_angle(hand, shape, st0, fingers, d, elbows, us, 0.0,
                            abs(res.rotation) + math.radians(0.5))
    assert abs(abs(res.rotation) - s_ref) < math.radians(0.01)
    assert res.limits.any() and not res.limits[ls.aux]
    # fingertips stayed on their body points along the whole trajectory
    for th_k, ph in zip(res.traj, res.phi_traj, strict=True):
        g_op = se2.g_inv(se2.g(x, y, ph))
        for f in fingers:
            tip_b = se2.transform(g_op, hand.fk(th_k[f], f))
            assert np.linalg.norm(tip_b - shape.point(us[f])) < 1e-6
    # the third finger did not move
    assert np.array_equal(res.traj[:, ls.aux], np.broadcast_to(st0.theta[ls.aux],
                                                               res.traj[:, ls.aux].shape))


def test_phi_stop_sector_and_already_limited():
    shape, hand, _ = setup()
    ls = limit_states(4)[0]
    st = ls.state
    fingers = (ls.stay, ls.release)
    # at the limit already: the paper's loop does not run
    res = manipulate(hand, shape, st, fingers, 0.5 * ls.direction)
    assert res.reason == "already_limited" and res.rotation == 0.0
    # rotate the other way (away from the limit) a little, to a requested angle
    d = -ls.direction
    x, y, phi = (float(v) for v in st.pose)
    # step off the limit first with a short requested rotation
    stop = phi + d * math.radians(0.2)
    back = st.with_(pose=(x, y, phi))
    # the start is limited, so step via IK to a clear angle
    g = se2.g(x, y, phi + d * math.radians(0.05))
    theta = np.array(st.theta)
    assert st.u is not None
    for f in fingers:
        e = 1 if st.theta[f][1] >= 0 else -1
        theta[f] = hand.ik(se2.transform(g, shape.point(float(st.u[f]))), f, e)
    clear = back.with_(theta=theta, pose=(x, y, phi + d * math.radians(0.05)))
    if any(finger_limited(hand, shape, theta[f], f, clear.pose) for f in fingers):
        pytest.skip("limit is not left by reversing at this state")
    res = manipulate(hand, shape, clear, fingers, 0.5 * d, phi_stop=stop)
    assert res.reason in ("phi_stop", "limit")
    if res.reason == "phi_stop":
        assert res.phi == pytest.approx(stop, abs=1e-12)
    lo, hi = sorted((clear.phi, clear.phi + d * math.radians(0.1)))
    res = manipulate(hand, shape, clear, fingers, 0.5 * d,
                     sector_bounds=(lo - 1.0, hi) if d > 0 else (lo, hi + 1.0))
    assert res.reason in ("sector", "limit")
    if res.reason == "sector":
        assert abs(abs(res.rotation) - math.radians(0.1)) < 1e-9


def test_manipulate_rejects_bad_input():
    shape, hand, _ = setup()
    ls = limit_states(4)[0]
    with pytest.raises(InputError, match="phi_dot"):
        manipulate(hand, shape, ls.state, (ls.stay, ls.release), 0.0)
    with pytest.raises(InputError, match="fingers"):
        manipulate(hand, shape, ls.state, (ls.stay, ls.aux), 1.0)
    with pytest.raises(InputError, match="fingers"):
        manipulate(hand, shape, ls.state, (ls.stay, ls.stay), 1.0)
    with pytest.raises(InputError, match="phi_stop"):
        manipulate(hand, shape, ls.state, (ls.stay, ls.release), 1.0,
                   phi_stop=ls.state.phi - 1.0)


def test_fast_kernel_matches_core_jacobian_and_link_margin():
    """Manipulate's scalar eq. (4) kernel and COLLISION_DETECT margin against the core's
    hand_jacobian + np.linalg.solve and the array-based _link_margin they replace, over a
    grid of joint angles and object angles around real grasps."""
    from gaitopt.core.grasp import contact_frames_from_tips, grasp_map, hand_jacobian
    from gaitopt.primitives.manipulate import _Kernel, _link_margin

    shape, hand, _ = setup()
    rng = np.random.default_rng(3)
    n = 0
    for ls in limit_states(4):
        st = ls.state
        fingers = (ls.stay, ls.release)
        frames = contact_frames_from_tips(hand, st.theta, list(fingers), shape, st.pose)
        for d in (1.0, -1.0):
            V_b = np.array([0.0, 0.0, 0.6 * d])
            GtV = grasp_map(frames).T @ V_b
            x, y, phi0 = (float(v) for v in st.pose)
            kern = _Kernel(hand, shape, fingers, frames, GtV, (x, y), phi0, d, 0.6)
            for _ in range(25):
                s = float(rng.uniform(0.0, 0.5))
                theta = np.array(st.theta) + rng.normal(0.0, 0.3, st.theta.shape)
                yv = np.concatenate([theta[fingers[0]], theta[fingers[1]]])
                J = hand_jacobian(hand, theta, list(fingers), frames, (x, y, phi0 + d * s))
                ref = np.linalg.solve(J, GtV) / 0.6
                np.testing.assert_allclose(kern.rates(s, yv), ref, rtol=1e-10, atol=1e-12)
                for k, f in enumerate(fingers):
                    m_ref = _link_margin(hand, shape, theta[f], f,
                                         np.array([x, y, phi0 + d * s]))
                    assert abs(kern.link_margin(k, theta[f][0], theta[f][1], s) - m_ref) < 1e-12
                n += 1
    assert n == 200
