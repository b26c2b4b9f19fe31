"""pybullet's contact physics, staged from the smallest test up: Coulomb's law at one tip, the
friction Bullet realizes while a grasp works, a hold, a turn, a near-edge grasp under
Manipulate. Each asserts physical quantities read from the simulator (``docs/pybullet.md``).

The grasps are built on a disc of radius ``R``: two fingers whose bases sit 22 mm outside the
contacts along the outward normals, squeezing along a chord that makes the angle ``alpha`` with
both normals, so the squeeze alone asks each contact for ``tan(alpha) / tan(mu)`` of its cone.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gaitopt.core.hand import Hand
from gaitopt.core.se2 import g
from gaitopt.core.shapes import Ellipse
from gaitopt.sim.grasp_control import GraspForceGains, contact_jacobian
from gaitopt.sim.plant import PlantConfig, Segment, hand_geometry, make_plant
from gaitopt.sim.pybullet_plant import PybulletPlant

R = 0.07
DISC = Ellipse(R, R)
MU_DEG = 45.0


def _hand_on(points: np.ndarray, normals: np.ndarray) -> tuple[Hand, np.ndarray]:
    """A hand whose first fingers reach ``points`` (k, 2) with bases 22 mm out along the
    inward ``normals`` (k, 2), the last finger parked far away; and its joint angles."""
    bases = [g(*(p - 0.022 * n), math.atan2(n[1], n[0])) for p, n in zip(points, normals,
                                                                          strict=True)]
    bases.append(g(0.5, 0.5, 0.0))
    hand = Hand(np.stack(bases))
    theta = [hand.ik(p, i, elbow=1) for i, p in enumerate(points)]
    assert all(t is not None for t in theta)
    return hand, np.stack([*theta, np.array([0.0, 0.5])])


def _chord_grasp(ratio: float, u0: float = 0.3) -> tuple[Hand, np.ndarray, np.ndarray]:
    """Two contacts on the disc whose chord needs ``ratio`` of the friction cone."""
    alpha = math.atan(ratio * math.tan(math.radians(MU_DEG)))
    u = np.array([u0, u0 + math.pi - 2.0 * alpha])
    pts = DISC.point(u)
    hand, theta = _hand_on(pts, DISC.normal(u))
    return hand, theta, pts


def _plant(hand: Hand, theta: np.ndarray, **cfg: object):  # type: ignore[no-untyped-def]
    plant = make_plant("pybullet")
    plant.reset(hand_geometry(hand), DISC, PlantConfig(mu_deg=MU_DEG, **cfg),  # type: ignore[arg-type]
                theta, np.zeros(3))
    return plant


def _turn(plant, hand, theta, deg: float, T: float = 0.5, n: int = 41):  # type: ignore[no-untyped-def]
    """Turn the object by ``deg`` and back over ``2 T`` s on body-fixed contacts of fingers 0
    and 1 (joint plan by inverse kinematics, planned object pose), then hold 0.2 s."""
    st0 = plant.state()
    body = st0.tip_contact[:2].copy()
    t = np.linspace(0.0, 2.0 * T, n)
    phi = math.radians(deg) * np.where(t <= T, t / T, 2.0 - t / T)
    traj = np.repeat(theta[None], t.size, axis=0)
    for k, ph in enumerate(phi):
        for i in range(2):
            p = g(0.0, 0.0, float(ph)) @ np.array([*body[i], 1.0])
            sol = hand.ik(p[:2], i, elbow=1)
            traj[k, i] = sol if sol is not None else traj[k - 1, i]
    pose = np.column_stack([np.zeros_like(t), np.zeros_like(t), phi])
    plant.execute(Segment(t, traj, squeeze=[(0, 1)], pose=pose, kind="manipulate"))
    st = plant.state()
    return plant.execute(Segment(np.array([0.0, 0.2]), np.stack([st.theta, st.theta]),
                                 squeeze=[(0, 1)]))


# ------------------------------------------------------------------ one tip: Coulomb's law
def _push_tip(frac: float, u: float) -> float:
    """A tip presses the locked disc at ``u`` with 1 N along the normal and, after 0.1 s,
    ``frac tan(mu)`` N along the tangent, applied at the contact point (``J_c^T f``: no moment
    on the tip). Returns how far the tip moves under the tangential load (m) in 0.2 s."""
    from gaitopt.sim import pybullet_plant as pp

    n_in = DISC.normal(np.array([u]))[0]
    p = DISC.point(np.array([u]))[0]
    hand, theta = _hand_on(p[None], n_in[None])
    theta = np.vstack([theta[0], theta[1], theta[1]])
    hand = Hand(np.stack([hand.bases[0], hand.bases[1], g(-0.5, -0.5, 0.0)]))
    plant = _plant(hand, theta)
    try:
        geo = hand_geometry(hand)
        bc, fid = plant._bc, plant._fingers[0]
        bc.setJointMotorControlArray(plant._obj, [0, 1, 2], pp.pb.VELOCITY_CONTROL,
                                     targetVelocities=[0.0] * 3, forces=[100.0] * 3)
        bc.setJointMotorControlArray(fid, [0, 1], pp.pb.VELOCITY_CONTROL,
                                     targetVelocities=[0.0, 0.0], forces=[0.0, 0.0])
        t = np.array([-n_in[1], n_in[0]])
        mu = math.tan(math.radians(MU_DEG))
        tip0 = np.zeros(2)
        for k in range(600):
            th = plant.joint_state()[0][0]
            f = n_in + (frac * mu * t if k >= 200 else 0.0)
            J = contact_jacobian(geo.tip_jacobian(th, 0), plant._radius * n_in)
            tau = J.T @ f
            bc.setJointMotorControlArray(fid, [0, 1], pp.pb.TORQUE_CONTROL,
                                         forces=[float(tau[0]), float(tau[1])])
            bc.stepSimulation()
            if k == 199:
                tip0 = geo.fingertip(plant.joint_state()[0][0], 0)
        return float(np.linalg.norm(geo.fingertip(plant.joint_state()[0][0], 0) - tip0))
    finally:
        plant.close()


@pytest.mark.parametrize("u", [0.0, 1.0, 2.2])
def test_a_tip_sticks_below_the_coulomb_limit_and_slides_above_it(u):
    """0.9 tan(mu) N of tangential load on a 1 N contact: the tip stays within 0.1 mm; 1.1
    tan(mu) N: it slides more than 10 mm in 0.2 s."""
    assert _push_tip(0.9, u) < 1e-4
    assert _push_tip(1.1, u) > 1e-2


# ------------------------------------------------------------------ the friction Bullet realizes
def _in_plane_friction_use(plant, fingers=(0, 1)) -> list[float]:  # type: ignore[no-untyped-def]
    """Per finger of ``fingers``: its tip's in-plane friction force over ``tan(mu)`` times its
    in-plane normal force, from Bullet's own rows (the normal and both lateral frictions of
    every manifold point, each along its direction, summed and projected on the palm
    plane, about the normal-force weighted mean normal)."""
    mu = math.tan(math.radians(MU_DEG))
    out = []
    for f in fingers:
        force = np.zeros(3)
        n = np.zeros(2)
        for c in plant._bc.getContactPoints(bodyA=plant._fingers[f], bodyB=plant._obj):
            force += (c[9] * np.array(c[7]) + c[10] * np.array(c[11])
                      + c[12] * np.array(c[13]))
            n += c[9] * np.array(c[7][:2])
        if float(np.linalg.norm(n)) < 1e-6:
            continue
        n /= np.linalg.norm(n)
        t = np.array([-n[1], n[0]])
        out.append(abs(float(force[:2] @ t)) / (mu * abs(float(force[:2] @ n))))
    return out


def _turn_with_friction_log(friction: str, ratio: float) -> tuple[float, float, list[float]]:
    hand, theta, _ = _chord_grasp(ratio)
    plant = _plant(hand, theta, friction=friction)
    log: list[float] = []
    plant.step_hooks.append(lambda pl, k: log.extend(_in_plane_friction_use(pl)) if k % 10 == 0
                            else None)
    try:
        st = _turn(plant, hand, theta, 20.0)
        return float(np.hypot(*st.pose[:2])), abs(math.degrees(float(st.pose[2]))), log
    finally:
        plant.close()


def test_in_plane_friction_stays_inside_the_cone_while_a_grasp_turns():
    """A grasp whose squeeze needs 0.6 of the cone turns 20 deg and back. Bullet's in-plane
    friction, sampled every 5 ms per finger, sits near what the squeeze asks (median below
    0.7 of the Coulomb limit); it reaches the limit only in the single-step kicks of a
    replaced manifold point (under 5% of the samples); the object comes back within 0.5 mm and
    0.5 deg."""
    drift, yaw_err, use = _turn_with_friction_log("pyramid", 0.6)
    u = np.array(use)
    assert u.size > 100
    assert float(np.median(u)) < 0.7, float(np.median(u))
    assert float(np.mean(u >= 0.99)) < 0.05, float(np.mean(u >= 0.99))
    assert drift < 5e-4 and yaw_err < 0.5, (drift, yaw_err)


def test_bullets_implicit_cone_starves_the_in_plane_friction():
    """Bullet's default cone friction on the same turn: the second friction row (out of the
    palm plane, where nothing moves) shares the cone with the in-plane one and the grasp
    is lost: the reason the plant runs the pyramid (``docs/pybullet.md``)."""
    drift, _, _ = _turn_with_friction_log("cone", 0.6)
    assert drift > 1e-2, drift


# ------------------------------------------------------------------ staged grasp tests
@pytest.mark.parametrize("ratio", [0.3, 0.8])
def test_a_two_finger_grasp_of_a_disc_holds_for_a_second(ratio):
    """Hold for 1 s: the centre drifts less than 0.2 mm, the yaw less than 0.1 deg."""
    hand, theta, _ = _chord_grasp(ratio)
    plant = _plant(hand, theta)
    try:
        st = plant.execute(Segment(np.array([0.0, 1.0]), np.stack([theta, theta]),
                                   squeeze=[(0, 1)]))
        assert st.p[:2].all()
        assert float(np.hypot(*st.pose[:2])) < 2e-4
        assert abs(math.degrees(float(st.pose[2]))) < 0.1
    finally:
        plant.close()


def _turned_and_back(ratio: float, u0: float = 0.3) -> None:
    """A chord grasp needing ``ratio`` of the cone turns 20 deg and back: both tips on, yaw
    error below 0.5 deg, centre within 0.5 mm."""
    hand, theta, _ = _chord_grasp(ratio, u0)
    plant = _plant(hand, theta)
    try:
        st = _turn(plant, hand, theta, 20.0)
        assert st.p[:2].all()
        assert abs(math.degrees(float(st.pose[2]))) < 0.5
        assert float(np.hypot(*st.pose[:2])) < 5e-4
    finally:
        plant.close()


@pytest.mark.parametrize("ratio", [0.3, 0.6])
def test_a_disc_turns_twenty_degrees_and_back(ratio):
    """Turn 20 deg and back: yaw error below 0.5 deg, centre within 0.5 mm, both tips on."""
    _turned_and_back(ratio)


@pytest.mark.parametrize("u0", [0.3, 0.9, 1.5, 2.1, 2.7])
def test_a_grasp_eight_degrees_inside_the_cone_survives_a_manipulate(u0):
    """The squeeze line 37 deg off both normals at mu = 45 deg, at five places on the disc: a
    20 deg turn and back keeps both tips on and the object within 0.5 deg and 0.5 mm. Closer
    to the cone edge the outcome depends on where the contacts sit, because Bullet's contact
    normals are a few degrees off the true ones (the next test; ``docs/pybullet.md``)."""
    _turned_and_back(math.tan(math.radians(MU_DEG - 8.0)) / math.tan(math.radians(MU_DEG)), u0)


def test_bullets_contact_normals_are_within_three_degrees_of_the_true_ones():
    """Bullet's normal of a fingertip contact (the plant's mesh, a 0.5 mm tip sphere 0.05 mm
    off the surface, 24 places around a disc) against the disc's radial normal: off by up to
    about 2.5 deg, and by more than 0.3 deg at some places (the margin a plan needs)."""
    from gaitopt.sim import pybullet_plant as pp

    hand, theta, _ = _chord_grasp(0.5)
    plant = _plant(hand, theta)
    try:
        bc = plant._bc
        r = plant._radius
        sph = bc.createCollisionShape(pp.pb.GEOM_SPHERE, radius=r)
        errs = []
        for t in np.linspace(0.01, 2.0 * math.pi, 24, endpoint=False):
            p = [(R + 5e-5) * math.cos(t), (R + 5e-5) * math.sin(t), 0.0]
            body = bc.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=sph,
                                      basePosition=p)
            cps = bc.getClosestPoints(body, plant._obj, 0.01, linkIndexB=2)
            bc.removeBody(body)
            assert cps, t
            nb = np.array(cps[0][7][:2]) / np.linalg.norm(cps[0][7][:2])
            errs.append(abs(math.degrees(math.atan2(math.cos(t) * nb[1] - math.sin(t) * nb[0],
                                                    math.cos(t) * nb[0] + math.sin(t) * nb[1]))))
        assert max(errs) < 3.5, max(errs)
        assert max(errs) > 0.3, errs
    finally:
        plant.close()


def test_the_three_finger_phase_load_transfer_and_lift_barely_move_the_object():
    """A grasp switch on a disc, as a gait does it: fingers 0 and 1 hold (their squeeze line
    30 deg off the normals), finger 2 lands from 5 mm out, the squeeze is blended from (0, 1)
    to (0, 2), finger 1 lifts 5 mm off. The object moves less than 0.3 mm and 0.1 deg, and
    the new pair holds it."""
    u = np.array([0.3, 0.3 + 2.0 * math.pi / 3.0, 0.3 + 4.0 * math.pi / 3.0])
    pts, nrm = DISC.point(u), DISC.normal(u)
    bases = [g(*(p - 0.022 * n), math.atan2(n[1], n[0])) for p, n in zip(pts, nrm, strict=True)]
    hand = Hand(np.stack(bases))
    on = np.stack([hand.ik(p, i, elbow=1) for i, p in enumerate(pts)])
    off = np.stack([hand.ik(p - 0.005 * n, i, elbow=1)
                    for i, (p, n) in enumerate(zip(pts, nrm, strict=True))])
    assert np.all(np.isfinite(on)) and np.all(np.isfinite(off))
    theta = on.copy()
    theta[2] = off[2]
    plant = _plant(hand, theta)
    try:
        st0 = plant.execute(Segment(np.array([0.0, 0.1]), np.stack([theta, theta]),
                                    squeeze=[(0, 1)]))
        pose0 = st0.pose.copy()
        # finger 2 lands (joint path from 5 mm out to the contact), the pair (0, 1) holding
        path = np.repeat(st0.theta[None], 21, axis=0)
        path[:, 2] = np.linspace(off[2], on[2], 21)
        st = plant.execute(Segment(np.linspace(0.0, 0.1, 21), path, squeeze=[(0, 1)],
                                   kind="finger_move_place"))
        st = plant.execute(Segment(np.array([0.0, 0.05]), np.stack([st.theta, st.theta]),
                                   squeeze=[(0, 2)], kind="settle"))
        assert st.p.all()
        # finger 1 lifts off, the pair (0, 2) holding
        path = np.repeat(st.theta[None], 21, axis=0)
        path[:, 1] = np.linspace(st.theta[1], off[1], 21)
        st = plant.execute(Segment(np.linspace(0.0, 0.1, 21), path, squeeze=[(0, 2)],
                                   kind="finger_move_lift"))
        st = plant.execute(Segment(np.array([0.0, 0.1]), np.stack([st.theta, st.theta]),
                                   squeeze=[(0, 2)]))
        assert st.p.tolist() == [True, False, True]
        assert float(np.hypot(*(st.pose[:2] - pose0[:2]))) < 3e-4
        assert abs(math.degrees(float(st.pose[2] - pose0[2]))) < 0.1
    finally:
        plant.close()


def _pushed_hold(u0: float, latch: bool) -> tuple[bool, float]:
    """A pair holds the disc (squeeze at 0.5 of the cone), finger 0 with its elbow at 37 deg,
    just above ``stiff_deg`` (35), on torque control; for 0.3 s the object is pushed at 2 N
    (twice the squeeze) toward finger 0. Both tips still on, and the centre's drift (m)."""
    th2 = math.radians(37.0)
    reach = math.sqrt(0.02 ** 2 + 0.01 ** 2 + 2 * 0.02 * 0.01 * math.cos(th2))
    alpha = math.atan(0.5 * math.tan(math.radians(MU_DEG)))
    u = np.array([u0, u0 + math.pi - 2.0 * alpha])
    pts, nrm = DISC.point(u), DISC.normal(u)
    bases = [g(*(p - d * n), math.atan2(n[1], n[0]))
             for p, n, d in zip(pts, nrm, (reach, 0.022), strict=True)]
    hand = Hand(np.stack([*bases, g(0.5, 0.5, 0.0)]))
    theta = np.stack([*(hand.ik(p, i, elbow=1) for i, p in enumerate(pts)), np.array([0.0, 0.5])])
    assert abs(math.degrees(float(theta[0, 1])) - 37.0) < 0.1
    plant = PybulletPlant(gains=GraspForceGains(stiff_latch=latch))
    cfg = PlantConfig(mu_deg=MU_DEG)
    assert cfg.dt == 1e-3
    plant.reset(hand_geometry(hand), DISC, cfg, theta, np.zeros(3))
    push = -2.0 * nrm[0]
    steps = 0

    def hook(pl, k):  # type: ignore[no-untyped-def]
        nonlocal steps
        steps += 1
        if 50 < steps <= 350:  # 0.3 s at the 1 ms step
            pl.apply_object_force(push)

    plant.step_hooks.append(hook)
    try:
        st = plant.execute(Segment(np.array([0.0, 1.0]), np.stack([theta, theta]),
                                   squeeze=[(0, 1)], kind="hold"))
        return bool(st.p[:2].all()), float(np.hypot(*st.pose[:2]))
    finally:
        plant.close()


@pytest.mark.parametrize("u0", [0.3, 1.2, 2.1, 3.0])
def test_a_near_straight_finger_pushed_during_a_hold_is_latched_stiff(u0):
    """While a grasp holds, a grasping finger pushed below ``stiff_deg`` goes onto its position
    motor (``GraspForceGains.stiff_latch``) and the grasp survives (drift < 0.5 mm). Without
    the latch the torque-controlled finger folds through its straight singularity and the
    object is lost, at every placement."""
    on, drift = _pushed_hold(u0, latch=True)
    assert on and drift < 5e-4
    on, drift = _pushed_hold(u0, latch=False)
    assert not on and drift > 0.1
