"""What a new user meets in the first ten minutes (issue 20): output that must not read like a
failure when it is not, and failures that must not read like success.

Each test names the item it checks. The commands run in a scratch directory; the kinematic
runs are short (10-15 deg), the campaign uses the deterministic fixture runner.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from gaitopt.cli import main
from gaitopt.errors import SourceError

TESTS = Path(__file__).resolve().parent


def _gaitopt(args: list[str], cwd: Path, env: dict[str, str] | None = None,
             ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gaitopt", *args], cwd=cwd, text=True,
                          capture_output=True, timeout=300, check=False,
                          env={**os.environ, "MPLBACKEND": "Agg", **(env or {})})


# ----------------------------------------------------------------------------- gaitopt run


def test_kinematic_run_progress_no_pybullet_and_frames_only_when_drawn(tmp_path: Path) -> None:
    """Items 2, 4, 5: a line per grasp switch on stderr (stdout stays JSON); pybullet is never
    imported (no `build time` banner); with --json and no figure asked, the record says
    frames false."""
    proc = _gaitopt(["run", "--plant", "kinematic", "--rotation", "15", "--json"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    rec = json.loads(proc.stdout)
    assert "build time" not in proc.stderr and "pybullet" not in proc.stderr
    switch_lines = [ln for ln in proc.stderr.splitlines() if ": grasp switch " in ln]
    assert rec["grasp_switches"] >= 1
    assert len(switch_lines) == rec["grasp_switches"]
    assert "to go" in switch_lines[-1]
    assert rec["config"]["frames"] is False
    assert not (tmp_path / "out").exists()


def test_kinematic_plant_does_not_import_pybullet(tmp_path: Path) -> None:
    """Item 5: choosing the kinematic plant imports no pybullet (the pybullet plant does)."""
    code = ("import sys\nfrom gaitopt.sim.plant import make_plant\n"
            "make_plant('kinematic')\nprint('pybullet' in sys.modules)\n"
            "make_plant('pybullet').close()\nprint('pybullet' in sys.modules)\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, check=True)
    assert proc.stdout.split() == ["False", "True"]


def test_json_with_frames_writes_them_and_gif_keeps_the_default_frames(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """Item 4: --json --frames F writes F (and says so in the record); --gif on the main job
    writes the GIF and leaves out/gait_frames.png alone."""
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--plant", "kinematic", "--rotation", "5", "--json", "--frames",
                 "f.png"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
    assert rec["config"]["frames"] is True and rec["files"] == ["f.png"]
    assert main(["run", "--plant", "kinematic", "--rotation", "5", "--gif", "g.gif"]) == 0
    assert (tmp_path / "g.gif").read_bytes()[:3] == b"GIF"
    assert not (tmp_path / "out" / "gait_frames.png").exists()
    assert "g.gif" in capsys.readouterr().out


def test_dropped_run_figure_is_titled_dropped(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """Item 4: the frames figure of a dropped run says so in its title."""
    import matplotlib.figure

    from gaitopt.sim.record import Frame, RunRecord
    from gaitopt.viz_run import draw_frames

    titles: list[str] = []
    real = matplotlib.figure.Figure.savefig

    def spy(self: Any, *a: Any, **k: Any) -> Any:
        sup = getattr(self, "_suptitle", None)
        titles.append(sup.get_text() if sup is not None else "")
        return real(self, *a, **k)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    cfg = {"controller": "gait_controller", "a": 0.06, "b": 0.078, "mu_deg": 45.0,
           "plant": "pybullet", "primitives": "ours"}
    theta = [[1.0, 0.5], [2.0, 0.5], [3.0, 0.5]]
    rec = RunRecord(config=cfg, dropped=True, drop_reason="object fell", stop_reason="dropped")
    rec.add_frame(Frame("dropped (object fell)", theta, [0.0, 0.0, 0.0], [True, True, False]))
    draw_frames(rec, tmp_path / "d.png")
    assert "dropped (object fell)" in titles[-1]
    ok = RunRecord(config=cfg, goal_reached=True, stop_reason="rotation reached")
    ok.add_frame(Frame("final configuration", theta, [0.0, 0.0, 0.0], [True, True, False]))
    draw_frames(ok, tmp_path / "w.png")
    assert titles[-1].endswith(": works")


HEAVY = ("cvxpy", "casadi", "pybullet", "gaitopt.sim.executor")


@pytest.mark.parametrize("bad", [
    ["--rotation", "0"], ["--row", "9"], ["--row", "x"], ["--a", "0.06"],
    ["--a", "-1", "--b", "0.07", "--mu", "40"], ["--a", "0.06", "--b", "0.07", "--mu", "95"],
    ["--M", "2"], ["--N", "1"], ["--max-steps", "0"], ["--strategy", "missing.json"],
])
def test_bad_run_argument_is_rejected_before_the_heavy_imports(tmp_path: Path,
                                                               bad: list[str]) -> None:
    """Item 6: a bad argument is answered (exit 2, one line) before cvxpy, casadi, pybullet or
    the executor are imported."""
    code = ("import sys\nfrom gaitopt.cli import main\n"
            f"rc = main(['run', *{bad!r}])\n"
            f"print(rc, [m for m in {HEAVY!r} if m in sys.modules])\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, check=True)
    assert proc.stdout.strip() == "2 []", proc.stdout + proc.stderr
    assert proc.stderr.startswith("gaitopt: error: gaitopt run: ")


def test_no_start_grasp_is_a_run_that_does_not_work(tmp_path: Path) -> None:
    """Item 7: a geometry without a reachable start grasp is answered with works false and
    the reason (exit 1), as JSON with --json, not as bad input."""
    # the paper's primitives build no viability kernel: the same start check, seconds sooner
    args = ["run", "--plant", "kinematic", "--mu", "22", "--a", "0.075", "--b", "0.08625",
            "--primitives", "paper"]
    proc = _gaitopt([*args, "--json"], tmp_path)
    assert proc.returncode == 1, proc.stderr
    rec = json.loads(proc.stdout)
    assert rec["works"] is False and rec["stop_reason"] == "no start grasp"
    assert "no reachable force-closure grasp" in rec["error"]
    assert rec["config"]["mu_deg"] == 22.0
    proc = _gaitopt(args, tmp_path)
    assert proc.returncode == 1 and "works: no" in proc.stdout


def test_sectors_are_printed_as_ranges() -> None:
    """Item 10: Gait Planner 1's summary gives the visited sectors as ranges, not 97 numbers."""
    from gaitopt.commands.run import _sectors

    assert _sectors(list(range(97))) == "97 (0-96)"
    assert _sectors([5, 0, 1, 2, 2, 9, 8]) == "6 (0-2, 5, 8-9)"
    assert _sectors([]) == "0 (none)"


# ----------------------------------------------------------------------------- specs


def test_verify_says_the_strategy_was_made_for_another_spec(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Item 8: both directions name the two specs instead of blaming a parameter or a
    variable of the given spec."""
    p2, gc = str(tmp_path / "p2.json"), str(tmp_path / "gc.json")
    assert main(["synth", "gait_planner_2", "--set", "N=16", "--out", p2]) == 0
    assert main(["synth", "gait_controller", "--out", gc]) == 0
    capsys.readouterr()
    assert main(["verify", p2, "gait_controller"]) == 2
    err = capsys.readouterr().err
    assert "made for spec 'gait_planner_2', not 'gait_controller'" in err
    assert "differ" in err
    assert main(["verify", gc, "gait_planner_2"]) == 2
    assert "made for spec 'gait_controller', not 'gait_planner_2'" in capsys.readouterr().err
    assert main(["verify", p2, "gait_planner_2"]) == 0


@pytest.mark.parametrize("text", ["", "\n\n", "// only a comment\n", "spec nothing\n"])
def test_empty_spec_file_is_an_error_naming_it(tmp_path: Path, text: str,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """Item 9: an empty (or comment-only) .gr1 file is an error at FILE:1:1, not a realizable
    game with one state."""
    from gaitopt.spec import load

    f = tmp_path / "empty.gr1"
    f.write_text(text)
    with pytest.raises(SourceError, match="declares no variables and no clauses"):
        load(str(f))
    assert main(["synth", str(f)]) == 2
    err = capsys.readouterr().err
    assert f"{f}:1:1:" in err and "realizable" not in err


def test_synth_says_where_it_wrote(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Item 10: synth names every file it wrote (the PNG included)."""
    png, out, dot = tmp_path / "s.png", tmp_path / "s.json", tmp_path / "s.dot"
    assert main(["synth", "gait_controller", "--out", str(out), "--png", str(png), "--dot",
                 str(dot)]) == 0
    err = capsys.readouterr().err
    for p in (png, out, dot):
        assert p.is_file() and f"wrote {p}" in err


# ----------------------------------------------------------------------------- the harness


def test_mutation_reports_progress() -> None:
    """Item 2: the mutation campaign reports each spec and mutant kind as it is scored."""
    from gaitopt_verify.mutation import run_campaign

    lines: list[str] = []
    rep = run_campaign(per_kind=2, examples=3, steps=5, specs=["gait_controller"],
                       progress=lines.append)
    kinds = set(rep["by_kind"])
    assert kinds and {ln.split(":")[1].strip() for ln in lines if " mutants, " in ln} == kinds
    assert all(ln.startswith("  gait_controller: ") for ln in lines)


def _fake_case(fail: str | None) -> Any:
    from gaitopt_verify.contracts import CONTRACTS, ContractResult

    def case(a: float, b: float, mu_deg: float, **kw: Any) -> list[Any]:
        return [ContractResult(c, "fails" if c == fail and mu_deg < 40 else "holds", "fake",
                               {"a": a, "b": b, "mu_deg": mu_deg, "seed": 0, "psi0": 0.0})
                for c in CONTRACTS]

    return case


def test_contracts_summary_progress_and_strict(monkeypatch: pytest.MonkeyPatch,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    """Item 3 (and 2): the sweep reports each geometry, ends with a summary of what holds and
    what does not and what it means, and --strict exits 1 when a contract fails (the case
    results are faked so that the test controls which contract fails where)."""
    from gaitopt_verify import contracts

    monkeypatch.setattr(contracts, "contract_case", _fake_case("A5"))
    assert contracts.main(["--cases", "1"]) == 0
    out, err = capsys.readouterr()
    n_geom = sum(len(mus) for mus, _a, _r in contracts.TABLE_II)
    assert len([ln for ln in err.splitlines() if " checked: " in ln]) == n_geom
    summary = out.split("summary (", 1)[1]
    assert "A5        FAILS in 6 of 10" in summary  # the six Table II cells with mu < 40
    assert "GS_FC     holds in every case" in summary
    assert "failing somewhere: A5" in summary and "What this means" in summary
    assert contracts.main(["--cases", "1", "--strict"]) == 1
    assert contracts.main(["--cases", "2"]) == 0  # a line per case as well
    assert len([ln for ln in capsys.readouterr().err.splitlines()
                if ln.endswith(": case 1 of 2")]) == n_geom
    monkeypatch.setattr(contracts, "contract_case", _fake_case(None))
    assert contracts.main(["--cases", "1", "--strict"]) == 0
    assert "failing somewhere: none" in capsys.readouterr().out


# ----------------------------------------------------------------------------- campaigns

ALL_FAIL = """
[campaign]
name = "allfail"
runner = "test_campaign_fixtures:deterministic"
seed = 1

[fixed]
plant = "kinematic"
a = 0.06
primitives = "paper"

[grid]
mu_deg = [5, 10]
b_over_a = [1.25]
"""


def test_campaign_whose_runs_all_fail_says_so_and_fail_under_exits_1(tmp_path: Path) -> None:
    """Item 11: the first line says how many runs worked; --fail-under exits 1 below the
    fraction; the report's headline counts the runs that worked."""
    from test_campaign_fixtures import deterministic

    for mu in (5.0, 10.0):  # the fixture's verdict, independently of the campaign
        assert not deterministic({"plant": "kinematic", "a": 0.06, "b_over_a": 1.25,
                                  "mu_deg": mu, "primitives": "paper", "seed": 1})["works"]
    f = tmp_path / "c.toml"
    f.write_text(ALL_FAIL)
    env = {"PYTHONPATH": os.pathsep.join([str(TESTS), *sys.path])}
    base = ["campaign", str(f), "--db", str(tmp_path / "c.db"), "--workers", "1"]
    proc = _gaitopt(base, tmp_path, env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("campaign allfail: 0 of 2 stored runs worked;")
    proc = _gaitopt([*base, "--fail-under", "0.5"], tmp_path, env)
    assert proc.returncode == 1, proc.stderr
    assert "under --fail-under 0.5" in proc.stdout
    proc = _gaitopt([*base, "--fail-under", "0", "--json"], tmp_path, env)
    assert proc.returncode == 0 and json.loads(proc.stdout)["summary"]["n_worked"] == 0
    assert _gaitopt([*base, "--fail-under", "2"], tmp_path, env).returncode == 2
    proc = _gaitopt(["report", str(tmp_path / "c.db"), "--out", "rep", "--no-plots"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "2 runs, 0 of them worked" in (tmp_path / "rep" / "report.md").read_text()


@pytest.mark.parametrize("executor", ["local", "dask"])
def test_campaign_progress_lines_keep_coming_while_a_long_run_is_in_flight(
        executor: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capfd: pytest.CaptureFixture[str]) -> None:
    """Item 2 for campaigns: with stderr not a terminal (a pipe, a log), a campaign writes a
    line every PROGRESS_LINE_S while no run ends, on local workers and on Dask alike."""
    from gaitopt.campaign import run as run_mod
    from gaitopt.campaign.run import run_campaign
    from gaitopt.campaign.spec import parse_campaign

    if executor == "dask":
        pytest.importorskip("distributed")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), *sys.path]))
    monkeypatch.setenv("GAITOPT_FIXTURE_SLEEP", "2.0")
    monkeypatch.setattr(run_mod, "PROGRESS_LINE_S", 0.3)
    monkeypatch.setattr(run_mod, "HEARTBEAT_S", 0.1)
    spec = parse_campaign('[campaign]\nname = "hb"\nrunner = "test_campaign_fixtures:'
                          'deterministic"\nseed = 1\ntimeout_s = 120\n[fixed]\n'
                          'plant = "kinematic"\n[grid]\nmu_deg = [45]\n')
    where = {"workers": 1} if executor == "local" else {"dask_local": 1}
    s = run_campaign(spec, tmp_path / "hb.db", progress=None, **where)  # type: ignore[arg-type]
    assert s.n_ran == 1 and s.n_failed == 0
    lines = [ln for ln in capfd.readouterr().err.splitlines() if ln.startswith("hb: ")]
    assert lines[0] == "hb: 1 runs to run"
    waiting = [ln for ln in lines if ln.startswith("hb: 0/1 runs done (0 failed) in ")]
    assert len(waiting) >= 4, lines  # a 2 s run, a line every 0.3 s while it is in flight
    assert lines[-1].startswith("hb: 1/1 runs done (0 failed) in ")
