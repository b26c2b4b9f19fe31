"""Public run API: hand, object, strategy, plant, run.

The whole closed loop in a few lines::

    from gaitopt.sim.api import RunConfig, run
    rec = run(RunConfig(controller="gait_controller", a=0.06, b=0.078, mu_deg=45,
                        plant="pybullet", primitives="ours", rotation_deg=360))
    print(rec.summary()["net_rotation_deg"], rec.works)

or, piece by piece (what :func:`run` does)::

    shape = Ellipse(a, b); hand = default_hand(shape)            # gaitopt.core
    strategy = strategy_table("gait_controller", M=3)            # synthesized, cached
    plant = make_plant("pybullet"); prims = make_primitives("ours", hand, shape, mu_deg)
    say("start grasp")
    theta0 = initial_configuration(hand, shape, mu_deg, on=[0, 1])
    plant.reset(hand_geometry(hand), shape, PlantConfig(mu_deg=mu_deg), theta0, (0, 0, 0))
    record = Executor(hand, shape, strategy, load_mapping(), plant, prims, settings,
                      RunRecord(config)).run()

:func:`run_config` takes and returns plain dicts (the ``gaitopt run --json`` payload), for
worker processes (the campaign runner): it builds everything from the dict, so it is picklable
and deterministic per configuration (the synthesized strategy is cached per process; synthesis
itself is deterministic).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gaitopt.core.hand import Hand
from gaitopt.core.hands import make_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError
from gaitopt.sim.executor import Executor, ExecutorSettings
from gaitopt.sim.mapping import load_mapping
from gaitopt.sim.plant import PlantConfig, hand_geometry, make_plant
from gaitopt.sim.record import RunRecord
from gaitopt.sim.setup import ahead_finger, initial_configuration
from gaitopt.sim.strategy import StrategyTable
from gaitopt.sim.table2 import row_cells, table2  # noqa: F401 -- part of the run API

CONTROLLERS = ("gait_controller", "gait_planner_1", "gait_planner_2")
#: default ``limit_early_deg`` per plant (see :class:`RunConfig`). Not 0 in the kinematic plant
#: either: at the exact COLLISION_DETECT limit the link axis touches the object, so the link
#: capsule overlaps it by its radius and every lift path fails Finger Move's fcl check
#: (Table II row 1, kinematic: 0 deg stops at 19.6 deg, 2 switches; 1.5 deg: 72 deg, 10)
LIMIT_EARLY_DEG = {"kinematic": 1.5, "pybullet": 1.5}
#: with ``RunConfig.limit_early_deg`` None and the ``ours_viable`` selector: when the viability
#: kernel at the plant's default is empty (the model admits no sustained gait), these smaller
#: declarations are tried in order, the first with a non-empty kernel is used (Table II's 5.2,
#: a = .065, b = 1.25a, mu = 35: empty at 1.5 deg, 32,205 viable states at 0.5, 720 deg in the
#: kinematic plant). Not the default everywhere: at 0.5 or 0 deg row 1.1 stops at ~484 deg (a
#: lift from that near-limit state finds no clear retreat), while at 1.5 deg it does 720.
LIMIT_EARLY_FALLBACK_DEG = (0.5, 0.0)
#: default ``plan_margin_deg`` per plant (see :class:`RunConfig`): the kinematic plant realizes
#: any force-closure grasp exactly, pybullet needs the squeeze line inside the cone by a few
#: degrees (Bullet's normals are up to about 3 deg off, the object impedance adds its wrench;
#: ``docs/pybullet.md``)
PLAN_MARGIN_DEG = {"kinematic": 0.0, "pybullet": 5.0}
#: default ``limit_tie_deg`` per plant (see :class:`RunConfig`): the kinematic plant fires the
#: limit the model predicts; in pybullet the contacts sit a few tenths of a millimetre and
#: half a degree of phi off the model's, enough to fire the other finger's limit first when
#: the two are close (Table II 5.2: finger 1 at 7.1 deg where the model has finger 0 at 9.0)
LIMIT_TIE_DEG = {"kinematic": 0.0, "pybullet": 2.0}
#: default ``joint_speed`` (rad/s) per plant (see :class:`RunConfig`): a Finger Move path of
#: joint length ``L`` takes ``1.6 L / joint_speed`` on a cosine profile (peak speed about
#: ``joint_speed``). Lifts and placements are most of a pybullet gait's simulated time (a
#: lift parks the finger clear of the turning object); on Table II 2.1, 90 deg, 12 / 24 / 36 /
#: 48 rad/s give the same 15 switches and 0.14-0.31 mm of drift, at 19.8 / 11.9 / 9.3 / 8.2 s
#: simulated. The kinematic plant's runs do not depend on it
JOINT_SPEED = {"kinematic": 12.0, "pybullet": 24.0}
#: sectors of a planner run when ``RunConfig.N`` is None. The planners' assumption A5 is a
#: contract the executor and Grasp Select must keep (:mod:`gaitopt.sim.executor`, *The A5
#: contract*): after a gait the grasp must turn the object past the next sector boundary,
#: up to ``(1 + SECTOR_OVERSHOOT) w + contract_slack`` = 1.9 deg at N = 256 (w = 1.4 deg),
#: 3.5 at 128, 6.7 at 64, 52 at the paper's 8, against the 1-20 deg (median about 5) that a
#: grasp of this hand turns Table II's ellipses (kinematic Gait Controller runs). Measured
#: (``gaitopt run --plant kinematic --controller gait_planner_2 --alternations 10``, our
#: primitives): row 1 stops at 94 deg with N = 64 (no target with 5.9 deg of room) and at 97
#: deg with N = 128 (a Grasp Select dead end), and completes the 10 alternations with N = 256
#: (212 grasp switches, no assumption violated); row 2 (mu = 40) completes them at 64 and 256.
#: A multiple of 8 keeps the paper's sector angles exact (GOAL = 3N/8, T_A = N/8, ...).
PLANNER_N = 256
#: squeeze perturbation (N) per seed of a batch (:attr:`RunConfig.seed`)
SEED_SQUEEZE_N = 1e-7
#: a cell works in pybullet when at least this fraction of its seeded runs works
BATCH_WORKS_FRACTION = 0.9
#: strategy steps of a Gait Controller run when ``RunConfig.max_steps`` is None: at least
#: this, and ``CONTROLLER_STEPS_PER_DEG`` per degree of the goal (720 deg at Table II's 5.2
#: took 637 steps, 173 grasp switches)
CONTROLLER_MAX_STEPS = 600
CONTROLLER_STEPS_PER_DEG = 1.5
#: planners: ``CONTROLLER_MAX_STEPS + STEPS_PER_SECTOR * (sectors the goal needs crossed)``
#: (measured: 2.6 steps per sector crossed, torque, hold and gait steps together)
STEPS_PER_SECTOR = 6


@dataclass
class RunConfig:
    """One run. Units: metres, degrees (``mu_deg``, ``rotation_deg``), rad/s (``phi_dot``).

    ``controller``: one of :data:`CONTROLLERS`; ``a``, ``b``: ellipse semi-axes (body x, y);
    ``mu_deg``: friction angle; ``plant``: ``pybullet`` | ``kinematic``; ``primitives``:
    ``ours`` | ``paper``; ``rotation_deg``: the Gait Controller's goal (sign = direction);
    ``M`` fingers, ``N`` sectors (planners; None: :data:`PLANNER_N`; the Gait Controller
    does not use it); ``alternations``: Gait Planner 2's goal count; ``max_steps``: strategy
    steps before the run stops (None: :func:`default_max_steps`);
    ``strategy_file``: a strategy JSON to use instead of synthesizing; ``jsonl``: write every
    step to this JSON-lines file as it happens; ``plant_settings``: overrides of
    :class:`~gaitopt.sim.plant.PlantConfig` fields; ``spec_params``: overrides of the spec
    parameters (:func:`spec_params`); ``on_violation``: ``stop`` at an assumption violation,
    ``resync`` (record it and go on from a strategy node agreeing with the measured state) or
    ``recover`` (:mod:`gaitopt.sim.recovery`: resync to a winning node, re-synthesize from the
    measured state, patch the strategy locally, weaken the assumption; kind and latency in
    ``record.recoveries``); ``recovery``: the kinds ``recover`` tries, in order (None: all,
    :data:`gaitopt.sim.recovery.KINDS`);
    ``limit_early_deg``: declare a planned limit this much object rotation (deg) before the
    plan reaches it (:class:`~gaitopt.sim.executor.ExecutorSettings`; None: the plant's
    default, :data:`LIMIT_EARLY_DEG`); ``grasp_select``: a ``GRASP_SELECT`` registry name
    replacing the primitive set's own Grasp Select (None: the set's own); ``hand``: a
    :data:`gaitopt.core.hands.HANDS` name (the hand design for this object and friction);
    ``a5_contract``: the planners' executor keeps assumption A5 true with the primitives
    (:mod:`gaitopt.sim.executor`, *The A5 contract*); False reproduces the paper's executor,
    which leaves it to chance. ``plan_margin_deg``: our primitives plan with the friction
    angle ``mu_deg - plan_margin_deg`` and fall back to ``mu_deg`` only where Grasp Select
    finds nothing with the margin (:class:`~gaitopt.sim.prims.MarginPrimitives`; None: the
    plant's default, :data:`PLAN_MARGIN_DEG`, capped at ``mu_deg / 2``; an explicit value in
    ``[0, mu_deg)`` is used as given; the paper's primitives always plan at ``mu_deg``, as
    printed). The record's config carries the margin used (``plan_margin_used_deg``).
    ``limit_tie_deg``: where the grasping fingers' rotations until a limit are within it,
    the viability kernel asks the successor of either limit to be viable (None: the plant's
    default, :data:`LIMIT_TIE_DEG`). ``seed``: the member of a seeded batch
    (:func:`run_batch`): the squeeze is perturbed by ``seed * SEED_SQUEEZE_N`` (0: the
    unperturbed run), which in pybullet is enough to take a chaotic run down another path;
    the kinematic plant has no forces and ignores it.
    ``joint_speed``: Finger Move's joint-path speed (rad/s; None: the plant's default,
    :data:`JOINT_SPEED`).
    ``paper_settings``: the named settings of the paper's primitives
    (:data:`gaitopt.primitives.paper.PAPER_SETTINGS`: park pose, friction fractions,
    GET_FEASIBLE's left/right, database resolution, start grasp, elbow branches, when the
    executor reads limits); None: ``paper2012`` on the
    ``paper2012`` hand (the reproduction configuration, ``docs/reproduction.md``), else
    ``gaitopt``. The record's config carries the one used (``paper_settings_used``).
    """

    controller: str = "gait_controller"
    a: float = 0.06
    b: float = 0.078
    mu_deg: float = 45.0
    plant: str = "pybullet"
    primitives: str = "ours"
    rotation_deg: float = 360.0
    M: int = 3
    N: int | None = None
    alternations: int = 10
    max_steps: int | None = None
    phi_dot: float = 0.8
    drift_bound_m: float = 0.005
    strategy_file: str | None = None
    jsonl: str | None = None
    frames: bool = True
    plant_settings: dict[str, Any] = field(default_factory=dict)
    spec_params: dict[str, int] = field(default_factory=dict)
    on_violation: str = "stop"
    recovery: tuple[str, ...] | None = None
    limit_early_deg: float | None = None
    grasp_select: str | None = None
    plan_margin_deg: float | None = None
    hand: str = "default"
    a5_contract: bool = True
    seed: int = 0
    limit_tie_deg: float | None = None
    paper_settings: str | None = None
    joint_speed: float | None = None

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "run config") -> RunConfig:
        """Build from a dict; an unknown key raises :class:`InputError` naming it."""
        names = {f.name for f in dataclasses.fields(cls)}
        for k in d:
            if k not in names:
                raise InputError(k, d[k], f"unknown run setting; valid: {', '.join(sorted(names))}",
                                 source)
        cfg = cls(**d)
        cfg.validate(source)
        return cfg

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def validate(self, source: str = "RunConfig") -> None:
        if self.controller not in CONTROLLERS:
            raise InputError("controller", self.controller, f"valid: {', '.join(CONTROLLERS)}",
                             source)
        for name in ("a", "b"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(name, v, "must be a positive finite length (m)", source)
        if not (math.isfinite(self.mu_deg) and 0 < self.mu_deg < 90):
            raise InputError("mu_deg", self.mu_deg, "friction angle must be in (0, 90) deg",
                             source)
        if self.plant not in ("pybullet", "kinematic"):
            raise InputError("plant", self.plant, "valid: kinematic, pybullet", source)
        if self.primitives not in ("ours", "paper"):
            raise InputError("primitives", self.primitives, "valid: ours, paper", source)
        if not (math.isfinite(self.rotation_deg) and self.rotation_deg != 0):
            raise InputError("rotation_deg", self.rotation_deg, "must be finite and non-zero",
                             source)
        if int(self.M) != self.M or self.M < 3:
            raise InputError("M", self.M, "must be an integer >= 3", source)
        if self.N is not None and (not isinstance(self.N, (int, float)) or int(self.N) != self.N
                                   or self.N < 3):
            raise InputError("N", self.N, "must be an integer >= 3 (or None: the default)",
                             source)
        if not (isinstance(self.drift_bound_m, (int, float))
                and math.isfinite(self.drift_bound_m) and self.drift_bound_m > 0):
            raise InputError("drift_bound_m", self.drift_bound_m,
                             "must be a positive finite distance (m)", source)
        if not (math.isfinite(self.phi_dot) and self.phi_dot > 0):
            raise InputError("phi_dot", self.phi_dot, "must be > 0 rad/s", source)
        if self.on_violation not in ("stop", "resync", "recover"):
            raise InputError("on_violation", self.on_violation, "valid: recover, resync, stop",
                             source)
        if self.recovery is not None:
            from gaitopt.sim.recovery import KINDS

            kinds = self.recovery
            if (isinstance(kinds, str) or not isinstance(kinds, (tuple, list)) or not kinds
                    or any(k not in KINDS for k in kinds)):
                raise InputError("recovery", kinds, f"must be a non-empty list of "
                                 f"{', '.join(KINDS)} (or None: all, in that order)", source)
        if self.limit_early_deg is not None and not (
                math.isfinite(self.limit_early_deg) and 0 <= self.limit_early_deg < 90):
            raise InputError("limit_early_deg", self.limit_early_deg, "must be in [0, 90) deg",
                             source)
        if self.max_steps is not None and not (
                isinstance(self.max_steps, int) and not isinstance(self.max_steps, bool)
                and self.max_steps >= 1):
            raise InputError("max_steps", self.max_steps,
                             "must be an integer >= 1 (or None: the default)", source)
        if self.alternations < 1:
            raise InputError("max_steps/alternations", (self.max_steps, self.alternations),
                             "must be >= 1", source)
        # names of pluggable pieces and the contract switch: checked here, with this source,
        # not later inside run() (where the source would be lost)
        from gaitopt.core.hands import HANDS
        from gaitopt.primitives import GRASP_SELECT

        if not isinstance(self.hand, str) or self.hand not in HANDS:
            raise InputError("hand", self.hand, f"unknown hand; valid: {', '.join(HANDS)}",
                             source)
        if self.grasp_select is not None and (not isinstance(self.grasp_select, str)
                                              or self.grasp_select not in GRASP_SELECT):
            raise InputError("grasp_select", self.grasp_select,
                             f"unknown grasp select; valid: {', '.join(GRASP_SELECT)} "
                             "(or None: the primitive set's own)", source)
        if self.plan_margin_deg is not None and not (
                isinstance(self.plan_margin_deg, (int, float))
                and math.isfinite(self.plan_margin_deg)
                and 0 <= self.plan_margin_deg < self.mu_deg):
            raise InputError("plan_margin_deg", self.plan_margin_deg,
                             f"must be in [0, mu_deg = {self.mu_deg}) deg (or None: the "
                             "plant's default)", source)
        if self.joint_speed is not None and not (
                isinstance(self.joint_speed, (int, float)) and not isinstance(
                    self.joint_speed, bool)
                and math.isfinite(self.joint_speed) and self.joint_speed > 0):
            raise InputError("joint_speed", self.joint_speed,
                             "must be > 0 rad/s (or None: the plant's default)", source)
        if not isinstance(self.a5_contract, bool):
            raise InputError("a5_contract", self.a5_contract, "must be true or false", source)
        if self.limit_tie_deg is not None and not (
                isinstance(self.limit_tie_deg, (int, float))
                and not isinstance(self.limit_tie_deg, bool)
                and math.isfinite(self.limit_tie_deg) and 0 <= self.limit_tie_deg < 90):
            raise InputError("limit_tie_deg", self.limit_tie_deg,
                             "must be in [0, 90) deg (or None: the plant's default)", source)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError("seed", self.seed, "must be an integer >= 0", source)
        from gaitopt.primitives.paper import PAPER_SETTINGS

        if self.paper_settings is not None and (not isinstance(self.paper_settings, str)
                                                or self.paper_settings not in PAPER_SETTINGS):
            raise InputError("paper_settings", self.paper_settings,
                             f"unknown paper settings; valid: {', '.join(sorted(PAPER_SETTINGS))}"
                             " (or None: the hand's)", source)


    def resolved(self) -> RunConfig:
        """A copy with the defaults that depend on the controller filled in: ``N``
        (:data:`PLANNER_N`) and ``max_steps`` (:func:`default_max_steps`)."""
        N = int(self.N) if self.N is not None else PLANNER_N
        steps = (int(self.max_steps) if self.max_steps is not None else
                 default_max_steps(self.controller, N, int(self.alternations), self.spec_params,
                                   int(self.M), float(self.rotation_deg)))
        return dataclasses.replace(self, N=N, max_steps=steps)


def default_max_steps(controller: str, N: int, alternations: int,
                      overrides: dict[str, int] | None = None, M: int = 3,
                      rotation_deg: float = 360.0) -> int:
    """Strategy steps a run may take: for the Gait Controller :data:`CONTROLLER_MAX_STEPS` or
    :data:`CONTROLLER_STEPS_PER_DEG` per degree of ``rotation_deg``, whichever is more;
    for the planners that plus :data:`STEPS_PER_SECTOR` per sector the goal needs crossed
    (Planner 1: ``GOAL``; Planner 2: ``T_A`` and ``2 * alternations * |T_B - T_A|``)."""
    if controller == "gait_controller":
        return max(CONTROLLER_MAX_STEPS,
                   math.ceil(CONTROLLER_STEPS_PER_DEG * abs(float(rotation_deg))))
    p = spec_params(controller, M, N, overrides)
    if controller == "gait_planner_1":
        sectors = min(p["GOAL"], N - p["GOAL"])
    else:
        sectors = min(p["T_A"], N - p["T_A"]) + 2 * alternations * abs(p["T_B"] - p["T_A"])
    return CONTROLLER_MAX_STEPS + STEPS_PER_SECTOR * sectors


# ---------------------------------------------------------------------------- strategies


def spec_params(controller: str, M: int, N: int,
                overrides: dict[str, int] | None = None) -> dict[str, int]:
    """The spec parameters of a run. The planners' sector indices default to the paper's
    *angles* at any ``N``: ``GOAL = 3N/8`` (Planner 1's t3), ``T_A = N/8``, ``T_B = 3N/8``,
    ``T_BAN = N/2`` (Planner 2's t1, t3, t4), which are the paper's 3, 1, 3, 4 at N = 8;
    ``overrides`` replace any of them."""
    if controller == "gait_controller":
        params = {"M": int(M)}
    elif controller == "gait_planner_1":
        params = {"M": int(M), "N": int(N), "GOAL": (3 * int(N)) // 8}
    else:
        params = {"M": int(M), "N": int(N), "T_A": int(N) // 8, "T_B": (3 * int(N)) // 8,
                  "T_BAN": int(N) // 2}
    params.update(overrides or {})
    return params


@functools.lru_cache(maxsize=16)
def _synthesized(controller: str, params_key: tuple[tuple[str, int], ...]) -> str:
    from gaitopt.spec import load
    from gaitopt.synth import synthesize

    params = dict(params_key)
    spec = load(controller, params)
    res = synthesize(spec, counterstrategy=False, core=False)
    if not res.realizable or res.strategy is None:
        raise InputError("controller", controller, f"spec is unrealizable with {params}",
                         "gaitopt.sim.api")
    return json.dumps(res.strategy.to_json())


def strategy_table(controller: str, M: int = 3, N: int = 8,
                   strategy_file: str | None = None,
                   params: dict[str, int] | None = None) -> StrategyTable:
    """The strategy to run: ``strategy_file`` if given, else the synthesized strategy of the
    spec ``specs/<controller>.gr1`` with :func:`spec_params` (``M`` fingers, ``N`` sectors
    for the planners, ``params`` overrides)."""
    if strategy_file:
        return StrategyTable.load(strategy_file)
    p = spec_params(controller, M, N, params)
    return StrategyTable(json.loads(_synthesized(controller, tuple(sorted(p.items())))),
                         f"synthesized {controller} {p}")


def _monitor(controller: str, params: dict[str, int]) -> Any:
    try:
        from gaitopt_verify.monitor import Monitor

        from gaitopt.spec import load
    except ImportError:
        return None
    return Monitor(load(controller, params))


# ---------------------------------------------------------------------------- running


def joint_speed_used(config: RunConfig) -> float:
    """Finger Move's joint-path speed (rad/s) in a run of ``config``: ``joint_speed``, or the
    plant's default (:data:`JOINT_SPEED`)."""
    if config.joint_speed is None:
        return float(JOINT_SPEED[config.plant])
    return float(config.joint_speed)


def plan_margin_used(config: RunConfig) -> float:
    """The friction margin (deg) our primitives plan with in a run of ``config``: 0 for the
    paper's primitives; an explicit ``plan_margin_deg`` as given; else the plant's
    :data:`PLAN_MARGIN_DEG`, at most ``mu_deg / 2`` (low-friction cells keep a cone)."""
    if config.primitives == "paper":
        return 0.0
    if config.plan_margin_deg is None:
        return min(float(PLAN_MARGIN_DEG[config.plant]), 0.5 * config.mu_deg)
    return float(config.plan_margin_deg)


def paper_settings_used(config: RunConfig) -> str:
    """The :data:`gaitopt.primitives.paper.PAPER_SETTINGS` name a run of ``config`` gives the
    paper's primitives: ``config.paper_settings``, else ``paper2012`` on the ``paper2012``
    hand and ``gaitopt`` on any other."""
    if config.paper_settings is not None:
        return config.paper_settings
    return "paper2012" if config.hand == "paper2012" else "gaitopt"


def run(config: RunConfig, env_override: Any = None, client: int | None = None,
        progress: Callable[[RunRecord, Any], None] | None = None,
        stage: Callable[[str], None] | None = None, hand: Hand | None = None) -> RunRecord:
    """Run one closed-loop gait (module docstring); returns the record even when the run
    fails (``record.error`` / ``record.stop_reason`` say why). Bad settings raise
    :class:`InputError` before anything runs; a geometry where the fingers find no start
    grasp raises :class:`~gaitopt.errors.NoStartGrasp`.

    ``client``: a connected pybullet DIRECT client id for the pybullet plant to build its
    world in (a campaign worker's long-lived one), or None for a fresh client; pybullet only.
    ``progress(record, step)``: called after every strategy step (``RunRecord.on_step``);
    ``stage(what)``: called as each part of the preparation starts (the strategy, the
    primitives, the start grasp), which can take seconds before the first step.
    ``hand``: a :class:`~gaitopt.core.hand.Hand` to run instead of ``config.hand``'s (the
    designer checks a candidate placement with it; the record's config still names
    ``config.hand``).
    """
    say = stage if stage is not None else (lambda _what: None)
    config.validate()
    if client is not None and config.plant != "pybullet":
        raise InputError("client", client, f"a pybullet client id is for the pybullet plant, "
                         f"not plant={config.plant!r}", "run")
    config = config.resolved()
    from gaitopt.sim.prims import make_primitives

    shape = Ellipse(config.a, config.b)
    if hand is None:
        hand = make_hand(config.hand, shape, int(config.M), config.mu_deg, "hand")
    elif hand.M != int(config.M):
        raise InputError("hand", hand.M, f"the hand has {hand.M} fingers, config.M = "
                         f"{config.M}", "run")
    N = int(config.N or PLANNER_N)
    say("strategy: " + (config.strategy_file or f"synthesizing {config.controller}"))
    strategy = strategy_table(config.controller, int(config.M), N, config.strategy_file,
                              config.spec_params)
    mapping = load_mapping()
    direction = 1 if config.rotation_deg > 0 else -1
    # the early limit declaration: the run's own, or the plant's default unless the viability
    # kernel says the model admits no sustained gait with it (LIMIT_EARLY_FALLBACK_DEG)
    if config.limit_early_deg is not None:
        earlies: tuple[float, ...] = (float(config.limit_early_deg),)
    else:
        d = LIMIT_EARLY_DEG[config.plant]
        earlies = (d, *(e for e in LIMIT_EARLY_FALLBACK_DEG if e < d))
    margin = plan_margin_used(config)
    tie = float(LIMIT_TIE_DEG[config.plant] if config.limit_tie_deg is None
                else config.limit_tie_deg)
    paper_settings = paper_settings_used(config)
    # for M > 3 the strategy names the finger placed at each switch; the executor may exchange
    # two off fingers' labels (RelabeledStrategy), so the kernel may use any off finger, except
    # under recovery, which keeps the labels: there it serves the strategy's own choices
    aux_policy: Any = (strategy.aux_choices() if int(config.M) > 3
                       and config.on_violation == "recover" else "any")
    for early in earlies:
        say(f"primitives {config.primitives} (limit declared {early:g} deg early)")
        # the viability kernel models the executor's own early declaration
        prims = make_primitives(config.primitives, hand, shape, config.mu_deg,
                                config.grasp_select, limit_early_deg=early,
                                plan_margin_deg=margin, limit_tie_deg=tie,
                                paper_settings=paper_settings, aux_policy=aux_policy)
        viable = getattr(prims, "kernel_viable_states", lambda _d: None)(direction)
        if viable is None or viable > 0:
            break
    paper_cfg = getattr(prims, "paper_settings", None)
    init = strategy.initial({n: False for n in strategy.env})
    on = [i for i in range(int(config.M)) if strategy.state(init)[f"p{i}"]]
    check = getattr(prims, "has_margin_target", None)
    say("start grasp")
    theta0 = initial_configuration(
        hand, shape, config.mu_deg, on, direction,
        first_switch=None if check is None else (
            lambda hs, stay, aux: bool(check(hs, stay, aux, direction))),
        early=math.radians(early), tie=math.radians(tie),
        park_of=lambda i, e: getattr(prims, "initial_park", lambda *_: None)(i, (0.0, 0.0), e),
        first_limited=(ahead_finger(hand, on, direction)
                       if getattr(paper_cfg, "start", "") == "ahead_first" else None),
        same_elbow=getattr(paper_cfg, "elbow", "") == "same")
    known = {f.name for f in dataclasses.fields(PlantConfig)} - {"mu_deg"}
    for k in config.plant_settings:
        if k not in known:
            raise InputError(f"plant_settings.{k}", config.plant_settings[k],
                             f"unknown plant setting; valid: {', '.join(sorted(known))}",
                             "RunConfig")
    pcfg = PlantConfig(mu_deg=config.mu_deg, **config.plant_settings)
    if config.seed:
        pcfg = dataclasses.replace(pcfg, squeeze_N=pcfg.squeeze_N + config.seed * SEED_SQUEEZE_N)
    if client is None:
        plant = make_plant(config.plant, "--plant")
    else:
        from gaitopt.sim.pybullet_plant import PybulletPlant

        plant = PybulletPlant(client=client)
    record = RunRecord(config={**config.to_dict(), "limit_early_used_deg": early,
                               "plan_margin_used_deg": margin,
                               "limit_tie_used_deg": tie,
                               "joint_speed_used": joint_speed_used(config),
                               "paper_settings_used": (paper_settings
                                                       if config.primitives == "paper"
                                                       else None)},
                       jsonl_path=config.jsonl, on_step=progress)
    try:
        plant.reset(hand_geometry(hand), shape, pcfg, theta0, np.zeros(3))
        settings = ExecutorSettings(
            direction=direction, rotation_goal_deg=abs(config.rotation_deg),
            phi_dot=config.phi_dot, joint_speed=joint_speed_used(config),
            max_steps=int(config.max_steps or CONTROLLER_MAX_STEPS),
            alternations=int(config.alternations), drift_bound_m=config.drift_bound_m,
            mu_deg=config.mu_deg, N=N, frames=config.frames,
            on_violation=config.on_violation,
            limit_early_deg=early, a5_contract=bool(config.a5_contract),
            measure_limits=getattr(paper_cfg, "measure_limits", "always"))
        tol = 1e-6 if config.plant == "kinematic" else 2e-4
        params = spec_params(config.controller, int(config.M), N, config.spec_params)
        recovery = None
        if config.on_violation == "recover":
            from gaitopt.sim.recovery import KINDS, Recovery
            from gaitopt.spec import load

            recovery = Recovery(load(config.controller, params),
                                tuple(config.recovery or KINDS))
        ex = Executor(hand, shape, strategy, mapping, plant, prims, settings, record,
                      monitor=_monitor(config.controller, params),
                      env_override=env_override, collision_tol=tol, recovery=recovery)
        ex.run()
    finally:
        plant.close()
    return record


def run_batch(config: RunConfig, seeds: int, client: int | None = None,
              progress: Any = None) -> dict[str, Any]:
    """``seeds`` runs of ``config`` with ``seed = 0 .. seeds - 1`` (:attr:`RunConfig.seed`):
    physics is chaotic, so a controller is judged over a perturbed batch, not one run.
    Returns ``{"seeds", "works_runs", "works", "dropped_runs", "runs"}``: ``works`` is True
    when at least :data:`BATCH_WORKS_FRACTION` of the runs reach the goal with no drop;
    ``runs`` the run summaries. ``progress(k, summary)`` is called after each run."""
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise InputError("seeds", seeds, "must be an integer >= 1", "run_batch")
    runs = []
    for k in range(seeds):
        s = run(dataclasses.replace(config, seed=k), client=client).summary()
        runs.append(s)
        if progress is not None:
            progress(k, s)
    ok = sum(1 for s in runs if s["works"] and not s["dropped"])
    return {"seeds": seeds, "works_runs": ok,
            "works": ok >= math.ceil(BATCH_WORKS_FRACTION * seeds - 1e-9),
            "dropped_runs": sum(1 for s in runs if s["dropped"]), "runs": runs}


def run_config(d: dict[str, Any], client: int | None = None) -> dict[str, Any]:
    """``run(RunConfig.from_dict(d), client=client).summary()``: the ``gaitopt run --json``
    payload (``client``: see :func:`run`)."""
    return run(RunConfig.from_dict(dict(d)), client=client).summary()
