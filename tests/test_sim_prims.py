"""The executor's binding of the primitives (friction-margin cascade of Grasp Select), the
start grasp's first-switch lookahead, and limits measured on contact-corrected angles."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
import pytest

from gaitopt.core import se2
from gaitopt.core.fc import is_force_closure
from gaitopt.core.hand import default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError
from gaitopt.primitives.state import GraspChoice, GraspFailure, HandState
from gaitopt.sim import prims as P
from gaitopt.sim import setup as S
from gaitopt.sim.api import RunConfig

SHAPE = Ellipse(0.06, 0.078)  # Table II row 1
HAND = default_hand(SHAPE)
MU = 45.0


def _row1_state(phi_deg: float, u0: float = 1.182, u1: float = 3.706,
                free_branch: bool = False) -> HandState:
    """Fingers 0 and 1 on body points ``u0``, ``u1`` (rad; default: the start grasp of row 1,
    on its elbow branches; ``free_branch``: on a branch without a limit), finger 2 parked;
    object at angle ``phi_deg``."""
    pose = np.array([0.0, 0.0, math.radians(phi_deg)])
    theta = np.array([[1.485, -1.813], [-0.957, 0.973], [-np.pi, 0.5236]])
    for i, u in ((0, u0), (1, u1)):
        x = se2.transform(se2.g(*pose), SHAPE.point(u))
        branches = (-1, 1) if free_branch else (1 if theta[i][1] >= 0 else -1,)
        for elbow in branches:
            got = HAND.ik(x, i, elbow)
            if got is not None and not (free_branch and (HAND.ws_limit(got) or
                                                         HAND.collision_detect(got, i, SHAPE,
                                                                               pose))):
                theta[i] = got
                break
        else:
            raise AssertionError(f"finger {i} cannot hold u = {u}")
    return HandState(theta, np.array([True, True, False]), pose)


class _Stub:
    """A Grasp Select that finds a target only at friction angles >= ``works_from``."""

    calls: ClassVar[list[float]] = []

    def __init__(self, works_from: float, reason: str = "none_reachable") -> None:
        self.works_from, self.reason = works_from, reason

    def __call__(self, hand, shape, mu_deg):  # type: ignore[no-untyped-def]
        outer = self

        class Sel:
            def select(self, hs, stay, aux, direction):  # type: ignore[no-untyped-def]
                _Stub.calls.append(mu_deg)
                if mu_deg + 1e-9 >= outer.works_from:
                    return GraspChoice(aux, stay, 1, 0.5, np.zeros(2), 1, np.zeros(2), 0.1)
                return GraspFailure(outer.reason, f"stub at mu {mu_deg}", stay, aux)

        return Sel()


@pytest.mark.parametrize("works_from, expect", [(30.0, [31.5]), (35.0, [31.5, 38.25]),
                                                (45.0, [31.5, 38.25, 45.0])])
def test_grasp_select_tries_the_friction_margins_in_order(works_from, expect):
    # the plain cascade (ours_myopic); the viable one is tested in test_prim_viable.py
    prims = P.make_primitives("ours", HAND, SHAPE, MU, "ours_myopic")
    prims._gs_factory = _Stub(works_from)  # type: ignore[attr-defined]
    prims._gs_by_margin = {}  # type: ignore[attr-defined]
    _Stub.calls = []
    got = prims.grasp_select(_row1_state(4.8), 0, 2, 1, 1)
    assert isinstance(got, GraspChoice)
    assert _Stub.calls == pytest.approx(expect)


def test_grasp_select_cascade_reports_the_true_mu_failure_and_stops_on_other_reasons():
    prims = P.make_primitives("ours", HAND, SHAPE, MU, "ours_myopic")
    prims._gs_factory = _Stub(90.0)  # type: ignore[attr-defined]
    prims._gs_by_margin = {}  # type: ignore[attr-defined]
    _Stub.calls = []
    got = prims.grasp_select(_row1_state(4.8), 0, 2, 1, 1)
    assert isinstance(got, GraspFailure) and "mu 45" in got.detail
    # a failure a smaller cone cannot cure (the stay finger is limited) is returned at once
    prims._gs_factory = _Stub(90.0, reason="stay_limited")  # type: ignore[attr-defined]
    prims._gs_by_margin = {}  # type: ignore[attr-defined]
    _Stub.calls = []
    got = prims.grasp_select(_row1_state(4.8), 0, 2, 1, 1)
    assert isinstance(got, GraspFailure) and got.reason == "stay_limited"
    assert _Stub.calls == pytest.approx([31.5])


def test_real_grasp_select_with_margin_returns_a_grasp_inside_the_smaller_cone():
    # wherever the 0.7 mu selector finds a target, the cascade returns it, and it is force
    # closure with that margin (Proposition 1 at 31.5 deg), not only at mu
    prims = P.make_primitives("ours", HAND, SHAPE, MU, "ours_myopic")
    found = 0
    for phi, u0, u1, margin_target in ((4.8, 1.182, 3.706, False), (8.0, 1.182, 3.706, False),
                                       (0.0, math.radians(110), math.radians(200), True)):
        hs = _row1_state(phi, u0, u1, free_branch=margin_target)
        direct = prims._selector(P.FC_MARGINS[0]).select(hs, 0, 2, 1)  # type: ignore[attr-defined]
        got = prims.grasp_select(hs, 0, 2, 1, 1)
        assert isinstance(got, GraspChoice)
        u_stay = float(SHAPE.param_of(se2.transform(se2.g_inv(se2.g(*hs.pose)),
                                                    HAND.fk(hs.theta[0], 0))))
        assert isinstance(direct, GraspChoice) == margin_target
        if isinstance(direct, GraspChoice):
            found += 1
            assert got.u == pytest.approx(direct.u)
            assert is_force_closure(u_stay, got.u, SHAPE, P.FC_MARGINS[0] * MU)
        else:
            # row 1 at the first switch: only targets at the edge of the cone are reachable
            # (the case that slips in pybullet); the fallback is FC at mu itself
            assert is_force_closure(u_stay, got.u, SHAPE, MU)
    assert found == 1


def test_first_switch_lookahead_takes_the_best_start_grasp_it_accepts():
    base = S.initial_configuration(HAND, SHAPE, MU, [0, 1], 1)
    none = S.initial_configuration(HAND, SHAPE, MU, [0, 1], 1,
                                   first_switch=lambda hs, stay, aux: False)
    np.testing.assert_allclose(none, base)  # nothing accepted: the best score, as without
    seen: list[np.ndarray] = []

    def second(hs, stay, aux):  # type: ignore[no-untyped-def]
        assert stay in (0, 1) and aux == 2 and hs.p.tolist() == [True, True, False]
        seen.append(np.asarray(hs.theta).copy())
        return len(seen) == 2

    picked = S.initial_configuration(HAND, SHAPE, MU, [0, 1], 1, first_switch=second)
    assert len(seen) == 2
    assert not np.allclose(picked[:2], base[:2])
    # the picked start is force closure (at the start margin) like the best one
    us = [float(SHAPE.param_of(HAND.fk(picked[i], i))) for i in (0, 1)]
    assert is_force_closure(us[0], us[1], SHAPE, S.FC_MARGINS[0] * MU)


def test_limit_early_deg_is_validated():
    with pytest.raises(InputError, match="limit_early_deg"):
        RunConfig(limit_early_deg=-1.0).validate()
    RunConfig(limit_early_deg=0.0).validate()


def test_viable_kernel_models_the_runs_early_limit_and_options():
    shape = Ellipse(0.065, 0.065 * 1.25)
    hand = default_hand(shape, 3)
    dflt = P.make_primitives("ours", hand, shape, 35.0)
    run0 = P.make_primitives("ours", hand, shape, 35.0, limit_early_deg=0.0,
                             viable_options=P.VIABLE_FINE)
    from gaitopt.sim.api import LIMIT_EARLY_DEG

    s_d, s_0 = dflt._selector(1.0), run0._selector(1.0)
    assert s_d.early == pytest.approx(math.radians(max(LIMIT_EARLY_DEG.values())))
    assert s_0.early == 0.0
    assert (s_0.n_u, s_0.N, s_0.db.N) == (360, 360, 360)
    assert (s_d.n_u, s_d.N) == (180, 180)
    # a small early declaration picks the fine grid unless options are given
    auto = P.make_primitives("ours", hand, shape, 35.0, limit_early_deg=0.5)._selector(1.0)
    assert (auto.n_u, auto.N, auto.early) == (360, 360, pytest.approx(math.radians(0.5)))
    plain = P.make_primitives("ours", hand, shape, 35.0, limit_early_deg=0.0,
                              viable_options={})._selector(1.0)
    assert (plain.n_u, plain.N, plain.early) == (180, 180, 0.0)
    with pytest.raises(InputError, match="limit_early_deg"):
        P.make_primitives("ours", hand, shape, 35.0, limit_early_deg=-1.0)


def test_a_start_grasp_with_tied_limits_needs_a_first_switch_for_either_limit():
    """Where the two fingers' rotations until a limit are within ``tie``, a physical plant may
    limit either one first: the lookahead asks the check for both stay fingers, and a start
    grasp is taken only when both pass; without a tie only the predicted stay is asked."""
    asked: list[tuple[int, int]] = []

    def spy(hs: HandState, stay: int, aux: int) -> bool:
        asked.append((stay, aux))
        return True

    S.initial_configuration(HAND, SHAPE, MU, [0, 1], 1, first_switch=spy)
    assert len(asked) == 1
    asked.clear()
    S.initial_configuration(HAND, SHAPE, MU, [0, 1], 1, first_switch=spy, tie=math.pi)
    assert sorted(asked) == [(0, 2), (1, 2)]
    # a check that refuses stay finger 1: with the tie no candidate passes (each is asked for
    # both stays), so the lookahead walks through all of its candidates
    asked.clear()

    def refuse_1(hs: HandState, stay: int, aux: int) -> bool:
        asked.append((stay, aux))
        return stay != 1

    S.initial_configuration(HAND, SHAPE, MU, [0, 1], 1, first_switch=refuse_1, tie=math.pi)
    assert (1, 2) in asked and len(asked) > 2 * S.LOOKAHEAD - 2
