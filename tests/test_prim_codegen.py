"""Compiled Finger Move NLPs (gaitopt.primitives.codegen): the fallback, and (slow) the same
paths as casadi's own evaluation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_prim_helpers import setup

from gaitopt import cache
from gaitopt.primitives import codegen
from gaitopt.primitives import finger_move as fm


def _solve(nlp: fm.MoveNLP, hand, shape) -> np.ndarray | None:  # type: ignore[no-untyped-def]
    """A lift-like solve from a fixed start to a fixed end, clear of the object."""
    th0, via, thK = np.array([0.3, 1.2]), np.array([0.25, 1.0]), np.array([-0.4, 0.6])
    guess = fm._guess(th0, via, thK, nlp.K, nlp.kind)
    path, _, _ = nlp.solve(th0, via, thK, np.zeros(3), np.zeros((0, 2, 2)), 1e-3, guess,
                           fm._geometry(hand, shape, 0))
    return path


def test_without_a_compiler_the_nlp_falls_back(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(codegen.CODEGEN_ENV, "1")
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(codegen, "compiler", lambda: None)
    shape, hand, _ = setup()
    nlp = fm.MoveNLP(hand, "lift", 8, 0)
    assert not nlp.compiled
    assert _solve(nlp, hand, shape) is not None
    assert not any(tmp_path.iterdir())  # nothing was written


def test_off_by_default(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(codegen.CODEGEN_ENV, raising=False)
    assert not codegen.codegen_enabled()
    _, hand, _ = setup()
    assert not fm.MoveNLP(hand, "lift", 8, 0).compiled


@pytest.mark.slow
def test_compiled_nlp_gives_the_same_path(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    if codegen.compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path))
    shape, hand, _ = setup()
    monkeypatch.setenv(codegen.CODEGEN_ENV, "0")
    ref = _solve(fm.MoveNLP(hand, "lift", 8, 0), hand, shape)
    monkeypatch.setenv(codegen.CODEGEN_ENV, "1")
    built = fm.MoveNLP(hand, "lift", 8, 0)
    assert built.compiled and len(list((tmp_path / "nlp").glob("*.so"))) == 1
    loaded = fm.MoveNLP(hand, "lift", 8, 0)  # from the disk cache
    assert loaded.compiled
    got1, got2 = _solve(built, hand, shape), _solve(loaded, hand, shape)
    assert ref is not None and got1 is not None and got2 is not None
    assert np.array_equal(got1, got2)
    assert np.allclose(got1, ref, atol=1e-9)
