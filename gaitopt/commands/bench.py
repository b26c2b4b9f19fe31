"""Run a benchmark and print its figures (`gaitopt bench synth|primitives|gait|campaign`).

Benchmarks print measurements (ratios against a baseline measured in the same run where
possible); they never assert timings. Each lives in ``gaitopt.bench.<name>`` with
``configure(parser)`` and ``main(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Sequence

#: benchmark name -> (module, one-line help). As in ``gaitopt.cli``, the help lines live here so
#: that only the chosen benchmark's module is imported (``bench synth`` needs neither cvxpy nor
#: casadi; ``bench primitives`` needs both).
BENCHES: dict[str, tuple[str, str]] = {
    "synth": ("gaitopt.bench.synth",
              "Benchmark GR(1) synthesis: gaitopt beside omega on the three paper specs."),
    "primitives": ("gaitopt.bench.primitives",
                   "Benchmark the primitives: Grasp Select and Finger Move, ours against the "
                   "paper's."),
    "gait": ("gaitopt.bench.gait",
             "Benchmark closed-loop gaiting: wall time per 360 deg of net rotation, all "
             "planning included."),
    "recover": ("gaitopt.bench.recover",
                "Recovery from assumption violations: median and p95 latency per kind, patch "
                "size against re-synthesis."),
    "campaign": ("gaitopt.bench.campaign",
                 "Campaign throughput: runs per second with 2 local workers against 1, measured "
                 "in one go."),
}


def configure(parser: argparse.ArgumentParser, argv: Sequence[str] = ()) -> None:
    """Sub-parsers for every benchmark; only the one named in ``argv`` (the arguments after
    ``bench``) is imported and configured."""
    chosen = next((a for a in argv if not a.startswith("-")), None)
    sub = parser.add_subparsers(dest="bench", metavar="BENCH", required=True,
                                parser_class=type(parser))
    for name, (modname, help_line) in BENCHES.items():
        if name != chosen:
            sub.add_parser(name, help=help_line)
            continue
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name == modname:
                continue
            raise
        p = sub.add_parser(name, help=help_line, description=mod.__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.configure(p)
        p.set_defaults(_bench_main=mod.main)


def main(args: argparse.Namespace) -> int:
    return int(args._bench_main(args) or 0)
