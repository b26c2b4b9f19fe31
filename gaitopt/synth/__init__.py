"""Symbolic GR(1) synthesis on BDDs: realizability, strategies, counterstrategies, cores.

Public API::

    synthesize(spec, backend="cudd") -> SynthesisResult
        .realizable, .strategy (Strategy), .core ([Clause]), .counterstrategy, .seconds, .backend
    Strategy.to_json() / Strategy.from_json(d) / Strategy.step(node_id, env_values) -> node_id
    save_strategy(strategy, path) / load_strategy(path) -> Strategy
    BACKENDS  (registry "BDD backend": cudd, autoref)
"""

from gaitopt.synth.api import SynthesisResult, synthesize
from gaitopt.synth.backend import BACKENDS
from gaitopt.synth.core import format_core, minimal_core
from gaitopt.synth.counter import CounterStrategy
from gaitopt.synth.strategy import Strategy, StrategyNode, load_strategy, save_strategy

__all__ = [
    "BACKENDS",
    "CounterStrategy",
    "Strategy",
    "StrategyNode",
    "SynthesisResult",
    "format_core",
    "load_strategy",
    "minimal_core",
    "save_strategy",
    "synthesize",
]
