"""Benchmark closed-loop gaiting: wall time per 360 deg of net rotation, all planning included.

For each plant (``kinematic``, ``pybullet`` DIRECT; ``--plant`` picks one or ``both``, the
default) and each primitive set (``paper`` and ``ours``) the Gait Controller runs the chosen
Table II cell (default row 1: mu = 45 deg, a = .06 m, b = 1.3a) until the requested rotation
(default 360 deg) or until the run stops. The figure is ``wall * 360 / |net rotation|`` with
``wall`` the whole :func:`gaitopt.sim.api.run` call: everything the run does is in it (building
the primitives and the grasp database, the start configuration, strategy steps, Manipulate
integration, Grasp Select, Finger Move with its NLP builds and fcl checks, the simulation).
Strategy synthesis is done once per process before the clock starts and reported separately.

The split: the primitive set and the plant are wrapped in timing proxies (the run itself is
unchanged), so ``manipulate_s``, ``grasp_select_s`` (including the start configuration's
first-switch check), ``finger_move_s`` (place and lift: NLP builds, IPOPT, fcl), ``plant_s``
(reset and execute) and ``executor_s`` (the rest: strategy steps, measurement, monitor, record,
frames, setup) add up to ``wall_seconds``. ``finger_move_builds`` counts the casadi NLPs built
in the run (a one-time cost per hand, object and process: a second run in the same process,
e.g. in a campaign worker, reuses them).

Same-run ratio: ``ours_over_paper`` is the ratio of the per-360 figures of the two primitive
sets on the same plant in this process. A run that stops early (primitive failure, drop) is
reported with its rotation and reason; its per-360 figure is then an extrapolation and is
marked as such. Timings are wall-clock, printed, never asserted.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from gaitopt.errors import GaitoptError

#: proxied method -> split bucket
#: (``kernel_viable_states`` builds the ``ours_viable`` kernel, Grasp Select's precomputation:
#: about 2 s per run, which used to land in ``executor_s``)
PRIM_BUCKETS = {"manipulate": "manipulate_s", "grasp_select": "grasp_select_s",
                "has_margin_target": "grasp_select_s", "kernel_viable_states": "grasp_select_s",
                "place": "finger_move_s", "lift": "finger_move_s"}
PLANT_BUCKETS = {"reset": "plant_s", "execute": "plant_s"}
BUCKETS = ("manipulate_s", "grasp_select_s", "finger_move_s", "plant_s")


class Timed:
    """Delegates every attribute to ``inner``; the methods named in ``buckets`` add their wall
    time (s) to ``clock[buckets[name]]`` and count their calls in ``calls[name]``."""

    def __init__(self, inner: Any, buckets: dict[str, str], clock: dict[str, float],
                 calls: dict[str, int] | None = None) -> None:
        self._inner, self._buckets, self._clock = inner, buckets, clock
        self._calls = {} if calls is None else calls

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._inner, name)
        key = self._buckets.get(name)
        if key is None or not callable(attr):
            return attr

        def timed(*args: Any, **kwargs: Any) -> Any:
            t0, c0 = time.perf_counter(), time.process_time()
            self._calls[name] = self._calls.get(name, 0) + 1
            try:
                return attr(*args, **kwargs)
            finally:
                self._clock[key] += time.perf_counter() - t0
                cpu_key = "cpu_" + key
                self._clock[cpu_key] = self._clock.get(cpu_key, 0.0) + time.process_time() - c0

        return timed


@contextmanager
def timing_proxies(clock: dict[str, float], plants: list[Any] | None = None,
                   calls: dict[str, int] | None = None) -> Iterator[None]:
    """Within the block, the primitive sets and plants that :func:`gaitopt.sim.api.run` makes
    are wrapped in :class:`Timed` proxies feeding ``clock`` (and the primitives' call counts
    ``calls``); the plants made are appended to ``plants``."""
    if plants is None:
        plants = []
    import gaitopt.sim.api as api
    import gaitopt.sim.prims as prims

    make_prims: Callable[..., Any] = prims.make_primitives
    make_plant: Callable[..., Any] = api.make_plant

    def timed_prims(*args: Any, **kwargs: Any) -> Any:
        return Timed(make_prims(*args, **kwargs), PRIM_BUCKETS, clock, calls)

    def timed_plant(*args: Any, **kwargs: Any) -> Any:
        plant = make_plant(*args, **kwargs)
        plants.append(plant)
        return Timed(plant, PLANT_BUCKETS, clock)

    prims.make_primitives = timed_prims
    api.make_plant = timed_plant
    try:
        yield
    finally:
        prims.make_primitives = make_prims
        api.make_plant = make_plant


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--row", default="1", metavar="K[.J]", help="Table II cell (default 1)")
    parser.add_argument("--plant", default="both", choices=["both", "kinematic", "pybullet"])
    parser.add_argument("--primitives", default="both", choices=["both", "ours", "paper"])
    parser.add_argument("--rotation", type=float, default=360.0, metavar="DEG")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--profile", default=None, metavar="FILE.prof",
                        help="write a cProfile of the run (one file per plant and primitive set "
                             "when there are several: FILE-plant-prims.prof) and print its top "
                             "functions by cumulative time to stderr; read it with "
                             "`python -m pstats FILE.prof`")


def _switch_lines(label: str, every: int = 5) -> Callable[[Any, Any], None]:
    """A progress callback for ``api.run``: a stderr line every ``every`` grasp switches (a
    pybullet run of 360 deg takes minutes); the per-step cost is one comparison."""
    seen = [0]
    print(f"  running {label}", file=sys.stderr, flush=True)

    def show(rec: Any, _step: Any) -> None:
        if rec.grasp_switches >= seen[0] + every:
            seen[0] = rec.grasp_switches
            print(f"  {label}: {rec.grasp_switches} grasp switches, "
                  f"{abs(rec.net_rotation_deg):.0f} deg", file=sys.stderr, flush=True)

    return show


def bench_one(cell: dict[str, Any], plant: str, prim: str, rotation: float,
              profile: str | None = None) -> dict[str, Any]:
    """One timed run (see the module docstring); the figures of one primitive set on one
    plant. ``profile``: a file to write the run's cProfile to (the profiler's overhead is then
    in the figures)."""
    from gaitopt.primitives import finger_move
    from gaitopt.sim.api import RunConfig, run

    cfg = RunConfig(a=cell["a"], b=cell["b"], mu_deg=cell["mu_deg"], plant=plant,
                    primitives=prim, rotation_deg=rotation, frames=False)
    clock = dict.fromkeys(BUCKETS, 0.0)
    plants: list[Any] = []
    builds0 = finger_move.nlp_builds()
    solves0 = finger_move.solve_counts()
    calls: dict[str, int] = {}
    prof = cProfile.Profile() if profile else None
    t1, c1 = time.perf_counter(), time.process_time()
    try:
        with timing_proxies(clock, plants, calls):
            if prof is not None:
                prof.enable()
            try:
                s = run(cfg, progress=_switch_lines(f"{plant} {prim}"),
                        stage=lambda what: print(f"    preparing: {what}", file=sys.stderr,
                                                 flush=True)).summary()
            finally:
                if prof is not None:
                    prof.disable()
    except GaitoptError as exc:  # e.g. a primitive set that is not there
        return {"error": f"{type(exc).__name__}: {exc}"}
    wall, cpu = time.perf_counter() - t1, time.process_time() - c1
    if prof is not None and profile:
        prof.dump_stats(profile)
        print(f"  cProfile of {plant} {prim} written to {profile}; top 25 by cumulative time:",
              file=sys.stderr)
        pstats.Stats(prof, stream=sys.stderr).sort_stats("cumulative").print_stats(25)
    rot = abs(float(s["net_rotation_deg"]))
    split = {k: float(clock[k]) for k in BUCKETS}
    split["executor_s"] = wall - sum(split.values())
    # the same split in process CPU time (on a shared machine wall time includes waiting)
    split_cpu = {k: float(clock.get("cpu_" + k, 0.0)) for k in BUCKETS}
    split_cpu["executor_s"] = cpu - sum(split_cpu.values())
    # the plant's time: Bullet's stepping (physics) and the rest (the grasp controllers);
    # the kinematic plant has no physics
    split["physics_s"] = float(sum(getattr(p, "physics_seconds", 0.0) for p in plants))
    split["control_s"] = split["plant_s"] - split["physics_s"]
    solves = {k: v - solves0[k] for k, v in finger_move.solve_counts().items()}
    sw = max(int(s["grasp_switches"]), 1)
    fm_calls = calls.get("place", 0) + calls.get("lift", 0)
    n_sol = int(solves["solves"])
    finger_moves = {
        "calls": fm_calls, "calls_per_switch": fm_calls / sw,
        "ms_per_call": 1e3 * split["finger_move_s"] / fm_calls if fm_calls else None,
        "nlp_solves": n_sol, "solves_per_switch": n_sol / sw,
        "ms_per_solve": solves["wall_ms"] / n_sol if n_sol else None,
        "cpu_ms_per_solve": solves["cpu_ms"] / n_sol if n_sol else None,
        "iters_per_solve": solves["iters"] / n_sol if n_sol else None,
    }
    return {
        "wall_seconds": wall,
        "cpu_seconds": cpu,
        "split_cpu": split_cpu,
        "finger_move": finger_moves,
        "calls": calls,
        "net_rotation_deg": s["net_rotation_deg"],
        "seconds_per_360_deg": wall * 360.0 / rot if rot > 0 else None,
        "extrapolated": rot < abs(rotation) - 1e-6,
        "split": split,
        "finger_move_builds": finger_move.nlp_builds() - builds0,
        "sim_seconds": s["sim_seconds"],
        "grasp_switches": s["grasp_switches"],
        "works": s["works"],
        "stop_reason": s["stop_reason"],
    }


def main(args: argparse.Namespace) -> int:
    from gaitopt.sim.api import row_cells, strategy_table

    cell = row_cells(args.row)[0]
    t0 = time.perf_counter()
    strategy_table("gait_controller", M=3)
    synth_s = time.perf_counter() - t0
    plants = ["kinematic", "pybullet"] if args.plant == "both" else [args.plant]
    prims = ["paper", "ours"] if args.primitives == "both" else [args.primitives]
    out: dict[str, Any] = {"row": args.row, "a": cell["a"], "b": cell["b"],
                           "mu_deg": cell["mu_deg"], "rotation_goal_deg": args.rotation,
                           "synthesis_seconds": synth_s, "plants": {}}
    def profile_file(plant: str, prim: str) -> str | None:
        if not args.profile or len(plants) * len(prims) == 1:
            return args.profile
        stem, dot, ext = args.profile.rpartition(".")
        return f"{stem}-{plant}-{prim}.{ext}" if dot else f"{args.profile}-{plant}-{prim}"

    for plant in plants:
        runs = {prim: bench_one(cell, plant, prim, args.rotation, profile_file(plant, prim))
                for prim in prims}
        o, p = (runs.get(k, {}).get("seconds_per_360_deg") for k in ("ours", "paper"))
        out["plants"][plant] = {"primitives": runs,
                                "ours_over_paper": o / p if o and p else None}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print_text(out)
    return 0


def print_text(out: dict[str, Any]) -> None:
    """The human summary of a benchmark result (the ``--json`` object)."""
    print(f"gait benchmark: Gait Controller, Table II {out['row']} (mu = {out['mu_deg']} deg, "
          f"a = {out['a']} m, b = {out['b']} m), goal {out['rotation_goal_deg']} deg; "
          f"synthesis {out['synthesis_seconds']:.3f} s (once, not in the figures)")
    print(f"{'plant':>9} {'prims':>6} {'s / 360':>8} {'wall s':>7} {'rot deg':>8} {'sw':>3} "
          f"{'manip':>6} {'grasp':>6} {'fmove':>6} {'phys':>6} {'ctrl':>6} {'exec':>6} "
          f"{'NLPs':>4}  stop")
    extrap = False
    for plant, d in out["plants"].items():
        for prim, r in d["primitives"].items():
            if "error" in r:
                print(f"{plant:>9} {prim:>6}  error: {r['error']}")
                continue
            per = "n/a" if r["seconds_per_360_deg"] is None else f"{r['seconds_per_360_deg']:.2f}"
            mark = "*" if r["extrapolated"] else " "
            extrap |= bool(r["extrapolated"])
            sp = r["split"]
            print(f"{plant:>9} {prim:>6} {per:>7}{mark} {r['wall_seconds']:7.2f} "
                  f"{r['net_rotation_deg']:8.1f} {r['grasp_switches']:3d} "
                  f"{sp['manipulate_s']:6.2f} {sp['grasp_select_s']:6.2f} "
                  f"{sp['finger_move_s']:6.2f} {sp['physics_s']:6.2f} {sp['control_s']:6.2f} "
                  f"{sp['executor_s']:6.2f} "
                  f"{r['finger_move_builds']:4d}  {r['stop_reason']}")
            fm = r.get("finger_move", {})
            if fm.get("calls"):
                per_solve = ("" if fm["ms_per_solve"] is None else
                             f", {fm['nlp_solves']} NLP solves ({fm['solves_per_switch']:.2f} "
                             f"per switch, {fm['ms_per_solve']:.1f} ms wall / "
                             f"{fm['cpu_ms_per_solve']:.1f} ms CPU per solve, "
                             f"{fm['iters_per_solve']:.1f} IPOPT iterations)")
                sc = r["split_cpu"]
                print(f"{'':>9} {'(CPU)':>6} {'':>8} {r['cpu_seconds']:7.2f} {'':>8} {'':>3} "
                      f"{sc['manipulate_s']:6.2f} {sc['grasp_select_s']:6.2f} "
                      f"{sc['finger_move_s']:6.2f} {'':>6} {sc['plant_s']:6.2f} "
                      f"{sc['executor_s']:6.2f}")
                print(f"{'':>9} {'':>6}  Finger Move: "
                      f"{fm['calls']} calls ({fm['calls_per_switch']:.2f} per switch, "
                      f"{fm['ms_per_call']:.1f} ms per call){per_solve}")
        if d["ours_over_paper"] is not None:
            print(f"{plant:>9}  ours / paper (s per 360 deg, same run): "
                  f"{d['ours_over_paper']:.2f}")
    print("split columns in seconds: Manipulate, Grasp Select, Finger Move, physics (Bullet's "
          "stepping), control (the plant's controllers), executor and setup; NLPs: casadi "
          "Finger Move NLPs built in the run; the (CPU) line: the same split in process CPU "
          "seconds (ctrl: the whole plant), which waiting on a shared machine does not inflate")
    if extrap:
        print("* the run stopped before the goal: the figure is extrapolated from the rotation "
              "reached")
