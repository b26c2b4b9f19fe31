"""The on-disk cache of precomputations that cost seconds and depend only on their inputs.

What is cached: the Grasp Select viability kernels (:mod:`gaitopt.primitives.viability`, one
``.npz`` per (hand, object, friction angle, grid, margin, ...) key), so a campaign builds each
kernel once per machine instead of once per run and worker; and, with ``GAITOPT_CODEGEN=1``,
the compiled Finger Move NLPs (:mod:`gaitopt.primitives.codegen`, ``nlp/``, one ``.so`` each).

Where: ``$GAITOPT_CACHE_DIR`` when set, else ``$XDG_CACHE_HOME/gaitopt``, else
``~/.cache/gaitopt``; one sub-directory per kind (``viability/``, ``nlp/``).
``GAITOPT_CACHE_DIR=off`` turns the disk cache off (everything is rebuilt per process).
``gaitopt cache path`` prints the directory, ``gaitopt cache list`` the entries,
``gaitopt cache clear`` deletes them; deleting the directory by hand is just as safe.

Why an entry cannot go stale: its file name is a hash of the full key *and* of the source
text of the modules the computation runs (:func:`source_digest`), so editing the code or
changing any input makes a new entry; nothing is ever downloaded. Entries are written to a
temporary file and renamed into place, so two campaign workers writing the same entry leave
one whole file; an entry that does not load (truncated, foreign) is rebuilt and rewritten.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import shutil
from pathlib import Path

__all__ = ["CACHE_ENV", "cache_dir", "clear", "entries", "key_digest", "source_digest"]

#: environment variable naming the cache directory (``off``: no disk cache)
CACHE_ENV = "GAITOPT_CACHE_DIR"
KINDS = ("viability", "nlp")


def root() -> Path | None:
    """The cache root directory (module docstring), ``None`` when the cache is off."""
    env = os.environ.get(CACHE_ENV)
    if env is not None:
        if env.strip().lower() in ("", "off", "0", "none"):
            return None
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "gaitopt"


def cache_dir(kind: str) -> Path | None:
    """The directory of ``kind``'s entries (not created here), ``None`` when the cache is off."""
    r = root()
    return None if r is None else r / kind


def source_digest(modules: tuple[str, ...]) -> str:
    """sha256 (hex) of the source files of the named modules, in order: part of every key, so
    a code change never reads an entry the old code wrote."""
    h = hashlib.sha256()
    for name in modules:
        mod = importlib.import_module(name)
        path = getattr(mod, "__file__", None)
        h.update(name.encode())
        if path:
            h.update(Path(path).read_bytes())
    return h.hexdigest()


def key_digest(key: tuple[object, ...], modules: tuple[str, ...]) -> str:
    """A file-name-safe digest of ``key`` (its ``repr``; bytes and floats repr exactly) and of
    the modules' source (:func:`source_digest`)."""
    h = hashlib.sha256(repr(key).encode())
    h.update(source_digest(modules).encode())
    return h.hexdigest()[:32]


def entries(kind: str | None = None) -> list[Path]:
    """The files in the cache (of ``kind``, or of every kind)."""
    out: list[Path] = []
    for k in (kind,) if kind else KINDS:
        d = cache_dir(k)
        if d is not None and d.is_dir():
            out += sorted(p for p in d.iterdir() if p.is_file())
    return out


def clear(kind: str | None = None) -> int:
    """Delete the cache's entries (of ``kind``, or all); returns how many files were removed."""
    n = len(entries(kind))
    for k in (kind,) if kind else KINDS:
        d = cache_dir(k)
        if d is not None and d.is_dir():
            shutil.rmtree(d)
    return n
