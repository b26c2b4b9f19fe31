"""Pick-by-name registries of the primitives (``"ours"`` / ``"paper"``).

``GRASP_SELECT.get(name)(hand, shape, mu_deg, **options)`` builds a selector with
``.select(state, stay, aux, direction) -> GraspChoice | GraspFailure``;
``FINGER_MOVE.get(name)(hand, shape, **options)`` builds a mover with
``.place(state, finger, target_u, elbow=None) -> Trajectory | MoveFailure`` and
``.lift(state, finger) -> Trajectory | MoveFailure``. An unknown name raises
:class:`gaitopt.errors.UnknownNameError` listing the valid ones.
"""

from __future__ import annotations

from typing import Any

from gaitopt.registry import Registry

__all__ = ["FINGER_MOVE", "GRASP_SELECT"]

GRASP_SELECT: Registry[Any] = Registry("grasp select")
FINGER_MOVE: Registry[Any] = Registry("finger move")
