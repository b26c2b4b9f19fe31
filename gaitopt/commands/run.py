"""Run a synthesized gait in closed loop (pybullet DIRECT or the kinematic model).

With no arguments this is the main job: the Gait Controller on Table II's first row (mu = 45
deg, a = 0.06 m, b = 1.3a) in pybullet with our primitives, at least 360 deg of rotation; it
prints a short summary and writes the Figure 4 style frames to out/gait_frames.png.

Table II rows: ``--row K`` runs every friction angle of the paper's row K (1..6; rows 2, 3, 5
and 6 list several, each is one run); ``--row K.J`` runs the J-th friction angle of row K only
(e.g. ``--row 6.3`` is mu = 20 deg, a = .08, b = 1.0a). ``--table2`` runs every distinct cell of
Table II with the paper's primitives and with ours and prints the paper's table with both
columns (row 3 repeats two cells of row 2, as printed in the paper). ``--hand paper2012`` is
the reproduction configuration (``docs/reproduction.md``): the paper's primitives then use the
``paper2012`` settings (``--paper-settings`` names others).

``--json`` prints the run record summary (a list for several runs): ``works``,
``net_rotation_deg``, ``grasp_switches``, ``dropped``, ``max_center_drift_m``,
``wall_seconds``, ``sim_seconds``, ``assumption_violations`` and more. Exit codes: 0 every run
works, 1 some run did not work (goal not reached, dropped, an assumption broken), 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from gaitopt.errors import GaitoptError, InputError

DEFAULT_FRAMES = "out/gait_frames.png"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--controller", default="gait_controller",
                        choices=["gait_controller", "gait_planner_1", "gait_planner_2"])
    parser.add_argument("--row", default=None, metavar="K[.J]",
                        help="Table II row K (every friction angle) or its J-th cell")
    parser.add_argument("--a", type=float, default=None, help="semi-axis a (m, body x)")
    parser.add_argument("--b", type=float, default=None, help="semi-axis b (m, body y)")
    parser.add_argument("--mu", type=float, default=None, metavar="DEG",
                        help="friction angle (deg); Coulomb coefficient tan(mu)")
    parser.add_argument("--plant", default="pybullet", choices=["pybullet", "kinematic"])
    parser.add_argument("--primitives", default="ours", choices=["ours", "paper"])
    parser.add_argument("--hand", default="default", metavar="NAME",
                        help="hand design (gaitopt.core.hands.HANDS name)")
    parser.add_argument("--paper-settings", default=None, metavar="NAME",
                        help="settings of the paper's primitives (gaitopt.primitives.paper."
                             "PAPER_SETTINGS: gaitopt, paper2012); default paper2012 on the "
                             "paper2012 hand, else gaitopt")
    parser.add_argument("--no-a5-contract", action="store_true",
                        help="planners: the paper's executor, which does not keep assumption "
                             "A5 true with the primitives (gaitopt.sim.executor, The A5 "
                             "contract)")
    parser.add_argument("--grasp-select", default=None, metavar="NAME",
                        help="replace the primitive set's Grasp Select (a GRASP_SELECT name, "
                             "e.g. ours_lookahead)")
    parser.add_argument("--rotation", type=float, default=None, metavar="DEG",
                        help="Gait Controller: net rotation to reach (sign = direction); "
                             "default 360 (720 with --table2)")
    parser.add_argument("--M", type=int, default=3, help="fingers")
    parser.add_argument("--N", type=int, default=None,
                        help="sectors of phi (planners; default 256: the A5 contract after a "
                             "gait needs sectors short against a grasp's rotation)")
    parser.add_argument("--alternations", type=int, default=10,
                        help="Gait Planner 2: t1 -> t3 -> t1 rounds to complete")
    parser.add_argument("--strategy", default=None, metavar="FILE",
                        help="strategy JSON to run instead of synthesizing the spec")
    parser.add_argument("--max-steps", type=int, default=None,
                        help="strategy steps before stopping (default: 600 for the controller; "
                             "planners add 6 per sector their goal needs crossed)")
    parser.add_argument("--on-violation", default="stop", choices=["stop", "resync"],
                        help="at an assumption violation: stop (default), or record it and "
                             "resync the strategy to the measured state")
    parser.add_argument("--jsonl", default=None, metavar="FILE",
                        help="append every step to FILE as it happens")
    parser.add_argument("--json", action="store_true", help="print the record summary as JSON")
    parser.add_argument("--frames", default=None, metavar="FILE.png",
                        help=f"Figure 4 style frames (default {DEFAULT_FRAMES} for the main job)")
    parser.add_argument("--gif", default=None, metavar="FILE.gif", help="an animation")
    parser.add_argument("--table2", action="store_true",
                        help="every Table II cell, paper's primitives and ours side by side")


def _cells(args: argparse.Namespace) -> list[dict[str, Any]]:
    from gaitopt.sim.api import row_cells

    explicit = any(v is not None for v in (args.a, args.b, args.mu))
    if args.row is not None and explicit:
        raise InputError("--row", args.row, "give either --row or --a/--b/--mu, not both",
                         "gaitopt run")
    if explicit:
        if args.a is None or args.b is None or args.mu is None:
            raise InputError("--a/--b/--mu", (args.a, args.b, args.mu),
                             "all three are needed without --row", "gaitopt run")
        return [{"row": None, "cell": None, "a": args.a, "b": args.b, "mu_deg": args.mu,
                 "paper": None}]
    return row_cells(args.row if args.row is not None else "1")


def _config(args: argparse.Namespace, cell: dict[str, Any], primitives: str,
            rotation: float) -> Any:
    from gaitopt.sim.api import RunConfig

    return RunConfig(controller=args.controller, a=float(cell["a"]), b=float(cell["b"]),
                     mu_deg=float(cell["mu_deg"]), plant=args.plant, primitives=primitives,
                     rotation_deg=rotation, M=args.M, N=args.N, alternations=args.alternations,
                     max_steps=args.max_steps, strategy_file=args.strategy, jsonl=args.jsonl,
                     frames=True, on_violation=args.on_violation,
                     grasp_select=args.grasp_select, hand=args.hand,
                     paper_settings=args.paper_settings,
                     a5_contract=not args.no_a5_contract)


def _human(rec: Any, cell: dict[str, Any], frames: str | None) -> str:
    s = rec.summary()
    cfg = s["config"]
    where = f" (Table II row {cell['row']}.{cell['cell']})" if cell.get("row") else ""
    viol = ", ".join(f"{v['clause']} at step {v['step']}" for v in s["assumption_violations"])
    lines = [
        f"{cfg['controller']} on a = {cfg['a']} m, b = {cfg['b']} m, mu = {cfg['mu_deg']} deg"
        f"{where}; plant {cfg['plant']}, primitives {cfg['primitives']}",
        f"  net rotation {s['net_rotation_deg']:.1f} deg in {s['steps']} strategy steps, "
        f"{s['grasp_switches']} grasp switches; sim {s['sim_seconds']:.2f} s, wall "
        f"{s['wall_seconds']:.2f} s",
        f"  dropped: {'yes (' + str(s['drop_reason']) + ')' if s['dropped'] else 'no'}; max "
        f"centre drift {s['max_center_drift_m'] * 1000:.2f} mm (bound "
        f"{cfg['drift_bound_m'] * 1000:.0f} mm); max slip {s['max_slip_m'] * 1000:.2f} mm",
        f"  assumption violations: {viol or 'none'}; t mismatches: {s['t_mismatches']}"
        + (f"; A5 contract misses: {len(s['contract_misses'])}"
           if s.get("contract_misses") else ""),
    ]
    if cfg["controller"] == "gait_planner_2":
        lines.append(f"  alternations t1 -> t3 -> t1: {s['alternations']}; sectors visited "
                     f"{s['visited_sectors']}")
    if cfg["controller"] == "gait_planner_1":
        lines.append(f"  sectors visited {s['visited_sectors']}")
    for f in s["primitive_failures"]:
        lines.append(f"  primitive failure at step {f['step']}: {f['primitive']}: {f['detail']}")
    if s["error"]:
        lines.append(f"  error: {s['error']}")
    lines.append(f"  stop: {s['stop_reason']}; works: {'yes' if s['works'] else 'no'}")
    if frames:
        lines.append(f"  frames: {frames}")
    return "\n".join(lines)


def _failed_cell(message: str) -> dict[str, Any]:
    return {"works": False, "net_rotation_deg": 0.0, "sim_seconds": 0.0, "wall_seconds": 0.0,
            "dropped": False, "max_center_drift_m": 0.0, "grasp_switches": 0,
            "stop_reason": "could not start", "assumption_violations": [],
            "primitive_failures": [], "error": message}


def _table2(args: argparse.Namespace) -> int:
    from gaitopt.sim.api import RunConfig, paper_settings_used, run, table2

    # bad names fail here, once, not as ten cells that "could not start"
    RunConfig(hand=args.hand, paper_settings=args.paper_settings,
              grasp_select=args.grasp_select).validate("gaitopt run")
    rotation = args.rotation if args.rotation is not None else 720.0
    results: dict[tuple[float, float, float, str], dict[str, Any]] = {}
    rows_out = []
    for r in table2():
        for n, c in enumerate(r["cells"], start=1):
            b = round(r["a"] * r["b_over_a"], 6)
            cell = {"row": r["row"], "cell": n, "a": r["a"], "b": b, "mu_deg": c["mu_deg"]}
            entry: dict[str, Any] = {"row": r["row"], "mu_deg": c["mu_deg"], "a": r["a"],
                                     "b_over_a": r["b_over_a"], "b": b, "reported": c}
            for prim in ("paper", "ours"):
                key = (float(c["mu_deg"]), float(r["a"]), b, prim)
                if key not in results:
                    try:
                        results[key] = run(_config(args, cell, prim, rotation)).summary()
                    except GaitoptError as exc:  # a cell that cannot start is reported
                        results[key] = _failed_cell(str(exc))
                    if not args.json:
                        s = results[key]
                        print(f"  ran row {r['row']} mu {c['mu_deg']} {prim}: "
                              f"{s['net_rotation_deg']:.1f} deg, works {s['works']}",
                              file=sys.stderr)
                s = results[key]
                entry[prim] = {k: s[k] for k in ("works", "net_rotation_deg", "sim_seconds",
                                                 "wall_seconds", "dropped",
                                                 "max_center_drift_m", "grasp_switches",
                                                 "stop_reason", "assumption_violations",
                                                 "primitive_failures", "error")}
            rows_out.append(entry)
    settings = paper_settings_used(RunConfig(hand=args.hand, paper_settings=args.paper_settings))
    if args.json:
        print(json.dumps({"rotation_goal_deg": rotation, "plant": args.plant,
                          "hand": args.hand, "paper_settings": settings,
                          "rows": rows_out}, indent=2))
    else:
        print(f"Table II, {args.plant}, Gait Controller, goal {rotation:.0f} deg, hand "
              f"{args.hand} (paper as printed | paper's primitives, settings {settings} | "
              "ours)")
        head = (f"{'row':>3} {'mu':>4} {'a(m)':>6} {'b':>6} | {'paper dphi':>10} {'dt':>5} "
                f"{'ok':>3} | {'dphi':>7} {'dt(s)':>6} {'works':>5} | {'dphi':>7} "
                f"{'dt(s)':>6} {'works':>5}")
        print(head)
        print("-" * len(head))
        for e in rows_out:
            rep = e["reported"]
            pt = "n/a" if rep["time_s"] is None else f"{rep['time_s']:.1f}"
            cols = []
            for prim in ("paper", "ours"):
                s = e[prim]
                t = f"{s['sim_seconds']:.1f}" if s["works"] else "n/a"
                cols.append(f"{s['net_rotation_deg']:7.1f} {t:>6} "
                            f"{'Yes' if s['works'] else 'No':>5}")
            print(f"{e['row']:>3} {e['mu_deg']:>4} {e['a']:>6} {e['b_over_a']:>5}a | "
                  f"{rep['net_rotation_deg']:>10} {pt:>5} {'Yes' if rep['works'] else 'No':>3} | "
                  f"{cols[0]} | {cols[1]}")
    return 0 if all(e["ours"]["works"] for e in rows_out) else 1


def main(args: argparse.Namespace) -> int:
    from gaitopt.sim.api import run

    if args.table2:
        return _table2(args)
    cells = _cells(args)
    rotation = args.rotation if args.rotation is not None else 360.0
    if not math.isfinite(rotation) or rotation == 0:
        raise InputError("--rotation", args.rotation, "must be finite and non-zero", "gaitopt run")
    main_job = args.row is None and args.a is None and not args.json
    frames = args.frames if args.frames is not None else (DEFAULT_FRAMES if main_job else None)
    summaries = []
    all_ok = True
    for k, cell in enumerate(cells):
        rec = run(_config(args, cell, args.primitives, rotation))
        suffix = "" if len(cells) == 1 else f"_{k + 1}"
        written = None
        if frames:
            from gaitopt.viz_run import draw_frames

            p = Path(frames)
            written = str(draw_frames(rec, p.with_name(p.stem + suffix + p.suffix)))
        if args.gif:
            from gaitopt.viz_run import draw_gif

            p = Path(args.gif)
            draw_gif(rec, p.with_name(p.stem + suffix + p.suffix))
        s = rec.summary()
        all_ok = all_ok and bool(s["works"])
        if args.json:
            s["table2"] = {"row": cell.get("row"), "cell": cell.get("cell")}
            summaries.append(s)
        else:
            print(_human(rec, cell, written))
    if args.json:
        print(json.dumps(summaries[0] if len(summaries) == 1 else summaries, indent=2))
    return 0 if all_ok else 1
