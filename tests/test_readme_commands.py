"""The README's "What each command does" block agrees with the commands, and each line runs.

Two checks on the block:

* its options are the commands' options: every option a command's argparse parser defines is
  named in the block, and every option the block names exists (so a new option, or a renamed
  one, fails here until the README says so);
* every command line of the block runs, with small arguments (a short kinematic run, two
  mutants per kind, one contract case per geometry, one campaign run), in a scratch directory,
  exits with the code the README documents for that case, and prints no traceback.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from gaitopt.cli import COMMANDS, build_parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def readme_block() -> list[str]:
    """The command lines of the block, continuation lines joined to their command."""
    text = README.read_text()
    section = text.split("## What each command does", 1)[1]
    block = section.split("```bash", 1)[1].split("```", 1)[0]
    commands: list[str] = []
    for line in block.splitlines():
        if not line.strip():
            continue
        if line.startswith((" ", "\t")):
            commands[-1] += " " + line.strip()
        else:
            commands.append(line.strip())
    return commands


def command_name(line: str) -> str:
    """``gaitopt run ...`` -> ``run``; ``python -m gaitopt_verify.mutation`` -> the module."""
    words = line.split()
    return words[2] if words[0] == "python" else words[1]


def readme_options() -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for line in readme_block():
        code = line.split("#", 1)[0]  # comments may quote option-like text
        code = code.replace("python -m ", "", 1)
        opts = set(re.findall(r"(?<![\w-])(--?[A-Za-z][\w-]*)", code))
        out.setdefault(command_name(line), set()).update(opts)
    return out


def parser_options(name: str) -> set[str]:
    if name.startswith("gaitopt_verify."):
        import importlib

        parser = importlib.import_module(name).build_parser()
    else:
        top = build_parser(name, [name])
        sub = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction))
        parser = sub.choices[name]
    return {o for a in parser._actions for o in a.option_strings} - {"-h", "--help"}


def test_block_lists_every_command() -> None:
    names = set(readme_options())
    assert set(COMMANDS) - {"bench"} <= names, "a gaitopt command is missing from the block"
    assert {"gaitopt_verify.mutation", "gaitopt_verify.contracts"} <= names


@pytest.mark.parametrize("name", [*sorted(set(COMMANDS) - {"bench"}),
                                  "gaitopt_verify.contracts", "gaitopt_verify.mutation"])
def test_block_options_match_argparse(name: str) -> None:
    documented = readme_options().get(name, set())
    defined = parser_options(name)
    assert defined - documented == set(), f"options of {name} missing from the README"
    assert documented - defined == set(), f"README names options {name} does not have"


# ----------------------------------------------------------------------------- running them

#: README command line (its first words) -> (the argv run with small arguments, expected exit).
#: The order matters: verify reads synth's strategy, report reads the campaign's database.
RUNS: list[tuple[str, list[str], int]] = [
    ("gaitopt grasps", ["gaitopt", "grasps", "--a", "0.06", "--b", "0.078", "--mu", "45",
                        "--N", "16", "--json", "--plot", "fig2.png", "--interval", "0"], 0),
    ("gaitopt spec gait_planner_2", ["gaitopt", "spec", "gait_planner_2", "--set", "N=64",
                                     "--json"], 0),
    ("gaitopt spec gait_controller", ["gaitopt", "spec", "gait_controller", "--to",
                                      "structuredslugs", "-o", "gc.structuredslugs"], 0),
    ("gaitopt spec specs/", ["gaitopt", "spec",
                             str(ROOT / "specs" / "gait_controller.structuredslugs"),
                             "--from", "structuredslugs", "--json"], 0),
    ("gaitopt synth", ["gaitopt", "synth", "gait_planner_2", "--set", "N=64", "--out",
                       "planner2.json", "--png", "planner2.png"], 0),
    ("gaitopt verify", ["gaitopt", "verify", "planner2.json", "gait_planner_2", "--set", "N=64",
                        "--json"], 0),
    ("gaitopt run", ["gaitopt", "run", "--plant", "kinematic", "--rotation", "15", "--json",
                     "--frames", "frames.png"], 0),
    ("gaitopt campaign", ["gaitopt", "campaign", str(ROOT / "sims" / "table2.toml"),
                          "--workers", "1", "--set", "plant=kinematic", "--set",
                          "rotation_deg=10", "--max-runs", "1", "--db", "table2.db"], 0),
    ("gaitopt report", ["gaitopt", "report", "table2.db", "--out", "report/"], 0),
    ("gaitopt cache", ["gaitopt", "cache", "list"], 0),
    ("gaitopt design", ["gaitopt", "design", "--a", "0.06", "--b", "0.078", "--mu", "45",
                        "--max-evals", "0", "--no-cache", "--no-verify", "--json", "--plot",
                        "design.png"], 0),
    ("python -m gaitopt_verify.mutation", [sys.executable, "-m", "gaitopt_verify.mutation",
                                           "--per-kind", "2", "--examples", "3", "--steps", "5",
                                           "--spec", "gait_controller"], 0),
    ("python -m gaitopt_verify.contracts", [sys.executable, "-m", "gaitopt_verify.contracts",
                                            "--cases", "1"], 0),
]


def _gaitopt() -> str:
    exe = Path(sys.executable).parent / "gaitopt"
    found = str(exe) if exe.exists() else shutil.which("gaitopt")
    if found is None:
        pytest.skip("the gaitopt entry point is not installed")
    return found


def test_every_block_line_has_a_run() -> None:
    for line in readme_block():
        assert any(line.startswith(prefix) for prefix, _argv, _rc in RUNS), (
            f"README line without a run in RUNS: {line}")


#: runs whose output a later run reads: (the reader's prefix) -> (the writer's prefix)
NEEDS = {"gaitopt verify": "gaitopt synth", "gaitopt report": "gaitopt campaign"}
#: files each run writes (checked after it)
WRITES = {"gaitopt grasps": ["fig2.png"], "gaitopt spec gait_controller": ["gc.structuredslugs"],
          "gaitopt synth": ["planner2.json", "planner2.png"], "gaitopt run": ["frames.png"],
          "gaitopt campaign": ["table2.db"], "gaitopt report": ["report/report.md"],
          "gaitopt design": ["design.png"]}


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("readme")


def _run(prefix: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    exe = _gaitopt()
    argv = next(a for p, a, _rc in RUNS if p == prefix)
    cmd = [exe, *argv[1:]] if argv[0] == "gaitopt" else argv
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True,
                          env={**os.environ, "MPLBACKEND": "Agg"}, timeout=300, check=False)


@pytest.mark.parametrize(("prefix", "rc"), [(p, rc) for p, _a, rc in RUNS],
                         ids=[p for p, _a, _rc in RUNS])
def test_block_line_runs(prefix: str, rc: int, workdir: Path) -> None:
    need = NEEDS.get(prefix)
    if need is not None and not all((workdir / f).exists() for f in WRITES[need]):
        assert _run(need, workdir).returncode == 0, need
    proc = _run(prefix, workdir)
    assert proc.returncode == rc, (prefix, proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr, (prefix, proc.stderr[-2000:])
    for name in WRITES.get(prefix, []):
        assert (workdir / name).is_file(), name
