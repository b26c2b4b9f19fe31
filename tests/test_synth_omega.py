"""gaitopt's BDD GR(1) solver against omega 0.4.0 (an independent implementation).

Same verdict, same winning initial states and the same whole winning region (compared as
explicit sets of valuations, no BDD shared) on every shipped spec and on hypothesis-generated
small specs with boolean and integer variables (integer ranges that are not powers of two, so
that out-of-domain bit patterns matter). The default run checks 250 generated specs (cudd) to
keep the default suite short; the slow run (``-m slow``) checks 1000 more with cudd and 3000
with the autoref backend.
"""

from __future__ import annotations

import pytest
from gaitopt_verify.checker import check_strategy
from hypothesis import HealthCheck, given, settings
from test_synth_helpers import small_specs

from gaitopt.spec import load, spec_names
from gaitopt.spec.model import (
    Spec,
)
from gaitopt.synth import synthesize
from gaitopt.synth.omega_oracle import gaitopt_states, omega_solve


def _compare(spec: Spec, backend: str = "cudd") -> bool:
    res = synthesize(spec, backend=backend, strategy=False, core=False, counterstrategy=True)
    om = omega_solve(spec, winning_region=True)
    assert res.realizable == om.realizable, spec
    game, W = res.game, res.solution.Z
    assert gaitopt_states(game, game.winning_init(W)) == om.win_init
    assert gaitopt_states(game, W) == om.winning
    if not res.realizable:
        # the environment's fixpoint is exactly the complement of the system's
        assert res.counterstrategy is not None and res.counterstrategy.complete
    return res.realizable


@pytest.mark.parametrize("name", spec_names())
def test_shipped_specs_match_omega(name: str) -> None:
    """Every shipped spec (paper specs and specs/variants): omega agrees; strategies check."""
    spec = load(name)
    if _compare(spec):
        res = synthesize(spec, core=False, counterstrategy=False)
        assert check_strategy(res.strategy.to_json(), spec).ok


def test_planner2_n16_and_m4_match_omega() -> None:
    assert _compare(load("gait_planner_2", {"N": 16}))
    assert _compare(load("gait_planner_1", {"M": 4}))


def test_planner2_n64_verdict_and_initial_states_match_omega() -> None:
    # omega's parser needs a raised recursion limit at N = 64 (omega_solve raises it)
    spec = load("gait_planner_2", {"N": 64})
    res = synthesize(spec, strategy=False, core=False, counterstrategy=False)
    om = omega_solve(spec)
    assert res.realizable and om.realizable
    assert gaitopt_states(res.game, res.game.winning_init(res.solution.Z)) == om.win_init


# ---------------------------------------------------------------------------- generated specs


@settings(max_examples=250, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                 HealthCheck.data_too_large])
@given(small_specs())
def test_generated_specs_match_omega(spec: Spec) -> None:
    _compare(spec)


@pytest.mark.slow
@settings(max_examples=1000, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                 HealthCheck.data_too_large])
@given(small_specs())
def test_generated_specs_match_omega_bulk(spec: Spec) -> None:
    _compare(spec)


@pytest.mark.slow
@settings(max_examples=3000, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                 HealthCheck.data_too_large])
@given(small_specs())
def test_generated_specs_match_omega_deep(spec: Spec) -> None:
    _compare(spec, backend="autoref")


@settings(max_examples=100, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                 HealthCheck.data_too_large])
@given(small_specs())
def test_generated_specs_both_backends_agree(spec: Spec) -> None:
    a = synthesize(spec, backend="cudd", core=False, counterstrategy=False)
    b = synthesize(spec, backend="autoref", core=False, counterstrategy=False)
    assert a.realizable == b.realizable
    assert gaitopt_states(a.game, a.solution.Z) == gaitopt_states(b.game, b.solution.Z)
    assert a.strategy_states == b.strategy_states
