"""Expansion of a campaign into run configurations with stable run keys.

The order is deterministic: for each ``[[cell]]`` (file order), for each ``[sample]`` point
(draw order), for each ``[grid]`` combination (cartesian product, axes in file order, last axis
fastest). Each run's parameters are ``fixed | cell | sample point | grid point``; ``seed`` is
the campaign seed unless an axis sets it.

The run key is the SHA-256 (first 16 hex digits) of the canonical JSON of ``{"runner",
"params"}`` (sorted keys, no whitespace, floats by ``repr``): the same parameters give the same
key in every session, so a rerun skips exactly what is done.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitopt.campaign.spec import CampaignSpec, Value
from gaitopt.errors import SourceError


def canonical_json(obj: Any) -> str:
    """Canonical JSON text of ``obj``: sorted keys, compact separators, no NaN/inf."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def run_key(runner: str, params: Mapping[str, Any]) -> str:
    """Stable key (16 hex digits) of a run: hash of the runner name and its parameters."""
    text = canonical_json({"runner": runner, "params": dict(params)})
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: its position ``index`` in expansion order, ``key`` and
    ``params`` (axis -> value, units as in the campaign file)."""

    index: int
    key: str
    params: Mapping[str, Value]


def _sample_points(spec: CampaignSpec) -> list[dict[str, Value]]:
    if not spec.sample:
        return [{}]
    rng = np.random.default_rng(spec.seed)
    columns: dict[str, list[Value]] = {}
    # axes drawn in sorted order so that the file's key order does not change the draws
    for name in sorted(spec.sample):
        ax = spec.sample[name]
        n = spec.sample_n
        if ax.kind == "uniform":
            lo, hi = float(ax.values[0]), float(ax.values[1])
            columns[name] = [float(v) for v in rng.uniform(lo, hi, size=n)]
        elif ax.kind == "integers":
            lo_i, hi_i = int(ax.values[0]), int(ax.values[1])
            columns[name] = [int(v) for v in rng.integers(lo_i, hi_i + 1, size=n)]
        else:
            idx = rng.integers(0, len(ax.values), size=n)
            columns[name] = [ax.values[int(i)] for i in idx]
    return [{k: columns[k][i] for k in columns} for i in range(spec.sample_n)]


def expand(spec: CampaignSpec) -> list[RunSpec]:
    """All runs of ``spec`` in deterministic order, each with its stable key.

    Raises :class:`SourceError` if two runs would have identical parameters (they would share a
    key and one of them would never run).
    """
    cells: list[Mapping[str, Value]] = list(spec.cells) or [{}]
    points = _sample_points(spec)
    grid_axes = list(spec.grid)
    combos = list(itertools.product(*(spec.grid[a] for a in grid_axes)))
    runs: list[RunSpec] = []
    seen: dict[str, int] = {}
    for cell in cells:
        for pt in points:
            for combo in combos:
                params: dict[str, Value] = {"seed": spec.seed}
                params.update(spec.fixed)
                params.update(cell)
                params.update(pt)
                params.update(zip(grid_axes, combo, strict=True))
                key = run_key(spec.runner, params)
                if key in seen:
                    raise SourceError(
                        f"runs #{seen[key] + 1} and #{len(runs) + 1} have identical parameters "
                        f"{canonical_json(params)}", spec.file, 1, 1)
                seen[key] = len(runs)
                runs.append(RunSpec(len(runs), key, params))
    return runs


def execution_order(spec: CampaignSpec, runs: list[RunSpec]) -> list[RunSpec]:
    """``runs`` in the order a campaign executes them (``spec.order``).

    ``file``: expansion order. ``shuffled``: the *cells* (runs with equal parameters apart from
    ``primitives``) in a random order drawn from ``numpy.random.default_rng(spec.seed)``, the
    runs of a cell next to each other in expansion order; so any prefix of a shuffled campaign
    (one stopped early) is a uniform sample of its cells with both primitive sets run on each.
    The order never changes the runs, their keys or the order of the result rows.
    """
    if spec.order == "file":
        return list(runs)
    cells: dict[str, list[RunSpec]] = {}
    for r in runs:
        cell = {k: v for k, v in r.params.items() if k != "primitives"}
        cells.setdefault(canonical_json(cell), []).append(r)
    groups = list(cells.values())
    perm = np.random.default_rng(spec.seed).permutation(len(groups))
    return [r for i in perm for r in groups[int(i)]]
