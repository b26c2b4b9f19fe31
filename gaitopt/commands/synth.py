"""Synthesize a GR(1) spec: realizability, strategy, counterstrategy and unrealizable core.

Usage: gaitopt synth SPEC [--set K=V ...] [--from FORMAT] [--out STRATEGY.json] [--dot FILE]
                          [--png FILE] [--json] [--backend cudd|autoref]

SPEC is a spec file or a shipped spec name (gait_controller, gait_planner_1, gait_planner_2).
A file may be gaitopt's .gr1, slugs' .structuredslugs or .slugsin, or gr1c's .spc: the format
is detected from the content, and --from FORMAT forces it. Goals over transitions (a goal that
reads next values) are reduced with one auxiliary variable each; the strategy file says so
("transition_goals", "note") and its nodes carry only the spec's own variables.
When realizable, --out writes the strategy JSON (docs/ARCHITECTURE.md) and --dot/--png draw it
(Figure 3 style). When unrealizable, the minimal unrealizable core (clause labels with file and
line) is printed, and --out/--dot/--png write the environment's counterstrategy instead
("player": "env" in the JSON).
--json prints {"spec", "params", "realizable", "strategy_states", "seconds", "backend"} (plus
"transition_goals" when the spec has goals over transitions) and,
when unrealizable, "core": [labels] (plus "core_locations" and "counterstrategy_states").

Exit codes:
  0  realizable
  3  unrealizable (the core is printed)
  2  bad input (unknown spec or backend, bad --set, a spec error FILE:LINE:COL), one line on
     stderr
"""

from __future__ import annotations

import argparse
import json
import sys

from gaitopt.spec import add_from_argument, add_set_argument, cli_params, load
from gaitopt.synth import BACKENDS, format_core, save_strategy, synthesize

#: exit code of an unrealizable spec
EXIT_UNREALIZABLE = 3


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the ``gaitopt synth`` options to ``parser``."""
    parser.add_argument("spec", metavar="SPEC", help="spec file or shipped spec name")
    add_set_argument(parser)
    add_from_argument(parser)
    parser.add_argument("--out", metavar="STRATEGY.json",
                        help="write the strategy (or the counterstrategy) as JSON")
    parser.add_argument("--dot", metavar="FILE", help="write the strategy as DOT text")
    parser.add_argument("--png", metavar="FILE", help="draw the strategy as a PNG")
    parser.add_argument("--json", action="store_true", help="print a JSON summary")
    parser.add_argument("--backend", default="cudd",
                        help=f"BDD backend ({', '.join(BACKENDS.names())}; default cudd)")


def main(args: argparse.Namespace) -> int:
    """Run ``gaitopt synth``; returns 0 (realizable) or 3 (unrealizable)."""
    BACKENDS.get(args.backend, "--backend")
    params = cli_params(args)
    spec = load(args.spec, params or None, args.from_format)
    res = synthesize(spec, backend=args.backend)
    machine = res.strategy if res.realizable else res.counterstrategy
    if args.out and machine is not None:
        save_strategy(machine, args.out)
    if machine is not None and (args.dot or args.png):
        from gaitopt.viz_strategy import draw_png, write_dot

        if args.dot:
            write_dot(machine, args.dot)
        if args.png:
            kind = "strategy" if res.realizable else "counterstrategy"
            draw_png(machine, args.png, title=f"{spec.name} {kind} ({len(machine)} states)")
    core = format_core(res.core) if res.core else []
    if args.json:
        out: dict[str, object] = {
            "spec": spec.name,
            "params": dict(spec.params),
            "realizable": res.realizable,
            "strategy_states": res.strategy_states,
            "seconds": round(res.seconds, 6),
            "backend": res.backend,
        }
        if res.strategy is not None and res.strategy.transition_goals:
            out["transition_goals"] = dict(res.strategy.transition_goals)
        if not res.realizable:
            out["core"] = [c.label for c in res.core or []]
            out["core_locations"] = core
            out["counterstrategy_states"] = (None if res.counterstrategy is None
                                             else len(res.counterstrategy))
        print(json.dumps(out))
    else:
        ps = " ".join(f"{k}={v}" for k, v in spec.params.items())
        if res.realizable:
            print(f"{spec.name} ({ps}): realizable; strategy with {res.strategy_states} states "
                  f"({res.seconds:.3f} s, backend {res.backend})")
            if res.strategy is not None and res.strategy.transition_goals:
                print("goals over transitions, each reduced with one auxiliary system variable "
                      "(not in the strategy's states): " + ", ".join(
                          f"{g} ({a})" for g, a in res.strategy.transition_goals.items()))
        else:
            print(f"{spec.name} ({ps}): UNREALIZABLE ({res.seconds:.3f} s, backend "
                  f"{res.backend})")
            print("minimal unrealizable core (the assumptions kept):")
            for line in core:
                print(f"  {line}")
            if res.counterstrategy is not None:
                print(f"counterstrategy: {len(res.counterstrategy)} environment states")
    if machine is not None:
        for path in (args.out, args.dot, args.png):
            if path:
                print(f"wrote {path}", file=sys.stderr)
    return 0 if res.realizable else EXIT_UNREALIZABLE
