"""Shared fixtures for the primitives tests: a hand, an object, and a few limit states."""

from __future__ import annotations

from functools import cache

import numpy as np

from gaitopt.core.database import GraspDatabase
from gaitopt.core.hand import default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.primitives.scenarios import LimitState, sample_limit_state


@cache
def setup(a: float = 0.06, ba: float = 1.3, mu: float = 45.0):
    shape = Ellipse(a, ba * a)
    hand = default_hand(shape)
    db = GraspDatabase(shape, mu)
    return shape, hand, db


@cache
def limit_states(n: int, a: float = 0.06, ba: float = 1.3, mu: float = 45.0,
                 seed: int = 0) -> tuple[LimitState, ...]:
    shape, hand, db = setup(a, ba, mu)
    rng = np.random.default_rng(seed)
    out: list[LimitState] = []
    while len(out) < n:
        ls = sample_limit_state(hand, shape, db, rng)
        if ls is not None:
            out.append(ls)
    return tuple(out)
