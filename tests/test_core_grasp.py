"""Grasp map G (eq. 2), hand Jacobian J_h (eq. 3) and the manipulation constraint (eq. 4).

G and J_h are checked against a direct construction (forces and torques summed by hand; the
contact-point velocity constraint v_finger = v_object built from finite differences of the
forward kinematics), and eq. (4) is integrated with scipy over 30 degrees of rotation.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from gaitopt.core import se2
from gaitopt.core.feasible import find_fc_grasp
from gaitopt.core.grasp import (
    B,
    SingularGrasp,
    contact_frame,
    grasp_map,
    grasp_map_u,
    hand_jacobian,
    manipulation_rate,
    pose_rate,
    solve_manipulation,
)
from gaitopt.core.hand import Hand, default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError

E = Ellipse(0.06, 0.078)
U = st.floats(0.0, 2 * math.pi)


def test_wrench_basis_is_eq1():
    np.testing.assert_array_equal(B, [[1, 0], [0, 1], [0, 0]])


@given(U, U, st.lists(st.floats(-5, 5), min_size=4, max_size=4))
def test_grasp_map_matches_direct_sum_of_forces(u1, u2, f):
    G = grasp_map_u(E, [u1, u2])
    assert G.shape == (3, 4)
    wrench = np.zeros(3)
    for k, u in enumerate((u1, u2)):
        p, t, n = E.point(u), E.tangent(u), E.normal(u)
        force = f[2 * k] * t + f[2 * k + 1] * n  # [f_t, f_n] in the contact frame
        wrench += [force[0], force[1], p[0] * force[1] - p[1] * force[0]]
    np.testing.assert_allclose(G @ np.array(f), wrench, atol=1e-12)


def _setup(phi):
    hand = default_hand(E)
    pose = (0.002, -0.001, phi)
    g = find_fc_grasp(hand, E, 45.0, pose, n_u=60)
    assert g is not None
    theta = np.zeros((3, 2))
    theta[[0, 1, 2]] = [0.3, 1.0]
    for f, th in zip(g.fingers, g.theta, strict=True):
        theta[f] = th
    return hand, pose, g, theta


@pytest.mark.parametrize("phi", [0.0, 0.7, 2.0])
def test_hand_jacobian_and_GT_match_contact_velocity_constraint(phi):
    hand, pose, g, theta = _setup(phi)
    g_po = se2.g(*pose)
    frames = [contact_frame(E, u) for u in g.u]
    J = hand_jacobian(hand, theta, list(g.fingers), frames, pose)
    G = grasp_map(frames)
    rng = np.random.default_rng(1)
    thdot = rng.normal(size=4)
    Vb = rng.normal(size=3)
    h = 1e-6
    for r, i in enumerate(g.fingers):
        R_pc = g_po[:2, :2] @ frames[r][:2, :2]
        # fingertip velocity in P from finite differences of the forward kinematics
        Jfd = np.column_stack(
            [(hand.fk(theta[i] + d, i) - hand.fk(theta[i] - d, i)) / (2 * h) for d in np.eye(2) * h]
        )
        v_tip = Jfd @ thdot[2 * r : 2 * r + 2]
        np.testing.assert_allclose(J[2 * r : 2 * r + 2] @ thdot, R_pc.T @ v_tip, atol=1e-9)
        # velocity of the object's material point at the contact: R_po (v + omega x c)
        c = frames[r][:2, 2]
        v_obj = g_po[:2, :2] @ (Vb[:2] + Vb[2] * np.array([-c[1], c[0]]))
        np.testing.assert_allclose((G.T @ Vb)[2 * r : 2 * r + 2], R_pc.T @ v_obj, atol=1e-14)
    # block-diagonal structure of eq. (3)
    assert np.all(J[0:2, 2:4] == 0) and np.all(J[2:4, 0:2] == 0)


def test_solve_manipulation_satisfies_eq4_and_sticks():
    hand, pose, g, theta = _setup(0.4)
    Vb = np.array([0.0, 0.0, 0.5])
    thdot = solve_manipulation(hand, theta, list(g.fingers), E, pose, Vb)
    other = ({0, 1, 2} - set(g.fingers)).pop()
    np.testing.assert_array_equal(thdot[other], [0.0, 0.0])
    g_po = se2.g(*pose)
    for i in g.fingers:
        tip = hand.fk(theta[i], i)
        v_tip = hand.jacobian_point_palm(theta[i], i) @ thdot[i]
        r = tip - g_po[:2, 2]
        np.testing.assert_allclose(v_tip, Vb[2] * np.array([-r[1], r[0]]), atol=1e-12)


def _two_finger_test_hand(u, delta=0.02):
    """Two fingers whose bases sit delta outside the mid-point of each contact's 30-deg arc."""
    c = E.point(np.asarray(u))
    bases = []
    for ci in c:
        psi = math.atan2(ci[1], ci[0]) + math.radians(15)
        R = float(np.linalg.norm(ci)) + delta
        bases.append(se2.g(R * math.cos(psi), R * math.sin(psi), psi + math.pi))
    return Hand(np.stack(bases)), c


def test_integrating_eq4_over_30_degrees_keeps_fingertips_on_body_points():
    hand, c = _two_finger_test_hand([math.radians(10), math.radians(190)])
    th0 = np.stack([hand.ik(c[0], 0, -1), hand.ik(c[1], 1, -1)])

    def rhs(t, y):
        td, pd = manipulation_rate(hand, y[:4].reshape(2, 2), [0, 1], E, y[4:], [0.0, 0.0, 1.0])
        return np.concatenate([td.ravel(), pd])

    phi_end = math.radians(30)
    sol = solve_ivp(rhs, [0, phi_end], np.concatenate([th0.ravel(), [0, 0, 0]]),
                    rtol=1e-10, atol=1e-12, dense_output=True)
    assert sol.status == 0
    assert sol.y[6, -1] == pytest.approx(phi_end)
    for t in np.linspace(0, phi_end, 16):
        y = sol.sol(t)
        theta, pose = y[:4].reshape(2, 2), y[4:]
        g_op = se2.g_inv(se2.g(*pose))
        for i in range(2):
            assert np.linalg.norm(se2.transform(g_op, hand.fk(theta[i], i)) - c[i]) < 1e-6
            assert not hand.ws_limit(theta[i])
            assert not hand.collision_detect(theta[i], i, E, pose)
    # the fingers really moved (not a trivial solution)
    assert np.max(np.abs(sol.y[:4, -1] - sol.y[:4, 0])) > 0.5


def test_singular_finger_raises_and_bad_input():
    hand = default_hand(E)
    theta = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 1.0]])  # finger 0 straight
    with pytest.raises(SingularGrasp):  # contact frames at the fingertips (the default)
        solve_manipulation(hand, theta, [0, 2], E, (0, 0, 0), [0, 0, 1])
    # a frame away from the tip is the velocity of another point: not singular, and then the
    # tip velocity differs from the object point velocity (frames must sit at the tips)
    J = hand_jacobian(hand, theta, [0, 2], [contact_frame(E, 1.6), contact_frame(E, 5.0)],
                      (0, 0, 0))
    assert np.linalg.matrix_rank(J) == 4
    with pytest.raises(InputError, match="theta"):
        solve_manipulation(hand, np.zeros((2, 2)), [0, 1], E, (0, 0, 0), [0, 0, 1])
    with pytest.raises(InputError, match="contacts"):
        solve_manipulation(hand, theta, [0, 0], E, (0, 0, 0), [0, 0, 1])
    with pytest.raises(InputError, match="V_b"):
        solve_manipulation(hand, theta, [0, 2], E, (0, 0, 0), [0, 0, float("nan")])


def test_pose_rate():
    np.testing.assert_allclose(pose_rate((1, 2, math.pi / 2), [1.0, 0.0, 0.3]), [0, 1, 0.3],
                               atol=1e-15)


def test_default_hand_manipulates_until_a_limit_and_sticks():
    # from a holdable FC grasp, integrate eq. (4) until WS_LIMIT or COLLISION_DETECT fires
    hand = default_hand(E)
    g = find_fc_grasp(hand, E, 45.0, (0.0, 0.0, 0.0), n_u=90)
    assert g is not None
    fingers = list(g.fingers)
    theta0 = np.zeros((3, 2))
    theta0[:] = [0.3, 1.0]
    for f, th in zip(g.fingers, g.theta, strict=True):
        theta0[f] = th
    body = [E.point(u) for u in g.u]

    def rhs(t, y):
        td, pd = manipulation_rate(hand, y[:6].reshape(3, 2), fingers, E, y[6:], [0, 0, 1.0])
        return np.concatenate([td.ravel(), pd])

    def limit(t, y):
        th = y[:6].reshape(3, 2)
        return min(abs(th[f, 1]) for f in fingers) - hand.theta_preset

    limit.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, [0, math.radians(40)], np.concatenate([theta0.ravel(), [0, 0, 0]]),
                    rtol=1e-10, atol=1e-12, events=limit)
    y = sol.y[:, -1]
    assert math.degrees(y[8]) > 2.0  # it did rotate
    g_op = se2.g_inv(se2.g(*y[6:]))
    for f, c in zip(fingers, body, strict=True):
        assert np.linalg.norm(se2.transform(g_op, hand.fk(y[:6].reshape(3, 2)[f], f)) - c) < 1e-6
