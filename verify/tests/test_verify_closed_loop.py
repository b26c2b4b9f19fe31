"""The runtime monitor in the closed loop (issue 6's executor feeds it), on both plants.

Marked slow: ``tests/test_sim_executor.py`` already covers the kinematic A5 case in the default
run; these add the pybullet plant and check the monitor's report of a whole run.
"""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.slow


def test_planner2_limit_after_a_gait_is_A5_on_the_kinematic_plant():
    """The paper's executor (no A5 contract, ``a5_contract=False``) at N = 8: a limit right
    after a gait, which the monitor names A5."""
    from gaitopt.sim.api import RunConfig, run

    rec = run(RunConfig(controller="gait_planner_2", plant="kinematic", N=8, frames=False,
                        max_steps=200, a5_contract=False))
    s = rec.summary()
    first = s["assumption_violations"][0]
    assert first["clause"] == "A5" and "env_safety clause A5" in first["message"]
    assert first["time"] > 0 and first["step"] >= 1
    assert not s["guarantee_violations"]


@pytest.mark.parametrize("plant", ["kinematic", "pybullet"])
def test_controller_run_keeps_every_guarantee(plant):
    from gaitopt.sim.api import RunConfig, run

    rec = run(RunConfig(controller="gait_controller", plant=plant, rotation_deg=90.0,
                        frames=False, max_steps=120))
    s = rec.summary()
    assert not s["guarantee_violations"], s["guarantee_violations"]
    assert all(v["clause"] in {"A1", "A2", "A3", "A4"} for v in s["assumption_violations"])
