"""``gaitopt synth`` (exit codes, JSON, files), the drawings and ``gaitopt bench synth``."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest
from gaitopt_verify.checker import check_strategy

from gaitopt.cli import main
from gaitopt.spec import load
from gaitopt.synth import CounterStrategy, load_strategy, synthesize
from gaitopt.viz_strategy import draw_png, node_label, to_dot


def test_synth_realizable_writes_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, dot, png = tmp_path / "s.json", tmp_path / "s.dot", tmp_path / "s.png"
    rc = main(["synth", "gait_controller", "--set", "M=3", "--out", str(out), "--dot", str(dot),
               "--png", str(png), "--json"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["realizable"] is True and summary["backend"] == "cudd"
    assert summary["params"]["M"] == 3 and summary["spec"] == "gait_controller"
    strat = load_strategy(out)
    assert summary["strategy_states"] == len(strat)
    assert check_strategy(strat.to_json(), load("gait_controller", {"M": 3})).ok
    assert dot.read_text().count("->") == sum(len(n.succ) for n in strat.nodes)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_synth_unrealizable_exit_3_and_core(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    spec = tmp_path / "p2_t4.gr1"
    text = (Path(__file__).parents[1] / "specs" / "gait_planner_2.gr1").read_text()
    spec.write_text(text + "\ngar G_t4: GF t = 4;\n")
    out = tmp_path / "counter.json"
    rc = main(["synth", str(spec), "--json", "--out", str(out), "--backend", "autoref"])
    assert rc == 3
    summary = json.loads(capsys.readouterr().out)
    assert summary["realizable"] is False and summary["strategy_states"] is None
    assert summary["core"] == ["GP8", "G_t4"]
    assert all(re.search(r"p2_t4\.gr1:\d+", loc) for loc in summary["core_locations"])
    assert json.loads(out.read_text())["player"] == "env"
    counter = load_strategy(out)
    assert isinstance(counter, CounterStrategy)
    assert counter.to_json() == json.loads(out.read_text())
    rc = main(["synth", str(spec)])
    text_out = capsys.readouterr().out
    assert rc == 3 and "UNREALIZABLE" in text_out and "GP8" in text_out


@pytest.mark.parametrize("argv", [
    ["synth", "no_such_spec"],
    ["synth", "gait_controller", "--backend", "sylvan"],
    ["synth", "gait_controller", "--set", "M=x"],
    ["synth", "gait_controller", "--set", "Q=3"],
    ["synth", "gait_controller", "--out", "/nonexistent-dir/s.json"],
    ["synth", "gait_controller", "--png", "/nonexistent-dir/s.png"],
])
def test_synth_bad_input_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("gaitopt: error:") and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_dot_and_labels_follow_figure_3() -> None:
    strat = synthesize(load("gait_controller")).strategy
    dot = to_dot(strat)
    assert dot.startswith('digraph "gait_controller"')
    assert len(re.findall(r"^  n\d+ \[label=", dot, flags=re.M)) == len(strat)
    for n in strat.nodes:
        lab = node_label(n.state, strat.env + strat.sys)
        assert lab == [k for k in strat.env + strat.sys if n.state[k]]
    p = synthesize(load("gait_planner_1")).strategy.nodes[0]
    assert "t=0" in node_label(p.state, list(p.state))


def test_png_drawn(tmp_path: Path) -> None:
    strat = synthesize(load("gait_controller")).strategy
    path = tmp_path / "fig3.png"
    draw_png(strat, path)
    assert path.stat().st_size > 10_000


def test_png_draws_without_pyplot_and_a_layered_one_without_networkx(tmp_path: Path) -> None:
    """``--png`` costs its imports: the drawing needs no pyplot (nor its backend switch), and a
    planner's layered drawing no networkx (the layout is its sector columns)."""
    import subprocess
    import sys

    strategy = tmp_path / "p1.json"
    assert main(["synth", "gait_planner_1", "--out", str(strategy)]) == 0
    code = ("import json, sys\n"
            "from gaitopt.viz_strategy import draw_png\n"
            f"draw_png(json.load(open({str(strategy)!r})), {str(tmp_path / 'p1.png')!r})\n"
            "print('matplotlib.pyplot' in sys.modules, 'networkx' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True)
    assert proc.stdout.split() == ["False", "False"]
    assert (tmp_path / "p1.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bench_synth_without_omega_times_gaitopt_alone(
        monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]) -> None:
    """After the main job's install omega (a test dependency) is missing: the benchmark says
    so once and times gaitopt, instead of a child's traceback per case."""
    import importlib.util

    from gaitopt.bench import synth as bench_synth

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "omega" else real(name, *a))
    monkeypatch.setattr(bench_synth, "cases",
                        lambda quick, sizes=None: [("gait_controller", {"M": 3})])
    assert main(["bench", "synth", "--quick", "--repeat", "1", "--no-old"]) == 0
    out, err = capfd.readouterr()
    assert "omega is not installed" in err and "timing gaitopt alone" in err
    assert "Traceback" not in err and "omega failed" not in out
    assert "gait_controller" in out


def test_bench_synth_prints_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "synth", "--quick", "--no-omega", "--repeat", "1", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    names = {(r["spec"], r["N"]) for r in rows}
    assert ("gait_planner_2", 256) in names and ("gait_controller", None) in names
    assert all(r["gaitopt"]["realizable"] for r in rows)
    assert all(r["gaitopt"]["states"] > 0 for r in rows)


def test_bench_imports_only_the_chosen_benchmark() -> None:
    """``gaitopt bench synth`` loads neither cvxpy nor casadi (``bench primitives`` needs both):
    the bench command imports the chosen benchmark's module only."""
    import subprocess
    import sys

    code = ("import sys\nfrom gaitopt.cli import main\n"
            "try:\n    main(['bench', 'synth', '--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in ('cvxpy', 'casadi', 'gaitopt.bench.primitives') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120).stdout
    assert "--quick" in out  # the synth benchmark's own options were configured
    assert out.strip().splitlines()[-1] == "[]"


def test_bench_synth_runs_a_slugs_on_path_on_the_slugsin_export(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """The slugs column's plumbing, with a stand-in ``slugs`` that checks it got a .slugsin file
    and answers as slugs does (no real slugs on this machine)."""
    fake = tmp_path / "slugs"
    fake.write_text("#!/bin/sh\n"
                    "case \"$1\" in *.slugsin) ;; *) echo bad file; exit 2;; esac\n"
                    "grep -q '^\\[SYS_TRANS\\]' \"$1\" || exit 3\n"
                    "echo 'RESULT: Specification is realizable.'\n")
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{tmp_path}:{os.environ['PATH']}")
    assert main(["bench", "synth", "--quick", "--no-omega", "--no-old", "--repeat", "1",
                 "--sizes", "8", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows and all(r["slugs"]["realizable"] is True and r["slugs"]["exit"] == 0
                        for r in rows)
    assert all(r["slugs"]["cpu"] >= 0.0 for r in rows)
