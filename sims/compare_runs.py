"""Record a closed-loop run, or compare two recorded runs step by step.

A speed change to the primitives must leave the run itself alone: the same strategy steps,
the same grasps (every Grasp Select's finger and landing point), the same object angles, the
same end. This script checks exactly that on the run records (the JSON lines that
``gaitopt run --jsonl`` and ``RunConfig.jsonl`` write).

    python sims/compare_runs.py record OUT.jsonl [--row 1] [--plant kinematic]
        [--primitives ours] [--rotation 360]
    python sims/compare_runs.py compare BEFORE.jsonl AFTER.jsonl [--tol-deg 1e-6]
    python sims/compare_runs.py compare-db BEFORE.db AFTER.db [--tol-deg 1e-6]

``record`` runs the configuration ``gaitopt bench gait`` times (Table II cell, plant,
primitive set, rotation goal; frames off) and writes its record. ``compare`` prints the first
differing step and field, or that the runs are the same; exit code 0 same, 1 different.
``compare-db`` does the same on the summaries of two campaign databases (``gaitopt campaign
--db``): the runs with the same parameters in both must have the same status, success, grasp
switches, stop reason and rotation.

Compared per step: the strategy node and state, the mapped rule and primitive, the measured
propositions (``l_i``, contacts, sector), the notes (they name each grasp: ``grasp select:
finger 2 to u=5.515``, ``placed 2``, ``lifted 1``), and the object angle and pose to
``--tol-deg`` (deg, and the same number in metres for the position). Compared on the summary:
works, net rotation (to ``--tol-deg``), grasp switches, stop reason. Not compared, only
reported: the wall and simulated times (a Finger Move path of another shape with the same
ends takes another time to execute; in the kinematic plant nothing else depends on it).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

STEP_EXACT = ("node", "state", "rule", "primitive", "env_measured", "p_measured",
              "t_measured", "t_predicted", "notes")
SUMMARY_EXACT = ("works", "grasp_switches", "stop_reason", "steps", "dropped")


def load(path: str) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The step records and the summary of a run record (JSON lines)."""
    steps: list[dict[str, Any]] = []
    summary: dict[str, Any] = {}
    for n, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
        except json.JSONDecodeError as exc:
            raise SystemExit(f"{path}:{n}: not JSON ({exc})") from None
        if d.get("type") == "step":
            steps.append(d)
        elif d.get("type") == "summary":
            summary = d
    if not summary:
        raise SystemExit(f"{path}: no summary line (the run did not finish)")
    return steps, summary


def compare(a: str, b: str, tol: float) -> list[str]:
    """The differences between the runs recorded in ``a`` and ``b`` (empty: the same run)."""
    sa, ma = load(a)
    sb, mb = load(b)
    out: list[str] = []
    for k in SUMMARY_EXACT:
        if ma.get(k) != mb.get(k):
            out.append(f"summary {k}: {ma.get(k)!r} != {mb.get(k)!r}")
    if abs(float(ma["net_rotation_deg"]) - float(mb["net_rotation_deg"])) > tol:
        out.append(f"summary net_rotation_deg: {ma['net_rotation_deg']} != "
                   f"{mb['net_rotation_deg']}")
    for x, y in zip(sa, sb, strict=False):
        for k in STEP_EXACT:
            if x.get(k) != y.get(k):
                out.append(f"step {x['step']} {k}: {x.get(k)!r} != {y.get(k)!r}")
        if abs(float(x["phi_deg"]) - float(y["phi_deg"])) > tol:
            out.append(f"step {x['step']} phi_deg: {x['phi_deg']} != {y['phi_deg']}")
        if any(abs(float(p) - float(q)) > tol for p, q in zip(x["pose"], y["pose"], strict=True)):
            out.append(f"step {x['step']} pose: {x['pose']} != {y['pose']}")
        if out:
            break  # later steps follow from the first difference
    if len(sa) != len(sb) and not out:
        out.append(f"steps: {len(sa)} != {len(sb)}")
    return out


def compare_db(a: str, b: str, tol: float) -> tuple[list[str], dict[str, Any]]:
    """Compare the runs two campaign databases have in common (same parameters): status,
    works, grasp switches, stop reason, net rotation (to ``tol`` deg). Returns the differences
    and the totals (runs, works, CPU and elapsed seconds of each side)."""
    import sqlite3

    def rows(path: str) -> dict[str, dict[str, Any]]:
        if not Path(path).is_file():
            raise SystemExit(f"{path}: no such database")
        con = sqlite3.connect(path)
        try:
            out = {}
            for key, params, status, reason, result, elapsed, cpu in con.execute(
                    "select key, params, status, reason, result, elapsed_s, cpu_s from runs"):
                res = json.loads(result) if result and result != "None" else {}
                out[key] = {"params": params, "status": status, "reason": reason,
                            "works": bool(res.get("works")), "elapsed": float(elapsed or 0),
                            "cpu": float(cpu or 0), "res": res}
            return out
        finally:
            con.close()

    ra, rb = rows(a), rows(b)
    common = sorted(set(ra) & set(rb))
    diffs: list[str] = []
    for k in common:
        x, y = ra[k], rb[k]
        for f in ("status", "works"):
            if x[f] != y[f]:
                diffs.append(f"{x['params']}: {f} {x[f]!r} != {y[f]!r} "
                             f"({x['reason']!r} / {y['reason']!r})")
        for f in ("grasp_switches", "stop_reason"):
            if x["res"].get(f) != y["res"].get(f):
                diffs.append(f"{x['params']}: {f} {x['res'].get(f)!r} != {y['res'].get(f)!r}")
        ra_, rb_ = x["res"].get("net_rotation_deg"), y["res"].get("net_rotation_deg")
        if (ra_ is None) != (rb_ is None) or (ra_ is not None and abs(ra_ - rb_) > tol):
            diffs.append(f"{x['params']}: net_rotation_deg {ra_} != {rb_}")
    tot = {side: {"runs": len(common), "works": sum(r[k]["works"] for k in common),
                  "cpu_s": sum(r[k]["cpu"] for k in common),
                  "elapsed_s": sum(r[k]["elapsed"] for k in common)}
           for side, r in (("before", ra), ("after", rb))}
    return diffs, tot


def record(args: argparse.Namespace) -> int:
    from gaitopt.sim.api import RunConfig, row_cells, run

    cell = row_cells(args.row)[0]
    out = Path(args.out)
    if out.exists():
        out.unlink()
    cfg = RunConfig(a=cell["a"], b=cell["b"], mu_deg=cell["mu_deg"], plant=args.plant,
                    primitives=args.primitives, rotation_deg=args.rotation, frames=False,
                    jsonl=str(out))
    rec = run(cfg)
    s = rec.summary()
    print(f"recorded {out}: {len(rec.steps)} steps, {s['grasp_switches']} switches, "
          f"{s['net_rotation_deg']:.3f} deg, {s['stop_reason']}, wall {rec.wall_seconds:.2f} s")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record", help="run the bench gait configuration and write its record")
    r.add_argument("out", metavar="OUT.jsonl")
    r.add_argument("--row", default="1", metavar="K[.J]")
    r.add_argument("--plant", default="kinematic", choices=["kinematic", "pybullet"])
    r.add_argument("--primitives", default="ours", choices=["ours", "paper"])
    r.add_argument("--rotation", type=float, default=360.0, metavar="DEG")
    c = sub.add_parser("compare", help="compare two run records")
    c.add_argument("before", metavar="BEFORE.jsonl")
    c.add_argument("after", metavar="AFTER.jsonl")
    c.add_argument("--tol-deg", type=float, default=1e-6)
    d = sub.add_parser("compare-db", help="compare the common runs of two campaign databases")
    d.add_argument("before", metavar="BEFORE.db")
    d.add_argument("after", metavar="AFTER.db")
    d.add_argument("--tol-deg", type=float, default=1e-6)
    args = ap.parse_args(argv)
    if args.cmd == "record":
        return record(args)
    if args.cmd == "compare-db":
        diffs, tot = compare_db(args.before, args.after, args.tol_deg)
        for side, t in tot.items():
            print(f"{side + ':':7} {t['runs']} common runs, {t['works']} work, CPU "
                  f"{t['cpu_s']:.1f} s, run time {t['elapsed_s']:.1f} s (sum over runs)")
        if diffs:
            print("DIFFERENT:")
            for x in diffs:
                print("  " + x)
            return 1
        print("same outcomes: status, works, switches, stop reason and rotation of every run")
        return 0
    diffs = compare(args.before, args.after, args.tol_deg)
    sa, ma = load(args.before)
    sb, mb = load(args.after)
    print(f"before: {len(sa)} steps, {ma['grasp_switches']} switches, "
          f"{ma['net_rotation_deg']:.6f} deg, sim {ma['sim_seconds']:.3f} s, "
          f"wall {ma['wall_seconds']:.2f} s")
    print(f"after:  {len(sb)} steps, {mb['grasp_switches']} switches, "
          f"{mb['net_rotation_deg']:.6f} deg, sim {mb['sim_seconds']:.3f} s, "
          f"wall {mb['wall_seconds']:.2f} s")
    if diffs:
        print("DIFFERENT:")
        for d in diffs:
            print("  " + d)
        return 1
    print("same run: same steps, grasps, object angles and end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
