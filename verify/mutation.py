"""Mutation testing of the harness: can the checker and the stateful machines fail?

Mutants (all seeded, so a run is reproducible):

* **strategy mutants** of a synthesized strategy: ``redirect`` (one successor edge sent to
  another node carrying the same environment valuation, so the move stays answered and only
  safety or liveness can tell), ``flip`` (one system output of one node flipped; integers
  shifted by one within their range), ``delete`` (one successor removed);
* **spec mutants**: ``drop``/``weaken`` a system clause (drop it, or drop one conjunct of it),
  synthesize a strategy for the weaker spec with :func:`gaitopt.synth.api.synthesize` and check
  that strategy against the *original* spec; ``assume`` drops an environment clause and checks
  the original strategy against the spec with the weaker assumption (the strategy is now asked
  to answer more moves).

Each mutant gets a ground-truth verdict from :func:`gaitopt_verify.oracle.oracle_verdict`, an
independent algorithm (Emerson-Lei fixpoint instead of SCCs, its own enumeration): a mutant the
oracle accepts is **equivalent** (it still satisfies the spec: e.g. a redirect to a node with
the same future) and is not counted; the others are **spec-breaking**. A spec-breaking mutant
is *caught* by the checker when :func:`check_strategy` rejects it, and by the stateful machine
when :func:`gaitopt_verify.stateful.run_machine` finds a violation in its seeded budget. A
checker rejection of an equivalent mutant is a *false alarm* (counted separately; should be 0).

The figure printed is caught-by-the-harness (checker or machine) / spec-breaking, with the
machine's own rate beside it (a random environment may miss a bug deep in the graph; the
checker is exhaustive).

``python -m gaitopt_verify.mutation [--json] [--seed S] [--per-kind K] [--examples E]
[--steps T] [--spec NAME ...] [--set K=V ...]``; exit 0 when the figure is at least 95%, 1
below, 2 for bad input.
"""

from __future__ import annotations

import argparse
import copy
import json
import random
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from gaitopt.errors import GaitoptError, InputError
from gaitopt.spec.cliargs import add_set_argument, parse_set_args
from gaitopt.spec.model import And, Clause, Implies, Spec, conj

from .checker import check_strategy, load_strategy
from .oracle import oracle_verdict
from .stateful import run_machine, strategy_machine

__all__ = [
    "Mutant",
    "Score",
    "delete_mutants",
    "flip_mutants",
    "main",
    "redirect_mutants",
    "run_campaign",
    "score_mutants",
    "spec_mutants",
]


@dataclass
class Mutant:
    """A mutated strategy to check against ``spec``: ``kind``, a ``name`` saying what changed."""

    kind: str
    name: str
    strategy: dict[str, Any]
    spec: Spec


@dataclass
class Score:
    """Counts for one kind of mutant (see the module docstring for the definitions)."""

    total: int = 0
    equivalent: int = 0
    breaking: int = 0
    caught_checker: int = 0
    caught_machine: int = 0
    caught: int = 0
    false_alarms: int = 0
    missed: list[str] = field(default_factory=list)

    def add(self, other: Score) -> None:
        """Accumulate ``other`` into this score."""
        for k in ("total", "equivalent", "breaking", "caught_checker", "caught_machine",
                  "caught", "false_alarms"):
            setattr(self, k, getattr(self, k) + getattr(other, k))
        self.missed.extend(other.missed)

    @property
    def fraction(self) -> float:
        """Caught / spec-breaking (1.0 when nothing breaks the spec)."""
        return self.caught / self.breaking if self.breaking else 1.0


# ----------------------------------------------------------------------------- strategy mutants


def _index(strategy: dict[str, Any]) -> dict[Any, dict[str, Any]]:
    return {n["id"]: n for n in strategy["nodes"]}


def redirect_mutants(strategy: dict[str, Any], spec: Spec, rng: random.Random,
                     limit: int) -> Iterator[Mutant]:
    """Up to ``limit`` mutants, each with one successor edge redirected to another node that
    carries the same environment valuation (a random node when there is none)."""
    env = [v.name for v in spec.env_vars]
    nodes = strategy["nodes"]
    by_env: dict[tuple[Any, ...], list[Any]] = {}
    for n in nodes:
        by_env.setdefault(tuple(n["state"][k] for k in env), []).append(n["id"])
    index = _index(strategy)
    edges = [(n["id"], k) for n in nodes for k in range(len(n["succ"]))]
    rng.shuffle(edges)
    for nid, k in edges[:limit]:
        old = index[nid]["succ"][k]
        same = [m for m in by_env[tuple(index[old]["state"][v] for v in env)] if m != old]
        new = rng.choice(same) if same else rng.choice([n["id"] for n in nodes if n["id"] != old])
        mut = copy.deepcopy(strategy)
        _index(mut)[nid]["succ"][k] = new
        yield Mutant("redirect", f"node {nid}: succ {old} -> {new}", mut, spec)


def flip_mutants(strategy: dict[str, Any], spec: Spec, rng: random.Random,
                 limit: int) -> Iterator[Mutant]:
    """Up to ``limit`` mutants, each with one system output of one node flipped (booleans
    negated; integers moved by +1 or -1, staying in range)."""
    sites = [(n["id"], v) for n in strategy["nodes"] for v in spec.sys_vars]
    rng.shuffle(sites)
    for nid, var in sites[:limit]:
        mut = copy.deepcopy(strategy)
        st = _index(mut)[nid]["state"]
        if var.kind == "bool":
            st[var.name] = not st[var.name]
        else:
            step = rng.choice([-1, 1])
            val = st[var.name] + step
            st[var.name] = val if var.lo <= val <= var.hi else st[var.name] - step
        yield Mutant("flip", f"node {nid}: {var.name} -> {st[var.name]}", mut, spec)


def delete_mutants(strategy: dict[str, Any], spec: Spec, rng: random.Random,
                   limit: int) -> Iterator[Mutant]:
    """Up to ``limit`` mutants, each with one successor removed from one node."""
    edges = [(n["id"], k) for n in strategy["nodes"] for k in range(len(n["succ"]))]
    rng.shuffle(edges)
    for nid, k in edges[:limit]:
        mut = copy.deepcopy(strategy)
        node = _index(mut)[nid]
        gone = node["succ"].pop(k)
        yield Mutant("delete", f"node {nid}: succ {gone} removed", mut, spec)


# ----------------------------------------------------------------------------- spec mutants


def _weakenings(clause: Clause) -> Iterator[tuple[str, Clause]]:
    """One-conjunct-dropped versions of ``clause`` (top level, or right of an implication)."""
    f = clause.formula
    if isinstance(f, And) and len(f.args) > 1:
        for k in range(len(f.args)):
            yield f"conjunct {k}", replace(clause, formula=conj(f.args[:k] + f.args[k + 1:]))
    elif isinstance(f, Implies) and isinstance(f.right, And) and len(f.right.args) > 1:
        r = f.right.args
        for k in range(len(r)):
            yield f"consequent conjunct {k}", replace(
                clause, formula=Implies(f.left, conj(r[:k] + r[k + 1:])))


def spec_mutants(strategy: dict[str, Any], spec: Spec, rng: random.Random,
                 limit: int) -> Iterator[Mutant]:
    """Spec mutants (see the module docstring): ``drop``/``weaken`` of system clauses, through
    the synthesizer, and ``assume`` (an environment clause dropped), checked on ``strategy``."""
    from gaitopt.synth.api import synthesize  # the synthesizer is the thing under test here

    weaker: list[tuple[str, str, Spec]] = []
    for c in spec.clauses:
        if c.kind.startswith("sys"):
            weaker.append(("drop", f"{c.label} dropped", spec.without([c.label])))
            for what, w in _weakenings(c):
                weaker.append(("weaken", f"{c.label} {what} dropped", spec.with_clauses(
                    [w if d is c else d for d in spec.clauses])))
    rng.shuffle(weaker)
    for kind, name, mspec in weaker[:limit]:
        res = synthesize(mspec, counterstrategy=False, core=False)
        if not res.realizable or res.strategy is None:
            raise GaitoptError(f"weakening a realizable spec made it unrealizable: {name}")
        yield Mutant(kind, name, res.strategy.to_json(), spec)
    envs = [c for c in spec.clauses if c.kind.startswith("env")]
    for c in envs[:limit]:
        yield Mutant("assume", f"{c.label} dropped", strategy, spec.without([c.label]))


# ----------------------------------------------------------------------------- scoring


def score_mutants(mutants: Sequence[Mutant] | Iterator[Mutant], examples: int = 25,
                  steps: int = 40, seed: int = 0,
                  on_mutant: Callable[[Mutant], None] | None = None) -> dict[str, Score]:
    """Run every mutant through the oracle, the checker and the stateful machine;
    ``on_mutant(m)`` is called before each (a progress display)."""
    scores: dict[str, Score] = {}
    for m in mutants:
        if on_mutant is not None:
            on_mutant(m)
        sc = scores.setdefault(m.kind, Score())
        sc.total += 1
        truth, _why = oracle_verdict(m.strategy, m.spec)
        rejected = not check_strategy(m.strategy, m.spec).ok
        if truth:
            sc.equivalent += 1
            sc.false_alarms += rejected
            continue
        sc.breaking += 1
        found = run_machine(strategy_machine(m.strategy, m.spec), examples, steps,
                            seed) is not None
        sc.caught_checker += rejected
        sc.caught_machine += found
        sc.caught += rejected or found
        if not (rejected or found):
            sc.missed.append(f"{m.spec.name}: {m.kind} {m.name}")
    return scores


PAPER_SPECS = ("gait_controller", "gait_planner_1", "gait_planner_2")


class _Progress:
    """Progress lines for a long campaign: one per spec and mutant kind scored, and one at most
    every ``every_s`` seconds in between (a spec's weakenings are each synthesized)."""

    def __init__(self, write: Callable[[str], None] | None, every_s: float = 5.0) -> None:
        self.write = write
        self.every_s = every_s
        self.t0 = self.last = time.perf_counter()
        self.count = 0

    def mutant(self, m: Mutant) -> None:
        self.count += 1
        now = time.perf_counter()
        if self.write is not None and now - self.last >= self.every_s:
            self.last = now
            self.write(f"  {m.spec.name}: {self.count} mutants scored, now {m.kind} "
                       f"({now - self.t0:.0f} s)")

    def done(self, spec: str, kind: str, sc: Score) -> None:
        self.last = now = time.perf_counter()
        if self.write is not None:
            self.write(f"  {spec}: {kind}: {sc.total} mutants, {sc.breaking} spec-breaking, "
                       f"{sc.caught} caught ({now - self.t0:.0f} s)")


def run_campaign(seed: int = 0, per_kind: int = 30, examples: int = 25, steps: int = 40,
                 specs: Sequence[str] = PAPER_SPECS,
                 params: dict[str, int] | None = None,
                 progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Mutate the synthesized strategies of ``specs`` (``gaitopt.spec.load`` names, at
    ``params``, default M = 3, N = 8) and score every mutant. Returns the JSON report.
    ``progress(line)`` receives a line per spec and mutant kind scored (and one every few
    seconds in between)."""
    from gaitopt.spec import load
    from gaitopt.synth.api import synthesize

    if per_kind < 1:
        raise InputError("per_kind", per_kind, "needs at least 1", "run_campaign")
    t0 = time.perf_counter()
    rng = random.Random(seed)
    total: dict[str, Score] = {}
    per_spec: dict[str, dict[str, Any]] = {}
    show = _Progress(progress)
    for name in specs:
        spec = load(name, params)
        res = synthesize(spec, counterstrategy=False, core=False)
        if not res.realizable or res.strategy is None:
            raise GaitoptError(f"{name} is not realizable; nothing to mutate")
        strat = res.strategy.to_json()
        load_strategy(strat, spec)  # well-formed before mutating
        gens = [redirect_mutants(strat, spec, rng, per_kind), flip_mutants(strat, spec, rng,
                per_kind), delete_mutants(strat, spec, rng, per_kind // 3 or 1),
                spec_mutants(strat, spec, rng, per_kind)]
        scores: dict[str, Score] = {}
        for g in gens:
            for kind, sc in score_mutants(g, examples, steps, seed, show.mutant).items():
                scores.setdefault(kind, Score()).add(sc)
                show.done(name, kind, sc)
        for kind, sc in scores.items():
            total.setdefault(kind, Score()).add(sc)
        per_spec[name] = {k: _score_json(v) for k, v in scores.items()}
    overall = Score()
    for sc in total.values():
        overall.add(sc)
    return {
        "fraction_caught": overall.fraction,
        "fraction_caught_by_machine": (overall.caught_machine / overall.breaking
                                       if overall.breaking else 1.0),
        "overall": _score_json(overall),
        "by_kind": {k: _score_json(v) for k, v in total.items()},
        "by_spec": per_spec,
        "seed": seed, "per_kind": per_kind, "examples": examples, "steps": steps,
        "params": params or {}, "seconds": round(time.perf_counter() - t0, 2),
    }


def _score_json(sc: Score) -> dict[str, Any]:
    d = asdict(sc)
    d["fraction"] = sc.fraction
    return d


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m gaitopt_verify.mutation``."""
    ap = argparse.ArgumentParser(prog="python -m gaitopt_verify.mutation",
                                 description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--json", action="store_true", help="print the full JSON report")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--per-kind", type=int, default=30, help="mutants per kind and spec")
    ap.add_argument("--examples", type=int, default=25, help="stateful examples per mutant")
    ap.add_argument("--steps", type=int, default=40, help="stateful steps per example")
    ap.add_argument("--spec", action="append", default=[], metavar="NAME",
                    help=f"spec to mutate (repeatable; default {', '.join(PAPER_SPECS)})")
    add_set_argument(ap)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m gaitopt_verify.mutation``: print the mutation figure (exit 1 below 95%)."""
    args = build_parser().parse_args(argv)
    try:
        params = parse_set_args(args.set)
        rep = run_campaign(args.seed, args.per_kind, args.examples, args.steps,
                           specs=args.spec or PAPER_SPECS, params=params or None,
                           progress=lambda line: print(line, file=sys.stderr, flush=True))
    except GaitoptError as err:
        print(f"gaitopt_verify.mutation: error: {err}", file=sys.stderr)
        return err.exit_code
    if args.json:
        print(json.dumps(rep, indent=1))
    else:
        print(f"{'kind':10} {'total':>6} {'equiv':>6} {'break':>6} {'checker':>8} "
              f"{'machine':>8} {'caught':>7} {'false+':>7}")
        for kind, d in [*rep["by_kind"].items(), ("all", rep["overall"])]:
            print(f"{kind:10} {d['total']:6d} {d['equivalent']:6d} {d['breaking']:6d} "
                  f"{d['caught_checker']:8d} {d['caught_machine']:8d} {d['caught']:7d} "
                  f"{d['false_alarms']:7d}")
        print(f"mutation score: {rep['fraction_caught']:.1%} of spec-breaking mutants caught "
              f"(stateful machine alone: {rep['fraction_caught_by_machine']:.1%}); "
              f"{rep['seconds']} s")
        for m in rep["overall"]["missed"]:
            print(f"  missed: {m}")
    return 0 if rep["fraction_caught"] >= 0.95 else 1


if __name__ == "__main__":
    sys.exit(main())
