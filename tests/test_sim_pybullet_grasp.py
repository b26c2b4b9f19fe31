"""The grasp_force controller: its contact-force math (against scipy's LP and direct sums), the
reference filter, and in pybullet: the internal force carries the grasp, the squeeze is blended
at a switch, runs are deterministic."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import linprog

from gaitopt.core.shapes import Ellipse
from gaitopt.sim.grasp_control import (
    chord_ratio,
    contact_jacobian,
    ellipse_closest,
    pair_forces,
    shape_reference,
    wrench_of,
)

SHAPE = Ellipse(0.06, 0.078)


def _tangent(n: np.ndarray) -> np.ndarray:
    return np.stack([-n[..., 1], n[..., 0]], axis=-1)


def _in_cones(f: np.ndarray, n: np.ndarray, mu: float, f_min: float) -> bool:
    t = _tangent(n)
    for k in range(2):
        fn, ft = float(f[k] @ n[k]), float(f[k] @ t[k])
        if fn < f_min - 1e-9 or abs(ft) > mu * fn + 1e-9:
            return False
    return True


def _best_alpha_lp(c: np.ndarray, n: np.ndarray, w: np.ndarray, mu_e: float,
                   f_min: float) -> float:
    """Independent reference: the largest alpha in [0, 1] with forces f (2, 2) such that
    G f = alpha w (torque about the origin) and f in the mu_e cones with n.f >= f_min
    (scipy HiGHS; variables f (4,), alpha)."""
    G = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0],
                  [-c[0, 1], c[0, 0], -c[1, 1], c[1, 0]]])
    A_eq = np.hstack([G, -w[:, None]])
    t = _tangent(n)
    A_ub, b_ub = [], []
    for k in range(2):
        for a, b in ((n[k], f_min), (mu_e * n[k] + t[k], 0.0), (mu_e * n[k] - t[k], 0.0)):
            row = np.zeros(5)
            row[2 * k:2 * k + 2] = -a
            A_ub.append(row)
            b_ub.append(-b)
    res = linprog(np.array([0, 0, 0, 0, -1.0]), A_ub=np.array(A_ub), b_ub=np.array(b_ub),
                  A_eq=A_eq, b_eq=np.zeros(3),
                  bounds=[(None, None)] * 4 + [(0.0, 1.0)], method="highs")
    assert res.status == 0
    return float(res.x[4])


@pytest.mark.parametrize("mu_deg", [30.0, 45.0])
def test_pair_forces_balance_the_scaled_wrench_inside_the_cones(mu_deg):
    """On force-closure pairs, the forces sum exactly to alpha W (force and torque summed
    directly), lie in the margin cones with the least normal force, and alpha is the largest
    feasible one (scipy's LP, no cap on the squeeze)."""
    mu = math.tan(math.radians(mu_deg))
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(40):
        u0 = rng.uniform(0, 2 * math.pi)
        u1 = u0 + math.pi + rng.uniform(-0.4, 0.4)
        c, n = SHAPE.point(np.array([u0, u1])), SHAPE.normal(np.array([u0, u1]))
        need = chord_ratio(c, n)
        if not need < 0.9 * mu:
            continue
        w = rng.normal(size=3) * np.array([0.5, 0.5, 0.02])
        f, alpha = pair_forces(c, n, np.zeros(2), w, 1.0, mu, 0.9, 0.2)
        np.testing.assert_allclose(wrench_of(f, c, np.zeros(2)), alpha * w, atol=1e-9)
        assert _in_cones(f, n, 0.9 * mu, 0.2)
        ref = _best_alpha_lp(c, n, w, 0.9 * mu, 0.2)
        assert alpha == pytest.approx(ref, abs=1e-5)
        checked += 1
    assert checked >= 10


def test_pair_forces_near_the_cone_edge_stay_balanced():
    """A force-closure pair whose chord is outside the 0.9 mu margin cone (a grasp Grasp
    Select can return, chord 42-44 deg off the normal at mu = 45 deg): the forces are balanced
    (no net wrench beyond alpha W) and inside the true cones; projecting each force into its
    cone separately would leave a net wrench that spins the free object up."""
    mu_deg = 45.0
    mu = math.tan(math.radians(mu_deg))
    # find a pair with 0.9 mu < chord ratio < mu
    us = None
    for u0 in np.linspace(0, 2 * math.pi, 181):
        for du in np.linspace(-1.4, 1.4, 281):
            pair = np.array([u0, u0 + math.pi + du])
            r = chord_ratio(SHAPE.point(pair), SHAPE.normal(pair))
            if 0.93 * mu < r < 0.97 * mu:
                us = pair
                break
        if us is not None:
            break
    assert us is not None
    c, n = SHAPE.point(us), SHAPE.normal(us)
    w = np.array([0.0, 0.0, 0.002])
    f, alpha = pair_forces(c, n, np.zeros(2), w, 1.0, mu, 0.9, 0.2)
    np.testing.assert_allclose(wrench_of(f, c, np.zeros(2)), alpha * w, atol=1e-9)
    assert _in_cones(f, n, mu, 0.2)
    # a chord outside the true cone (not force closure): the bare squeeze, still balanced
    bad = np.array([0.3, 0.3 + math.pi / 2])
    cb, nb = SHAPE.point(bad), SHAPE.normal(bad)
    fb, ab = pair_forces(cb, nb, np.zeros(2), w, 1.0, mu)
    assert ab == 0.0
    np.testing.assert_allclose(wrench_of(fb, cb, np.zeros(2)), 0.0, atol=1e-12)


def test_pair_forces_cap_the_squeeze_and_scale_the_wrench_instead():
    """Near its cone edge a pair carries a torque only with a large squeeze: uncapped, the
    squeeze grows past the cap and the whole wrench is realized; capped, the squeeze stays
    at the cap and the wrench is scaled down (still balanced, still in the cones)."""
    mu = 1.0
    us = None
    for du in np.linspace(0.0, 1.4, 281):
        pair = np.array([0.2, 0.2 + math.pi + du])
        if chord_ratio(SHAPE.point(pair), SHAPE.normal(pair)) > 0.8 * mu:
            us = pair
            break
    assert us is not None
    c, n = SHAPE.point(us), SHAPE.normal(us)
    d = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])

    def squeeze_of(f: np.ndarray) -> float:
        # the internal force: the chord component of f_0 - f_1 beyond the least-norm wrench
        G = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0],
                      [-c[0, 1], c[0, 0], -c[1, 1], c[1, 0]]])
        z = np.concatenate([d, -d]) / math.sqrt(2.0)
        resid = f.reshape(4) - np.linalg.pinv(G) @ (G @ f.reshape(4))
        return float(resid @ z) / math.sqrt(2.0)

    w = np.array([0.0, 0.0, 0.2])
    f_free, a_free = pair_forces(c, n, np.zeros(2), w, 1.0, mu, 0.9, 0.2)
    f_cap, a_cap = pair_forces(c, n, np.zeros(2), w, 1.0, mu, 0.9, 0.2, max_squeeze=1.5)
    assert a_free == 1.0 and squeeze_of(f_free) > 1.5
    assert a_cap < 1.0 and squeeze_of(f_cap) <= 1.5 + 1e-9
    np.testing.assert_allclose(wrench_of(f_cap, c, np.zeros(2)), a_cap * w, atol=1e-9)
    assert _in_cones(f_cap, n, 0.9 * mu, 0.2)


def test_shape_reference_bounds_the_acceleration_and_tracks_a_ramp():
    w_r, dt = 30.0, 5e-4
    q, v = np.zeros(3), np.zeros(3)
    v_d = np.array([0.0, 0.0, 0.8])  # the plan's velocity step
    a_max = 0.0
    for k in range(1, 4001):
        q_d = v_d * k * dt
        q, v, a = shape_reference(q, v, q_d, v_d, w_r, dt)
        a_max = max(a_max, float(np.abs(a[2])))
    # the step gives at most 2 w_r v (plus the plan's first step of motion, w_r^2 v dt)
    assert a_max <= 2 * w_r * 0.8 * (1 + w_r * dt) + 1e-9
    assert abs(q[2] - v_d[2] * 4000 * dt) <= 1.01 * v_d[2] * dt  # ramp: lag of one step at most
    assert abs(v[2] - 0.8) < 1e-6


def test_contact_jacobian_against_finite_differences():
    """The link-2 point at an offset from the tip centre: its velocity from finite differences
    of planar 2R kinematics (the offset turns with link 2)."""
    l1, l2 = 0.02, 0.01
    th = np.array([0.4, 1.1])
    o_local = np.array([0.001, -0.0015])  # the offset in link 2's frame at th

    def point(t: np.ndarray) -> np.ndarray:
        a = t[0] + t[1]
        tip = np.array([l1 * math.cos(t[0]) + l2 * math.cos(a),
                        l1 * math.sin(t[0]) + l2 * math.sin(a)])
        rot = np.array([[math.cos(a - th.sum()), -math.sin(a - th.sum())],
                        [math.sin(a - th.sum()), math.cos(a - th.sum())]])
        return tip + rot @ o_local

    J_tip = np.array([[-l1 * math.sin(th[0]) - l2 * math.sin(th.sum()), -l2 * math.sin(th.sum())],
                      [l1 * math.cos(th[0]) + l2 * math.cos(th.sum()), l2 * math.cos(th.sum())]])
    h = 1e-7
    J_fd = np.column_stack([(point(th + h * e) - point(th - h * e)) / (2 * h) for e in np.eye(2)])
    np.testing.assert_allclose(contact_jacobian(J_tip, o_local), J_fd, atol=1e-8)


def test_ellipse_closest_matches_the_exact_closest_point():
    """Newton from a nearby guess against Ellipse.closest_point (Eberly's method, no guess):
    parameter, inward normal and signed distance of points within 3 mm of the boundary."""
    rng = np.random.default_rng(11)
    for _ in range(500):
        u = rng.uniform(0, 2 * math.pi)
        off = rng.uniform(-0.003, 0.003)
        p = SHAPE.point(u) - off * SHAPE.normal(u)  # off > 0: outside
        _, u_ref = SHAPE.closest_point(p)
        got_u, n, d = ellipse_closest(SHAPE.a, SHAPE.b, p, u + rng.uniform(-0.05, 0.05))
        assert abs(math.remainder(got_u - float(u_ref), 2 * math.pi)) < 1e-10
        np.testing.assert_allclose(n, SHAPE.normal(float(u_ref)), atol=1e-10)
        assert d == pytest.approx(float(SHAPE.signed_distance(p)), abs=1e-12)


# ------------------------------------------------------------------------------- pybullet
def _pinch(squeeze_N: float = 1.0, mu_deg: float = 45.0):  # type: ignore[no-untyped-def]
    from test_sim_plant import _pybullet

    return _pybullet(mu_deg, squeeze_N=squeeze_N)


def test_the_internal_force_carries_the_grasp():
    """The same small tangential push (0.05 N along the contact tangents) on the pinched
    object: held (< 1 mm) with the default squeeze, pulled out (> 10 mm) with a squeeze of
    1 mN, whose friction resists only 2 tan(mu) mN."""
    from test_sim_plant import _hold

    moved = {}
    for squeeze in (1.0, 1e-3):
        plant, _, theta, _ = _pinch(squeeze)
        try:
            st0 = plant.execute(_hold(theta, 0.05, [(0, 1)]))
            plant.step_hooks.append(  # type: ignore[attr-defined]
                lambda pl, k: pl.apply_object_force(np.array([0.0, 0.05])))
            st = plant.execute(_hold(theta, 0.3, [(0, 1)]))
            moved[squeeze] = float(np.hypot(*(st.pose[:2] - st0.pose[:2])))
        finally:
            plant.close()
    assert moved[1.0] < 1e-3, moved
    assert moved[1e-3] > 1e-2, moved


def test_a_switch_blends_the_squeeze_from_the_old_pair_to_the_new():
    """After a pinch (0, 1), a segment squeezing (0, 2) while finger 1 still touches is a grasp
    switch: the released finger 1 stays under force control, pressing, for the blend
    (``GraspForceGains.blend_s``) and only then goes to its position motor."""
    from test_sim_plant import _hold

    plant, _, theta, _ = _pinch(1.0)
    try:
        plant.execute(_hold(theta, 0.1, [(0, 1)]))
        modes: list[str | None] = []
        plant.step_hooks.append(  # type: ignore[attr-defined]
            lambda pl, k: modes.append(pl._modes.get(1)))
        blend = plant.gains.blend_s  # type: ignore[attr-defined]
        plant.execute(_hold(theta, 2 * blend, [(0, 2)]))
        n_blend = round(blend / plant._cfg.dt)  # type: ignore[attr-defined]
        assert modes[:n_blend] == ["torque"] * n_blend
        assert modes[n_blend:] == ["position"] * (len(modes) - n_blend)
    finally:
        plant.close()


@pytest.mark.slow
def test_pybullet_run_is_deterministic():
    """Two runs of one configuration give the same record (poses, forces, slip, times)."""
    from gaitopt.sim.api import RunConfig, run

    recs = [run(RunConfig(plant="pybullet", rotation_deg=8.0, frames=False)) for _ in range(2)]
    a, b = (r.summary() for r in recs)
    for k in ("net_rotation_deg", "grasp_switches", "dropped", "max_center_drift_m",
              "sim_seconds", "stop_reason"):
        assert a[k] == b[k], k
    assert len(recs[0].steps) == len(recs[1].steps) > 0
    for s0, s1 in zip(recs[0].steps, recs[1].steps, strict=True):
        assert s0.pose == s1.pose and s0.normal_force == s1.normal_force
        assert s0.slip_m == s1.slip_m and s0.sim_time == s1.sim_time


def _min_cone_margin(f: np.ndarray, n: np.ndarray, mu: float) -> float:
    """Smallest angular margin (rad) of forces ``f`` (2, 2) inside cones of half-angle
    ``atan(mu)`` about the normals ``n`` (2, 2)."""
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    ang = np.abs(np.arctan2(np.sum(f * t, axis=1), np.sum(f * n, axis=1)))
    return float(math.atan(mu) - ang.max())


def test_pair_forces_max_margin_matches_a_brute_force_scan_of_the_internal_force():
    """``max_margin``: the forces carry the whole wrench, keep the least normal force and the
    joint torque limit, and their smallest cone margin equals the best over a fine scan of
    the internal force ``s`` along the chord (an independent search over the null space of
    G), within 1e-3 rad; it is never below the nearest-squeeze rule's."""
    mu = math.tan(math.radians(45.0))
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(60):
        u0 = rng.uniform(0, 2 * math.pi)
        us = np.array([u0, u0 + math.pi + rng.uniform(-0.5, 0.5)])
        c, n = SHAPE.point(us), SHAPE.normal(us)
        if not chord_ratio(c, n) < 0.8 * mu:
            continue
        w = rng.normal(size=3) * np.array([0.3, 0.3, 0.01])
        J = rng.normal(size=(2, 2, 2)) * 0.02
        tau_max = 0.2
        f0, a0 = pair_forces(c, n, np.zeros(2), w, 1.0, mu, 0.9, 0.2, 2.0)
        f, alpha = pair_forces(c, n, np.zeros(2), w, 1.0, mu, 0.9, 0.2, 2.0, True, J, tau_max)
        if alpha < 1.0 or a0 < 1.0:
            continue
        np.testing.assert_allclose(wrench_of(f, c, np.zeros(2)), w, atol=1e-9)
        assert np.all(np.sum(f * n, axis=1) >= 0.2 - 1e-9)
        assert max(abs(float(J[k][:, j] @ f[k])) for k in range(2) for j in range(2)) <= (
            tau_max + 1e-9)
        # the scan: f = f_w + s z for the least-norm f_w and z = (d, -d)
        d = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
        G = np.array([[1, 0, 1, 0], [0, 1, 0, 1],
                      [-c[0, 1], c[0, 0], -c[1, 1], c[1, 0]]], dtype=float)
        fw = (np.linalg.pinv(G) @ w).reshape(2, 2)
        S = np.linspace(-3.0, 2.0, 20001)
        fs = fw[None] + S[:, None, None] * np.array([d, -d])[None]  # (K, 2, 2)
        ok = np.all(np.einsum("kcx,cx->kc", fs, n) >= 0.2, axis=1)
        tq = np.einsum("cxj,kcx->kcj", J, fs)  # joint torques (K, contact, joint)
        ok &= np.all(np.abs(tq) <= tau_max, axis=(1, 2))
        t = np.stack([-n[:, 1], n[:, 0]], axis=1)
        ang = np.abs(np.arctan2(np.einsum("kcx,cx->kc", fs, t), np.einsum("kcx,cx->kc", fs, n)))
        margins = math.atan(mu) - ang.max(axis=1)
        best = float(margins[ok].max()) if ok.any() else -math.inf
        if best > math.atan(0.9 * mu) - math.atan(mu) + 1e-3:
            got = _min_cone_margin(f, n, mu)
            assert got == pytest.approx(best, abs=1e-3)
            assert got >= _min_cone_margin(f0, n, mu) - 1e-9
            checked += 1
    assert checked >= 10


def test_grasp_force_controller_at_rest_applies_the_pairs_squeeze_through_j_c_transpose():
    """The controller class on a hand-built measurement (no simulator): object at its
    reference and at rest, tips on the contacts and still, so the torques are exactly
    ``J_c^T f`` of :func:`pair_forces`' squeeze (no wrench, no damping), zero for the third
    finger; the registry maps the name to the class."""
    from gaitopt.sim.grasp_control import (
        GRASP_CONTROLS,
        FingerMeasurement,
        GraspForceController,
        GraspForceGains,
        GraspMeasurement,
        contact_jacobian,
    )

    assert GRASP_CONTROLS.get("grasp_force") is GraspForceController
    us = np.array([0.3, 0.3 + math.pi - 0.4])
    c, n = SHAPE.point(us), SHAPE.normal(us)
    rho = 5e-4
    rng = np.random.default_rng(3)
    fingers = {k: FingerMeasurement(c[k] - rho * n[k], rng.normal(size=(2, 2)) * 0.02, 1.0,
                                    np.zeros(2), n[k], 0.0, np.eye(2) * 1e-5) for k in range(2)}
    pose = np.zeros(3)
    m = GraspMeasurement(pose, np.zeros(3), fingers, np.array([0.05, 0.05, 1e-4]),
                         np.zeros(3), 1.0, 1.0, rho, 250.0, 3, 0.2)
    gains = GraspForceGains()
    tau = GraspForceController(gains).torques(m, [((0, 1), 1.0)], pose, np.zeros(3),
                                              np.zeros(3))
    f, alpha = pair_forces(c, n, np.zeros(2), np.zeros(3), 1.0, 1.0, gains.friction_use,
                           gains.min_normal_fraction, gains.max_squeeze)
    assert alpha == 1.0
    for k in range(2):
        J_c = contact_jacobian(fingers[k].J, rho * n[k])
        np.testing.assert_allclose(tau[k], J_c.T @ f[k], atol=1e-12)
    assert np.all(tau[2] == 0.0)
