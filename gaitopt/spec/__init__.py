"""GR(1) specifications: the data model, the parser of the spec language, interchange formats.

``load(path_or_name, params=None)`` and ``parse(text, file="<string>", params=None)`` give the
ground :class:`~gaitopt.spec.model.Spec`; ``parse_set_args`` / ``cli_params`` handle the
``--set K=V`` options that ``gaitopt spec``, ``gaitopt synth`` and ``gaitopt verify`` share.
"""

from gaitopt.spec.cliargs import add_from_argument, add_set_argument, cli_params, parse_set_args
from gaitopt.spec.parser import FORMATS, detect_format, load, parse, read_text, resolve, spec_names

__all__ = [
    "FORMATS",
    "add_from_argument",
    "add_set_argument",
    "cli_params",
    "detect_format",
    "load",
    "parse",
    "parse_set_args",
    "read_text",
    "resolve",
    "spec_names",
]
