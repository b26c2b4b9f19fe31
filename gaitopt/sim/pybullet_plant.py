"""The pybullet plant (DIRECT mode): real contacts and friction, joint torque control.

Model (built in code with ``createMultiBody``; no files are written):

* **Fingers**: one multibody per finger, base fixed at ``g_ps_i``, two revolute joints about the
  palm normal ``z``, links as capsules of the hand's link radius ``r`` along the link axis
  (joint 1 at the base, joint 2 at ``len1``, fingertip at ``len2`` further). The fingertip is
  the centre of link 2's end cap, a sphere of radius ``r``.
* **Object**: an elliptical prism (thickness ``PlantConfig.object_thickness``) on a planar base:
  prismatic x, prismatic y and revolute yaw joints to the world, so it can only move in the
  plane. Its collision shape is the convex mesh of the ellipse boundary **offset inward by r
  plus Bullet's convex collision margin** (256 vertices per face), so that the fingertip
  sphere touches it exactly when the fingertip point is on the true ellipse (the point
  contact of the paper's model), and a link capsule touches it exactly when the link's axis
  segment enters the true ellipse (the zero-thickness COLLISION_DETECT). The inward offset of
  an ellipse is convex while ``r`` is below its smallest radius of curvature
  ``min(a, b)^2 / max(a, b)`` (checked).
* **Gravity is off.** The problem is planar with the palm plane horizontal: gravity along -z
  would be carried by the planar joints and do no work, so leaving it out changes nothing but
  the solver's work. A light viscous palm friction (``OBJECT_DAMPING`` on x and y,
  ``OBJECT_YAW_DAMPING`` on the yaw) slows the object when nothing holds it; it is no grip (a
  constant 0.05 N push moves a free object beyond the drift bound, tested).
* **Friction**: Bullet combines the friction coefficients of two bodies by multiplication, so
  fingertips and object both get ``sqrt(tan(mu))`` and every finger-object contact has the
  Coulomb coefficient ``tan(mu)`` (mu the friction angle in degrees). Each friction row is
  bounded alone (the pyramid, ``PlantConfig.friction``): Bullet's implicit cone lets the
  out-of-plane row, which nothing can move along, starve the in-plane one
  (``docs/pybullet.md``). Rolling and spinning friction are zero; friction anchors are on.
* **Control**: fingers that do not squeeze track their joint trajectory with Bullet's implicit
  position motor (force-limited to ``FREE_FORCE_LIMIT``; stiff and stable). Fingers of a
  squeezing pair have the motor disabled and get explicit joint torques every
  ``PlantConfig.control_every`` physics steps (default 1),
  clipped to ``joint_force_limit``, from the grasp controller ``PlantConfig.grasp_control``
  (a :data:`gaitopt.sim.grasp_control.GRASP_CONTROLS` name):

  - ``grasp_force`` (the default, :class:`gaitopt.sim.grasp_control.GraspForceController`,
    on the measurement :meth:`PybulletPlant._grasp_force_torques` gathers; the plant keeps
    the segment logic below): the grasp is controlled at the object. The plan's object pose
    passes through a critically damped reference filter (bandwidth
    ``gains.reference_bandwidth``: Manipulate's velocity steps would otherwise demand unbounded
    contact forces); an impedance on the *measured* object
    pose against it (``gains.object_bandwidth``, object mass and yaw inertia) gives the wrench
    ``W``; the pair realizes ``W`` on top of the internal squeeze with *balanced* contact
    forces inside the friction cones (:func:`gaitopt.sim.grasp_control.pair_forces`: the
    squeeze capped at ``gains.max_squeeze squeeze_N``, the wrench scaled down when the cones
    cannot carry it), applied at the contact points (on the tip sphere, ``r`` from its
    centre) by ``J_c^T f``. Each finger's contact velocity relative to the object is damped
    with its operational-space mass (capped at ``gains.mass_cap``): zero while the tip sticks
    and rolls, so the damping never drags the object, it only stops sliding and bouncing.
    The fingers' joint trajectories are not tracked: the tips follow the object. While the
    object turns, its centre reference is its reset position (``gains.hold_home``: the paper's
    model keeps the centre fixed), and a Manipulate ends with a hold that brings centre and
    yaw to the plan's end (:meth:`PybulletPlant._recentre`). A placed
    tip that does not touch yet closes in at ``gains.approach_speed`` (a velocity servo; a
    force alone would also push it sideways along the finger's anisotropic mobility). A
    grasping finger that starts a segment nearly straight (``|theta_2| < gains.stiff_deg``),
    or straightens past it while the grasp holds (any segment but a Manipulate:
    ``gains.stiff_latch``), stays on its position motor (at
    ``joint_force_limit``) for the rest of the segment: force control
    through a near-singular Jacobian is ill-conditioned (the tip slides and the elbow
    flips); its partner's force presses against it.
    **Grasp switches**: when a segment's squeezing pairs differ from the last segment's and
    every finger of the old pairs still touches (the three-finger phase: the auxiliary
    finger has landed, the released one has not lifted yet), the squeeze and the wrench are
    blended from the old pairs to the new ones over ``gains.blend_s`` (raised cosine), the released
    finger staying under force control until its share is zero; only then does its position
    motor take over (and the executor lifts it).

  What Bullet's contacts do and do not give (contact normals a few degrees off, single-step
  kicks when a manifold point is replaced, the margin a grasp needs under Manipulate) is in
  ``docs/pybullet.md``, with the tests that measure it.
* **Determinism**: fixed time step ``PlantConfig.dt`` (default 1 ms), fixed solver iterations,
  deterministic overlapping pairs, no real-time simulation, a fresh world per reset (a fresh
  client, or ``resetSimulation`` on the one a campaign worker lends, with the same record).

Measured state: joint angles, the object's joint positions ``(x, y, phi)``, contact flags (a
fingertip-link contact point within ``CONTACT_DIST_M``), total normal force per finger, and the
fingertip position in the object frame while touching.
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import math
import os
import sys
import time
from collections.abc import Iterator
from typing import Any

import numpy as np


def _flush_c_stdout() -> None:
    """Flush C stdio buffers, so output buffered while fd 1 pointed at /dev/null goes there."""
    import ctypes

    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def c_stdout_to_devnull() -> Iterator[None]:
    """Point file descriptor 1 at /dev/null for the block (C-level ``printf`` included):
    pybullet prints ``pybullet build time: ...`` at import (to stdout in some builds) and
    ``argv[0]=`` when a client connects, which would corrupt ``gaitopt run --json``. Python's
    stdout is flushed before, C stdio after, and fd 1 is restored even on error."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            try:
                yield
            finally:
                _flush_c_stdout()
                os.dup2(saved, 1)
    finally:
        os.close(saved)


def _import_pybullet_quietly() -> tuple[Any, Any]:
    """``pybullet`` and ``pybullet_utils.bullet_client``, imported under
    :func:`c_stdout_to_devnull`."""
    with c_stdout_to_devnull():
        import pybullet as pb_mod
        from pybullet_utils import bullet_client as bc_mod
    return pb_mod, bc_mod


pb, bullet_client = _import_pybullet_quietly()

from gaitopt.core.se2 import g, g_inv, transform  # noqa: E402
from gaitopt.errors import GaitoptError, InputError  # noqa: E402
from gaitopt.sim.grasp_control import (  # noqa: E402
    DEFAULT_GRASP_CONTROL,
    GRASP_CONTROLS,
    FingerMeasurement,
    GraspForceGains,
    GraspMeasurement,
    ellipse_closest,
    finger_mass_matrix,
    shape_reference,
)
from gaitopt.sim.plant import (  # noqa: E402
    FRICTION_MODELS,
    PLANTS,
    HandGeometry,
    PlantConfig,
    PlantState,
    Segment,
)

#: contact points of a fingertip link closer than this (m) count as touching
CONTACT_DIST_M = 2e-4
#: number of boundary vertices of the object mesh (per face)
MESH_VERTICES = 256
#: finger link mass (kg); light aluminium-like links
LINK_MASS = 0.01
#: position gain of Bullet's motor for fingers that do not squeeze (dimensionless)
POSITION_GAIN = 0.3
#: torque limit of that motor (N m): enough to move a free finger, too little to shove the
#: object when a finger lands on it (about 1 N at the fingertip)
FREE_FORCE_LIMIT = 0.02
#: viscous palm friction on the object's planar translation joints (N s/m)
OBJECT_DAMPING = 0.002
#: viscous palm friction on the object's yaw joint (N m s/rad)
OBJECT_YAW_DAMPING = 0.002
#: Bullet's contact (and friction) ERP: the fraction of a penetration recovered per step
#: (None: Bullet's default, 0.2). A low ERP damps the kick of a replaced manifold point but
#: lets the tips sink into the object and the realized forces stray from the commanded ones
CONTACT_ERP: float | None = None
#: radius (m) of the simulated link capsules and so of the fingertip sphere when
#: ``PlantConfig.link_radius`` is None (at most the hand's ``link_radius``, which the planners
#: keep clear). The paper's contact is a point; a round tip rolls on the object by its radius
#: times the turn of link 2 against the object, which moves the contacts off the plan
SIM_LINK_RADIUS = 5e-4
#: Bullet's contact breaking threshold (m) and friction anchors of the tip-object contacts
CONTACT_BREAKING_M = 0.002
FRICTION_ANCHOR = 1


def _object_damping() -> np.ndarray:
    """The palm's viscous friction on the object's (x, y, yaw) joints (N s/m, N s/m, N m s/rad)."""
    return np.array([OBJECT_DAMPING, OBJECT_DAMPING, OBJECT_YAW_DAMPING])


def _quat_z(yaw: float) -> list[float]:
    return [0.0, 0.0, float(np.sin(yaw / 2.0)), float(np.cos(yaw / 2.0))]


# capsules are along their local z: turn z onto x (rotation of +90 deg about y)
_Z_TO_X = [0.0, float(np.sin(np.pi / 4)), 0.0, float(np.cos(np.pi / 4))]


def _quiet_client() -> Any:
    """A DIRECT-mode client, connected under :func:`c_stdout_to_devnull` (Bullet's C code
    prints ``argv[0]=`` on stdout when it connects)."""
    with c_stdout_to_devnull():
        return bullet_client.BulletClient(connection_mode=pb.DIRECT)


class _BorrowedClient:
    """pybullet's functions bound to a physics client someone else connected (a campaign
    worker's, :func:`gaitopt.campaign.worker.pybullet_client`). Like ``BulletClient`` but
    wrapping an existing id, and never disconnecting it (``BulletClient`` disconnects when it
    is garbage collected)."""

    def __init__(self, client_id: int) -> None:
        self._client = client_id

    def __getattr__(self, name: str) -> Any:
        attr = getattr(pb, name)
        if inspect.isbuiltin(attr):
            return functools.partial(attr, physicsClientId=self._client)
        return attr


def offset_boundary(shape: Any, offset: float, n: int = MESH_VERTICES) -> np.ndarray:
    """Boundary points (n, 2) of ``shape`` moved ``offset`` m inward along the inward normal.

    Body frame, metres. Uses the ConvexShape protocol (``point(u)``, ``normal(u)``).
    """
    u = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    pts = np.asarray(shape.point(u), dtype=float)
    nrm = np.asarray(shape.normal(u), dtype=float)
    return pts + offset * nrm


class PybulletPlant:
    """pybullet DIRECT plant (see the module docstring)."""

    name = "pybullet"

    def __init__(self, client: int | None = None, gains: GraspForceGains | None = None) -> None:
        """``client``: the id of a connected DIRECT physics client to build every world in
        (``resetSimulation`` at each :meth:`reset`; never disconnected here), or None for a
        fresh client per reset. Campaign workers pass their one long-lived client; a run gives
        the same record either way (``tests/test_sim_plant.py``). ``gains``: the
        ``grasp_force`` controller's (None: the defaults)."""
        self.gains = GraspForceGains() if gains is None else gains
        self._controller = GRASP_CONTROLS.get(DEFAULT_GRASP_CONTROL, "PybulletPlant")(self.gains)
        self._client_id: int | None = None
        self._bc: Any = None
        if client is not None:
            if isinstance(client, bool) or not isinstance(client, int) or client < 0:
                raise InputError("client", client, "must be a connected pybullet client id "
                                 "(an int >= 0) or None", "PybulletPlant")
            info = pb.getConnectionInfo(physicsClientId=client)
            if not info.get("isConnected"):
                raise InputError("client", client, "is not a connected pybullet client",
                                 "PybulletPlant")
        self._client_id = client
        self._geo: HandGeometry | None = None
        self._shape: Any = None
        self._cfg = PlantConfig()
        self._fingers: list[int] = []
        self._obj = -1
        self._time = 0.0
        self.mesh_margin = 0.0
        self._radius = 0.0
        self._modes: dict[int, str] = {}
        #: the pairs squeezed by the last segment (grasp_force blends from them at a switch)
        self._active_pairs: list[tuple[int, int]] = []
        self._m_o = np.ones(3)
        #: the object centre the grasp holds (m, (2,) in ``P``): its position at reset
        self._home_xy = np.zeros(2)
        #: grasp_force: each finger's last contact parameter u (warm start of the closest
        #: point on the ellipse)
        self._u_cache: dict[int, float] = {}
        #: per physics step hooks (tests use it to apply disturbances): f(plant, step_index)
        self.step_hooks: list[Any] = []
        #: wall time (s) spent in Bullet's ``stepSimulation`` since construction (the rest of
        #: ``execute`` is the controllers; ``gaitopt bench gait`` splits the two)
        self.physics_seconds = 0.0

    #: overrides ``PlantConfig.grasp_control`` when set (a :data:`GRASP_CONTROLS` name; read
    #: at every ``execute``); None: the config's
    grasp_control: str | None = None

    # ------------------------------------------------------------------ building the world
    def reset(self, geometry: HandGeometry, shape: Any, config: PlantConfig,
              theta0: np.ndarray, pose0: np.ndarray) -> PlantState:
        """Build a fresh world: hand at ``theta0`` (M, 2) rad, object at ``pose0`` (3,)."""
        config.validate("PybulletPlant.reset")
        theta0 = np.asarray(theta0, dtype=float)
        pose0 = np.asarray(pose0, dtype=float)
        if theta0.shape != (geometry.M, 2):
            raise InputError("theta0", theta0.shape, f"must have shape ({geometry.M}, 2)",
                             "PybulletPlant.reset")
        if pose0.shape != (3,) or not np.all(np.isfinite(pose0)):
            raise InputError("pose0", pose0, "must be a finite (x, y, phi)", "PybulletPlant.reset")
        self.close()
        self._geo, self._shape, self._cfg = geometry, shape, config
        self._time = 0.0
        self._modes = {}
        self._active_pairs = []
        self._u_cache = {}
        bc = _quiet_client() if self._client_id is None else _BorrowedClient(self._client_id)
        self._bc = bc
        bc.resetSimulation()
        bc.setGravity(0.0, 0.0, 0.0)
        bc.setTimeStep(config.dt)
        bc.setRealTimeSimulation(0)
        bc.setPhysicsEngineParameter(
            fixedTimeStep=config.dt,
            numSolverIterations=int(config.solver_iterations),
            numSubSteps=0,
            deterministicOverlappingPairs=1,
            contactBreakingThreshold=CONTACT_BREAKING_M,
            enableConeFriction=FRICTION_MODELS.get(config.friction, "PlantConfig.friction"),
        )
        if CONTACT_ERP is not None:
            bc.setPhysicsEngineParameter(contactERP=CONTACT_ERP, frictionERP=CONTACT_ERP)
        mu_c = float(np.tan(np.radians(config.mu_deg)))
        self._radius = (min(SIM_LINK_RADIUS, geometry.radius) if config.link_radius is None
                        else min(float(config.link_radius), geometry.radius))
        self._build_object(shape, config, self._radius, mu_c)
        self._build_fingers(geometry, mu_c)
        self._set_pose(pose0)
        self._home_xy = pose0[:2].copy()
        for i, fid in enumerate(self._fingers):
            for jj in range(2):
                bc.resetJointState(fid, jj, float(theta0[i, jj]), 0.0)
        bc.performCollisionDetection()
        return self.state()

    def _build_object(self, shape: Any, cfg: PlantConfig, r: float, mu_c: float) -> None:
        bc = self._bc
        a = float(getattr(shape, "a", np.nan))
        b = float(getattr(shape, "b", np.nan))
        if np.isfinite(a) and np.isfinite(b) and r + 0.002 >= min(a, b) ** 2 / max(a, b):
            raise InputError("radius", r, "link radius exceeds the object's smallest radius of "
                             "curvature; the offset shape would not be convex",
                             "PybulletPlant.reset")
        # Bullet pads convex meshes by a collision margin that changeDynamics does not remove
        # on multibody links: measure it on a probe shape and take it off the offset too
        probe = bc.createCollisionShape(pb.GEOM_MESH, vertices=[[0, 0, 0], [1e-2, 0, 0],
                                                                [0, 1e-2, 0], [0, 0, 1e-2]])
        probe_body = bc.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=probe,
                                        basePosition=[10.0, 10.0, 10.0])
        margin = float(bc.getDynamicsInfo(probe_body, -1)[11])
        bc.removeBody(probe_body)
        self.mesh_margin = margin
        ring = offset_boundary(shape, r + margin)
        h = cfg.object_thickness / 2.0
        verts = [[float(x), float(y), z] for z in (-h, h) for x, y in ring]
        col = bc.createCollisionShape(pb.GEOM_MESH, vertices=verts)
        m = cfg.object_mass
        tiny = 1e-4  # the slider links carry no geometry, only a little mass
        self._obj = bc.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=-1,
            basePosition=[0.0, 0.0, 0.0],
            linkMasses=[tiny, tiny, m],
            linkCollisionShapeIndices=[-1, -1, col],
            linkVisualShapeIndices=[-1, -1, -1],
            linkPositions=[[0.0, 0.0, 0.0]] * 3,
            linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * 3,
            linkInertialFramePositions=[[0.0, 0.0, 0.0]] * 3,
            linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * 3,
            linkParentIndices=[0, 1, 2],
            linkJointTypes=[pb.JOINT_PRISMATIC, pb.JOINT_PRISMATIC, pb.JOINT_REVOLUTE],
            linkJointAxis=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        )
        if np.isfinite(a) and np.isfinite(b):
            izz = m * (a * a + b * b) / 4.0
            ixx = m * (b * b / 4.0 + (2 * h) ** 2 / 12.0)
            iyy = m * (a * a / 4.0 + (2 * h) ** 2 / 12.0)
        else:
            span = float(np.max(np.linalg.norm(ring, axis=1)))
            izz = ixx = iyy = m * span * span / 2.0
        self._m_o = np.array([m, m, izz])
        bc.changeDynamics(self._obj, 2, localInertiaDiagonal=[ixx, iyy, izz],
                          lateralFriction=float(np.sqrt(mu_c)), rollingFriction=0.0,
                          spinningFriction=0.0, frictionAnchor=FRICTION_ANCHOR)
        for link in (0, 1):
            bc.changeDynamics(self._obj, link, localInertiaDiagonal=[tiny * 1e-4] * 3)
        for link, c in enumerate(_object_damping()):
            bc.changeDynamics(self._obj, link, jointDamping=float(c))
        bc.setJointMotorControlArray(self._obj, [0, 1, 2], pb.VELOCITY_CONTROL,
                                     targetVelocities=[0.0] * 3, forces=[0.0] * 3)

    def _build_fingers(self, geo: HandGeometry, mu_c: float) -> None:
        bc = self._bc
        r, l1, l2 = self._radius, geo.len1, geo.len2
        cap1 = bc.createCollisionShape(pb.GEOM_CAPSULE, radius=r, height=l1,
                                       collisionFramePosition=[l1 / 2.0, 0.0, 0.0],
                                       collisionFrameOrientation=_Z_TO_X)
        cap2 = bc.createCollisionShape(pb.GEOM_CAPSULE, radius=r, height=l2,
                                       collisionFramePosition=[l2 / 2.0, 0.0, 0.0],
                                       collisionFrameOrientation=_Z_TO_X)
        m = LINK_MASS
        # rod inertias about each link's centre of mass (z is the joint axis)
        i1 = m * (l1 * l1) / 12.0
        i2 = m * (l2 * l2) / 12.0
        self._fingers = []
        for i in range(geo.M):
            gb = geo.bases[i]
            yaw = float(np.arctan2(gb[1, 0], gb[0, 0]))
            fid = bc.createMultiBody(
                baseMass=0.0,
                baseCollisionShapeIndex=-1,
                basePosition=[float(gb[0, 2]), float(gb[1, 2]), 0.0],
                baseOrientation=_quat_z(yaw),
                linkMasses=[m, m],
                linkCollisionShapeIndices=[cap1, cap2],
                linkVisualShapeIndices=[-1, -1],
                linkPositions=[[0.0, 0.0, 0.0], [l1, 0.0, 0.0]],
                linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * 2,
                linkInertialFramePositions=[[l1 / 2.0, 0.0, 0.0], [l2 / 2.0, 0.0, 0.0]],
                linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * 2,
                linkParentIndices=[0, 1],
                linkJointTypes=[pb.JOINT_REVOLUTE, pb.JOINT_REVOLUTE],
                linkJointAxis=[[0.0, 0.0, 1.0]] * 2,
            )
            bc.changeDynamics(fid, 0, localInertiaDiagonal=[i1, i1, i1])
            bc.changeDynamics(fid, 1, localInertiaDiagonal=[i2, i2, i2],
                              lateralFriction=float(np.sqrt(mu_c)), rollingFriction=0.0,
                              spinningFriction=0.0, frictionAnchor=FRICTION_ANCHOR)
            bc.changeDynamics(fid, 0, lateralFriction=float(np.sqrt(mu_c)))
            bc.setJointMotorControlArray(fid, [0, 1], pb.VELOCITY_CONTROL,
                                         targetVelocities=[0.0, 0.0], forces=[0.0, 0.0])
            self._fingers.append(fid)

    def _set_pose(self, pose: np.ndarray) -> None:
        for jj in range(3):
            self._bc.resetJointState(self._obj, jj, float(pose[jj]), 0.0)

    # ------------------------------------------------------------------ measuring
    def _require(self) -> tuple[Any, HandGeometry]:
        if self._bc is None or self._geo is None:
            raise GaitoptError("pybullet plant used before reset()")
        return self._bc, self._geo

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles (M, 2) rad and rates (M, 2) rad/s."""
        bc, geo = self._require()
        th = np.zeros((geo.M, 2))
        dth = np.zeros((geo.M, 2))
        for i, fid in enumerate(self._fingers):
            js = bc.getJointStates(fid, [0, 1])
            th[i] = [js[0][0], js[1][0]]
            dth[i] = [js[0][1], js[1][1]]
        return th, dth

    def object_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Object pose ``(x, y, phi)`` (3,) in ``P`` (m, m, rad) and joint rates ``(vx, vy,
        phi_dot)`` (3,) (m/s, m/s, rad/s), from one query."""
        bc, _ = self._require()
        js = bc.getJointStates(self._obj, [0, 1, 2])
        return (np.array([js[0][0], js[1][0], js[2][0]]),
                np.array([js[0][1], js[1][1], js[2][1]]))

    def object_pose(self) -> np.ndarray:
        """Object pose ``(x, y, phi)`` (3,) in ``P`` (m, m, rad)."""
        return self.object_state()[0]

    def object_velocity(self) -> np.ndarray:
        """Object joint rates ``(vx, vy, phi_dot)`` (3,) (m/s, m/s, rad/s)."""
        return self.object_state()[1]

    def contacts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per finger (M,): fingertip touching, total normal force (N), and a link touching
        the object anywhere but at the fingertip (a physical link collision).

        Touching is geometric (closest distance of the fingertip region, the end cap and the
        last quarter of link 2, within ``CONTACT_DIST_M``), so it is also right before the
        first physics step; the forces are those of the last step's contact manifold.
        """
        bc, geo = self._require()
        th, _ = self.joint_state()
        p = np.zeros(geo.M, dtype=bool)
        fn = np.zeros(geo.M)
        link_hit = np.zeros(geo.M, dtype=bool)
        # the fingertip region: the end cap and the last quarter of link 2 (a finger arriving
        # at a shallow angle touches with the side of its capsule just behind the tip)
        cap_tol = self._radius + 0.25 * geo.len2
        for i, fid in enumerate(self._fingers):
            tip = geo.fingertip(th[i], i)
            for c in bc.getClosestPoints(fid, self._obj, CONTACT_DIST_M, linkIndexB=2):
                near = float(np.hypot(c[5][0] - tip[0], c[5][1] - tip[1])) <= cap_tol
                if c[3] == 1:
                    # link 2 touching: the finger holds; away from the tip it is also a
                    # link collision (the link rolled onto the object near a limit)
                    p[i] = True
                    if not near:
                        link_hit[i] = True
                elif c[8] < 0.0:
                    link_hit[i] = True
            for c in bc.getContactPoints(bodyA=fid, bodyB=self._obj, linkIndexA=1):
                if c[8] <= CONTACT_DIST_M:
                    fn[i] += float(c[9])
        return p, fn, link_hit

    def state(self) -> PlantState:
        """The measured state (see :class:`~gaitopt.sim.plant.PlantState`)."""
        _, geo = self._require()
        th, _ = self.joint_state()
        pose = self.object_pose()
        p, fn, hit = self.contacts()
        tips = np.array([geo.fingertip(th[i], i) for i in range(geo.M)])
        body = transform(g_inv(g(float(pose[0]), float(pose[1]), float(pose[2]))), tips)
        pts = np.where(p[:, None], body, np.nan)
        return PlantState(th, p, pose, fn, pts, self._time, hit)

    # ------------------------------------------------------------------ acting
    def _mass_matrix(self, i: int, theta_i: np.ndarray) -> np.ndarray:
        """Finger ``i``'s joint-space mass matrix (2, 2) kg m^2 at ``theta_i`` (2,) rad: the
        planar 2R arm of two uniform rods (mass ``LINK_MASS``, centre of mass mid-link, the
        inertias :meth:`_build_fingers` gives Bullet), in closed form (checked against
        Bullet's ``calculateMassMatrix`` in the tests)."""
        _, geo = self._require()
        return finger_mass_matrix(geo.len1, geo.len2, LINK_MASS, float(theta_i[1]))

    def _sensed_normal(self, i: int, x: np.ndarray, g_po: np.ndarray) -> tuple[np.ndarray, float]:
        """Finger ``i``'s contact normal as Bullet has it: the normal-force weighted mean of its
        tip link's contact normals (unit, inward, (2,) in ``P``), and the tip's distance (m)
        from the true boundary (:meth:`_contact_normal`). Bullet's convex-hull collision puts
        normals up to ~3 deg off the smooth ellipse normal; the friction cones that hold the
        grasp are Bullet's. Without a pressing contact, the geometric normal."""
        n_geo, dist = self._contact_normal(x, g_po)
        acc = np.zeros(2)
        for c in self._bc.getContactPoints(bodyA=self._fingers[i], bodyB=self._obj,
                                           linkIndexA=1):
            if c[9] > 0.0:
                acc -= c[9] * np.array(c[7][:2])  # c[7]: normal on B (object) toward A
        na = float(np.linalg.norm(acc))
        if na < 1e-9 or float(acc @ n_geo) <= 0.0:
            return n_geo, dist
        return acc / na, dist

    def _tip_normal(self, i: int, x: np.ndarray, g_po: np.ndarray) -> tuple[np.ndarray, float]:
        """:meth:`_contact_normal` for finger ``i``'s tip ``x`` (2,) in ``P``, fast on an
        ellipse: Newton's method from the parameter of the last call
        (:func:`~gaitopt.sim.grasp_control.ellipse_closest`); other shapes, the first call
        and a Newton step that does not converge use the shape's own ``closest_point``."""
        a = getattr(self._shape, "a", None)
        b = getattr(self._shape, "b", None)
        u0 = self._u_cache.get(i)
        if a is None or b is None or u0 is None:
            body = transform(g_inv(g_po), x)
            u0 = float(np.asarray(self._shape.closest_point(body)[1]))
            if a is None or b is None:
                return self._contact_normal(x, g_po)
        # body frame point: rotate back by the object's orientation
        R = g_po[:2, :2]
        body = R.T @ (x - g_po[:2, 2])
        u, n_body, dist = ellipse_closest(float(a), float(b), body, u0)
        if abs(math.remainder(u - u0, 2.0 * math.pi)) > 0.1 or abs(dist) > 2e-3:
            # the tip jumped (landed elsewhere): the exact method, then warm-start from it
            self._u_cache.pop(i, None)
            body_g = transform(g_inv(g_po), x)
            u = float(np.asarray(self._shape.closest_point(body_g)[1]))
            u, n_body, dist = ellipse_closest(float(a), float(b), body, u)
        self._u_cache[i] = u
        return R @ n_body, dist

    def _contact_normal(self, x: np.ndarray, g_po: np.ndarray) -> tuple[np.ndarray, float]:
        """Unit inward object normal (2,) in ``P`` at the boundary point closest to the
        fingertip ``x`` (2,) in ``P``, and the tip's distance (m) from the true boundary
        (negative inside); ``g_po`` (3, 3) the measured object pose."""
        body = transform(g_inv(g_po), x)
        cp, u = self._shape.closest_point(body)
        n_body = np.asarray(self._shape.normal(u), dtype=float).reshape(2)
        dist = float(np.linalg.norm(body - np.asarray(cp).reshape(2)))
        if float(n_body @ (body - np.asarray(cp).reshape(2))) > 0.0:
            dist = -dist
        return np.asarray(g_po[:2, :2] @ n_body), dist

    def _grasp_force_torques(self, theta: np.ndarray, dtheta: np.ndarray,
                             pairs: list[tuple[tuple[int, int], float]], q_r: np.ndarray,
                             v_r: np.ndarray, a_r: np.ndarray,
                             fingers: list[int]) -> np.ndarray:
        """Joint torques (M, 2) N m of the torque-mode ``fingers`` from the grasp controller
        (:class:`~gaitopt.sim.grasp_control.GraspForceController`), on this step's
        measurement: joint angles ``theta`` and rates ``dtheta`` (M, 2), the object's pose and
        rate, each finger's tip kinematics, the object normal at its tip (the shape's, or
        Bullet's with ``gains.sensed_normals``) and its joint mass matrix. ``pairs``: the
        squeezing pairs with their weights; ``q_r``, ``v_r``, ``a_r`` (3,): the shaped object
        reference."""
        _, geo = self._require()
        pose, vel = self.object_state()
        g_po = g(float(pose[0]), float(pose[1]), float(pose[2]))
        meas: dict[int, FingerMeasurement] = {}
        for f in fingers:
            x, J, det = geo.tip_kinematics(theta[f], f)
            n, gap = (self._sensed_normal(f, x, g_po) if self.gains.sensed_normals
                      else self._tip_normal(f, x, g_po))
            meas[f] = FingerMeasurement(x, J, det, dtheta[f], n, gap,
                                        self._mass_matrix(f, theta[f]))
        return self._controller.torques(GraspMeasurement(
            pose, vel, meas, self._m_o, _object_damping(),
            float(np.tan(np.radians(self._cfg.mu_deg))), float(self._cfg.squeeze_N),
            self._radius, float(self._cfg.track_bandwidth), geo.M,
            float(self._cfg.joint_force_limit)), pairs, q_r, v_r, a_r)

    def execute(self, segment: Segment) -> PlantState:
        """Track ``segment.theta`` over ``segment.t`` with the squeeze of ``segment.squeeze``."""
        bc, geo = self._require()
        control = self.grasp_control if self.grasp_control is not None else (
            self._cfg.grasp_control)
        controller = GRASP_CONTROLS.get(control, "PybulletPlant.execute: grasp_control")
        if type(self._controller) is not controller:
            self._controller = controller(self.gains)
        if segment.theta.shape[1] != geo.M:
            raise InputError("Segment.theta", segment.theta.shape,
                             f"has {segment.theta.shape[1]} fingers, the hand {geo.M}")
        for i, j in segment.squeeze:
            if not (0 <= i < geo.M and 0 <= j < geo.M and i != j):
                raise InputError("Segment.squeeze", (i, j), f"needs two fingers in 0..{geo.M - 1}")
        dt = self._cfg.dt
        n_steps = max(1, round(segment.duration / dt))
        ts, th_d = segment.t, segment.theta.reshape(segment.t.size, -1)
        if ts.size > 1:
            dth_seg = np.diff(th_d, axis=0) / np.diff(ts)[:, None]
        else:
            dth_seg = np.zeros((0, th_d.shape[1]))
        limit = self._cfg.joint_force_limit
        new_pairs: list[tuple[int, int]] = [(int(i), int(j)) for i, j in segment.squeeze]
        squeezing = sorted({f for pair in new_pairs for f in pair})
        # a grasp switch (the squeezing pairs change while every finger of the old pairs still
        # touches) blends the squeeze from the old pairs to the new ones
        old_pairs: list[tuple[int, int]] = []
        if new_pairs and self._active_pairs and (
                set(self._active_pairs) != set(new_pairs)):
            p_now = self.contacts()[0]
            if all(p_now[f] for pair in self._active_pairs for f in pair):
                old_pairs = [p for p in self._active_pairs if p not in new_pairs]
        blend_steps = (max(1, round(min(self.gains.blend_s, segment.duration) / dt))
                       if old_pairs else 0)
        releasing = sorted({f for pair in old_pairs for f in pair} - set(squeezing))
        for i in squeezing + releasing:
            self._set_mode(i, "torque")
        for i in list(self._u_cache):
            if i not in squeezing + releasing:
                del self._u_cache[i]  # a finger off the grasp: its next contact is elsewhere
        check_every = max(1, round(segment.stop_every_s / dt))
        # the object pose the grasp must realize: the plan's, or (no plan) hold it where it is
        if segment.pose is not None and np.all(np.isfinite(segment.pose)):
            pose_plan = segment.pose
        else:
            pose_plan = np.repeat(self.object_pose()[None], ts.size, axis=0)
        if self.gains.hold_home and segment.pose is not None:
            # while the object is turned, the grasp also brings its centre back to where it
            # started (the plan's model keeps it fixed): drift is pulled back instead of
            # carried into the next segment. Not while a finger moves: its target is planned
            # on the object where it is
            pose_plan = np.array(pose_plan, dtype=float)
            pose_plan[:, :2] = self._home_xy
        if ts.size > 1:
            dpose_seg = np.diff(pose_plan, axis=0) / np.diff(ts)[:, None]
        else:
            dpose_seg = np.zeros((0, 3))
        pose0, vel0 = self.object_state()
        th0, _ = self.joint_state()
        # near-straight grasping fingers (|theta_2| < gains.stiff_deg) stay on their position
        # motor for the whole segment
        stiff: set[int] = set()
        s_stiff = math.sin(math.radians(self.gains.stiff_deg))
        if self.gains.stiff_deg > 0.0:
            stiff = {i for i in squeezing + releasing if abs(math.sin(float(th0[i, 1]))) < s_stiff}
        # in a segment that holds the grasp (anything but a Manipulate, whose plan straightens
        # fingers on purpose), a grasping finger that straightens past stiff_deg is folding
        # through the singularity under torque control: it joins them for the rest of the
        # segment, held where it was then (offset from the plan: the motor does not pull it back)
        latch: dict[int, np.ndarray] = {}
        latching = (self.gains.stiff_deg > 0.0 and self.gains.stiff_latch
                    and segment.kind != "manipulate")
        # the shaped reference starts at the measured object state
        q_r, v_r = pose0.copy(), vel0
        # joint torques are computed every ``control_every`` physics steps and held in between
        every = int(self._cfg.control_every)
        tau_hold: np.ndarray | None = None
        # the plan at every physics step (linear interpolation of the segment's samples)
        if ts.size > 1:
            tks = np.minimum(np.arange(1, n_steps + 1) * dt, segment.duration)
            idxs = np.clip(np.searchsorted(ts, tks, side="right") - 1, 0, ts.size - 2)
            ws = ((tks - ts[idxs]) / (ts[idxs + 1] - ts[idxs]))[:, None]
            targets = ((1 - ws) * th_d[idxs] + ws * th_d[idxs + 1]).reshape(n_steps, geo.M, 2)
            rates = dth_seg[idxs].reshape(n_steps, geo.M, 2)
            poses_d = (1 - ws) * pose_plan[idxs] + ws * pose_plan[idxs + 1]
            pose_rates = dpose_seg[idxs]
        else:
            targets = np.repeat(th_d[0].reshape(1, geo.M, 2), n_steps, axis=0)
            rates = np.zeros((n_steps, geo.M, 2))
            poses_d = np.repeat(pose_plan[:1], n_steps, axis=0)
            pose_rates = np.zeros((n_steps, 3))
        for k in range(1, n_steps + 1):
            target, rate = targets[k - 1], rates[k - 1]
            pose_d, pose_rate = poses_d[k - 1], pose_rates[k - 1]
            torque_fingers = list(squeezing)
            if squeezing:
                q_r, v_r, a_r = shape_reference(q_r, v_r, pose_d, pose_rate,
                                                self.gains.reference_bandwidth, dt)
                if k <= blend_steps:
                    s = 0.5 * (1.0 - np.cos(np.pi * k / blend_steps))
                    pairs = ([(p, s / len(new_pairs)) for p in new_pairs]
                             + [(p, (1.0 - s) / len(old_pairs)) for p in old_pairs])
                    torque_fingers = squeezing + releasing
                else:
                    pairs = [(p, 1.0 / len(new_pairs)) for p in new_pairs]
                if tau_hold is None or (k - 1) % every == 0:
                    th, dth = self.joint_state()
                    if latching:
                        for i in torque_fingers:
                            if i not in stiff and abs(math.sin(float(th[i, 1]))) < s_stiff:
                                stiff.add(i)
                                latch[i] = th[i] - target[i]
                    tau_hold = self._grasp_force_torques(th, dth, pairs, q_r, v_r, a_r,
                                                         torque_fingers)
                # near-straight fingers are held by their (implicit, stiff) position motor on
                # the plan: force control through a near-singular Jacobian is ill-conditioned
                torque_fingers = [i for i in torque_fingers if i not in stiff]
                self._apply_torques(torque_fingers, tau_hold, limit)
            for i in range(geo.M):
                if i in torque_fingers:
                    continue
                # the rest: Bullet's implicit position motor (stiff and stable), force-limited;
                # near-straight grasping fingers at the joint limit, free fingers at
                # FREE_FORCE_LIMIT
                held = i in stiff and bool(squeezing)
                self._position_motor(i, target[i] + latch[i] if i in latch else target[i],
                                     rate[i],
                                     float(limit) if held else FREE_FORCE_LIMIT)
            for hook in self.step_hooks:
                hook(self, k)
            t_phys = time.perf_counter()
            bc.stepSimulation()
            self.physics_seconds += time.perf_counter() - t_phys
            self._time += dt
            if segment.stop is not None and k % check_every == 0 and k < n_steps:
                st = self.state()
                if segment.stop(st):
                    self._active_pairs = new_pairs
                    return self._after(segment, control, st, None)
        self._active_pairs = new_pairs
        return self._after(segment, control, self.state(), float(pose_plan[-1, 2]))

    def _apply_torques(self, fingers: list[int], tau: np.ndarray, limit: float) -> None:
        """Torque control of ``fingers``: their rows of ``tau`` (M, 2) N m, clipped to
        ``+-limit``, for the next physics step."""
        for i in fingers:
            t0 = min(max(float(tau[i, 0]), -limit), limit)
            t1 = min(max(float(tau[i, 1]), -limit), limit)
            self._bc.setJointMotorControlArray(self._fingers[i], [0, 1], pb.TORQUE_CONTROL,
                                               forces=[t0, t1])

    def _position_motor(self, i: int, target_i: np.ndarray, rate_i: np.ndarray,
                        force: float) -> None:
        """Finger ``i`` on Bullet's position motor toward ``target_i`` (2,) rad at ``rate_i``
        (2,) rad/s, each joint's force limited to ``force`` (N m)."""
        self._set_mode(i, "position")
        self._bc.setJointMotorControlArray(
            self._fingers[i], [0, 1], pb.POSITION_CONTROL,
            targetPositions=[float(target_i[0]), float(target_i[1])],
            targetVelocities=[float(rate_i[0]), float(rate_i[1])],
            forces=[float(force)] * 2, positionGains=[POSITION_GAIN] * 2,
            velocityGains=[1.0, 1.0])

    def _after(self, segment: Segment, control: str, st: PlantState,
               yaw_end: float | None) -> PlantState:
        """The end of a segment: a Manipulate under ``grasp_force`` is followed by
        :meth:`_recentre` (to the plan's final yaw ``yaw_end`` (rad) when it ran to its end,
        at the measured yaw when it stopped early, ``yaw_end`` None)."""
        if (self.gains.hold_home and self.gains.recentre_s > 0.0
                and segment.kind == "manipulate" and len(segment.squeeze) == 1
                and all(st.p[f] for f in segment.squeeze[0])):
            st = self._recentre(segment, st, yaw_end)
        return st

    def _recentre(self, segment: Segment, st: PlantState,
                  yaw_end: float | None = None) -> PlantState:
        """After a Manipulate: hold the grasp and bring the object centre back to its reset
        position (``gains.hold_home``) and its yaw to ``yaw_end`` (rad; None: the yaw it has:
        the shaped reference lags the plan by about ``phi_dot / gains.reference_bandwidth``),
        until both are within ``gains.recentre_tol_m`` and ``gains.recentre_tol_rad`` or
        ``gains.recentre_s`` has passed. Grasp Select plans the next
        switch from the measured state, but what it plans for (the viability kernel) assumes
        the paper's fixed centre: a millimetre of drift left by a contact kick takes a
        planned target out of reach."""
        home = self._home_xy
        yaw = float(st.pose[2]) if yaw_end is None else float(yaw_end)

        def there(s: PlantState) -> bool:
            return (float(np.hypot(*(s.pose[:2] - home))) <= self.gains.recentre_tol_m
                    and abs(float(s.pose[2]) - yaw) <= self.gains.recentre_tol_rad)

        if there(st):
            return st
        pose = np.array([[home[0], home[1], yaw]] * 2)
        hold = Segment(np.array([0.0, self.gains.recentre_s]), np.stack([st.theta, st.theta]),
                       squeeze=list(segment.squeeze), pose=pose, kind="recentre",
                       stop=there, stop_every_s=0.005)
        return self.execute(hold)

    def _set_mode(self, i: int, mode: str) -> None:
        """Switch finger ``i`` between torque control (motor off) and the position motor."""
        if self._modes.get(i) == mode:
            return
        if mode == "torque":
            self._bc.setJointMotorControlArray(self._fingers[i], [0, 1], pb.VELOCITY_CONTROL,
                                               targetVelocities=[0.0, 0.0], forces=[0.0, 0.0])
        self._modes[i] = mode

    def apply_object_force(self, force_xy: np.ndarray, torque_z: float = 0.0) -> None:
        """Apply an external force (2,) N at the object centre and a torque N m for one step."""
        bc, _ = self._require()
        pose = self.object_pose()
        bc.applyExternalForce(self._obj, 2, [float(force_xy[0]), float(force_xy[1]), 0.0],
                              [float(pose[0]), float(pose[1]), 0.0], pb.WORLD_FRAME)
        if torque_z:
            bc.applyExternalTorque(self._obj, 2, [0.0, 0.0, float(torque_z)], pb.WORLD_FRAME)

    def friction_coefficients(self) -> tuple[float, float]:
        """(object, fingertip) lateral friction as set in Bullet; their product is tan(mu)."""
        bc, _ = self._require()
        return (float(bc.getDynamicsInfo(self._obj, 2)[1]),
                float(bc.getDynamicsInfo(self._fingers[0], 1)[1]))

    def link_collision(self) -> bool:
        """True when a finger link other than the tip is touching the object."""
        return bool(np.any(self.contacts()[2]))

    def close(self) -> None:
        """Disconnect the pybullet client, or empty a borrowed client's world (idempotent)."""
        if self._bc is not None:
            try:
                if self._client_id is None:
                    self._bc.disconnect()
                else:
                    self._bc.resetSimulation()
            except pb.error:
                pass
            self._bc = None

    def __del__(self) -> None:
        self.close()


PLANTS.add("pybullet", PybulletPlant)
