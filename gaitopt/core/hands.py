"""Named hand designs, picked by name (``RunConfig.hand``, ``gaitopt run --hand``).

A hand factory takes ``(shape, M, mu_deg)`` (the object, the number of fingers and the friction
angle in degrees) and returns a :class:`~gaitopt.core.hand.Hand`; the friction angle is an
argument because a placement may be chosen for the friction it must gait at. An unknown name
raises :class:`~gaitopt.errors.UnknownNameError` listing the valid ones.

* ``default``: :func:`~gaitopt.core.hand.default_hand` (bases evenly spaced on the circle of
  radius R in the middle of the admissible window, independent of ``mu_deg``).
* ``designed``: the hand :func:`gaitopt.design.design` finds for the object and the friction
  angle (base angles and radii per finger, the paper's links; cached on disk, so a campaign
  designs each cell once; ``gaitopt design`` prints it). ``designed_paper2012``: the same
  with the reproduction hand's fingers (WS_LIMIT ``theta_preset = 3`` deg, no fold-back
  limit): what any placement of the paper's fingers can do (issue 21).
* ``paper2012``: the reproduction hand of ``docs/reproduction.md`` (the default placement,
  WS_LIMIT as Algorithm 1 prints it with theta_preset = 3 deg, no fold-back limit); with it
  the paper's primitives use the ``paper2012`` settings
  (:data:`gaitopt.primitives.paper.PAPER_SETTINGS`).
* ``table2``: the paper's fingers (len1 = .02 m, len2 = .01 m, M = 3, theta_preset = 15 deg
  except for Table II 2.3, fold-back limit 170 deg, link radius 2 mm), bases evenly spaced,
  the base radius chosen per object and friction. For a circle at ``mu_deg < 30`` the base radius is
  :func:`~gaitopt.core.placement.clear_base_radius` + 1 mm (a = .08: R = 101.6 mm, 21.6 mm
  from the surface, against 96.0 mm for ``default``); otherwise the default placement.
  Why: on a circle a periodic rotation-only gait needs each finger's per-elbow contact window
  to have a half-width ``x >= 60 - 2 mu`` deg
  (:func:`~gaitopt.core.placement.circle_gait_threshold_deg`): 10 deg at mu = 25. At the
  default radius COLLISION_DETECT (link 2 of the folded finger cutting the surface) cuts
  each elbow branch's window to one side of the base direction, [1.2, 16.5] deg (half-width
  7.6 deg), and the exhaustive branch-consistent search
  (:func:`~gaitopt.core.placement.best_gait`) stalls after 18 deg; from 20.6 mm out the
  links clear the object everywhere the reach allows; at the chosen radius the window is
  [-13.05, 13.05] deg and the search completes the turn (27 switches, also when the aux finger
  may land only where our primitives place it). 1 mm past the threshold keeps link 2 0.2 mm
  clear of the surface where it passes closest (link centre line; a 2 mm capsule touches
  there). In the kinematic closed loop the mu = 25 circle then runs 720 deg only with a start
  grasp of small FC margin (sep 130-136 deg; ``gaitopt.sim.setup`` picks one with 0.7 mu
  margin, whose first switch has no target) and a grasp database finer than N = 64 (its cells
  cost up to 11 deg of the 3 deg slack): the study's section 5. At mu = 20 no design of the
  paper's fingers can gait the circle (x would have to reach 20 deg; no branch window
  exceeds 13.95 deg, and no spacing or per-finger radius helps: the study's section 3); the
  hand is returned anyway (the widest window), and the study ``sims/studies/low_friction.py``
  prints the evidence. The Table II ellipses are gaited by the default placement in the
  exhaustive search (the study), so they keep it, except the mu = 30, a = .07, b = 1.1a cell
  (Table II 2.3; :data:`TABLE2_ELLIPSE_DESIGNS`): there bases evenly spaced at R = 97.0 mm
  (window [80.0, 99.1] mm, default 89.5 mm) with theta_preset = 3 deg, for that ellipse at
  ``mu_deg <= 30``. Why: with the default hand the viability kernel
  (:func:`~gaitopt.primitives.viability.viability_kernel`, direction +1) is empty at every
  early limit declaration the run tries (1.5, 0.5, 0 deg; also with the 1 deg grid
  ``n_u = n_db = 360``), and the kinematic closed loop stops at 1 deg (``none_reachable`` at
  the first switch). The design was chosen by the kernel (scratch scan, about 40 (R,
  theta_preset) pairs of the evenly spaced family, R 80-99 mm, theta_preset 3-15 deg;
  ``psi0`` does not matter, the kernel covers every object angle): none is viable on the 2 deg
  grid (``n_u = 180``, ``n_db = 180`` or 256; early 1.5, 0.5 and 0, a few pairs early 0
  only), nor are
  uneven spacings (+-10..30 deg at R = 97 mm, early 0); the link radius (1 or 2 mm) and a turn
  of the base frames do not change it. On the 1 deg grid at early 0 (the grid the selector
  itself uses below 1 deg, ``gaitopt.sim.prims.VIABLE_FINE``) R = 96.5-97.5 mm is viable for
  theta_preset 3-6 deg (19 700-35 500 viable states; 33 336 at the chosen design, 0 at
  early 0.5 deg; 0 at R = 96.0 mm; at theta_preset 15 deg only R = 97.0 mm). In the kinematic
  closed loop the design turns the 2.3 object 720 deg (83 switches, early 0 deg picked by the
  run). The band is narrow and found on the model's grids, not a margin: a design for this
  cell, not a rule.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable

from gaitopt.core.hand import DEFAULT_THETA_PRESET, Hand, default_hand
from gaitopt.core.shapes import ConvexShape, Ellipse
from gaitopt.errors import InputError
from gaitopt.registry import Registry

HandFactory = Callable[[ConvexShape, int, float], Hand]

HANDS: Registry[HandFactory] = Registry("hand")

#: distance (m) the ``table2`` circle hand keeps past the collision-free base radius
TABLE2_RADIUS_MARGIN = 0.001
#: below this friction angle (deg) the ``table2`` hand moves a circle's bases out
TABLE2_MU_SWITCH = 30.0
#: ``table2`` designs for ellipses the default placement cannot gait with our primitives:
#: ``(a, b) (m) -> (mu_max (deg), R (m), theta_preset (rad))``, used at ``mu_deg <= mu_max``
#: (module docstring: Table II 2.3)
TABLE2_ELLIPSE_DESIGNS: dict[tuple[float, float], tuple[float, float, float]] = {
    (0.07, 0.077): (30.0, 0.097, math.radians(3.0)),
}


@HANDS.register("default")
def _default(shape: ConvexShape, M: int, mu_deg: float) -> Hand:
    return default_hand(shape, M=M)


def table2_design(shape: ConvexShape, mu_deg: float) -> tuple[float, float] | None:
    """``(R, theta_preset)`` (m, rad) of the ``table2`` hand for ``shape`` at friction angle
    ``mu_deg`` (deg), or None where it is :func:`~gaitopt.core.hand.default_hand`."""
    if isinstance(shape, Ellipse):
        for (a, b), (mu_max, R, tp) in TABLE2_ELLIPSE_DESIGNS.items():
            if (math.isclose(shape.a, a, rel_tol=1e-9) and math.isclose(shape.b, b, rel_tol=1e-9)
                    and float(mu_deg) <= mu_max):
                return R, tp
    R_c = _circle_radius(shape, mu_deg)
    return None if R_c is None else (R_c, DEFAULT_THETA_PRESET)


def table2_radius(shape: ConvexShape, mu_deg: float) -> float | None:
    """The base radius (m) the ``table2`` hand uses for ``shape`` at friction angle ``mu_deg``
    (deg), or None where it is :func:`~gaitopt.core.hand.default_hand`."""
    d = table2_design(shape, mu_deg)
    return None if d is None else d[0]


def _circle_radius(shape: ConvexShape, mu_deg: float) -> float | None:
    from gaitopt.core.placement import clear_base_radius

    if not isinstance(shape, Ellipse) or not math.isclose(shape.a, shape.b, rel_tol=1e-9):
        return None
    if float(mu_deg) >= TABLE2_MU_SWITCH:
        return None
    R = clear_base_radius(shape)
    return None if R is None else R + TABLE2_RADIUS_MARGIN


@HANDS.register("table2")
def _table2(shape: ConvexShape, M: int, mu_deg: float) -> Hand:
    d = table2_design(shape, mu_deg)
    if d is None:
        return default_hand(shape, M=M)
    return default_hand(shape, M=M, R=d[0], theta_preset=d[1])


@HANDS.register("designed")
def _designed(shape: ConvexShape, M: int, mu_deg: float) -> Hand:
    from gaitopt.design import design_hand

    return design_hand(shape, M, mu_deg)  # type: ignore[arg-type]


@HANDS.register("designed_paper2012")
def _designed_paper2012(shape: ConvexShape, M: int, mu_deg: float) -> Hand:
    from gaitopt.design import design_hand

    return design_hand(shape, M, mu_deg, fingers="paper2012")  # type: ignore[arg-type]


#: WS_LIMIT of the ``paper2012`` hand: Algorithm 1's only workspace test is
#: ``|theta_2| < theta_preset``; there is no fold-back limit (``theta2_max = pi``)
PAPER2012_THETA2_MAX = math.pi
#: ``theta_preset`` of the ``paper2012`` hand (rad): 3 deg, the smallest threshold the
#: project's design studies admit (``sims/studies/low_friction.py``, the ``table2`` 2.3
#: design), i.e. the least restrictive WS_LIMIT that still stops a finger "approaching" the
#: straight singularity (the 2x2 positional Jacobian keeps 5.2 % of its largest determinant;
#: eq. (4) has a closed-form solution in the kinematic plant). gaitopt's 15 deg is a margin for
#: tracking nearly straight fingers in pybullet, which the paper's kinematic simulation does
#: not need. The value was also the best of 3, 5, 10 and 15 deg on Table II
#: (``docs/reproduction.md``): one value for every cell, but chosen knowing the outcome
PAPER2012_THETA_PRESET = math.radians(3.0)


@HANDS.register("paper2012")
def _paper2012(shape: ConvexShape, M: int, mu_deg: float) -> Hand:
    """The reproduction hand (``docs/reproduction.md``): the paper's links (len1 = .02 m,
    len2 = .01 m), ``M`` bases evenly spaced on the circle in the middle of the admissible
    window (:func:`~gaitopt.core.hand.default_hand`; the paper does not give its placement),
    WS_LIMIT as Algorithm 1 prints it (``|theta_2| < theta_preset``, no fold-back limit) with
    :data:`PAPER2012_THETA_PRESET`. The same for every object and friction angle: nothing is
    chosen per cell."""
    return default_hand(shape, M=M, theta_preset=PAPER2012_THETA_PRESET,
                        theta2_max=PAPER2012_THETA2_MAX)


def make_hand(name: str, shape: ConvexShape, M: int = 3, mu_deg: float = 45.0,
              source: str = "hand") -> Hand:
    """The hand ``name`` for ``shape`` with ``M`` fingers at friction angle ``mu_deg`` (deg).
    Raises :class:`~gaitopt.errors.InputError` (naming ``source``) for an unknown name, an
    ``M`` that is not an integer >= 1 or a friction angle outside (0, 90) deg (``table2``
    picks its base radius from it)."""
    from gaitopt.core.fc import check_mu_deg

    factory = HANDS.get(name, source)
    if isinstance(M, bool) or not isinstance(M, numbers.Integral) or int(M) < 1:
        raise InputError("M", M, "must be an integer >= 1", source)
    return factory(shape, int(M), check_mu_deg(mu_deg, source))

