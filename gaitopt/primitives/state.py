"""State and result types shared by the primitives and the executor (issue #6).

All types are immutable dataclasses; arrays are copied and made read-only on construction, so a
result can be stored in a run record without being changed behind the caller's back.

Conventions (see docs/ARCHITECTURE.md): SI units, radians; the palm frame ``P`` is the world;
the object pose ``(x, y, phi)`` is the pose of the body frame ``O`` in ``P``; a contact is named by
the body-frame boundary parameter ``u`` of the ellipse, ``x(u) = (a cos u, b sin u)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from gaitopt.errors import InputError

__all__ = [
    "GraspChoice",
    "GraspFailure",
    "HandState",
    "ManipulateResult",
    "MoveFailure",
    "Trajectory",
]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class HandState:
    """A measured state of the hand and the object.

    ``theta``: (M, 2) joint angles ``[theta_1, theta_2]`` of every finger, rad, each in its base
    frame ``S_i``. ``p``: (M,) contact flags (the paper's ``p_i``). ``pose``: (3,) object pose
    ``(x, y, phi)`` in the palm frame, metres and rad. ``u``: optional (M,) body-frame contact
    parameters of the fingers in contact, rad (``nan`` for fingers not in contact); when absent
    the primitives recover ``u`` from the fingertip positions.
    """

    theta: np.ndarray
    p: np.ndarray
    pose: np.ndarray | tuple[float, float, float]
    u: np.ndarray | None = None

    def __post_init__(self) -> None:
        src = "HandState"
        theta = np.asarray(self.theta, dtype=float)
        if theta.ndim != 2 or theta.shape[1] != 2 or theta.shape[0] < 2:
            raise InputError("theta", self.theta, "must have shape (M, 2) with M >= 2", src)
        if not np.all(np.isfinite(theta)):
            raise InputError("theta", self.theta, "must be finite", src)
        m = theta.shape[0]
        p = np.asarray(self.p)
        if p.shape != (m,):
            raise InputError("p", self.p, f"must have shape ({m},)", src)
        if p.dtype != bool:
            if not np.all(np.isin(p, (0, 1))):
                raise InputError("p", self.p, "contact flags must be booleans", src)
            p = p.astype(bool)
        pose = np.asarray(self.pose, dtype=float)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise InputError("pose", self.pose, "must be a finite (x, y, phi) triple", src)
        object.__setattr__(self, "theta", _frozen(theta))
        object.__setattr__(self, "p", _frozen(p))
        object.__setattr__(self, "pose", _frozen(pose))
        if self.u is not None:
            u = np.asarray(self.u, dtype=float)
            if u.shape != (m,):
                raise InputError("u", self.u, f"must have shape ({m},)", src)
            bad = p & ~np.isfinite(u)
            if np.any(bad):
                raise InputError("u", self.u, "must be finite for every finger in contact", src)
            object.__setattr__(self, "u", _frozen(u))

    @property
    def M(self) -> int:
        """Number of fingers."""
        return int(self.theta.shape[0])

    @property
    def phi(self) -> float:
        """Object angle phi in the palm frame, rad."""
        return float(self.pose[2])

    @property
    def pose_array(self) -> np.ndarray:
        """The pose as a (3,) float array ``(x, y, phi)``."""
        return np.asarray(self.pose, dtype=float)

    def with_(self, **changes: object) -> HandState:
        """A copy with some fields replaced (validated again)."""
        d: dict[str, object] = {"theta": self.theta, "p": self.p, "pose": self.pose, "u": self.u}
        d.update(changes)
        return HandState(**d)  # type: ignore[arg-type]


StopReason = Literal["limit", "phi_stop", "sector", "horizon", "already_limited"]


@dataclass(frozen=True)
class ManipulateResult:
    """Outcome of :func:`gaitopt.primitives.manipulate.manipulate`.

    ``theta``: (M, 2) final joint angles, rad (fingers other than the two grasping ones are
    unchanged). ``phi``: final object angle, rad. ``limits``: (M,) the paper's ``l_i`` at the end
    (COLLISION_DETECT or WS_LIMIT, evaluated for the grasping fingers only). ``reason``: why it
    stopped. ``traj``: (K, M, 2) joint trajectory, ``phi_traj``: (K,) object angle along it (the
    first sample is the start, the last is the stop). ``rotation``: ``phi - phi_start``, rad.
    """

    theta: np.ndarray
    phi: float
    limits: np.ndarray
    reason: StopReason
    traj: np.ndarray
    phi_traj: np.ndarray
    state: HandState
    rotation: float

    def __post_init__(self) -> None:
        for name in ("theta", "limits", "traj", "phi_traj"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))


@dataclass(frozen=True)
class GraspChoice:
    """Where Grasp Select puts the auxiliary finger.

    ``aux``: finger index to place; ``stay``: the grasping finger that stays; ``release``: the
    grasping finger to lift afterwards. ``u``: target contact parameter on the body, rad;
    ``point``: (2,) target contact in the palm frame, m; ``elbow``: IK branch (+1/-1);
    ``theta_target``: (2,) joint angles of ``aux`` at the contact, rad. ``predicted_rotation``:
    the rotation until the next limit the selector expects (rad, >= 0, in the demanded
    direction). ``alternatives``: further (u, elbow) candidates, best first, for a caller whose
    Finger Move fails on the first choice. ``info``: solver figures (solve_ms, intervals...).
    """

    aux: int
    stay: int
    release: int
    u: float
    point: np.ndarray
    elbow: int
    theta_target: np.ndarray
    predicted_rotation: float
    alternatives: tuple[tuple[float, int], ...] = ()
    info: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", _frozen(self.point))
        object.__setattr__(self, "theta_target", _frozen(self.theta_target))


@dataclass(frozen=True)
class GraspFailure:
    """Grasp Select found no target. ``reason`` is a short code (``no_fc_target``,
    ``none_reachable``, ``stay_limited``, ``solver``), ``detail`` a sentence for humans."""

    reason: str
    detail: str
    stay: int = -1
    aux: int = -1

    def __bool__(self) -> bool:  # a failure is falsy, so ``if choice:`` reads naturally
        return False


@dataclass(frozen=True)
class Trajectory:
    """A joint-space path of one finger from Finger Move.

    ``finger``: index; ``kind``: ``"place"`` (ends with the fingertip on the contact) or
    ``"lift"`` (starts on the contact, ends parked); ``theta``: (K, 2) joint path, rad, first row
    the start configuration; ``end``: (2,) final configuration (the contact configuration for
    ``place``, the parking configuration for ``lift``); ``margin``: the clearance margin the
    path was verified with, m; ``min_clearance``: smallest fcl distance between the finger's
    capsules and the object / other fingers at the samples of the check that fcl measured, m
    (the excluded fingertip contact not counted; at least ``margin`` when the check passed; our
    Finger Move does not measure the samples its Lipschitz bound proves clear, so this can
    exceed the dense minimum, see :func:`gaitopt.primitives.verify.verify_path`);
    ``collision_free``: the fcl check passed with ``margin`` (always True
    for our Finger Move, which returns a failure instead; the paper's returns its straight line
    regardless, as Algorithm 2 does, and reports the check here); ``info``: solver figures.
    The path between rows of ``theta`` is the linear interpolation in joint space (that is what
    the fcl check samples densely).
    """

    finger: int
    kind: Literal["place", "lift"]
    theta: np.ndarray
    end: np.ndarray
    margin: float
    min_clearance: float
    collision_free: bool = True
    info: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "theta", _frozen(self.theta))
        object.__setattr__(self, "end", _frozen(self.end))


@dataclass(frozen=True)
class MoveFailure:
    """Finger Move found no clear trajectory. ``reason``: ``unreachable`` (no IK for the target
    or the parking pose), ``infeasible`` (IPOPT reported infeasibility at every margin),
    ``collides`` (every candidate trajectory fails the fcl check), ``solver``; ``detail``: a
    sentence for humans."""

    reason: str
    detail: str
    finger: int = -1

    def __bool__(self) -> bool:
        return False
