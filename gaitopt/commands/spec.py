"""Parse and check a GR(1) spec, print a summary, or convert it for other GR(1) tools.

  gaitopt spec gait_controller                      summary: variables, clauses by kind
  gaitopt spec gait_planner_1 --set N=64 --json     the same as JSON
  gaitopt spec gait_planner_2 --to structuredslugs  slugs / LTLMoP format (stdout or -o FILE)
  gaitopt spec my.structuredslugs --to spc          gr1c format
  gaitopt spec gait_controller --to slugsin         slugs' own input (prefix notation, bits)

SPEC is a path (.gr1, .structuredslugs, .slugsin or gr1c's .spc; the format is read from the
content, --from FORMAT forces it) or the name of a shipped spec (gait_controller,
gait_planner_1, gait_planner_2, variants/...). Exit codes: 0 ok, 2 bad input (one line on
stderr: FILE:LINE:COL: message (in clause LABEL)).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from gaitopt.errors import InputError, UnknownNameError
from gaitopt.spec import add_from_argument, add_set_argument, cli_params, load
from gaitopt.spec.interchange import to_slugsin, to_spc, to_structuredslugs
from gaitopt.spec.model import CLAUSE_KINDS, Spec, walk

FORMATS = {"structuredslugs": to_structuredslugs, "slugsin": to_slugsin, "spc": to_spc}


def configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``gaitopt spec``."""
    parser.add_argument("spec", metavar="SPEC", help="spec path or shipped spec name")
    add_set_argument(parser)
    add_from_argument(parser)
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    # validated in main (not argparse ``choices``): an unknown format is the one-line
    # UnknownNameError listing the valid ones, like every other pick-by-name
    parser.add_argument("--to", metavar="FORMAT",
                        help=f"convert to this format ({', '.join(sorted(FORMATS))})")
    parser.add_argument("-o", "--output", metavar="FILE",
                        help="write the converted spec here instead of stdout")
    parser.add_argument("--verbatim", action="store_true",
                        help="structuredslugs/slugsin: write the clauses as they are, without "
                        "folding case splits over an integer into arithmetic (spc always is)")


def summary(spec: Spec) -> dict[str, Any]:
    """A JSON-able summary: name, file, params, variables, and clauses with labels and kinds."""
    return {
        "spec": spec.name,
        "file": spec.file,
        "params": dict(spec.params),
        "vars": [
            {"name": v.name, "owner": v.owner, "kind": v.kind, "lo": v.lo, "hi": v.hi}
            for v in spec.vars
        ],
        "clauses": [
            {"label": c.label, "kind": c.kind, "line": c.loc.line, "col": c.loc.col,
             "size": sum(1 for _ in walk(c.formula)), "text": c.text, "note": c.note}
            for c in spec.clauses
        ],
        "by_kind": {k: [c.label for c in spec.of_kind(k)] for k in CLAUSE_KINDS},
    }


def _text(spec: Spec) -> str:
    params = " ".join(f"{k}={v}" for k, v in spec.params.items()) or "none"
    lines = [f"spec {spec.name} ({spec.file}); params: {params}"]
    for owner in ("env", "sys"):
        vs = [v for v in spec.vars if v.owner == owner]
        shown = " ".join(v.name if v.kind == "bool" else f"{v.name}:{v.lo}..{v.hi}" for v in vs)
        lines.append(f"  {owner} variables ({len(vs)}): {shown}")
    lines.append(f"  clauses ({len(spec.clauses)}):")
    for kind in CLAUSE_KINDS:
        labels = [c.label for c in spec.of_kind(kind)]
        if labels:
            lines.append(f"    {kind:<13} {' '.join(labels)}")
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    """Run ``gaitopt spec``; returns the exit code (errors propagate as ``GaitoptError``; a
    reader that goes away, ``| head``, is handled by :func:`gaitopt.cli.main`)."""
    if args.to is not None and args.to not in FORMATS:
        raise UnknownNameError("format", args.to, list(FORMATS), "gaitopt spec --to")
    if args.output and not args.to:
        raise InputError("-o", args.output, "only with --to", "gaitopt spec")
    if args.verbatim and not args.to:
        raise InputError("--verbatim", True, "only with --to", "gaitopt spec")
    spec = load(args.spec, cli_params(args) or None, args.from_format)
    if args.to:
        if args.verbatim and args.to == "structuredslugs":
            out = to_structuredslugs(spec, compact=False)
        elif args.verbatim and args.to == "slugsin":
            out = to_slugsin(spec, compact=False)
        else:
            out = FORMATS[args.to](spec)
        if args.output:
            try:
                Path(args.output).write_text(out + "\n", encoding="utf-8")
            except OSError as exc:
                raise InputError("-o", args.output, f"cannot write: {exc.strerror}",
                                 "gaitopt spec") from None
        else:
            sys.stdout.write(out + "\n")
        return 0
    if args.json:
        print(json.dumps(summary(spec), indent=1))
    else:
        print(_text(spec))
    return 0
