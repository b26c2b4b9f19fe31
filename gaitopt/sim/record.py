"""The run record: what happened at every strategy step, and the figures of the whole run.

A :class:`RunRecord` is filled as the run goes; with ``jsonl_path`` set every step is also
appended to a JSON-lines file the moment it is recorded (so a crashed run loses nothing), and
the executor returns the record with ``error`` set instead of raising when something breaks
mid-run.

Per step (:class:`StepRecord`): the strategy node and its state, the mapped rule and
primitive, the measured propositions (``l_i``, contacts ``p_i``, the measured sector ``t``),
the object pose (``phi`` in degrees), the normal forces (N, NaN in the kinematic plant), the
slip of each grasping fingertip along the object (m) during the step, and the times.

Per run (:meth:`RunRecord.summary`): ``works``, ``net_rotation_deg``, ``grasp_switches``,
``dropped`` (+ ``drop_reason``), ``max_center_drift_m``, ``wall_seconds``, ``sim_seconds``,
``assumption_violations`` (each ``{clause, step, time, message}``), ``t_mismatches`` and the
stop reason.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


def _clean(x: Any) -> Any:
    """JSON-safe copy: numpy to lists, NaN/inf to None."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        f = float(x)
        return f if math.isfinite(f) else None
    return x


@dataclass
class StepRecord:
    """One strategy step (see the module docstring); angles in degrees, lengths in metres."""

    step: int
    node: int
    state: dict[str, Any]
    rule: str
    primitive: str
    env_measured: dict[str, bool]
    p_measured: list[bool]
    t_measured: int | None
    t_predicted: int | None
    phi_deg: float
    pose: list[float]
    normal_force: list[float]
    slip_m: list[float]
    rotation_deg: float
    sim_time: float
    wall_time: float
    notes: list[str] = field(default_factory=list)


@dataclass
class Frame:
    """A snapshot for Figure 4 style drawings: joint angles (M, 2) rad, pose (3,), contact
    flags, a caption, and grasp targets (K, 2) body-frame points (m) to draw in green."""

    label: str
    theta: list[list[float]]
    pose: list[float]
    p: list[bool]
    targets: list[list[float]] = field(default_factory=list)
    sim_time: float = 0.0


@dataclass
class RunRecord:
    """Everything a run produces (see the module docstring)."""

    config: dict[str, Any]
    steps: list[StepRecord] = field(default_factory=list)
    frames: list[Frame] = field(default_factory=list)
    trace: list[dict[str, Any]] = field(default_factory=list)
    assumption_violations: list[dict[str, Any]] = field(default_factory=list)
    guarantee_violations: list[dict[str, Any]] = field(default_factory=list)
    t_mismatches: list[dict[str, Any]] = field(default_factory=list)
    primitive_failures: list[dict[str, Any]] = field(default_factory=list)
    contract_misses: list[dict[str, Any]] = field(default_factory=list)
    phi0: float = 0.0
    phi: float = 0.0
    grasp_switches: int = 0
    resyncs: int = 0
    #: times the executor exchanged two off fingers' strategy labels (M > 3,
    #: :class:`gaitopt.sim.strategy.RelabeledStrategy`)
    relabels: int = 0
    #: one entry per recovery attempt (``on_violation="recover"``): ``{step, clause, kind,
    #: latency_ms, attempts, ...}`` (:class:`gaitopt.sim.recovery.Outcome`)
    recoveries: list[dict[str, Any]] = field(default_factory=list)
    dropped: bool = False
    drop_reason: str | None = None
    max_center_drift_m: float = 0.0
    max_slip_m: float = 0.0
    wall_seconds: float = 0.0
    sim_seconds: float = 0.0
    stop_reason: str = "running"
    goal_reached: bool = False
    alternations: int = 0
    visited_sectors: list[int] = field(default_factory=list)
    error: str | None = None
    jsonl_path: str | None = None
    #: called after every step with the record and the step (a progress display); not data
    on_step: Callable[[RunRecord, StepRecord], None] | None = field(
        default=None, repr=False, compare=False)

    # ------------------------------------------------------------------ writing
    def add_step(self, step: StepRecord) -> None:
        """Append a step (and write it to ``jsonl_path`` at once when set)."""
        self.steps.append(step)
        if self.jsonl_path:
            with Path(self.jsonl_path).open("a") as fh:
                fh.write(json.dumps(_clean({"type": "step", **asdict(step)})) + "\n")
        if self.on_step is not None:
            self.on_step(self, step)

    def add_frame(self, frame: Frame) -> None:
        self.frames.append(frame)

    def finish(self) -> None:
        """Write the summary line to ``jsonl_path`` (when set)."""
        if self.jsonl_path:
            with Path(self.jsonl_path).open("a") as fh:
                fh.write(json.dumps(_clean({"type": "summary", **self.summary()})) + "\n")

    # ------------------------------------------------------------------ reading
    @property
    def net_rotation_deg(self) -> float:
        return math.degrees(self.phi - self.phi0)

    @property
    def works(self) -> bool:
        """The run reached its goal, nothing was dropped, no assumption was violated, no
        error occurred."""
        return (self.goal_reached and not self.dropped and not self.assumption_violations
                and not self.guarantee_violations and self.error is None)

    def summary(self) -> dict[str, Any]:
        """The ``gaitopt run --json`` payload (JSON-safe)."""
        return _clean({
            "works": self.works,
            "net_rotation_deg": self.net_rotation_deg,
            "grasp_switches": self.grasp_switches,
            "dropped": self.dropped,
            "drop_reason": self.drop_reason,
            "max_center_drift_m": self.max_center_drift_m,
            "max_slip_m": self.max_slip_m,
            "wall_seconds": self.wall_seconds,
            "sim_seconds": self.sim_seconds,
            "assumption_violations": self.assumption_violations,
            "guarantee_violations": self.guarantee_violations,
            "t_mismatches": len(self.t_mismatches),
            "primitive_failures": self.primitive_failures,
            "contract_misses": self.contract_misses,
            "steps": len(self.steps),
            "alternations": self.alternations,
            "resyncs": self.resyncs,
            "relabels": self.relabels,
            "recoveries": self.recoveries,
            "recovery_counts": _recovery_counts(self.recoveries),
            "visited_sectors": sorted(set(self.visited_sectors)),
            "stop_reason": self.stop_reason,
            "error": self.error,
            "config": self.config,
        })

    def to_dict(self) -> dict[str, Any]:
        """Summary plus every step and frame (JSON-safe)."""
        d = self.summary()
        d["step_records"] = _clean([asdict(s) for s in self.steps])
        d["frames"] = _clean([asdict(f) for f in self.frames])
        return d


def _recovery_counts(entries: list[dict[str, Any]]) -> dict[str, int]:
    """``{kind: count}`` of the recoveries (``"failed"``: no kind recovered)."""
    out: dict[str, int] = {}
    for e in entries:
        k = e.get("kind") or "failed"
        out[k] = out.get(k, 0) + 1
    return out
