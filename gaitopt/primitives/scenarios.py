"""Random limit states for tests and benchmarks: a grasp manipulated until a finger is limited.

A state is what the executor hands to Grasp Select (Table I, row 2): two grasping fingers in an
FC grasp, one of them just limited (``release``), the other not (``stay``), the third finger
(``aux``) parked off the object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitopt.core import se2
from gaitopt.core.database import GraspDatabase
from gaitopt.core.fc import is_force_closure
from gaitopt.core.hand import Hand
from gaitopt.core.shapes import Ellipse
from gaitopt.primitives.common import TWO_PI, park_configuration, placement_feasible
from gaitopt.primitives.manipulate import manipulate
from gaitopt.primitives.state import HandState

__all__ = ["LimitState", "sample_limit_state"]


@dataclass(frozen=True)
class LimitState:
    """A sampled limit state: ``state`` (HandState at the limit), ``stay``, ``release``,
    ``aux`` finger indices, ``direction`` (+1/-1) of the demanded rotation, the contact
    parameters ``u_stay``, ``u_release`` (rad), and the rotation (rad) it took to get there."""

    state: HandState
    stay: int
    release: int
    aux: int
    direction: int
    u_stay: float
    u_release: float
    rotation: float


def sample_limit_state(hand: Hand, shape: Ellipse, db: GraspDatabase,
                       rng: np.random.Generator, tries: int = 200) -> LimitState | None:
    """Draw a random FC grasp by two random fingers at a random object angle, manipulate it in a
    random direction until a limit, and return the state there if exactly one finger is limited
    (else draw again, up to ``tries`` times; ``None`` if none qualifies)."""
    M = hand.M
    for _ in range(tries):
        phi = float(rng.uniform(0, TWO_PI))
        d = int(rng.choice([-1, 1]))
        i, j = (int(v) for v in rng.choice(M, size=2, replace=False))
        k = next(f for f in range(M) if f not in (i, j))
        theta = np.zeros((M, 2))
        for f in range(M):
            theta[f] = park_configuration(hand, shape, f)
        p = np.zeros(M, dtype=bool)
        st0 = HandState(theta, p, (0.0, 0.0, phi))
        ug = np.linspace(0, TWO_PI, 181)[:-1]
        pick: dict[int, tuple[float, int]] = {}
        for f, others in ((i, [k]), (j, [k])):
            opts = []
            for e in (1, -1):
                ok, _ = placement_feasible(hand, shape, st0, f, e, ug, others, 5e-4)
                opts += [(float(u), e) for u in ug[ok]]
            if not opts:
                break
            pick[f] = opts[int(rng.integers(len(opts)))]
        if len(pick) < 2:
            continue
        ui, ei = pick[i]
        # j: an FC partner of i that j can reach
        uj_opts = [(u, e) for u in ug for e in (1, -1)
                   if is_force_closure(ui, float(u), shape, db.mu_deg)]
        rng.shuffle(uj_opts)
        g_po = se2.g(0.0, 0.0, phi)
        found = None
        for u, e in uj_opts[:60]:
            th_j = hand.ik(se2.transform(g_po, shape.point(u)), j, e)
            if th_j is None:
                continue
            ok, _ = placement_feasible(hand, shape, st0, j, e, np.array([u]), [k], 5e-4)
            if ok[0]:
                found = (float(u), e, th_j)
                break
        if found is None:
            continue
        uj, _, th_j = found
        th_i = hand.ik(se2.transform(g_po, shape.point(ui)), i, ei)
        if th_i is None:
            continue
        theta[i], theta[j] = th_i, th_j
        p[i] = p[j] = True
        u = np.full(M, np.nan)
        u[i], u[j] = ui, uj
        st = HandState(theta, p, (0.0, 0.0, phi), u)
        res = manipulate(hand, shape, st, (i, j), 0.5 * d)
        if res.reason != "limit" or int(res.limits.sum()) != 1 or abs(res.rotation) < 1e-3:
            continue
        rel = i if res.limits[i] else j
        stay = j if rel == i else i
        return LimitState(res.state, stay, rel, k, d, float(u[stay]), float(u[rel]),
                          abs(res.rotation))
    return None
