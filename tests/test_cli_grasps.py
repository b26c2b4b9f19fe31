"""`gaitopt grasps`: the JSON document, the Figure 2 plot, and one-line errors for bad input."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from gaitopt import cli
from gaitopt.core.database import GraspDatabase
from gaitopt.core.shapes import Ellipse


def test_json_document_matches_the_issue_and_the_library(capsys):
    rc = cli.main(["grasps", "--a", "0.06", "--b", "0.078", "--mu", "45", "--N", "32", "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"a", "b", "mu_deg", "N", "intervals", "coverage"}
    assert (doc["a"], doc["b"], doc["mu_deg"], doc["N"]) == (0.06, 0.078, 45.0, 32)
    assert len(doc["intervals"]) == 32
    db = GraspDatabase(Ellipse(0.06, 0.078), 45.0, 32)
    for i, item in enumerate(doc["intervals"]):
        assert set(item) == {"index", "u", "targets"}
        assert item["index"] == i
        assert item["u"] == pytest.approx([2 * math.pi * i / 32, 2 * math.pi * (i + 1) / 32])
        assert item["targets"] == [list(t) for t in db.targets(i)]
        for lo, hi in item["targets"]:
            assert 0.0 <= lo < hi <= 2 * math.pi + 1e-12
    assert 0.5 < doc["coverage"] <= 1.0


def test_default_run_prints_a_summary(capsys):
    assert cli.main(["grasps"]) == 0
    out = capsys.readouterr().out
    assert "a=0.06 m, b=0.078 m" in out and "coverage" in out and "N=64" in out


def test_plot_writes_a_png(tmp_path, capsys):
    out = tmp_path / "fig2.png"
    rc = cli.main(["grasps", "--N", "32", "--plot", str(out), "--interval", "5"])
    assert rc == 0
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    import matplotlib.image as mpimg

    img = mpimg.imread(out)
    red = (img[..., 0] > 0.7) & (img[..., 1] < 0.45) & (img[..., 2] < 0.45)
    assert red.mean() > 0.01  # the red rectangles are drawn


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["--a", "0"], "a=0.0"),
        (["--a", "-0.06"], "a=-0.06"),
        (["--b", "nan"], "b=nan"),
        (["--a", "inf"], "a=inf"),
        (["--mu", "90"], "mu_deg=90.0"),
        (["--mu", "0"], "mu_deg=0.0"),
        (["--mu", "nan"], "mu_deg=nan"),
        (["--N", "2"], "N=2"),
        (["--a", "0.03", "--b", "0.09"], "unreachable"),
        (["--interval", "64"], "interval=64"),
        (["--plot", "fig.jpg"], "plot='fig.jpg'"),
    ],
)
def test_bad_input_one_line_exit_2(argv, needle, capsys):
    rc = cli.main(["grasps", *argv])
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_bad_input_in_a_subprocess_has_no_traceback():
    r = subprocess.run(
        [sys.executable, "-m", "gaitopt.cli", "grasps", "--a", "-1"],
        capture_output=True, text=True, timeout=120,
    )
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "a=-1.0" in lines[0] and "--a" in lines[0]


def test_skip_hand_check_builds_database_for_unreachable_object(capsys):
    rc = cli.main(["grasps", "--a", "0.03", "--b", "0.09", "--N", "16", "--json",
                   "--skip-hand-check"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["N"] == 16 and np.isfinite(doc["coverage"])


def test_sweep_prints_rising_coverage(capsys):
    assert cli.main(["grasps", "--sweep"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()]
    table = {int(r[0]): float(r[3]) for r in rows if r and r[0].isdigit()}
    assert sorted(table) == [32, 64, 128, 256]
    assert table[32] < table[64] < table[128] < table[256] and table[256] >= 0.95


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["--a", "abc"], "gaitopt grasps --a: a='abc': must be a number"),
        (["--mu", "x"], "gaitopt grasps --mu: mu='x': must be a number"),
        (["--N", "2.5"], "gaitopt grasps --N: N='2.5': must be an integer"),
        (["--N", "0"], "gaitopt grasps --N: N=0: must be in 4..1024"),
        (["--interval", "x"], "gaitopt grasps --interval: interval='x': must be an integer"),
        (["--plot", "/nonexistent/dir/x.png"], "directory '/nonexistent/dir' does not exist"),
        (["--sweep", "--json"], "gaitopt grasps --sweep: sweep=True"),  # before: --json ignored
    ],
)
def test_malformed_values_get_the_one_line_error_not_argparse_usage(argv, needle, capsys):
    # before: argparse printed its usage block (4 lines) for --a abc / --N 2.5
    rc = cli.main(["grasps", *argv])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err
    assert err.count("\n") == 1 and "usage" not in err


def test_plot_into_a_file_as_directory_is_rejected_before_any_work(tmp_path, capsys):
    notdir = tmp_path / "file"
    notdir.write_text("x")
    rc = cli.main(["grasps", "--N", "8", "--json", "--plot", str(notdir / "x.png")])
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""  # validated up front: nothing built, nothing printed
    assert f"plot='{notdir / 'x.png'}'" in err and "is not a directory" in err


def test_plot_write_failure_is_one_line_and_keeps_the_results(tmp_path, capsys, monkeypatch):
    # before: an unwritable target (e.g. --plot /proc/x.png) gave a PIL/matplotlib traceback
    from matplotlib.figure import Figure

    def refuse(self, *a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Figure, "savefig", refuse)
    rc = cli.main(["grasps", "--N", "8", "--json", "--plot", str(tmp_path / "x.png")])
    out, err = capsys.readouterr()
    assert rc == 2
    assert err.count("\n") == 1 and "cannot write: Permission denied" in err and "--plot" in err
    assert json.loads(out)["N"] == 8  # the database was printed before the plot failed
