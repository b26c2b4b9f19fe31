"""GR(1) specifications: the data model, the parser of the spec language, interchange formats.

``load(path_or_name, params=None)`` and ``parse(text, file="<string>", params=None)`` give the
ground :class:`~gaitopt.spec.model.Spec`; ``parse_set_args`` / ``cli_params`` handle the
``--set K=V`` options that ``gaitopt spec``, ``gaitopt synth`` and ``gaitopt verify`` share.
"""

from gaitopt.spec.cliargs import add_set_argument, cli_params, parse_set_args
from gaitopt.spec.parser import load, parse, resolve, spec_names

__all__ = [
    "add_set_argument",
    "cli_params",
    "load",
    "parse",
    "parse_set_args",
    "resolve",
    "spec_names",
]
