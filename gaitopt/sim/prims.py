"""Bind the executor's :class:`~gaitopt.sim.executor.PrimitiveSet` to ``gaitopt.primitives``.

``make_primitives(name, hand, shape, mu_deg)`` returns the set named ``ours`` or ``paper``:
Manipulate is shared (Algorithm 1, eq. (4)); Grasp Select and Finger Move come from the
``GRASP_SELECT`` / ``FINGER_MOVE`` registries of :mod:`gaitopt.primitives` under the same name.

Manipulate's joint trajectory is re-sampled every ``RESAMPLE_DEG`` of object rotation with the
exact closed-form solution of eq. (4) for body-fixed contacts (each fingertip at ``x(u)`` of the
turning object, on its elbow branch: :func:`gaitopt.primitives.limits.finger_margins`), so the
pybullet plant tracks a dense reference instead of straight joint-space chords between
integrator steps.

Friction margin of Grasp Select. A grasp whose squeeze line sits at the edge of a friction cone
is force closure on paper but has no friction left for the tangential forces Manipulate needs:
in pybullet such a grasp slips and flings the object at the first Manipulate after the switch
(Table II row 1: the selected contact had its squeeze line 43.7 deg off the normal at mu = 45
deg). So Grasp Select (both sets, the same for both plants) plans with a friction angle of
``FC_MARGINS[0] * mu`` first and, only when that admits no target (``no_fc_target`` /
``none_reachable``), with the next fraction, down to the true ``mu``. (The paper set's
:class:`~gaitopt.primitives.paper.PaperSettings` name their own fractions: ``paper2012``
plans at the true ``mu`` only, as Algorithm 3 does.) The failure returned when
every fraction fails is that of the true ``mu``. Drops are still judged with the true ``mu``.

Default Grasp Select of ``ours``: ``ours_viable``
(:mod:`gaitopt.primitives.viable`: the convex program restricted to the targets whose next
switch state is in the viability kernel). Its cascade has two passes: first every fraction in
``mode="viable"`` (the first fraction with a *viable* target wins, so viability beats the
friction margin), then, only if none has one, the fallback (the longest-surviving targets) at
the true ``mu``. The myopic program stays selectable as ``ours_myopic`` (also registered as
``ours``), the lookahead as ``ours_lookahead``.

``min_rotation`` (rad, or None) of :meth:`LibraryPrimitives.grasp_select`: the new grasp must
allow at least that much rotation in the demanded direction before its next limit (the
planners' assumption A5 after a gait); selectors without the keyword (the paper's) are checked
on their ``predicted_rotation``; the failure is ``short_rotation``.
"""

from __future__ import annotations

import inspect
import math
from typing import Any

import numpy as np

from gaitopt.core import se2
from gaitopt.errors import InputError
from gaitopt.primitives.limits import finger_margins
from gaitopt.primitives.manipulate import manipulate
from gaitopt.primitives.state import (
    GraspChoice,
    GraspFailure,
    HandState,
    ManipulateResult,
    MoveFailure,
    Trajectory,
)
from gaitopt.registry import Registry
from gaitopt.sim.executor import PrimitiveSet

RESAMPLE_DEG = 0.5
#: fractions of the friction angle Grasp Select plans with, in order (module docstring)
FC_MARGINS = (0.7, 0.85, 1.0)
#: the Grasp Select the ``ours`` set uses unless another is named (module docstring)
OURS_DEFAULT_GRASP_SELECT = "ours_viable"
#: failures after which the cascade tries the next friction fraction
_NEXT_FRACTION = ("no_fc_target", "none_reachable", "not_viable", "short_rotation")
#: process-wide default options of the ``ours_viable`` selector (kernel grid ``n_u``/``n_phi``,
#: database ``N``, ``robust``, ``min_advance`` rad), under the ``viable_options`` of
#: :func:`make_primitives`; empty: the selector's own defaults (2 deg contacts, 1 deg angles)
VIABLE_OPTIONS: dict[str, Any] = {}
#: ``viable_options`` that make Table II 5.2 (a = .065, b = 1.25a, mu = 35) work in the
#: kinematic plant with ``limit_early_deg = 0``: 1 deg contacts and database intervals (the
#: 2 deg kernel at 1 deg angles is empty there: 0 viable states; 38 028 with these)
VIABLE_FINE: dict[str, Any] = {"n_u": 360, "N": 360}
#: ``viable_options`` None with a ``limit_early_deg`` below this (deg): :data:`VIABLE_FINE`
#: (5.2 at 0.5 deg: 2 deg contacts at 0.5 deg angles 0 viable states, VIABLE_FINE 32 205)
FINE_BELOW_DEG = 1.0

PRIMITIVE_SETS: Registry[Any] = Registry("primitive set")


class LibraryPrimitives(PrimitiveSet):
    """Manipulate + the named Grasp Select and Finger Move of :mod:`gaitopt.primitives`."""

    def __init__(self, name: str, hand: Any, shape: Any, mu_deg: float,
                 grasp_select: str | None = None, limit_early_deg: float | None = None,
                 viable_options: dict[str, Any] | None = None,
                 limit_tie_deg: float = 0.0,
                 paper_settings: str | None = None, aux_policy: Any = "any") -> None:
        self.name = name
        #: which fingers the strategy places at a switch (M > 3), for the viability kernel
        #: (:func:`gaitopt.primitives.viability.aux_groups`)
        self.aux_policy = aux_policy
        from gaitopt.primitives.paper import PAPER_SETTINGS

        #: the paper set's named settings (:data:`gaitopt.primitives.paper.PAPER_SETTINGS`;
        #: None: ``gaitopt``); ignored by ``ours``
        ps_name = paper_settings or "gaitopt"
        if ps_name not in PAPER_SETTINGS:
            raise InputError("paper_settings", paper_settings,
                             f"valid: {', '.join(sorted(PAPER_SETTINGS))}", "make_primitives")
        self.paper_settings = PAPER_SETTINGS[ps_name] if name == "paper" else None
        #: fractions of mu Grasp Select plans with, in order (module docstring)
        self.fc_fractions: tuple[float, ...] = (
            self.paper_settings.fc_fractions if self.paper_settings is not None else FC_MARGINS)
        if limit_early_deg is not None and not (math.isfinite(limit_early_deg)
                                                and 0 <= limit_early_deg < 90):
            raise InputError("limit_early_deg", limit_early_deg, "must be in [0, 90) deg",
                             "make_primitives")
        #: the executor's early limit declaration (deg) the viability kernel models (None:
        #: the largest of ``gaitopt.sim.api.LIMIT_EARLY_DEG``, the plants' defaults)
        self.limit_early_deg = limit_early_deg
        if viable_options is None and limit_early_deg is not None and (
                limit_early_deg < FINE_BELOW_DEG):
            viable_options = VIABLE_FINE
        self.viable_options = {**VIABLE_OPTIONS, **(viable_options or {})}
        if not (math.isfinite(limit_tie_deg) and 0.0 <= limit_tie_deg < 90.0):
            raise InputError("limit_tie_deg", limit_tie_deg, "must be in [0, 90) deg",
                             "make_primitives")
        if limit_tie_deg > 0.0:
            # the kernel asks the successor of either finger's limit to be viable where the
            # two are this close (the ``ours_viable`` selector's ``limit_tie``, rad)
            self.viable_options.setdefault("limit_tie", math.radians(limit_tie_deg))
        #: the GRASP_SELECT registry name actually used (``grasp_select`` or the set's own)
        self.grasp_select_name = grasp_select or (
            OURS_DEFAULT_GRASP_SELECT if name == "ours" else name)
        self.viable = self.grasp_select_name == "ours_viable"
        self.hand, self.shape, self.mu_deg = hand, shape, mu_deg
        # the implementations are registered by gaitopt.primitives' own import (this module
        # imports gaitopt.primitives.limits, which runs it)
        from gaitopt.primitives.registry import FINGER_MOVE, GRASP_SELECT

        self._gs_factory = GRASP_SELECT.get(self.grasp_select_name,
                                            "--grasp-select" if grasp_select else "--primitives")
        # one selector (and grasp database) per friction fraction, built when first needed
        self._gs_by_margin: dict[float, Any] = {}
        self._gs = self._selector(self.fc_fractions[0])
        fm_kw: dict[str, Any] = {}
        if self.paper_settings is not None:
            fm_kw["park"] = self.paper_settings.park
        self._fm = FINGER_MOVE.get(name, "--primitives")(hand, shape, **fm_kw)

    def _selector(self, fraction: float) -> Any:
        if fraction not in self._gs_by_margin:
            kw: dict[str, Any] = {}
            if self.grasp_select_name == "ours_lookahead":
                # the lookahead judges the next switch with the same friction-margin cascade
                kw["next_mu_deg"] = [f * self.mu_deg for f in FC_MARGINS if f >= fraction]
            if self.viable:
                # one kernel at the true mu for every fraction; the executor's early limit
                early = self.limit_early_deg
                if early is None:
                    from gaitopt.sim.api import LIMIT_EARLY_DEG

                    early = max(LIMIT_EARLY_DEG.values())
                kw.update(kernel_mu_deg=self.mu_deg, limit_early=math.radians(early),
                          resample=math.radians(RESAMPLE_DEG), aux_policy=self.aux_policy)
                kw.update(self.viable_options)
            if self.paper_settings is not None and self.grasp_select_name == "paper":
                kw.update(N=self.paper_settings.database_N,
                          get_feasible=self.paper_settings.get_feasible)
            self._gs_by_margin[fraction] = self._gs_factory(self.hand, self.shape,
                                                            fraction * self.mu_deg, **kw)
        return self._gs_by_margin[fraction]

    # ---------------------------------------------------------------- manipulate
    def manipulate(self, hs: HandState, pair: tuple[int, int], direction: int,
                   stop_phi: float | None, phi_dot: float) -> ManipulateResult:
        """Algorithm 1 from the measured state ``hs`` with the grasping ``pair``; ``direction``
        +1/-1; ``stop_phi`` absolute angle (rad) to stop at (None: until a limit)."""
        d = 1.0 if direction > 0 else -1.0
        if stop_phi is not None and (stop_phi - hs.phi) * d <= 1e-9:
            return ManipulateResult(hs.theta, hs.phi, np.zeros(hs.M, dtype=bool), "phi_stop",
                                    hs.theta[None], np.array([hs.phi]), hs, 0.0)
        res = manipulate(self.hand, self.shape, hs, pair, d * abs(phi_dot), phi_stop=stop_phi)
        return self._resample(hs, pair, res)

    def _resample(self, hs: HandState, pair: tuple[int, int],
                  res: ManipulateResult) -> ManipulateResult:
        phi0, phi1 = hs.phi, float(res.phi)
        n = math.ceil(abs(phi1 - phi0) / math.radians(RESAMPLE_DEG))
        if n < 2 or not hasattr(self.shape, "a"):
            return res
        phis = np.linspace(phi0, phi1, n + 1)
        traj = np.repeat(np.asarray(hs.theta)[None], n + 1, axis=0)
        g_op = se2.g_inv(se2.g(*(float(v) for v in hs.pose)))
        for f in pair:
            tip_b = se2.transform(g_op, self.hand.fk(hs.theta[f], f))
            u = float(self.shape.param_of(tip_b))
            elbow = 1 if hs.theta[f][1] >= 0 else -1
            m = finger_margins(self.hand, f, elbow, u, phis, self.shape.a, self.shape.b,
                               hs.pose[:2])
            th = np.asarray(m.theta)
            if not np.all(np.isfinite(th)):
                return res
            # the closed form wraps theta_1; keep the measured branch of the angle
            th[:, 0] = np.unwrap(np.concatenate([[hs.theta[f][0]], th[:, 0]]))[1:]
            traj[:, f] = th
        traj[-1] = res.theta
        return ManipulateResult(res.theta, res.phi, res.limits, res.reason, traj, phis,
                                res.state, res.rotation)

    # ---------------------------------------------------------------- grasp select / move
    def _select_one(self, fraction: float, hs: HandState, stay: int, aux: int,
                    direction: int, min_rotation: float | None,
                    mode: str | None = None) -> GraspChoice | GraspFailure:
        sel = self._selector(fraction)
        if mode is not None:
            got: GraspChoice | GraspFailure = sel.select(hs, stay, aux, direction,
                                                         min_rotation=min_rotation, mode=mode)
            return got
        if min_rotation is None:
            got = sel.select(hs, stay, aux, direction)
            return got
        if "min_rotation" in inspect.signature(sel.select).parameters:
            got = sel.select(hs, stay, aux, direction, min_rotation=min_rotation)
            return got
        got = sel.select(hs, stay, aux, direction)
        if isinstance(got, GraspChoice) and got.predicted_rotation < min_rotation:
            return GraspFailure("short_rotation",
                                f"predicted rotation {math.degrees(got.predicted_rotation):.2f}"
                                f" deg < min_rotation {math.degrees(min_rotation):.2f} deg",
                                stay, aux)
        return got

    def grasp_select(self, hs: HandState, stay: int, aux: int, release: int,
                     direction: int, min_rotation: float | None = None
                     ) -> GraspChoice | GraspFailure:
        """Where finger ``aux`` lands to form an FC grasp with ``stay`` (``release``, the other
        grasping finger, is lifted next); ``direction`` the demanded rotation sign;
        ``min_rotation`` (rad, >= 0, or None): required rotation before the next limit
        (module docstring)."""
        if min_rotation is not None and not (math.isfinite(min_rotation) and min_rotation >= 0):
            raise InputError("min_rotation", min_rotation, "must be finite and >= 0 (rad)",
                             "PrimitiveSet.grasp_select")
        got: GraspChoice | GraspFailure = GraspFailure("no_fc_target", "no fraction tried",
                                                       stay, aux)
        mode = "viable" if self.viable else None
        for fraction in self.fc_fractions:
            got = self._select_one(fraction, hs, stay, aux, direction, min_rotation, mode)
            if not isinstance(got, GraspFailure):
                return got
            if got.reason not in _NEXT_FRACTION:
                return got  # e.g. the stay finger is limited: a smaller cone does not help
        if self.viable and isinstance(got, GraspFailure) and got.reason == "not_viable":
            # nothing viable at any fraction: the longest-surviving targets at the true mu
            got = self._select_one(self.fc_fractions[-1], hs, stay, aux, direction,
                                   min_rotation, "fallback")
        return got

    def kernel_viable_states(self, direction: int) -> int | None:
        """Viable switch states of the ``ours_viable`` kernel for the demanded ``direction``
        (+1 / -1), at the true ``mu`` and this set's ``limit_early_deg`` (builds it if needed);
        None for selectors without a kernel. 0 means the model admits no sustained gait with
        this early limit declaration (:func:`gaitopt.sim.api.run` then tries a smaller one)."""
        if not self.viable:
            return None
        return int(self._gs.kernel(1 if direction > 0 else -1).stats["viable"])

    def has_margin_target(self, hs: HandState, stay: int, aux: int, direction: int) -> bool:
        """Whether Grasp Select finds a target for ``aux`` with the full friction margin
        (``FC_MARGINS[0] * mu``): the start grasp's first-switch lookahead
        (:func:`gaitopt.sim.setup.initial_configuration`). With ``ours_viable``: whether a
        target with a viable successor exists at some friction fraction."""
        if self.viable:
            # the start grasp must lead to a viable first switch (any friction fraction)
            return any(isinstance(self._select_one(f, hs, stay, aux, direction, None, "viable"),
                                  GraspChoice) for f in self.fc_fractions)
        got = self._selector(self.fc_fractions[0]).select(hs, stay, aux, direction)
        return not isinstance(got, GraspFailure)

    def initial_park(self, finger: int, center: tuple[float, float],
                     elbow: int | None = None) -> np.ndarray | None:
        """Where Finger Move parks ``finger`` at the start of a run (joint angles (2,) rad;
        ``elbow`` +1/-1: on that branch, None: its own choice), or None when it parks where
        :func:`gaitopt.primitives.common.park_configuration` does (the start grasp then parks
        it there)."""
        fn = getattr(self._fm, "initial_park", None)
        return None if fn is None else np.asarray(fn(finger, center, elbow), float)

    def place(self, hs: HandState, choice: GraspChoice) -> Trajectory | MoveFailure:
        """Finger Move: bring ``choice.aux`` onto ``choice.u``; on failure try the
        alternatives Grasp Select ranked next (the first failure is returned if all fail)."""
        first: MoveFailure | None = None
        for u, elbow in ((choice.u, choice.elbow), *choice.alternatives):
            got = self._fm.place(hs, choice.aux, float(u), elbow=int(elbow))
            if not isinstance(got, MoveFailure):
                return got
            first = first or got
        return first if first is not None else MoveFailure("solver", "no candidate", choice.aux)

    def lift(self, hs: HandState, finger: int) -> Trajectory | MoveFailure:
        """Finger Move: lift ``finger`` off the object and park it."""
        return self._fm.lift(hs, finger)

    def targets(self, hs: HandState, stay: int) -> np.ndarray:
        """Body-frame points (K, 2) (m) of the FC targets of the ``stay`` finger's contact."""
        from gaitopt.primitives.common import contact_u, target_ranges

        db = getattr(self._gs, "db", None)
        if db is None or not hs.p[stay]:
            return np.zeros((0, 2))
        ranges = target_ranges(db, contact_u(self.shape, self.hand, hs, stay))
        pts = [self.shape.point(np.linspace(lo, hi, 12)) for lo, hi in ranges]
        return np.vstack(pts) if pts else np.zeros((0, 2))


#: Grasp Select failures after which :class:`MarginPrimitives` asks its true-mu set
_FALLBACK_REASONS = frozenset({"none_reachable", "no_fc_target", "not_viable", "short_rotation"})


class MarginPrimitives(PrimitiveSet):
    """A primitive set that plans with a friction angle ``mu - margin`` and falls back to the
    true ``mu`` only for a Grasp Select that finds nothing with the margin.

    Why: the pybullet plant realizes contact forces only approximately (Bullet's contact
    normals are up to about 3 deg off the true ones, contact points jump, the object impedance
    adds a wrench on top of the squeeze), so a grasp whose squeeze line is within a few degrees
    of the friction-cone edge slips under Manipulate (``docs/pybullet.md``: a disc turn keeps
    grasps 7 deg inside the cone at five placements of five, 5 deg inside at none). Planning
    the whole set, viability kernel included, at ``mu - margin`` keeps every grasp that the
    margin allows at least ``margin`` inside the cone; the fallback keeps the run going where
    the model says only an edge grasp exists. ``primary`` (the margin set) does everything
    else: Manipulate, Finger Move, the start grasp check and the kernel count. The fallback set
    is built (and its kernel with it) only when first needed. ``fallbacks`` counts its uses.
    """

    def __init__(self, primary: LibraryPrimitives, make_fallback: Any, margin_deg: float) -> None:
        self.primary = primary
        self._make_fallback = make_fallback
        self._fallback: LibraryPrimitives | None = None
        self.margin_deg = float(margin_deg)
        self.name = primary.name
        self.fallbacks = 0

    @property
    def fallback(self) -> LibraryPrimitives:
        if self._fallback is None:
            self._fallback = self._make_fallback()
        return self._fallback

    def __getattr__(self, key: str) -> Any:
        # everything but Grasp Select is the primary set's (called only for missing names)
        if key == "primary":
            raise AttributeError(key)
        return getattr(self.primary, key)

    def manipulate(self, hs: HandState, pair: tuple[int, int], direction: int,
                   stop_phi: float | None, phi_dot: float) -> ManipulateResult:
        return self.primary.manipulate(hs, pair, direction, stop_phi, phi_dot)

    def grasp_select(self, hs: HandState, stay: int, aux: int, release: int,
                     direction: int, min_rotation: float | None = None
                     ) -> GraspChoice | GraspFailure:
        """The margin set's choice; when it fails for lack of a target
        (:data:`_FALLBACK_REASONS`), the true-mu set's (its failure if both fail)."""
        got = self.primary.grasp_select(hs, stay, aux, release, direction, min_rotation)
        if isinstance(got, GraspFailure) and got.reason in _FALLBACK_REASONS:
            alt = self.fallback.grasp_select(hs, stay, aux, release, direction, min_rotation)
            if isinstance(alt, GraspChoice):
                self.fallbacks += 1
                return alt
        return got

    def place(self, hs: HandState, choice: GraspChoice) -> Trajectory | MoveFailure:
        return self.primary.place(hs, choice)

    def lift(self, hs: HandState, finger: int) -> Trajectory | MoveFailure:
        return self.primary.lift(hs, finger)

    def initial_park(self, finger: int, center: tuple[float, float],
                     elbow: int | None = None) -> np.ndarray | None:
        return self.primary.initial_park(finger, center, elbow)

    def targets(self, hs: HandState, stay: int) -> np.ndarray:
        return self.primary.targets(hs, stay)


def make_primitives(name: str, hand: Any, shape: Any, mu_deg: float,
                    grasp_select: str | None = None, limit_early_deg: float | None = None,
                    viable_options: dict[str, Any] | None = None,
                    plan_margin_deg: float = 0.0, limit_tie_deg: float = 0.0,
                    paper_settings: str | None = None, aux_policy: Any = "any") -> PrimitiveSet:
    """The primitive set ``ours`` or ``paper`` for this hand, object and friction angle (deg);
    ``grasp_select`` replaces the set's Grasp Select by another ``GRASP_SELECT`` registry name
    (e.g. ``ours_lookahead``); an unknown name raises :class:`UnknownNameError` listing them.
    ``limit_early_deg`` (deg): the executor's early limit declaration, which the
    ``ours_viable`` kernel models (pass the run's own; None: the plants' largest default);
    ``viable_options``: options of ``ours_viable`` over :data:`VIABLE_OPTIONS` (None:
    :data:`VIABLE_FINE` when ``limit_early_deg < FINE_BELOW_DEG``, else none; ``{}``: none).
    ``plan_margin_deg`` (deg, >= 0, below ``mu_deg``): plan at ``mu_deg - plan_margin_deg``
    with a fallback to ``mu_deg`` (:class:`MarginPrimitives`); 0: plan at ``mu_deg``.
    ``limit_tie_deg`` (deg, >= 0): where the two grasping fingers' rotations until a limit
    are within it, the ``ours_viable`` kernel asks the successor of either limit to be
    viable (a physical plant may fire the other one first); 0: the model's limit only.
    ``paper_settings``: a :data:`gaitopt.primitives.paper.PAPER_SETTINGS` name for the
    ``paper`` set (None: ``gaitopt``); its ``fc_fractions`` replace :data:`FC_MARGINS`.
    ``aux_policy`` (M > 3): the fingers the strategy places at each switch, which the
    ``ours_viable`` kernel must serve (:meth:`gaitopt.sim.strategy.StrategyTable.aux_choices`,
    or ``"any"`` / ``"all"``: :func:`gaitopt.primitives.viability.aux_groups`)."""
    if name not in ("ours", "paper"):
        raise InputError("primitives", name, "valid: ours, paper", "--primitives")
    m = float(plan_margin_deg)
    if not (math.isfinite(m) and 0.0 <= m < float(mu_deg)):
        raise InputError("plan_margin_deg", plan_margin_deg,
                         f"must be in [0, mu_deg = {mu_deg}) deg", "make_primitives")
    tie = float(limit_tie_deg)
    if m == 0.0:
        return LibraryPrimitives(name, hand, shape, mu_deg, grasp_select, limit_early_deg,
                                 viable_options, tie, paper_settings, aux_policy)
    primary = LibraryPrimitives(name, hand, shape, float(mu_deg) - m, grasp_select,
                                limit_early_deg, viable_options, tie, paper_settings, aux_policy)
    return MarginPrimitives(primary, lambda: LibraryPrimitives(
        name, hand, shape, mu_deg, grasp_select, limit_early_deg, viable_options, tie,
        paper_settings, aux_policy), m)
