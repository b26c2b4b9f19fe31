"""The executor: a strategy drives the primitives on a plant, one strategy step at a time.

Each step, in strategy node ``n`` (a Mealy output state: the environment's ``l_i`` and the
system's ``p_i`` (and, for the planners, ``tau_r``, ``tau_l``, ``flag``, ``t``)):

1. **Contacts.** The fingers the node has on (``p_i``) but the plant does not are *placed*
   (Finger Move to the target Grasp Select chose; Grasp Select runs first if no target is
   pending), then the fingers the plant has on but the node has off are *lifted* (Finger Move,
   lift and park). Placing before lifting keeps a minimal grasp at every instant. If the
   stay finger lets go while the auxiliary finger lands (a physical plant), the grasp is the
   fingers that still touch and the lost finger, still on in the node, is placed again
   (:meth:`Executor._place`). A failed contact change stops the run; its step is recorded
   with the changes made before the failure.
2. **Primitive.** The mapping function (Table I, :mod:`gaitopt.sim.mapping`) names the
   primitive of the node: ``manipulate`` rotates the object with the grasping pair (direction
   ``+`` for ``tau_r`` / the controller's positive rotation, ``-`` for ``tau_l``) until a limit
   is *measured*, or (planners) the measured sector changes, or (controller) the requested
   rotation is reached; ``grasp_select`` plans where the auxiliary finger goes;
   ``finger_move`` is the placement of step 1; ``hold`` keeps the grasp for a short while.
3. **Environment.** The propositions are read from the measured plant state: ``l_i`` is
   COLLISION_DETECT or WS_LIMIT (``Hand.collision_detect`` / ``Hand.ws_limit``) on the
   measured joint angles (contact-corrected as in :meth:`Executor.hand_state`: a tip pressed
   into the object by the contact solver would otherwise put the link points behind it
   inside) and object pose, for fingers in contact, or (pybullet) a grasping
   finger whose link ran into the object during Manipulate (the segment stops there; the
   object mesh is the ellipse shrunk by the link radius, so this is the zero-thickness
   COLLISION_DETECT of the true ellipse, met a little earlier or later than planned). A
   declared limit stays declared while the finger stays on (it is a property of a
   configuration the gait does not change; this is also the physical content of A1), and the
   limit at which a Manipulate plan stopped counts as measured once the plant has reached
   that configuration (within ``LIMIT_REACHED_RAD``): the paper's "about to collide /
   approaches a singularity". The sector ``t`` is a *system* variable
   (docs/ARCHITECTURE.md): the executor measures it from ``phi`` and checks it against the
   strategy's prediction; a mismatch is recorded as an abstraction violation.
4. **Transition.** The successor of ``n`` that carries the measured environment valuation. If
   there is none, the environment broke an assumption: the violation is recorded (with the
   clause a :class:`gaitopt_verify.monitor.Monitor` names, when the monitor is available) and
   the run stops, since the strategy has no answer; or, with ``on_violation="resync"``, goes on
   from a node agreeing with the measured state (the violation stays in the record); or, with
   ``on_violation="recover"``, climbs :mod:`gaitopt.sim.recovery`'s ladder (resync to a
   winning node, re-synthesis from the measured state, a local patch, a weakened assumption)
   and goes on from the strategy and node it returns (kind and latency in the record).

Sectors: ``t = floor((phi - phi0) / w + 1/2) mod N`` with ``w = 2 pi / N``: sector 0 is centred
on the start angle ``phi0`` (the paper's "begins in t0"), so plant noise at the start cannot
put the object in ``t_{N-1}``. A Manipulate step of a planner aims ``SECTOR_OVERSHOOT`` of a
sector past the boundary it must cross and is repeated from the measured state until the
measured sector changes (or a limit stops it).

The A5 contract (planners). A5, ``G flag -> next(!l_some)`` ("limits cannot arise right
after gaits"), is an *environment* assumption, and in the closed loop the environment is the
plant driven by our own primitives: the strategy is only correct if the executor and the
primitives make A5 true (assume-guarantee). The flag is raised in the node that ends a gait,
and that node's step is a torque step (tau_r / tau_l); under GP1 it must take the object across
the next sector boundary without a limit. So when a gait starts (a limit arises after a step
without one, measured or scripted), the executor

1. predicts the flag node the strategy will reach (:meth:`Executor._flag_direction`: the
   strategy followed with the environment A1, A2 and A4 leave) and the direction ``d`` of
   its torque (no torque there: nothing is required);
2. computes the rotation that step needs from the current ``phi``,
   ``r = (distance to the boundary of the current sector in direction d) + SECTOR_OVERSHOOT
   * w + contract_slack_deg`` (:meth:`Executor.required_rotation`);
3. declares limited, together with the limit that started the gait (so A4 holds), every
   finger in contact whose own room in direction ``d`` (:meth:`Executor.free_rotation`, the
   closed-form limit model Manipulate uses) is shorter than ``r``: the gait then lifts it too
   (a finger rewind), since a finger that stays would meet its limit right after the gait;
4. passes ``r`` as ``min_rotation`` (and ``d`` as the direction) to every Grasp Select of the
   gait whose stay finger is not itself limited (:meth:`PrimitiveSet.grasp_select`): the
   auxiliary finger's new contact must have that room too, or Grasp Select fails with
   ``short_rotation`` (the run stops with a primitive failure, *before* the environment
   breaks A5); after each placement the executor checks the placed contact's room and
   records a miss (``RunRecord.contract_misses``) if it is short.

Together: the grasp after the gait has at least ``r`` of room in the direction of the flag
node's torque, so that torque step crosses the boundary without a limit and A5 holds. ``r``
is at most ``(1 + SECTOR_OVERSHOOT) w`` plus the slack, so the contract is satisfiable only
when sectors are short against the rotation a grasp gives: at N = 8 (45 deg sectors) it asks
for up to 52 deg of a hand whose grasps turn Table II's ellipses 1-20 deg, which is the
paper's Planner 2 failure; the run API's planners default to ``N = 256`` (1.4 deg,
:data:`gaitopt.sim.api.PLANNER_N`). Also, a Manipulate step that meets a limit planned past
the sector boundary stops ``EDGE_MARGIN`` of a sector before the boundary, so that a torque
that meets a limit leaves the measured sector unchanged (GP2).

Drops (pybullet): fewer than two fingertips touching, no force-closure pair among the touching
fingertips (Proposition 1 on their measured contact points, ``gaitopt.core.fc``), or the object
centre more than ``RunConfig.drift_bound_m`` (default 5 mm) from where it started.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gaitopt.core import se2
from gaitopt.errors import GaitoptError, InputError
from gaitopt.primitives.state import (
    GraspChoice,
    GraspFailure,
    HandState,
    ManipulateResult,
    MoveFailure,
    Trajectory,
)
from gaitopt.sim.mapping import Mapping, Rule
from gaitopt.sim.plant import Plant, PlantState, Segment
from gaitopt.sim.record import Frame, RunRecord, StepRecord
from gaitopt.sim.strategy import RelabeledStrategy, StrategyTable

#: a Manipulate plan's final limit counts as measured once the plant is this close (rad)
LIMIT_REACHED_RAD = 0.02
#: how far (fraction of a sector) past the boundary a planner's Manipulate step aims
SECTOR_OVERSHOOT = 0.15
#: Manipulate calls in one step that rotate less than STALL_DEG before the step is a stall
STALL_CALLS = 3
STALL_DEG = 0.05
#: collision tolerance (m) for COLLISION_DETECT on *measured* pybullet states: the fingertip
#: of a finger in contact sits on the boundary up to the contact solver's penetration
MEASURED_COLLISION_TOL = 2e-4
#: a planner's Manipulate that meets a limit past the sector boundary stops this fraction of a
#: sector before the boundary
EDGE_MARGIN = 0.05


#: longest wait (s) after a placement's settle for the placed tip to touch (a physical plant
#: closes it in at ``GraspForceGains.approach_speed``, 0.02 m/s: 0.15 s is 3 mm)
LANDING_S = 0.15


@dataclass
class ExecutorSettings:
    """Executor knobs (units: rad/s, s, deg, m); :meth:`validate` checks them (the
    :class:`Executor` calls it).

    ``direction``: +1 / -1 rotation of the Gait Controller; ``rotation_goal_deg``: the
    controller stops when the net rotation reaches it; ``phi_dot``: demanded rotation rate;
    ``joint_speed``: Finger Move joint speed; ``settle_s``: hold after a placement;
    ``hold_s``: length of a ``hold`` (or mapped ``finger_move``) step; ``max_steps``: strategy
    steps; ``max_manipulate_deg``: cap on one Manipulate call (None: until
    a limit); ``alternations``: Gait Planner 2 stops after this many t1 -> t3 -> t1 rounds;
    ``drift_bound_m``: drop threshold on the object centre; ``mu_deg``: friction angle for the
    FC check of drops; ``N``: sectors (planners); ``on_violation``: ``"stop"`` the run at an
    assumption violation, ``"resync"``: record it and go on from a strategy node that agrees
    with the measured state (:meth:`Executor._resync`), or ``"recover"``: the escalating
    recovery of :mod:`gaitopt.sim.recovery` (the executor's ``recovery``; a Grasp Select that
    cannot keep the A5 contract then plans without it, the recovery answering the break);
    ``limit_early_deg``: declare a planned
    limit this much object rotation before the plan reaches it (the paper's "about to
    collide / approaches a singularity"; the run API uses 1.5 deg on both plants: in pybullet
    the last degrees before a nearly straight finger are the hardest to track, and at the exact
    link-collision limit the link capsule already overlaps the object, so no lift path passes
    Finger Move's fcl check; :data:`gaitopt.sim.api.LIMIT_EARLY_DEG`); ``a5_contract``: keep
    the planners' A5 contract (module docstring; False: the paper's executor, which leaves
    A5 to chance); ``contract_slack_deg``: room the contract asks past the post-gait torque
    step's stop angle. Kinematic, Planner 2, 10 alternations at N = 256, paired runs: row 1
    completes them with 0.25 and 0.75 deg (212, 217 grasp switches) and stops on a Grasp
    Select dead end with 1.25 and 1.75 deg (more fingers rewound); row 5 stops on a Finger
    Move lift with 0.25 and 0.75 deg (the finger after the gait is lifted less than the
    early margin before its limit) and completes them with 1.25 deg. No setting broke an
    assumption; 0.25 keeps rewinds fewest. ``measure_limits``: ``"always"`` reads ``l_i`` of
    every finger in contact at every step; ``"in_manipulate"`` reads it, for a finger placed
    since the last Manipulate, only from that next Manipulate on (Algorithm 1 is where the
    paper sets ``l_i``; Algorithm 2 only clears it), so a finger placed at a limit starts a
    new gait after the next Manipulate instead of appearing during the gait.
    """

    direction: int = 1
    rotation_goal_deg: float = 360.0
    phi_dot: float = 0.8
    joint_speed: float = 12.0
    settle_s: float = 0.03
    hold_s: float = 0.02
    max_steps: int = 400
    max_manipulate_deg: float | None = None
    alternations: int = 10
    drift_bound_m: float = 0.005
    mu_deg: float = 45.0
    N: int = 8
    frames: bool = True
    on_violation: str = "stop"
    limit_early_deg: float = 0.0
    a5_contract: bool = True
    contract_slack_deg: float = 0.25
    measure_limits: str = "always"

    def validate(self, source: str = "ExecutorSettings") -> None:
        """Check every field; a bad one raises :class:`InputError` naming the field, its value
        and ``source``. Numbers must be real (not bool) and finite; durations, rates, counts
        and the drift bound positive; angles as documented on the fields."""
        if not (_is_int(self.direction) and self.direction in (1, -1)):
            raise InputError("direction", self.direction, "must be +1 or -1", source)
        for name in ("rotation_goal_deg", "phi_dot", "joint_speed", "settle_s", "hold_s",
                     "drift_bound_m"):
            # (a zero-length hold or settle would be a segment whose times do not increase)
            _check_real(self, name, source, lo=0.0, lo_open=True)
        for name in ("max_steps", "alternations"):
            v = getattr(self, name)
            if not (_is_int(v) and v >= 1):
                raise InputError(name, v, "must be an integer >= 1", source)
        if self.max_manipulate_deg is not None:
            _check_real(self, "max_manipulate_deg", source, lo=0.0, lo_open=True,
                        extra=" (or None: until a limit)")
        _check_real(self, "mu_deg", source, lo=0.0, lo_open=True, hi=90.0,
                    what="friction angle (deg)")
        if not (_is_int(self.N) and self.N >= 3):
            raise InputError("N", self.N, "must be an integer >= 3 (sectors)", source)
        if self.measure_limits not in ("always", "in_manipulate"):
            raise InputError("measure_limits", self.measure_limits,
                             "valid: always, in_manipulate", source)
        for name in ("frames", "a5_contract"):
            v = getattr(self, name)
            if not isinstance(v, (bool, np.bool_)):
                raise InputError(name, v, "must be true or false", source)
        if self.on_violation not in ON_VIOLATION:
            raise InputError("on_violation", self.on_violation,
                             f"valid: {', '.join(ON_VIOLATION)}", source)
        _check_real(self, "limit_early_deg", source, lo=0.0, hi=90.0)
        _check_real(self, "contract_slack_deg", source, lo=0.0, hi=90.0)


#: what the executor does at an assumption violation (:attr:`ExecutorSettings.on_violation`)
ON_VIOLATION = ("stop", "resync", "recover")


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _check_real(obj: Any, name: str, source: str, lo: float, hi: float | None = None,
                lo_open: bool = False, what: str = "", extra: str = "") -> None:
    """``getattr(obj, name)`` must be a finite real (not bool) in ``[lo, hi)`` (``(lo, hi)``
    with ``lo_open``; no upper bound when ``hi`` is None), else :class:`InputError`."""
    v = getattr(obj, name)
    ok = (isinstance(v, (int, float, np.integer, np.floating))
          and not isinstance(v, (bool, np.bool_)) and math.isfinite(float(v)))
    if ok:
        x = float(v)
        ok = (x > lo if lo_open else x >= lo) and (hi is None or x < hi)
    if not ok:
        left = "(" if lo_open else "["
        rng = f"{left}{lo:g}, {hi:g})" if hi is not None else f"{'>' if lo_open else '>='} {lo:g}"
        kind = f"a {what}" if what else "a finite number"
        where = f"in {rng}" if hi is not None else rng
        raise InputError(name, v, f"must be {kind} {where}{extra}", source)


class PrimitiveSet:
    """The primitives the executor calls (bound to ``gaitopt.primitives`` by name)."""

    name = "abstract"

    def manipulate(self, hs: HandState, pair: tuple[int, int], direction: int,
                   stop_phi: float | None, phi_dot: float) -> ManipulateResult:
        raise NotImplementedError

    def grasp_select(self, hs: HandState, stay: int, aux: int, release: int,
                     direction: int, min_rotation: float | None = None
                     ) -> GraspChoice | GraspFailure:
        """Where finger ``aux`` lands (off the object in ``hs``) to form a force-closure grasp
        with ``stay``; ``release`` is the other grasping finger, lifted next; ``direction``
        (+1 / -1) the sign of the rotation the grasp will be used for.

        ``min_rotation`` (rad, >= 0; None: no requirement) is the primitive set's part of
        the planners' A5 contract (module docstring, *The A5 contract*): the auxiliary finger's new
        contact must allow at least this much object rotation in ``direction`` from the pose of
        ``hs`` before the auxiliary finger's own next limit (WS_LIMIT / COLLISION_DETECT of the
        body-fixed contact). The stay finger's room is not part of the requirement: when the
        stay finger stays in the grasp the executor has already checked that it has the room
        (else it declared it limited), and in a finger rewind the stay finger is released
        too. An implementation that cannot meet it returns
        ``GraspFailure("short_rotation", ...)``; one that ignores it keeps today's behaviour
        (the executor checks the placed contact and records a miss)."""
        raise NotImplementedError

    def place(self, hs: HandState, choice: GraspChoice) -> Trajectory | MoveFailure:
        raise NotImplementedError

    def lift(self, hs: HandState, finger: int) -> Trajectory | MoveFailure:
        raise NotImplementedError

    def targets(self, hs: HandState, stay: int) -> np.ndarray:
        """Body-frame points (K, 2) of the stay finger's FC targets (drawn in the frames)."""
        return np.zeros((0, 2))


EnvOverride = Callable[[int, dict[str, bool], PlantState], dict[str, bool]]


@dataclass
class _Run:
    node: int
    pair: tuple[int, int] | None
    pending: GraspChoice | None = None
    latched: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    #: fingers placed since the last Manipulate (``measure_limits="in_manipulate"``)
    unmeasured: set[int] = field(default_factory=set)
    planned_limits: np.ndarray | None = None
    planned_theta: np.ndarray | None = None
    direction: int = 1
    goal_index: int = 0
    last_t: int = 0
    #: the A5 contract of the gait under way (planners): rotation (rad) the grasp after the
    #: gait must allow, and its direction; None / 0 outside a gait
    min_rotation: float | None = None
    contract_direction: int = 0


class Executor:
    """Runs a strategy on a plant with a primitive set (see the module docstring).

    ``hand``: :class:`gaitopt.core.hand.Hand`; ``shape``: the object (ConvexShape);
    ``strategy``: :class:`StrategyTable`; ``mapping``: :class:`Mapping`; ``plant``: a reset
    :class:`~gaitopt.sim.plant.Plant`; ``prims``: a :class:`PrimitiveSet`; ``monitor``: optional
    ``gaitopt_verify.monitor.Monitor`` fed the abstracted trace; ``env_override(step, env,
    state) -> env``: a scripted environment (tests inject limits with it); ``recovery``: a
    :class:`gaitopt.sim.recovery.Recovery` for ``on_violation="recover"``.
    """

    def __init__(self, hand: Any, shape: Any, strategy: StrategyTable, mapping: Mapping,
                 plant: Plant, prims: PrimitiveSet, settings: ExecutorSettings,
                 record: RunRecord, monitor: Any = None,
                 env_override: EnvOverride | None = None,
                 collision_tol: float = 1e-6, recovery: Any = None) -> None:
        settings.validate("ExecutorSettings")
        self.hand, self.shape = hand, shape
        self.strat: Any = strategy
        self.mapping = mapping
        self.plant, self.prims, self.cfg = plant, prims, settings
        self.rec = record
        self.monitor = monitor
        self.env_override = env_override
        self.collision_tol = collision_tol
        if settings.on_violation == "recover" and recovery is None:
            raise InputError("recovery", None, 'on_violation="recover" needs a Recovery',
                             "Executor")
        self.recovery = recovery
        self.M = hand.M
        if strategy.M != self.M:
            raise InputError("strategy", strategy.source,
                             f"is for M = {strategy.M} fingers, the hand has {self.M}")
        mapping.check_strategy({"nodes": list(strategy.nodes.values())}, self.M,
                               strategy.source)
        if self.M > 3 and settings.on_violation != "recover" and isinstance(strategy,
                                                                            StrategyTable):
            # several fingers off at a switch: the executor may exchange two off fingers'
            # labels (RelabeledStrategy); recovery swaps in strategies of its own, so it keeps
            # the labels fixed
            self.strat = RelabeledStrategy(strategy)
        # a primitive set written before the ``min_rotation`` keyword is called without it
        # (the executor still checks the placed contact: ``_check_placed``)
        try:
            params = inspect.signature(prims.grasp_select).parameters
        except (TypeError, ValueError):
            params = {}  # type: ignore[assignment]
        self._gs_min_rotation = "min_rotation" in params or any(
            p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
        #: the strategy node whose step just ran (what a scripted environment answers)
        self.node: int | None = None
        self.center0 = np.zeros(2)
        self.phi0 = 0.0
        self._wall0 = 0.0
        # Measurements are cached by content: a finger's contact correction and geometric
        # limit are pure functions of its joint angles and the object pose, and the loop
        # measures the same state several times (limits after Manipulate, the environment,
        # the next step's placement, lift and Manipulate) and, across a Finger Move, the
        # fingers that did not move; each measurement costs a closest point, an IK and a
        # collision check per finger. ``_hs_cache``: state key (:func:`_state_key`) ->
        # HandState (immutable, returned as is); ``_finger_cache``: (finger, theta_i, pose)
        # bytes -> [corrected theta_i (2,) rad, u_i rad, geometric limit or None (not yet
        # computed)]
        self._hs_cache: dict[tuple[Any, ...], HandState] = {}
        self._finger_cache: dict[tuple[Any, ...], list[Any]] = {}

    # ------------------------------------------------------------------ measurement
    def hand_state(self, st: PlantState) -> HandState:
        """The primitives' view of a measured plant state.

        A touching fingertip is a point contact *on* the boundary in the primitives' model,
        while a simulated one sits a few micrometres off it (contact solver penetration):
        its joint angles are corrected to put the tip on the closest boundary point (same
        elbow branch; the correction is of the order of the penetration), and its contact
        parameter ``u`` is passed along. Cached by state content (theta, p, pose).
        """
        key = _state_key(st)
        hs = self._hs_cache.get(key)
        if hs is None:
            theta = np.array(st.theta, dtype=float)
            u = np.full(self.M, np.nan)
            for i in range(self.M):
                if st.p[i]:
                    m = self._finger_measure(st, i)
                    theta[i], u[i] = m[0], m[1]
            hs = HandState(theta=theta, p=st.p, pose=st.pose, u=np.where(st.p, u, np.nan))
            _remember(self._hs_cache, key, hs, _CACHE_SIZE)
        return hs

    def _finger_measure(self, st: PlantState, i: int) -> list[Any]:
        """The cache entry of finger ``i`` (in contact in ``st``): ``[theta_i (2,) rad
        contact-corrected, u_i rad, geometric limit (bool, or None until
        :meth:`limits` needs it)]``."""
        theta_i = np.array(st.theta[i], dtype=float)
        pose = np.asarray(st.pose, dtype=float)
        key = (i, theta_i.tobytes(), pose.tobytes())
        m = self._finger_cache.get(key)
        if m is not None:
            return m
        g_op = se2.g_inv(se2.g(float(pose[0]), float(pose[1]), float(pose[2])))
        g_po = se2.g(float(pose[0]), float(pose[1]), float(pose[2]))
        tip_b = se2.transform(g_op, self.hand.fk(theta_i, i))
        cp, ui = self.shape.closest_point(tip_b)
        fixed_i = theta_i.copy()
        if float(np.linalg.norm(tip_b - cp)) > 1e-9:
            elbow = 1 if theta_i[1] >= 0 else -1
            fixed = self.hand.ik(se2.transform(g_po, cp), i, elbow)
            if fixed is not None:
                # keep theta_1 on the measured branch (ik wraps it to (-pi, pi])
                fixed[0] = theta_i[0] + math.remainder(fixed[0] - theta_i[0], 2 * math.pi)
                fixed_i = np.array(fixed, dtype=float)
        fixed_i.setflags(write=False)
        m = [fixed_i, float(ui), None]
        _remember(self._finger_cache, key, m, _CACHE_SIZE * self.M)
        return m

    def sector(self, phi: float) -> int:
        """Measured sector of ``phi`` (rad) (module docstring)."""
        w = 2.0 * math.pi / self.cfg.N
        return math.floor((phi - self.phi0) / w + 0.5) % self.cfg.N

    def limits(self, st: PlantState, run: _Run) -> np.ndarray:
        """Measured ``l_i`` (M,) (module docstring, step 3)."""
        out = np.zeros(self.M, dtype=bool)
        for i in range(self.M):
            if not st.p[i]:
                run.latched[i] = False
                continue
            if i in run.unmeasured:
                continue
            m = self._finger_measure(st, i)
            th = m[0]
            # a latched limit or a reached planned one stays declared whatever the geometry
            # says, so the (costly) geometric check is only made when it decides
            lim = bool(run.latched[i]) or bool(
                run.planned_limits is not None and run.planned_theta is not None
                and run.planned_limits[i]
                and float(np.max(np.abs(th - run.planned_theta[i]))) <= LIMIT_REACHED_RAD)
            if not lim:
                if m[2] is None:
                    # COLLISION_DETECT / WS_LIMIT on the contact-corrected angles (tips on the
                    # boundary, as the primitives see them): a simulated tip pressed a
                    # fraction of a millimetre into the object would otherwise put the link
                    # points just behind it "inside" at once
                    m[2] = bool(self.hand.ws_limit(th)) or bool(self.hand.collision_detect(
                        th, i, self.shape, st.pose, tol=self.collision_tol))
                lim = bool(m[2])
            out[i] = lim
            run.latched[i] = lim
        return out

    def _drop_check(self, st: PlantState) -> str | None:
        drift = float(np.hypot(*(st.pose[:2] - self.center0)))
        self.rec.max_center_drift_m = max(self.rec.max_center_drift_m, drift)
        if drift > self.cfg.drift_bound_m:
            bound = self.cfg.drift_bound_m * 1000
            return f"object centre drifted {drift * 1000:.2f} mm > {bound:.1f} mm"
        on = [i for i in range(self.M) if st.p[i]]
        if len(on) < 2:
            return f"only {len(on)} fingertip(s) touching"
        if np.all(np.isnan(st.normal_force)):
            return None  # kinematic plant: contact is geometric, no forces to lose
        from gaitopt.core.fc import is_force_closure

        us = {i: float(self.shape.param_of(st.tip_contact[i])) for i in on}
        for a in range(len(on)):
            for b in range(a + 1, len(on)):
                if is_force_closure(us[on[a]], us[on[b]], self.shape, self.cfg.mu_deg):
                    return None
        return "no force-closure pair among the touching fingertips"

    # ------------------------------------------------------------------ segments
    def _hold_segment(self, theta: np.ndarray, duration: float,
                      squeeze: list[tuple[int, int]], kind: str) -> Segment:
        return Segment(np.array([0.0, duration]), np.stack([theta, theta]), squeeze=squeeze,
                       kind=kind)

    def _finger_segment(self, st: PlantState, traj: Trajectory,
                        squeeze: list[tuple[int, int]]) -> Segment:
        """Time-parametrize one finger's joint path (K, 2) at ``joint_speed`` with a smooth
        (cosine) speed profile; the other fingers hold their measured angles."""
        path = np.asarray(traj.theta, dtype=float)
        if path.shape[0] < 2:
            path = np.vstack([st.theta[traj.finger], path[-1] if len(path) else traj.end])
        seglen = np.linalg.norm(np.diff(path, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seglen)])
        total = float(s[-1])
        dur = max(0.08, 1.6 * total / self.cfg.joint_speed)
        n = max(8, math.ceil(dur / 0.005))
        tau = np.linspace(0.0, 1.0, n + 1)
        prof = 0.5 * (1.0 - np.cos(math.pi * tau)) * total
        th_f = np.stack([np.interp(prof, s, path[:, 0]), np.interp(prof, s, path[:, 1])], axis=1)
        theta = np.repeat(st.theta[None], n + 1, axis=0)
        theta[:, traj.finger] = th_f
        return Segment(tau * dur, theta, squeeze=squeeze, kind=f"finger_move_{traj.kind}")

    def _manip_segment(self, res: ManipulateResult, pair: tuple[int, int],
                       st: PlantState) -> Segment:
        phis = np.asarray(res.phi_traj, dtype=float)
        dphi = np.abs(np.diff(phis))
        t = np.concatenate([[0.0], np.cumsum(dphi)]) / self.cfg.phi_dot
        keep = np.concatenate([[True], np.diff(t) > 1e-9])
        t, traj, phis = t[keep], np.asarray(res.traj)[keep], phis[keep]
        if t.size < 2:
            t = np.array([0.0, 0.01])
            traj = np.stack([st.theta, st.theta])
            phis = np.array([st.pose[2], st.pose[2]])
        pose = np.column_stack([np.full(t.size, st.pose[0]), np.full(t.size, st.pose[1]), phis])
        fingers = list(pair)

        def stop(s: PlantState) -> bool:
            # a grasping finger's link hits the object (a limit), or a grasping tip lets go
            lc = s.link_contact
            return bool((lc is not None and np.any(lc[fingers])) or not np.all(s.p[fingers]))

        return Segment(t, traj, squeeze=[pair], pose=pose, kind="manipulate", stop=stop)

    def _execute(self, seg: Segment) -> PlantState:
        st = self.plant.execute(seg)
        return st

    # ------------------------------------------------------------------ helpers
    def _on(self, state: dict[str, Any]) -> list[int]:
        return [i for i in range(self.M) if bool(state[f"p{i}"])]

    def _predict_release(self, run: _Run, env: dict[str, bool]) -> int | None:
        """The finger the strategy will lift next if the environment stays as it is."""
        return self._predict_move(run, env, place=False)

    def _predict_place(self, run: _Run, env: dict[str, bool]) -> int | None:
        """The finger the strategy places next if the environment stays as it is."""
        return self._predict_move(run, env, place=True)

    def _predict_move(self, run: _Run, env: dict[str, bool], place: bool) -> int | None:
        """Up to four strategy steps ahead on the first successor, with ``env`` held: the
        lowest finger that goes on (``place``) or off. A release looks past placements (a
        finger placed on the way still counts as on); a placement compares step to step."""
        node = run.node
        on = set(self._on(self.strat.state(node)))
        for _ in range(4):
            succ = self.strat.successors(node, env)
            if not succ:
                return None
            nxt = succ[0]
            on_n = set(self._on(self.strat.state(nxt)))
            moved = on_n - on if place else on - on_n
            if moved:
                return min(moved)
            on, node = (on_n if place else on | on_n), nxt
        return None

    def _choose_roles(self, run: _Run, st: PlantState, aux: int,
                      env: dict[str, bool]) -> tuple[int, int]:
        """(stay, release) for placing ``aux``: release is the finger the strategy lifts next,
        stay the other finger of the current grasp (not limited if possible).

        A touching finger that the current node already has off is lifted in this very step,
        right after the placement, so it is the release (never the stay). (A strategy step
        places or lifts, not both; this arises when a finger lost contact on its own and is
        placed again in a node that lifts another. :meth:`_predict_release` looks past the
        current node and would miss it.)"""
        on = [i for i in range(self.M) if st.p[i] and i != aux]
        if len(on) < 2:
            raise GaitoptError(f"placing finger {aux}: only {len(on)} other finger(s) touching")
        node_state = self.strat.state(run.node) if run.node >= 0 else {}
        lifting = [i for i in on if not node_state.get(f"p{i}", True)]
        release = lifting[0] if lifting else self._predict_release(run, env)
        if release is None or release not in on:
            limited = [i for i in on if env.get(f"l{i}", False)]
            release = max(limited) if limited else on[-1]
        others = [i for i in on if i != release]
        others = [i for i in others if i not in lifting] or others
        free = [i for i in others if not env.get(f"l{i}", False)]
        stay = (free or others)[0]
        return stay, release

    def _frame(self, label: str, st: PlantState, targets: np.ndarray | None = None) -> None:
        if not self.cfg.frames:
            return
        self.rec.add_frame(Frame(label, st.theta.tolist(), st.pose.tolist(), st.p.tolist(),
                                 [] if targets is None else np.asarray(targets).tolist(),
                                 st.time))

    def _fail(self, kind: str, detail: str, step: int) -> None:
        self.rec.primitive_failures.append({"primitive": kind, "step": step, "detail": detail})

    # ------------------------------------------------------------------ contact changes
    def _place(self, run: _Run, st: PlantState, aux: int, env: dict[str, bool],
               step: int, notes: list[str]) -> PlantState | None:
        """Place ``aux`` (Grasp Select's pending choice, or a new one) and settle; the new
        grasp is (stay, aux). If the stay finger let go meanwhile (a physical plant), the grasp
        is what still touches and a note says so: the loop then re-places the lost finger,
        and that placement must not squeeze it as if it held the object (a squeezed finger
        is force-controlled and does not follow its path). Returns the measured state, or
        None after recording a primitive failure."""
        hs = self.hand_state(st)
        choice = run.pending if run.pending is not None and run.pending.aux == aux else None
        if choice is None:
            stay, release = self._choose_roles(run, st, aux, env)
            got = self._grasp_select(run, hs, stay, aux, release)
            if isinstance(got, GraspFailure):
                self._fail("grasp_select", f"{got.reason}: {got.detail}", step)
                return None
            choice = got
        run.pending = None
        traj = self.prims.place(hs, choice)
        if isinstance(traj, MoveFailure):
            self._fail("finger_move", f"place finger {aux}: {traj.reason}: {traj.detail}", step)
            return None
        squeeze = [run.pair] if run.pair is not None else []
        st = self._execute(self._finger_segment(st, traj, squeeze))
        new_pair = (choice.stay, aux)
        st = self._execute(self._hold_segment(st.theta, self.cfg.settle_s, [new_pair], "settle"))
        if not st.p[aux]:
            # a physical plant: the object may sit a little off where the target was planned
            # (drift, a contact kick); the new pair's controller closes the placed tip in along
            # the normal, given up to LANDING_S to touch, while the old pair holds the object
            hold = [run.pair, new_pair] if run.pair is not None and run.pair != new_pair else [
                new_pair]
            land = self._hold_segment(st.theta, LANDING_S, hold, "land")
            land.stop = lambda s: bool(s.p[aux])
            land.stop_every_s = 0.002
            st = self._execute(land)
        if not st.p[aux]:
            self._fail("finger_move", f"finger {aux} placed but no contact measured", step)
            return None
        if st.p[choice.stay]:
            run.pair = new_pair
        else:
            rest = [i for i in range(self.M) if st.p[i] and i != aux]
            run.pair = (rest[0], aux) if rest else None
            notes.append(f"stay finger {choice.stay} lost contact while finger {aux} was "
                         "placed")
        self._check_placed(run, st, aux, step)
        if self.cfg.measure_limits == "in_manipulate":
            run.unmeasured.add(aux)
        self._frame(f"switch of grasp: finger {aux} on", st)
        return st

    def _lift(self, run: _Run, st: PlantState, finger: int, step: int) -> PlantState | None:
        hs = self.hand_state(st)
        remaining = [i for i in range(self.M) if st.p[i] and i != finger]
        if run.pair is None or finger in run.pair:
            run.pair = (remaining[0], remaining[1]) if len(remaining) >= 2 else None
        traj = self.prims.lift(hs, finger)
        if isinstance(traj, MoveFailure):
            self._fail("finger_move", f"lift finger {finger}: {traj.reason}: {traj.detail}", step)
            return None
        squeeze = [run.pair] if run.pair is not None else []
        st = self._execute(self._finger_segment(st, traj, squeeze))
        self.rec.grasp_switches += 1
        return st

    # ------------------------------------------------------------------ the loop
    def run(self) -> RunRecord:
        """Execute until the goal, a stop condition, or ``max_steps``; never raises for a
        failed run (the error is recorded and the record returned)."""
        self._wall0 = time.perf_counter()
        try:
            self._loop()
        except GaitoptError as exc:
            self.rec.error = f"{type(exc).__name__}: {exc}"
            self.rec.stop_reason = "error"
        except (ValueError, RuntimeError, FloatingPointError, np.linalg.LinAlgError) as exc:
            self.rec.error = f"{type(exc).__name__}: {exc}"
            self.rec.stop_reason = "error"
        finally:
            self.rec.wall_seconds = time.perf_counter() - self._wall0
            self.rec.finish()
        return self.rec

    def _loop(self) -> None:
        cfg = self.cfg
        st = self.plant.state()
        on0 = [i for i in range(self.M) if st.p[i]]
        if len(on0) >= 2:
            # let the squeeze build up before anything moves
            st = self._execute(self._hold_segment(st.theta, cfg.settle_s,
                                                  [(on0[0], on0[1])], "settle"))
        self.center0 = st.pose[:2].copy()
        self.phi0 = float(st.pose[2])
        self.rec.phi0 = self.rec.phi = self.phi0
        run = _Run(node=-1, pair=None, latched=np.zeros(self.M, dtype=bool),
                   direction=cfg.direction)
        env = self._env(0, st, run)
        node0 = self.strat.initial_or_none(env, {f"p{i}": bool(st.p[i]) for i in range(self.M)})
        if node0 is None:  # e.g. pybullet's settle left a finger at a limit
            self._start_violation(st, env)
            return
        run.node = node0
        on0 = [i for i in range(self.M) if st.p[i]]
        run.pair = (on0[0], on0[1]) if len(on0) >= 2 else None
        run.last_t = self.sector(self.phi0)
        self.rec.visited_sectors.append(run.last_t)
        self._frame("start", st)
        self._monitor(-1, run.node, st, run.last_t if self.strat.has_sectors else None)
        planner1 = "GOAL" in self.strat.params or self.strat.spec.endswith("planner_1")
        goal1 = int(self.strat.params.get("GOAL", 3))
        planner2_goals = [int(self.strat.params.get("T_A", 1)),
                          int(self.strat.params.get("T_B", 3))]
        for step in range(cfg.max_steps):
            node_state = self.strat.state(run.node)
            rule = self.mapping.rule_for(node_state, self.M)
            if rule is None:  # check_strategy rules this out; kept for a clear message
                raise InputError("strategy node", run.node, "unmapped", self.strat.source)
            st0 = st
            notes: list[str] = []
            # 1. contacts: place, then lift
            want = self._on(node_state)
            # (a failure here records the step too, with the contact changes made before it:
            # without them the record would show the state of the step before)
            for k in want:
                if not st.p[k]:
                    got = self._place(run, st, k, env, step, notes)
                    if got is None:
                        self._record_step(step, run, rule, st0, st, env, None, notes)
                        self.rec.stop_reason = "primitive failure"
                        return self._end(st)
                    st = got
                    notes.append(f"placed {k}")
            for k in range(self.M):
                if st.p[k] and k not in want:
                    got = self._lift(run, st, k, step)
                    if got is None:
                        self._record_step(step, run, rule, st0, st, env, None, notes)
                        self.rec.stop_reason = "primitive failure"
                        return self._end(st)
                    st = got
                    notes.append(f"lifted {k}")
            drop = self._drop_check(st)
            if drop is not None:
                return self._dropped(st, drop)
            # 2. the mapped primitive
            if "tau_r" in node_state:
                if node_state.get("tau_r"):
                    run.direction = 1
                elif node_state.get("tau_l"):
                    run.direction = -1
            st, stop = self._primitive(rule, run, st, node_state, step, notes)
            if stop is not None:
                self._record_step(step, run, rule, st0, st, env, None, notes)
                self.rec.stop_reason = stop
                return self._end(st)
            drop = self._drop_check(st)
            if drop is not None:
                self._record_step(step, run, rule, st0, st, env, None, notes)
                return self._dropped(st, drop)
            # 3. environment, 4. transition
            prev_limit = any(bool(node_state.get(f"l{i}", False)) for i in range(self.M))
            env = self._env(step + 1, st, run)
            if (cfg.a5_contract and self.strat.has_sectors and not prev_limit
                    and any(env.values())):
                env = self._contract(run, st, env, notes)  # a gait starts: its A5 contract
            if isinstance(self.strat, RelabeledStrategy):
                self._relabel_before_place(run, st, env, notes)
            succ = self.strat.successors(run.node, env)
            t_meas = self.sector(float(st.pose[2])) if self.strat.has_sectors else None
            if not succ:
                self._record_step(step, run, rule, st0, st, env, t_meas, notes)
                self._violation(step, st, env, run)
                if cfg.on_violation == "recover":
                    from gaitopt.sim.recovery import on_violation

                    nxt_rec = on_violation(self, step, st, env, run, t_meas)
                    if nxt_rec is None:
                        self.rec.stop_reason = "assumption violation"
                        return self._end(st)
                    run.node = nxt_rec
                    continue
                nxt_r = self._resync(env, st, t_meas) if cfg.on_violation == "resync" else None
                if nxt_r is None:
                    self.rec.stop_reason = "assumption violation"
                    return self._end(st)
                self.rec.assumption_violations[-1]["resynced_to"] = nxt_r
                self.rec.resyncs += 1
                # the monitor's trace is broken here; later violations are still caught (no
                # successor) and named by the direct A1-A5 check
                self.monitor = None
                run.node = nxt_r
                continue
            nxt = succ[0]
            t_pred = self.strat.state(nxt).get("t") if self.strat.has_sectors else None
            if t_meas is not None and t_pred is not None and int(t_pred) != t_meas:
                self.rec.t_mismatches.append({"step": step, "predicted": int(t_pred),
                                              "measured": t_meas, "time": st.time})
                notes.append(f"t mismatch: predicted {t_pred}, measured {t_meas}")
            self._record_step(step, run, rule, st0, st, env, t_meas, notes, t_pred)
            self._monitor(step, nxt, st, t_meas)
            run.node = nxt
            # goals
            if self.strat.has_sectors and t_meas is not None:
                self.rec.visited_sectors.append(t_meas)
                if t_meas != run.last_t:
                    run.last_t = t_meas
                    if planner1:
                        if t_meas == goal1:
                            self.rec.goal_reached = True
                            self.rec.stop_reason = f"goal t{goal1} reached"
                            return self._end(st)
                    else:
                        # one alternation: t_A -> t_B -> t_A (the paper's t1 -> t3 -> t1)
                        if t_meas == planner2_goals[1]:
                            run.goal_index = 1
                        elif t_meas == planner2_goals[0] and run.goal_index == 1:
                            run.goal_index = 0
                            self.rec.alternations += 1
                            if self.rec.alternations >= cfg.alternations:
                                self.rec.goal_reached = True
                                self.rec.stop_reason = "alternations done"
                                return self._end(st)
            elif not self.strat.has_sectors:
                net = math.degrees(float(st.pose[2]) - self.phi0) * cfg.direction
                if net >= cfg.rotation_goal_deg - 1e-6:
                    self.rec.goal_reached = True
                    self.rec.stop_reason = "rotation reached"
                    return self._end(st)
        self.rec.stop_reason = "max steps"
        return self._end(st)

    def _resync(self, env: dict[str, bool], st: PlantState, t_meas: int | None) -> int | None:
        """After an assumption violation: a strategy node that agrees with what is measured
        (the environment, the sector) with ``flag`` down and every touching, unlimited finger
        on (no healthy grasping finger is lifted), agreeing with the most measured contacts; or
        None. A winning strategy wins from any of its nodes, so the run can go on from there
        (the paper's suggested remedy, re-planning, in its simplest form); the violation stays
        recorded."""
        healthy = [i for i in range(self.M) if st.p[i] and not env.get(f"l{i}", False)]
        best, best_score = None, -1
        for nid in sorted(self.strat.nodes):
            sv = self.strat.state(nid)
            if any(sv[k] != v for k, v in env.items()):
                continue
            if t_meas is not None and "t" in sv and int(sv["t"]) != t_meas:
                continue
            if sv.get("flag", False) or not all(sv[f"p{i}"] for i in healthy):
                continue
            score = sum(bool(sv[f"p{i}"]) == bool(st.p[i]) for i in range(self.M))
            if score > best_score:
                best, best_score = nid, score
        return best

    def _primitive(self, rule: Rule, run: _Run, st: PlantState, node_state: dict[str, Any],
                   step: int, notes: list[str]) -> tuple[PlantState, str | None]:
        cfg = self.cfg
        if rule.primitive == "manipulate":
            run.unmeasured.clear()
            if run.pair is None:
                on = [i for i in range(self.M) if st.p[i]]
                run.pair = (on[0], on[1])
            start_t = self.sector(float(st.pose[2]))
            small = 0
            for _ in range(50):
                stop_phi = self._stop_phi(run, st, start_t)
                hs = self.hand_state(st)
                res = self.prims.manipulate(hs, run.pair, run.direction, stop_phi, cfg.phi_dot)
                st_before = st
                early = cfg.limit_early_deg > 0 and res.reason == "limit" and bool(
                    np.any(res.limits))
                if early:
                    res = _truncate(res, math.radians(cfg.limit_early_deg))
                if (self.strat.has_sectors and stop_phi is not None and res.reason == "limit"
                        and bool(np.any(res.limits))):
                    # a limit planned past the sector boundary: stop short of the boundary
                    # (GP2: a torque that meets a limit leaves t unchanged)
                    w = 2.0 * math.pi / cfg.N
                    edge = stop_phi - run.direction * SECTOR_OVERSHOOT * w
                    past = (float(res.phi) - edge) * run.direction
                    if past > -EDGE_MARGIN * w:
                        res = _truncate(res, past + EDGE_MARGIN * w)
                        early = True
                st = self._execute(self._manip_segment(res, run.pair, st))
                if early:
                    for f in run.pair:
                        if st.p[f] and res.limits[f]:
                            run.latched[f] = True  # about to reach the planned limit
                if not all(st.p[f] for f in run.pair):
                    # a tip let go: squeeze for a moment before calling it a drop (a tip
                    # bouncing off for a few milliseconds comes back)
                    st = self._execute(self._hold_segment(st.theta, cfg.settle_s, [run.pair],
                                                          "settle"))
                run.planned_limits = np.asarray(res.limits, dtype=bool)
                run.planned_theta = np.asarray(res.theta, dtype=float)
                if st.link_contact is not None:
                    for f in run.pair:
                        if st.p[f] and st.link_contact[f]:
                            run.latched[f] = True  # the link ran into the object: a limit
                lim = self.limits(st, run)
                rot = math.degrees(abs(float(st.pose[2] - st_before.pose[2])))
                drop = self._drop_check(st)
                if drop is not None:
                    return st, None  # the caller's drop check reports it
                if np.any(lim):
                    break
                if self.strat.has_sectors:
                    if self.sector(float(st.pose[2])) != start_t:
                        break
                else:
                    net = math.degrees(float(st.pose[2]) - self.phi0) * cfg.direction
                    if net >= cfg.rotation_goal_deg - 1e-6:
                        break
                    if cfg.max_manipulate_deg is not None:
                        break
                small = small + 1 if rot < STALL_DEG else 0
                if small >= STALL_CALLS:
                    self._fail("manipulate", f"stalled: {small} calls rotated < {STALL_DEG} deg "
                               f"({res.reason})", step)
                    return st, "stall"
            notes.append(f"manipulate {res.reason}")
            run.min_rotation, run.contract_direction = None, 0
            on = [i for i in range(self.M) if st.p[i]]
            free = [i for i in on if not run.latched[i]]
            if on and cfg.frames:  # (the targets are only drawn, never used)
                stay = (free or on)[0]  # Figure 4b: the targets of the finger that stays
                self._frame("end of Manipulate", st,
                            self.prims.targets(self.hand_state(st), stay))
            return st, None
        if rule.primitive == "grasp_select":
            env = {f"l{i}": bool(node_state.get(f"l{i}", False)) for i in range(self.M)}
            off = [i for i in range(self.M) if not st.p[i]]
            limited_on = [i for i in range(self.M) if st.p[i] and env[f"l{i}"]]
            if off and limited_on:
                aux, _stay, _release, got = self._select_aux(run, st, off, env, notes)
                if isinstance(got, GraspFailure):
                    self._fail("grasp_select", f"{got.reason}: {got.detail}", step)
                    return st, "primitive failure"
                run.pending = got
                notes.append(f"grasp select: finger {aux} to u={got.u:.3f}")
            return st, None
        if rule.primitive in ("finger_move", "hold"):
            squeeze = [run.pair] if run.pair is not None else []
            st = self._execute(self._hold_segment(st.theta, cfg.hold_s, squeeze, "hold"))
            return st, None
        raise InputError("primitive", rule.primitive, "not executable", self.mapping.source)

    def _relabel_before_place(self, run: _Run, st: PlantState, env: dict[str, bool],
                              notes: list[str]) -> None:
        """Before the transition on the measured ``env``: if the successor places a finger
        the plant has off (M > 3, a :class:`RelabeledStrategy`), choose which off finger plays
        it (:meth:`_select_aux`) while the current node's state still allows the exchange,
        and keep the choice pending for the placement."""
        succ = self.strat.successors(run.node, env)
        if not succ:
            return
        on = set(self._on(self.strat.state(run.node)))
        placed = [i for i in self._on(self.strat.state(succ[0])) if i not in on]
        if not placed:
            return
        a = min(placed)
        if st.p[a]:
            return
        pend = run.pending
        if pend is not None and pend.aux == a and pend.info.get(
                "viability", "viable") in ("viable", "viable_direct"):
            return
        off = [i for i in range(self.M) if not st.p[i] and i not in on]
        if a not in off or len(off) < 2:
            return
        if not sum(1 for i in range(self.M) if st.p[i]) >= 2:
            return
        _aux, _stay, _release, got = self._select_aux(run, st, off, env, notes, first=a)
        if isinstance(got, GraspChoice):
            run.pending = got

    def _select_aux(self, run: _Run, st: PlantState, off: list[int], env: dict[str, bool],
                    notes: list[str], first: int | None = None
                    ) -> tuple[int, int, int, GraspChoice | GraspFailure]:
        """Grasp Select for the finger the strategy places next: ``(aux, stay, release,
        choice)``. With several fingers off (M > 3) and a :class:`RelabeledStrategy`, when the
        strategy's finger has no viable landing (``ours_viable``: ``info["viability"]`` not
        viable) and another off finger has one, the two fingers' labels are exchanged
        (:meth:`RelabeledStrategy.swap`, only where the node's state is unchanged by it), so
        the strategy places the finger that can land well."""
        hs = self.hand_state(st)
        if first is None:
            first = self._predict_place(run, env)
        if first is None or first not in off:
            first = off[0]
        order = [first, *(f for f in off if f != first)]
        if not isinstance(self.strat, RelabeledStrategy):
            order = order[:1]
        best: tuple[int, int, int, GraspChoice | GraspFailure] | None = None
        for aux in order:
            if aux != first and not self.strat.swappable(run.node, first, aux):
                continue
            stay, release = self._choose_roles(run, st, aux, env)
            got = self._grasp_select(run, hs, stay, aux, release)
            if best is None:
                best = (aux, stay, release, got)
            if isinstance(got, GraspChoice):
                if best is None or isinstance(best[3], GraspFailure):
                    best = (aux, stay, release, got)
                if got.info.get("viability", "viable") in ("viable", "viable_direct"):
                    best = (aux, stay, release, got)
                    break
        if best is None:  # every other finger was not swappable and first failed: unreachable
            raise GaitoptError(f"no off finger to place among {off}")
        if best[0] != first:
            self.strat.swap(first, best[0])
            self.rec.relabels += 1
            notes.append(f"relabel: finger {best[0]} plays the strategy's finger {first}")
        return best

    # ------------------------------------------------------------------ the A5 contract
    def _grasp_select(self, run: _Run, hs: HandState, stay: int, aux: int,
                      release: int) -> GraspChoice | GraspFailure:
        """:meth:`_grasp_select_a5`; under ``on_violation="recover"`` a ``short_rotation``
        failure (the A5 contract cannot be kept) plans again without the requirement: A5 may
        then break, and the recovery answers it."""
        got = self._grasp_select_a5(run, hs, stay, aux, release)
        if (isinstance(got, GraspFailure) and got.reason == "short_rotation"
                and self.cfg.on_violation == "recover"):
            return self.prims.grasp_select(hs, stay, aux, release,
                                           run.contract_direction or run.direction)
        return got

    def _grasp_select_a5(self, run: _Run, hs: HandState, stay: int, aux: int,
                         release: int) -> GraspChoice | GraspFailure:
        """The primitive set's Grasp Select, with the A5 requirement of the gait under way
        (``min_rotation``, in the direction of the flag node's torque) when there is one.

        A limited stay finger (the first placement of a finger rewind) is lifted later in the
        same gait, so its own room must not veto the auxiliary finger's contact: the
        requirement is then applied here, to the auxiliary finger alone, over the choice and
        the alternatives Grasp Select ranked (``short_rotation`` if none has the room)."""
        direction = run.contract_direction or run.direction
        need = run.min_rotation
        if need is None:
            return self.prims.grasp_select(hs, stay, aux, release, direction)
        if not run.latched[stay]:
            if self._gs_min_rotation:
                return self.prims.grasp_select(hs, stay, aux, release, direction,
                                               min_rotation=need)
            return self.prims.grasp_select(hs, stay, aux, release, direction)
        got = self.prims.grasp_select(hs, stay, aux, release, direction)
        if not isinstance(got, GraspChoice):
            return got
        cands = [(float(got.u), int(got.elbow)), *((float(u), int(e)) for u, e in
                                                   got.alternatives)]
        for n, (u, e) in enumerate(cands):
            if self.contact_room(hs, aux, u, e, direction, need) < need:
                continue
            if n == 0:
                return got
            point = se2.transform(se2.g(*(float(v) for v in hs.pose)), self.shape.point(u))
            th = self.hand.ik(point, aux, e)
            if th is None:
                continue
            rest = tuple(c for k, c in enumerate(cands) if k != n)
            return dataclasses.replace(got, u=u, elbow=e, point=point, theta_target=th,
                                       alternatives=rest,
                                       info={**got.info, "a5_contract": f"candidate {n}"})
        return GraspFailure("short_rotation",
                            f"none of the {len(cands)} candidates of finger {aux} (stay finger "
                            f"{stay} limited, a finger rewind) allows "
                            f"{math.degrees(need):.2f} deg of rotation (A5 contract, executor)",
                            stay, aux)

    def _flag_direction(self, node: int, env: dict[str, bool]) -> int:
        """Direction (+1 / -1) of the torque the strategy applies in the flag node that ends
        the gait starting with the move from ``node`` on ``env``, following the strategy with
        the environment the assumptions leave (A1, A2, A4: a finger stays limited while it
        stays on, a lifted one is cleared, no new limit); 0 if that node applies no torque or
        no flag node comes within the gait."""
        cur, e = node, dict(env)
        for _ in range(4 * self.M + 4):
            succ = self.strat.successors(cur, e)
            if not succ:
                return 0
            cur = succ[0]
            sv = self.strat.state(cur)
            if sv.get("flag"):
                return 1 if sv.get("tau_r") else (-1 if sv.get("tau_l") else 0)
            if sv.get("tau_r") or sv.get("tau_l"):
                return 0  # a torque before any flag: not a gait
            e = {f"l{i}": bool(sv[f"l{i}"]) and bool(sv[f"p{i}"]) for i in range(self.M)}
        return 0

    def required_rotation(self, phi: float, direction: int) -> float:
        """Rotation (rad) the torque step after a gait needs from ``phi`` (rad) in
        ``direction``: to the boundary of the current sector, past it by the planners'
        overshoot, plus ``contract_slack_deg`` (not ``limit_early_deg``: that step ends at
        its stop angle, not at a limit; the step after it meets the limit at once and stops
        there, at least the slack before it)."""
        w = 2.0 * math.pi / self.cfg.N
        k = math.floor((phi - self.phi0) / w + 0.5)
        edge = self.phi0 + (k + 0.5 * direction) * w
        return abs(edge - phi) + SECTOR_OVERSHOOT * w + math.radians(
            self.cfg.contract_slack_deg)

    def free_rotation(self, hs: HandState, finger: int, direction: int,
                      horizon: float) -> float:
        """Object rotation (rad, capped at ``horizon``) in ``direction`` from ``hs`` until
        ``finger`` (in contact) reaches WS_LIMIT or COLLISION_DETECT with its contact fixed on
        the body (:meth:`contact_room` of its measured contact)."""
        u = float(hs.u[finger]) if hs.u is not None else math.nan
        if not math.isfinite(u):
            g_op = se2.g_inv(se2.g(*(float(v) for v in hs.pose)))
            u = float(self.shape.param_of(se2.transform(g_op, self.hand.fk(hs.theta[finger],
                                                                              finger))))
        elbow = 1 if hs.theta[finger][1] >= 0 else -1
        return self.contact_room(hs, finger, u, elbow, direction, horizon)

    def contact_room(self, hs: HandState, finger: int, u: float, elbow: int, direction: int,
                     horizon: float) -> float:
        """Object rotation (rad, capped at ``horizon``) in ``direction`` from the pose of
        ``hs`` until ``finger`` holding body point ``x(u)`` (``u`` rad) on branch ``elbow``
        is limited (:func:`gaitopt.primitives.limits.rotation_until_limit`, the closed-form
        limit model Manipulate uses; 0 if it is limited or cannot reach there now)."""
        from gaitopt.primitives.limits import rotation_until_limit

        a, b = getattr(self.shape, "a", None), getattr(self.shape, "b", None)
        if a is None or b is None:
            raise InputError("shape", type(self.shape).__name__,
                             "the planners' A5 contract needs an ellipse (a, b)", "Executor")
        r = rotation_until_limit(self.hand, finger, elbow, u, float(hs.phi), direction,
                                 float(a), float(b), np.asarray(hs.pose[:2], dtype=float),
                                 horizon=float(horizon))
        return float(np.asarray(r).ravel()[0])

    def _contract(self, run: _Run, st: PlantState, env: dict[str, bool],
                  notes: list[str]) -> dict[str, bool]:
        """A limit arose in a planner (``env``, measured or scripted, after a step without
        one): set up the A5 contract of the gait it starts (module docstring). The grasp
        after the gait must turn the object :meth:`required_rotation` in the direction of the
        flag node's torque (:meth:`_flag_direction`); a finger in contact that is not limited
        but lacks that room is declared limited now, with the first limit (so A4 holds; it
        is lifted in the same gait, a finger rewind), and the requirement goes to Grasp
        Select as ``min_rotation``. Returns the environment with those limits added."""
        hs = self.hand_state(st)
        env = dict(env)
        need, d = 0.0, 0
        for _ in range(self.M):
            d = self._flag_direction(run.node, env)
            if d == 0:
                return env  # no torque right after the gait: A5 asks nothing of the grasp
            need = self.required_rotation(float(st.pose[2]), d)
            short = [f for f in range(self.M) if st.p[f] and not env[f"l{f}"]
                     and self.free_rotation(hs, f, d, need) < need]
            if not short or sum(env.values()) + len(short) >= self.M:
                break  # (all M limited at once would break A3: leave it to the monitor)
            for f in short:
                env[f"l{f}"] = True
                run.latched[f] = True
                notes.append(f"finger {f} declared limited: less than "
                             f"{math.degrees(need):.2f} deg of room after the gait (A5)")
        run.min_rotation, run.contract_direction = need, d
        return env

    def _check_placed(self, run: _Run, st: PlantState, aux: int, step: int) -> None:
        """After placing ``aux`` in a planner's gait: does its contact have the room the A5
        contract asks for? A miss is recorded (the coming torque step will likely meet a limit
        right after the gait, which the monitor reports as A5)."""
        if run.min_rotation is None or not run.contract_direction:
            return
        room = self.free_rotation(self.hand_state(st), aux, run.contract_direction,
                                  run.min_rotation)
        if room < run.min_rotation - 1e-9:
            self.rec.contract_misses.append({
                "step": step, "finger": aux, "required_deg": math.degrees(run.min_rotation),
                "room_deg": math.degrees(room), "time": st.time})

    def _stop_phi(self, run: _Run, st: PlantState, start_t: int) -> float | None:
        cfg = self.cfg
        phi = float(st.pose[2])
        if self.strat.has_sectors:
            w = 2.0 * math.pi / cfg.N
            # boundary between start_t and the next sector in the direction of rotation
            k = math.floor((phi - self.phi0) / w + 0.5)
            edge = self.phi0 + (k + 0.5 * run.direction) * w
            return edge + run.direction * SECTOR_OVERSHOOT * w
        goal = self.phi0 + cfg.direction * math.radians(cfg.rotation_goal_deg)
        if cfg.max_manipulate_deg is not None:
            cap = phi + cfg.direction * math.radians(cfg.max_manipulate_deg)
            goal = min(goal, cap) if cfg.direction > 0 else max(goal, cap)
        return goal

    def _env(self, step: int, st: PlantState, run: _Run) -> dict[str, bool]:
        lim = self.limits(st, run)
        env = {f"l{i}": bool(lim[i]) for i in range(self.M)}
        self.node = run.node if run.node >= 0 else None
        if self.env_override is not None:
            env = dict(self.env_override(step, env, st))
            for i in range(self.M):
                if env.get(f"l{i}") and st.p[i]:
                    run.latched[i] = True
        return env

    def _record_step(self, step: int, run: _Run, rule: Rule, st0: PlantState, st: PlantState,
                     env: dict[str, bool], t_meas: int | None, notes: list[str],
                     t_pred: Any = None) -> None:
        slip = np.zeros(self.M)
        both = st0.p & st.p
        for i in range(self.M):
            if both[i]:
                slip[i] = float(np.linalg.norm(st.tip_contact[i] - st0.tip_contact[i]))
        moved = [n for n in notes if n.startswith(("placed", "lifted"))]
        if not moved:
            self.rec.max_slip_m = max(self.rec.max_slip_m, float(np.max(slip)))
        self.rec.phi = float(st.pose[2])
        self.rec.sim_seconds = st.time
        self.rec.add_step(StepRecord(
            step=step, node=run.node, state=dict(self.strat.state(run.node)), rule=rule.label,
            primitive=rule.primitive, env_measured=dict(env), p_measured=st.p.tolist(),
            t_measured=t_meas, t_predicted=None if t_pred is None else int(t_pred),
            phi_deg=math.degrees(float(st.pose[2])), pose=st.pose.tolist(),
            normal_force=st.normal_force.tolist(), slip_m=slip.tolist(),
            rotation_deg=math.degrees(float(st.pose[2] - st0.pose[2])), sim_time=st.time,
            wall_time=time.perf_counter() - self._wall0, notes=notes))

    def _feed_monitor(self, state: dict[str, Any], step: int, time_s: float) -> list[Any]:
        """Give the monitor one abstracted state; record and return the new violations."""
        if self.monitor is None:
            return []
        before = len(self.monitor.violations)
        self.monitor.step(state, time_s)
        new = list(self.monitor.violations[before:])
        for v in new:
            entry = {"clause": v.clause, "step": step, "time": time_s, "message": v.message}
            if v.kind == "assumption":
                self.rec.assumption_violations.append(entry)
            elif not getattr(v, "excused", False):
                self.rec.guarantee_violations.append(entry)
        return new

    def _monitor(self, step: int, node: int, st: PlantState, t_meas: int | None) -> None:
        state = dict(self.strat.state(node))
        if t_meas is not None:
            state["t"] = t_meas
        self._feed_monitor(state, step, st.time)

    def _violation(self, step: int, st: PlantState, env: dict[str, bool], run: _Run) -> None:
        """No successor carries the measured environment: record the broken assumption."""
        msg = f"no strategy successor of node {run.node} carries env {env}"
        self._record_assumption({**self.strat.state(run.node), **env}, step, st.time, msg,
                                _guess_clause(self.strat.state(run.node), env, self.M))

    def _record_assumption(self, state: dict[str, Any] | None, step: int, time_s: float,
                           msg: str, clause: str) -> None:
        """Record a broken environment assumption: the monitor, given ``state`` (None: no
        state to give), names the clause and ``msg`` is added to its message; when it finds
        none, ``clause`` (the executor's own guess) is recorded with ``msg``."""
        new = [] if state is None else [
            v for v in self._feed_monitor(state, step, time_s) if v.kind == "assumption"]
        if new:
            self.rec.assumption_violations[-1]["message"] += f"; {msg}"
        else:
            self.rec.assumption_violations.append(
                {"clause": clause, "step": step, "time": time_s, "message": msg})

    def _start_violation(self, st: PlantState, env: dict[str, bool]) -> None:
        """The measured start is no initial environment of the strategy: the environment broke
        its initial assumption (the monitor names the clause, e.g. ``I_env``: no limit at the
        start). Recorded as an assumption violation; the run stops, as the strategy has no
        node to start from."""
        limited = [i for i in range(self.M) if env.get(f"l{i}")]
        msg = (f"the measured start env {env} is no initial environment of the strategy "
               f"(finger(s) {limited} at a limit after the settle)")
        inits = [nid for nid, n in self.strat.nodes.items() if n["initial"]]
        # the monitor's step 0 checks the env_init clauses
        state = {**self.strat.state(inits[0]), **env} if inits else None
        self._record_assumption(state, -1, st.time, msg, "env_init")
        self.rec.stop_reason = "assumption violation"
        self._end(st)

    def _dropped(self, st: PlantState, reason: str) -> None:
        self.rec.dropped = True
        self.rec.drop_reason = reason
        self.rec.stop_reason = "dropped"
        self._end(st)

    def _end(self, st: PlantState) -> None:
        self.rec.phi = float(st.pose[2])
        self.rec.sim_seconds = st.time
        self._frame(f"dropped ({self.rec.drop_reason})" if self.rec.dropped
                    else "final configuration", st)


#: measured states the executor's caches remember (the loop revisits only the last few)
_CACHE_SIZE = 8


def _state_key(st: PlantState) -> tuple[Any, ...]:
    """Content key of what a measurement depends on: ``theta`` (M, 2), ``p`` (M,), ``pose``
    (3,) (shape, dtype and bytes: equal keys mean bitwise-equal arrays)."""
    return tuple((a.shape, a.dtype.str, a.tobytes())
                 for a in (np.asarray(st.theta), np.asarray(st.p), np.asarray(st.pose)))


def _remember(cache: dict[tuple[Any, ...], Any], key: tuple[Any, ...], value: Any,
              size: int) -> None:
    """Insert into a cache of at most ``size`` entries, dropping the oldest (dicts keep
    insertion order)."""
    if len(cache) >= size:
        del cache[next(iter(cache))]
    cache[key] = value


def _truncate(res: ManipulateResult, margin: float) -> ManipulateResult:
    """``res`` with its trajectory cut ``margin`` (rad of object rotation) before its end (at
    least the first sample is kept); the limits stay those of the full plan."""
    phis = np.asarray(res.phi_traj, dtype=float)
    done = np.abs(phis - phis[0])
    keep = max(1, int(np.searchsorted(done, max(0.0, float(done[-1]) - margin), side="right")))
    traj = np.asarray(res.traj)[:keep]
    return ManipulateResult(traj[-1], float(phis[keep - 1]), res.limits, res.reason, traj,
                            phis[:keep], res.state, float(phis[keep - 1] - phis[0]))


def _guess_clause(cur: dict[str, Any], env: dict[str, bool], M: int) -> str:
    """The environment assumption a move breaks, checked directly on the paper's A1-A5."""
    l_some = any(bool(cur.get(f"l{i}")) for i in range(M))
    for i in range(M):
        if cur.get(f"p{i}") and cur.get(f"l{i}") and not env[f"l{i}"]:
            return "A1"
        if not cur.get(f"p{i}") and env[f"l{i}"]:
            return "A2"
    if all(env.values()):
        return "A3"
    if l_some and any(env[f"l{i}"] and not cur.get(f"l{i}") for i in range(M)):
        return "A4"
    if cur.get("flag") and any(env.values()):
        return "A5"
    return "unknown"
