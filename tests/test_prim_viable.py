"""The viability kernel (gaitopt.primitives.viability) and the viable Grasp Select.

References: a brute-force fixed point over switch sequences written independently of the
kernel's vectorized graph (python loops over the kernel's grids, the executor's own
``_truncate`` for the stop), the LP-free Proposition 1 check (``gaitopt.core.fc``) for every
returned grasp, Manipulate (eq. (4) integrated) for the predicted stop, and the myopic selector
in the same closed loop.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from test_prim_helpers import executor_truncation_ref

from gaitopt.core.database import GraspDatabase
from gaitopt.core.fc import is_force_closure
from gaitopt.core.hand import default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.primitives.manipulate import manipulate
from gaitopt.primitives.scenarios import sample_limit_state
from gaitopt.primitives.state import GraspChoice, GraspFailure, HandState
from gaitopt.primitives.viability import ROLES, executor_stop, viability_kernel
from gaitopt.primitives.viable import ViableGraspSelect
from gaitopt.sim import prims as P

SHAPE = Ellipse(0.06, 0.078)  # Table II row 1
HAND = default_hand(SHAPE, 3)
MU = 45.0
EARLY = math.radians(1.5)
RES = math.radians(P.RESAMPLE_DEG)


def _executor_stop_ref(R: float) -> float:
    """The rotation the executor turns: prims' re-sampling then the executor's _truncate."""
    return executor_truncation_ref(R, EARLY)


def test_executor_stop_is_the_executors_truncation() -> None:
    rng = np.random.default_rng(3)
    Rs = np.concatenate([rng.uniform(math.radians(1.6), math.radians(60), 300),
                         np.radians([2.0, 2.5, 3.0, 10.0, 10.25])])
    got = executor_stop(Rs, EARLY, RES)
    ref = np.array([_executor_stop_ref(float(r)) for r in Rs])
    np.testing.assert_allclose(got, ref, atol=1e-12)
    assert np.all(got <= Rs - EARLY + 1e-12) and np.all(got >= Rs - EARLY - RES - 1e-12)


def _brute(k: Any) -> tuple[set[tuple[int, ...]], dict[tuple[int, ...], float]]:
    """Independent reference on the kernel's grids: python loops build every choice (with
    the other finger's successor too where the two rotations are within ``k.tie``), the
    kernel is the limit of S_{j+1} = {z in S_j : some choice has all successors in S_j}, and
    (not robust) the value of a non-viable state the longest path by memoized recursion."""
    n_u, n_phi = k.n_u, k.n_phi
    dphi = 2 * math.pi / n_phi
    choices: dict[tuple[int, ...], list[tuple[float, list[tuple[int, ...]]]]] = {}
    for s, x in ROLES:
        a = 3 - s - x
        for es in (0, 1):
            for iu in range(n_u):
                for ip in range(n_phi):
                    Rs = float(k.R[s, es, iu, ip])
                    if Rs <= 0:
                        continue
                    lst = []
                    for ea in (0, 1):
                        for ja in range(n_u):
                            if not (k.fc[iu, ja] and k.place[a, ea, ja, ip]):
                                continue
                            Ra = float(k.R[a, ea, ja, ip])
                            stop = _executor_stop_ref(min(Rs, Ra))
                            if stop < k.min_advance:
                                continue
                            t = stop / dphi
                            if k.robust:
                                cells = {math.floor(t + 1e-9), math.ceil(t - 1e-9)}
                            else:
                                cells = {int(np.rint(t))}
                            nxt = [(s, a, es, iu, (ip + c) % n_phi) if Ra <= Rs else
                                   (a, s, ea, ja, (ip + c) % n_phi) for c in sorted(cells)]
                            if abs(Ra - Rs) <= k.tie:
                                # either finger's limit may fire: both successors count
                                nxt += [(a, s, ea, ja, (ip + c) % n_phi) if Ra <= Rs else
                                        (s, a, es, iu, (ip + c) % n_phi)
                                        for c in sorted(cells)]
                            lst.append((stop, nxt))
                    choices[(s, x, es, iu, ip)] = lst
    S = set(choices)
    while True:
        S2 = {z for z in S if any(all(d in S for d in nxt) for _, nxt in choices[z])}
        if S2 == S:
            break
        S = S2
    W: dict[tuple[int, ...], float] = {}

    def value(z: tuple[int, ...]) -> float:
        if z not in W:
            best = 0.0
            for stop, nxt in choices.get(z, []):
                best = max(best, stop + value(nxt[0]))
            W[z] = min(best, k.cap)
        return W[z]

    if not k.robust:
        for z in choices:
            if z not in S:
                value(z)
    return S, W


@pytest.mark.parametrize(("robust", "tie"), [(False, 0.0), (True, 0.0), (True, 0.04)])
def test_kernel_matches_a_brute_force_fixed_point(robust: bool, tie: float) -> None:
    k = viability_kernel(HAND, SHAPE, MU, 1, n_u=60, n_phi=120, n_db=60, robust=robust,
                         tie=tie)
    S, W = _brute(k)
    viable = {(s, x, es, iu, ip) for r, (s, x) in enumerate(ROLES) for es in (0, 1)
              for iu in range(k.n_u) for ip in range(k.n_phi) if np.isinf(k.value[r, es, iu, ip])}
    assert viable == S
    # a small instance with both kinds of states (the comparison is not vacuous)
    assert k.stats["viable"] == len(S) and len(S) > 100
    removed_with_choices = int((k.layer > 0).sum())
    assert removed_with_choices > 100
    if not robust:
        for (s, x, es, iu, ip), w in W.items():
            r = ROLES.index((s, x))
            assert k.value[r, es, iu, ip] == pytest.approx(w, abs=1e-9)


def test_kernel_properties_on_the_table_ii_grid() -> None:
    k = viability_kernel(HAND, SHAPE, MU, 1)
    src, dst, adv = k.edges
    V = np.isinf(k.value.reshape(-1))
    good = V[dst].all(axis=0)
    has_good = np.bincount(src[good], minlength=V.size) > 0
    # viable => some choice leads into the kernel; no choice into the kernel => not viable
    assert np.all(has_good[V])
    # and the converse direction of the fixed point: every state with a choice into the
    # kernel is in it (the kernel is the *greatest* fixed point)
    assert np.all(V[has_good])
    assert V.sum() > 1000 and (~V).sum() > 1000
    W = k.value.reshape(-1)
    assert np.all(W[~V] >= 0) and np.all(np.isfinite(W[~V]))
    assert np.all(adv >= k.min_advance - 1e-12)


def _limit_states(n: int, seed: int = 7) -> list[Any]:
    db = GraspDatabase(SHAPE, MU, 64)
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        ls = sample_limit_state(HAND, SHAPE, db, rng)
        if ls is not None and ls.direction == 1:
            out.append(ls)
    return out


def test_viable_choices_are_fc_and_the_predicted_stop_is_what_manipulate_turns() -> None:
    sel = ViableGraspSelect(HAND, SHAPE, MU, limit_early=EARLY, resample=RES)
    kinds: dict[str, int] = {}
    for ls in _limit_states(12):
        got = sel.select(ls.state, ls.stay, ls.aux, ls.direction)
        if isinstance(got, GraspFailure):
            kinds[got.reason] = kinds.get(got.reason, 0) + 1
            continue
        kinds[got.info["viability"]] = kinds.get(got.info["viability"], 0) + 1
        assert is_force_closure(ls.u_stay, got.u, SHAPE, MU)  # independent Proposition 1
        for u, _ in got.alternatives:
            assert is_force_closure(ls.u_stay, float(u), SHAPE, MU)
        if got.info["viability"] == "viable":
            # the landing is a kernel contact (snapped just inside a 2 deg interval)
            du = 2 * math.pi / sel.n_u
            assert (got.u % du) < 1e-6
        # Manipulate (eq. (4) integrated) from the placed state: the executor's stop of its
        # rotation is the predicted one
        st = ls.state
        theta = np.array(st.theta)
        theta[ls.aux] = got.theta_target
        p = np.array(st.p)
        p[ls.aux], p[ls.release] = True, False
        u = np.full(3, np.nan)
        u[ls.stay], u[ls.aux] = ls.u_stay, got.u
        placed = HandState(theta, p, st.pose, u)
        res = manipulate(HAND, SHAPE, placed, (ls.stay, ls.aux), 1.0)
        assert res.reason == "limit"
        turned = float(executor_stop(abs(res.rotation), EARLY, RES))
        assert math.degrees(turned) == pytest.approx(got.info["predicted_stop_deg"], abs=0.05)
        if got.info["viability"] == "viable":
            assert math.isinf(got.info["next_value_deg"])
    assert kinds.get("viable", 0) >= 6, kinds


def test_min_rotation_is_honoured_and_reported() -> None:
    prims = P.make_primitives("ours", HAND, SHAPE, MU)
    assert prims.grasp_select_name == "ours_viable"  # type: ignore[attr-defined]
    ls = _limit_states(1, seed=11)[0]
    free = prims.grasp_select(ls.state, ls.stay, ls.aux, ls.release, ls.direction)
    assert isinstance(free, GraspChoice)
    big = prims.grasp_select(ls.state, ls.stay, ls.aux, ls.release, ls.direction,
                             min_rotation=math.radians(170.0))
    assert isinstance(big, GraspFailure) and big.reason == "short_rotation"
    need = 0.5 * free.predicted_rotation
    got = prims.grasp_select(ls.state, ls.stay, ls.aux, ls.release, ls.direction,
                             min_rotation=need)
    assert isinstance(got, GraspChoice)
    assert got.info["R_stay_nominal"] >= need
    assert got.info["predicted_stop_deg"] + math.degrees(EARLY) + 0.5 >= math.degrees(need)
    for name in ("ours_myopic", "ours_lookahead"):
        other = P.make_primitives("ours", HAND, SHAPE, MU, name)
        bad = other.grasp_select(ls.state, ls.stay, ls.aux, ls.release, ls.direction,
                                 min_rotation=math.radians(170.0))
        assert isinstance(bad, GraspFailure) and bad.reason == "short_rotation"
    with pytest.raises(Exception, match="min_rotation"):
        prims.grasp_select(ls.state, ls.stay, ls.aux, ls.release, ls.direction,
                           min_rotation=-1.0)


def test_closed_loop_goes_past_the_myopic_stall() -> None:
    # Table II 2.2 (a = .07, b = 1.1a, mu = 35) in the kinematic plant: the myopic selector
    # walks into a dead end (none_reachable) early; the viable one turns the object further
    from gaitopt.sim.api import run_config

    base = {"plant": "kinematic", "a": 0.07, "b": 0.077, "mu_deg": 35.0, "rotation_deg": 120.0,
            "frames": False}
    myopic = run_config({**base, "grasp_select": "ours_myopic"})
    viable = run_config(base)
    assert not myopic["works"]
    assert viable["works"] and viable["net_rotation_deg"] >= 120.0 - 1e-6
    assert viable["net_rotation_deg"] > myopic["net_rotation_deg"] + 30.0
    assert not viable["dropped"]


def test_a_tie_between_the_limits_only_shrinks_the_kernel() -> None:
    """Asking the successor of either limit to be viable where the fingers' rotations are
    within ``tie`` is a stronger condition: the kernel with a tie is a subset of the one
    without, strictly smaller on Table II row 1's grid (2 deg ties: 35 376 of its 35 502 viable
    states stay), and not empty."""
    k0 = viability_kernel(HAND, SHAPE, MU, 1)
    k1 = viability_kernel(HAND, SHAPE, MU, 1, tie=math.radians(2.0))
    V0, V1 = np.isinf(k0.value), np.isinf(k1.value)
    assert not np.any(V1 & ~V0)
    assert 0 < V1.sum() < V0.sum()
