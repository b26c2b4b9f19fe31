"""RunConfig.validate: the settings added for hands, Grasp Select overrides and the A5
contract are checked at the boundary, naming the value and the config source."""

import pytest

from gaitopt.errors import InputError
from gaitopt.sim.api import RunConfig


@pytest.mark.parametrize("key, value", [
    ("hand", "nope"),
    ("grasp_select", "nope"),
    ("a5_contract", "no"),
    ("max_steps", 2.5),
    ("max_steps", "10"),
    ("drift_bound_m", 0.0),
    ("drift_bound_m", float("inf")),
    ("drift_bound_m", "5mm"),
    ("plan_margin_deg", -1.0),
    ("plan_margin_deg", 45.0),
])
def test_validate_rejects_bad_new_settings_with_source(key, value):
    cfg = RunConfig(plant="kinematic", **{key: value})
    with pytest.raises(InputError, match=rf"cfg\.toml: {key}=") as ei:
        cfg.validate("cfg.toml")
    assert ei.value.param == key and ei.value.value == value


def test_validate_accepts_registered_names():
    for hand in ("default", "table2"):
        RunConfig(plant="kinematic", hand=hand).validate("cfg.toml")
    for gs in (None, "ours", "paper", "ours_viable", "ours_lookahead"):
        RunConfig(plant="kinematic", grasp_select=gs).validate("cfg.toml")
    RunConfig(plant="kinematic", max_steps=None, a5_contract=False).validate("cfg.toml")
