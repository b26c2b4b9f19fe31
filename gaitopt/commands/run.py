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
``wall_seconds``, ``sim_seconds``, ``assumption_violations`` and more, and ``files``, the
figures written (``--frames``, ``--gif``; the recorded config's ``frames`` says whether frames
were kept for them). While a run goes, a line per grasp switch (rotation done and to go) is
written to stderr.

A geometry where the hand has no start grasp (``--mu 22 --a 0.075 --b 0.08625``) is a valid
question whose answer is "does not work": its record has ``works: false``, ``stop_reason: "no
start grasp"`` and the reason in ``error``. Exit codes: 0 every run works, 1 some run did not
work (goal not reached, dropped, an assumption broken, no start grasp), 2 bad input (checked
before the closed loop is imported).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from gaitopt.errors import GaitoptError, InputError, NoStartGrasp
from gaitopt.progress import Heartbeat, StatusLines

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
    parser.add_argument("--on-violation", default="stop", choices=["stop", "resync", "recover"],
                        help="at an assumption violation: stop (default), record it and "
                             "resync the strategy to the measured state, or recover: resync "
                             "to a winning node, re-synthesize from the measured state, patch "
                             "the strategy locally, weaken the assumption (first that works)")
    parser.add_argument("--recovery", default=None, metavar="KINDS",
                        help="with --on-violation recover: the kinds to try, in order, comma "
                             "separated (default resync,resynth,patch,weaken)")
    parser.add_argument("--jsonl", default=None, metavar="FILE",
                        help="append every step to FILE as it happens")
    parser.add_argument("--json", action="store_true", help="print the record summary as JSON")
    parser.add_argument("--frames", default=None, metavar="FILE.png",
                        help=f"Figure 4 style frames (default {DEFAULT_FRAMES} for the main job)")
    parser.add_argument("--gif", default=None, metavar="FILE.gif", help="an animation")
    parser.add_argument("--seeds", type=int, default=None, metavar="K",
                        help="run each cell K times, the squeeze perturbed by seed * 1e-7 N; "
                             "a cell works when at least 9 in 10 of its runs reach the goal "
                             "with no drop")
    parser.add_argument("--table2", action="store_true",
                        help="every Table II cell, paper's primitives and ours side by side")


def _check_args(args: argparse.Namespace) -> None:
    """The checks that need no closed loop, done before it is imported (which takes seconds):
    a bad argument is answered at once. The rest (--hand, --grasp-select names) is checked by
    ``RunConfig.validate`` before anything runs."""
    src = "gaitopt run"
    for flag, v in (("--a", args.a), ("--b", args.b)):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise InputError(flag, v, "must be a positive finite length (m)", src)
    if args.mu is not None and not (math.isfinite(args.mu) and 0 < args.mu < 90):
        raise InputError("--mu", args.mu, "friction angle must be in (0, 90) deg", src)
    if args.rotation is not None and not (math.isfinite(args.rotation) and args.rotation != 0):
        raise InputError("--rotation", args.rotation, "must be finite and non-zero", src)
    if args.M < 3:
        raise InputError("--M", args.M, "must be an integer >= 3", src)
    if args.N is not None and args.N < 3:
        raise InputError("--N", args.N, "must be an integer >= 3", src)
    if args.max_steps is not None and args.max_steps < 1:
        raise InputError("--max-steps", args.max_steps, "must be an integer >= 1", src)
    if args.alternations < 1:
        raise InputError("--alternations", args.alternations, "must be an integer >= 1", src)
    if args.strategy is not None and not Path(args.strategy).is_file():
        raise InputError("--strategy", args.strategy, "no such file", src)
    if not args.table2:
        _cells(args)


def _cells(args: argparse.Namespace) -> list[dict[str, Any]]:
    from gaitopt.sim.table2 import row_cells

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
            rotation: float, frames: bool = False) -> Any:
    """The run of ``cell``; ``frames``: record the frames (something will draw them)."""
    from gaitopt.sim.api import RunConfig

    return RunConfig(controller=args.controller, a=float(cell["a"]), b=float(cell["b"]),
                     mu_deg=float(cell["mu_deg"]), plant=args.plant, primitives=primitives,
                     rotation_deg=rotation, M=args.M, N=args.N, alternations=args.alternations,
                     max_steps=args.max_steps, strategy_file=args.strategy, jsonl=args.jsonl,
                     frames=frames, on_violation=args.on_violation,
                     recovery=None if args.recovery is None else tuple(
                         k.strip() for k in args.recovery.split(",") if k.strip()),
                     a5_contract=not args.no_a5_contract,
                     grasp_select=args.grasp_select, hand=args.hand,
                     paper_settings=args.paper_settings)


def _sectors(visited: list[int]) -> str:
    """Sector indices as ranges: ``[0, 1, 2, 5]`` -> ``0-2, 5`` (``N`` may be 256)."""
    spans: list[list[int]] = []
    for t in sorted(set(visited)):
        if spans and t == spans[-1][1] + 1:
            spans[-1][1] = t
        else:
            spans.append([t, t])
    text = ", ".join(f"{lo}" if lo == hi else f"{lo}-{hi}" for lo, hi in spans)
    return f"{len(set(visited))} ({text or 'none'})"


class _Progress:
    """A line on stderr per grasp switch (net rotation done and to go, wall time), so a run
    of a minute is never silent; stdout keeps only the result (and stays JSON with --json).
    While a stage or a switch takes longer (a viability kernel built from scratch, a slow
    pybullet switch), :meth:`run` repeats the last line every 5 s from a heartbeat."""

    def __init__(self, rotation_deg: float, controller: str) -> None:
        self.goal = abs(rotation_deg) if controller == "gait_controller" else None
        self.switches = 0
        self.t0 = time.perf_counter()
        self.status = StatusLines(sys.stderr, every_s=5.0)

    def start(self, cfg: Any) -> None:
        self.t0 = time.perf_counter()
        self.status.say(f"gaitopt run: {cfg.controller} on a = {cfg.a} m, b = {cfg.b} m, mu = "
                        f"{cfg.mu_deg} deg, plant {cfg.plant}, primitives {cfg.primitives}")

    def stage(self, what: str) -> None:
        self.status.say(f"  preparing: {what} ({time.perf_counter() - self.t0:.1f} s)")

    def run(self, cfg: Any) -> Any:
        """:func:`gaitopt.sim.api.run` of ``cfg`` with this progress, under a heartbeat."""
        from gaitopt.sim.api import run

        with Heartbeat(self.status.refresh):
            return run(cfg, progress=self, stage=self.stage)

    def __call__(self, rec: Any, step: Any) -> None:
        if not rec.steps[:-1]:
            self.status.say(f"  running: first strategy step after "
                            f"{time.perf_counter() - self.t0:.1f} s of preparation")
        if rec.grasp_switches == self.switches:
            return
        self.switches = rec.grasp_switches
        done = abs(rec.net_rotation_deg)
        togo = f", {max(0.0, self.goal - done):.1f} to go" if self.goal is not None else ""
        self.status.say(f"  step {step.step}: grasp switch {rec.grasp_switches}, rotation "
                        f"{done:.1f} deg{togo} ({time.perf_counter() - self.t0:.1f} s)")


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
    if s.get("recoveries"):
        lat = [r["latency_ms"] for r in s["recoveries"]]
        lines.append(f"  recoveries: {s['recovery_counts']}; latency {min(lat):.1f}-"
                     f"{max(lat):.1f} ms")
    if cfg["controller"] == "gait_planner_2":
        lines.append(f"  alternations t1 -> t3 -> t1: {s['alternations']}; sectors visited: "
                     f"{_sectors(s['visited_sectors'])}")
    if cfg["controller"] == "gait_planner_1":
        lines.append(f"  sectors visited: {_sectors(s['visited_sectors'])}")
    for f in s["primitive_failures"]:
        lines.append(f"  primitive failure at step {f['step']}: {f['primitive']}: {f['detail']}")
    if s["error"]:
        lines.append(f"  error: {s['error']}")
    lines.append(f"  stop: {s['stop_reason']}; works: {'yes' if s['works'] else 'no'}")
    if frames:
        lines.append(f"  wrote: {frames}")
    return "\n".join(lines)


def _failed_cell(message: str) -> dict[str, Any]:
    return {"works": False, "net_rotation_deg": 0.0, "sim_seconds": 0.0, "wall_seconds": 0.0,
            "dropped": False, "max_center_drift_m": 0.0, "grasp_switches": 0,
            "stop_reason": "could not start", "assumption_violations": [],
            "primitive_failures": [], "error": message}


def _no_start(cfg: Any, err: NoStartGrasp) -> dict[str, Any]:
    """The record of a run that cannot start (no start grasp): it does not work, and why."""
    return {**_failed_cell(str(err)), "stop_reason": "no start grasp", "config": cfg.to_dict()}


def _table2(args: argparse.Namespace) -> int:
    from gaitopt.sim.api import RunConfig, paper_settings_used, table2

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
                        cfg = _config(args, cell, prim, rotation)
                        progress = _Progress(rotation, args.controller)
                        progress.start(cfg)
                        results[key] = progress.run(cfg).summary()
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


def _batches(args: argparse.Namespace, cells: list[dict[str, Any]], rotation: float) -> int:
    """``--seeds K``: a seeded batch per cell (:func:`gaitopt.sim.api.run_batch`), a line per
    run on stderr as it ends and the batch verdict per cell (or the batches as JSON)."""
    from gaitopt.sim.api import run_batch

    if isinstance(args.seeds, bool) or args.seeds < 1:
        raise InputError("--seeds", args.seeds, "must be an integer >= 1", "gaitopt run")
    out = []
    for cell in cells:
        config = _config(args, cell, args.primitives, rotation)

        def line(k: int, s: dict[str, Any]) -> None:
            print(f"  seed {k}: {s['net_rotation_deg']:.1f} deg, {s['grasp_switches']} "
                  f"switches, {'dropped' if s['dropped'] else 'kept'}, "
                  f"{'works' if s['works'] else 'stop: ' + str(s['stop_reason'])} "
                  f"({s['wall_seconds']:.0f} s)", file=sys.stderr, flush=True)

        batch = run_batch(config, int(args.seeds), progress=line)
        batch["cell"] = {k: cell.get(k) for k in ("row", "cell", "a", "b", "mu_deg")}
        out.append(batch)
        if not args.json:
            print(f"a = {cell['a']} m, b = {cell['b']} m, mu = {cell['mu_deg']} deg, "
                  f"{args.plant}, {args.primitives}: {batch['works_runs']} of "
                  f"{batch['seeds']} runs reach {rotation:.0f} deg with no drop "
                  f"({batch['dropped_runs']} dropped): "
                  f"{'works' if batch['works'] else 'does not work'}")
    if args.json:
        print(json.dumps(out[0] if len(out) == 1 else out, indent=2))
    return 0 if all(b["works"] for b in out) else 1


def main(args: argparse.Namespace) -> int:
    _check_args(args)

    if args.table2:
        return _table2(args)
    cells = _cells(args)
    rotation = args.rotation if args.rotation is not None else 360.0
    # the main job (no object given, no other output asked for) writes the default frames
    main_job = args.row is None and args.a is None and not args.json and not args.gif
    frames = args.frames if args.frames is not None else (DEFAULT_FRAMES if main_job else None)
    configs = [_config(args, cell, args.primitives, rotation, bool(frames or args.gif))
               for cell in cells]
    for cfg in configs:  # every run's settings are checked before the first one starts
        cfg.validate("gaitopt run")
    if args.seeds is not None:
        return _batches(args, cells, rotation)
    summaries = []
    all_ok = True
    for k, (cell, cfg) in enumerate(zip(cells, configs, strict=True)):
        progress = _Progress(rotation, args.controller)
        progress.start(cfg)
        try:
            rec = progress.run(cfg)
        except NoStartGrasp as err:
            all_ok = False
            s = _no_start(cfg, err)
            if args.json:
                summaries.append({**s, "table2": {"row": cell.get("row"),
                                                  "cell": cell.get("cell")}})
            else:
                print(f"{cfg.controller} on a = {cfg.a} m, b = {cfg.b} m, mu = {cfg.mu_deg} "
                      f"deg: cannot start: {err}\n  stop: no start grasp; works: no")
            continue
        suffix = "" if len(cells) == 1 else f"_{k + 1}"
        written = []
        if frames:
            from gaitopt.viz_run import draw_frames

            p = Path(frames)
            written.append(str(draw_frames(rec, p.with_name(p.stem + suffix + p.suffix))))
        if args.gif:
            from gaitopt.viz_run import draw_gif

            p = Path(args.gif)
            written.append(str(draw_gif(rec, p.with_name(p.stem + suffix + p.suffix))))
        s = rec.summary()
        all_ok = all_ok and bool(s["works"])
        if args.json:
            s["table2"] = {"row": cell.get("row"), "cell": cell.get("cell")}
            s["files"] = written
            summaries.append(s)
        else:
            print(_human(rec, cell, ", ".join(written)))
    if args.json:
        print(json.dumps(summaries[0] if len(summaries) == 1 else summaries, indent=2))
    return 0 if all_ok else 1
