"""The FC grasp database: soundness by dense sampling, merged targets, coverage."""

import itertools
import math

import numpy as np
import pytest

from gaitopt.core.database import GraspDatabase, certify_rectangles
from gaitopt.core.fc import fc_inequalities, is_force_closure
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError

E = Ellipse(0.06, 0.078)  # Table II row 1: a = .06, b = 1.3a, mu = 45 deg


def _dense_check(db: GraspDatabase, per_side: int, n_random: int, seed: int = 0) -> int:
    """Every certified rectangle: a per_side x per_side grid including corners and edges, plus
    random interior points, all FC. Returns the number of points checked."""
    h = db.h
    ii, jj = np.nonzero(db.matrix)
    s = np.linspace(0.0, 1.0, per_side)
    g1 = (ii[:, None, None] + s[None, :, None]) * h
    g2 = (jj[:, None, None] + s[None, None, :]) * h
    g1, g2 = np.broadcast_arrays(g1, g2)
    assert np.all(is_force_closure(g1, g2, db.shape, db.mu_deg))
    rng = np.random.default_rng(seed)
    r1 = (ii[:, None] + rng.random((len(ii), n_random))) * h
    r2 = (jj[:, None] + rng.random((len(jj), n_random))) * h
    assert np.all(is_force_closure(r1, r2, db.shape, db.mu_deg))
    return g1.size + r1.size


@pytest.mark.parametrize(
    "a,k,mu,N",
    [(0.06, 1.3, 45.0, 64), (0.07, 1.1, 30.0, 64), (0.08, 1.0, 20.0, 32), (0.065, 1.25, 35.0, 128)],
)
def test_every_pair_in_every_rectangle_is_fc(a, k, mu, N):
    db = GraspDatabase(Ellipse(a, k * a), mu, N, n_grid=256)
    assert db.matrix.sum() > 0
    n = _dense_check(db, per_side=9, n_random=20)
    assert n > 10_000


def test_certification_is_not_trivially_conservative():
    # certified rectangles are nearly all rectangles whose dense sample is FC
    db = GraspDatabase(E, 45.0, 64, n_grid=256)
    h = db.h
    s = np.linspace(0, 1, 9)
    i, j = np.meshgrid(np.arange(64), np.arange(64), indexing="ij")
    u1 = (i[..., None, None] + s[:, None]) * h
    u2 = (j[..., None, None] + s[None, :]) * h
    sampled = np.all(is_force_closure(u1, u2, E, 45.0), axis=(-1, -2))
    assert np.all(db.matrix <= sampled)  # sound: never more than the sampling allows
    assert db.matrix.sum() >= 0.98 * sampled.sum()


def test_depth_zero_is_a_subset_and_deeper_finds_more():
    m0 = certify_rectangles(E, 45.0, 64, max_depth=0)
    m10 = certify_rectangles(E, 45.0, 64, max_depth=10)
    assert np.all(m0 <= m10) and m10.sum() > m0.sum()
    np.testing.assert_array_equal(m10, m10.T)


def test_targets_merge_exactly_the_rows():
    db = GraspDatabase(E, 45.0, 64, n_grid=256)
    two_pi = 2 * math.pi
    for i in range(db.N):
        idx = set(db.target_indices(i).tolist())
        covered = set()
        ranges = db.targets(i)
        for lo, hi in ranges:
            assert 0.0 <= lo < hi <= two_pi + 1e-12
            first, last = round(lo / db.h), round(hi / db.h) - 1
            covered |= set(range(first, last + 1))
        assert covered == idx
        # maximal: consecutive ranges do not touch (except across the 2 pi split)
        for (_, hi), (lo2, _) in itertools.pairwise(ranges):
            assert lo2 > hi + 1e-12
        # every interval of the paper's ellipse has targets for mu = 45 deg
        assert ranges
    # index_of / is_fc_pair
    assert db.index_of(0.0) == 0 and db.index_of(two_pi - 1e-9) == 63 and db.index_of(-1e-9) == 63
    u1, u2 = 0.5 * db.h, math.pi
    assert db.is_fc_pair(u1, u2) == bool(db.matrix[0, db.index_of(u2)])


def test_wrapping_ranges_are_split():
    db = GraspDatabase(E, 45.0, 64, n_grid=256)
    # start intervals near u = pi have targets around u = 0 = 2 pi
    k = db.index_of(math.pi)
    ranges = db.targets(k)
    assert any(hi == pytest.approx(2 * math.pi) for _, hi in ranges)
    assert any(lo == 0.0 for lo, _ in ranges)


def test_coverage_rises_and_reaches_095_at_256():
    cov = {}
    for N in (32, 64, 128, 256):
        db = GraspDatabase(E, 45.0, N, n_grid=1024)
        cov[N] = db.coverage
    assert cov[32] < cov[64] < cov[128] < cov[256] <= 1.0 + 2e-3
    assert cov[256] >= 0.95
    # the FC region estimate itself against an independent (finer, offset) grid
    fine = 1536
    u = (np.arange(fine) + 0.25) * (2 * math.pi / fine)
    frac = np.mean([np.all(fc_inequalities(x, u, E, 45.0) > 0, axis=-1).mean() for x in u[::8]])
    assert db.fc_fraction == pytest.approx(frac, abs=3e-3)


@pytest.mark.parametrize(
    "kw,param",
    [({"N": 0}, "N"), ({"N": 2.5}, "N"), ({"mu_deg": 95.0}, "mu_deg"), ({"mu_deg": 0.0}, "mu_deg")],
)
def test_bad_database_input(kw, param):
    args = {"mu_deg": 45.0, "N": 64, **kw}
    with pytest.raises(InputError) as ei:
        GraspDatabase(E, args["mu_deg"], args["N"])
    assert ei.value.param == param


def test_dense_check_catches_an_unsound_certificate(monkeypatch):
    # with a zero Lipschitz constant only cell centres would be checked: rectangles crossing the
    # FC boundary slip in, and the dense sampling must catch them
    import gaitopt.core.database as dbmod

    monkeypatch.setattr(dbmod, "fc_lipschitz", lambda shape, mu: (0.0, 0.0))
    bad = GraspDatabase(E, 45.0, 64, max_depth=0, n_grid=256)
    with pytest.raises(AssertionError):
        _dense_check(bad, per_side=9, n_random=0)


@pytest.mark.parametrize("mu", [20.0, 35.0, 45.0])
def test_fc_area_of_a_circle_is_analytic(mu):
    # circle: FC iff |u2 - u1 - pi| < 2 mu (mod 2 pi), so the FC fraction of the torus is
    # 4 mu / (2 pi) with mu in radians; rectangles never exceed it
    db = GraspDatabase(Ellipse(0.08, 0.08), mu, 128, n_grid=1024)
    exact = 4 * math.radians(mu) / (2 * math.pi)
    assert db.fc_fraction == pytest.approx(exact, abs=2e-3)
    assert db.rectangle_fraction <= exact
    assert db.rectangle_fraction / exact > 0.9


@pytest.mark.parametrize("k", [1.0, 1.3])
def test_database_is_scale_invariant_down_to_tiny_and_up_to_huge_objects(k):
    # FC depends only on the shape, not its size. Before the fix, a = 1e300 overflowed in the
    # tangent norm and in the Lipschitz bound (R^2), a = 1e-200 underflowed: 0 rectangles,
    # coverage 0, silently.
    ref = GraspDatabase(Ellipse(0.06, k * 0.06), 40.0, 32, n_grid=128)
    assert ref.matrix.sum() > 0
    for scale in (1e-200, 1e300):
        with np.errstate(all="raise"):  # and no overflow / invalid value on the way
            db = GraspDatabase(Ellipse(scale, k * scale), 40.0, 32, n_grid=128)
            np.testing.assert_array_equal(db.matrix, ref.matrix)
            assert db.coverage == pytest.approx(ref.coverage, abs=1e-12)


def test_refinement_work_is_bounded_and_stays_sound(monkeypatch):
    # near mu = 90 deg the FC region hugs the diagonal, where the g_k vanish quadratically:
    # before the budget, N = 1024 at mu = 89.999 ran 4.5 minutes and was killed (memory)
    import gaitopt.core.database as dbmod

    sizes: list[int] = []
    real = dbmod.fc_inequalities

    def counting(u1, u2, shape, mu):
        sizes.append(int(np.broadcast(np.asarray(u1), np.asarray(u2)).size))
        return real(u1, u2, shape, mu)

    monkeypatch.setattr(dbmod, "fc_inequalities", counting)
    small = certify_rectangles(E, 89.9, 64, max_cells=4096)
    assert len(sizes) > 2 and max(sizes[1:]) <= 4096  # every refinement level within budget
    sizes.clear()
    full = certify_rectangles(E, 89.9, 64)
    assert max(sizes[1:]) > 4096  # the budget really cut work here
    # conservative: a subset of the unbudgeted certificate, and still sound by dense sampling
    assert np.all(small <= full) and small.sum() > 0.7 * full.sum()
    ii, jj = np.nonzero(small)
    s = np.linspace(0.0, 1.0, 9)
    h = 2 * math.pi / 64
    u1 = (ii[:, None, None] + s[None, :, None]) * h
    u2 = (jj[:, None, None] + s[None, None, :]) * h
    assert np.all(is_force_closure(*np.broadcast_arrays(u1, u2), E, 89.9))
