"""The on-disk cache of the viability kernels (gaitopt.cache, gaitopt.primitives.viability).

Reference: a kernel built in this process (the cache off) against the same kernel loaded from
disk in a fresh in-process cache: every array equal, element by element.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gaitopt import cache
from gaitopt.cli import main as cli_main
from gaitopt.core.hand import default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.primitives import viability as V

SHAPE = Ellipse(0.06, 0.078)
HAND = default_hand(SHAPE, 3)
SMALL = {"n_u": 60, "n_phi": 120, "n_db": 60}  # as in test_prim_viable: has viable states
TINY = {"n_u": 16, "n_phi": 24, "n_db": 16}  # where only the key matters


@pytest.fixture
def cache_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path / "c"))
    monkeypatch.setattr(V, "_CACHE", {})
    return tmp_path / "c"


def _same(k1: V.ViabilityKernel, k2: V.ViabilityKernel) -> None:
    for a in V._ARRAYS:
        x, y = getattr(k1, a), getattr(k2, a)
        assert x.dtype == y.dtype and x.shape == y.shape, a
        assert np.array_equal(x, y), a
    for x, y in zip(k1.edges, k2.edges, strict=True):
        assert x.dtype == y.dtype and np.array_equal(x, y)
    for s in ("edges", "states", "viable"):
        assert k1.stats[s] == k2.stats[s], s


def test_a_loaded_kernel_is_the_built_one(cache_dir: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    built = V.viability_kernel(HAND, SHAPE, 45.0, 1, **SMALL)
    files = cache.entries("viability")
    assert len(files) == 1 and files[0].parent == cache_dir / "viability"
    assert "load_s" not in built.stats
    monkeypatch.setattr(V, "_CACHE", {})
    loaded = V.viability_kernel(HAND, SHAPE, 45.0, 1, **SMALL)
    assert loaded is not built and "load_s" in loaded.stats
    _same(built, loaded)
    assert loaded.build_s == built.build_s  # the build's own figures travel with it
    assert loaded.stats["viable"] > 0  # a kernel with content: the comparison is not vacuous
    # the loaded kernel answers lookups as the built one does
    u = np.linspace(0, 2 * math.pi, 50)
    assert np.array_equal(built.lookup(0, 1, 1, u, 0.3), loaded.lookup(0, 1, 1, u, 0.3))


def test_every_argument_is_in_the_key(cache_dir: Path) -> None:
    V.viability_kernel(HAND, SHAPE, 45.0, 1, **TINY)
    V.viability_kernel(HAND, SHAPE, 40.0, 1, **TINY)  # mu
    V.viability_kernel(HAND, SHAPE, 45.0, -1, **TINY)  # direction
    V.viability_kernel(HAND, SHAPE, 45.0, 1, clearance=1e-3, **TINY)  # margin
    V.viability_kernel(HAND, SHAPE, 45.0, 1, n_u=16, n_phi=30, n_db=16)  # grid
    other = Ellipse(0.06, 0.07)
    V.viability_kernel(default_hand(other, 3), other, 45.0, 1, **TINY)  # hand and shape
    assert len(cache.entries("viability")) == 6


def test_a_broken_entry_is_rebuilt(cache_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    built = V.viability_kernel(HAND, SHAPE, 45.0, 1, **SMALL)
    (f,) = cache.entries("viability")
    f.write_bytes(f.read_bytes()[:1000])  # truncated, as by a full disk
    monkeypatch.setattr(V, "_CACHE", {})
    again = V.viability_kernel(HAND, SHAPE, 45.0, 1, **SMALL)
    assert "load_s" not in again.stats  # rebuilt, not loaded
    _same(built, again)
    monkeypatch.setattr(V, "_CACHE", {})
    assert "load_s" in V.viability_kernel(HAND, SHAPE, 45.0, 1, **SMALL).stats  # rewritten


def test_the_cache_can_be_turned_off(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(cache.CACHE_ENV, "off")
    monkeypatch.setattr(V, "_CACHE", {})
    assert cache.root() is None and cache.entries() == []
    V.viability_kernel(HAND, SHAPE, 45.0, 1, **TINY)
    assert not any(tmp_path.iterdir())


def test_the_key_follows_the_code() -> None:
    key = ("k", 1.0)
    a = cache.key_digest(key, ("gaitopt.core.se2",))
    assert a == cache.key_digest(key, ("gaitopt.core.se2",))
    assert a != cache.key_digest(key, ("gaitopt.core.se2", "gaitopt.core.fc"))
    assert a != cache.key_digest(("k", 1.0 + 1e-15), ("gaitopt.core.se2",))


def test_cache_command_lists_and_clears(cache_dir: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    V.viability_kernel(HAND, SHAPE, 45.0, 1, **TINY)
    assert cli_main(["cache", "path"]) == 0
    assert capsys.readouterr().out.strip() == str(cache_dir)
    assert cli_main(["cache", "list"]) == 0
    assert "1 entries" in capsys.readouterr().out
    assert cli_main(["cache", "clear"]) == 0
    assert "removed 1 entries" in capsys.readouterr().out
    assert cache.entries() == []
