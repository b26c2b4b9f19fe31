"""The plants: pybullet DIRECT (planarity, friction, squeeze grasp, determinism) and kinematic."""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest

from gaitopt.core.hand import Hand
from gaitopt.core.se2 import g
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError, UnknownNameError
from gaitopt.sim.plant import PlantConfig, Segment, hand_geometry, make_plant

A, B = 0.06, 0.078
SHAPE = Ellipse(A, B)


def _pinch_hand() -> Hand:
    """Two fingers facing each other across the ellipse's x axis, tips reaching (+-a, 0), and a
    third parked above."""
    R = A + 0.022
    return Hand(np.stack([g(R, 0.0, math.pi), g(-R, 0.0, 0.0), g(0.0, B + 0.03, -math.pi / 2)]))


def _pinch_theta(hand: Hand) -> np.ndarray:
    th0 = hand.ik(np.array([A, 0.0]), 0, elbow=1)
    th1 = hand.ik(np.array([-A, 0.0]), 1, elbow=1)
    assert th0 is not None and th1 is not None
    return np.stack([th0, th1, np.array([math.pi, 1.0])])


def _hold(theta: np.ndarray, dur: float, squeeze: list[tuple[int, int]]) -> Segment:
    return Segment(np.array([0.0, dur]), np.stack([theta, theta]), squeeze=squeeze)


def _pybullet(mu_deg: float = 45.0, **kw: float):  # type: ignore[no-untyped-def]
    hand = _pinch_hand()
    theta = _pinch_theta(hand)
    plant = make_plant("pybullet")
    st = plant.reset(hand_geometry(hand), SHAPE, PlantConfig(mu_deg=mu_deg, **kw), theta,
                     np.zeros(3))
    return plant, hand, theta, st


def test_registry_names_and_unknown():
    with pytest.raises(UnknownNameError, match="kinematic, pybullet"):
        make_plant("mujoco")


def test_hand_geometry_matches_hand_fk():
    hand = _pinch_hand()
    geo = hand_geometry(hand)
    rng = np.random.default_rng(0)
    for _ in range(20):
        th = rng.uniform(-math.pi, math.pi, 2)
        i = int(rng.integers(0, 3))
        np.testing.assert_allclose(geo.fingertip(th, i), hand.fk(th, i), atol=1e-12)
        # tip Jacobian against central finite differences of fk
        h = 1e-7
        J = np.column_stack([(hand.fk(th + h * e, i) - hand.fk(th - h * e, i)) / (2 * h)
                             for e in np.eye(2)])
        np.testing.assert_allclose(geo.tip_jacobian(th, i), J, atol=1e-7)
        # the scalar form the grasp controller uses is the same kinematics
        tip, Jk, det = geo.tip_kinematics(th, i)
        np.testing.assert_allclose(tip, geo.fingertip(th, i), atol=1e-15)
        np.testing.assert_allclose(Jk, geo.tip_jacobian(th, i), atol=1e-15)
        assert det == pytest.approx(abs(float(np.linalg.det(Jk))), rel=1e-9, abs=1e-18)


def test_initial_contacts_are_geometric_and_exact():
    plant, _, _, st = _pybullet()
    try:
        assert st.p.tolist() == [True, True, False]
        # the fingertip points are on the true ellipse (the mesh is offset by the link radius)
        np.testing.assert_allclose(st.tip_contact[0], [A, 0.0], atol=1e-9)
        np.testing.assert_allclose(st.tip_contact[1], [-A, 0.0], atol=1e-9)
    finally:
        plant.close()


def test_friction_coefficient_is_tan_mu():
    for mu in (20.0, 45.0):
        plant, _, _, _ = _pybullet(mu)
        try:
            f_obj, f_tip = plant.friction_coefficients()  # type: ignore[attr-defined]
            # Bullet multiplies the two bodies' coefficients
            assert f_obj * f_tip == pytest.approx(math.tan(math.radians(mu)), rel=1e-6)
        finally:
            plant.close()


def test_squeeze_sets_normal_force():
    plant, _, theta, _ = _pybullet(squeeze_N=1.5)
    try:
        st = plant.execute(_hold(theta, 0.3, [(0, 1)]))
        assert st.p.tolist() == [True, True, False]
        np.testing.assert_allclose(st.normal_force[:2], [1.5, 1.5], rtol=0.05)
        assert st.normal_force[2] == 0.0
    finally:
        plant.close()


@pytest.mark.parametrize("mu_deg", [30.0, 45.0])
def test_force_above_the_friction_limit_pulls_the_object_out(mu_deg):
    """An external force along the contact tangents (y) above 2 tan(mu) F_max cannot be
    resisted by friction (F_max: the largest internal force the grasp controller may raise
    the squeeze to, ``GraspForceGains.max_squeeze`` times ``squeeze_N``): the object slides
    through the grasp (tens of mm in 0.3 s), while a tenth of 2 tan(mu) squeeze_N is held
    (below 2 mm).
    Bullet's static friction creeps a little under load, so the holding side is checked
    with a margin, not at the exact limit."""
    from gaitopt.sim.grasp_control import GraspForceGains

    GF_MAX_SQUEEZE = GraspForceGains().max_squeeze

    limit = 2.0 * math.tan(math.radians(mu_deg)) * 1.0
    moved = {}
    for frac in (0.1, 1.5 * GF_MAX_SQUEEZE):
        plant, _, theta, _ = _pybullet(mu_deg, squeeze_N=1.0, joint_force_limit=1.0)
        try:
            st0 = plant.execute(_hold(theta, 0.1, [(0, 1)]))
            force = np.array([0.0, frac * limit])
            plant.step_hooks.append(  # type: ignore[attr-defined]
                lambda pl, k, f=force: pl.apply_object_force(f))
            st = plant.execute(_hold(theta, 0.3, [(0, 1)]))
            moved[frac] = float(np.hypot(*(st.pose[:2] - st0.pose[:2])))
        finally:
            plant.close()
    assert moved[0.1] < 2e-3, moved
    assert moved[1.5 * GF_MAX_SQUEEZE] > 2e-2, moved


def test_squeezed_grasp_holds_object_still_against_small_disturbance():
    plant, _, theta, _ = _pybullet(45.0, squeeze_N=1.0)
    try:
        st0 = plant.execute(_hold(theta, 0.1, [(0, 1)]))
        plant.step_hooks.append(  # type: ignore[attr-defined]
            lambda pl, k: pl.apply_object_force(np.array([0.05, 0.1]), 1e-3))
        st = plant.execute(_hold(theta, 0.5, [(0, 1)]))
        assert float(np.hypot(*(st.pose[:2] - st0.pose[:2]))) < 1e-3
        assert abs(st.pose[2] - st0.pose[2]) < math.radians(1.0)
        assert st.p[:2].all()
    finally:
        plant.close()


def test_object_stays_planar_under_out_of_plane_loads():
    plant, _, theta, _ = _pybullet()
    try:
        bc, obj = plant._bc, plant._obj  # type: ignore[attr-defined]

        def push(pl, k):  # type: ignore[no-untyped-def]
            bc.applyExternalForce(obj, 2, [0.05, 0.02, 5.0], [0.0, 0.0, 0.0], pb.WORLD_FRAME)
            bc.applyExternalTorque(obj, 2, [0.3, -0.2, 0.0], pb.WORLD_FRAME)

        plant.step_hooks.append(push)  # type: ignore[attr-defined]
        plant.execute(_hold(theta, 0.2, [(0, 1)]))
        pos, orn = bc.getLinkState(obj, 2)[4:6]
        assert abs(pos[2]) < 1e-6
        assert abs(orn[0]) < 1e-6 and abs(orn[1]) < 1e-6
    finally:
        plant.close()


def test_rotation_by_tracking_a_planned_trajectory():
    """Track a 10 deg turn (the exact body-fixed-contact joint path and the planned object
    pose): the object follows, its centre stays put, both tips keep contact."""
    plant, hand, theta, st = _pybullet(mu_deg=40.0)
    try:
        plant.execute(_hold(theta, 0.1, [(0, 1)]))
        st = _ten_degree_turn(plant, hand, theta)
        assert math.degrees(st.pose[2]) == pytest.approx(10.0, abs=0.5)
        assert float(np.hypot(*st.pose[:2])) < 5e-4
        assert st.p[:2].all()
    finally:
        plant.close()


def test_pybullet_is_deterministic():
    outs = []
    for _ in range(2):
        plant, _, theta, _ = _pybullet(mu_deg=35.0)
        try:
            theta2 = theta.copy()
            theta2[2] = [math.pi / 2, 0.8]
            seg = Segment(np.array([0.0, 0.2, 0.4]), np.stack([theta, theta2, theta]),
                          squeeze=[(0, 1)])
            st = plant.execute(seg)
            outs.append((st.theta.copy(), st.pose.copy(), st.normal_force.copy()))
        finally:
            plant.close()
    for x, y in zip(outs[0], outs[1], strict=True):
        assert np.array_equal(x, y)


def test_kinematic_plant_follows_segments_exactly():
    hand = _pinch_hand()
    theta = _pinch_theta(hand)
    plant = make_plant("kinematic")
    st = plant.reset(hand_geometry(hand), SHAPE, PlantConfig(), theta, np.zeros(3))
    assert st.p.tolist() == [True, True, False]
    assert np.all(np.isnan(st.normal_force))
    lifted = theta.copy()
    lifted[0] = [0.0, 1.0]
    pose = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.2]])
    st = plant.execute(Segment(np.array([0.0, 0.7]), np.stack([theta, lifted]), pose=pose))
    np.testing.assert_array_equal(st.theta, lifted)
    np.testing.assert_array_equal(st.pose, pose[-1])
    assert st.time == pytest.approx(0.7)
    assert not st.p[0]


def test_bad_inputs_raise_project_errors():
    hand = _pinch_hand()
    plant = make_plant("kinematic")
    with pytest.raises(InputError, match="mu_deg"):
        plant.reset(hand_geometry(hand), SHAPE, PlantConfig(mu_deg=95.0), _pinch_theta(hand),
                    np.zeros(3))
    with pytest.raises(InputError, match="theta0"):
        plant.reset(hand_geometry(hand), SHAPE, PlantConfig(), np.zeros((2, 2)), np.zeros(3))
    with pytest.raises(InputError, match=r"Segment\.t"):
        Segment(np.array([0.0, 0.0]), np.zeros((2, 3, 2)))
    with pytest.raises(InputError, match=r"Segment\.theta"):
        Segment(np.array([0.0, 1.0]), np.zeros((2, 3)))


@pytest.mark.slow
def test_manipulate_after_a_grasp_switch_keeps_the_object_row1():
    """Row 1's first grasp switch and the Manipulate after it keep the object. A tripwire,
    not a proof of robustness: single pybullet runs are chaotic (a 1e-12 change of a contact
    normal can flip the outcome; ``docs/pybullet.md``), which ``gaitopt run --seeds`` judges
    over a batch."""
    from gaitopt.sim.api import RunConfig, run

    rec = run(RunConfig(plant="pybullet", rotation_deg=30.0, frames=False))
    assert rec.grasp_switches >= 1  # the switch happened: the case is exercised
    assert not rec.dropped, rec.drop_reason
    # after the switch the object follows the plan: at least 2 deg more than at the switch
    switch = next(k for k, s in enumerate(rec.steps) if any("lifted" in n for n in s.notes))
    assert rec.steps[-1].phi_deg - rec.steps[switch].phi_deg > 2.0


# ---------------------------------------------------------------- opt-in grasp control
def _ten_degree_turn(plant, hand, theta):
    """A 10 deg turn of the object on body-fixed contacts of fingers 0 and 1 (the tips at
    ``(+-A, 0)`` in the body frame), squeezing, with the planned object pose."""
    phis = np.radians(np.linspace(0.0, 10.0, 41))
    traj = np.repeat(theta[None], phis.size, axis=0)
    for k, ph in enumerate(phis):
        for i, xb in ((0, [A, 0.0]), (1, [-A, 0.0])):
            p = g(0.0, 0.0, ph) @ np.array([*xb, 1.0])
            traj[k, i] = hand.ik(p[:2], i, elbow=1)
    pose = np.column_stack([np.zeros(phis.size), np.zeros(phis.size), phis])
    return plant.execute(Segment(np.linspace(0.0, 0.5, phis.size), traj, squeeze=[(0, 1)],
                                 pose=pose))


def test_grasp_control_defaults_to_grasp_force_and_an_unknown_name_lists_the_valid_ones():
    assert PlantConfig().grasp_control == "grasp_force"
    with pytest.raises(UnknownNameError, match=r"unknown grasp control.*valid: grasp_force"):
        PlantConfig(grasp_control="mujoco_pd").validate()
    plant, _, theta, _ = _pybullet()
    try:
        plant.grasp_control = "mujoco_pd"  # type: ignore[attr-defined]
        with pytest.raises(InputError, match=r"grasp_control.*grasp_force"):
            plant.execute(_hold(theta, 0.01, [(0, 1)]))
    finally:
        plant.close()


def test_grasp_control_goes_through_run_config_plant_settings():
    from gaitopt.sim.api import RunConfig, run

    with pytest.raises(UnknownNameError, match=r"grasp control.*grasp_force"):
        run(RunConfig(plant="kinematic", frames=False,
                      plant_settings={"grasp_control": "nope"}))


def test_palm_damping_only_slows_the_object_it_cannot_hold_it():
    """The palm's viscous friction (``OBJECT_DAMPING``) is no grip: with every finger turned
    away, a constant 0.05 N push (a twentieth of the squeeze) moves the object further than
    the executor's drift bound (5 mm) within 0.2 s."""
    hand = _pinch_hand()
    theta = np.tile(np.array([math.pi, 0.5]), (3, 1))
    plant = make_plant("pybullet")
    try:
        st0 = plant.reset(hand_geometry(hand), SHAPE, PlantConfig(), theta, np.zeros(3))
        assert not st0.p.any()
        plant.step_hooks.append(  # type: ignore[attr-defined]
            lambda pl, k: pl.apply_object_force(np.array([0.0, 0.05])))
        st = plant.execute(_hold(theta, 0.2, []))
        assert not st.p.any()
        assert float(np.hypot(*(st.pose[:2] - st0.pose[:2]))) > 5e-3
    finally:
        plant.close()


# ---------------------------------------------------------------- a borrowed client
def _summary(d: dict, client: int | None = None) -> dict:  # type: ignore[type-arg]
    from gaitopt.sim.api import run_config

    out = run_config(d, client=client)
    out.pop("wall_seconds", None)
    return out


def test_a_run_on_a_borrowed_client_gives_the_fresh_client_record():
    """Campaign workers lend their one DIRECT client (issue 8: one client per worker): the
    plant builds its world there with ``resetSimulation``. The record must not depend on it,
    nor on what ran on that client before (here another shape and friction)."""
    row1 = {"plant": "pybullet", "rotation_deg": 16.0, "frames": False}  # one switch
    fresh = _summary(row1)
    assert fresh["grasp_switches"] >= 1  # a switch: lift, Finger Move and place run too
    cid = pb.connect(pb.DIRECT)
    try:
        _summary({"plant": "pybullet", "rotation_deg": 4.0, "frames": False, "mu_deg": 35.0,
                  "a": 0.07, "b": 0.077}, client=cid)
        assert _summary(row1, client=cid) == fresh
        assert pb.getConnectionInfo(physicsClientId=cid)["isConnected"]  # not disconnected
        assert pb.getNumBodies(physicsClientId=cid) == 0  # the world is emptied after the run
    finally:
        pb.disconnect(physicsClientId=cid)


def test_a_bad_client_is_named():
    from gaitopt.sim.api import RunConfig, run
    from gaitopt.sim.pybullet_plant import PybulletPlant

    with pytest.raises(InputError, match=r"client=-1"):
        PybulletPlant(client=-1)
    cid = pb.connect(pb.DIRECT)
    pb.disconnect(physicsClientId=cid)
    with pytest.raises(InputError, match=rf"client={cid}.*not a connected"):
        PybulletPlant(client=cid)
    with pytest.raises(InputError, match=r"client=0.*not plant='kinematic'"):
        run(RunConfig(plant="kinematic", frames=False), client=0)
