"""Seeded batches: a cell is judged over perturbed runs (``run_batch``, ``gaitopt run --seeds``)."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import pytest

from gaitopt.errors import InputError
from gaitopt.sim import api
from gaitopt.sim.api import SEED_SQUEEZE_N, RunConfig, run_batch
from gaitopt.sim.plant import PlantConfig


def test_each_seed_perturbs_the_squeeze_the_plant_gets(monkeypatch):
    seen: list[float] = []
    real = api.make_plant

    def spy(name: str, source: str | None = None) -> Any:
        plant = real(name, source)
        reset = plant.reset

        def rec_reset(geo, shape, cfg, theta0, pose0):  # type: ignore[no-untyped-def]
            seen.append(cfg.squeeze_N)
            return reset(geo, shape, cfg, theta0, pose0)

        plant.reset = rec_reset  # type: ignore[method-assign]
        return plant

    monkeypatch.setattr(api, "make_plant", spy)
    cfg = RunConfig(plant="kinematic", a=0.07, b=0.077, mu_deg=40.0, rotation_deg=5.0,
                    frames=False)
    batch = run_batch(cfg, 3)
    base = PlantConfig().squeeze_N
    assert seen == [base, base + SEED_SQUEEZE_N, base + 2 * SEED_SQUEEZE_N]
    assert [r["config"]["seed"] for r in batch["runs"]] == [0, 1, 2]


@pytest.mark.parametrize(("good", "works"), [(9, True), (10, True), (8, False)])
def test_a_cell_works_when_nine_in_ten_runs_reach_the_goal_without_a_drop(monkeypatch, good,
                                                                         works):
    class Rec:
        def __init__(self, ok: bool) -> None:
            self.ok = ok

        def summary(self) -> dict[str, Any]:
            return {"works": self.ok, "dropped": not self.ok}

    def fake_run(config: RunConfig, client: int | None = None) -> Rec:
        return Rec(config.seed < good)

    monkeypatch.setattr(api, "run", fake_run)
    batch = run_batch(RunConfig(), 10)
    assert batch["works_runs"] == good
    assert batch["dropped_runs"] == 10 - good
    assert batch["works"] is works


@pytest.mark.parametrize("seeds", [0, -3, True, 2.0])
def test_a_bad_batch_size_is_named(seeds):
    with pytest.raises(InputError, match="seeds"):
        run_batch(RunConfig(), seeds)  # type: ignore[arg-type]


def test_a_bad_seed_is_named():
    with pytest.raises(InputError, match="seed"):
        dataclasses.replace(RunConfig(), seed=-1).validate()


def test_gaitopt_run_seeds_prints_the_batch_and_its_verdict(capsys):
    from gaitopt.cli import main

    rc = main(["run", "--plant", "kinematic", "--a", "0.07", "--b", "0.077", "--mu", "40",
               "--rotation", "5", "--seeds", "2", "--json"])
    out = capsys.readouterr()
    batch = json.loads(out.out)
    assert rc == 0
    assert batch["seeds"] == 2 and batch["works_runs"] == 2 and batch["works"] is True
    assert [r["config"]["seed"] for r in batch["runs"]] == [0, 1]
    assert "seed 1:" in out.err
