"""Shared fixtures for the primitives tests: a hand, an object, a few limit states, and the
executor's own stop as a reference for the viability kernel."""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from gaitopt.core.database import GraspDatabase
from gaitopt.core.hand import default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.primitives.scenarios import LimitState, sample_limit_state
from gaitopt.primitives.state import ManipulateResult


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


def executor_truncation_ref(R: float, early: float) -> float:
    """Rotation (rad) the executor turns for a plan of ``R`` rad to a limit: the plan re-sampled
    every ``gaitopt.sim.prims.RESAMPLE_DEG``, then the executor's own ``_truncate`` by
    ``early`` rad (with ``early`` 0 it does not truncate: ``limit_early_deg > 0`` guards the
    call)."""
    from gaitopt.sim import prims as P
    from gaitopt.sim.executor import _truncate

    if early <= 0.0:
        return R
    res_step = math.radians(P.RESAMPLE_DEG)
    n = math.ceil(R / res_step)
    phis = np.linspace(0.0, R, n + 1)
    traj = np.zeros((n + 1, 3, 2))
    res = ManipulateResult(traj[-1], R, np.zeros(3, bool), "limit", traj, phis, None, R)
    return float(_truncate(res, early).rotation)
