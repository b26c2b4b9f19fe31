"""The project's exception classes.

Every error that reaches a user names the bad value and where it came from (a parameter, or a
file with line and column). The CLI prints ``str(err)`` on one line and exits non-zero; no solver
traceback is ever shown for bad input.
"""

from __future__ import annotations

from typing import Any


class GaitoptError(Exception):
    """Base class of every error gaitopt raises on purpose."""

    #: process exit code the CLI uses for this class of error
    exit_code: int = 2


class InputError(GaitoptError, ValueError):
    """A bad input value at an API boundary.

    ``param`` names the parameter (or file key), ``value`` is the offending value and ``source``
    where it came from (a function name, ``--flag``, ``file.toml:12``).
    """

    def __init__(self, param: str, value: Any, problem: str, source: str | None = None) -> None:
        self.param = param
        self.value = value
        self.problem = problem
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{param}={value!r}: {problem}")


class SourceError(GaitoptError):
    """An error located in a text file (a spec, a campaign file): ``FILE:LINE:COL: message``."""

    def __init__(
        self,
        message: str,
        file: str | None = None,
        line: int | None = None,
        col: int | None = None,
        clause: str | None = None,
    ) -> None:
        self.message = message
        self.file = file
        self.line = line
        self.col = col
        self.clause = clause
        line_no = line if line is not None else 0
        col_no = col if col is not None else 0
        loc = f"{file or '<string>'}:{line_no}:{col_no}"
        in_clause = f" (in clause {clause})" if clause else ""
        super().__init__(f"{loc}: {message}{in_clause}")


class UnknownNameError(InputError):
    """A solver, simulator or other pluggable piece was asked for by a name nobody registered."""

    def __init__(self, kind: str, name: str, valid: list[str], source: str | None = None) -> None:
        self.kind = kind
        self.valid = sorted(valid)
        super().__init__(kind, name, f"unknown {kind}; valid: {', '.join(self.valid)}", source)


class PlanningFailure(GaitoptError):
    """A primitive could not produce what was asked (no feasible grasp, no clear trajectory).

    Primitives usually *return* typed failures instead of raising; this is raised only where a
    caller asked for a result that must exist.
    """

    exit_code = 4


class NoStartGrasp(InputError):
    """The hand has no start grasp on the object: a finger cannot reach it without a limit, or
    the starting fingers have no reachable force-closure pair.

    The input is well formed; this geometry and friction simply do not work with this hand, so
    ``gaitopt run`` answers it as a run that does not work (exit 1, ``works: false`` and this
    message in the record), not as bad input.
    """

    exit_code = 1
