"""Benchmark closed-loop gaiting: wall time per 360 deg of net rotation, all planning included.

For each primitive set (``paper`` and ``ours``) the Gait Controller runs the chosen Table II
cell (default row 1: mu = 45 deg, a = .06 m, b = 1.3a) on the chosen plant (default pybullet
DIRECT) until the requested rotation (default 360 deg) or until the run stops. The figure is
``wall_seconds * 360 / |net rotation|``: everything the run does is in it (strategy steps,
Manipulate integration, Grasp Select, Finger Move, the simulation). Strategy synthesis is done
once per process before the clock starts and reported separately. A run that stops early
(primitive failure, drop) is reported with its rotation and reason; its per-360 figure is
then an extrapolation and is marked as such. Timings are printed, never asserted.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

from gaitopt.errors import GaitoptError


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--row", default="1", metavar="K[.J]", help="Table II cell (default 1)")
    parser.add_argument("--plant", default="pybullet", choices=["pybullet", "kinematic"])
    parser.add_argument("--rotation", type=float, default=360.0, metavar="DEG")
    parser.add_argument("--json", action="store_true")


def main(args: argparse.Namespace) -> int:
    from gaitopt.sim.api import RunConfig, row_cells, run, strategy_table

    cell = row_cells(args.row)[0]
    t0 = time.perf_counter()
    strategy_table("gait_controller", M=3)
    synth_s = time.perf_counter() - t0
    out: dict[str, Any] = {"row": args.row, "a": cell["a"], "b": cell["b"],
                           "mu_deg": cell["mu_deg"], "plant": args.plant,
                           "rotation_goal_deg": args.rotation, "synthesis_seconds": synth_s,
                           "primitives": {}}
    for prim in ("paper", "ours"):
        cfg = RunConfig(a=cell["a"], b=cell["b"], mu_deg=cell["mu_deg"], plant=args.plant,
                        primitives=prim, rotation_deg=args.rotation, frames=False)
        t1 = time.perf_counter()
        try:
            s = run(cfg).summary()
        except GaitoptError as exc:  # e.g. a primitive set that is not there
            out["primitives"][prim] = {"error": f"{type(exc).__name__}: {exc}"}
            continue
        wall = time.perf_counter() - t1
        rot = abs(float(s["net_rotation_deg"]))
        out["primitives"][prim] = {
            "wall_seconds": wall,
            "net_rotation_deg": s["net_rotation_deg"],
            "seconds_per_360_deg": wall * 360.0 / rot if rot > 0 else None,
            "extrapolated": rot < abs(args.rotation) - 1e-6,
            "sim_seconds": s["sim_seconds"],
            "grasp_switches": s["grasp_switches"],
            "works": s["works"],
            "stop_reason": s["stop_reason"],
        }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"gait benchmark: Gait Controller, Table II {args.row} (mu = {cell['mu_deg']} deg, "
          f"a = {cell['a']} m, b = {cell['b']} m), plant {args.plant}, goal {args.rotation} "
          f"deg; synthesis {synth_s:.3f} s (once, not in the figures)")
    print(f"{'primitives':>10} {'s / 360 deg':>12} {'wall s':>8} {'rotation':>9} {'sim s':>7} "
          f"{'switches':>8}  stop")
    for prim, r in out["primitives"].items():
        if "error" in r:
            print(f"{prim:>10}  error: {r['error']}")
            continue
        per = "n/a" if r["seconds_per_360_deg"] is None else f"{r['seconds_per_360_deg']:.2f}"
        mark = "*" if r["extrapolated"] else " "
        print(f"{prim:>10} {per:>11}{mark} {r['wall_seconds']:8.2f} "
              f"{r['net_rotation_deg']:9.1f} {r['sim_seconds']:7.2f} {r['grasp_switches']:8d}  "
              f"{r['stop_reason']}")
    if any(r.get("extrapolated") for r in out["primitives"].values()):
        print("* the run stopped before the goal: the figure is extrapolated from the rotation "
              "reached")
    return 0
