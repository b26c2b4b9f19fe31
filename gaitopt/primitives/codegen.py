"""Compiled derivatives for the Finger Move NLPs: casadi code generation, cached on disk.

What it buys (measured on the 2-core machine, Table II row 1's 114 solves, one process): a
solve with the derivatives compiled by ``gcc -O1`` takes 16 ms CPU against 24 ms for casadi's
SX virtual machine, with the same IPOPT iterations and the same paths to the last bit
(``-O0`` compiles faster but saves nothing). Compiling one NLP takes about 35 s wall on the
same machine, so it pays only when the result is reused: the compiled library is cached
(:mod:`gaitopt.cache`, ``nlp/``; key: the NLP's serialized graph, casadi's version and the
flags), and a campaign or a second run loads it in milliseconds. A single run on a fresh
machine would lose ~70 s (two NLPs), so it is opt-in: ``GAITOPT_CODEGEN=1``.

Fallback: without the switch, without a C compiler (``$CC``, else ``gcc``, else ``cc`` on
``PATH``), with the disk cache off, or when compiling fails, :func:`compiled_nlpsol` returns
None and the caller keeps casadi's own evaluation (the results are the same).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import casadi as ca

from gaitopt import cache

__all__ = ["CODEGEN_ENV", "codegen_enabled", "compiled_nlpsol", "compiler"]

#: environment switch (``1``/``on``/``yes``) for compiled Finger Move NLPs
CODEGEN_ENV = "GAITOPT_CODEGEN"
FLAGS = ("-O1", "-fPIC", "-shared")


def codegen_enabled() -> bool:
    return os.environ.get(CODEGEN_ENV, "").strip().lower() in ("1", "on", "yes", "true")


def compiler() -> str | None:
    """The C compiler to use (``$CC``, ``gcc`` or ``cc`` found on ``PATH``), or None."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name:
            found = shutil.which(name)
            if found:
                return found
    return None


def _digest(nlp: dict[str, Any]) -> str:
    fun = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    h = hashlib.sha256(fun.serialize().encode())
    h.update(str(getattr(ca, "__version__", "?")).encode())
    h.update(" ".join(FLAGS).encode())
    return h.hexdigest()[:32]


def compiled_nlpsol(name: str, nlp: dict[str, Any], opts: dict[str, Any]) -> ca.Function | None:
    """``nlpsol(name, "ipopt", ...)`` on the compiled derivatives of ``nlp`` (``x``, ``p``,
    ``f``, ``g`` SX expressions), from the disk cache or compiled now; None where the module
    docstring says it falls back."""
    if not codegen_enabled():
        return None
    cc = compiler()
    d = cache.cache_dir("nlp")
    if cc is None or d is None:
        return None
    so = d / f"{name}-{_digest(nlp)}.so"
    if not so.exists() and not _build(name, nlp, opts, cc, so):
        return None
    try:
        return ca.nlpsol(name, "ipopt", str(so), opts)
    except RuntimeError:
        return None


def _build(name: str, nlp: dict[str, Any], opts: dict[str, Any], cc: str, so: Path) -> bool:
    """Generate the C of ``nlp``'s derivatives and compile it to ``so`` (via a temporary file
    and a rename, so concurrent workers never load a half-written library)."""
    try:
        so.parent.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(dir=so.parent, prefix="build-"))
    except OSError:
        return False
    try:
        solver = ca.nlpsol(name, "ipopt", nlp, opts)
        cwd = os.getcwd()
        os.chdir(work)  # generate_dependencies writes into the working directory
        try:
            solver.generate_dependencies(f"{name}.c")
        finally:
            os.chdir(cwd)
        out = work / f"{name}.so"
        proc = subprocess.run([cc, *FLAGS, str(work / f"{name}.c"), "-o", str(out)],
                              capture_output=True, text=True, check=False)
        if proc.returncode != 0 or not out.exists():
            return False
        os.replace(out, so)
        return True
    except (OSError, RuntimeError):
        return False
    finally:
        shutil.rmtree(work, ignore_errors=True)
