"""Run a robustness campaign file: parallel, resumable, every run stored at once.

Runs every parameter set of the campaign FILE (TOML, see sims/README.md) that is not yet in the
result database, on local worker processes (default; one pybullet DIRECT client each) or on
Dask (--scheduler ADDRESS for a running scheduler, --dask-local K to start a local cluster of K
worker processes). Each finished run is committed to the SQLite database (--db) at once; a run
that raises, crashes its process or exceeds --timeout is stored as failed with its reason and
the campaign goes on; a run that uses up its CPU budget (--cpu-limit, cpu_limit_s) stops and is
stored as failed with what it achieved and cpu_limit_hit. Rerunning a killed campaign runs
only what is missing.

Progress goes to stderr, with --json too: a bar on a terminal; otherwise (a pipe, a log file)
a line at the start, a line every 8 s while the campaign runs (whether runs end or not, local
or Dask) and a last one.

--max-runs N and --stop-after S stop a campaign early on purpose (the runs it started are
stored); with the file's order = "shuffled" what is stored is then a uniform sample of the
cells. The command says how many runs are still missing.

The first line says how many of the campaign's stored runs worked (finished, reached the
goal, no assumption broken) and how many failed to finish (raised, crashed, timed out).

Exit codes: 0 campaign done or stopped by --max-runs/--stop-after (individual runs may not
have worked: see the first line and the rows), 1 with --fail-under FRACTION when fewer than
that fraction of the stored runs worked, 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

from gaitopt.campaign.expand import expand
from gaitopt.campaign.export import export
from gaitopt.campaign.run import run_campaign
from gaitopt.campaign.spec import CampaignSpec, load_campaign, override
from gaitopt.campaign.store import Store
from gaitopt.errors import InputError


def _positive_int(flag: str) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag}={text!r}: expected an integer") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{flag}={text!r}: must be >= 1")
        return v

    return parse


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="campaign file (TOML)")
    parser.add_argument("--workers", type=_positive_int("--workers"),
                        default=os.cpu_count() or 1, metavar="K",
                        help="local worker processes (default: one per core, here "
                        f"{os.cpu_count() or 1})")
    dist = parser.add_mutually_exclusive_group()
    dist.add_argument("--scheduler", metavar="ADDRESS",
                      help="run on a running Dask scheduler (e.g. tcp://10.0.0.1:8786)")
    dist.add_argument("--dask-local", type=_positive_int("--dask-local"), metavar="K",
                      help="start a local Dask cluster of K worker processes and run on it")
    parser.add_argument("--db", metavar="FILE",
                        help="SQLite result database (default: ./<FILE stem>.db)")
    parser.add_argument("--set", action="append", default=[], metavar="AXIS=VALUE",
                        help="fix an axis for this invocation (e.g. --set plant=kinematic); "
                        "repeatable")
    parser.add_argument("--timeout", type=float, metavar="S",
                        help="per-run wall-clock limit in seconds, the worker is killed "
                        "(overrides timeout_s)")
    parser.add_argument("--cpu-limit", type=float, metavar="S",
                        help="per-run CPU budget in seconds, the run stops and keeps what it "
                        "achieved (overrides cpu_limit_s)")
    parser.add_argument("--max-runs", type=_positive_int("--max-runs"), metavar="N",
                        help="run at most N of the missing runs (in execution order), then "
                        "stop; rerun to continue")
    parser.add_argument("--stop-after", type=float, metavar="S",
                        help="start no run after S seconds of wall time (runs in flight "
                        "finish); rerun to continue")
    parser.add_argument("--retry-failed", action="store_true",
                        help="rerun runs stored as failed (successful runs are never rerun)")
    parser.add_argument("--export", metavar="FILE.csv|FILE.parquet",
                        help="also write all rows of the campaign to CSV or Parquet")
    parser.add_argument("--log", metavar="FILE",
                        help="where local workers' stderr goes (default: <db>.log)")
    parser.add_argument("--dry-run", action="store_true",
                        help="list the runs and how many are already stored; run nothing")
    parser.add_argument("--json", action="store_true",
                        help='print {"rows": [...], "summary": {...}} on stdout, one row per '
                        "run (progress stays on stderr)")
    parser.add_argument("--fail-under", type=_fraction, metavar="FRACTION",
                        help="exit 1 when fewer than this fraction (0..1) of the campaign's "
                        "stored runs worked (for scripts)")


def _fraction(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--fail-under={text!r}: expected a number") from None
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"--fail-under={text!r}: must be in [0, 1]")
    return v


def main(args: argparse.Namespace) -> int:
    spec = load_campaign(args.file)
    if args.set:
        spec = override(spec, args.set)
    db = Path(args.db) if args.db else Path.cwd() / (Path(args.file).stem + ".db")
    if args.timeout is not None and not args.timeout > 0:
        raise InputError("--timeout", args.timeout, "must be > 0 seconds")
    if args.cpu_limit is not None and not args.cpu_limit > 0:
        raise InputError("--cpu-limit", args.cpu_limit, "must be > 0 seconds")
    if args.stop_after is not None and not args.stop_after > 0:
        raise InputError("--stop-after", args.stop_after, "must be > 0 seconds")
    if args.dry_run:
        return _dry_run(spec, db, args.json)
    log_path = Path(args.log) if args.log else Path(str(db) + ".log")
    try:
        log = open(log_path, "a", encoding="utf-8")
    except OSError as exc:
        raise InputError("--log", str(log_path), f"cannot open: {exc}") from None
    try:
        summary = run_campaign(
            spec, db, workers=args.workers, scheduler=args.scheduler,
            dask_local=args.dask_local, timeout_s=args.timeout, cpu_limit_s=args.cpu_limit,
            max_runs=args.max_runs, stop_after_s=args.stop_after,
            retry_failed=args.retry_failed, progress=None, log=log,
        )
    finally:
        log.close()
    if args.export:
        export(summary.rows, args.export)
    n_worked = sum(bool(r["works"]) for r in summary.rows)
    n_stored = len(summary.rows)
    below = (args.fail_under is not None
             and (n_worked < args.fail_under * n_stored if n_stored else args.fail_under > 0))
    rc = 1 if below else 0
    if args.json:
        json.dump({"rows": summary.rows, "summary": {
            "campaign": summary.name, "db": summary.db, "n_runs": summary.n_runs,
            "n_skipped": summary.n_skipped, "n_ran": summary.n_ran,
            "n_failed": summary.n_failed, "n_missing": summary.n_missing,
            "n_worked": n_worked, "n_stored": n_stored}}, sys.stdout)
        sys.stdout.write("\n")
        return rc
    print(f"campaign {summary.name}: {n_worked} of {n_stored} stored runs worked; "
          f"{summary.n_runs} runs ({summary.n_skipped} already stored, {summary.n_ran} run now, "
          f"{summary.n_failed} of them failed to finish); db {summary.db}")
    if summary.n_missing:
        print(f"  {summary.n_missing} runs still missing: rerun the same command to run them")
    works: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for r in summary.rows:
        w = works[str(r.get("primitives", "all"))]
        w[0] += bool(r["works"])
        w[1] += 1
    for name, (ok, n) in sorted(works.items()):
        print(f"  primitives={name}: works in {ok}/{n} runs")
    if args.export:
        print(f"  rows exported to {args.export}")
    if below:
        print(f"  {n_worked} of {n_stored} runs worked, under --fail-under {args.fail_under:g}: "
              "exit 1")
    return rc


def _dry_run(spec: CampaignSpec, db: Path, as_json: bool) -> int:
    runs = expand(spec)
    done: set[str] = set()
    if db.exists():
        with Store(db, create=False) as store:
            done = store.done_keys(r.key for r in runs)
    if as_json:
        json.dump({"runs": [{"index": r.index, "key": r.key, "stored": r.key in done,
                             **r.params} for r in runs]}, sys.stdout)
        sys.stdout.write("\n")
        return 0
    print(f"campaign {spec.name}: {len(runs)} runs, {len(done)} already stored in {db}, "
          f"{len(runs) - len(done)} to run")
    for r in runs[:10]:
        mark = "done" if r.key in done else "todo"
        print(f"  #{r.index} {r.key} {mark} " + " ".join(f"{k}={v}" for k, v in r.params.items()))
    if len(runs) > 10:
        print(f"  ... {len(runs) - 10} more")
    return 0
