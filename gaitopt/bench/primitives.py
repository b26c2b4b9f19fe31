"""Benchmark the primitives: Grasp Select and Finger Move, ours against the paper's.

Grasp Select: limit states (a random FC grasp manipulated until exactly one finger is limited,
the third finger parked) drawn round-robin over the cells of Table II (mu 20-45 deg, a .06-.08 m,
b 1.0a-1.3a). For each, our selection and the paper's are made, and the rotation until the next
limit of the new grasp is *measured by Manipulate*. The best achievable is a brute force over a
grid of step ``--grid-deg`` of every FC target the auxiliary finger can be placed on (both elbow
branches): all candidates are ranked by the closed-form rotation (the exact kinematics
Manipulate integrates) and the ``--top`` best are measured by Manipulate; the best measured is
the reference. Printed: solve-time median / p95 (the LP alone for ours, the whole selection for
both), mean ratio to the brute-force best, fraction of states at >= 95 % of best, the ratio of
mean rotations ours / paper, and the gap between our predicted and achieved rotation.

Finger Move: limit states at mu 20 and 25 deg on every Table II geometry (a, b). For every
FC target on the grid, the paper's straight Cartesian trajectory from the parked auxiliary finger
is checked with fcl; the states where all of them collide are the *hard* states. In each state
our Finger Move places the auxiliary finger on our Grasp Select's choice (falling back to its
ranked alternatives); success means an fcl-verified path. The paper's success is its own Grasp
Select's choice reached by a straight line that fcl finds clear. Solve times of both movers
(place and lift) are reported twice: ``median_ms`` / ``p95_ms`` are the solver alone (ours: the
IPOPT solves of the call; the paper's: building its straight-line trajectory), ``call_*`` the
whole primitive call as the executor sees it (ours: IPOPT, the retreat planning of a lift, the
fcl verification, and the casadi NLP builds of first calls, counted in ``nlp_builds``; the
paper's: trajectory and fcl check), wall-clock and (``*_cpu``) process CPU time;
``call_*_warm_cpu`` leaves out the calls that built an NLP. ``cpu`` / ``lift_cpu`` are the
IPOPT solves' CPU time (wall-clock medians move by 2x with the machine's load, CPU does not).

Timings are wall-clock on this machine; they are printed, never asserted.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import Any

import numpy as np

from gaitopt.core.database import GraspDatabase
from gaitopt.core.hand import default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError
from gaitopt.primitives.common import TWO_PI, placement_feasible, target_ranges
from gaitopt.primitives.finger_move import OursFingerMove, nlp_builds
from gaitopt.primitives.grasp_select import OursGraspSelect
from gaitopt.primitives.limits import rotation_until_limit
from gaitopt.primitives.manipulate import manipulate
from gaitopt.primitives.paper import (
    PaperFingerMove,
    PaperGraspSelect,
    cartesian_trajectory,
    trajectory_collides,
)
from gaitopt.primitives.scenarios import LimitState, sample_limit_state
from gaitopt.primitives.state import GraspChoice, HandState
from gaitopt.primitives.verify import verify_path
from gaitopt.progress import Heartbeat, StatusLines

#: Table II cells (mu_deg, a, b/a), one per friction angle
TABLE_II = [
    (45, 0.06, 1.3), (40, 0.07, 1.1), (35, 0.07, 1.1), (30, 0.07, 1.1), (45, 0.08, 1.1),
    (45, 0.065, 1.25), (35, 0.065, 1.25), (30, 0.08, 1.0), (25, 0.08, 1.0), (20, 0.08, 1.0),
]
#: Finger Move at low friction: every Table II geometry at mu = 25 and 20 deg (the last row's
#: circle alone rarely offers an FC target the auxiliary finger can reach at all)
GEOMETRIES = sorted({(a, ba) for _, a, ba in TABLE_II})
LOW_MU = [(mu, a, ba) for mu in (25, 20) for a, ba in GEOMETRIES]
#: seconds between two progress lines within one part of the benchmark (stderr)
PROGRESS_S = 5.0


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--samples", type=int, default=200,
                        help="Grasp Select states (default 200); Finger Move uses samples/20 "
                             "per low-friction cell (5 geometries x mu 25, 20)")
    parser.add_argument("--fm-samples", type=int, default=None,
                        help="Finger Move states per low-friction cell (default samples/20)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--grid-deg", type=float, default=1.0,
                        help="brute-force target grid step, degrees (default 1)")
    parser.add_argument("--top", type=int, default=8,
                        help="brute-force candidates measured by Manipulate (default 8)")


def _stats(ms: list[float]) -> dict[str, Any]:
    if not ms:
        return {"median_ms": None, "p95_ms": None, "samples": 0}
    a = np.asarray(ms)
    return {"median_ms": float(np.median(a)), "p95_ms": float(np.percentile(a, 95)),
            "samples": len(ms)}


def _after_placing(ls: LimitState, u: float, theta_aux: np.ndarray) -> HandState:
    th = np.array(ls.state.theta)
    th[ls.aux] = theta_aux
    p = np.array(ls.state.p)
    p[ls.aux] = True
    p[ls.release] = False
    uu = np.array(ls.state.u) if ls.state.u is not None else np.full(len(p), np.nan)
    uu[ls.aux] = u
    uu[ls.release] = np.nan
    return ls.state.with_(theta=th, p=p, u=uu)


def measured_rotation(hand: Any, shape: Ellipse, ls: LimitState, u: float,
                      theta_aux: np.ndarray) -> float:
    """Rotation (rad) Manipulate achieves with (stay, aux at u) until the next limit."""
    st = _after_placing(ls, u, theta_aux)
    res = manipulate(hand, shape, st, (ls.stay, ls.aux), 0.5 * ls.direction,
                     max_rotation=math.radians(180.0))
    return abs(res.rotation)


def brute_force_best(hand: Any, shape: Ellipse, db: GraspDatabase, ls: LimitState,
                     grid: float, top: int) -> tuple[float, int]:
    """Best measured rotation (rad) over the grid of feasible FC targets, and their count."""
    ranges = target_ranges(db, ls.u_stay)
    cands: list[tuple[float, float, int]] = []  # (closed-form R, u, elbow)
    others = [ls.stay, ls.release]
    x, y, phi = (float(v) for v in ls.state.pose)
    for lo, hi in ranges:
        n = max(2, math.ceil((hi - lo) / grid) + 1)
        eps = 1e-6 * (hi - lo)
        ug = np.linspace(lo + eps, hi - eps, n) % TWO_PI
        for e in (1, -1):
            ok, _ = placement_feasible(hand, shape, ls.state, ls.aux, e, ug, others, 5e-4)
            if not ok.any():
                continue
            R = rotation_until_limit(hand, ls.aux, e, ug[ok], phi, ls.direction, shape.a,
                                     shape.b, (x, y), horizon=math.radians(180.0))
            cands += [(float(r), float(u), e) for r, u in zip(R, ug[ok], strict=True)]
    if not cands:
        return 0.0, 0
    from gaitopt.core import se2

    R_stay = float(rotation_until_limit(hand, ls.stay, 1 if ls.state.theta[ls.stay][1] >= 0
                                        else -1, np.array([ls.u_stay]), phi, ls.direction,
                                        shape.a, shape.b, (x, y),
                                        horizon=math.radians(180.0))[0])
    # rank by the closed-form next-limit rotation min(R_stay, R_aux), tie-broken by R_aux
    cands.sort(key=lambda c: (min(c[0], R_stay), c[0]), reverse=True)
    best = 0.0
    g_po = se2.g(x, y, phi)
    for _, u, e in cands[:top]:
        th = hand.ik(se2.transform(g_po, shape.point(u)), ls.aux, e)
        if th is None:
            continue
        best = max(best, measured_rotation(hand, shape, ls, u, th))
    return best, len(cands)


def bench_grasp_select(n: int, seed: int, grid: float, top: int,
                       log: Any) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    rows: list[tuple[Any, float, float, float, float, float]] = []
    ours_solve: list[float] = []
    ours_total: list[float] = []
    paper_total: list[float] = []
    fc_ok = True
    no_target = 0
    cells = {}
    if log:
        log(f"  grasp select: grasp databases and selectors for {len(TABLE_II)} Table II cells")
    for mu, a, ba in TABLE_II:
        shape = Ellipse(a, ba * a)
        hand = default_hand(shape)
        db = GraspDatabase(shape, mu)
        cells[(mu, a, ba)] = (shape, hand, db, OursGraspSelect(hand, shape, mu, database=db),
                              PaperGraspSelect(hand, shape, mu, database=db))
    from gaitopt.core.fc import is_force_closure_lp

    k = 0
    attempts = 0
    t0 = last = time.perf_counter()
    while len(rows) < n and attempts < 50 * n:
        attempts += 1
        if log and time.perf_counter() - last >= PROGRESS_S:
            last = time.perf_counter()
            log(f"  grasp select: {len(rows)}/{n} states ({last - t0:.0f} s)")
        key = TABLE_II[k % len(TABLE_II)]
        k += 1
        shape, hand, db, sel_o, sel_p = cells[key]
        ls = sample_limit_state(hand, shape, db, rng)
        if ls is None:
            continue
        best, n_cand = brute_force_best(hand, shape, db, ls, grid, top)
        if n_cand == 0 or best <= 0.0:
            no_target += 1
            continue
        c_o = sel_o.select(ls.state, ls.stay, ls.aux, ls.direction)
        r_o = 0.0
        p_exp = p_nom = float("nan")
        if isinstance(c_o, GraspChoice):
            ours_solve.append(float(c_o.info["solve_ms"]))  # type: ignore[arg-type]
            ours_total.append(float(c_o.info["total_ms"]))  # type: ignore[arg-type]
            r_o = measured_rotation(hand, shape, ls, c_o.u, c_o.theta_target)
            p_exp = c_o.predicted_rotation
            p_nom = float(c_o.info["predicted_nominal"])  # type: ignore[arg-type]
            pts = np.stack([shape.point(ls.u_stay), shape.point(c_o.u)])
            nrm = np.stack([shape.normal(ls.u_stay), shape.normal(c_o.u)])
            fc_ok &= is_force_closure_lp(pts, nrm, key[0])
        t0 = time.perf_counter()
        c_p = sel_p.select(ls.state, ls.stay, ls.aux, ls.direction)
        paper_total.append((time.perf_counter() - t0) * 1e3)
        r_p = 0.0
        if isinstance(c_p, GraspChoice):
            r_p = measured_rotation(hand, shape, ls, c_p.u, c_p.theta_target)
        rows.append((key, r_o, r_p, best, p_exp, p_nom))
    ro = np.array([r[1] for r in rows])
    rp = np.array([r[2] for r in rows])
    rb = np.array([r[3] for r in rows])
    pred = np.array([r[4] for r in rows])
    pnom = np.array([r[5] for r in rows])
    ok_pred = np.isfinite(pred)
    ours = _stats(ours_solve)
    ours.update({
        "total_median_ms": _stats(ours_total)["median_ms"],
        "total_p95_ms": _stats(ours_total)["p95_ms"],
        "rotation_vs_best": float(np.mean(np.minimum(ro / rb, 1.0))) if len(rows) else None,
        "frac_ge_95pct_best": float(np.mean(ro >= 0.95 * rb - 1e-9)) if len(rows) else None,
        "mean_rotation_deg": float(np.degrees(ro.mean())) if len(rows) else None,
        "predicted_minus_achieved_deg": {
            "mean_abs_expected": float(np.degrees(np.mean(np.abs(pred[ok_pred] - ro[ok_pred]))))
            if ok_pred.any() else None,
            "mean_abs_nominal": float(np.degrees(np.mean(np.abs(pnom[ok_pred] - ro[ok_pred]))))
            if ok_pred.any() else None,
            "mean_signed_nominal": float(np.degrees(np.mean(pnom[ok_pred] - ro[ok_pred])))
            if ok_pred.any() else None,
        },
        "all_fc_lp": bool(fc_ok),
    })
    paper_d = _stats(paper_total)
    paper_d.update({
        "rotation_vs_best": float(np.mean(np.minimum(rp / rb, 1.0))) if len(rows) else None,
        "mean_rotation_deg": float(np.degrees(rp.mean())) if len(rows) else None,
    })
    return {
        "ours": ours, "paper": paper_d,
        "states": len(rows), "states_without_feasible_target": no_target,
        "ours_over_paper_mean_rotation": float(ro.mean() / rp.mean()) if rp.mean() > 0 else None,
        "best_mean_rotation_deg": float(np.degrees(rb.mean())) if len(rows) else None,
    }


def bench_finger_move(n_per_mu: int, seed: int, grid: float, log: Any) -> dict[str, Any]:
    rng = np.random.default_rng(seed + 1)
    ours_ms, ours_lift_ms, paper_ms = [], [], []
    # whole calls (NLP solves, retreat planning, fcl verification; the paper's trajectory and
    # its fcl check): wall and CPU ms, and the casadi NLP builds they included
    call: dict[str, list[float]] = {
        k + v: [] for k in ("ours_place", "ours_lift", "paper_place")
        for v in ("", "_cpu", "_warm_cpu")}
    ours_cpu: dict[str, list[float]] = {"place": [], "lift": []}
    builds0 = nlp_builds()

    def timed(key: str, fn: Any, *a: Any, **k: Any) -> Any:
        w0, c0, b0 = time.perf_counter(), time.process_time(), nlp_builds()
        out = fn(*a, **k)
        call[key].append((time.perf_counter() - w0) * 1e3)
        call[key + "_cpu"].append((time.process_time() - c0) * 1e3)
        if nlp_builds() == b0:  # no NLP built in this call
            call[key + "_warm_cpu"].append((time.process_time() - c0) * 1e3)
        return out

    per_mu: dict[str, dict[str, Any]] = {}
    all_verified = True
    t0 = last = time.perf_counter()
    for mu, a, ba in LOW_MU:
        if log:
            log(f"  finger move mu={mu} a={a} b={ba}a: {n_per_mu} states to draw")
        shape = Ellipse(a, ba * a)
        hand = default_hand(shape)
        db = GraspDatabase(shape, mu)
        gs_o = OursGraspSelect(hand, shape, mu, database=db)
        gs_p = PaperGraspSelect(hand, shape, mu, database=db)
        fm_o = OursFingerMove(hand, shape)
        fm_p = PaperFingerMove(hand, shape)
        states = hard = ours_hard_ok = ours_ok = paper_ok = 0
        lift_ok = lift_n = 0
        attempts = no_target = 0
        while states < n_per_mu and attempts < 15 * n_per_mu:
            attempts += 1
            if log and time.perf_counter() - last >= PROGRESS_S:
                last = time.perf_counter()
                log(f"  finger move mu={mu} a={a} b={ba}a: {states}/{n_per_mu} states "
                    f"({last - t0:.0f} s)")
            ls = sample_limit_state(hand, shape, db, rng)
            if ls is None:
                continue
            c_o = gs_o.select(ls.state, ls.stay, ls.aux, ls.direction)
            if not isinstance(c_o, GraspChoice):
                no_target += 1
                continue  # no FC target reachable at all: nothing for any Finger Move to do
            states += 1
            # hard state: every straight line to a grid target collides (fcl)
            others = [(f, np.asarray(ls.state.theta[f])) for f in range(hand.M) if f != ls.aux]
            from gaitopt.core import se2

            g_po = se2.g(*(float(v) for v in ls.state.pose))
            any_clear = False
            for lo, hi in target_ranges(db, ls.u_stay):
                nn = max(2, math.ceil((hi - lo) / grid) + 1)
                for u in np.linspace(lo, hi, nn):
                    traj = cartesian_trajectory(hand, ls.aux, np.asarray(ls.state.theta[ls.aux]),
                                                se2.transform(g_po, shape.point(u)))
                    if traj is None or trajectory_collides(
                            hand, shape, ls.aux, traj, np.asarray(ls.state.pose)):
                        continue  # link axes inside: the capsules collide too (fcl skipped)
                    chk = verify_path(hand, shape, fm_p.scene, ls.aux, traj,
                                      np.asarray(ls.state.pose), others, "place", fm_p.margin)
                    if chk.ok:
                        any_clear = True
                        break
                if any_clear:
                    break
            hard += not any_clear
            # ours: the choice, then its alternatives
            success = False
            for u, e in [(c_o.u, c_o.elbow), *c_o.alternatives]:
                tr = timed("ours_place", fm_o.place, ls.state, ls.aux, u, e)
                if tr:
                    ours_ms.append(float(tr.info["solve_ms"]))
                    ours_cpu["place"].append(float(tr.info["solve_cpu_ms"]))
                    success = True
                    all_verified &= tr.collision_free
                    # and lift the released finger from the three-finger grasp
                    th = np.array(ls.state.theta)
                    th[ls.aux] = tr.end
                    p = np.array(ls.state.p)
                    p[ls.aux] = True
                    uu = np.array(ls.state.u)
                    uu[ls.aux] = u
                    st3 = ls.state.with_(theta=th, p=p, u=uu)
                    tl = timed("ours_lift", fm_o.lift, st3, ls.release)
                    lift_n += 1
                    if tl:
                        lift_ok += 1
                        ours_lift_ms.append(float(tl.info["solve_ms"]))
                        ours_cpu["lift"].append(float(tl.info["solve_cpu_ms"]))
                    break
            ours_ok += success
            ours_hard_ok += success and not any_clear
            c_p = gs_p.select(ls.state, ls.stay, ls.aux, ls.direction)
            if isinstance(c_p, GraspChoice):
                tp = timed("paper_place", fm_p.place, ls.state, ls.aux, c_p.u)
                if tp:
                    paper_ms.append(float(tp.info["solve_ms"]))
                    paper_ok += bool(tp.collision_free)
        if log:
            log(f"  finger move mu={mu} a={a} b={ba}a: {states} states ({attempts} drawn)")
        cell = f"mu={mu} a={a} b={ba}a"
        per_mu[cell] = {"mu": mu, "states": states, "hard_states": hard,
                        "ours_ok": ours_ok, "paper_ok": paper_ok, "ours_hard_ok": ours_hard_ok,
                        "drawn_without_reachable_target": no_target,
                        "ours_success_hard": ours_hard_ok / hard if hard else None,
                        "ours_success": ours_ok / states if states else None,
                        "paper_success": paper_ok / states if states else None,
                        "ours_lift_success": lift_ok / lift_n if lift_n else None}
    tot_hard = sum(v["hard_states"] for v in per_mu.values())
    ok_hard = sum(v["ours_hard_ok"] for v in per_mu.values())
    tot = sum(v["states"] for v in per_mu.values())

    def by_mu(key: str) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for mu in (25, 20):
            vs = [v for v in per_mu.values() if v["mu"] == mu]
            n_s = sum(v["states"] for v in vs)
            out[str(mu)] = sum(v[key] for v in vs) / n_s if n_s else None
        return out

    ours = _stats(ours_ms)
    ours.update({
        "cpu": _stats(ours_cpu["place"]),
        "lift_cpu": _stats(ours_cpu["lift"]),
        "call_place": _stats(call["ours_place"]),
        "call_place_cpu": _stats(call["ours_place_cpu"]),
        "call_place_warm_cpu": _stats(call["ours_place_warm_cpu"]),
        "call_lift": _stats(call["ours_lift"]),
        "call_lift_cpu": _stats(call["ours_lift_cpu"]),
        "call_lift_warm_cpu": _stats(call["ours_lift_warm_cpu"]),
        "nlp_builds": nlp_builds() - builds0,
        "success_low_mu": by_mu("ours_ok"),
        "success_hard_states": ok_hard / tot_hard if tot_hard else None,
        "lift": _stats(ours_lift_ms),
        "all_returned_fcl_verified": bool(all_verified),
    })
    paper_d = _stats(paper_ms)
    paper_d.update({"success_low_mu": by_mu("paper_ok"),
                    "call_place": _stats(call["paper_place"]),
                    "call_place_cpu": _stats(call["paper_place_cpu"])})
    return {"ours": ours, "paper": paper_d, "per_mu": per_mu, "states": tot,
            "hard_states": tot_hard}


def main(args: argparse.Namespace) -> int:
    if args.samples < 1:
        raise InputError("--samples", args.samples, "must be >= 1", "gaitopt bench primitives")
    if not (0 < args.grid_deg <= 10):
        raise InputError("--grid-deg", args.grid_deg, "must be in (0, 10]",
                         "gaitopt bench primitives")
    if args.top < 1:
        raise InputError("--top", args.top, "must be >= 1", "gaitopt bench primitives")
    n_fm = args.fm_samples if args.fm_samples is not None else max(2, args.samples // 20)
    if n_fm < 1:
        raise InputError("--fm-samples", n_fm, "must be >= 1", "gaitopt bench primitives")
    import sys

    # the parts' own lines, and the last one again while one call (drawing a limit state at
    # low friction takes seconds) keeps them from coming
    status = StatusLines(sys.stderr, every_s=PROGRESS_S)
    t0 = time.perf_counter()
    with Heartbeat(status.refresh):
        gs = bench_grasp_select(args.samples, args.seed, math.radians(args.grid_deg), args.top,
                                status.say)
        fm = bench_finger_move(n_fm, args.seed, math.radians(args.grid_deg), status.say)
    out = {"grasp_select": gs, "finger_move": fm,
           "wall_seconds": time.perf_counter() - t0,
           "args": {"samples": args.samples, "fm_samples": n_fm, "seed": args.seed,
                    "grid_deg": args.grid_deg, "top": args.top}}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print_text(out)
    return 0


def print_text(out: dict[str, Any]) -> None:
    """Print the human summary of a benchmark result (the ``--json`` object)."""
    gs, fm = out["grasp_select"], out["finger_move"]

    def f(v: Any, fmt: str = ".2f") -> str:
        return "n/a" if v is None else format(v, fmt)

    o, p = gs["ours"], gs["paper"]
    print(f"Grasp Select over {gs['states']} limit states across Table II "
          f"({gs['states_without_feasible_target']} drawn states had no feasible target)")
    print(f"  ours : LP solve median {f(o['median_ms'])} ms, p95 {f(o['p95_ms'])} ms; "
          f"whole select median {f(o['total_median_ms'])} ms, p95 {f(o['total_p95_ms'])} ms")
    print(f"  paper: select median {f(p['median_ms'])} ms, p95 {f(p['p95_ms'])} ms")
    print(f"  rotation until next limit (Manipulate): best {f(gs['best_mean_rotation_deg'])} deg"
          f" mean; ours {f(o['mean_rotation_deg'])} deg, paper {f(p['mean_rotation_deg'])} deg")
    print(f"  ratio to brute-force best: ours {f(o['rotation_vs_best'], '.3f')}, "
          f"paper {f(p['rotation_vs_best'], '.3f')}; ours >= 95% of best in "
          f"{f(o['frac_ge_95pct_best'], '.3f')} of states")
    print(f"  ours / paper mean rotation: {f(gs['ours_over_paper_mean_rotation'])}x")
    pe = o["predicted_minus_achieved_deg"]
    print(f"  predicted - achieved (ours): mean |expected - achieved| "
          f"{f(pe['mean_abs_expected'])} deg, mean |nominal - achieved| "
          f"{f(pe['mean_abs_nominal'])} deg (signed {f(pe['mean_signed_nominal'])} deg)")
    print(f"  every grasp FC by the LP check: {o['all_fc_lp']}")
    fo, fp = fm["ours"], fm["paper"]
    print(f"Finger Move at mu 20/25 deg over {fm['states']} states "
          f"({fm['hard_states']} where every straight line collides)")
    for k, v in fm["per_mu"].items():
        print(f"  {k}: {v['states']} states, {v['hard_states']} hard; ours success "
              f"{f(v['ours_success'], '.3f')} (hard {f(v['ours_success_hard'], '.3f')}), "
              f"paper {f(v['paper_success'], '.3f')}; ours lift {f(v['ours_lift_success'], '.3f')}")
    sl, pl = fo["success_low_mu"], fp["success_low_mu"]
    print(f"  success at mu 25 / 20: ours {f(sl['25'], '.3f')} / {f(sl['20'], '.3f')}, "
          f"paper {f(pl['25'], '.3f')} / {f(pl['20'], '.3f')}")
    print(f"  ours in hard states: {f(fo['success_hard_states'], '.3f')}; place solve median "
          f"{f(fo['median_ms'])} ms, p95 {f(fo['p95_ms'])} ms; lift median "
          f"{f(fo['lift']['median_ms'])} ms; all fcl-verified: {fo['all_returned_fcl_verified']}")
    print(f"  paper place: median {f(fp['median_ms'])} ms, p95 {f(fp['p95_ms'])} ms")
    cp, cl, pp = fo["call_place"], fo["call_lift"], fp["call_place"]
    print(f"  IPOPT CPU: place median {f(fo['cpu']['median_ms'])} ms, p95 "
          f"{f(fo['cpu']['p95_ms'])} ms; lift median {f(fo['lift_cpu']['median_ms'])} ms")
    print(f"  whole calls (solves + retreat + fcl check; {fo['nlp_builds']} NLP builds "
          f"included): ours place median {f(cp['median_ms'])} ms (CPU "
          f"{f(fo['call_place_cpu']['median_ms'])}; without a build "
          f"{f(fo['call_place_warm_cpu']['median_ms'])}), p95 {f(cp['p95_ms'])} ms; ours lift "
          f"median {f(cl['median_ms'])} ms (CPU {f(fo['call_lift_cpu']['median_ms'])}; without a "
          f"build {f(fo['call_lift_warm_cpu']['median_ms'])}), p95 {f(cl['p95_ms'])} ms; paper "
          f"place median {f(pp['median_ms'])} ms, p95 {f(pp['p95_ms'])} ms")
    print(f"wall {out['wall_seconds']:.1f} s")
