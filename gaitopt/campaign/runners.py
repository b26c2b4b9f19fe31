"""Run functions a campaign can call, by name.

A run function takes one run's parameters (a JSON-ready dict, keys as in the campaign file) and
returns the ``gaitopt run --json`` payload: a dict with at least ``works`` (bool) and, for the
gait runner, ``net_rotation_deg``, ``grasp_switches``, ``dropped``, ``max_center_drift_m``,
``wall_seconds``, ``sim_seconds``, ``assumption_violations``.

Runners are registered as dotted paths ``"module:function"``, never as function objects: the
worker processes (local or on a Dask cluster) import the function themselves, so nothing has to
be pickled and the library imports without the simulator. A campaign file's ``runner`` is either
a registered name or a dotted path ``module:function`` (how tests plug in their fixtures).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from gaitopt.errors import InputError
from gaitopt.registry import Registry

RunFunction = Callable[[dict[str, Any]], dict[str, Any]]

#: runner name -> ``"module:function"``
RUNNERS: Registry[str] = Registry("campaign runner")
RUNNERS.add("gait", "gaitopt.campaign.runners:gait_runner")

#: the fields of ``gaitopt run --json`` every report and export knows about
RESULT_FIELDS = (
    "works", "net_rotation_deg", "grasp_switches", "dropped", "max_center_drift_m",
    "wall_seconds", "sim_seconds", "assumption_violations",
)


def runner_path(name: str, source: str | None = None) -> str:
    """Dotted path ``module:function`` of the runner ``name`` (a registered name or a path)."""
    if ":" in name:
        mod, _, attr = name.partition(":")
        if not mod or not attr:
            raise InputError("runner", name, "expected 'module:function'", source)
        return name
    return RUNNERS.get(name, source)


def import_runner(path: str, source: str | None = None) -> RunFunction:
    """Import the run function at ``path`` (``module:function``); InputError if impossible."""
    mod, _, attr = path.partition(":")
    try:
        module = importlib.import_module(mod)
    except ImportError as exc:
        raise InputError("runner", path, f"cannot import module {mod!r}: {exc}", source) from None
    fn = getattr(module, attr, None)
    if not callable(fn):
        raise InputError("runner", path, f"module {mod!r} has no function {attr!r}", source)
    return fn


def gait_runner(config: dict[str, Any]) -> dict[str, Any]:
    """One closed-loop gait run (issue 6's ``gaitopt.sim.api.run_config``).

    ``config`` holds the campaign axes (``mu_deg`` degrees, ``a`` metres, ``b_over_a``, ``M``,
    ``N``, ``controller``, ``primitives``, ``plant``, ``rotation_deg`` degrees, ``seed``,
    ``hand``: a hand name, ``designed_M<k>`` meaning ``hand = "designed"`` with ``M = k``). The
    simulator gets the semi-major axis ``b = a * b_over_a`` (metres) instead of ``b_over_a``,
    ``frames = False`` (campaigns draw no figures), and only the settings its ``RunConfig``
    knows, less ``seed``: the campaign's seed draws its samples and distinguishes run keys; it
    is not the run's batch member (``RunConfig.seed``, a squeeze perturbation), so a campaign
    reproduces its stored rows whatever its seed. A pybullet run builds its world in this
    worker process's DIRECT client (connected once per process, see
    :func:`gaitopt.campaign.worker.pybullet_client`), not in a client of its own.
    """
    import dataclasses

    from gaitopt.sim import api  # lazy: the library imports without the simulator

    cfg = dict(config)
    hand = cfg.get("hand")
    if isinstance(hand, str) and hand.startswith("designed_M"):
        # the designed hand with that many fingers (campaign axis ``hand``)
        cfg["hand"], cfg["M"] = "designed", int(hand[len("designed_M"):])
    if "a" in cfg and "b_over_a" in cfg and "b" not in cfg:
        cfg["b"] = float(cfg["a"]) * float(cfg.pop("b_over_a"))
    run_cfg = getattr(api, "RunConfig", None)
    if run_cfg is not None and dataclasses.is_dataclass(run_cfg):
        known = {f.name for f in dataclasses.fields(run_cfg)}
        if "frames" in known:
            cfg.setdefault("frames", False)
        cfg.pop("seed", None)
        cfg = {k: v for k, v in cfg.items() if k in known}
    client = None
    if cfg.get("plant") == "pybullet":
        from gaitopt.campaign.worker import pybullet_client

        client = pybullet_client()
    return api.run_config(cfg, client=client)


# checked by the parent before a campaign starts (the import itself is done in the workers)
gait_runner.requires = "gaitopt.sim.api:run_config"  # type: ignore[attr-defined]


def check_runner(path: str, source: str | None = None) -> RunFunction:
    """Import the run function at ``path`` and what it declares it ``requires`` (a
    ``module:function`` path), so that a campaign fails before its first run, not in each."""
    fn = import_runner(path, source)
    req = getattr(fn, "requires", None)
    if isinstance(req, str):
        import_runner(req, source)
    return fn
