"""The public entry point :func:`synthesize` and its result."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from gaitopt.errors import InputError
from gaitopt.spec.model import Clause, Spec
from gaitopt.synth.backend import make_backend
from gaitopt.synth.core import minimal_core
from gaitopt.synth.counter import CounterStrategy, extract_counterstrategy
from gaitopt.synth.encode import Encoding
from gaitopt.synth.solver import Game, Solution, solve
from gaitopt.synth.strategy import Strategy, extract_strategy


@dataclass
class SynthesisResult:
    """The outcome of :func:`synthesize`.

    ``realizable``; ``strategy`` (explicit minimized Mealy machine, realizable only);
    ``core`` (minimal unrealizable core, clauses with ``label`` and ``loc``) and
    ``counterstrategy`` (explicit environment machine), unrealizable only; ``seconds`` the
    wall-clock time of the call (from the BDD encoding on: the backend's import and manager
    creation are excluded); ``timings`` per phase (``encode``, ``solve``, ``strategy``,
    ``core``, ``counterstrategy``) in wall-clock seconds, and ``cpu_encode``, ``cpu_solve``,
    ``cpu_strategy`` in CPU seconds of this process; ``backend`` the BDD backend name;
    ``game``/``solution`` the symbolic objects (for cross-checks).
    """

    spec: Spec
    realizable: bool
    strategy: Strategy | None
    core: list[Clause] | None
    counterstrategy: CounterStrategy | None
    seconds: float
    backend: str
    timings: dict[str, float] = field(default_factory=dict)
    game: Game | None = field(default=None, repr=False)
    solution: Solution | None = field(default=None, repr=False)

    @property
    def strategy_states(self) -> int | None:
        """Number of strategy nodes (None when unrealizable or not extracted)."""
        return None if self.strategy is None else len(self.strategy)


def synthesize(spec: Spec, backend: str = "cudd", *, strategy: bool = True, core: bool = True,
               counterstrategy: bool = True, reordering: bool = False, recycle: bool = True,
               minimize: bool = True, arith: str = "bits", order: str = "ints_first",
               alternate: bool = True) -> SynthesisResult:
    """Decide realizability of ``spec`` and build the explicit artefacts.

    ``backend``: ``"cudd"`` (default) or ``"autoref"``; ``strategy``/``core``/
    ``counterstrategy`` switch the extraction steps; ``reordering`` turns BDD dynamic
    reordering on; ``recycle`` fixpoint recycling; ``minimize`` state merging; ``arith`` the
    integer encoding and ``order`` the static variable order
    (:meth:`gaitopt.synth.encode.Encoding.build`); ``alternate`` the rings without renaming
    (:func:`gaitopt.synth.solver.solve`). Raises
    :class:`~gaitopt.errors.InputError` for a bad spec, an unknown backend, encoding or order.
    """
    if not isinstance(spec, Spec):
        raise InputError("spec", type(spec).__name__, "expected a gaitopt.spec.model.Spec",
                         "synthesize")
    # the backend's module import and manager set-up are not synthesis time
    be = make_backend(backend, "synthesize(backend=...)")
    t0 = time.perf_counter()
    c0 = time.process_time()
    timings: dict[str, float] = {}
    enc = Encoding.build(spec, be, reordering=reordering, arith=arith, order=order)
    t1 = time.perf_counter()
    c1 = time.process_time()
    timings["encode"] = t1 - t0
    timings["cpu_encode"] = c1 - c0
    game = Game.from_encoding(enc)
    # early termination only when no counterstrategy needs the exact winning region
    sol = solve(game, early_stop=not counterstrategy, recycle=recycle, alternate=alternate)
    if not sol.realizable and counterstrategy and sol.early:
        sol = solve(game, early_stop=False, recycle=recycle, alternate=alternate)
    t2 = time.perf_counter()
    c2 = time.process_time()
    timings["solve"] = t2 - t1
    timings["cpu_solve"] = c2 - c1
    strat = cs = None
    cr = None
    if sol.realizable:
        if strategy:
            strat = extract_strategy(game, sol, minimize=minimize)
        timings["strategy"] = time.perf_counter() - t2
        timings["cpu_strategy"] = time.process_time() - c2
    else:
        if counterstrategy:
            cs = extract_counterstrategy(game, sol.Z, minimize=minimize)
            timings["counterstrategy"] = time.perf_counter() - t2
        if core:
            t3 = time.perf_counter()
            cr = minimal_core(enc)
            timings["core"] = time.perf_counter() - t3
    return SynthesisResult(spec, sol.realizable, strat, cr, cs, time.perf_counter() - t0,
                           backend, timings, game, sol)
