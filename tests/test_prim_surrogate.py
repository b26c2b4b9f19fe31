"""The convex core of our Grasp Select: concave envelope and the per-piece LP.

Reference values come from brute force (dense grids, all chords of the samples).
"""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gaitopt.errors import InputError
from gaitopt.primitives.surrogate import SurrogateLP, concave_envelope, envelope_eval


@given(st.lists(st.floats(-1.0, 3.0), min_size=1, max_size=40))
def test_envelope_is_concave_majorant_through_max(vals):
    r = np.asarray(vals)
    u = np.linspace(0.0, 1.0, r.size) if r.size > 1 else np.zeros(1)
    alpha, beta = concave_envelope(u, r, max_edges=64)
    h = envelope_eval(alpha, beta, u)
    assert np.all(h >= r - 1e-9)                       # majorant of every sample
    assert np.isclose(np.max(h), np.max(r), atol=1e-9)  # no optimism at the maximum
    if r.size > 2:
        grid = np.linspace(0.0, 1.0, 301)
        hg = envelope_eval(alpha, beta, grid)
        assert np.all(np.diff(hg, 2) <= 1e-9)          # concave
        # the smallest concave majorant: it touches the samples at the hull vertices, so it
        # never exceeds the linear interpolation of the samples' own upper hull (brute force)
        best_chord = np.full_like(grid, -np.inf)
        for i in range(r.size):
            for j in range(i, r.size):
                if j == i:
                    m = np.isclose(grid, u[i])
                    best_chord[m] = np.maximum(best_chord[m], r[i])
                    continue
                lam = (grid - u[i]) / (u[j] - u[i])
                inside = (lam >= -1e-12) & (lam <= 1 + 1e-12)
                val = r[i] + lam * (r[j] - r[i])
                best_chord = np.where(inside, np.maximum(best_chord, val), best_chord)
        assert np.allclose(hg, best_chord, atol=1e-7)


def test_envelope_rejects_bad_shapes():
    with pytest.raises(InputError, match="u, r"):
        concave_envelope(np.zeros(3), np.zeros(2), 4)


def _random_data(rng, P, S, K):
    alpha = np.zeros((P, S, K))
    beta = np.zeros((P, S, K))
    lo = np.arange(P) * 1.0
    hi = lo + rng.uniform(0.1, 0.6, P)
    for j in range(P):
        for s in range(S):
            u = np.linspace(lo[j], hi[j], 15)
            r = np.sin(rng.uniform(1, 5) * u + rng.uniform(0, 6)) + rng.uniform(0, 0.2, 15) + 1
            a, b = concave_envelope(u, r, K)
            alpha[j, s, : a.size], beta[j, s, : a.size] = a, b
            alpha[j, s, a.size:], beta[j, s, a.size:] = a[-1], b[-1]
    cap = rng.uniform(0.5, 2.0, (P, S))
    return lo, hi, alpha, beta, cap


def test_lp_matches_brute_force_and_reuses_compilation():
    rng = np.random.default_rng(7)
    P, S, K, lam = 3, 5, 8, 0.05
    lp = SurrogateLP(P, S, K, tie_weight=lam)
    assert lp.problem.is_dcp(dpp=True)  # type: ignore[call-arg]
    first_prog = None
    for _ in range(4):
        lo, hi, alpha, beta, cap = _random_data(rng, P, S, K)
        sol = lp.solve(lo, hi, alpha, beta, cap)
        assert sol.status == "optimal"
        prog = lp.problem._cache.param_prog
        if first_prog is None:
            first_prog = prog
        assert prog is first_prog  # the canonicalization is cached, not rebuilt per call
        for j in range(P):
            grid = np.linspace(lo[j], hi[j], 20001)
            h = np.stack([envelope_eval(alpha[j, s], beta[j, s], grid) for s in range(S)])
            t = np.minimum(h, cap[j][:, None])
            obj = (t + lam * h).mean(axis=0)
            k = int(np.argmax(obj))
            lp_h = np.array([envelope_eval(alpha[j, s], beta[j, s], sol.u[j]) for s in range(S)])
            lp_obj = (np.minimum(lp_h, cap[j]) + lam * lp_h).mean()
            assert lo[j] - 1e-9 <= sol.u[j] <= hi[j] + 1e-9
            assert lp_obj >= obj[k] - 1e-5  # optimal up to the grid resolution
            assert np.isclose(sol.value[j], np.minimum(lp_h, cap[j]).mean(), atol=1e-5)
        # the solver's reported optimum is the objective recomputed independently at its point
        assert lp.problem.value == pytest.approx(
            sum(((np.minimum(
                np.array([envelope_eval(alpha[j, s], beta[j, s], sol.u[j]) for s in range(S)]),
                cap[j]) + lam * np.array(
                [envelope_eval(alpha[j, s], beta[j, s], sol.u[j]) for s in range(S)])).mean())
                for j in range(P)), abs=1e-5)


def test_lp_rejects_bad_sizes():
    with pytest.raises(InputError, match="P"):
        SurrogateLP(0, 3, 3)
