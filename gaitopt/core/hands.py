"""Named hand designs, picked by name (``RunConfig.hand``, ``gaitopt run --hand``).

A hand factory takes ``(shape, M, mu_deg)`` (the object, the number of fingers and the friction
angle in degrees) and returns a :class:`~gaitopt.core.hand.Hand`; the friction angle is an
argument because a placement may be chosen for the friction it must gait at. ``default`` is
:func:`~gaitopt.core.hand.default_hand` (bases evenly spaced, independent of ``mu_deg``).
An unknown name raises :class:`~gaitopt.errors.UnknownNameError` listing the valid ones.
"""

from __future__ import annotations

from collections.abc import Callable

from gaitopt.core.hand import Hand, default_hand
from gaitopt.core.shapes import ConvexShape
from gaitopt.registry import Registry

HandFactory = Callable[[ConvexShape, int, float], Hand]

HANDS: Registry[HandFactory] = Registry("hand")


@HANDS.register("default")
def _default(shape: ConvexShape, M: int, mu_deg: float) -> Hand:
    return default_hand(shape, M=M)


def make_hand(name: str, shape: ConvexShape, M: int = 3, mu_deg: float = 45.0,
              source: str = "hand") -> Hand:
    """The hand ``name`` for ``shape`` with ``M`` fingers at friction angle ``mu_deg`` (deg)."""
    return HANDS.get(name, source)(shape, int(M), float(mu_deg))
