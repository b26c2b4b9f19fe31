"""Mutation testing: the harness catches spec-breaking mutants; equivalent ones are recognized."""

from __future__ import annotations

import copy
import json
import random

from gaitopt_verify import handmade
from gaitopt_verify.mutation import (
    Mutant,
    delete_mutants,
    flip_mutants,
    main,
    redirect_mutants,
    score_mutants,
    spec_mutants,
)

from gaitopt.spec import load


def _handmade_mutants(seed: int = 1) -> list[Mutant]:
    rng = random.Random(seed)
    out: list[Mutant] = []
    for spec, strat in [(handmade.controller_spec(3), handmade.figure3_strategy(3)),
                        (handmade.planner_spec(1), handmade.planner_strategy(1)),
                        (handmade.planner_spec(2), handmade.planner_strategy(2))]:
        out += redirect_mutants(strat, spec, rng, 10)
        out += flip_mutants(strat, spec, rng, 10)
        out += delete_mutants(strat, spec, rng, 4)
    return out


def test_strategy_mutants_are_caught():
    scores = score_mutants(_handmade_mutants(), examples=6, steps=25)
    assert set(scores) == {"redirect", "flip", "delete"}
    for kind, sc in scores.items():
        assert sc.breaking > 0, kind
        assert sc.false_alarms == 0, kind
        assert sc.caught_checker == sc.breaking, (kind, sc.missed)
        assert sc.fraction >= 0.95
    # every deleted successor leaves an allowed move unanswered: never equivalent
    assert scores["delete"].equivalent == 0


def test_equivalent_mutant_is_not_counted_as_missed():
    """A redirect to an exact clone of the target (same state, same successors) changes
    nothing observable: the oracle accepts it, so it is equivalent, not a miss."""
    spec = handmade.controller_spec(3)
    strat = handmade.figure3_strategy(3)
    mut = copy.deepcopy(strat)
    clone = copy.deepcopy(mut["nodes"][1])
    clone["id"] = len(mut["nodes"])
    mut["nodes"].append(clone)
    src = next(n for n in mut["nodes"] if 1 in n["succ"])
    src["succ"] = [clone["id"] if m == 1 else m for m in src["succ"]]
    sc = score_mutants([Mutant("redirect", "to a clone", mut, spec)])["redirect"]
    assert (sc.total, sc.equivalent, sc.breaking, sc.false_alarms) == (1, 1, 0, 0)


def test_spec_mutants_through_the_synthesizer():
    spec = load("gait_controller", {"M": 3})
    from gaitopt.synth.api import synthesize

    res = synthesize(spec, counterstrategy=False, core=False)
    assert res.strategy is not None
    strat = res.strategy.to_json()
    muts = list(spec_mutants(strat, spec, random.Random(0), 50))
    kinds = {m.kind for m in muts}
    assert {"drop", "assume"} <= kinds
    scores = score_mutants(muts, examples=10, steps=30)
    for kind, sc in scores.items():
        assert sc.false_alarms == 0, kind
        assert sc.caught == sc.breaking, (kind, sc.missed)
    # dropping an assumption asks more of the same strategy: A3 dropped lets every finger be
    # limited at once, which the strategy never answers
    assume = scores["assume"]
    assert assume.breaking >= 1


def test_mutation_command_prints_the_figure(capsys):
    rc = main(["--spec", "gait_controller", "--per-kind", "4", "--examples", "5", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["fraction_caught"] >= 0.95
    assert out["overall"]["breaking"] > 0
    assert set(out["by_spec"]) == {"gait_controller"}
    rc = main(["--spec", "gait_controller", "--set", "M=x"])
    assert rc == 2
    assert "--set" in capsys.readouterr().err
