"""Grasp Select solve time on closed-loop states, fast path against the reference path.

Records every Grasp Select call of kinematic closed-loop runs of Table II cells (the default
primitive set, so ``ours_viable`` with the executor's friction-margin cascade), then times, per
recorded call, the viable selector (the recorded instance: same kernel, same options) and the
myopic convex selector ``ours`` (a fresh one for the same hand, object and friction angle) with
``gaitopt.primitives.grasp_select.FAST`` on and off, interleaved in the same process. CPU time
(``time.process_time``, the machine is shared), the minimum of ``--repeat`` runs per call.
The reference path is ``FAST = False`` with ``gaitopt.primitives.limits.BATCH = 0``: cvxpy's
own DPP re-solve, every rotation computed where it is used, the plain chunked limit march.

It also checks that both paths give the same outcome on every call (chosen contact ``u`` to
1e-9 rad, elbow, stay/aux/release, predicted rotation, alternatives, info, or the same failure)
and, for the A5-contract path, on every call again with ``min_rotation = 12 deg``.

    python sims/bench_grasp_select.py                 # rows 1, 2.1, 5.2
    python sims/bench_grasp_select.py --cells 1 5.2 --repeat 5 --json out.json

Figures are ms of CPU per call; "choice" rows are the calls that return a grasp (the solve
time the issue's target is about), "all" includes the quick failures of the cascade.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

import numpy as np

from gaitopt.campaign.table2 import TABLE2
from gaitopt.primitives import grasp_select as gs
from gaitopt.primitives import limits
from gaitopt.primitives.grasp_select import OursGraspSelect
from gaitopt.primitives.state import GraspChoice, GraspFailure
from gaitopt.primitives.viable import ViableGraspSelect

#: timing-free info keys
_TIMING = {"solve_ms", "compile_ms", "total_ms", "kernel_build_s"}


def cell(name: str) -> tuple[float, float, float]:
    """Table II cell ``"row.k"`` (1-based row, k-th friction angle; ``"row"`` = first):
    ``(mu_deg, a, b_over_a)``."""
    row, _, k = name.partition(".")
    r = TABLE2[int(row) - 1]
    return r.mu_deg[int(k or 1) - 1], r.a, r.b_over_a


def record(cells: list[str], rotation_deg: float) -> list[dict[str, Any]]:
    """Every ``ViableGraspSelect.select`` call of kinematic runs of ``cells``, with the
    selector instance that was called."""
    from gaitopt.sim.api import RunConfig, run

    calls: list[dict[str, Any]] = []
    orig = ViableGraspSelect.select

    def spy(self: ViableGraspSelect, state: Any, stay: int, aux: int, direction: int,
            min_rotation: float | None = None, mode: str = "auto") -> Any:
        calls.append({"cell": cur, "sel": self, "args": (state, stay, aux, direction),
                      "min_rotation": min_rotation, "mode": mode})
        return orig(self, state, stay, aux, direction, min_rotation, mode)

    ViableGraspSelect.select = spy  # type: ignore[method-assign]
    try:
        for cur in cells:
            mu, a, ba = cell(cur)
            t0 = time.process_time()
            rec = run(RunConfig(a=a, b=ba * a, mu_deg=mu, plant="kinematic",
                                rotation_deg=rotation_deg))
            print(f"cell {cur} (mu {mu}, a {a}, b/a {ba}): {rec.stop_reason}; "
                  f"{sum(c['cell'] == cur for c in calls)} Grasp Select calls, "
                  f"{time.process_time() - t0:.1f} s CPU", file=sys.stderr)
    finally:
        ViableGraspSelect.select = orig  # type: ignore[method-assign]
    return calls


def outcome(got: GraspChoice | GraspFailure) -> tuple[Any, ...]:
    """What must not change: the choice (without timings) or the failure."""
    if isinstance(got, GraspChoice):
        info = {k: v for k, v in got.info.items() if k not in _TIMING}
        return ("choice", got.aux, got.stay, got.release, got.u, got.elbow,
                got.predicted_rotation, tuple(got.alternatives), info,
                tuple(np.asarray(got.point).tolist()), tuple(np.asarray(got.theta_target).tolist()))
    return ("fail", got.reason, got.detail)


def same(x: Any, y: Any, tol: float = 1e-9) -> bool:
    """Equal, floats to ``tol`` (inf/nan by identity)."""
    if isinstance(x, float | np.floating) or isinstance(y, float | np.floating):
        if x == y or (math.isnan(x) and math.isnan(y)):
            return True
        return bool(abs(float(x) - float(y)) <= tol)
    if isinstance(x, tuple | list):
        return (type(x) is type(y) and len(x) == len(y)
                and all(same(a, b, tol) for a, b in zip(x, y, strict=True)))
    if isinstance(x, dict):
        return x.keys() == y.keys() and all(same(x[k], y[k], tol) for k in x)
    return bool(x == y)


_BATCH = limits.BATCH


def set_fast(on: bool) -> None:
    """The fast path (the modules' defaults) or the reference path."""
    gs.FAST = on
    limits.BATCH = _BATCH if on else 0


def timed(fn: Any, repeat: int) -> tuple[float, Any]:
    best, got = math.inf, None
    for _ in range(repeat):
        t0 = time.process_time()
        got = fn()
        best = min(best, time.process_time() - t0)
    return best * 1e3, got


def stats(ms: list[float]) -> dict[str, float]:
    a = np.asarray(ms)
    return {"n": int(a.size), "median": float(np.median(a)) if a.size else math.nan,
            "p95": float(np.percentile(a, 95)) if a.size else math.nan}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cells", nargs="+", default=["1", "2.1", "5.2"],
                    help="Table II cells row[.k] (default: 1 2.1 5.2)")
    ap.add_argument("--rotation-deg", type=float, default=360.0)
    ap.add_argument("--repeat", type=int, default=3, help="runs per call (min is kept)")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args(argv)
    fast0, batch0 = gs.FAST, limits.BATCH
    calls = record(args.cells, args.rotation_deg)
    myopic: dict[int, OursGraspSelect] = {}
    for c in calls:
        sel = c["sel"]
        if id(sel) not in myopic:
            myopic[id(sel)] = OursGraspSelect(sel.hand, sel.shape, sel.mu_deg)
        c["myopic"] = myopic[id(sel)]
    ms: dict[tuple[str, str, bool], list[float]] = {}
    diffs = compared = 0
    try:
        for c in calls:
            st, stay, aux, d = c["args"]
            runs = {
                "ours_viable": lambda mr, c=c, st=st, stay=stay, aux=aux, d=d: c["sel"].select(
                    st, stay, aux, d, mr, c["mode"]),
                "ours": lambda mr, c=c, st=st, stay=stay, aux=aux, d=d: c["myopic"].select(
                    st, stay, aux, d, mr),
            }
            for name, fn in runs.items():
                res: dict[Any, Any] = {}
                for fast in (False, True):
                    set_fast(fast)
                    t, got = timed(lambda fn=fn, mr=c["min_rotation"]: fn(mr), args.repeat)
                    res[fast] = got
                    kind = "choice" if isinstance(got, GraspChoice) else "fail"
                    ms.setdefault((name, kind, fast), []).append(t)
                    ms.setdefault((name, "all", fast), []).append(t)
                    # the A5-contract path: outcome only
                    res[(fast, "a5")] = fn(math.radians(12.0))
                for key in ((False, True), ((False, "a5"), (True, "a5"))):
                    compared += 1
                    if not same(outcome(res[key[0]]), outcome(res[key[1]])):
                        diffs += 1
                        print(f"DIFFERENT outcome: {name} cell {c['cell']} {key}",
                              file=sys.stderr)
    finally:
        gs.FAST, limits.BATCH = fast0, batch0
    out: dict[str, Any] = {"cells": args.cells, "calls": len(calls), "repeat": args.repeat,
                           "compared": compared, "different": diffs, "figures": {}}
    print(f"{len(calls)} recorded Grasp Select calls (cells {', '.join(args.cells)}), CPU ms per "
          f"call (min of {args.repeat}); outcomes compared {compared}, different {diffs}")
    print(f"{'selector':12s} {'calls':7s} {'n':>4s} {'ref med':>8s} {'ref p95':>8s} "
          f"{'fast med':>8s} {'fast p95':>8s} {'ratio':>6s}")
    for name in ("ours_viable", "ours"):
        for kind in ("choice", "all"):
            ref = stats(ms.get((name, kind, False), []))
            new = stats(ms.get((name, kind, True), []))
            ratio = ref["median"] / new["median"] if new["n"] else math.nan
            out["figures"][f"{name}/{kind}"] = {"reference": ref, "fast": new,
                                                "median_ratio": ratio}
            print(f"{name:12s} {kind:7s} {new['n']:4d} {ref['median']:8.2f} {ref['p95']:8.2f} "
                  f"{new['median']:8.2f} {new['p95']:8.2f} {ratio:6.2f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
