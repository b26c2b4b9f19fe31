"""``gaitopt verify``: output, exit codes, bad input."""

from __future__ import annotations

import json

from gaitopt_verify import handmade

from gaitopt.cli import main


def _write(tmp_path, name, data):
    p = tmp_path / name
    p.write_text(json.dumps(data))
    return str(p)


def test_verify_ok_and_violation(tmp_path, capsys):
    strat = handmade.figure3_strategy(3)
    good = _write(tmp_path, "good.json", strat)
    assert main(["verify", good, "gait_controller", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out == {"ok": True, "clause": None, "counterexample": None}
    # a free-manipulation node with p0 p1 waits with a limit on finger 0 for ever
    lim = next(n for n in strat["nodes"] if n["state"]["l0"] and n["state"]["p2"]
               and n["state"]["p0"] and not n["state"]["l1"])
    lim["succ"] = [lim["id"]]
    bad = _write(tmp_path, "bad.json", strat)
    assert main(["verify", bad, "gait_controller", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] is False and out["clause"] == "G_con"
    assert out["counterexample"]["cycle"] == [lim["id"]]
    assert main(["verify", bad, "gait_controller"]) == 1
    text = capsys.readouterr().out
    assert "VIOLATION of G_con" in text and "cycle" in text


def test_verify_bad_input_exits_2(tmp_path, capsys):
    strat = handmade.figure3_strategy(3)
    good = _write(tmp_path, "good.json", strat)
    assert main(["verify", str(tmp_path / "missing.json"), "gait_controller"]) == 2
    assert "missing.json" in capsys.readouterr().err
    junk = tmp_path / "junk.json"
    junk.write_text("{\n  oops")
    assert main(["verify", str(junk), "gait_controller"]) == 2
    assert "junk.json:2:3" in capsys.readouterr().err
    assert main(["verify", good, "gait_controller", "--set", "M=4"]) == 2
    assert "M=3" in capsys.readouterr().err
    assert main(["verify", good, "no_such_spec"]) == 2
    assert "no_such_spec" in capsys.readouterr().err
    cs = _write(tmp_path, "cs.json", {**strat, "player": "env"})
    assert main(["verify", cs, "gait_controller"]) == 2
    assert "counterstrategy" in capsys.readouterr().err
