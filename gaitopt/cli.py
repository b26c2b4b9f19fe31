"""The ``gaitopt`` command.

Each sub-command lives in its own module under ``gaitopt.commands`` with two functions,
``configure(parser)`` and ``main(args) -> int``. Exit codes: 0 success, 2 bad input (one line on
stderr, no traceback), other codes documented per command (``gaitopt synth``: 3 unrealizable).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from types import ModuleType

from gaitopt.errors import GaitoptError

#: sub-command name -> module; the order is the order of ``gaitopt --help``
COMMANDS: dict[str, str] = {
    "run": "gaitopt.commands.run",
    "grasps": "gaitopt.commands.grasps",
    "spec": "gaitopt.commands.spec",
    "synth": "gaitopt.commands.synth",
    "verify": "gaitopt.commands.verify",
    "bench": "gaitopt.commands.bench",
    "campaign": "gaitopt.commands.campaign",
    "report": "gaitopt.commands.report",
}


def _load(modname: str) -> ModuleType | None:
    try:
        return importlib.import_module(modname)
    except ModuleNotFoundError as exc:
        # A command whose module is not there (yet) is left out; any other import failure is a
        # real bug and must surface.
        if exc.name == modname:
            return None
        raise


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gaitopt", description="Finger gaiting with GR(1)-synthesized controllers."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, modname in COMMANDS.items():
        mod = _load(modname)
        if mod is None:
            continue
        doc = (mod.__doc__ or "").strip().splitlines()
        p = sub.add_parser(name, help=doc[0] if doc else None, description=mod.__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.configure(p)
        p.set_defaults(_main=mod.main)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "_main", None) is None:
        parser.print_help()
        return 0
    try:
        rc = int(args._main(args) or 0)
    except GaitoptError as err:
        print(f"gaitopt: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("gaitopt: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # `gaitopt ... | head`: the reader left; say nothing and do not let the interpreter
        # complain while flushing stdout at exit.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    return rc


if __name__ == "__main__":
    sys.exit(main())
