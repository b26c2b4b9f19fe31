"""Campaign files: validation (one line naming the key and the problem), expansion, run keys."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gaitopt.campaign.expand import canonical_json, expand, run_key
from gaitopt.campaign.spec import load_campaign, override, parse_campaign
from gaitopt.campaign.table2 import TABLE2, table2_cells
from gaitopt.errors import InputError, SourceError

ROOT = Path(__file__).resolve().parents[1]

HEAD = '[campaign]\nname = "t"\nrunner = "gait"\n'


def err(text: str) -> SourceError:
    with pytest.raises(SourceError) as info:
        parse_campaign(text, "c.toml")
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("c.toml:")
    return info.value


# ----------------------------------------------------------------------------- malformed files


def test_toml_syntax_error_gives_line_and_column() -> None:
    e = err(HEAD + "[grid]\nmu_deg = = [30, 40]\n")
    assert "c.toml:5:10: TOML syntax error: Invalid value" in str(e)
    e = err(HEAD + "[grid]\nmu_deg = [30, 40\n")
    assert "TOML syntax error: Unclosed array at end of file" in str(e)
    assert e.line == 5


def test_unknown_axis_suggests_close_match() -> None:
    e = err(HEAD + "[grid]\nmu_dg = [30, 40]\n")
    assert "[grid] mu_dg: unknown key; did you mean 'mu_deg'?" in str(e)
    assert (e.line, e.col) == (5, 1)


def test_unknown_campaign_key_suggests_close_match() -> None:
    e = err('[campaign]\nname = "t"\nrunner = "gait"\ntimout_s = 3\n[grid]\nmu_deg = [1]\n')
    assert "[campaign] timout_s: unknown key; did you mean 'timeout_s'?" in str(e)
    assert e.line == 4


def test_unknown_table_suggests_close_match() -> None:
    e = err(HEAD + "[gird]\nmu_deg = [30]\n")
    assert "gird: unknown table; did you mean 'grid'?" in str(e)
    assert e.line == 4


def test_wrong_type_names_key_and_type() -> None:
    e = err(HEAD + '[fixed]\na = "big"\n[grid]\nmu_deg = [30]\n')
    assert "[fixed] a: expected a number, got string 'big'" in str(e)
    assert e.line == 5


def test_grid_axis_must_be_a_list() -> None:
    e = err(HEAD + "[grid]\nmu_deg = 30\n")
    assert "[grid] mu_deg: expected an array of values, got integer 30" in str(e)


def test_empty_range() -> None:
    e = err(HEAD + "[sample]\nn = 4\nmu_deg = {uniform = [45, 15]}\n")
    assert "[sample] mu_deg: empty range [45, 15]" in str(e)
    assert e.line == 6


def test_empty_grid_list() -> None:
    e = err(HEAD + "[grid]\nmu_deg = []\n")
    assert "[grid] mu_deg: empty list" in str(e)


@pytest.mark.parametrize(("line", "expect"), [
    ("mu_deg = [95]", "[grid] mu_deg: bad value 95: must lie in (0, 90)"),
    ('primitives = ["mine"]', "[grid] primitives: bad value 'mine': must be one of ours, paper"),
    ("b_over_a = [0.8]", "[grid] b_over_a: bad value 0.8: must be >= 1"),
    ("M = [3.5]", "[grid] M: expected an integer, got float 3.5"),
    ("mu_deg = [30, 30.0]", "[grid] mu_deg: duplicate value 30.0"),
])
def test_bad_values(line: str, expect: str) -> None:
    assert expect in str(err(HEAD + "[grid]\n" + line + "\n"))


def test_missing_required_key() -> None:
    e = err('[campaign]\nname = "t"\n[grid]\nmu_deg = [30]\n')
    assert "[campaign]: missing required key 'runner'" in str(e)
    assert e.line == 1


def test_axis_set_twice() -> None:
    e = err(HEAD + "[fixed]\nmu_deg = 30\n[grid]\nmu_deg = [30, 40]\n")
    assert "[grid] mu_deg: also set in [fixed]" in str(e)
    assert e.line == 7


def test_bad_cell_is_numbered() -> None:
    e = err(HEAD + "[[cell]]\nmu_deg = 30\n[[cell]]\nmu_deg = -4\n")
    assert "[[cell]] #2 mu_deg: bad value -4" in str(e)
    assert e.line == 7


def test_bad_seed_and_sample_n() -> None:
    assert "[campaign] seed: expected an integer >= 0, got -1" in str(
        err('[campaign]\nname = "t"\nrunner = "gait"\nseed = -1\n[grid]\nmu_deg = [1]\n'))
    assert "[sample] n: expected an integer >= 1, got 0" in str(
        err(HEAD + "[sample]\nn = 0\nmu_deg = {uniform = [1, 2]}\n"))


def test_uniform_on_a_string_axis_is_refused() -> None:
    e = err(HEAD + '[sample]\nn = 2\nplant = {uniform = [1.0, 2.0]}\n')
    assert "[sample] plant: uniform needs a float axis" in str(e)


def test_missing_file() -> None:
    with pytest.raises(SourceError, match="campaign file not found"):
        load_campaign("/nonexistent/c.toml")


def test_cli_prints_one_line_and_exits_2(tmp_path: Path) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(HEAD + "[grid]\nmu_dg = [30]\n")
    p = subprocess.run([sys.executable, "-m", "gaitopt", "campaign", str(f), "--db",
                        str(tmp_path / "x.db")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert "Traceback" not in p.stderr
    assert f"{f}:5:1: [grid] mu_dg: unknown key; did you mean 'mu_deg'?" in lines[0]


def test_cli_unknown_runner_lists_valid(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from gaitopt.cli import main

    f = tmp_path / "r.toml"
    f.write_text('[campaign]\nname = "t"\nrunner = "gaitt"\n[grid]\nmu_deg = [30]\n')
    assert main(["campaign", str(f), "--db", str(tmp_path / "x.db")]) == 2
    err_text = capsys.readouterr().err.strip()
    assert len(err_text.splitlines()) == 1
    assert "campaign runner='gaitt': unknown campaign runner; valid: " in err_text
    assert "gait" in err_text.rsplit("valid: ", 1)[1].split(", ")


def test_override_fixes_an_axis() -> None:
    spec = parse_campaign(HEAD + '[grid]\nplant = ["kinematic", "pybullet"]\nmu_deg = [30, 40]\n')
    assert len(expand(spec)) == 4
    s2 = override(spec, ["plant=kinematic"])
    runs = expand(s2)
    assert len(runs) == 2
    assert all(r.params["plant"] == "kinematic" for r in runs)
    with pytest.raises(InputError, match="did you mean 'plant'"):
        override(spec, ["plnt=kinematic"])
    with pytest.raises(InputError, match="must be one of kinematic, pybullet"):
        override(spec, ["plant=mujoco"])


# ----------------------------------------------------------------------------- expansion, keys


def test_run_key_is_sha256_of_canonical_json() -> None:
    params = {"mu_deg": 30.0, "a": 0.07, "seed": 0}
    text = json.dumps({"params": {"a": 0.07, "mu_deg": 30.0, "seed": 0}, "runner": "gait"},
                      separators=(",", ":"))
    assert run_key("gait", params) == hashlib.sha256(text.encode()).hexdigest()[:16]


def test_keys_do_not_depend_on_how_the_file_is_written() -> None:
    a = parse_campaign(HEAD + '[grid]\nmu_deg = [30, 45]\nprimitives = ["ours", "paper"]\n'
                       "[fixed]\na = 0.07\n")
    b = parse_campaign(HEAD + "[fixed]\na = 7e-2\n[grid]\nprimitives = [\"ours\", \"paper\"]\n"
                       "mu_deg = [30.0, 45.0]\n")
    assert {r.key for r in expand(a)} == {r.key for r in expand(b)}


def test_grid_order_is_cartesian_product_last_axis_fastest() -> None:
    spec = parse_campaign(HEAD + '[grid]\nmu_deg = [30, 45]\nprimitives = ["ours", "paper"]\n'
                          "[[cell]]\na = 0.06\n[[cell]]\na = 0.08\n")
    got = [(r.params["a"], r.params["mu_deg"], r.params["primitives"]) for r in expand(spec)]
    want = list(itertools.product([0.06, 0.08], [30.0, 45.0], ["ours", "paper"]))
    assert got == want
    assert [r.index for r in expand(spec)] == list(range(8))


def test_sample_matches_numpy_default_rng() -> None:
    spec = parse_campaign('[campaign]\nname = "s"\nrunner = "gait"\nseed = 7\n[sample]\nn = 5\n'
                          "mu_deg = {uniform = [15, 45]}\nM = {integers = [3, 4]}\n"
                          'primitives = {choice = ["ours", "paper"]}\n')
    rng = np.random.default_rng(7)  # axes drawn in sorted order: M, mu_deg, primitives
    m = rng.integers(3, 5, size=5)
    mu = rng.uniform(15, 45, size=5)
    pr = rng.integers(0, 2, size=5)
    runs = expand(spec)
    assert [r.params["M"] for r in runs] == [int(v) for v in m]
    assert [r.params["mu_deg"] for r in runs] == [float(v) for v in mu]
    assert [r.params["primitives"] for r in runs] == [["ours", "paper"][int(i)] for i in pr]
    assert all(r.params["seed"] == 7 for r in runs)


@given(lo=st.floats(1, 80), width=st.floats(0.01, 9), seed=st.integers(0, 2**31),
       n=st.integers(1, 30))
def test_sample_is_reproducible_and_in_range(lo: float, width: float, seed: int, n: int) -> None:
    hi = lo + width
    text = (f'[campaign]\nname = "s"\nrunner = "gait"\nseed = {seed}\n[sample]\nn = {n}\n'
            f"mu_deg = {{uniform = [{lo!r}, {hi!r}]}}\n")
    runs = expand(parse_campaign(text))
    again = expand(parse_campaign(text))
    assert [r.key for r in runs] == [r.key for r in again]
    assert len(runs) == n
    assert all(lo <= float(r.params["mu_deg"]) < hi for r in runs)


@given(st.dictionaries(st.sampled_from(["mu_deg", "a", "b_over_a", "M", "seed"]),
                       st.integers(0, 50), min_size=1))
def test_run_key_ignores_dict_order(params: dict[str, int]) -> None:
    reversed_params = dict(reversed(list(params.items())))
    assert run_key("gait", params) == run_key("gait", reversed_params)
    assert run_key("gait", params) != run_key("other", params)
    assert canonical_json(params) == canonical_json(reversed_params)


def test_identical_runs_are_refused() -> None:
    with pytest.raises(SourceError, match="identical parameters"):
        # the second cell sets the campaign's own seed explicitly: the same run twice
        expand(parse_campaign(HEAD + "[[cell]]\nM = 3\n[[cell]]\nM = 3\nseed = 0\n"))
    e = err(HEAD + "[[cell]]\nmu_deg = 30\nM = 3\n[[cell]]\nM = 3\nmu_deg = 30.0\n")
    assert "[[cell]] #2: duplicate of cell #1" in str(e)


# ----------------------------------------------------------------------------- shipped files


def test_table2_file_covers_every_cell_of_the_paper_with_both_primitive_sets() -> None:
    runs = expand(load_campaign(ROOT / "sims" / "table2.toml"))
    got = {(r.params["mu_deg"], r.params["a"], r.params["b_over_a"], r.params["primitives"])
           for r in runs}
    cells = {(mu, row.a, row.b_over_a) for row in TABLE2 for mu in row.mu_deg}
    assert len(cells) == 10 == len(table2_cells())
    assert got == {(*c, p) for c in cells for p in ("ours", "paper")}
    assert len(runs) == 20
    assert all(r.params["controller"] == "gait_controller" for r in runs)


def test_robustness_file_spans_the_requested_region() -> None:
    runs = expand(load_campaign(ROOT / "sims" / "robustness.toml"))
    cells = {(r.params["mu_deg"], r.params["a"], r.params["b_over_a"]) for r in runs}
    assert len(cells) >= 500
    mus, as_, bas = zip(*cells, strict=True)
    assert (min(mus), max(mus)) == (15.0, 45.0)
    assert (min(as_), max(as_)) == (0.05, 0.09)
    assert math.isclose(min(bas), 1.0) and math.isclose(max(bas), 1.4)
    for c in cells:
        assert {r.params["primitives"] for r in runs
                if (r.params["mu_deg"], r.params["a"], r.params["b_over_a"]) == c} == {"ours",
                                                                                      "paper"}
    assert {r.params["plant"] for r in runs} == {"pybullet"}


@pytest.mark.parametrize("name, plant, goal", [("robustness", "pybullet", 45.0),
                                               ("robustness_kinematic", "kinematic", 360.0)])
def test_robustness_maps_are_sized_and_shuffled(name: str, plant: str, goal: float) -> None:
    spec = load_campaign(ROOT / "sims" / f"{name}.toml")
    runs = expand(spec)
    assert len({(r.params["mu_deg"], r.params["a"], r.params["b_over_a"]) for r in runs}) >= 500
    assert {r.params["plant"] for r in runs} == {plant}
    assert {r.params["rotation_deg"] for r in runs} == {goal}
    assert spec.order == "shuffled" and spec.cpu_limit_s is not None
    assert spec.timeout_s is not None and spec.timeout_s > spec.cpu_limit_s


def test_pilot_samples_the_robustness_ranges() -> None:
    runs = expand(load_campaign(ROOT / "sims" / "pilot.toml"))
    assert len(runs) == 40
    assert all(15 <= r.params["mu_deg"] < 45 and 0.05 <= r.params["a"] < 0.09
               and 1.0 <= r.params["b_over_a"] < 1.4 for r in runs)
