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
("player": "env" in the JSON). Each file written is named on stderr; the PNG is drawn after
the result is printed, since a planner's drawing takes seconds.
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
import os
import sys
from pathlib import Path

from gaitopt.errors import InputError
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
    if args.png:  # drawn after the result is printed: a bad path fails before anything runs
        folder = Path(args.png).resolve().parent
        if not folder.is_dir() or not os.access(folder, os.W_OK):
            raise InputError("--png", args.png, f"cannot write: {folder} is not a writable "
                             "directory")
    params = cli_params(args)
    spec = load(args.spec, params or None, args.from_format)
    res = synthesize(spec, backend=args.backend)
    machine = res.strategy if res.realizable else res.counterstrategy
    if machine is not None and args.out:
        save_strategy(machine, args.out)
        print(f"wrote {args.out}", file=sys.stderr, flush=True)
    if machine is not None and args.dot:
        from gaitopt.viz_strategy import write_dot

        write_dot(machine, args.dot)
        print(f"wrote {args.dot}", file=sys.stderr, flush=True)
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
    if machine is not None and args.png:
        # after the result: drawing a planner's strategy takes seconds
        from gaitopt.viz_strategy import draw_png

        sys.stdout.flush()
        print(f"drawing {args.png} ...", file=sys.stderr, flush=True)
        kind = "strategy" if res.realizable else "counterstrategy"
        draw_png(machine, args.png, title=f"{spec.name} {kind} ({len(machine)} states)")
        print(f"wrote {args.png}", file=sys.stderr, flush=True)
    return 0 if res.realizable else EXIT_UNREALIZABLE
