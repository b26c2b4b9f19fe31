"""Model-check a strategy file against a GR(1) spec (explicit-state, independent of synthesis).

Usage: gaitopt verify STRATEGY.json SPEC [--set K=V ...] [--from FORMAT] [--json]

SPEC is a spec file or a shipped spec name (gait_controller, gait_planner_1, gait_planner_2),
in any format gaitopt reads (.gr1, .structuredslugs, .slugsin, .spc; --from FORMAT forces one).
Without --set the spec is instantiated at the parameters recorded in the strategy file
("params"), so a strategy synthesized with --set N=16 is checked at N = 16. The check
(gaitopt_verify.checker, see verify/README.md): every allowed initial environment valuation has
an initial node meeting the system's init clauses; from every reachable node every environment
move the assumptions allow is answered by exactly one successor; every such transition keeps
every system safety clause; no reachable cycle that keeps every environment liveness clause
avoids a system liveness clause for ever.

--json prints {"ok", "clause", "counterexample"}: clause is the label of the broken clause (or
"unanswered", "nondeterministic", "unanswered_init"), counterexample a lasso {"kind", "prefix",
"cycle", "states", "message", ...} from an initial node (node ids; the cycle repeats for ever).

Exit codes:
  0  the strategy satisfies the spec
  1  a violation was found (the clause and a counterexample are printed)
  2  bad input (unreadable or malformed strategy file, unknown spec, bad --set), one line on
     stderr
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from gaitopt.errors import InputError, SourceError
from gaitopt.spec import add_from_argument, add_set_argument, cli_params, load

#: exit code of a strategy that breaks its spec
EXIT_VIOLATION = 1


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the ``gaitopt verify`` options to ``parser``."""
    parser.add_argument("strategy", metavar="STRATEGY.json", help="strategy file (JSON)")
    parser.add_argument("spec", metavar="SPEC", help="spec file or shipped spec name")
    add_set_argument(parser)
    add_from_argument(parser)
    parser.add_argument("--json", action="store_true",
                        help='print {"ok", "clause", "counterexample"} as JSON')


def _read(path: str) -> dict[str, Any]:
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise InputError("STRATEGY.json", path, f"cannot read: {exc.strerror}",
                         "gaitopt verify") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError("STRATEGY.json", path,
                         f"not JSON: {exc.msg} at line {exc.lineno} column {exc.colno}",
                         f"{path}:{exc.lineno}:{exc.colno}") from None
    if not isinstance(data, dict):
        raise InputError("STRATEGY.json", path, "must hold a JSON object", path)
    if data.get("player") == "env":
        raise InputError("STRATEGY.json", path, "is an environment counterstrategy (the spec "
                         "was unrealizable), not a strategy", path)
    return data


def _spec_name(spec: str) -> str | None:
    """The name a spec argument declares (``spec NAME``), or None when it does not load."""
    try:
        return load(spec).name
    except (InputError, SourceError):
        return None


def main(args: argparse.Namespace) -> int:
    """Run ``gaitopt verify``; returns 0 (ok) or 1 (violation)."""
    from gaitopt_verify.checker import check_strategy, load_strategy

    params = cli_params(args)
    data = _read(args.strategy)
    if not params:
        rec = data.get("params") or {}
        if not isinstance(rec, dict) or not all(
                isinstance(v, int) and not isinstance(v, bool) for v in rec.values()):
            raise InputError("params", rec, "must map parameter names to integers",
                             args.strategy)
        params = dict(rec)
    made_for = data.get("spec") if isinstance(data.get("spec"), str) else None
    try:
        spec = load(args.spec, params or None, args.from_format)
        strategy = load_strategy(data, spec, args.strategy)
    except (InputError, SourceError) as err:
        # a strategy made for another spec fails on its parameters or variables; say so
        given = _spec_name(args.spec)
        if made_for is None or given is None or given == made_for:
            raise
        raise InputError("STRATEGY.json", args.strategy, f"was made for spec {made_for!r}, "
                         f"not {given!r}: the strategy's spec and the given spec differ "
                         f"({err})", "gaitopt verify") from None
    if made_for is not None and made_for != spec.name:
        print(f"gaitopt verify: note: {args.strategy} was made for spec {made_for!r}; "
              f"checking it against {spec.name!r}", file=sys.stderr)
    res = check_strategy(strategy, spec)
    if args.json:
        print(json.dumps(res.to_json(), indent=1, default=str))
    elif res.ok:
        st = res.stats
        print(f"ok: {args.strategy} satisfies {spec.name} {dict(spec.params)} "
              f"({st['reachable']} reachable nodes, {st['transitions']} transitions checked)")
    else:
        cx = res.counterexample or {}
        print(f"VIOLATION of {res.clause}: {cx.get('message', '')}")
        print(f"  prefix: {cx.get('prefix', [])}")
        if cx.get("cycle"):
            print(f"  cycle:  {cx['cycle']} (repeated for ever)")
        for nid, state in (cx.get("states") or {}).items():
            true = [k for k, v in state.items() if v is True]
            ints = [f"{k}={v}" for k, v in state.items() if not isinstance(v, bool)]
            print(f"  node {nid}: {' '.join(true + ints) or '(all false)'}")
    return 0 if res.ok else EXIT_VIOLATION
