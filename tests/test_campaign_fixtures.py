"""Test fixtures for campaigns: run functions whose results are computed from the config.

NOT a simulator. ``deterministic`` is a made-up but fixed function of the parameters (so that
every campaign test has an independent reference: call it directly). ``crashy`` misbehaves on
purpose for chosen friction angles. Worker processes import this module by its dotted path
``test_campaign_fixtures:<name>`` (the tests directory is on their import path).

``GAITOPT_FIXTURE_SLEEP`` (seconds, environment) makes each deterministic run sleep first, so
that a test can kill a campaign in the middle.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import time
from typing import Any


def deterministic(config: dict[str, Any]) -> dict[str, Any]:
    """A fake gait payload: works when mu is large enough for the object's elongation (ours
    tolerates 10 deg less friction than paper), rotation falls with b/a; all fields fixed
    functions of ``config``."""
    delay = float(os.environ.get("GAITOPT_FIXTURE_SLEEP", "0"))
    if delay > 0:
        time.sleep(delay)
    mu = float(config.get("mu_deg", 45.0))
    a = float(config.get("a", 0.07))
    ba = float(config.get("b_over_a", 1.1))
    ours = config.get("primitives", "ours") == "ours"
    need = 20.0 + 40.0 * (ba - 1.0) + (0.0 if ours else 10.0) + 100.0 * (a - 0.07)
    works = mu >= need
    switches = 4 + round(10 * (ba - 1.0)) + (0 if ours else 2)
    rot = (720.0 if works else 180.0 + 3.0 * mu) * (1.0 if ours else 0.8)
    h = int(hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:8], 16)
    return {
        "works": works,
        "net_rotation_deg": round(rot, 6),
        "grasp_switches": switches,
        "dropped": not works and mu < need - 10.0,
        "max_center_drift_m": round(1e-4 * (1 + h % 50), 8),
        "wall_seconds": round(0.5 + (h % 100) / 100.0, 4),
        "sim_seconds": round(rot / 25.0, 4),
        "assumption_violations": [] if works else [{"clause": "A4", "step": h % 17}],
    }


def crashy(config: dict[str, Any]) -> dict[str, Any]:
    """Misbehaves by friction angle: 11 raises, 12 exits the process, 13 SIGKILLs itself,
    14 hangs (timeout), 16 returns a list; anything else is :func:`deterministic`."""
    mu = float(config.get("mu_deg", 45.0))
    if mu == 11:
        raise ValueError("fixture failure at mu=11")
    if mu == 12:
        os._exit(3)
    if mu == 13:
        os.kill(os.getpid(), signal.SIGKILL)
    if mu == 14:
        time.sleep(60)
    if mu == 16:
        return [1, 2, 3]  # type: ignore[return-value]
    return deterministic(config)


def test_deterministic_is_a_function_of_the_config() -> None:
    cfg = {"mu_deg": 30.0, "a": 0.07, "b_over_a": 1.2, "primitives": "paper", "seed": 0}
    assert deterministic(dict(cfg)) == deterministic(dict(cfg))
    assert deterministic(cfg) != deterministic({**cfg, "primitives": "ours"})


def test_deterministic_ours_tolerates_lower_friction() -> None:
    base = {"a": 0.07, "b_over_a": 1.0, "seed": 0}
    assert deterministic({**base, "mu_deg": 25.0, "primitives": "ours"})["works"]
    assert not deterministic({**base, "mu_deg": 25.0, "primitives": "paper"})["works"]


def probe(config: dict[str, Any]) -> dict[str, Any]:
    """Reports on the worker process itself: pid, whether pybullet is loaded, and (for the
    pybullet plant) the process's DIRECT client id."""
    import sys

    from gaitopt.campaign.worker import pybullet_client

    loaded_before = "pybullet" in sys.modules
    client = pybullet_client() if config.get("plant") == "pybullet" else None
    return {"works": True, "pid": os.getpid(), "pybullet_loaded_before": loaded_before,
            "client": client}


def needs_missing(config: dict[str, Any]) -> dict[str, Any]:
    """A runner declaring a requirement that is not installed (like the gait runner without
    the simulator): a campaign using it must fail before its first run."""
    return {"works": True}


needs_missing.requires = "gaitopt_no_such_module:run"  # type: ignore[attr-defined]


def budgeted(config: dict[str, Any]) -> dict[str, Any]:
    """CPU-bound until stopped, for the CPU-limit tests, by friction angle: 41 works until the
    limit exception and returns what it achieved (like the gait executor), 42 lets the
    exception escape, 43 swallows the first one and returns at the second; anything else is
    :func:`deterministic`."""
    from gaitopt.errors import GaitoptError

    mu = float(config.get("mu_deg", 45.0))
    if mu not in (41.0, 42.0, 43.0):
        return deterministic(config)
    progress = 0
    caught = 0
    while True:
        try:
            for _ in range(10**9):
                progress += 1  # pure CPU work: counts up until the worker's timer fires
        except GaitoptError as exc:
            caught += 1
            if mu == 42.0:
                raise
            if mu == 43.0 and caught == 1:
                continue
            return {"works": False, "net_rotation_deg": 1.0, "grasp_switches": caught,
                    "error": f"{type(exc).__name__}: {exc}", "progress_made": progress > 0}
