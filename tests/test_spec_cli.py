"""``gaitopt spec``: summary, JSON with every label, conversion, and --set."""

from __future__ import annotations

import json

import pytest

from gaitopt.cli import main
from gaitopt.spec import load
from gaitopt.spec.interchange import read_structuredslugs
from gaitopt.synth.encode import clause_differences

CON = ["I_env", "I_sys", "A1", "A2", "A3", "A4", "P1", "P2", "P3", "X_place"]
PLAN = [*CON, "G_con", "I_plan", "A5", "GP1", "GP2", "GP3", "GP4", "GP5", "GP6", "X_flag", "GP7"]
LABELS = {
    "gait_controller": [*CON, "G_con"],
    "gait_planner_1": [*PLAN, "G_plan1"],
    "gait_planner_2": [*PLAN, "GP8", "G_plan2a", "G_plan2b"],
}


@pytest.mark.parametrize("name", sorted(LABELS))
@pytest.mark.parametrize("N", [4, 8, 16, 64])
def test_json_lists_every_clause_with_its_label(name, N, capsys):
    args = ["spec", name, "--json", "--set", f"N={N}"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert [c["label"] for c in out["clauses"]] == LABELS[name]
    assert out["spec"] == name
    spec = load(name, {"N": N})
    assert out["params"] == dict(spec.params)
    assert [v["name"] for v in out["vars"]] == [v.name for v in spec.vars]
    assert out["by_kind"]["env_safety"][:4] == ["A1", "A2", "A3", "A4"]
    for c in out["clauses"]:
        assert c["line"] > 0 and c["kind"] == spec.clause(c["label"]).kind
    notes = {c["label"]: c["note"] for c in out["clauses"]}
    assert "gaitopt's own clause" in notes["X_place"]


def test_text_summary(capsys):
    assert main(["spec", "gait_planner_1", "--set", "M=4", "--set", "N=16"]) == 0
    out = capsys.readouterr().out
    assert "params: M=4 N=16 GOAL=3" in out
    assert "env variables (4): l0 l1 l2 l3" in out
    assert "t:0..15" in out
    assert "sys_liveness  G_con G_plan1" in out


def test_convert_to_file_and_back(tmp_path, capsys):
    dst = tmp_path / "p2.structuredslugs"
    assert main(["spec", "gait_planner_2", "--set", "N=16", "--to", "structuredslugs",
                 "-o", str(dst)]) == 0
    assert clause_differences(load("gait_planner_2", {"N": 16}),
                              read_structuredslugs(dst.read_text())) == []
    # a .structuredslugs path is read by the interchange reader
    assert main(["spec", str(dst), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [c["label"] for c in out["clauses"]] == LABELS["gait_planner_2"]
    assert main(["spec", "gait_controller", "--to", "spc"]) == 0
    spc = capsys.readouterr().out
    assert "ENV: l0 l1 l2;" in spc and "SYSGOAL:" in spc and "# G_con" in spc


def test_output_without_to_is_an_error(tmp_path, capsys):
    assert main(["spec", "gait_controller", "-o", str(tmp_path / "x")]) == 2
    assert "only with --to" in capsys.readouterr().err


def test_reader_going_away_is_not_an_error():
    """``gaitopt spec ... | head -1``: exit 0 and nothing on stderr (handled once, in cli)."""
    import subprocess
    import sys

    proc = subprocess.Popen(
        [sys.executable, "-m", "gaitopt.cli", "spec", "gait_planner_2", "--set", "N=320",
         "--to", "structuredslugs"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    first = proc.stdout.readline()
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 0
    assert first.startswith(b"# written by gaitopt") and err == b""


def test_verbatim_export_keeps_the_case_splits(tmp_path, capsys):
    src = load("gait_planner_2", {"N": 16})
    for fmt in ("structuredslugs", "slugsin"):
        short, long_ = tmp_path / f"c.{fmt}", tmp_path / f"v.{fmt}"
        assert main(["spec", "gait_planner_2", "--set", "N=16", "--to", fmt, "-o",
                     str(short)]) == 0
        assert main(["spec", "gait_planner_2", "--set", "N=16", "--to", fmt, "--verbatim",
                     "-o", str(long_)]) == 0
        assert len(long_.read_text()) > len(short.read_text())
        if fmt == "structuredslugs":
            assert read_structuredslugs(long_.read_text()) == src  # the same formula trees
            assert "(t' = (t + 1))" in short.read_text()
    capsys.readouterr()
    assert main(["spec", "gait_planner_2", "--verbatim"]) == 2
    assert "only with --to" in capsys.readouterr().err
