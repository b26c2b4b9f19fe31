"""The ``gaitopt`` command.

Each sub-command lives in its own module under ``gaitopt.commands`` with two functions,
``configure(parser)`` and ``main(args) -> int``. Exit codes: 0 success, 2 bad input (one line on
stderr, no traceback), other codes documented per command (``gaitopt synth``: 3 unrealizable).
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import os
import sys
from collections.abc import Sequence
from types import ModuleType
from typing import NoReturn

from gaitopt.errors import GaitoptError

#: sub-command name -> (module, one-line help); the order is the order of ``gaitopt --help``.
#: The help lines are kept here so that listing the commands imports none of them: only the
#: chosen command's module is imported (some pull in cvxpy, casadi or pybullet).
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("gaitopt.commands.run",
            "Run a synthesized gait in closed loop (pybullet DIRECT or the kinematic model)."),
    "grasps": ("gaitopt.commands.grasps",
               "Build the force-closure grasp database of an ellipse (Section II, Figure 2)."),
    "spec": ("gaitopt.commands.spec",
             "Parse and check a GR(1) spec, print a summary, or convert it for other tools."),
    "synth": ("gaitopt.commands.synth",
              "Synthesize a GR(1) spec: realizability, strategy, counterstrategy, core."),
    "verify": ("gaitopt.commands.verify",
               "Model-check a strategy file against a GR(1) spec (explicit-state)."),
    "bench": ("gaitopt.commands.bench",
              "Run a benchmark and print its figures (synth, primitives, gait, campaign)."),
    "campaign": ("gaitopt.commands.campaign",
                 "Run a robustness campaign file: parallel, resumable, every run stored."),
    "design": ("gaitopt.commands.design",
               "Design a hand (base placement, link lengths) that gaits an object at a friction."),
    "report": ("gaitopt.commands.report",
               "Write a campaign report (Markdown summary and plots) from a result database."),
    "cache": ("gaitopt.commands.cache",
              "Show or clear the on-disk cache of precomputations (viability kernels)."),
}


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block), like every other gaitopt error."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _load(modname: str) -> ModuleType | None:
    try:
        return importlib.import_module(modname)
    except ModuleNotFoundError as exc:
        # A command whose module is not there is left out; any other import failure is a
        # real bug and must surface.
        if exc.name == modname:
            return None
        raise


def build_parser(command: str | None = None,
                 argv: Sequence[str] = ()) -> argparse.ArgumentParser:
    """The ``gaitopt`` parser; only ``command``'s module is imported and configured. A module
    whose ``configure`` takes a second argument gets the arguments after the command (``bench``
    uses them to import only the chosen benchmark)."""
    parser = _Parser(
        prog="gaitopt", description="Finger gaiting with GR(1)-synthesized controllers."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, (modname, help_line) in COMMANDS.items():
        if name != command:
            sub.add_parser(name, help=help_line)
            continue
        mod = _load(modname)
        if mod is None:
            continue
        p = sub.add_parser(name, help=help_line, description=mod.__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        if len(inspect.signature(mod.configure).parameters) > 1:
            rest = list(argv)
            mod.configure(p, rest[rest.index(name) + 1:] if name in rest else [])
        else:
            mod.configure(p)
        p.set_defaults(_main=mod.main)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command if command in COMMANDS else None, argv)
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
