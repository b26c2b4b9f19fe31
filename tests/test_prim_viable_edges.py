"""Edge cases of the viable Grasp Select met in the closed loop at Table II 5.2 and 2.3
(kinematic plant, limit declared at the plan's end, ``limit_early = 0``).

References: the executor's own ``_truncate`` for the stop; Proposition 1
(``gaitopt.core.fc``) for every returned grasp; the kernel's own values for viability. The two
states below are switch states recorded in closed-loop runs (``/tmp/h7`` scripts of the report)
where the kernel said "viable" and the selector, before the fixes, answered ``not_viable``.
"""

from __future__ import annotations

import math

import numpy as np
from test_prim_helpers import executor_truncation_ref

from gaitopt.core.fc import is_force_closure
from gaitopt.core.hand import default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.primitives.common import contact_u
from gaitopt.primitives.state import GraspChoice, HandState
from gaitopt.primitives.viability import executor_stop
from gaitopt.primitives.viable import ViableGraspSelect
from gaitopt.sim import prims as P

RES = math.radians(P.RESAMPLE_DEG)


def test_executor_stop_without_early_is_the_whole_plan() -> None:
    # the value that lost its last re-sampling step to rounding (0.987 deg instead of 1.480)
    R0 = math.radians(1.4800453420219177)
    rng = np.random.default_rng(11)
    Rs = np.concatenate([[R0], rng.uniform(math.radians(0.3), math.radians(40.0), 400)])
    got = executor_stop(Rs, 0.0, RES)
    ref = np.array([executor_truncation_ref(float(r), 0.0) for r in Rs])
    np.testing.assert_array_equal(got, ref)
    assert float(executor_stop(R0, 0.0, RES)) == R0


def _check_viable_choice(sel: ViableGraspSelect, hs: HandState, stay: int, aux: int,
                         mu_deg: float) -> GraspChoice:
    got = sel.select(hs, stay, aux, 1, mode="viable")
    assert isinstance(got, GraspChoice), got
    u_s = contact_u(sel.shape, sel.hand, hs, stay)
    assert is_force_closure(u_s, got.u, sel.shape, mu_deg)
    k = sel.kernel(1)
    # a kernel contact (just inside its grid cell) whose successor the kernel calls viable
    cell = (got.u % (2 * math.pi)) / (2 * math.pi / k.n_u)
    assert abs(cell - round(cell)) < 1e-4
    stop, W = sel.successors(hs, stay, aux, 1, np.array([got.u]), np.array([got.elbow]))
    assert np.isposinf(W[0]) and stop[0] >= sel.min_advance
    return got


def test_snap_finds_the_kernel_contact_just_past_a_one_point_piece() -> None:
    # Table II 5.2 (a = .065, b = 1.25a, mu = 35), third switch of an early = 0 run: the only
    # viable contact (u = 180 deg) lies 1.2e-6 rad past the end of a one-point LP piece
    shape = Ellipse(0.065, 0.065 * 1.25)
    hand = default_hand(shape, 3)
    theta = np.array([[5.060721501463923, 0.26175288491178317],
                      [-3.141592653589793, 0.5235987755982988],
                      [-5.259109401532029, -2.0911584161780814]])
    hs = HandState(theta, np.array([True, False, True]), (0.0, 0.0, 0.3108299402024126))
    sel = ViableGraspSelect(hand, shape, 0.85 * 35.0, kernel_mu_deg=35.0, limit_early=0.0,
                            resample=RES, n_phi=720)
    got = _check_viable_choice(sel, hs, 2, 1, 0.85 * 35.0)
    assert abs(math.degrees(got.u) - 180.0) < 1e-3
    assert got.info["viability"] == "viable"


def test_direct_pick_when_the_lp_grid_misses_the_kernel_contact() -> None:
    # Table II 2.3 (a = .07, b = 1.1a, mu = 30), non-robust fine kernel: the only viable
    # contact is the end of the database range (305 deg), where every sample of the
    # selector's grid falls in the cell below (not viable): the LP has no piece at all
    shape = Ellipse(0.07, 0.07 * 1.1)
    hand = default_hand(shape, 3)
    theta = np.array([[0.8443763685159013, -2.4087693433884665],
                      [-0.8867213223056754, 0.2617624531663899],
                      [-3.141592653589793, 0.5235987755982988]])
    hs = HandState(theta, np.array([True, True, False]), (0.0, 0.0, 0.2223259375179462))
    sel = ViableGraspSelect(hand, shape, 30.0, limit_early=0.0, resample=RES, n_u=360,
                            N=720, robust=False, min_advance=math.radians(0.25))
    got = _check_viable_choice(sel, hs, 0, 2, 30.0)
    assert got.info["viability"] == "viable_direct"
    assert abs(math.degrees(got.u) - 305.0) < 1e-3


def test_kernel_without_any_choice_is_empty_not_a_crash():
    """A 9 cm circle at mu = 15 has no switch with a force-closure choice: the kernel has no
    edges. The build used to raise ValueError ("need at least one array to concatenate") from
    deep inside (6 runs of the pybullet robustness map); now the kernel is simply empty."""
    import math

    from gaitopt.core.hand import default_hand
    from gaitopt.core.shapes import Ellipse
    from gaitopt.primitives.viability import viability_kernel

    shape = Ellipse(0.09, 0.09)
    k = viability_kernel(default_hand(shape), shape, 15.0, 1, early=math.radians(1.5))
    assert k.stats["edges"] == 0
    assert k.stats["viable"] == 0
    assert k.stats["states"] > 0
