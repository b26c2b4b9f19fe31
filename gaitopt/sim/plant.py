"""The plant interface: what the executor drives and measures, behind one small protocol.

A plant holds a hand of M two-link planar fingers and one planar object. The executor resets it,
reads a :class:`PlantState` (the *measured* state: joint angles, contact flags, object pose,
contact normal forces) and hands it :class:`Segment` s to execute: a time-stamped joint
trajectory for every finger, the fingers that squeeze the object while it runs, and (for
Manipulate) the object pose the plan expects. Primitives always plan from the measured state, so
whatever the plant does differently from the plan (slip, lag, drift) is corrected at the next
plan instead of accumulating.

Two plants are registered in :data:`PLANTS`: ``kinematic`` (the paper's model, pure numpy:
trajectories are followed exactly) and ``pybullet`` (DIRECT mode, contacts and friction).

Frames and units: everything is in the palm frame ``P`` (metres, radians, seconds, newtons).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from gaitopt.errors import InputError
from gaitopt.registry import Registry
from gaitopt.sim.grasp_control import DEFAULT_GRASP_CONTROL, GRASP_CONTROLS

#: a fingertip closer to the object boundary than this (m) counts as touching in the
#: kinematic plant (and as the geometric half of the contact test in pybullet)
CONTACT_TOL_M = 1e-4

#: the pybullet plant's friction models (value: Bullet's ``enableConeFriction`` flag).
#: ``pyramid`` bounds each friction row alone; ``cone`` is Bullet's default implicit cone
FRICTION_MODELS: Registry[int] = Registry("friction model")
FRICTION_MODELS.add("pyramid", 0)
FRICTION_MODELS.add("cone", 1)


@dataclass(frozen=True)
class HandGeometry:
    """The hand as the plants need it, taken from a :class:`gaitopt.core.hand.Hand`.

    ``bases`` (M, 3, 3): ``g_ps_i``, base frame of finger i in the palm frame.
    ``len1``, ``len2``: link lengths (m). ``radius``: link capsule radius (m).
    Finger kinematics: joint 1 at the base origin, link 1 along the base x axis at theta1 = 0,
    joint 2 at distance ``len1``, fingertip at ``len2`` further (standard planar 2R).
    """

    bases: np.ndarray
    len1: float
    len2: float
    radius: float

    @property
    def M(self) -> int:
        return int(self.bases.shape[0])

    def fingertip(self, theta_i: np.ndarray, i: int) -> np.ndarray:
        """Fingertip of finger ``i`` (2,) in ``P`` for joint angles ``theta_i`` (2,) rad."""
        t1, t2 = float(theta_i[0]), float(theta_i[1])
        local = np.array(
            [
                self.len1 * np.cos(t1) + self.len2 * np.cos(t1 + t2),
                self.len1 * np.sin(t1) + self.len2 * np.sin(t1 + t2),
                1.0,
            ]
        )
        return (self.bases[i] @ local)[:2]

    def tip_jacobian(self, theta_i: np.ndarray, i: int) -> np.ndarray:
        """(2, 2) map from joint rates (rad/s) to fingertip linear velocity (m/s) in ``P``."""
        t1, t2 = float(theta_i[0]), float(theta_i[1])
        s1, c1 = np.sin(t1), np.cos(t1)
        s12, c12 = np.sin(t1 + t2), np.cos(t1 + t2)
        j_local = np.array(
            [
                [-self.len1 * s1 - self.len2 * s12, -self.len2 * s12],
                [self.len1 * c1 + self.len2 * c12, self.len2 * c12],
            ]
        )
        return self.bases[i][:2, :2] @ j_local

    def tip_kinematics(self, theta_i: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray, float]:
        """:meth:`fingertip` (2,) and :meth:`tip_jacobian` (2, 2) of finger ``i`` at
        ``theta_i`` (2,) rad together, with ``|det J|``, in scalar arithmetic: the pybullet
        plant's grasp controller needs them for every grasping finger at every control step."""
        gb = self.bases[i]
        bx, by, c, s = float(gb[0, 2]), float(gb[1, 2]), float(gb[0, 0]), float(gb[1, 0])
        t1 = float(theta_i[0])
        t12 = t1 + float(theta_i[1])
        c1, s1, c12, s12 = math.cos(t1), math.sin(t1), math.cos(t12), math.sin(t12)
        lx = self.len1 * c1 + self.len2 * c12
        ly = self.len1 * s1 + self.len2 * s12
        # local Jacobian [[-l1 s1 - l2 s12, -l2 s12], [l1 c1 + l2 c12, l2 c12]], rotated by
        # the base yaw
        k00, k01 = -ly, -self.len2 * s12
        k10, k11 = lx, self.len2 * c12
        J = np.array([[c * k00 - s * k10, c * k01 - s * k11],
                      [s * k00 + c * k10, s * k01 + c * k11]])
        tip = np.array([bx + c * lx - s * ly, by + s * lx + c * ly])
        return tip, J, abs(k00 * k11 - k01 * k10)


def hand_geometry(hand: Any) -> HandGeometry:
    """Extract a :class:`HandGeometry` from a core ``Hand`` and check it against ``hand.fk``.

    The check makes sure the plant's own finger model (used to build the pybullet bodies and the
    squeeze torques) is the hand's: fingertips agree to 1e-9 m at a few joint angles.
    """
    bases = np.asarray(hand.bases, dtype=float)
    radius = None
    for name in ("radius", "link_radius", "capsule_radius", "r"):
        if hasattr(hand, name):
            radius = float(getattr(hand, name))
            break
    if radius is None:
        raise InputError("hand", type(hand).__name__, "has no link capsule radius attribute",
                         "gaitopt.sim.plant.hand_geometry")
    geo = HandGeometry(bases=bases, len1=float(hand.len1), len2=float(hand.len2), radius=radius)
    for i in range(geo.M):
        for th in (np.array([0.3, 0.7]), np.array([-1.1, 1.9]), np.array([2.0, -0.4])):
            ref = np.asarray(hand.fk(th, i), dtype=float)
            if not np.allclose(ref, geo.fingertip(th, i), atol=1e-9):
                raise InputError("hand", type(hand).__name__,
                                 f"finger {i}: fk convention differs from the plant's planar 2R "
                                 f"model ({ref} vs {geo.fingertip(th, i)})",
                                 "gaitopt.sim.plant.hand_geometry")
    return geo


@dataclass
class PlantState:
    """A measured state of the hand and object.

    ``theta`` (M, 2) joint angles (rad); ``p`` (M,) contact flags; ``pose`` (3,) object pose
    ``(x, y, phi)`` in ``P`` (m, m, rad; ``phi`` is continuous, not wrapped);
    ``normal_force`` (M,) total contact normal force on the object from each finger (N; the
    kinematic plant, which has no forces, reports NaN); ``tip_contact`` (M, 2) the contact point
    of each fingertip in the object body frame (m; NaN when not touching); ``time`` simulated
    time since reset (s); ``link_contact`` (M,) a finger link touching the object anywhere but
    at the fingertip (a physical link collision; always False in the kinematic plant, whose
    links have no thickness).
    """

    theta: np.ndarray
    p: np.ndarray
    pose: np.ndarray
    normal_force: np.ndarray
    tip_contact: np.ndarray
    time: float
    link_contact: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.link_contact is None:
            self.link_contact = np.zeros(self.theta.shape[0], dtype=bool)

    def copy(self) -> PlantState:
        lc = None if self.link_contact is None else self.link_contact.copy()
        return PlantState(self.theta.copy(), self.p.copy(), self.pose.copy(),
                          self.normal_force.copy(), self.tip_contact.copy(), self.time, lc)


@dataclass
class Segment:
    """One executable piece of motion.

    ``t`` (K,) times from the start of the segment (s, increasing, ``t[0] = 0``);
    ``theta`` (K, M, 2) desired joint angles of every finger (rad);
    ``squeeze`` finger index pairs ``(i, j)`` that press the object with the internal force of
    the pair while the segment runs; ``pose`` (K, 3) the object pose the plan expects (only the
    kinematic plant uses it, as the object's actual motion; NaN or ``None`` when the object is
    not meant to move); ``kind`` a label ("manipulate", "finger_move", ...) for the record;
    ``stop(state) -> bool`` an optional early-stop test on the measured state, checked by the
    pybullet plant every ``stop_every_s`` of simulated time (the kinematic plant has nothing to
    stop early for: it follows the plan exactly).
    """

    t: np.ndarray
    theta: np.ndarray
    squeeze: list[tuple[int, int]] = field(default_factory=list)
    pose: np.ndarray | None = None
    kind: str = "segment"
    stop: Callable[[PlantState], bool] | None = None
    stop_every_s: float = 0.01

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.theta = np.asarray(self.theta, dtype=float)
        if self.t.ndim != 1 or self.t.size < 1:
            raise InputError("Segment.t", self.t.shape, "must be a non-empty 1-D array")
        if self.theta.ndim != 3 or self.theta.shape[0] != self.t.size or self.theta.shape[2] != 2:
            raise InputError("Segment.theta", self.theta.shape, "must have shape (K, M, 2)")
        if self.t.size > 1 and not np.all(np.diff(self.t) > 0):
            raise InputError("Segment.t", "non-increasing", "times must increase")
        if not np.all(np.isfinite(self.theta)):
            raise InputError("Segment.theta", "non-finite", "joint angles must be finite")
        if self.pose is not None:
            self.pose = np.asarray(self.pose, dtype=float)
            if self.pose.shape != (self.t.size, 3):
                raise InputError("Segment.pose", self.pose.shape, "must have shape (K, 3)")

    @property
    def duration(self) -> float:
        return float(self.t[-1])


@dataclass
class PlantConfig:
    """Plant settings shared by both plants (the pybullet plant reads the physical ones).

    ``mu_deg`` friction angle (deg), Coulomb coefficient ``tan(mu)`` on fingertips and object;
    ``dt`` physics time step (s; 1 ms: with ``track_bandwidth`` 250 rad/s it holds near-edge grasps
as well as 0.5 ms with 500 rad/s does, at half the steps, ``docs/pybullet.md``); ``squeeze_N``
internal (squeezing) force of a grasping pair
    (N); ``joint_force_limit`` max joint torque (N m); ``track_bandwidth`` ``w`` (rad/s) of
    the grasping fingers' contact damping (the contact point's velocity relative to the object,
    damped with ``2 w`` times its operational-space mass);
    ``solver_iterations`` for pybullet's constraint solver;
    ``link_radius`` the capsule radius of the simulated links (m; ``None``: the pybullet plant's
    ``SIM_LINK_RADIUS``, 0.5 mm; never more than the hand's ``link_radius``); ``grasp_control``
    the pybullet plant's controller of the squeezing fingers, a
    :data:`gaitopt.sim.grasp_control.GRASP_CONTROLS` name (default ``grasp_force``; the
    kinematic plant has no forces and ignores it); ``friction`` the pybullet plant's friction
    model, a :data:`FRICTION_MODELS` name: ``pyramid`` (the default: each of Bullet's two
    friction rows bounded by ``tan(mu) N`` alone, so the in-plane tangent gets its full Coulomb
    force) or ``cone`` (Bullet's implicit cone over both rows, whose out-of-plane row starves
    the in-plane one in this planar world; ``docs/pybullet.md``); ``control_every`` physics steps
    per update of the grasp controller's joint torques (held in between). The fingertip is the round
    end of link 2, so
    it rolls on the object as the finger turns relative to it (the paper's model is a point
    contact): the record's slip (fingertip displacement along the object) includes that rolling.
    """

    mu_deg: float = 45.0
    dt: float = 1.0 / 1000.0
    squeeze_N: float = 1.0
    joint_force_limit: float = 0.2
    track_bandwidth: float = 250.0
    solver_iterations: int = 100
    object_mass: float = 0.05
    object_thickness: float = 0.01
    link_radius: float | None = None
    grasp_control: str = DEFAULT_GRASP_CONTROL
    friction: str = "pyramid"
    control_every: int = 1

    def validate(self, source: str = "PlantConfig") -> None:
        if not (np.isfinite(self.mu_deg) and 0.0 < self.mu_deg < 90.0):
            raise InputError("mu_deg", self.mu_deg, "friction angle must be in (0, 90) deg",
                             source)
        for name in ("dt", "squeeze_N", "joint_force_limit", "track_bandwidth", "object_mass",
                     "object_thickness"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise InputError(name, v, "must be a positive finite number", source)
        if isinstance(self.control_every, bool) or not isinstance(self.control_every, int) or (
                self.control_every < 1):
            raise InputError("control_every", self.control_every,
                             "must be an int >= 1 (physics steps per control update)", source)
        if int(self.solver_iterations) < 1:
            raise InputError("solver_iterations", self.solver_iterations, "must be >= 1", source)
        # an unknown name raises UnknownNameError (an InputError) listing the valid ones
        GRASP_CONTROLS.get(self.grasp_control, f"{source}: grasp_control")
        FRICTION_MODELS.get(self.friction, f"{source}: friction")


class Plant(Protocol):
    """What every plant provides (see the module docstring)."""

    name: str

    def reset(self, geometry: HandGeometry, shape: Any, config: PlantConfig,
              theta0: np.ndarray, pose0: np.ndarray) -> PlantState:
        """Place the hand at ``theta0`` (M, 2) and the object at ``pose0`` (3,); return state."""
        ...

    def state(self) -> PlantState:
        """The current measured state."""
        ...

    def execute(self, segment: Segment) -> PlantState:
        """Run ``segment`` to its end; return the measured state after it."""
        ...

    def close(self) -> None:
        """Release resources (the pybullet client); idempotent."""
        ...


PLANTS: Registry[Callable[[], Plant]] = Registry("plant")


def make_plant(name: str, source: str | None = None) -> Plant:
    """A new plant by registered name (``kinematic`` or ``pybullet``).

    Importing a plant's module registers it. Only the module of the plant asked for is
    imported: pybullet prints its build banner on import and takes a second to load, which a
    kinematic run has no use for. An unknown name imports both and lists the valid ones."""
    import importlib

    module = _PLANT_MODULES.get(name)
    for mod in [module] if module is not None else list(_PLANT_MODULES.values()):
        importlib.import_module(mod)
    return PLANTS.get(name, source)()


#: plant name -> the module that registers it (imported by :func:`make_plant` on demand)
_PLANT_MODULES = {"kinematic": "gaitopt.sim.kinematic", "pybullet": "gaitopt.sim.pybullet_plant"}
