"""Reports: Markdown summary (headline, Table II, success by cell, failures) and plots."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
import test_campaign_fixtures as fx
from hypothesis import given
from hypothesis import strategies as st

from gaitopt.campaign.expand import expand
from gaitopt.campaign.report import write_report
from gaitopt.campaign.run import run_campaign
from gaitopt.campaign.spec import override, parse_campaign
from gaitopt.campaign.table2 import TABLE2

ROOT = Path(__file__).resolve().parents[1]

MAP = """
[campaign]
name = "map"
runner = "test_campaign_fixtures:deterministic"

[fixed]
plant = "kinematic"

[grid]
mu_deg = [15, 25, 35, 45]
a = [0.05, 0.07]
b_over_a = [1.0, 1.2, 1.4]
primitives = ["ours", "paper"]
"""


@pytest.fixture(scope="module")
def db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A database with the Table II campaign and a small map, both run with the fixture."""
    path = tmp_path_factory.mktemp("report") / "r.db"
    text = (ROOT / "sims" / "table2.toml").read_text().replace(
        'runner = "gait"', 'runner = "test_campaign_fixtures:deterministic"')
    t2 = override(parse_campaign(text, "table2.toml"), ["plant=kinematic"])
    run_campaign(t2, path, workers=2, progress=False)
    run_campaign(parse_campaign(MAP), path, workers=2, progress=False)
    return path


def ref(**params: object) -> dict[str, object]:
    base = {"seed": 0, "controller": "gait_controller", "plant": "kinematic", "M": 3,
            "rotation_deg": 720.0}
    return fx.deterministic({**base, **params})


def test_table2_in_the_papers_format(db: Path, tmp_path: Path) -> None:
    md = write_report(db, tmp_path / "out", campaign="table2", plots=False).read_text()
    assert "## Table II" in md and "plant `kinematic`" in md
    lines = [ln for ln in md.splitlines() if ln.startswith("| 45, 35 | 0.065 | 1.25a |")]
    assert len(lines) == 1
    cols = [c.strip() for c in lines[0].strip("|").split("|")]
    want: list[str] = []
    for p in ("ours", "paper"):
        rs = [ref(mu_deg=mu, a=0.065, b_over_a=1.25, primitives=p) for mu in (45.0, 35.0)]
        want += [", ".join(f"{r['net_rotation_deg']:.1f}" for r in rs),
                 ", ".join(f"{r['sim_seconds']:.1f}" if r["works"] else "n/a" for r in rs),
                 ", ".join("Yes" if r["works"] else "No" for r in rs)]
    want += ["628.5, 234.9", "28.3, n/a", "Yes, No"]  # the paper's row
    assert cols[3:] == want
    body = [ln for ln in md.splitlines() if ln[:3] in ("| 2", "| 3", "| 4")
            and "a |" in ln]
    assert len(body) == len(TABLE2)  # one line per paper row


def test_headline_and_cell_rates_match_an_independent_count(db: Path, tmp_path: Path) -> None:
    md = write_report(db, tmp_path / "out", campaign="map", plots=False).read_text()
    spec = parse_campaign(MAP)
    runs = expand(spec)
    for p in ("ours", "paper"):
        n = sum(r.params["primitives"] == p for r in runs)
        k = sum(fx.deterministic(dict(r.params))["works"] for r in runs
                if r.params["primitives"] == p)
        assert f"| {p} | {n} | {k} | {k / n:.3f} | " in md
    # one line per (mu, a, b/a) cell, ours and paper side by side
    r_ours = fx.deterministic({"seed": 0, "plant": "kinematic", "mu_deg": 25.0, "a": 0.05,
                               "b_over_a": 1.2, "primitives": "ours"})
    r_paper = fx.deterministic({"seed": 0, "plant": "kinematic", "mu_deg": 25.0, "a": 0.05,
                                "b_over_a": 1.2, "primitives": "paper"})
    assert f"| 25 | 0.05 | 1.2 | {int(r_ours['works'])}/1 | {int(r_paper['works'])}/1 |" in md
    assert "## Why runs fail" in md and "assumption violation A4" in md


def test_plots_are_written_and_not_blank(db: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    md = write_report(db, out, campaign="map").read_text()
    for name in ("success_map.png", "rotation_per_switch.png", "net_rotation.png"):
        assert f"]({name})" in md
        img = mpimg.imread(out / name)
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200
        assert float(np.std(img[..., :3])) > 0.05  # drawn on, not an empty canvas


def test_report_cli(db: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from gaitopt.cli import main

    assert main(["report", str(db), "--out", str(tmp_path / "cli"), "--no-plots"]) == 0
    assert (tmp_path / "cli" / "report.md").exists()
    assert not list((tmp_path / "cli").glob("*.png"))
    capsys.readouterr()
    assert main(["report", str(tmp_path / "no.db")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "no such result database" in err


def test_friction_thresholds_against_brute_force(db: Path, tmp_path: Path) -> None:
    from gaitopt.campaign.report import friction_thresholds
    from gaitopt.campaign.store import Store

    with Store(db) as st:
        rows = [r for r in st.rows() if r["campaign"] == "map"]
    th = friction_thresholds(rows)
    mus = [15.0, 25.0, 35.0, 45.0]
    for a in (0.05, 0.07):
        for ba in (1.0, 1.2, 1.4):
            for p in ("ours", "paper"):
                works = {mu: fx.deterministic({"seed": 0, "plant": "kinematic", "mu_deg": mu,
                                               "a": a, "b_over_a": ba, "primitives": p})["works"]
                         for mu in mus}
                # brute force: the smallest mu such that all mu' >= mu work
                want = next((mu for mu in mus if all(works[m] for m in mus if m >= mu)), None)
                assert th[(a, ba)][p] == want
    md = write_report(db, tmp_path / "o", campaign="map", plots=False).read_text()
    assert "## Friction needed" in md


def test_failure_reasons_come_from_what_the_run_recorded() -> None:
    from gaitopt.campaign.report import _reason

    base = {"status": "ok", "works": False, "dropped": False, "assumption_violations": []}
    assert _reason({**base, "stop_reason": "primitive failure", "primitive_failures": [
        {"primitive": "finger_move", "detail": "lift finger 1: collides: 6 IPOPT ..."}]}) == \
        "stopped: primitive failure (finger_move: collides)"
    assert _reason({**base, "dropped": True, "drop_reason": "FC lost"}) == \
        "object dropped (FC lost)"
    assert _reason({**base, "assumption_violations": [{"clause": "A5"}]}) == \
        "assumption violation A5"
    assert _reason({**base, "status": "failed", "reason": "worker process died (SIGKILL)"}) \
        == "run failed: worker process died (SIGKILL)"


def test_failure_region_against_brute_force(db: Path, tmp_path: Path) -> None:
    from collections import Counter

    from gaitopt.campaign.report import failure_region, reason_label, succeeded
    from gaitopt.campaign.store import Store

    with Store(db) as st:
        rows = [r for r in st.rows() if r["campaign"] == "map"]
    reg = failure_region(rows, "ours", n_bands=2)
    assert reg is not None
    # 4 friction angles and 3 elongations split into 2 bands each, by grid value
    assert reg.mu_bands == [(15.0, 25.0), (35.0, 45.0)]
    assert reg.ba_bands == [(1.0, 1.2), (1.4, 1.4)]
    for i, (mlo, mhi) in enumerate(reg.mu_bands):
        for j, (blo, bhi) in enumerate(reg.ba_bands):
            inside = [r for r in rows if r["primitives"] == "ours"
                      and mlo <= r["mu_deg"] <= mhi and blo <= r["b_over_a"] <= bhi]
            fails = [r for r in inside
                     if not fx.deterministic({"seed": 0, "plant": "kinematic",
                                              **{k: r[k] for k in ("mu_deg", "a", "b_over_a",
                                                                   "primitives")}})["works"]]
            failed, n, why = reg.cells[(i, j)]
            assert (failed, n) == (len(fails), len(inside))
            assert why == Counter(reason_label(r) for r in inside if not succeeded(r))
    md = write_report(db, tmp_path / "o", campaign="map", plots=False).read_text()
    assert "## Where `ours` fails" in md and "## Where `paper` fails" in md
    reg3 = failure_region(rows, "ours")
    assert reg3 is not None
    failed, n, why = reg3.cells[(0, 2)]  # mu 15, b/a 1.4: nothing works there
    (top, count), = why.most_common(1)
    assert "| 15 | " in md and f"{failed}/{n}: {top} ({count})" in md


def test_headline_names_both_sets_and_cell_agreement(db: Path, tmp_path: Path) -> None:
    md = write_report(db, tmp_path / "o", campaign="map", plots=False).read_text()
    runs = expand(parse_campaign(MAP))
    works = {(r.params["mu_deg"], r.params["a"], r.params["b_over_a"], r.params["primitives"]):
             fx.deterministic(dict(r.params))["works"] for r in runs}
    cells = {k[:3] for k in works}
    both = sum(works[(*c, "ours")] and works[(*c, "paper")] for c in cells)
    only_o = sum(works[(*c, "ours")] and not works[(*c, "paper")] for c in cells)
    only_p = sum(works[(*c, "paper")] and not works[(*c, "ours")] for c in cells)
    assert (f"Cells run with both primitive sets: {len(cells)}; both succeed in {both}, only "
            f"`ours` in {only_o}, only `paper` in {only_p}, neither in "
            f"{len(cells) - both - only_o - only_p}") in md
    assert "Campaign `map`: 48 of 48 runs stored;" not in md  # no limits in MAP
    assert "Campaign `map`: 48 of 48 runs stored." in md
    assert "## Cost" in md and "| succeeded |" in md


def test_incomplete_campaign_is_flagged(tmp_path: Path) -> None:
    from gaitopt.campaign.spec import CampaignSpec

    spec = parse_campaign(MAP)
    part = CampaignSpec(**{**spec.__dict__, "grid": {**spec.grid, "mu_deg": (15.0,)}})
    db = tmp_path / "p.db"
    run_campaign(part, db, progress=False)
    from gaitopt.campaign.store import Store

    with Store(db) as st:  # the full campaign registered, a quarter of it run
        st.register_campaign("map", spec.as_dict(), len(expand(spec)))
    md = write_report(db, tmp_path / "o", plots=False).read_text()
    assert "Campaign `map`: 12 of 48 runs stored (INCOMPLETE" in md


def test_reason_labels_group_setup_errors_and_numbers() -> None:
    from gaitopt.campaign.report import reason_label

    base = {"status": "failed", "works": False}
    a = {**base, "reason": "InputError: initial_configuration: object='a=0.07, b=0.084, "
         "mu=15.0': fingers [0, 1] have no reachable force-closure grasp at the start"}
    b = {**base, "reason": "InputError: default_hand: shape=Ellipse(a=0.09, b=0.126): "
         "unreachable: a base clear of the swept disc (R >= 0.129 m) is too far"}
    assert reason_label(a) == ("setup (initial_configuration): fingers [#, #] have no "
                               "reachable force-closure grasp at the start")
    assert reason_label(b) == "setup (default_hand): unreachable"
    d1 = {"status": "ok", "works": False, "dropped": True,
          "drop_reason": "object centre drifted 19.47 mm > 5.0 mm"}
    d2 = {**d1, "drop_reason": "object centre drifted 7.30 mm > 5.0 mm"}
    assert reason_label(d1) == reason_label(d2) == "object dropped (object centre drifted # mm " \
        "> # mm)"
    t = {**base, "reason": "timeout: run exceeded 900 s (worker killed)"}
    assert reason_label(t) == "run failed: timeout: run exceeded # s (worker killed)"


def test_summary_json_carries_the_headline_and_regions(db: Path, tmp_path: Path) -> None:
    import json

    from gaitopt.campaign.report import failure_region, headline
    from gaitopt.campaign.store import Store

    write_report(db, tmp_path / "o", campaign="map", plots=False)
    got = json.loads((tmp_path / "o" / "summary.json").read_text())
    with Store(db) as st:
        rows = [r for r in st.rows() if r["campaign"] == "map"]
    assert got["headline"] == headline(rows)
    reg = failure_region(rows, "ours")
    assert reg is not None
    assert sum(c["failed"] for c in got["regions"]["ours"]) == sum(
        f for f, _, _ in reg.cells.values())
    n_fail = sum(not fx.deterministic(dict(r.params))["works"]
                 for r in expand(parse_campaign(MAP)) if r.params["primitives"] == "ours")
    assert sum(got["reasons"]["ours"].values()) == n_fail


def test_reason_labels_name_setup_errors_from_any_source() -> None:
    # RunConfig.from_dict's source is "run config" (a space), Finger Move's "FingerMove(ours)":
    # both used to fall through to the raw text instead of the "setup (...)" label
    from gaitopt.campaign.report import reason_label

    base = {"status": "failed", "works": False}
    r = {**base, "reason": "InputError: run config: hand='nope': unknown hand; valid: default, "
         "table2"}
    assert reason_label(r) == "setup (run config): unknown hand; valid"
    f = {**base, "reason": "InputError: FingerMove(ours): finger=7: must be < 3"}
    assert reason_label(f) == "setup (FingerMove(ours)): must be < #"
    n = {**base, "reason": "InputError: mu_deg=95: friction angle must be in (0, 90) degrees"}
    assert reason_label(n) == "setup (run config): friction angle must be in (#, #) degrees"


@given(st.lists(st.tuples(st.floats(-100, 100), st.floats(-100, 100)), min_size=1,
                max_size=20))
def test_rotation_per_switch_axes_hold_every_point(pts: list[tuple[float, float]]) -> None:
    """The pybullet map's one point of this plot was at x = -3 deg (a dropped object turned
    back); the old axes [0, 1.05 max] left it outside and the plot came out empty."""
    from gaitopt.campaign.report import square_limits

    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    lo, hi = square_limits(xs, ys)
    assert lo <= min(0.0, *xs, *ys) and max(0.0, *xs, *ys) < hi
    assert square_limits([-2.99], [5.49])[0] < -2.99  # the map's point


def test_hand_axis_gives_one_column_per_primitive_set_and_hand() -> None:
    from gaitopt.campaign.report import group, series_of

    rows = [{"mu_deg": 45.0, "a": 0.06, "b_over_a": 1.3, "primitives": "ours", "hand": h,
             "status": "ok", "works": h != "paper2012", "net_rotation_deg": 10.0}
            for h in ("paper2012", "designed", "designed_M4")]
    rows.append({"mu_deg": 45.0, "a": 0.06, "b_over_a": 1.3, "primitives": "ours",
                 "status": "ok", "works": True, "net_rotation_deg": 10.0})
    data = group(rows, ["mu_deg", "a", "b_over_a", "primitives", "hand"])
    assert data.primitives == ["ours", "ours/designed", "ours/designed_M4", "ours/paper2012"]
    # the hand does not split the cell: the four runs are side by side in one cell
    assert len(data.cells) == 1
    (cell,) = data.cells.values()
    assert set(cell) == set(data.primitives)
    assert series_of({"primitives": "paper", "hand": "default"}) == "paper"
