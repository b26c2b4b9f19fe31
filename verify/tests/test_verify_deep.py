"""The deep profile: larger M and N, many more examples (``pytest -m deep``, see verify/README).

Run with ``HYPOTHESIS_PROFILE=deep python3 -m pytest -m deep verify/tests``.
"""

from __future__ import annotations

import pytest
from gaitopt_verify import handmade
from gaitopt_verify.checker import check_strategy
from gaitopt_verify.mutation import run_campaign
from gaitopt_verify.oracle import oracle_verdict
from gaitopt_verify.stateful import assumption_breaking_machine, run_machine, strategy_machine

from gaitopt.spec import load
from gaitopt.synth.api import synthesize

pytestmark = pytest.mark.deep

BIG = [("gait_controller", {"M": m}) for m in (4, 5, 6)] + [
    (name, {"M": m, "N": n}) for name in ("gait_planner_1", "gait_planner_2")
    for m in (3, 4) for n in (8, 64, 256)]


def _strategy(name, params):
    spec = load(name, params)
    res = synthesize(spec, counterstrategy=False, core=False)
    assert res.realizable and res.strategy is not None
    return spec, res.strategy.to_json()


@pytest.mark.parametrize("name,params", BIG, ids=[f"{n}-{p}" for n, p in BIG])
def test_large_strategies_check_and_play(name, params):
    spec, strat = _strategy(name, params)
    res = check_strategy(strat, spec)
    assert res.ok, res.counterexample
    assert oracle_verdict(strat, spec) == (True, "ok")
    assert run_machine(strategy_machine(strat, spec), 300, 150, seed=None) is None
    assert run_machine(assumption_breaking_machine(strat, spec), 200, 60, seed=None) is None


@pytest.mark.parametrize("M", [4, 5])
def test_handmade_fixtures_at_more_fingers(M):
    spec = handmade.controller_spec(M)
    strat = handmade.figure3_strategy(M)
    assert check_strategy(strat, spec).ok
    assert run_machine(strategy_machine(strat, spec), 300, 100, seed=None) is None


@pytest.mark.parametrize("params", [None, {"M": 4, "N": 16}])
def test_full_mutation_campaign(params):
    rep = run_campaign(seed=3, per_kind=30, examples=40, steps=60, params=params)
    assert rep["overall"]["false_alarms"] == 0
    assert rep["fraction_caught"] >= 0.95, rep["overall"]["missed"]
