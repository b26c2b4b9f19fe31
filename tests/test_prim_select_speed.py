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
