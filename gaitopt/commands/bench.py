"""Run a benchmark and print its figures (`gaitopt bench synth|primitives|gait|campaign`).

Benchmarks print measurements (ratios against a baseline measured in the same run where
possible); they never assert timings. Each lives in ``gaitopt.bench.<name>`` with
``configure(parser)`` and ``main(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib

BENCHES: dict[str, str] = {
    "synth": "gaitopt.bench.synth",
    "primitives": "gaitopt.bench.primitives",
    "gait": "gaitopt.bench.gait",
    "campaign": "gaitopt.bench.campaign",
}


def configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bench", metavar="BENCH", required=True)
    for name, modname in BENCHES.items():
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name == modname:
                continue
            raise
        doc = (mod.__doc__ or "").strip().splitlines()
        p = sub.add_parser(name, help=doc[0] if doc else None, description=mod.__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.configure(p)
        p.set_defaults(_bench_main=mod.main)


def main(args: argparse.Namespace) -> int:
    return int(args._bench_main(args) or 0)
