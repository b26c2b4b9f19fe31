"""Campaign throughput: runs per second with 2 local workers against 1, measured in one go.

Both campaigns run the same runs end to end through `gaitopt campaign`'s machinery (worker
processes, SQLite store, one commit per run), each into a fresh database, so worker start-up
and storage are included. The default workload is a CPU-bound synthetic run (single-threaded
numpy, about --work CPU seconds each, calibrated on this machine first); `--runner gait` uses the
real closed-loop gait runner on Table II cells with the kinematic plant instead. Target: the
2-worker throughput is at least 1.7x the 1-worker one on 2 idle cores. The load average is
printed, and the average number of cores the workers actually got (their CPU time over the
wall time), because other processes on the machine change the figure.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from gaitopt.campaign.run import run_campaign
from gaitopt.campaign.spec import CampaignSpec
from gaitopt.campaign.table2 import table2_cells
from gaitopt.errors import InputError

_UNITS_ENV = "GAITOPT_BENCH_UNITS"


def _unit(rng: np.random.Generator) -> float:
    # a fixed slice of single-threaded work: small dense algebra, like a planner's inner loop
    m = rng.standard_normal((24, 24))
    s = m @ m.T + 24.0 * np.eye(24)
    return float(np.linalg.cholesky(s)[-1, -1])


def cpu_run(config: dict[str, Any]) -> dict[str, Any]:
    """Synthetic CPU-bound run (benchmark workload, not a simulation): ``$GAITOPT_BENCH_UNITS``
    units of single-threaded numpy work seeded from ``config``; returns a payload with the
    ``gaitopt run --json`` fields (``works`` always True, the rest placeholders)."""
    units = int(os.environ.get(_UNITS_ENV, "2000"))
    digest = hashlib.sha256(json.dumps(config, sort_keys=True).encode()).digest()
    rng = np.random.default_rng(int.from_bytes(digest[:8], "little"))
    t0 = time.perf_counter()
    acc = 0.0
    for _ in range(units):
        acc += _unit(rng)
    return {"works": True, "net_rotation_deg": 0.0, "grasp_switches": 0, "dropped": False,
            "max_center_drift_m": 0.0, "wall_seconds": time.perf_counter() - t0,
            "sim_seconds": 0.0, "assumption_violations": [], "checksum": acc}


def _calibrate(work_s: float) -> int:
    # CPU time, not wall time: on a loaded machine wall time would under-size the work
    rng = np.random.default_rng(0)
    n = 200
    while True:
        t0 = time.process_time()
        for _ in range(n):
            _unit(rng)
        dt = time.process_time() - t0
        if dt > 0.2:
            return max(1, int(n * work_s / dt))
        n *= 2


def _spec(runner: str, runs: int) -> CampaignSpec:
    if runner == "gait":
        cells = [{"mu_deg": mu, "a": a, "b_over_a": ba} for mu, a, ba in table2_cells()]
        return CampaignSpec(name="bench-gait", runner="gait", cells=tuple(cells),
                            fixed={"controller": "gait_controller", "plant": "kinematic",
                                   "rotation_deg": 360.0, "primitives": "ours"},
                            file="<bench>")
    mus = tuple(float(15 + i) for i in range(runs))
    return CampaignSpec(name="bench-cpu", runner="gaitopt.bench.campaign:cpu_run",
                        grid={"mu_deg": mus}, file="<bench>")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=12, help="runs per campaign (default 12)")
    parser.add_argument("--work", type=float, default=0.5, metavar="S",
                        help="seconds of CPU work per synthetic run (default 0.5)")
    parser.add_argument("--runner", choices=("cpu", "gait"), default="cpu",
                        help="synthetic CPU-bound runs (default) or real kinematic gait runs")
    parser.add_argument("--repeat", type=int, default=2,
                        help="interleaved repeats; the best wall time of each counts (default 2)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")


def main(args: argparse.Namespace) -> int:
    if args.runs < 2 or args.repeat < 1 or not args.work > 0:
        raise InputError("--runs/--repeat/--work", (args.runs, args.repeat, args.work),
                         "need runs >= 2, repeat >= 1, work > 0")
    units = _calibrate(args.work) if args.runner == "cpu" else 0
    os.environ[_UNITS_ENV] = str(units)
    spec = _spec(args.runner, args.runs)
    figures: dict[str, Any] = {"runner": args.runner, "runs": 0, "cpu_count": os.cpu_count(),
                               "loadavg_before": list(os.getloadavg())}
    walls: dict[int, float] = {}
    cpu: dict[int, float] = {}
    with tempfile.TemporaryDirectory(prefix="gaitopt-bench-") as tmp:
        # interleaved repeats, best wall time of each: other load on the machine only slows
        # a campaign down, so the fastest repeat is the closest to the machine's capacity
        for rep in range(args.repeat):
            for k in (1, 2):
                print(f"  repeat {rep + 1} of {args.repeat}: {k} worker(s)", file=sys.stderr,
                      flush=True)
                ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                t0 = time.perf_counter()
                # the campaign's own progress on stderr (a bar, or a line every 8 s in a
                # pipe): one wake-up a second, nothing against runs of seconds on the workers
                summary = run_campaign(spec, Path(tmp) / f"w{k}-{rep}.db", workers=k,
                                       progress=None, log=subprocess.DEVNULL)
                wall = time.perf_counter() - t0
                ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                # CPU seconds the (reaped) workers got: below k x wall when others share cores
                used = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
                if k not in walls or wall < walls[k]:
                    walls[k], cpu[k] = wall, used
                figures["runs"] = summary.n_runs
                figures[f"failed_{k}"] = figures.get(f"failed_{k}", 0) + summary.n_failed
    n = figures["runs"]
    figures.update({
        "work_units": units, "repeat": args.repeat,
        "wall_s_1_worker": walls[1], "wall_s_2_workers": walls[2],
        "runs_per_s_1_worker": n / walls[1], "runs_per_s_2_workers": n / walls[2],
        "speedup_2_vs_1": walls[1] / walls[2], "target": 1.7,
        "worker_cpu_s_1": cpu[1], "worker_cpu_s_2": cpu[2],
        "cores_used_1": cpu[1] / walls[1], "cores_used_2": cpu[2] / walls[2],
        "loadavg_after": list(os.getloadavg()),
    })
    if args.json:
        print(json.dumps(figures))
        return 0
    print(f"campaign throughput, {n} {args.runner} runs per campaign, best of {args.repeat} "
          f"({os.cpu_count()} cores, load average before {figures['loadavg_before'][0]:.2f}, "
          f"after {figures['loadavg_after'][0]:.2f})")
    for k, label in ((1, "1 worker "), (2, "2 workers")):
        print(f"  {label}: {walls[k]:7.2f} s  {n / walls[k]:6.3f} runs/s  "
              f"(workers got {cpu[k] / walls[k]:.2f} cores on average)")
    print(f"  speed-up 2 vs 1: {walls[1] / walls[2]:.2f}x (target >= 1.7x)")
    return 0
