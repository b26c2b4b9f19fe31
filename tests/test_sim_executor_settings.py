"""ExecutorSettings.validate: every field is checked, a bad value raises InputError naming the
field, the value and the source; the defaults and the settings the run API and the tests use
pass; the Executor validates its settings before it touches anything else."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gaitopt.errors import InputError
from gaitopt.sim.executor import Executor, ExecutorSettings

NAN, INF = math.nan, math.inf

#: field -> bad values (each must be refused on its own)
BAD: dict[str, list[object]] = {
    "direction": [0, 2, -2, 0.5, 1.0, True, "1", None],
    "rotation_goal_deg": [0.0, -1.0, NAN, INF, "360", None, True],
    "phi_dot": [0.0, -0.8, NAN, INF, "0.8", None],
    "joint_speed": [0.0, -12.0, NAN, INF, None],
    "settle_s": [0.0, -0.03, NAN, INF, None],
    "hold_s": [0.0, -0.02, NAN, INF, None],
    "max_steps": [0, -1, 1.5, 400.0, True, NAN, None, "400"],
    "max_manipulate_deg": [0.0, -2.0, NAN, INF, "2"],
    "alternations": [0, -3, 2.5, True, None],
    "drift_bound_m": [0.0, -0.005, NAN, INF, None],
    "mu_deg": [0.0, -10.0, 90.0, 120.0, NAN, None, "45"],
    "N": [0, 2, -8, 8.5, 8.0, True, None],
    "frames": [1, 0, "yes", None],
    "on_violation": ["Stop", "ignore", "", None, 1],
    "limit_early_deg": [-0.5, 90.0, NAN, INF, None, "1.5"],
    "a5_contract": [1, "true", None],
    "contract_slack_deg": [-0.25, 90.0, NAN, INF, None],
    "measure_limits": ["Always", "manipulate", "", None, 1],
}


def test_every_field_has_bad_values() -> None:
    """A field added to ExecutorSettings needs a check and a row in BAD."""
    assert set(BAD) == {f.name for f in dataclasses.fields(ExecutorSettings)}


@pytest.mark.parametrize(("name", "value"),
                         [(n, v) for n, vs in BAD.items() for v in vs],
                         ids=lambda x: repr(x) if not isinstance(x, str) else x)
def test_bad_field_names_it(name: str, value: object) -> None:
    cfg = dataclasses.replace(ExecutorSettings(), **{name: value})
    with pytest.raises(InputError) as err:
        cfg.validate("here.toml:3")
    assert err.value.param == name
    assert err.value.source == "here.toml:3"
    text = str(err.value)
    assert text.startswith(f"here.toml:3: {name}=")
    assert repr(value) in text


def test_default_source() -> None:
    with pytest.raises(InputError, match=r"^ExecutorSettings: phi_dot=-1\.0"):
        ExecutorSettings(phi_dot=-1.0).validate()


@pytest.mark.parametrize("cfg", [
    ExecutorSettings(),
    ExecutorSettings(direction=-1, max_manipulate_deg=None, on_violation="resync",
                     limit_early_deg=0.0, contract_slack_deg=0.0, a5_contract=False),
    # what tests/test_sim_executor.py and the run API build
    ExecutorSettings(mu_deg=40.0, max_manipulate_deg=2.0, max_steps=40,
                     rotation_goal_deg=1e6, frames=False),
    ExecutorSettings(mu_deg=40.0, N=256, max_steps=3000, limit_early_deg=1.5),
    # numpy scalars are numbers too
    ExecutorSettings(direction=np.int64(-1), N=np.int64(64), max_steps=np.int32(10),
                     phi_dot=np.float64(0.5), frames=np.bool_(True), mu_deg=np.float32(30)),
    ExecutorSettings(rotation_goal_deg=1, phi_dot=1, mu_deg=45, limit_early_deg=1),
], ids=["defaults", "resync", "tests", "planner", "numpy", "ints"])
def test_good_settings_pass(cfg: ExecutorSettings) -> None:
    cfg.validate()


def test_executor_validates_first() -> None:
    """Bad settings are refused before the executor looks at the hand, strategy or plant
    (none given here)."""
    with pytest.raises(InputError) as err:
        Executor(None, None, None, None, None, None,  # type: ignore[arg-type]
                 ExecutorSettings(on_violation="skip"), None)  # type: ignore[arg-type]
    assert err.value.param == "on_violation"
    assert err.value.source == "ExecutorSettings"
