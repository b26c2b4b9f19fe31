"""The Grasp Select speed-ups change no answers: the chunked limit march against a whole-grid
reference (the algorithm before the speed-up, restated here), per-point elbows against
per-branch calls, and the exact-size LP against the padded one."""

import math

import numpy as np
import pytest
from test_prim_helpers import setup

from gaitopt.primitives.common import placement_feasible
from gaitopt.primitives.limits import finger_margins, rotation_until_limit
from gaitopt.primitives.surrogate import concave_envelope, envelope_eval, shared_lp


def _whole_grid_rotation(hand, i, elbow, u, phi0, d, a, b, c, horizon, refine=6):
    """Reference: every grid point evaluated at once, then the same bisection (1-D inputs)."""
    step = math.radians(2.0)
    ks = np.minimum(np.arange(int(np.ceil(horizon / step)) + 1) * step, horizon)
    out = np.empty(len(u))
    for n in range(len(u)):
        m = finger_margins(hand, i, elbow[n], u[n], phi0[n] + d * ks, a[n], b[n], c[n]).total
        bad = np.nonzero(m < 0)[0]
        if not bad.size:
            out[n] = horizon
            continue
        k = bad[0]
        if k == 0:
            out[n] = 0.0
            continue
        lo, hi, m_lo, m_hi = ks[k - 1], ks[k], m[k - 1], m[k]
        for _ in range(refine):
            mid = 0.5 * (lo + hi)
            mm = float(finger_margins(hand, i, elbow[n], u[n], phi0[n] + d * mid, a[n], b[n],
                                      c[n]).total)
            if mm < 0:
                hi, m_hi = mid, mm
            else:
                lo, m_lo = mid, mm
        out[n] = lo + min(max(m_lo / max(m_lo - m_hi, 1e-300), 0.0), 1.0) * (hi - lo)
    return out


@pytest.mark.parametrize("finger,direction", [(0, 1), (1, -1), (2, 1)])
def test_chunked_march_equals_the_whole_grid(finger, direction):
    shape, hand, _ = setup()
    rng = np.random.default_rng(finger)
    # contacts the finger can hold at the start (else the answer is trivially 0)
    u_all = rng.uniform(0, 2 * np.pi, 4000)
    e_all = rng.choice([-1.0, 1.0], 4000)
    phi = float(rng.uniform(0, 2 * np.pi))
    ok = finger_margins(hand, finger, e_all, u_all, phi, shape.a, shape.b).total > 0
    u, e = u_all[ok][:60], e_all[ok][:60]
    assert len(u) >= 20
    n = len(u)
    phi0 = phi + 0.01 * rng.standard_normal(n)
    a = shape.a * (1 + 0.01 * rng.standard_normal(n))
    b = shape.b * (1 + 0.01 * rng.standard_normal(n))
    c = 1e-3 * rng.standard_normal((n, 2))
    hz = math.radians(150.0)
    got = rotation_until_limit(hand, finger, e, u, phi0, direction, a, b, c, horizon=hz)
    want = _whole_grid_rotation(hand, finger, e, u, phi0, direction, a, b, c, hz)
    assert np.allclose(got, want, rtol=0, atol=1e-12)
    assert np.any((want > 0) & (want < hz))  # some limits really are met inside the horizon
    # per-point elbows equal per-branch calls (broadcast with a scenario axis, too)
    for sign in (1, -1):
        sel = e == sign
        one = rotation_until_limit(hand, finger, sign, u[sel][None, :], phi0[:2, None],
                                   direction, a[:2, None], b[:2, None], c[:2, None, :],
                                   horizon=hz)
        arr = rotation_until_limit(hand, finger, e[sel][None, :], u[sel][None, :],
                                   phi0[:2, None], direction, a[:2, None], b[:2, None],
                                   c[:2, None, :], horizon=hz)
        assert one.shape == (2, int(sel.sum())) and np.array_equal(one, arr)


def test_placement_feasible_with_per_point_elbows_equals_per_branch():
    from test_prim_helpers import limit_states

    shape, hand, _ = setup()
    ls = limit_states(6)[1]
    ug = np.linspace(0, 2 * np.pi, 361)[:-1]
    both, th = placement_feasible(hand, shape, ls.state, ls.aux, np.repeat([1.0, -1.0], 360),
                                  np.concatenate([ug, ug]), [ls.stay, ls.release], 5e-4)
    for k, e in enumerate((1, -1)):
        ok, th_e = placement_feasible(hand, shape, ls.state, ls.aux, e, ug,
                                      [ls.stay, ls.release], 5e-4)
        assert np.array_equal(ok, both[k * 360:(k + 1) * 360])
        assert np.array_equal(np.isnan(th_e), np.isnan(th[k * 360:(k + 1) * 360]))
    assert both.any() and not both.all()


def test_exact_size_lp_has_the_padded_lps_optimum():
    rng = np.random.default_rng(3)
    S, K, P = 8, 8, 6
    big = shared_lp(P, S, K)
    for n in (1, 2, 3):
        lo = rng.uniform(0, 3, n)
        hi = lo + rng.uniform(0.1, 1.0, n)
        alpha = np.zeros((P, S, K))
        beta = np.zeros((P, S, K))
        cap = np.zeros((P, S))
        for j in range(n):
            ug = np.linspace(lo[j], hi[j], 25)
            for s in range(S):
                r = np.maximum(0.0, 1.0 - (ug - rng.uniform(lo[j], hi[j])) ** 2 * 4) \
                    + 0.05 * rng.random(25)
                al, be = concave_envelope(ug, r, K)
                alpha[j, s, : al.size], beta[j, s, : al.size] = al, be
                alpha[j, s, al.size:], beta[j, s, al.size:] = al[-1], be[-1]
            cap[j] = rng.uniform(0.3, 1.2, S)
        lo_p = np.zeros(P)
        hi_p = np.zeros(P)
        lo_p[:n], hi_p[:n] = lo, hi
        ref = big.solve(lo_p, hi_p, alpha, beta, cap)
        got = shared_lp(n, S, K).solve(lo, hi, alpha[:n], beta[:n], cap[:n])
        assert got.status == "optimal" and ref.status == "optimal"
        assert np.allclose(got.value, ref.value[:n], atol=1e-6)
        # the exact-size optimum attains the padded optimum's value in the true objective
        for j in range(n):
            h = np.array([envelope_eval(alpha[j, s], beta[j, s], got.u[j]) for s in range(S)])
            assert float(np.mean(np.minimum(h, cap[j]))) == pytest.approx(ref.value[j], abs=1e-6)
    assert shared_lp(2, S, K) is shared_lp(2, S, K)


# ---------------------------------------------------------------------------------------------
# the fast path (gaitopt.primitives.grasp_select.FAST) against the reference path


@pytest.mark.parametrize("n", [1, 3, 8, 40, 300])
def test_batched_march_and_bisection_tree_equal_the_plain_schedule(n):
    """``batch`` only changes how many numpy calls the march and the bisection take: bit for
    bit the numbers of the plain schedule (``batch=0``: chunks of 4 doubling, one bisection
    level per call), for few points (one call for the grid, all six levels in one tree) and
    many (several chunks, sequential levels)."""
    shape, hand, _ = setup()
    rng = np.random.default_rng(n)
    S = 8
    phi = 0.3 + 0.01 * rng.standard_normal(S)
    a = shape.a * (1 + 0.01 * rng.standard_normal(S))
    b = shape.b * (1 + 0.01 * rng.standard_normal(S))
    c = 1e-3 * rng.standard_normal((S, 2))
    inside = 0
    for finger, d in ((0, 1), (1, -1), (2, 1)):
        # contacts the finger holds at the start, plus one it cannot (rotation 0)
        u_all = rng.uniform(0, 2 * np.pi, 4000)
        e_all = rng.choice([-1.0, 1.0], 4000)
        ok = finger_margins(hand, finger, e_all, u_all, 0.3, shape.a, shape.b).total > 0
        u = np.concatenate([u_all[ok][: max(n - 1, 1)], u_all[~ok][:1]])[:n]
        e = np.concatenate([e_all[ok][: max(n - 1, 1)], e_all[~ok][:1]])[:n]
        for hz in (math.radians(150.0), math.radians(37.3), math.pi):
            args = (hand, finger, e[None, :], u[None, :], phi[:, None], d, a[:, None],
                    b[:, None], c[:, None, :])
            ref = rotation_until_limit(*args, horizon=hz, batch=0)
            for batch in (None, 64, 4096):
                got = rotation_until_limit(*args, horizon=hz, batch=batch)
                assert np.array_equal(got, ref)
            one = rotation_until_limit(hand, finger, e, u, 0.3, d, shape.a, shape.b,
                                       (0.0, 0.0), horizon=hz)
            assert np.array_equal(one, rotation_until_limit(
                hand, finger, e, u, 0.3, d, shape.a, shape.b, (0.0, 0.0), horizon=hz, batch=0))
            inside += int(np.sum((ref > 0) & (ref < hz)))
    assert inside >= 3  # limits are met inside the horizon (brackets were bisected)


def test_direct_clarabel_solve_equals_the_cvxpy_resolve():
    """:class:`DirectLP` (Clarabel on cvxpy's cached canonicalization) returns the cvxpy
    re-solve's optimum bit for bit, including the zero-width padded slots."""
    from gaitopt.primitives.grasp_select import direct_lp

    rng = np.random.default_rng(5)
    S, K = 8, 8
    for P in (1, 2, 4):
        lp = shared_lp(P, S, K)
        fast = direct_lp(lp)
        assert fast is not None and fast.matches_cvxpy(trials=1, seed=1)
        for _ in range(6):
            lo = rng.uniform(0, 3, P)
            hi = lo + np.where(rng.random(P) < 0.2, 0.0, rng.uniform(0.05, 1.0, P))
            alpha = np.zeros((P, S, K))
            beta = np.zeros((P, S, K))
            for j in range(P):
                ug = np.linspace(lo[j], hi[j] + 1e-9, 20)
                for s in range(S):
                    r = np.maximum(0.0, 1.0 - (ug - rng.uniform(lo[j], hi[j] + 1e-9)) ** 2 * 4)
                    al, be = concave_envelope(ug, r + 0.05 * rng.random(20), K)
                    alpha[j, s, : al.size], beta[j, s, : al.size] = al, be
                    alpha[j, s, al.size:], beta[j, s, al.size:] = al[-1], be[-1]
            cap = rng.uniform(0.05, 1.2, (P, S))
            ref = lp.solve(lo, hi, alpha, beta, cap)
            got = fast.solve(lo, hi, alpha, beta, cap)
            assert got.status == ref.status == "optimal"
            assert np.array_equal(got.u, ref.u) and np.array_equal(got.value, ref.value)


_TIMING = {"solve_ms", "compile_ms", "total_ms", "kernel_build_s"}


def _outcome(got):
    from gaitopt.primitives.state import GraspChoice

    if isinstance(got, GraspChoice):
        info = {k: v for k, v in got.info.items() if k not in _TIMING}
        return ("choice", got.aux, got.stay, got.release, got.elbow, got.u,
                got.predicted_rotation, got.alternatives, info, tuple(got.point),
                tuple(got.theta_target))
    return ("fail", got.reason, got.detail)


def _same(x, y):
    if isinstance(x, float | np.floating):
        return x == y or abs(float(x) - float(y)) <= 1e-9
    if isinstance(x, tuple | list):
        return len(x) == len(y) and all(_same(p, q) for p, q in zip(x, y, strict=True))
    if isinstance(x, dict):
        return x.keys() == y.keys() and all(_same(x[k], y[k]) for k in x)
    return x == y


def _both_paths(monkeypatch, fn):
    """``fn()`` on the fast path and on the reference path (``FAST`` off, plain march)."""
    from gaitopt.primitives import grasp_select, limits

    fast = fn()
    with monkeypatch.context() as m:
        m.setattr(grasp_select, "FAST", False)
        m.setattr(limits, "BATCH", 0)
        ref = fn()
    return fast, ref


@pytest.mark.parametrize("name", ["ours", "ours_viable"])
def test_fast_path_selects_what_the_reference_path_selects(monkeypatch, name):
    """Same choices (u to 1e-9 rad, elbow, roles, predicted rotation, alternatives and their
    order, info) or the same failure, with and without a required rotation."""
    from test_prim_helpers import limit_states

    from gaitopt.core.hand import default_hand
    from gaitopt.core.shapes import Ellipse
    from gaitopt.primitives import GRASP_SELECT
    from gaitopt.primitives.state import GraspChoice
    from gaitopt.sim.prims import RESAMPLE_DEG

    if name == "ours":
        shape, hand, db = setup()
        sel = GRASP_SELECT.get(name)(hand, shape, 45.0, database=db)
        states = limit_states(16)
    else:
        # the kernel of tests/test_prim_viable.py (process-cached)
        shape = Ellipse(0.06, 0.078)
        hand = default_hand(shape, 3)
        sel = GRASP_SELECT.get(name)(hand, shape, 45.0, limit_early=math.radians(1.5),
                                     resample=math.radians(RESAMPLE_DEG))
        states = limit_states(16, 0.06, 1.3, 45.0, seed=2)
    choices = 0
    for ls in states:
        for mr in (None, math.radians(8.0)):
            fast, ref = _both_paths(monkeypatch, lambda ls=ls, mr=mr: sel.select(
                ls.state, ls.stay, ls.aux, ls.direction, min_rotation=mr))
            assert _same(_outcome(fast), _outcome(ref)), (ls, mr)
            choices += isinstance(fast, GraspChoice)
            if isinstance(fast, GraspChoice) and name == "ours":
                assert fast.info["compile_ms"] == 0.0  # no recompilation on either path
    assert choices >= 10
