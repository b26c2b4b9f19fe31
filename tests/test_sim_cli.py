"""`gaitopt run`, the run API (`run_config`), Table II data, the frames figure."""

from __future__ import annotations

import json
import math
import pickle

import pytest

from gaitopt.cli import main
from gaitopt.errors import InputError
from gaitopt.sim.api import (
    PLANNER_N,
    RunConfig,
    default_max_steps,
    row_cells,
    run,
    run_config,
    spec_params,
    table2,
)

REQUIRED = {"works", "net_rotation_deg", "grasp_switches", "dropped", "max_center_drift_m",
            "wall_seconds", "sim_seconds", "assumption_violations"}


def test_run_json_payload_has_the_documented_keys(capsys):
    # 3 deg is reached by the first Manipulate: the run works whatever the grasp switches do
    rc = main(["run", "--plant", "kinematic", "--row", "2.1", "--rotation", "3", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert REQUIRED <= set(out)
    assert rc == 0 and out["works"] is True
    assert out["net_rotation_deg"] == pytest.approx(3.0, abs=1e-6)
    assert out["config"]["mu_deg"] == 40.0 and out["config"]["b"] == pytest.approx(0.077)
    assert out["table2"] == {"row": 2, "cell": 1}


def test_run_config_is_deterministic_and_picklable():
    cfg = {"plant": "kinematic", "a": 0.07, "b": 0.077, "mu_deg": 40.0, "rotation_deg": -4.0}
    pickle.dumps(cfg)
    a, b = run_config(cfg), run_config(cfg)
    for k in ("net_rotation_deg", "grasp_switches", "sim_seconds", "steps", "works"):
        assert a[k] == b[k]
    assert a["net_rotation_deg"] == pytest.approx(-4.0, abs=1e-6)  # the sign is the direction
    pickle.dumps(a)


def test_frames_png_is_written(tmp_path):
    rec = run(RunConfig(plant="kinematic", a=0.07, b=0.077, mu_deg=40.0, rotation_deg=3.0))
    from gaitopt.viz_run import draw_frames, draw_gif

    png = draw_frames(rec, tmp_path / "sub" / "f.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    gif = draw_gif(rec, tmp_path / "a.gif")
    assert gif.read_bytes()[:3] == b"GIF"


@pytest.mark.parametrize("argv, needle", [
    (["run", "--row", "9"], "--row='9'"),
    (["run", "--row", "2.7"], "--row='2.7'"),
    (["run", "--a", "0.06"], "--a/--b/--mu"),
    (["run", "--a", "0.06", "--b", "0.07", "--mu", "95", "--plant", "kinematic"], "--mu=95"),
    (["run", "--row", "1", "--a", "0.06"], "either --row"),
])
def test_bad_input_is_one_line_and_exit_2(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err


def test_unknown_run_setting_is_named():
    with pytest.raises(InputError, match="plantt"):
        RunConfig.from_dict({"plantt": "kinematic"})
    with pytest.raises(InputError, match=r"plant_settings\.gravity"):
        run(RunConfig(plant="kinematic", plant_settings={"gravity": 9.81}))


def test_table2_rows_match_the_paper():
    rows = table2()
    assert [r["row"] for r in rows] == [1, 2, 3, 4, 5, 6]
    cells = [c for r in rows for c in r["cells"]]
    assert len(cells) == 12
    assert [c["mu_deg"] for c in rows[5]["cells"]] == [30, 25, 20]
    assert [c["works"] for c in rows[5]["cells"]] == [True, False, False]
    assert rows[0]["cells"][0]["net_rotation_deg"] == 318.22
    assert row_cells("6.3")[0] == {"row": 6, "cell": 3, "a": 0.08, "b": 0.08, "mu_deg": 20.0,
                                   "paper": rows[5]["cells"][2]}
    assert [c["mu_deg"] for c in row_cells("2")] == [40.0, 35.0, 30.0]
    assert row_cells("5")[0]["b"] == pytest.approx(0.065 * 1.25)


def test_planner_sector_parameters_keep_the_papers_angles():
    assert spec_params("gait_planner_1", 3, 8)["GOAL"] == 3
    p2 = spec_params("gait_planner_2", 3, 64)
    assert (p2["T_A"], p2["T_B"], p2["T_BAN"]) == (8, 24, 32)
    for k, n in (("T_A", 1), ("T_B", 3), ("T_BAN", 4)):
        assert p2[k] * 2 * math.pi / 64 == pytest.approx(n * 2 * math.pi / 8)
    assert spec_params("gait_planner_2", 3, 8, {"T_B": 2})["T_B"] == 2


def test_c_level_stdout_is_silenced_inside_the_guard(capfd):
    # what pybullet's C code does at import / connect: write to file descriptor 1 directly
    import ctypes
    import os

    from gaitopt.sim.pybullet_plant import c_stdout_to_devnull

    libc = ctypes.CDLL(None)
    with c_stdout_to_devnull():
        os.write(1, b"raw fd write\n")
        libc.printf(b"pybullet build time: buffered printf\n")
    os.write(1, b"after\n")
    out = capfd.readouterr().out
    assert out == "after\n"


def test_pybullet_run_json_stdout_is_only_json():
    # a fresh interpreter, so the pybullet import itself happens under the CLI
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "gaitopt", "run", "--row", "1", "--rotation", "2", "--json"],
        capture_output=True, text=True, timeout=300, check=False)
    out = json.loads(proc.stdout)  # raises on anything but one JSON document
    assert REQUIRED <= set(out)
    assert out["config"]["plant"] == "pybullet"
    assert proc.returncode == (0 if out["works"] else 1)


def test_planner_defaults_resolve_per_controller():
    # N = 256: the A5 contract's demand after a gait, (1 + overshoot) w + margins, stays
    # below the rotation most grasps give (gaitopt.sim.api.PLANNER_N)
    assert PLANNER_N % 8 == 0
    assert RunConfig(controller="gait_planner_2").resolved().N == PLANNER_N
    assert RunConfig(controller="gait_planner_2", N=64).resolved().N == 64
    assert RunConfig().resolved().max_steps == 600 == default_max_steps("gait_controller", 8, 1)
    # Planner 2 at N = 64: T_A = 8, T_B = 24; ten rounds cross 8 + 20 * 16 sectors
    assert default_max_steps("gait_planner_2", 64, 10) == 600 + 6 * (8 + 20 * 16)
    assert default_max_steps("gait_planner_1", 64, 10) == 600 + 6 * 24
    assert RunConfig(controller="gait_planner_1", max_steps=7).resolved().max_steps == 7
    with pytest.raises(InputError, match="N"):
        RunConfig(N=2).validate()


def test_plain_gait_planner_1_command_reaches_t3_cleanly(capsys):
    """``gaitopt run --plant kinematic --controller gait_planner_1 --json`` on its defaults
    (Table II row 1, N = PLANNER_N): the goal sector (the paper's t3 angle, 135 deg), no
    assumption violation, with ``on_violation="stop"``."""
    rc = main(["run", "--plant", "kinematic", "--controller", "gait_planner_1", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["config"]["N"] == PLANNER_N and out["config"]["on_violation"] == "stop"
    assert rc == 0 and out["works"], {k: out[k] for k in ("stop_reason", "primitive_failures")}
    assert out["assumption_violations"] == [] and out["guarantee_violations"] == []
    assert out["stop_reason"] == f"goal t{3 * PLANNER_N // 8} reached"
    assert out["net_rotation_deg"] == pytest.approx(135.0, abs=360.0 / PLANNER_N)
