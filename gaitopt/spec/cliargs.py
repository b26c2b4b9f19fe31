"""The ``--set K=V`` and ``--from FORMAT`` command-line options shared by ``gaitopt spec``,
``synth`` and ``verify``.

Usage in a command's ``configure(parser)`` and ``main(args)``::

    from gaitopt.spec import add_set_argument, cli_params
    add_set_argument(parser)           # adds --set K=V (repeatable)
    params = cli_params(args)          # -> {"M": 4, "N": 64}, or InputError naming --set
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Iterable

from gaitopt.errors import InputError

_KEY = re.compile(r"[A-Za-z_][A-Za-z_0-9]*\Z")
_VAL = re.compile(r"[+-]?[0-9]{1,19}\Z")


def parse_set_args(items: Iterable[str] | None) -> dict[str, int]:
    """Turn ``["M=4", "N=64"]`` into ``{"M": 4, "N": 64}``.

    Raises :class:`InputError` (param ``--set``) for a malformed item, a non-integer value or a
    key given twice. Whether the key is a parameter of the spec is checked by the parser, which
    knows the spec's parameters.
    """
    out: dict[str, int] = {}
    for item in items or ():
        if not isinstance(item, str) or "=" not in item:
            raise InputError("--set", item, "expected K=V, e.g. --set N=8", "command line")
        key, _, val = item.partition("=")
        key, val = key.strip(), val.strip()
        if not _KEY.match(key):
            raise InputError("--set", item, f"bad parameter name {key!r}", "command line")
        if not _VAL.match(val):
            problem = (f"value of {key} is too large (at most 19 digits)"
                       if re.fullmatch(r"[+-]?[0-9]+", val)
                       else f"value of {key} must be an integer, got {val!r}")
            raise InputError("--set", item, problem, "command line")
        if key in out:
            raise InputError("--set", item, f"{key} given twice", "command line")
        out[key] = int(val)
    return out


def add_set_argument(parser: argparse.ArgumentParser) -> None:
    """Add the repeatable ``--set K=V`` option (stored as ``args.set``) to ``parser``."""
    parser.add_argument(
        "--set", action="append", default=[], metavar="K=V",
        help="override a spec parameter (repeatable), e.g. --set M=4 --set N=64",
    )


def cli_params(args: argparse.Namespace) -> dict[str, int]:
    """The parameter overrides of a parsed command line (``args.set``), as ``{name: int}``."""
    return parse_set_args(getattr(args, "set", None))


#: the formats ``--from`` accepts (those of :func:`gaitopt.spec.parser.load`)
FROM_FORMATS = ("gr1", "structuredslugs", "slugsin", "spc")


def add_from_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--from FORMAT`` (stored as ``args.from_format``): read the spec in that format
    instead of the one its content shows."""
    parser.add_argument(
        "--from", dest="from_format", default=None, metavar="FORMAT",
        help=f"read the spec as {', '.join(FROM_FORMATS)} (default: detected from the content)",
    )
