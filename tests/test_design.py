"""The hand designer (gaitopt.design): input checks, the disk cache, the search space, and
(slow) that the gait a design claims is reproduced by the kinematic closed loop."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import gaitopt.design as D
from gaitopt.core.hand import base_radius_window
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError


@pytest.mark.parametrize(("kw", "param"), [({"M": 7}, "M"), ({"M": 2}, "M"),
                                           ({"links": "long"}, "links"),
                                           ({"fingers": "robot"}, "fingers"),
                                           ({"mu_deg": 95.0}, "mu"), ({"a": -1.0}, "a"),
                                           ({"max_evals": -1}, "max_evals")])
def test_design_rejects_bad_input(kw: dict[str, object], param: str) -> None:
    args = {"a": 0.06, "b": 0.078, "mu_deg": 45.0, **kw}
    with pytest.raises(InputError) as e:
        D.design(cache=False, **args)  # type: ignore[arg-type]
    assert e.value.param == param


def test_search_space_stays_in_the_radius_window_and_the_link_bounds() -> None:
    shape = Ellipse(0.07, 0.077)
    rng = np.random.default_rng(3)
    for links in ("paper", "free"):
        dim = 2 * 3 - 1 + (2 if links == "free" else 0)
        for _ in range(20):
            x = rng.uniform(0, 1, dim)
            hand, psi, R, l1, l2 = D._hand_of(x, shape, 3, links, "default")
            lo, hi = base_radius_window(shape, l1, l2)
            assert all(lo - 1e-12 <= r <= hi + 1e-12 for r in R)
            assert np.allclose(np.hypot(*hand.base_positions.T), R)
            for k, p in enumerate(psi):
                assert abs(p - (90 + 120 * k)) <= D.ANGLE_SPREAD_DEG + 1e-9
            assert D.LINK_BOUNDS[0] * 0.02 - 1e-12 <= l1 <= D.LINK_BOUNDS[1] * 0.02 + 1e-12
            assert D.LINK_BOUNDS[0] * 0.01 - 1e-12 <= l2 <= D.LINK_BOUNDS[1] * 0.01 + 1e-12
            if links == "paper":
                assert (l1, l2) == (0.02, 0.01)
    # the evenly spaced start is the default hand's placement
    from gaitopt.core.hand import default_hand

    hand = D._hand_of(D._even_x(3, "paper"), shape, 3, "paper", "default")[0]
    np.testing.assert_allclose(hand.bases, default_hand(shape).bases, atol=1e-12)


def test_design_is_read_back_from_its_cache_without_a_search(tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch
                                                             ) -> None:
    monkeypatch.setenv("GAITOPT_DESIGN_CACHE", str(tmp_path))
    calls = {"n": 0}
    real = D._search_kernel

    def counting(*args: object, **kw: object) -> object:
        calls["n"] += 1
        return real(*args, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(D, "_search_kernel", counting)
    monkeypatch.setattr(D, "RADIUS_SCAN", (0.5,))
    monkeypatch.setattr(D, "RUN_KERNELS", ((1.5, 60),))  # a cheap "run" kernel for this test
    monkeypatch.setattr(D, "MARGIN_LADDER_DEG", ())
    d1 = D.design(0.06, 0.078, 45.0, max_evals=0, verify=False)
    n1 = calls["n"]
    assert n1 > 0
    files = list(tmp_path.glob("*.json"))
    assert len(files) == 1 and files[0].stem == D.cache_key(0.06, 0.078, 45.0, 3,
                                                             max_evals=0, verify=False)
    d2 = D.design(0.06, 0.078, 45.0, max_evals=0, verify=False)
    assert calls["n"] == n1  # read back, no search
    assert d2 == d1 and json.loads(files[0].read_text())["psi_deg"] == d1.psi_deg
    # other inputs, other key
    assert D.cache_key(0.06, 0.078, 44.0, 3) != D.cache_key(0.06, 0.078, 45.0, 3)
    assert D.cache_key(0.06, 0.078, 45.0, 4) != D.cache_key(0.06, 0.078, 45.0, 3)
    # a design's hand is rebuilt exactly from its JSON
    np.testing.assert_allclose(D.Design.from_json(d1.to_json()).hand().bases, d1.hand().bases)
    # the runner-up and why it lost are stated
    assert d1.runner_up is None or d1.runner_up["why_lost"]


def test_kernel_gait_walks_only_viable_states() -> None:
    from gaitopt.core.hand import default_hand
    from gaitopt.primitives.viability import viability_kernel

    shape = Ellipse(0.06, 0.078)
    k = viability_kernel(default_hand(shape), shape, 45.0, 1, n_u=60, n_phi=120, n_db=60,
                         robust=False)
    g = D.kernel_gait(k, rotation_deg=90.0)
    assert g["switches"] > 0 and g["rotation_deg"] >= 90.0
    assert all(s >= math.degrees(k.min_advance) - 1e-9 for s in g["steps_deg"])
    assert g["rotation_per_switch_deg"] == pytest.approx(g["rotation_deg"] / g["switches"])


@pytest.mark.slow
def test_designed_gait_is_reproduced_by_the_kinematic_closed_loop(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from gaitopt.sim.api import RunConfig, run

    monkeypatch.setenv("GAITOPT_DESIGN_CACHE", str(tmp_path))
    d = D.design(0.06, 0.078, 45.0, 3)
    assert d.scores["viable"] and d.gait["rotation_deg"] >= 720.0
    # the run's hand "designed" reads the design just cached
    rec = run(RunConfig(plant="kinematic", a=0.06, b=0.078, mu_deg=45.0, rotation_deg=720,
                        hand="designed", frames=False))
    s = rec.summary()
    assert s["works"] and s["net_rotation_deg"] >= 720 - 1e-6, s["stop_reason"]
    per_switch = s["net_rotation_deg"] / max(s["grasp_switches"], 1)
    # the claimed gait's rotation per switch is a model figure: the closed loop's LP may
    # choose differently, but it is the same order (measured: 5.7 claimed, 7.3 run)
    assert 0.5 * d.gait["rotation_per_switch_deg"] <= per_switch <= \
        2.0 * d.gait["rotation_per_switch_deg"]


def test_a_candidate_whose_closed_loop_fails_gives_way(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(D, "RADIUS_SCAN", (0.5,))
    monkeypatch.setattr(D, "RUN_KERNELS", ((1.5, 60),))
    monkeypatch.setattr(D, "MARGIN_LADDER_DEG", ())
    runs: list[tuple[float, ...]] = []

    def fake(cand: tuple[object, ...], *args: object) -> dict[str, object]:
        runs.append(tuple(cand[4]))  # type: ignore[arg-type]
        ok = len(runs) > 1  # the first candidate checked fails, the next works
        return {"works": ok, "net_rotation_deg": 720.0 if ok else 100.0, "grasp_switches": 9,
                "stop_reason": "rotation reached" if ok else "primitive failure",
                "failure": None if ok else "none_reachable: test"}

    monkeypatch.setattr(D, "_closed_loop", fake)
    d = D.design(0.06, 0.078, 45.0, max_evals=0, cache=False)
    checks = d.search["closed_loop_checks"]
    if len(checks) < 2:
        pytest.skip("only one viable candidate on the cheap grid")
    assert [c["works"] for c in checks] == [False, True]
    assert d.scores["closed_loop"].startswith("works")
    assert d.R_m == list(runs[1])
    assert d.runner_up is not None and "closed loop" in d.runner_up["why_lost"]
