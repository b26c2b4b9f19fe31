"""Planning with a friction margin (:class:`gaitopt.sim.prims.MarginPrimitives`,
``RunConfig.plan_margin_deg``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gaitopt.core.hands import make_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError
from gaitopt.primitives.state import GraspChoice, GraspFailure
from gaitopt.sim.api import PLAN_MARGIN_DEG, RunConfig
from gaitopt.sim.prims import LibraryPrimitives, MarginPrimitives, make_primitives

SHAPE = Ellipse(0.06, 0.078)


class _Fake:
    """A stand-in primitive set whose Grasp Select returns what it is given."""

    def __init__(self, answer: GraspChoice | GraspFailure) -> None:
        self.answer = answer
        self.calls = 0
        self.name = "ours"

    def grasp_select(self, hs, stay, aux, release, direction, min_rotation=None):
        self.calls += 1
        return self.answer


def _choice() -> GraspChoice:
    return GraspChoice(aux=2, stay=0, release=1, u=1.0, point=np.zeros(2), elbow=1,
                       theta_target=np.zeros(2), predicted_rotation=0.1)


@pytest.mark.parametrize("reason", ["none_reachable", "no_fc_target", "not_viable",
                                    "short_rotation"])
def test_margin_falls_back_to_true_mu_when_nothing_has_the_margin(reason):
    primary = _Fake(GraspFailure(reason, "x", 0, 2))
    fallback = _Fake(_choice())
    built = []
    m = MarginPrimitives(primary, lambda: built.append(1) or fallback, 5.0)  # type: ignore[arg-type]
    got = m.grasp_select(None, 0, 2, 1, 1)
    assert isinstance(got, GraspChoice) and m.fallbacks == 1 and built == [1]


def test_margin_keeps_the_margin_choice_and_builds_no_fallback():
    primary = _Fake(_choice())
    built = []
    m = MarginPrimitives(primary, lambda: built.append(1), 5.0)  # type: ignore[arg-type]
    assert isinstance(m.grasp_select(None, 0, 2, 1, 1), GraspChoice)
    assert built == [] and m.fallbacks == 0


def test_margin_other_failures_are_not_retried():
    primary = _Fake(GraspFailure("stay_limited", "x", 0, 2))
    fallback = _Fake(_choice())
    m = MarginPrimitives(primary, lambda: fallback, 5.0)  # type: ignore[arg-type]
    got = m.grasp_select(None, 0, 2, 1, 1)
    assert isinstance(got, GraspFailure) and got.reason == "stay_limited"
    assert fallback.calls == 0


def test_make_primitives_plans_at_mu_minus_margin():
    hand = make_hand("default", SHAPE, 3, 45.0, "hand")
    m = make_primitives("ours", hand, SHAPE, 45.0, limit_early_deg=1.5, plan_margin_deg=5.0)
    assert isinstance(m, MarginPrimitives)
    assert isinstance(m.primary, LibraryPrimitives) and m.primary.mu_deg == pytest.approx(40.0)
    assert m.fallback.mu_deg == pytest.approx(45.0)
    plain = make_primitives("ours", hand, SHAPE, 45.0, limit_early_deg=1.5)
    assert isinstance(plain, LibraryPrimitives) and plain.mu_deg == 45.0


@pytest.mark.parametrize("bad", [-1.0, 45.0, math.nan, math.inf])
def test_bad_margin_is_named(bad):
    hand = make_hand("default", SHAPE, 3, 45.0, "hand")
    with pytest.raises(InputError, match="plan_margin_deg"):
        make_primitives("ours", hand, SHAPE, 45.0, plan_margin_deg=bad)
    with pytest.raises(InputError, match="plan_margin_deg"):
        RunConfig(plan_margin_deg=bad).validate()


def test_plant_defaults():
    assert PLAN_MARGIN_DEG == {"kinematic": 0.0, "pybullet": 5.0}



def test_an_explicit_margin_is_used_as_given_and_the_default_is_capped_at_half_mu(monkeypatch):
    """An explicit margin is used as given (30 deg at mu 45 runs at 30, not clamped to mu/2);
    only the plant's default is capped (low-friction cells keep a cone)."""
    from gaitopt.sim import api

    assert api.plan_margin_used(RunConfig(plan_margin_deg=30.0)) == 30.0
    assert api.plan_margin_used(RunConfig(plan_margin_deg=30.0, primitives="paper")) == 0.0
    assert api.plan_margin_used(RunConfig(plant="pybullet", mu_deg=45.0)) == 5.0
    assert api.plan_margin_used(RunConfig(plant="pybullet", mu_deg=8.0)) == 4.0
    assert api.plan_margin_used(RunConfig(plant="kinematic")) == 0.0
    # and the run records what it used (the paper's primitives: no kernel, a quick run)
    rec = api.run(RunConfig(plant="kinematic", rotation_deg=2.0, frames=False,
                            primitives="paper", plan_margin_deg=30.0))
    assert rec.config["plan_margin_used_deg"] == 0.0 and rec.config["plan_margin_deg"] == 30.0
