"""Benchmark recovery from assumption violations: latency per kind, and patch size.

Two sets of scripted cases on Gait Planner 2 (M = 3, ``--N``, default the paper's 8):

* **single breaks** (:func:`gaitopt.sim.recovery.scripted_breaks`): every A5 break (a limit on a
  grasping finger right after a gait) and every A4 break (a new limit during a gait) from the
  nodes of the spec's unminimized strategy. Each kind of :data:`gaitopt.sim.recovery.KINDS`
  is tried alone on each case (a fresh list of broken moves each time), from a node of the
  run's (minimized) strategy carrying the broken state;
* **the paper's failure** (:func:`gaitopt.sim.recovery.paper_failure_env`, A5 broken at t2
  on every pass): a discrete run with the whole ladder until 10 alternations; each recovery
  counts for the kind that succeeded.

Printed per kind: cases tried, recovered, median and p95 latency (ms, wall clock, of the
recoveries that succeeded; the comparison re-synthesis and the weakening's drop check are
not part of it). The weakening is counted as realizable and as vacuous (the strategy keeps
the new liveness false itself), in which case it is not used and counts as not recovered.
For the patch: the nodes it changed against a full re-synthesis of the relaxed spec
(:func:`gaitopt.synth.patch.nodes_changed`), and how often it changed fewer.
Timings are printed, never asserted.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

#: seconds between two progress lines inside one phase of the benchmark
PROGRESS_S = 5.0


#: nearest-rank percentile (p in 0..100) of a non-empty list
def _pct(xs: list[float], p: float) -> float:
    ys = sorted(xs)
    k = max(0, min(len(ys) - 1, int(-(-p * len(ys) // 100)) - 1))
    return ys[k]


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--N", type=int, default=8, help="sectors (default 8, the paper's)")
    parser.add_argument("--quick", action="store_true",
                        help="every 4th single-break case only")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")


def measure(N: int = 8, quick: bool = False,
            log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The figures (see the module docstring) as a dict. ``log(line)``, when given, gets a
    line as each phase starts and at most every :data:`PROGRESS_S` seconds within one."""
    say = log if log is not None else (lambda _line: None)
    from gaitopt.sim.api import strategy_table
    from gaitopt.sim.recovery import (
        KINDS,
        Recovery,
        discrete_run,
        paper_failure_env,
        scripted_breaks,
    )
    from gaitopt.spec import load

    params = {"M": 3, "N": N, "T_A": N // 8, "T_B": 3 * N // 8, "T_BAN": N // 2}
    t_start = time.perf_counter()
    say(f"  synthesizing Gait Planner 2 (M = 3, N = {N})")
    spec = load("gait_planner_2", params)
    table = strategy_table("gait_planner_2", M=3, N=N, params=params)
    t0 = time.perf_counter()
    recs = {}
    for k in KINDS:
        say(f"  setting up recovery '{k}' ({time.perf_counter() - t_start:.1f} s)")
        recs[k] = Recovery(spec, (k,), compare=(k == "patch"), drop_check=False)
    setup_s = time.perf_counter() - t0
    cases = scripted_breaks(spec, recs["patch"].base)
    if quick:
        cases = cases[::4]
    say(f"  {len(cases)} single breaks, each kind tried on each "
        f"({time.perf_counter() - t_start:.1f} s)")
    last = time.perf_counter()
    names = [v.name for v in spec.vars]
    by_state: dict[tuple[Any, ...], int] = {}
    for nid in sorted(table.nodes):
        by_state.setdefault(tuple(table.state(nid)[n] for n in names), nid)
    lat: dict[str, list[float]] = {k: [] for k in KINDS}
    tried = {k: 0 for k in KINDS}
    patch_sizes: list[tuple[int, int]] = []
    weak = {"realizable": 0, "vacuous": 0}
    for i, (clause, state, env) in enumerate(cases):
        if time.perf_counter() - last >= PROGRESS_S:
            last = time.perf_counter()
            say(f"  single break {i + 1} of {len(cases)} ({last - t_start:.1f} s)")
        node = by_state.get(tuple(state[n] for n in names))
        if node is None:
            continue
        M = 3
        for k in KINDS:
            rec = recs[k]
            rec.reset()
            tried[k] += 1
            out = rec.recover(table, node, env, [bool(state[f"p{i}"]) for i in range(M)],
                              state.get("t"), clause)
            if out.kind is not None:
                lat[k].append(out.latency_ms)
            winfo = out.info.get("weaken")
            if k == "weaken" and winfo:
                weak["realizable"] += bool(winfo.get("realizable"))
                weak["vacuous"] += bool(winfo.get("vacuous"))
            pinfo = out.info.get("patch")
            if k == "patch" and out.kind and pinfo and "resynth_nodes_changed" in pinfo:
                patch_sizes.append((int(pinfo["nodes_changed"]),
                                    int(pinfo["resynth_nodes_changed"])))
    say(f"  the paper's failure: a discrete run with the whole ladder "
        f"({time.perf_counter() - t_start:.1f} s)")
    ladder = Recovery(spec, KINDS, compare=False, drop_check=False)
    run = discrete_run(spec, table, paper_failure_env(spec), 4000, ladder, alternations=10)
    lat_ladder: dict[str, list[float]] = {}
    for r in run.recoveries:
        lat_ladder.setdefault(str(r["kind"]), []).append(float(r["latency_ms"]))

    def stats(xs: list[float]) -> dict[str, Any]:
        if not xs:
            return {"n": 0, "median_ms": None, "p95_ms": None}
        return {"n": len(xs), "median_ms": statistics.median(xs), "p95_ms": _pct(xs, 95)}

    return {
        "N": N, "cases": len(cases), "setup_s": setup_s,
        "single": {k: {"tried": tried[k], **stats(lat[k])} for k in KINDS},
        "weaken": weak,
        "patch_vs_resynth": {
            "cases": len(patch_sizes),
            "fewer": sum(a < b for a, b in patch_sizes),
            "equal": sum(a == b for a, b in patch_sizes),
            "median_patch": statistics.median(a for a, _ in patch_sizes) if patch_sizes
            else None,
            "median_resynth": statistics.median(b for _, b in patch_sizes) if patch_sizes
            else None,
        },
        "paper_failure": {"alternations": run.alternations, "stop_reason": run.stop_reason,
                          "violations": len(run.violations),
                          "kinds": {k: stats(v) for k, v in lat_ladder.items()}},
    }


def main(args: argparse.Namespace) -> int:
    from gaitopt.progress import Heartbeat, StatusLines

    status = StatusLines(sys.stderr, every_s=PROGRESS_S)  # repeats a line a long call holds
    with Heartbeat(status.refresh):
        out = measure(int(args.N), bool(args.quick), log=status.say)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0

    def fmt(x: float | None) -> str:
        return "-" if x is None else f"{x:8.2f}"

    print(f"Gait Planner 2, M = 3, N = {out['N']}: {out['cases']} single A4/A5 breaks "
          f"(setup, solved once: {out['setup_s']:.2f} s)")
    print(f"{'kind':<10}{'tried':>7}{'ok':>6}{'median ms':>12}{'p95 ms':>10}")
    for k, v in out["single"].items():
        print(f"{k:<10}{v['tried']:>7}{v['n']:>6}{fmt(v['median_ms']):>12}{fmt(v['p95_ms']):>10}")
    wk = out["weaken"]
    print(f"weaken (A4/A5 -> GF !l_some): realizable in {wk['realizable']} of "
          f"{out['single']['weaken']['tried']}, won vacuously in {wk['vacuous']} (not used)")
    pv = out["patch_vs_resynth"]
    print(f"patch vs full re-synthesis, nodes changed: median {pv['median_patch']} vs "
          f"{pv['median_resynth']}; fewer in {pv['fewer']} of {pv['cases']}, equal in "
          f"{pv['equal']}")
    pf = out["paper_failure"]
    print(f"paper's failure (A5 at t2 on every pass), whole ladder: {pf['alternations']} "
          f"alternations, {pf['violations']} violations ({pf['stop_reason']})")
    for k, v in pf["kinds"].items():
        print(f"  {k:<10}{v['n']:>5} recoveries, median {fmt(v['median_ms'])} ms, "
              f"p95 {fmt(v['p95_ms'])} ms")
    return 0
