"""The paper's kinematic plant (pure numpy): trajectories are followed exactly.

Manipulation segments carry the object pose that eq. (4) predicts (the Manipulate primitive
integrates it); the kinematic plant moves the object along it, as the paper's Matlab simulation
did. Contact flags are measured geometrically: finger i touches when its fingertip is within
:data:`~gaitopt.sim.plant.CONTACT_TOL_M` of the object boundary. There are no forces: the
normal forces are reported as NaN and nothing can be dropped.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gaitopt.core.se2 import g, g_inv, transform
from gaitopt.errors import GaitoptError, InputError
from gaitopt.sim.plant import (
    CONTACT_TOL_M,
    PLANTS,
    HandGeometry,
    PlantConfig,
    PlantState,
    Segment,
)


def measure_contacts(geometry: HandGeometry, shape: Any, theta: np.ndarray,
                     pose: np.ndarray, tol: float = CONTACT_TOL_M
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Geometric contact flags ``p`` (M,) and fingertip points in the body frame (M, 2) (m).

    ``theta`` (M, 2) rad, ``pose`` (3,) ``(x, y, phi)`` of the object in ``P``. Points are NaN
    for fingers not touching.
    """
    g_po_inv = g_inv(g(float(pose[0]), float(pose[1]), float(pose[2])))
    tips = np.array([geometry.fingertip(theta[i], i) for i in range(geometry.M)])
    body = transform(g_po_inv, tips)
    sd = np.asarray(shape.signed_distance(body), dtype=float).reshape(geometry.M)
    p = np.abs(sd) <= tol
    pts = np.where(p[:, None], body, np.nan)
    return p, pts


class KinematicPlant:
    """Exact-tracking plant (see the module docstring)."""

    name = "kinematic"

    def __init__(self) -> None:
        self._geo: HandGeometry | None = None
        self._shape: Any = None
        self._state: PlantState | None = None

    def reset(self, geometry: HandGeometry, shape: Any, config: PlantConfig,
              theta0: np.ndarray, pose0: np.ndarray) -> PlantState:
        """Set ``theta0`` (M, 2) rad and object pose ``pose0`` (3,) (m, m, rad); time 0."""
        config.validate("KinematicPlant.reset")
        theta0 = np.asarray(theta0, dtype=float)
        if theta0.shape != (geometry.M, 2):
            raise InputError("theta0", theta0.shape, f"must have shape ({geometry.M}, 2)",
                             "KinematicPlant.reset")
        self._geo, self._shape = geometry, shape
        pose = np.asarray(pose0, dtype=float).copy()
        p, pts = measure_contacts(geometry, shape, theta0, pose)
        self._state = PlantState(theta0.copy(), p, pose, np.full(geometry.M, np.nan), pts, 0.0)
        return self._state.copy()

    def state(self) -> PlantState:
        """The current state (a copy)."""
        if self._state is None:
            raise GaitoptError("kinematic plant used before reset()")
        return self._state.copy()

    def execute(self, segment: Segment) -> PlantState:
        """Jump to the segment's last joint angles and (if given) its last object pose."""
        if self._state is None or self._geo is None:
            raise GaitoptError("kinematic plant used before reset()")
        if segment.theta.shape[1] != self._geo.M:
            raise InputError("Segment.theta", segment.theta.shape,
                             f"has {segment.theta.shape[1]} fingers, the hand {self._geo.M}")
        theta = segment.theta[-1].copy()
        pose = self._state.pose.copy()
        if segment.pose is not None and np.all(np.isfinite(segment.pose[-1])):
            pose = segment.pose[-1].copy()
        p, pts = measure_contacts(self._geo, self._shape, theta, pose)
        self._state = PlantState(theta, p, pose, np.full(self._geo.M, np.nan), pts,
                                 self._state.time + segment.duration)
        return self._state.copy()

    def close(self) -> None:
        """Nothing to release."""


PLANTS.add("kinematic", KinematicPlant)
