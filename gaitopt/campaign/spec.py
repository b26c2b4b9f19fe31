"""Campaign files: TOML describing a grid, a random sample and/or explicit cells of gait runs.

A campaign file (format documented in ``sims/README.md``) has these tables::

    [campaign]          name, runner, seed, timeout_s, cpu_limit_s, order, description
    [fixed]             constants shared by every run           axis = value
    [grid]              cartesian product                       axis = [v1, v2, ...]
    [sample]            n random points, numpy default_rng(seed) n = 100
                                                                axis = {uniform = [lo, hi]}
                                                                axis = {integers = [lo, hi]}
                                                                axis = {choice = [v1, ...]}
    [[cell]]            explicit parameter sets (e.g. Table II) axis = value, ...

Axes (units at the user boundary, as in Table II): ``mu_deg`` friction angle in degrees,
``a`` semi-minor axis in metres, ``b_over_a`` ratio of semi-major to semi-minor axis, ``M``
fingers, ``N`` sectors, ``controller``, ``primitives`` (``ours``/``paper``), ``plant``
(``kinematic``/``pybullet``), ``rotation_deg`` demanded net rotation in degrees, ``seed``.

Every problem in a file is reported as ONE :class:`gaitopt.errors.SourceError` line
``FILE:LINE:COL: [table] key: problem`` (unknown keys come with a close-match suggestion).
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from gaitopt.errors import InputError, SourceError

# ----------------------------------------------------------------------------- axes

Value = bool | int | float | str


@dataclass(frozen=True)
class Axis:
    """One campaign parameter: its type (``float``, ``int`` or ``str``) and its domain check.

    ``check(value)`` returns ``None`` for a good value or a short problem text. Float axes
    accept TOML integers (``45`` means ``45.0``) so that the run key does not depend on how a
    number was written.
    """

    name: str
    kind: type
    doc: str
    check: Callable[[Any], str | None]
    choices: tuple[str, ...] = ()


def _in_open(lo: float, hi: float) -> Callable[[Any], str | None]:
    return lambda v: None if lo < v < hi else f"must lie in ({lo:g}, {hi:g})"


def _at_least(lo: float) -> Callable[[Any], str | None]:
    return lambda v: None if v >= lo else f"must be >= {lo:g}"


def _positive(v: Any) -> str | None:
    return None if v > 0 else "must be > 0"


def _choice(*names: str) -> Callable[[Any], str | None]:
    return lambda v: None if v in names else f"must be one of {', '.join(names)}"


def _hand_name(v: Any) -> str | None:
    from gaitopt.core.hands import HANDS

    if v in HANDS or v in DESIGNED_M:
        return None
    return f"must be one of {', '.join([*HANDS, *DESIGNED_M])}"


#: ``hand`` axis values that also set the number of fingers (``designed_M4``: M = 4)
DESIGNED_M = tuple(f"designed_M{k}" for k in range(3, 7))

CONTROLLERS = ("gait_controller", "gait_planner_1", "gait_planner_2")
PRIMITIVES = ("ours", "paper")
PLANTS = ("kinematic", "pybullet")

AXES: dict[str, Axis] = {
    a.name: a
    for a in (
        Axis("mu_deg", float, "friction angle mu in degrees (Coulomb tan(mu))", _in_open(0, 90)),
        Axis("a", float, "ellipse semi-minor axis a in metres", _positive),
        Axis("b_over_a", float, "ratio b/a of semi-major to semi-minor axis", _at_least(1.0)),
        Axis("M", int, "number of fingers", _at_least(3)),
        Axis("N", int, "number of sectors of phi (planners)", _at_least(3)),
        Axis("controller", str, "synthesized controller", _choice(*CONTROLLERS), CONTROLLERS),
        Axis("primitives", str, "primitive set", _choice(*PRIMITIVES), PRIMITIVES),
        Axis("plant", str, "plant", _choice(*PLANTS), PLANTS),
        Axis("rotation_deg", float, "demanded net rotation in degrees", _positive),
        Axis("seed", int, "per-run random seed", _at_least(0)),
        Axis("hand", str, "hand design: a gaitopt.core.hands name (default, paper2012, table2, "
             "designed) or designed_M<k> (the designed hand with k = 3..6 fingers)", _hand_name),
    )
}

CAMPAIGN_KEYS = ("name", "runner", "seed", "timeout_s", "cpu_limit_s", "order", "description")
#: execution orders: ``file`` (expansion order) or ``shuffled`` (cells in a random order drawn
#: from the campaign seed, the runs of one cell, e.g. ``ours`` and ``paper``, together)
ORDERS = ("file", "shuffled")
TABLES = ("campaign", "fixed", "grid", "sample", "cell")
SAMPLE_KINDS = ("uniform", "integers", "choice")


@dataclass(frozen=True)
class SampleAxis:
    """A sampled axis: ``kind`` is ``uniform`` ([lo, hi) floats), ``integers`` ([lo, hi]
    inclusive) or ``choice`` (uniform over ``values``)."""

    kind: str
    values: tuple[Value, ...]


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign file.

    ``grid`` maps axis -> tuple of values (cartesian product, in file order of axes);
    ``sample`` axis -> :class:`SampleAxis` drawn ``sample_n`` times from
    ``numpy.random.default_rng(seed)``; ``cells`` explicit parameter sets; ``fixed`` constants.
    ``timeout_s`` is the per-run wall-clock limit in seconds (the worker is killed; ``None``:
    no limit), ``cpu_limit_s`` the per-run CPU budget in seconds (the run is stopped and keeps
    what it achieved; ``None``: no budget). ``order`` is the execution order (:data:`ORDERS`);
    it never changes the runs, their keys or the order of the result rows.
    """

    name: str
    runner: str
    seed: int = 0
    timeout_s: float | None = None
    cpu_limit_s: float | None = None
    order: str = "file"
    description: str = ""
    fixed: Mapping[str, Value] = field(default_factory=dict)
    grid: Mapping[str, tuple[Value, ...]] = field(default_factory=dict)
    sample: Mapping[str, SampleAxis] = field(default_factory=dict)
    sample_n: int = 0
    cells: tuple[Mapping[str, Value], ...] = ()
    file: str = "<string>"

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready description (stored with the campaign in the result database)."""
        return {
            "name": self.name,
            "runner": self.runner,
            "seed": self.seed,
            "timeout_s": self.timeout_s,
            "cpu_limit_s": self.cpu_limit_s,
            "order": self.order,
            "description": self.description,
            "fixed": dict(self.fixed),
            "grid": {k: list(v) for k, v in self.grid.items()},
            "sample": {k: {v.kind: list(v.values)} for k, v in self.sample.items()},
            "sample_n": self.sample_n,
            "cells": [dict(c) for c in self.cells],
            "file": self.file,
        }


# ----------------------------------------------------------------------------- locating keys


class _Locator:
    """Finds the line and column where ``[table] key`` is written, for error messages.

    tomllib gives values but no positions; a line scan that tracks the current table header is
    enough for the flat files campaigns use.
    """

    _header = re.compile(r"^\s*\[\[?\s*([A-Za-z0-9_.\-\"']+)\s*\]\]?")
    _key = re.compile(r"^\s*([A-Za-z0-9_\-\"']+)\s*=")

    def __init__(self, text: str, file: str) -> None:
        self.lines = text.splitlines()
        self.file = file

    def find(self, table: str | None, key: str | None = None, nth: int = 0) -> tuple[int, int]:
        """(line, col) of ``key`` in the ``nth`` occurrence of ``[table]`` (of the header
        itself when ``key`` is None; of a top-level table or key when ``table`` is None);
        falls back to the table header, then to (0, 0)."""
        current: str | None = None
        count: dict[str, int] = {}
        header_at: tuple[int, int] | None = None
        for i, line in enumerate(self.lines, 1):
            m = self._header.match(line)
            if m:
                current = m.group(1).strip("\"'")
                count[current] = count.get(current, -1) + 1
                col = line.index("[") + 1
                if table is None and current == key:
                    return i, col
                if current == table and count[current] == nth:
                    if key is None:
                        return i, col
                    header_at = (i, col)
                continue
            if key is None or current != table or count.get(current or "", 0) != nth:
                continue
            k = self._key.match(line)
            if k and k.group(1).strip("\"'") == key:
                return i, line.index(k.group(1)) + 1
        return header_at or (0, 0)

    def error(self, table: str | None, key: str | None, problem: str, nth: int = 0) -> SourceError:
        line, col = self.find(table, key, nth)
        where = f"[{table}]" if table else "top level"
        if table == "cell":
            where = f"[[cell]] #{nth + 1}"
        what = f"{where} {key}" if key else where
        return SourceError(f"{what}: {problem}", self.file, line, col)


def _suggest(name: str, valid: list[str] | tuple[str, ...]) -> str:
    close = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]!r}?" if close else f"; valid: {', '.join(valid)}"
    return f"unknown key{hint}"


# ----------------------------------------------------------------------------- validation


def _type_name(v: Any) -> str:
    return {bool: "boolean", int: "integer", float: "float", str: "string", list: "array",
            dict: "table"}.get(type(v), type(v).__name__)


def _coerce(axis: Axis, value: Any) -> tuple[Value | None, str | None]:
    """Check one value of ``axis``; returns (canonical value, None) or (None, problem)."""
    if axis.kind is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            return None, f"expected a number, got {_type_name(value)} {value!r}"
        f = float(value)
        if not math.isfinite(f):
            return None, f"expected a finite number, got {value!r}"
        v: Value = f
    elif axis.kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            return None, f"expected an integer, got {_type_name(value)} {value!r}"
        v = int(value)
    else:
        if not isinstance(value, str):
            return None, f"expected a string, got {_type_name(value)} {value!r}"
        v = value
    problem = axis.check(v)
    if problem:
        return None, f"bad value {value!r}: {problem}"
    return v, None


def _axis(loc: _Locator, table: str, key: str, nth: int = 0) -> Axis:
    if key not in AXES:
        raise loc.error(table, key, _suggest(key, list(AXES)), nth)
    return AXES[key]


def _value(loc: _Locator, table: str, key: str, value: Any, nth: int = 0) -> Value:
    axis = _axis(loc, table, key, nth)
    v, problem = _coerce(axis, value)
    if problem:
        raise loc.error(table, key, problem, nth)
    return v  # type: ignore[return-value]


def _parse_campaign_table(loc: _Locator, raw: Any) -> dict[str, Any]:
    if not isinstance(raw, dict):
        raise loc.error(None, "campaign", f"expected a table, got {_type_name(raw)}")
    for k in raw:
        if k not in CAMPAIGN_KEYS:
            raise loc.error("campaign", k, _suggest(k, CAMPAIGN_KEYS))
    out: dict[str, Any] = {}
    for k in ("name", "runner"):
        if k not in raw:
            raise loc.error("campaign", None, f"missing required key {k!r}")
        if not isinstance(raw[k], str) or not raw[k].strip():
            raise loc.error("campaign", k, f"expected a non-empty string, got {raw[k]!r}")
        out[k] = raw[k]
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise loc.error("campaign", "seed", f"expected an integer >= 0, got {seed!r}")
    out["seed"] = seed
    for key in ("timeout_s", "cpu_limit_s"):
        t = raw.get(key)
        if t is not None:
            if (isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t)
                    or not t > 0):
                raise loc.error("campaign", key, f"expected a number of seconds > 0, got {t!r}")
            t = float(t)
        out[key] = t
    order = raw.get("order", "file")
    if order not in ORDERS:
        raise loc.error("campaign", "order", f"bad value {order!r}: must be one of "
                        f"{', '.join(ORDERS)}")
    out["order"] = order
    d = raw.get("description", "")
    if not isinstance(d, str):
        raise loc.error("campaign", "description", f"expected a string, got {d!r}")
    out["description"] = d
    return out


def _parse_grid(loc: _Locator, raw: Any) -> dict[str, tuple[Value, ...]]:
    if not isinstance(raw, dict):
        raise loc.error(None, "grid", f"expected a table, got {_type_name(raw)}")
    grid: dict[str, tuple[Value, ...]] = {}
    for k, vals in raw.items():
        _axis(loc, "grid", k)
        if not isinstance(vals, list):
            raise loc.error("grid", k, f"expected an array of values, got {_type_name(vals)}"
                            f" {vals!r}")
        if not vals:
            raise loc.error("grid", k, "empty list: a grid axis needs at least one value")
        out = [_value(loc, "grid", k, v) for v in vals]
        dup = [v for i, v in enumerate(out) if v in out[:i]]
        if dup:
            raise loc.error("grid", k, f"duplicate value {dup[0]!r}")
        grid[k] = tuple(out)
    return grid


def _parse_sample(loc: _Locator, raw: Any) -> tuple[int, dict[str, SampleAxis]]:
    if not isinstance(raw, dict):
        raise loc.error(None, "sample", f"expected a table, got {_type_name(raw)}")
    if "n" not in raw:
        raise loc.error("sample", None, "missing required key 'n' (number of sample points)")
    n = raw["n"]
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise loc.error("sample", "n", f"expected an integer >= 1, got {n!r}")
    axes: dict[str, SampleAxis] = {}
    for k, spec in raw.items():
        if k == "n":
            continue
        axis = _axis(loc, "sample", k)
        if not isinstance(spec, dict) or len(spec) != 1:
            raise loc.error("sample", k, "expected one of {uniform = [lo, hi]}, "
                            "{integers = [lo, hi]}, {choice = [...]}, got " + repr(spec))
        (kind, vals), = spec.items()
        if kind not in SAMPLE_KINDS:
            raise loc.error("sample", k, f"unknown sampling {kind!r}"
                            + _suggest(kind, SAMPLE_KINDS).removeprefix("unknown key"))
        if not isinstance(vals, list):
            raise loc.error("sample", k, f"{kind} expects an array, got {vals!r}")
        if kind == "choice":
            if not vals:
                raise loc.error("sample", k, "empty choice list")
            axes[k] = SampleAxis(kind, tuple(_value(loc, "sample", k, v) for v in vals))
            continue
        if len(vals) != 2:
            raise loc.error("sample", k, f"{kind} expects [lo, hi], got {vals!r}")
        if kind == "uniform" and axis.kind is not float:
            raise loc.error("sample", k, f"uniform needs a float axis; {k} is "
                            f"{axis.kind.__name__} (use integers or choice)")
        if kind == "integers" and axis.kind is not int:
            raise loc.error("sample", k, f"integers needs an integer axis; {k} is "
                            f"{axis.kind.__name__}")
        lo, hi = (_value(loc, "sample", k, v) for v in vals)
        if (kind == "uniform" and not lo < hi) or (kind == "integers" and not lo <= hi):  # type: ignore[operator]
            raise loc.error("sample", k, f"empty range [{vals[0]!r}, {vals[1]!r}]")
        axes[k] = SampleAxis(kind, (lo, hi))
    if not axes:
        raise loc.error("sample", None,
                        "no axis to sample (add e.g. mu_deg = {uniform = [15, 45]})")
    return n, axes


def _parse_cells(loc: _Locator, raw: Any) -> tuple[dict[str, Value], ...]:
    if not isinstance(raw, list) or not all(isinstance(c, dict) for c in raw):
        raise loc.error(None, "cell", "expected an array of tables [[cell]]")
    if not raw:
        raise loc.error(None, "cell", "empty list of cells")
    cells = []
    for i, c in enumerate(raw):
        if not c:
            raise loc.error("cell", None, "empty cell", i)
        cells.append({k: _value(loc, "cell", k, v, i) for k, v in c.items()})
    for i, c in enumerate(cells):
        if c in cells[:i]:
            raise loc.error("cell", None, f"duplicate of cell #{cells.index(c) + 1}", i)
    return tuple(cells)


def parse_campaign(text: str, file: str = "<string>") -> CampaignSpec:
    """Parse and validate a campaign file's text. Raises :class:`SourceError` (one line)."""
    loc = _Locator(text, file)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(exc))
        msg = re.sub(r"\s*\(at (line \d+, column \d+|end of document)\)", "", str(exc))
        if m:
            line, col = int(m.group(1)), int(m.group(2))
        else:  # "at end of document": point after the last character
            lines = text.splitlines() or [""]
            line, col = len(lines), len(lines[-1]) + 1
            msg += " at end of file"
        raise SourceError(f"TOML syntax error: {msg}", file, line, col) from None
    for k in raw:
        if k not in TABLES:
            raise loc.error(None, k, _suggest(k, TABLES).replace("key", "table"))
    if "campaign" not in raw:
        raise SourceError("missing required table [campaign]", file, 1, 1)
    head = _parse_campaign_table(loc, raw["campaign"])
    fixed_raw = raw.get("fixed", {})
    if not isinstance(fixed_raw, dict):
        raise loc.error(None, "fixed", f"expected a table, got {_type_name(fixed_raw)}")
    fixed = {k: _value(loc, "fixed", k, v) for k, v in fixed_raw.items()}
    grid = _parse_grid(loc, raw["grid"]) if "grid" in raw else {}
    n, sample = _parse_sample(loc, raw["sample"]) if "sample" in raw else (0, {})
    cells = _parse_cells(loc, raw["cell"]) if "cell" in raw else ()
    if not (grid or sample or cells or fixed):
        raise SourceError("no runs: give a [grid], a [sample], [[cell]] tables or [fixed] "
                          "values", file, 1, 1)
    # one source per axis: an axis set in two places would make the run ambiguous
    owner: dict[str, str] = {}
    for table, keys in (("fixed", fixed), ("grid", grid), ("sample", sample)):
        for k in keys:
            if k in owner:
                raise loc.error(table, k, f"also set in [{owner[k]}]; set each axis in one "
                                "place")
            owner[k] = table
    for i, c in enumerate(cells):
        for k in c:
            if k in owner:
                raise loc.error("cell", k, f"also set in [{owner[k]}]; set each axis in one "
                                "place", i)
    return CampaignSpec(
        name=head["name"], runner=head["runner"], seed=head["seed"],
        timeout_s=head["timeout_s"], cpu_limit_s=head["cpu_limit_s"], order=head["order"],
        description=head["description"], fixed=fixed, grid=grid,
        sample=sample, sample_n=n, cells=cells, file=file,
    )


def load_campaign(path: str | Path) -> CampaignSpec:
    """Read and validate the campaign file at ``path`` (TOML, UTF-8)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SourceError("campaign file not found", str(p)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SourceError(f"cannot read campaign file: {exc}", str(p)) from None
    return parse_campaign(text, str(p))


def override(spec: CampaignSpec, assignments: list[str], source: str = "--set") -> CampaignSpec:
    """``spec`` with axes fixed by ``AXIS=VALUE`` assignments (e.g. ``plant=kinematic``): the
    axis is removed from the grid, the sample and the cells and set in ``[fixed]``. VALUE is
    read as a TOML value, or as a bare string if it is not one."""
    fixed = dict(spec.fixed)
    grid = dict(spec.grid)
    sample = dict(spec.sample)
    cells = [dict(c) for c in spec.cells]
    for text in assignments:
        key, sep, raw = text.partition("=")
        key, raw = key.strip(), raw.strip()
        if not sep or not key:
            raise InputError(source, text, "expected AXIS=VALUE")
        if key not in AXES:
            raise InputError(source, text, _suggest(key, list(AXES)))
        try:
            value: Any = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        v, problem = _coerce(AXES[key], value)
        if problem:
            raise InputError(source, text, problem)
        fixed[key] = v  # type: ignore[assignment]
        grid.pop(key, None)
        sample.pop(key, None)
        for c in cells:
            c.pop(key, None)
    kept = tuple(c for i, c in enumerate(cells) if c not in cells[:i])  # cells may merge
    return replace(spec, fixed=fixed, grid=grid, sample=sample,
                   sample_n=spec.sample_n if sample else 0, cells=kept)
