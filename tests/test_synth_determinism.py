"""Strategies and counterstrategies are the same in every process.

``dd``'s ``pick_iter`` expands each cube's don't-care bits in ``set`` order, which follows
``PYTHONHASHSEED``; extraction enumerates through :meth:`Backend.pick_iter` instead. The check
runs extraction in fresh interpreters with different hash seeds (seeds 1 and 3 gave different
node numberings of the Gait Controller before the fix) and compares the JSON byte for byte.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from gaitopt.synth.backend import make_backend

_SCRIPT = r"""
import json, sys
from gaitopt.spec.parser import load, parse, resolve
from gaitopt.synth import synthesize
out = {}
for name in ("gait_controller", "gait_planner_1"):
    out[name] = synthesize(load(name), core=False).strategy.to_json()
# unrealizable: Planner 2 with an extra goal t = 4 (core GP8 + G_t4); its counterstrategy
text = resolve("gait_planner_2").read_text() + "\ngar G_t4: GF t = 4;\n"
res = synthesize(parse(text, file="planner2_t4.gr1"), core=False)
out["planner2_t4"] = res.counterstrategy.to_json()
json.dump(out, sys.stdout, sort_keys=True)
"""


def _extract(seed: int) -> dict[str, object]:
    env = dict(os.environ, PYTHONHASHSEED=str(seed))
    proc = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True,
                          text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    data: dict[str, object] = json.loads(proc.stdout)
    return data


def test_extraction_is_the_same_under_every_hash_seed() -> None:
    runs = {seed: _extract(seed) for seed in (1, 3, 7)}
    ref = runs[1]
    assert set(ref) == {"gait_controller", "gait_planner_1", "planner2_t4"}
    for seed, data in runs.items():
        for name in ref:
            assert data[name] == ref[name], f"{name} differs between PYTHONHASHSEED 1 and {seed}"


@pytest.mark.parametrize("backend", ["cudd", "autoref"])
def test_pick_iter_enumerates_exactly_the_models_in_lexicographic_order(backend: str) -> None:
    be = make_backend(backend)
    bdd = be.bdd
    names = ["x", "y", "z", "w"]
    for n in names:
        bdd.declare(n)
    u = bdd.add_expr(r"(x \/ ~ y) /\ (z => w)")
    got = list(be.pick_iter(u, names))
    # brute force over all 16 assignments, in the same (False < True, x first) order
    want = []
    for code in range(16):
        a = {n: bool((code >> (3 - k)) & 1) for k, n in enumerate(names)}
        if (a["x"] or not a["y"]) and (not a["z"] or a["w"]):
            want.append(a)
    assert got == want
    assert be.pick(u, names) == want[0]
    assert be.pick(bdd.false, names) is None
    # a care bit outside the support doubles the models
    bdd.declare("v")
    assert len(list(be.pick_iter(u, [*names, "v"]))) == 2 * len(want)
