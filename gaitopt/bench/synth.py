"""Benchmark GR(1) synthesis: gaitopt beside omega on the three paper specs.

Usage: gaitopt bench synth [--json] [--quick] [--omega-timeout S] [--no-omega] [--repeat K]
                           [--backend B] [--reordering]

For each case (spec, M, N) it prints gaitopt's realizability time (BDD encoding + fixpoint),
its strategy time (explicit extraction + minimization) and strategy size, and omega 0.4.0's
times measured in the same run (build = parsing its formulas into BDDs, solve = its GR(1)
fixpoint, strat = its symbolic transducer), with the ratios omega/gaitopt of realizability
(build + solve against encode + solve) and of solve only.

All figures are CPU seconds of the process doing the work. Both tools are single-threaded, so
on an idle machine these equal the wall clock; on the shared 2-core machine CPU time is the
figure that does not depend on what the other users run (``--json`` also has wall-clock times).
omega runs in a child process with a per-case (wall-clock) timeout; a case over it is printed
as ``timeout`` and its ratio as ``>``, a lower bound.

Cases: the Gait Controller at M in {3, 4, 5}; Planner 1 and 2 at N in {8, 16, 64, 256} and M in
{3, 4, 5} (``--quick``: M = 3 only). Targets (printed, never asserted): gaitopt >= 10x faster
than omega on Planner 2 at N = 64 and 256; Planner 2 at N = 256 (realizability and strategy)
under 1 s. Spec parsing (``gaitopt.spec.load``, column ``load``) is timed separately.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import multiprocessing as mp
import sys
import time
from collections.abc import Callable
from typing import Any

from gaitopt.progress import StatusLines
from gaitopt.spec import load
from gaitopt.synth import BACKENDS, synthesize


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the benchmark's options."""
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    parser.add_argument("--quick", action="store_true", help="M = 3 only")
    parser.add_argument("--omega-timeout", type=float, default=60.0, metavar="S",
                        help="seconds per omega case (default 60)")
    parser.add_argument("--no-omega", action="store_true", help="gaitopt only")
    parser.add_argument("--repeat", type=int, default=3, metavar="K",
                        help="gaitopt runs per case, best kept (default 3)")
    parser.add_argument("--backend", default="cudd",
                        help=f"gaitopt BDD backend ({', '.join(BACKENDS.names())})")
    parser.add_argument("--reordering", action="store_true",
                        help="turn CUDD dynamic reordering on (default off)")


def cases(quick: bool) -> list[tuple[str, dict[str, int]]]:
    """The benchmark cases as ``(spec name, params)``."""
    Ms = [3] if quick else [3, 4, 5]
    out: list[tuple[str, dict[str, int]]] = [("gait_controller", {"M": m}) for m in Ms]
    for name in ("gait_planner_1", "gait_planner_2"):
        for n in (8, 16, 64, 256):
            for m in Ms:
                out.append((name, {"M": m, "N": n}))
    return out


def _omega_child(name: str, params: dict[str, int], q: Any) -> None:
    from gaitopt.synth.omega_oracle import omega_solve

    spec = load(name, params)
    r = omega_solve(spec, states=False, transducer=True)
    q.put({"realizable": r.realizable, "build": r.build_cpu, "solve": r.solve_cpu,
           "strategy": r.strategy_cpu, "wall_build": r.build_seconds,
           "wall_solve": r.solve_seconds, "wall_strategy": r.strategy_seconds})


def run_omega(name: str, params: dict[str, int], timeout: float,
              beat: Callable[[], None] | None = None) -> dict[str, Any] | None:
    """omega's times for one case in a child process; None on timeout. ``beat()``, when
    given, is called about every second while the child runs (from this thread: the child is
    forked, so no other thread may hold a lock at that moment)."""
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    proc = ctx.Process(target=_omega_child, args=(name, params, q))
    proc.start()
    deadline = time.monotonic() + timeout
    while proc.is_alive() and time.monotonic() < deadline:
        proc.join(min(1.0, max(0.0, deadline - time.monotonic())))
        if beat is not None:
            beat()
    if proc.is_alive():
        proc.terminate()
        proc.join()
        return None
    try:
        return q.get(timeout=1.0)
    except Exception:  # noqa: BLE001 - a crashed child is reported, not raised
        return {"error": f"exit code {proc.exitcode}"}


def run_gaitopt(name: str, params: dict[str, int], backend: str, reordering: bool,
                repeat: int = 3) -> dict[str, Any]:
    """gaitopt's times for one case (best of ``repeat`` runs; one run past 1 s)."""
    t0 = time.process_time()
    spec = load(name, params)
    t_load = time.process_time() - t0
    best: dict[str, Any] | None = None
    row: dict[str, Any]
    for _ in range(max(1, repeat)):
        r = synthesize(spec, backend=backend, reordering=reordering, core=False,
                       counterstrategy=False)
        tm = r.timings
        row = {"realizable": r.realizable, "real": tm["cpu_encode"] + tm["cpu_solve"],
               "solve": tm["cpu_solve"], "strategy": tm.get("cpu_strategy", 0.0),
               "states": r.strategy_states, "load": t_load,
               "wall_real": tm["encode"] + tm["solve"], "wall_strategy": tm.get("strategy", 0.0)}
        if best is None or row["real"] + row["strategy"] < best["real"] + best["strategy"]:
            best = row
        if r.seconds > 1.0:
            break
    return best or {}


def main(args: argparse.Namespace) -> int:
    """Run the cases and print the table (or JSON rows)."""
    BACKENDS.get(args.backend, "--backend")
    if not args.no_omega and importlib.util.find_spec("omega") is None:
        # omega is a test dependency: without it, a child's traceback per case would be all
        # the omega columns showed
        print("omega is not installed (it comes with pip install -e \".[test]\"): timing "
              "gaitopt alone, as with --no-omega", file=sys.stderr, flush=True)
        args.no_omega = True
    synthesize(load("gait_controller"), backend=args.backend)  # warm-up: imports, caches
    if not args.json:
        print(f"{'spec':16} {'M':>2} {'N':>4} {'real?':>5} | {'load':>6} {'g.real':>7} "
              f"{'g.strat':>7} {'states':>6} | {'o.build':>8} {'o.solve':>8} {'o.strat':>8} | "
              f"{'ratio':>7} {'ratio.s':>7}")
    # a case with omega at N = 256 takes seconds: say which one is running, and again every
    # 5 s while omega runs (no heartbeat thread: omega's child is forked)
    rows = _run_cases(args, StatusLines(sys.stderr, every_s=5.0))
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        _print_targets(rows)
    return 0


def _run_cases(args: argparse.Namespace, status: StatusLines) -> list[dict[str, Any]]:
    rows = []
    for name, params in cases(args.quick):
        status.say(f"  timing {name} {params}" + ("" if args.no_omega else ", gaitopt and omega"))
        g = run_gaitopt(name, params, args.backend, args.reordering, args.repeat)
        o = (None if args.no_omega
             else run_omega(name, params, args.omega_timeout, beat=status.refresh))
        row: dict[str, Any] = {"spec": name, "M": params["M"], "N": params.get("N"),
                               "gaitopt": g, "omega": o if o is not None else "timeout"}
        if o is not None and "build" in o:
            if o["realizable"] != g["realizable"]:
                row["disagree"] = True
            row["ratio"] = (o["build"] + o["solve"]) / g["real"]
            row["ratio_solve"] = o["solve"] / max(g["solve"], 1e-9)
        elif o is None and not args.no_omega:
            row["ratio_lower_bound"] = args.omega_timeout / g["real"]
        rows.append(row)
        if not args.json:
            _print_row(row, args.omega_timeout, args.no_omega)
    return rows


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


def _print_row(row: dict[str, Any], timeout: float, no_omega: bool) -> None:
    g, o = row["gaitopt"], row["omega"]
    n = "-" if row["N"] is None else str(row["N"])
    head = (f"{row['spec']:16} {row['M']:>2} {n:>4} {('yes' if g['realizable'] else 'no'):>5} | "
            f"{g['load']:6.3f} {g['real']:7.3f} {g['strategy']:7.3f} {g['states'] or '-':>6} | ")
    if no_omega:
        print(head + "(omega not run)")
    elif o == "timeout":
        print(head + f"{'timeout':>8} {'>' + str(int(timeout)) + 's':>8} {'-':>8} | "
              f"{'>' + format(row['ratio_lower_bound'], '.0f'):>7} {'-':>7}")
    elif "error" in o:
        print(head + f"omega failed: {o['error']}")
    else:
        flag = "  DISAGREE" if row.get("disagree") else ""
        print(head + f"{o['build']:8.3f} {o['solve']:8.3f} {_fmt(o['strategy']):>8} | "
              f"{row['ratio']:7.1f} {row['ratio_solve']:7.1f}{flag}")


def _print_targets(rows: list[dict[str, Any]]) -> None:
    print()
    for r in rows:
        if r["spec"] != "gait_planner_2" or r["M"] != 3 or r["N"] not in (64, 256):
            continue
        g = r["gaitopt"]
        if "ratio" in r:
            ratio = f"{r['ratio']:.1f}x (solve only {r['ratio_solve']:.1f}x)"
            ok = "met" if r["ratio"] >= 10 else "NOT met"
        elif "ratio_lower_bound" in r:
            ratio = f">{r['ratio_lower_bound']:.0f}x (omega timed out)"
            ok = "met" if r["ratio_lower_bound"] >= 10 else "not decided"
        else:
            ratio, ok = "not measured", "not measured"
        print(f"target: Planner 2 N={r['N']}: gaitopt vs omega {ratio} (>= 10x: {ok})")
        if r["N"] == 256:
            total = g["real"] + g["strategy"]
            print(f"target: Planner 2 N=256 realizability + strategy {total:.3f} s "
                  f"(< 1 s: {'met' if total < 1.0 else 'NOT met'})")
