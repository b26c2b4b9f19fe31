"""Campaign reports: a Markdown summary and matplotlib plots from a result database.

``write_report(db, out_dir)`` writes ``out_dir/report.md``, ``out_dir/summary.json`` (the
headline figures, see :func:`summary`) and the PNG plots the report links:

* ``success_map.png`` - success fraction over (mu, b/a), one panel per semi-minor axis ``a``
  (columns) and primitive set (rows);
* ``rotation_per_switch.png`` - net rotation per grasp switch (degrees) of ``ours`` against
  ``paper`` primitives: one point per cell where both switched, and the distribution over
  every run with a switch;
* ``net_rotation.png`` - distributions of the net rotation (degrees) per primitive set.

The summary holds Table II in the paper's format (one line per paper row, comma-separated
values per friction angle) with both primitive sets and the paper's own figures, the success
rate of every cell, and the failure reasons recorded by the runs. A run *succeeds* when it
finished (``status = 'ok'``) and its result says ``works``.
"""

from __future__ import annotations

import json
import math
import re
from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitopt.campaign.store import Store
from gaitopt.campaign.table2 import TABLE2
from gaitopt.errors import InputError

#: parameters that never define a cell (a cell is compared across primitive sets, hands and
#: seeds)
NON_CELL = ("primitives", "seed", "hand")
CELL_AXES = ("mu_deg", "a", "b_over_a")


def _f(x: Any, digits: int = 1) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    if isinstance(x, bool):
        return "Yes" if x else "No"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


def _g(x: float) -> str:
    return f"{x:g}"


def series_of(row: dict[str, Any]) -> str:
    """The column a row is reported in: its primitive set, and its hand when it names one
    other than ``default`` (``ours/designed``): maps of different hands side by side."""
    p = str(row.get("primitives", "-"))
    hand = row.get("hand")
    return p if hand in (None, "default") else f"{p}/{hand}"


def succeeded(row: dict[str, Any]) -> bool:
    """True when the run finished and its gait worked."""
    return row["status"] == "ok" and bool(row["works"])


@dataclass
class ReportData:
    """Rows of a database grouped for the report: ``params`` the parameter names present,
    ``varying`` those taking more than one value, ``primitives`` the primitive sets seen."""

    rows: list[dict[str, Any]]
    params: list[str]
    varying: list[str]
    constant: dict[str, Any]
    primitives: list[str]
    cells: dict[tuple[Any, ...], dict[str, list[dict[str, Any]]]] = field(default_factory=dict)
    cell_axes: list[str] = field(default_factory=list)


def group(rows: Sequence[dict[str, Any]], params: Sequence[str]) -> ReportData:
    """Group ``rows`` into cells: the values of the varying ``params`` other than primitives
    and seed; within a cell, rows by primitive set."""
    values: dict[str, set[str]] = {p: {repr(r.get(p)) for r in rows} for p in params}
    varying = [p for p in params if len(values[p]) > 1]
    constant = {p: rows[0].get(p) for p in params if p not in varying} if rows else {}
    prims = sorted({series_of(r) for r in rows},
                   key=lambda s: (s.split("/")[0] != "ours", s))
    axes = [p for p in CELL_AXES if p in varying]
    axes += [p for p in varying if p not in NON_CELL and p not in axes]
    data = ReportData(list(rows), list(params), varying, constant, prims, cell_axes=axes)
    for r in rows:
        cell = tuple(r.get(p) for p in axes)
        data.cells.setdefault(cell, defaultdict(list))[series_of(r)].append(r)
    return data


def _rate(rows: Sequence[dict[str, Any]]) -> tuple[int, int]:
    return sum(succeeded(r) for r in rows), len(rows)


# ----------------------------------------------------------------------------- Markdown


def _table2_section(rows: Sequence[dict[str, Any]], prims: Sequence[str]) -> list[str]:
    """Table II in the paper's format, per plant, if the rows cover any of its cells."""

    def near(r: dict[str, Any], mu: float, a: float, ba: float) -> bool:
        try:
            return (math.isclose(float(r["mu_deg"]), mu, abs_tol=1e-9)
                    and math.isclose(float(r["a"]), a, abs_tol=1e-9)
                    and math.isclose(float(r["b_over_a"]), ba, abs_tol=1e-9))
        except (KeyError, TypeError, ValueError):
            return False

    out: list[str] = []
    plants = sorted({str(r.get("plant", "-")) for r in rows})
    for plant in plants:
        prow = [r for r in rows if str(r.get("plant", "-")) == plant]
        lines = []
        for pr in TABLE2:
            cols: dict[str, list[str]] = defaultdict(list)
            hit = False
            for mu, dphi, dt, works in zip(pr.mu_deg, pr.dphi_deg, pr.dt_s, pr.works,
                                           strict=True):
                for p in prims:
                    match = [r for r in prow if near(r, mu, pr.a, pr.b_over_a)
                             and series_of(r) == p]
                    r = match[0] if match else None
                    hit = hit or r is not None
                    ok = r is not None and succeeded(r)
                    cols[f"dphi_{p}"].append(_f(r["net_rotation_deg"]) if r else "-")
                    cols[f"dt_{p}"].append(_f(r["sim_seconds"]) if ok and r else "n/a")
                    cols[f"works_{p}"].append(("Yes" if ok else "No") if r else "-")
                cols["paper_dphi"].append(_f(dphi, 2).rstrip("0").rstrip("."))
                cols["paper_works"].append("Yes" if works else "No")
                cols["paper_dt"].append(_f(dt))
            if not hit:
                continue
            cells = [", ".join(_g(m) for m in pr.mu_deg), _g(pr.a), f"{_g(pr.b_over_a)}a"]
            for p in prims:
                cells += [", ".join(cols[f"dphi_{p}"]), ", ".join(cols[f"dt_{p}"]),
                          ", ".join(cols[f"works_{p}"])]
            cells += [", ".join(cols["paper_dphi"]), ", ".join(cols["paper_dt"]),
                      ", ".join(cols["paper_works"])]
            lines.append("| " + " | ".join(cells) + " |")
        if not lines:
            continue
        head = ["mu (deg)", "a (m)", "b (m)"]
        for p in prims:
            head += [f"Δφ (deg) {p}", f"Δt (s) {p}", f"Works? {p}"]
        head += ["Δφ (deg) 2012", "Δt (s) 2012", "Works? 2012"]
        out += [f"### Table II, plant `{plant}`", "",
                "Net rotation Δφ, simulated time Δt (only for successful runs, as in the "
                "paper) and success, per friction angle; the last three columns are the "
                "paper's own figures.", "",
                "| " + " | ".join(head) + " |", "|" + "---|" * len(head), *lines, ""]
    return out


def _cell_section(data: ReportData) -> list[str]:
    if not data.cells:
        return []
    head = [*(data.cell_axes or ["cell"])] + [f"{p} success" for p in data.primitives]
    out = ["## Success rate by cell", "",
           "A run succeeds when it finished and its gait worked; k/n over the runs of a cell "
           "(seeds).", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for cell, by_p in sorted(data.cells.items(), key=lambda kv: _sort_key(kv[0])):
        vals = [_g(v) if isinstance(v, float) else str(v) for v in cell] or ["all runs"]
        for p in data.primitives:
            k, n = _rate(by_p.get(p, []))
            vals.append(f"{k}/{n}" if n else "-")
        out.append("| " + " | ".join(vals) + " |")
    return [*out, ""]


def _sort_key(cell: tuple[Any, ...]) -> tuple[tuple[int, float, str], ...]:
    return tuple((0, float(v), "") if isinstance(v, int | float) else (1, 0.0, str(v))
                 for v in cell)


def friction_thresholds(
    rows: Sequence[dict[str, Any]],
) -> dict[tuple[float, float], dict[str, Any]]:
    """Per (a, b/a) and primitive set, the smallest friction angle (degrees) from which every
    tried angle up to the largest succeeds (``None``: not even the largest does); all runs of
    an angle must succeed. ``{(a, b_over_a): {prims: mu_deg | None}}``."""
    by: dict[tuple[float, float], dict[str, dict[float, list[bool]]]] = {}
    for r in rows:
        try:
            key = (float(r["a"]), float(r["b_over_a"]))
            mu = float(r["mu_deg"])
        except (KeyError, TypeError, ValueError):
            continue
        p = series_of(r)
        by.setdefault(key, {}).setdefault(p, {}).setdefault(mu, []).append(succeeded(r))
    out: dict[tuple[float, float], dict[str, Any]] = {}
    for key, per_p in by.items():
        out[key] = {}
        for p, per_mu in per_p.items():
            best = None
            for mu in sorted(per_mu, reverse=True):
                if not all(per_mu[mu]):
                    break
                best = mu
            out[key][p] = best
    return out


def _threshold_section(data: ReportData) -> list[str]:
    mus = {r.get("mu_deg") for r in data.rows}
    if len(mus) < 2 or not {"a", "b_over_a"} <= set(data.params):
        return []
    per_pair: dict[tuple[Any, Any], set[Any]] = defaultdict(set)
    for r in data.rows:
        per_pair[(r.get("a"), r.get("b_over_a"))].add(r.get("mu_deg"))
    if max(len(v) for v in per_pair.values()) < 2:  # a random sample: one angle per object
        return []
    th = friction_thresholds(data.rows)
    head = ["a (m)", "b/a"] + [f"{p}: works from mu (deg)" for p in data.primitives]
    out = ["## Friction needed", "",
           "Smallest friction angle from which every larger angle tried also succeeds "
           "('never': not even the largest).", "",
           "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (a, ba) in sorted(th):
        vals = [_g(a), _g(ba)]
        for p in data.primitives:
            mu = th[(a, ba)].get(p, "-")
            vals.append("never" if mu is None else (_g(mu) if isinstance(mu, float) else mu))
        out.append("| " + " | ".join(vals) + " |")
    return [*out, ""]


def failure_reason(row: dict[str, Any]) -> str:
    """Why a run did not succeed, from what the run recorded (most specific first): the
    runner's failure (crash, timeout, an error raised before the loop started, e.g. no
    reachable grasp for this object), the CPU budget running out, an error in the loop, a drop
    (with the plant's drop reason), an assumption violation (its clause), a primitive failure
    (primitive and failure kind), or the executor's stop reason."""
    if row.get("cpu_limit_hit"):
        lim = row.get("cpu_limit_s")
        rot = row.get("net_rotation_deg")
        at = f" at {rot:.0f} deg" if isinstance(rot, int | float) else ""
        return (f"CPU limit ({lim:g} s) reached{at}" if isinstance(lim, int | float)
                else f"CPU limit reached{at}")
    if row["status"] != "ok":
        return f"run failed: {row['reason']}"
    if row.get("error"):
        return f"error: {row['error']}"
    if row.get("dropped"):
        why = row.get("drop_reason")
        return f"object dropped ({why})" if why else "object dropped"
    viol = row.get("assumption_violations")
    if viol:
        first = viol[0] if isinstance(viol, list) else viol
        label = first.get("clause", first) if isinstance(first, dict) else first
        return f"assumption violation {label}"
    stop = row.get("stop_reason")
    if stop:
        fails = row.get("primitive_failures")
        if isinstance(fails, list) and fails and isinstance(fails[0], dict):
            f0 = fails[0]
            kind = f0.get("kind")
            if not kind:  # "lift finger 1: collides: ..." -> "collides"
                parts = [p.strip() for p in str(f0.get("detail", "")).split(":")]
                kind = next((p for p in parts if p and " " not in p), None)
            what = f0.get("primitive", "?") + (f": {kind}" if kind else "")
            return f"stopped: {stop} ({what})"
        return f"stopped: {stop}"
    return "gait did not work (no drop, no violation recorded)"


_reason = failure_reason  # the name the first version of this module used

_NUMBER = re.compile(r"(?<![\w.])-?\d+(\.\d+)?(e-?\d+)?")
#: "InputError: SOURCE: PARAM=VALUE: PROBLEM" as gaitopt.errors.InputError formats itself
#: (the source is anything up to ": " without ":" or "=": "run config", "FingerMove(ours)")
_INPUT_ERROR = re.compile(r"InputError: (?:([^:=]+?): )?\w+=.*?: (.*)")


def reason_label(row: dict[str, Any]) -> str:
    """:func:`failure_reason` shortened for counting: numbers replaced by ``#`` (a drift of
    19.47 mm and one of 7.30 mm are the same reason), and an error raised before the loop
    started (``InputError`` of the setup: the hand cannot reach or grasp this object) named
    ``setup (FUNCTION): PROBLEM``, the problem up to its first colon."""
    text = failure_reason(row)
    if row["status"] != "ok" and row.get("reason") and not row.get("cpu_limit_hit"):
        m = _INPUT_ERROR.search(str(row["reason"]))
        if m:
            where, problem = m.group(1), m.group(2)
            text = f"setup ({where or 'run config'}): {problem.split(': ')[0]}"
    if row.get("cpu_limit_hit"):
        text = text.split(" at ")[0]  # the rotation reached is a figure, not a reason
    return _NUMBER.sub("#", text)


def _bands(values: Sequence[float], n: int = 3) -> list[tuple[float, float]]:
    """Split the sorted distinct ``values`` into at most ``n`` consecutive groups of (nearly)
    equal size; returns each group's (min, max)."""
    vals = sorted(set(values))
    n = max(1, min(n, len(vals)))
    cuts = [round(i * len(vals) / n) for i in range(n + 1)]
    return [(vals[cuts[i]], vals[cuts[i + 1] - 1]) for i in range(n)]


def _band_of(v: float, bands: Sequence[tuple[float, float]]) -> int:
    return next(i for i, (lo, hi) in enumerate(bands) if lo <= v <= hi)


@dataclass
class FailureRegion:
    """Where one primitive set fails, by friction band (rows) and elongation band (columns):
    ``mu_bands``/``ba_bands`` are (min, max) of the grid values in each band (degrees; ratio);
    ``cells[(i, j)]`` is ``(failed, runs, Counter of reason labels)`` over the runs with mu in
    band i and b/a in band j (all values of ``a``)."""

    prims: str
    mu_bands: list[tuple[float, float]]
    ba_bands: list[tuple[float, float]]
    cells: dict[tuple[int, int], tuple[int, int, Counter[str]]]


def failure_region(rows: Sequence[dict[str, Any]], prims: str = "ours",
                   n_bands: int = 3) -> FailureRegion | None:
    """Failures of the ``prims`` runs in ``n_bands`` x ``n_bands`` bands of (mu, b/a); None when
    the rows have no numeric ``mu_deg`` and ``b_over_a``."""
    rs = [r for r in rows if series_of(r) == prims
          and isinstance(r.get("mu_deg"), int | float)
          and isinstance(r.get("b_over_a"), int | float)]
    if not rs:
        return None
    mu_b = _bands([float(r["mu_deg"]) for r in rs], n_bands)
    ba_b = _bands([float(r["b_over_a"]) for r in rs], n_bands)
    cells: dict[tuple[int, int], tuple[int, int, Counter[str]]] = {}
    for r in rs:
        ij = (_band_of(float(r["mu_deg"]), mu_b), _band_of(float(r["b_over_a"]), ba_b))
        failed, n, why = cells.get(ij, (0, 0, Counter()))
        if not succeeded(r):
            failed += 1
            why[reason_label(r)] += 1
        cells[ij] = (failed, n + 1, why)
    return FailureRegion(prims, mu_b, ba_b, cells)


def _range(lo: float, hi: float, unit: str = "") -> str:
    return f"{lo:.3g}{unit}" if lo == hi else f"{lo:.3g}-{hi:.3g}{unit}"


def _region_section(data: ReportData) -> list[str]:
    out: list[str] = []
    for p in data.primitives:
        reg = failure_region(data.rows, p)
        if reg is None:
            continue
        head = ["mu (deg) \\ b/a"] + [_range(lo, hi) for lo, hi in reg.ba_bands]
        out += [f"## Where `{p}` fails", "",
                "Failed runs / runs in each band of friction angle (rows) and elongation "
                "(columns), all semi-minor axes together, with the most frequent reason the "
                "runs recorded (count).", "",
                "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for i, (lo, hi) in enumerate(reg.mu_bands):
            vals = [_range(lo, hi)]
            for j in range(len(reg.ba_bands)):
                failed, n, why = reg.cells.get((i, j), (0, 0, Counter()))
                if not n:
                    vals.append("-")
                    continue
                top = why.most_common(1)
                vals.append(f"{failed}/{n}" + (f": {top[0][0]} ({top[0][1]})" if top else ""))
            out.append("| " + " | ".join(vals) + " |")
        out.append("")
    return out


def _failure_section(data: ReportData) -> list[str]:
    out = ["## Why runs fail", ""]
    for p in data.primitives:
        bad = [r for r in data.rows if series_of(r) == p and not succeeded(r)]
        k, n = _rate([r for r in data.rows if series_of(r) == p])
        out.append(f"- `{p}`: {n - k} of {n} runs do not succeed")
        if not bad:
            continue
        for axis in CELL_AXES:
            vals = [float(r[axis]) for r in bad if isinstance(r.get(axis), int | float)]
            if vals:
                out.append(f"  - {axis} of failing runs: {_g(min(vals))} .. {_g(max(vals))}")
        reasons = Counter(reason_label(r) for r in bad)
        for reason, c in reasons.most_common(8):
            out.append(f"  - {c} x {reason}")
        rest = reasons.most_common()[8:]
        if rest:
            out.append(f"  - ... {len(rest)} more reasons, {sum(c for _, c in rest)} runs")
    return [*out, ""]


def headline(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, float | int]]:
    """Success fraction per primitive set: ``{prims: {"runs", "succeeded", "fraction"}}``."""
    out: dict[str, dict[str, float | int]] = {}
    by: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        by[series_of(r)].append(r)
    for p, rs in sorted(by.items()):
        k, n = _rate(rs)
        out[p] = {"runs": n, "succeeded": k, "fraction": k / n if n else float("nan")}
    return out


def _median(v: Sequence[float]) -> float:
    s = sorted(v)
    m = len(s) // 2
    return s[m] if len(s) % 2 else 0.5 * (s[m - 1] + s[m])


def _headline_section(data: ReportData) -> list[str]:
    rows = data.rows
    md = ["## Headline", "", "| primitives | runs | succeeded | fraction | median net rotation "
          "(deg) | median rotation per grasp switch (deg) |", "|---|---|---|---|---|---|"]
    for p, h in headline(rows).items():
        rot = [float(r["net_rotation_deg"]) for r in rows if series_of(r) == p
               and isinstance(r.get("net_rotation_deg"), int | float)]
        per = _switch_rotations(rows, p)
        md.append(f"| {p} | {h['runs']} | {h['succeeded']} | {h['fraction']:.3f} | "
                  f"{_f(_median(rot)) if rot else 'n/a'} | "
                  f"{_f(_median(per)) if per else 'n/a'} |")
    md.append("")
    if {"ours", "paper"} <= set(data.primitives):
        both = only_o = only_p = neither = 0
        for by_p in data.cells.values():
            o, q = by_p.get("ours", []), by_p.get("paper", [])
            if not o or not q:
                continue
            so, sp = all(map(succeeded, o)), all(map(succeeded, q))
            both += so and sp
            only_o += so and not sp
            only_p += sp and not so
            neither += not so and not sp
        md += [f"Cells run with both primitive sets: {both + only_o + only_p + neither}; both "
               f"succeed in {both}, only `ours` in {only_o}, only `paper` in {only_p}, neither "
               f"in {neither} (a cell succeeds when all its runs do).", ""]
    return md


def summary(data: ReportData) -> dict[str, Any]:
    """The report's headline figures as JSON-ready data (written as ``summary.json``):
    ``headline`` (:func:`headline`), ``reasons`` (per primitive set, reason label -> count of
    failed runs) and ``regions`` (per primitive set, the :func:`failure_region` bands:
    ``mu_deg`` and ``b_over_a`` ranges, ``failed``, ``runs`` and ``reasons`` per band)."""
    out: dict[str, Any] = {"headline": headline(data.rows), "reasons": {}, "regions": {}}
    for p in data.primitives:
        bad = [r for r in data.rows if series_of(r) == p and not succeeded(r)]
        out["reasons"][p] = dict(Counter(reason_label(r) for r in bad).most_common())
        reg = failure_region(data.rows, p)
        if reg is None:
            continue
        out["regions"][p] = [
            {"mu_deg": list(reg.mu_bands[i]), "b_over_a": list(reg.ba_bands[j]),
             "failed": failed, "runs": n, "reasons": dict(why.most_common())}
            for (i, j), (failed, n, why) in sorted(reg.cells.items())]
    return out


def _cost_section(rows: Sequence[dict[str, Any]]) -> list[str]:
    """CPU seconds per run by outcome (measured by the workers; machine-dependent)."""
    groups: dict[str, list[float]] = defaultdict(list)
    for r in rows:
        cpu = r.get("cpu_s")
        if not isinstance(cpu, int | float):
            continue
        if succeeded(r):
            g = "succeeded"
        elif r.get("cpu_limit_hit"):  # before the status: such runs are stored as failed
            g = "stopped by the CPU limit"
        elif r["status"] != "ok":
            g = "run failed (setup error, crash, timeout)"
        else:
            g = "gait failed"
        groups[g].append(float(cpu))
    if not groups:
        return []
    out = ["## Cost", "", "CPU seconds per run measured by the workers (this machine).", "",
           "| outcome | runs | median | max | total |", "|---|---|---|---|---|"]
    for g, v in sorted(groups.items()):
        out.append(f"| {g} | {len(v)} | {_median(v):.2f} | {max(v):.2f} | {sum(v):.0f} |")
    return [*out, ""]


# ----------------------------------------------------------------------------- plots


@dataclass
class _MapAxis:
    """One axis of the success map: each grid value its own column (a grid need not be
    uniform), or, past ``max_values`` distinct values (a random sample), equal-width bins
    labelled by their centres."""

    labels: list[str]
    edges: list[float] | None
    values: list[float]

    @classmethod
    def of(cls, values: Sequence[float], max_values: int, bins: int) -> _MapAxis:
        vals = sorted(set(values))
        if len(vals) <= max_values:
            return cls([f"{v:g}" for v in vals], None, vals)
        lo, hi = vals[0], vals[-1]
        edges = [lo + (hi - lo) * i / bins for i in range(bins + 1)]
        return cls([f"{0.5 * (edges[i] + edges[i + 1]):.3g}" for i in range(bins)], edges,
                    vals)

    def index(self, v: float) -> int:
        if self.edges is None:
            return self.values.index(v)
        return min(sum(v >= e for e in self.edges[1:-1]), len(self.labels) - 1)

    def title(self, i: int) -> str:
        if self.edges is None:
            return self.labels[i]
        return f"{self.edges[i]:.3g}-{self.edges[i + 1]:.3g}"


def _plot_success_map(data: ReportData, path: Path) -> bool:
    import matplotlib.pyplot as plt
    import numpy as np

    rows = [r for r in data.rows if all(isinstance(r.get(k), int | float) for k in CELL_AXES)]
    if not rows:
        return False
    ax_a = _MapAxis.of([float(r["a"]) for r in rows], 6, 3)
    ax_mu = _MapAxis.of([float(r["mu_deg"]) for r in rows], 15, 6)
    ax_ba = _MapAxis.of([float(r["b_over_a"]) for r in rows], 15, 5)
    mus, bas = ax_mu.labels, ax_ba.labels
    prims = data.primitives
    n_a = len(ax_a.labels)
    fig, axes = plt.subplots(len(prims), n_a, squeeze=False, layout="constrained",
                             figsize=(2.6 * n_a + 1.2, 2.4 * len(prims) + 0.8))
    im = None
    xt = _ticks(mus)
    yt = _ticks(bas)
    for i, p in enumerate(prims):
        for j in range(n_a):
            ax = axes[i][j]
            k = np.zeros((len(bas), len(mus)))
            n = np.zeros_like(k)
            for r in rows:
                if series_of(r) != p or ax_a.index(float(r["a"])) != j:
                    continue
                y, x = ax_ba.index(float(r["b_over_a"])), ax_mu.index(float(r["mu_deg"]))
                n[y, x] += 1
                k[y, x] += succeeded(r)
            frac = np.where(n > 0, k / np.maximum(n, 1), np.nan)
            cmap = plt.get_cmap("RdYlGn").with_extremes(bad="0.8")
            im = ax.imshow(frac, origin="lower", aspect="auto", vmin=0, vmax=1, cmap=cmap,
                           interpolation="nearest")
            ax.set_xticks(xt, [mus[t] for t in xt], fontsize=7)
            ax.set_yticks(yt, [bas[t] for t in yt], fontsize=7)
            ax.set_title(f"{p}, a = {ax_a.title(j)} m", fontsize=9)
            if i == len(prims) - 1:
                ax.set_xlabel("mu (deg)")
            if j == 0:
                ax.set_ylabel("b/a")
    if im is not None:
        fig.colorbar(im, ax=axes, shrink=0.8, label="success fraction")
    fig.suptitle("Success over (mu, b/a); grey: no run")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _ticks(values: Sequence[object], most: int = 7) -> list[int]:
    step = max(1, math.ceil(len(values) / most))
    return list(range(0, len(values), step))


def _per_switch(r: dict[str, Any]) -> float | None:
    rot, sw = r.get("net_rotation_deg"), r.get("grasp_switches")
    if not isinstance(rot, int | float) or not isinstance(sw, int | float) or sw <= 0:
        return None
    return float(rot) / float(sw)


def square_limits(xs: Sequence[float], ys: Sequence[float],
                  pad: float = 0.05) -> tuple[float, float]:
    """Common axis limits (lo, hi) holding every point of ``xs`` and ``ys`` and the origin,
    padded by ``pad`` of the span. A dropped object can turn backwards, so a rotation per
    switch can be negative (the pybullet map's only point was at x = -3 deg, left outside
    the old ``[0, max]`` axes: an empty plot)."""
    lo = min(0.0, *xs, *ys)
    hi = max(0.0, *xs, *ys)
    span = hi - lo if hi > lo else 1.0
    return lo - pad * span * (lo < 0), hi + pad * span


def _switch_rotations(rows: Sequence[dict[str, Any]], prims: str) -> list[float]:
    """Net rotation per grasp switch (deg) of every run of primitive set ``prims`` with at
    least one switch (the headline's median and the plot's distribution)."""
    return [x for r in rows if series_of(r) == prims
            for x in [_per_switch(r)] if x is not None]


def _plot_rotation_per_switch(data: ReportData, path: Path) -> bool:
    import matplotlib.pyplot as plt

    if not {"ours", "paper"} <= set(data.primitives):
        return False
    xs, ys, colors = [], [], []
    for by_p in data.cells.values():
        for ro, rp in zip(by_p.get("ours", []), by_p.get("paper", []), strict=False):
            o, p = _per_switch(ro), _per_switch(rp)
            if o is not None and p is not None:
                xs.append(p)
                ys.append(o)
                colors.append(float(ro.get("mu_deg", 0) or 0))
    # every run with a switch, per set: the paper's primitives rarely reach a second grasp,
    # so the per-cell pairs can be few
    dist = {p: _switch_rotations(data.rows, p) for p in ("ours", "paper")}
    if not xs and not any(dist.values()):
        return False
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 4.4))
    if xs:
        sc = ax.scatter(xs, ys, c=colors, cmap="viridis", s=22)
        lo, hi = square_limits(xs, ys)
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="equal")
        ax.set_xlim(lo, hi)
        ax.set_ylim(lo, hi)
        ax.legend(loc="lower right")
        fig.colorbar(sc, ax=ax, label="mu (deg)")
    else:
        ax.text(0.5, 0.5, "no cell where both sets switched", ha="center", va="center",
                transform=ax.transAxes)
    ax.set_xlabel("paper primitives: rotation per grasp switch (deg)")
    ax.set_ylabel("our primitives: rotation per grasp switch (deg)")
    n = len(xs)
    ax.set_title(f"Per cell: {n} run pair{'s' if n != 1 else ''} where both sets switched",
                 fontsize=10)
    pooled = [x for v in dist.values() for x in v]
    lo2, hi2 = (min(pooled), max(pooled)) if pooled else (0.0, 1.0)
    for name, v in dist.items():
        if v:
            ax2.hist(v, bins=20, range=(lo2, hi2 if hi2 > lo2 else lo2 + 1), alpha=0.55,
                     label=f"{name} ({len(v)} runs, median {_median(v):.1f} deg)")
    ax2.set_xlabel("net rotation per grasp switch (deg)")
    ax2.set_ylabel("runs with at least one switch")
    ax2.legend()
    ax2.set_title("All runs with a switch", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _plot_net_rotation(data: ReportData, path: Path) -> bool:
    import matplotlib.pyplot as plt

    series = {p: [float(r["net_rotation_deg"]) for r in data.rows
                  if series_of(r) == p
                  and isinstance(r.get("net_rotation_deg"), int | float)]
              for p in data.primitives}
    series = {p: v for p, v in series.items() if v}
    if not series:
        return False
    fig, ax = plt.subplots(figsize=(6, 4))
    lo = min(min(v) for v in series.values())
    hi = max(max(v) for v in series.values())
    bins = 20 if hi > lo else 1
    for p, v in series.items():
        ax.hist(v, bins=bins, range=(lo, hi if hi > lo else lo + 1), alpha=0.55,
                label=f"{p} (n={len(v)}, median {sorted(v)[len(v) // 2]:.0f} deg)")
    ax.set_xlabel("net rotation Δφ (deg)")
    ax.set_ylabel("runs")
    ax.legend()
    ax.set_title("Net rotation per run")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


# ----------------------------------------------------------------------------- entry point


def write_report(db: str | Path, out_dir: str | Path, campaign: str | None = None,
                 plots: bool = True) -> Path:
    """Write ``report.md`` and (if ``plots``) its PNG plots for the runs in ``db`` (optionally
    one ``campaign``) into ``out_dir`` (created). Returns the path of ``report.md``."""
    import matplotlib

    matplotlib.use("Agg")
    with Store(db, create=False) as store:
        rows = store.rows(volatile=True)
        camps = store.campaigns()
    if campaign is not None:
        names = {c["name"] for c in camps}
        if campaign not in names:
            raise InputError("--campaign", campaign,
                             f"not in {db}; stored: {', '.join(sorted(names)) or 'none'}")
        rows = [r for r in rows if r["campaign"] == campaign]
    if not rows:
        raise InputError("DB", str(db), "holds no runs")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    params: list[str] = []
    for c in camps:
        if campaign is None or c["name"] == campaign:
            spec = c["spec"]
            for k in ["seed", *spec.get("fixed", {}), *spec.get("sample", {}),
                      *(k for cell in spec.get("cells", []) for k in cell),
                      *spec.get("grid", {})]:
                if k not in params:
                    params.append(k)
    data = group(rows, params)
    present = {r["campaign"] for r in rows}
    md = [f"# Campaign report: {', '.join(sorted(present))}", "",
          f"Database `{db}`: {len(rows)} runs, {sum(map(succeeded, rows))} of them worked "
          "(goal reached, nothing dropped, no assumption broken), "
          f"{sum(r['status'] != 'ok' for r in rows)} failed to finish."]
    for c in camps:
        if c["name"] in present:
            n_c = sum(r["campaign"] == c["name"] for r in rows)
            spec = c["spec"]
            limits = [f"{k} = {spec[k]:g} s" for k in ("cpu_limit_s", "timeout_s")
                      if isinstance(spec.get(k), int | float)]
            note = "" if n_c >= c["n_runs"] else " (INCOMPLETE: rerun the campaign to finish)"
            md.append(f"Campaign `{c['name']}`: {n_c} of {c['n_runs']} runs stored{note}"
                      + (f"; per-run limits {', '.join(limits)}" if limits else "") + ".")
    if data.constant:
        md.append("Fixed for all runs: " + ", ".join(f"{k} = {v}" for k, v in
                                                    data.constant.items()) + ".")
    md += ["", *_headline_section(data)]
    md += _region_section(data)
    t2 = _table2_section(rows, data.primitives)
    if t2:
        md += ["## Table II", "", *t2]
    md += _threshold_section(data)
    md += _failure_section(data)
    md += _cell_section(data)
    md += _cost_section(rows)
    figures = [("success_map.png", "Success over (mu, b/a) for each a", _plot_success_map),
             ("rotation_per_switch.png", "Rotation per grasp switch, ours against paper",
              _plot_rotation_per_switch),
             ("net_rotation.png", "Net rotation distributions", _plot_net_rotation)]
    made = [(f, t) for f, t, fn in figures if plots and fn(data, out / f)]
    if made:
        md += ["## Plots", ""] + [f"![{t}]({f})" for f, t in made] + [""]
    skipped = [t for f, t, _ in figures if plots and (f, t) not in made]
    if skipped:
        md += ["Not drawn (no data for them in these runs): " + "; ".join(skipped) + ".", ""]
    (out / "summary.json").write_text(json.dumps(summary(data), indent=1, sort_keys=True),
                                      encoding="utf-8")
    path = out / "report.md"
    path.write_text("\n".join(md), encoding="utf-8")
    return path
