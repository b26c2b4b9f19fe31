"""Minimal unrealizable cores: the fewest labelled guarantees that are still unrealizable.

Deletion-based (Cimatti et al. 2008; Koenighofer et al. 2009): keep every assumption, start from
all system clauses, and drop each clause label in file order whenever the rest stays
unrealizable. The result is *minimal* (removing any one remaining label makes the spec
realizable), not necessarily minimum. Clauses sharing a label (one paper property expanded
over fingers or sectors) are kept or dropped together. All checks share one BDD encoding and
use the solver's early termination. The clauses that define the auxiliary variables of goals
over transitions (:func:`gaitopt.spec.gr1.reduce_transition_goals`) are always kept: they are
not the user's, and dropping one would let the system fake the goal it stands for.
"""

from __future__ import annotations

from gaitopt.errors import GaitoptError
from gaitopt.spec.gr1 import is_aux_definition
from gaitopt.spec.model import Clause
from gaitopt.synth.encode import Encoding
from gaitopt.synth.solver import Game, solve

SYS_KINDS = ("sys_init", "sys_safety", "sys_liveness")


def is_realizable_subset(enc: Encoding, sys_labels: list[str]) -> bool:
    """Realizability of the spec of ``enc`` with every assumption and only the system clauses
    whose labels are in ``sys_labels``."""
    keep_set = set(sys_labels)
    keep = [k for k, c in enumerate(enc.spec.clauses)
            if c.kind not in SYS_KINDS or c.label in keep_set or is_aux_definition(c)]
    return solve(Game.from_encoding(enc, keep), early_stop=True).realizable


def minimal_core(enc: Encoding) -> list[Clause]:
    """A minimal unrealizable core of the (unrealizable) spec of ``enc``: one representative
    clause per kept label (file order; its ``loc`` gives file and line).

    Raises :class:`GaitoptError` when the spec is realizable (there is no core).
    """
    labels: list[str] = []
    for c in enc.spec.clauses:
        if c.kind in SYS_KINDS and c.label not in labels and not is_aux_definition(c):
            labels.append(c.label)
    if is_realizable_subset(enc, labels):
        raise GaitoptError(f"minimal_core: spec {enc.spec.name!r} is realizable (no core)")
    core = list(labels)
    for lab in labels:
        trial = [x for x in core if x != lab]
        if not is_realizable_subset(enc, trial):
            core = trial
    first: dict[str, Clause] = {}
    user = enc.user_spec if enc.user_spec is not None else enc.spec
    for c in user.clauses:
        if c.label in core and c.kind in SYS_KINDS:
            first.setdefault(c.label, c)
    return [first[lab] for lab in core]


def format_core(core: list[Clause]) -> list[str]:
    """``["GP8 (specs/gait_planner_2.gr1:40)", ...]``: labels with file and line."""
    return [f"{c.label} ({c.loc.file}:{c.loc.line})" for c in core]
