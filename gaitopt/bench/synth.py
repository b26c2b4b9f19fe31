"""Benchmark GR(1) synthesis: gaitopt beside its previous encoding, omega and slugs on the
three paper specs.

Usage: gaitopt bench synth [--json] [--quick] [--sizes N,N,...] [--omega-timeout S]
                           [--omega-max-n N] [--no-omega] [--no-old] [--no-slugs] [--repeat K]
                           [--backend B] [--reordering] [--order O]

For each case (spec, M, N) it prints gaitopt's realizability time (BDD encoding + fixpoint),
its strategy time (explicit extraction + minimization) and strategy size; the same for the
pipeline gaitopt used before its integers went on the bits (``arith="cases"``,
``order="declared"``, ``alternate=False``: a value map per integer, the clauses case by case,
environment bits first, every ring renamed), with the ratio old/new of the totals; omega
0.4.0's times (build = parsing its formulas into BDDs, solve = its GR(1) fixpoint, strat = its
symbolic transducer), with the ratios omega/gaitopt of realizability (build + solve against
encode + solve) and of solve only; and,
where a ``slugs`` binary is on PATH, slugs on the ``.slugsin`` file ``gaitopt spec --to
slugsin`` writes for the case (CPU seconds of the slugs process, its default run: realizability
and explicit strategy). All in one run, so the ratios do not depend on the machine's load
between runs.

All figures are CPU seconds of the process doing the work. The tools are single-threaded, so
on an idle machine these equal the wall clock; on the shared 2-core machine CPU time is the
figure that does not depend on what the other users run (``--json`` also has wall-clock times).
omega runs in a child process with a per-case (wall-clock) timeout; a case over it is printed
as ``timeout`` and its ratio as ``>``, a lower bound; cases with N above ``--omega-max-n``
(default 256: omega needs minutes there) are not given to omega.

Cases: the Gait Controller at M in {3, 4, 5}; Planner 1 and 2 at N in ``--sizes`` (default 8,
16, 64, 256, 1024, 4096) and M in {3, 4, 5} up to N = 256, M = 3 above (``--quick``: M = 3 and
N in 8, 64, 256). Targets (printed, never asserted): gaitopt >= 10x faster than omega on
Planner 2 at N = 64 and 256; Planner 2 at N = 256 (realizability and strategy) under 1 s; the
three specs at N = 256, 1024 and 4096 at or under slugs' time on its best (compact) encoding:
slugs measured in the same run where it is on PATH, else issue 19's figures for Planner 2
(0.13 / 0.33 / 1.05 s at N = 64 / 256 / 1024; none at 4096). Spec parsing
(``gaitopt.spec.load``, column ``load``) is timed separately.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import multiprocessing as mp
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from typing import Any

from gaitopt.errors import InputError
from gaitopt.progress import StatusLines
from gaitopt.spec import load
from gaitopt.synth import BACKENDS, synthesize
from gaitopt.synth.encode import ORDERS

#: slugs' times on its compact hand encoding of Planner 2 (issue 19), by N: the bar where no
#: slugs binary is on PATH
SLUGS_COMPACT_BAR = {64: 0.13, 256: 0.33, 1024: 1.05}
DEFAULT_SIZES = (8, 16, 64, 256, 1024, 4096)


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
    parser.add_argument("--order", default="ints_first",
                        help=f"gaitopt's static variable order ({', '.join(ORDERS)})")
    parser.add_argument("--sizes", default=None, metavar="N,N,...",
                        help="the planners' N (default " +
                        ",".join(str(n) for n in DEFAULT_SIZES) + ")")
    parser.add_argument("--omega-max-n", type=int, default=256, metavar="N",
                        help="give omega only cases with N up to this (default 256)")
    parser.add_argument("--no-old", action="store_true",
                        help="skip gaitopt's previous pipeline (value maps, declared order, "
                        "renamed rings)")
    parser.add_argument("--no-slugs", action="store_true",
                        help="skip slugs even if a slugs binary is on PATH")


def parse_sizes(text: str | None) -> tuple[int, ...]:
    """``--sizes`` as a tuple of N (default :data:`DEFAULT_SIZES`)."""
    if text is None:
        return DEFAULT_SIZES
    try:
        sizes = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise InputError("--sizes", text, "expected comma-separated integers",
                         "gaitopt bench synth") from None
    bad = [n for n in sizes if not 4 <= n <= 4096]
    if not sizes or bad:
        raise InputError("--sizes", text, "each N must be in 4..4096 (the planners' range)",
                         "gaitopt bench synth")
    return sizes


def cases(quick: bool, sizes: tuple[int, ...] = DEFAULT_SIZES
          ) -> list[tuple[str, dict[str, int]]]:
    """The benchmark cases as ``(spec name, params)``."""
    Ms = [3] if quick else [3, 4, 5]
    if quick:
        sizes = tuple(n for n in sizes if n in (8, 64, 256)) or sizes
    out: list[tuple[str, dict[str, int]]] = [("gait_controller", {"M": m}) for m in Ms]
    for name in ("gait_planner_1", "gait_planner_2"):
        for n in sizes:
            for m in (Ms if n <= 256 else [3]):
                out.append((name, {"M": m, "N": n}))
    return out


def run_slugs(binary: str, name: str, params: dict[str, int], timeout: float
              ) -> dict[str, Any]:
    """slugs' CPU and wall seconds on the ``.slugsin`` export of one case (its default run)."""
    from gaitopt.spec.interchange import to_slugsin

    with tempfile.TemporaryDirectory(prefix="gaitopt-bench-slugs-") as tmp:
        path = os.path.join(tmp, f"{name}.slugsin")
        with open(path, "w") as f:
            f.write(to_slugsin(load(name, params)))
        before = os.times()
        t0 = time.perf_counter()
        try:
            proc = subprocess.run([binary, path], capture_output=True, text=True,
                                  timeout=timeout, check=False)
        except subprocess.TimeoutExpired:
            return {"timeout": timeout}
        wall = time.perf_counter() - t0
        after = os.times()
    cpu = (after.children_user - before.children_user) + (
        after.children_system - before.children_system)
    text = proc.stdout + proc.stderr
    realizable = None
    if "Specification is realizable" in text:
        realizable = True
    elif "Specification is unrealizable" in text:
        realizable = False
    return {"cpu": cpu, "wall": wall, "realizable": realizable, "exit": proc.returncode}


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
                repeat: int = 3, arith: str = "bits", order: str = "ints_first",
                alternate: bool = True) -> dict[str, Any]:
    """gaitopt's times for one case (best of ``repeat`` runs; one run past 1 s)."""
    t0 = time.process_time()
    spec = load(name, params)
    t_load = time.process_time() - t0
    best: dict[str, Any] | None = None
    row: dict[str, Any]
    for _ in range(max(1, repeat)):
        r = synthesize(spec, backend=backend, reordering=reordering, core=False,
                       counterstrategy=False, arith=arith, order=order, alternate=alternate)
        tm = r.timings
        row = {"realizable": r.realizable, "real": tm["cpu_encode"] + tm["cpu_solve"],
               "encode": tm["cpu_encode"], "solve": tm["cpu_solve"],
               "strategy": tm.get("cpu_strategy", 0.0), "states": r.strategy_states,
               "load": t_load, "wall_real": tm["encode"] + tm["solve"],
               "wall_strategy": tm.get("strategy", 0.0)}
        row["total"] = row["real"] + row["strategy"]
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
    if args.order not in ORDERS:
        raise InputError("--order", args.order, f"unknown variable order (valid: "
                         f"{', '.join(ORDERS)})", "gaitopt bench synth")
    sizes = parse_sizes(args.sizes)
    slugs = None if args.no_slugs else shutil.which("slugs")
    synthesize(load("gait_controller"), backend=args.backend)  # warm-up: imports, caches
    if not args.json:
        print("slugs: " + (slugs if slugs else "no slugs binary on PATH; the bar is issue 19's "
                           "figures for slugs on its compact encoding of Planner 2"))
        print(f"{'spec':16} {'M':>2} {'N':>4} {'real?':>5} | {'load':>6} {'g.real':>7} "
              f"{'g.strat':>7} {'g.total':>7} {'states':>6} | {'old.tot':>7} {'x old':>6} | "
              f"{'o.build':>8} {'o.solve':>8} {'o.strat':>8} | {'ratio':>7} {'ratio.s':>7} | "
              f"{'slugs':>7}")
    # a case with omega at N = 256 takes seconds: say which one is running, and again every
    # 5 s while omega runs (no heartbeat thread: omega's child is forked)
    status = StatusLines(sys.stderr, every_s=5.0)
    rows: list[dict[str, Any]] = []
    for name, params in cases(args.quick, sizes):
        n = params.get("N")
        omega = not args.no_omega and (n is None or n <= args.omega_max_n)
        status.say(f"  timing {name} {params}" + (", omega" if omega else "")
                   + ("" if args.no_old else ", old encoding") + (", slugs" if slugs else ""))
        g = run_gaitopt(name, params, args.backend, args.reordering, args.repeat,
                        order=args.order)
        old = None if args.no_old else run_gaitopt(name, params, args.backend,
                                                   args.reordering, args.repeat,
                                                   arith="cases", order="declared",
                                                   alternate=False)
        o = run_omega(name, params, args.omega_timeout, beat=status.refresh) if omega else None
        row: dict[str, Any] = {"spec": name, "M": params["M"], "N": n, "gaitopt": g,
                               "omega": o if o is not None or not omega else "timeout"}
        if not omega:
            row["omega"] = "not run"
        if old is not None:
            row["old"] = old
            row["ratio_old"] = old["total"] / max(g["total"], 1e-9)
            if old["realizable"] != g["realizable"]:
                row["disagree"] = True
        if slugs:
            row["slugs"] = run_slugs(slugs, name, params, args.omega_timeout)
        if isinstance(o, dict) and "build" in o:
            if o["realizable"] != g["realizable"]:
                row["disagree"] = True
            row["ratio"] = (o["build"] + o["solve"]) / g["real"]
            row["ratio_solve"] = o["solve"] / max(g["solve"], 1e-9)
        elif omega and o is None:
            row["ratio_lower_bound"] = args.omega_timeout / g["real"]
        rows.append(row)
        if not args.json:
            _print_row(row, args.omega_timeout)
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        _print_targets(rows, bool(slugs))
    return 0


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


def _issue_bar(spec: str, n: int | None) -> tuple[float, str]:
    """The slugs bar for a case from issue 19's Planner 2 figures: the figure at ``n``; at
    4096 (not measured there) the 256 -> 1024 growth (x3.2 per x4 in N) applied once more,
    said to be an extrapolation; Planner 2's figures serve the smaller games too (the
    controller: its smallest figure)."""
    if n is None:
        return SLUGS_COMPACT_BAR[64], "issue 19's Planner 2 figure at N=64"
    who = "" if spec == "gait_planner_2" else " (Planner 2's)"
    if n in SLUGS_COMPACT_BAR:
        return SLUGS_COMPACT_BAR[n], f"issue 19's slugs compact figure{who}"
    grow = SLUGS_COMPACT_BAR[1024] / SLUGS_COMPACT_BAR[256]
    bar = SLUGS_COMPACT_BAR[1024]
    k = 1024
    while k < n:
        bar, k = bar * grow, k * 4
    return bar, f"extrapolated from issue 19's 256 and 1024 figures{who}"


def _print_row(row: dict[str, Any], timeout: float) -> None:
    g, o = row["gaitopt"], row["omega"]
    n = "-" if row["N"] is None else str(row["N"])
    line = (f"{row['spec']:16} {row['M']:>2} {n:>4} {('yes' if g['realizable'] else 'no'):>5} | "
            f"{g['load']:6.3f} {g['real']:7.3f} {g['strategy']:7.3f} {g['total']:7.3f} "
            f"{g['states'] or '-':>6} | ")
    if "old" in row:
        line += f"{row['old']['total']:7.3f} {row['ratio_old']:6.1f} | "
    else:
        line += f"{'-':>7} {'-':>6} | "
    if o == "not run":
        line += f"{'-':>8} {'-':>8} {'-':>8} | {'-':>7} {'-':>7} | "
    elif o == "timeout":
        line += (f"{'timeout':>8} {'>' + str(int(timeout)) + 's':>8} {'-':>8} | "
                 f"{'>' + format(row['ratio_lower_bound'], '.0f'):>7} {'-':>7} | ")
    elif "error" in o:
        line += f"{'omega failed: ' + o['error']:>35} | "
    else:
        line += (f"{o['build']:8.3f} {o['solve']:8.3f} {_fmt(o['strategy']):>8} | "
                 f"{row['ratio']:7.1f} {row['ratio_solve']:7.1f} | ")
    sl = row.get("slugs")
    if sl is None:
        line += f"{'-':>7}"
    elif "timeout" in sl:
        line += f"{'>' + str(int(timeout)) + 's':>7}"
    else:
        line += f"{sl['cpu']:7.3f}"
    print(line + ("  DISAGREE" if row.get("disagree") else ""))


def _print_targets(rows: list[dict[str, Any]], slugs_run: bool) -> None:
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
    for r in rows:
        if r["M"] != 3 or r["N"] not in (None, 256, 1024, 4096):
            continue
        g = r["gaitopt"]
        where = f"{r['spec']} N={r['N']}" if r["N"] is not None else r["spec"]
        old = f", old pipeline {r['old']['total']:.3f} s ({r['ratio_old']:.1f}x)" \
            if "old" in r else ""
        sl = r.get("slugs")
        if slugs_run and sl is not None and "cpu" in sl:
            bar, src = sl["cpu"], "slugs in this run"
        else:
            bar, src = _issue_bar(r["spec"], r["N"])
        verdict = f"{'met' if g['total'] <= bar else 'NOT met'} against {bar:.3f} s"
        print(f"target: {where} gaitopt {g['total']:.3f} s{old}; slugs bar: {verdict} "
              f"({src})")
