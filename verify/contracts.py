"""Contracts of the abstraction: do the primitives deliver what the discrete model assumes?

The GR(1) game treats limits as the environment's moves and trusts the primitives to make its
assumptions true. One *grasp switch* (Table I rows 2-3) is run on the continuous model, from a
state where one grasping finger has just hit a limit, and each assumption it relies on is
checked there:

``GS_FC``
    Grasp Select returns a grasp, and the finger that stays with the auxiliary finger at the
    chosen contact is force closure (Proposition 1, :func:`gaitopt.core.fc.is_force_closure`).
``FM_place``
    Finger Move finds a collision-free path putting the auxiliary finger on the chosen contact,
    or on one of Grasp Select's alternatives (tried in order, at most 5, as a caller would): the
    strategy assumes the superposition is always reachable. ``GS_FC`` is checked on the contact
    actually used.
``A4``
    No new limit arises during the switch: after the auxiliary finger is placed, neither it nor
    the finger that stays is limited (COLLISION_DETECT or WS_LIMIT on the placed configuration).
``FM_lift``
    Finger Move finds a collision-free path lifting the limited finger off and parking it.
``A2``
    Lifting a finger clears its limit: in its parked configuration the lifted finger is not
    limited.
``A5``
    After the switch the new grasp rotates the object, in the demanded direction, past the
    boundary of the current sector (``N`` sectors of ``2 pi / N``) before any limit: Manipulate
    from the post-switch state reaches the next sector.

A contract that cannot be evaluated because an earlier step failed is reported as ``skipped``
(with the reason), never as holding. Every result carries the parameters of its case (``a``,
``b``, ``mu_deg``, ``psi0`` the hand placement, ``seed`` the sampled limit state, the primitive
names, ``N``), so failures map the region where the discrete guarantees transfer.

``python -m gaitopt_verify.contracts [--json] [--cases K] [--primitives ours|paper] [--N N]
[--strict]`` runs the contracts over the geometries of the paper's Table II, prints which hold
where, and ends with a summary of what holds, what does not and what that means for a run;
exit 0, or with ``--strict`` 1 when any contract fails somewhere (2 for bad input).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import textwrap
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from gaitopt.errors import GaitoptError, InputError

__all__ = ["CONTRACTS", "TABLE_II", "ContractResult", "contract_case", "main", "summary_lines",
           "table2_sweep"]

CONTRACTS = ("GS_FC", "FM_place", "A4", "FM_lift", "A2", "A5")

#: the paper's Table II geometries: (mu_deg values, a in m, b / a)
TABLE_II: tuple[tuple[tuple[float, ...], float, float], ...] = (
    ((45.0,), 0.06, 1.3),
    ((40.0, 35.0, 30.0), 0.07, 1.1),
    ((45.0,), 0.08, 1.1),
    ((45.0, 35.0), 0.065, 1.25),
    ((30.0, 25.0, 20.0), 0.08, 1.0),
)


@dataclass(frozen=True)
class ContractResult:
    """One contract on one case: ``status`` is ``"holds"``, ``"fails"`` or ``"skipped"``;
    ``detail`` says why; ``value`` a figure where there is one (A5: rotation reached, deg);
    ``params`` the case."""

    contract: str
    status: str
    detail: str
    params: dict[str, Any] = field(default_factory=dict)
    value: float | None = None

    @property
    def ok(self) -> bool:
        """True when the contract holds."""
        return self.status == "holds"


def _check_case(a: float, b: float, mu_deg: float, N: int) -> None:
    for name, v, lo, hi in (("a", a, 0.01, 0.5), ("b", b, 0.01, 0.5), ("mu_deg", mu_deg, 1, 89)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
            raise InputError(name, v, f"must be a number in [{lo}, {hi}]", "contract_case")
    if isinstance(N, bool) or not isinstance(N, int) or N < 2:
        raise InputError("N", N, "must be an integer >= 2 (sectors)", "contract_case")


def contract_case(a: float, b: float, mu_deg: float, seed: int = 0, psi0: float = math.pi / 2,
                  primitives: str = "ours", N: int = 8) -> list[ContractResult]:
    """Run one grasp switch on the ellipse with semi-axes ``a``, ``b`` (m) and friction angle
    ``mu_deg`` (deg), the default three-finger hand with its bases rotated to ``psi0`` (rad),
    from the limit state drawn with ``seed``, with the ``primitives`` (``"ours"``/``"paper"``)
    Grasp Select and Finger Move; check the five contracts (module docstring)."""
    from gaitopt.core.database import GraspDatabase
    from gaitopt.core.fc import is_force_closure
    from gaitopt.core.hand import default_hand
    from gaitopt.core.shapes import Ellipse
    from gaitopt.primitives import finger_move, grasp_select, paper  # noqa: F401 -- registers
    from gaitopt.primitives.manipulate import finger_limited, manipulate
    from gaitopt.primitives.registry import FINGER_MOVE, GRASP_SELECT
    from gaitopt.primitives.scenarios import sample_limit_state

    _check_case(a, b, mu_deg, N)
    make_gs = GRASP_SELECT.get(primitives, "contract_case(primitives=...)")
    make_fm = FINGER_MOVE.get(primitives, "contract_case(primitives=...)")
    params = {"a": a, "b": b, "mu_deg": mu_deg, "seed": seed, "psi0": psi0,
              "primitives": primitives, "N": N}
    out: list[ContractResult] = []

    def res(name: str, status: str, detail: str, value: float | None = None) -> None:
        out.append(ContractResult(name, status, detail, params, value))

    def skip_rest(reason: str) -> list[ContractResult]:
        done = {r.contract for r in out}
        for name in CONTRACTS:
            if name not in done:
                res(name, "skipped", reason)
        return out

    shape = Ellipse(a, b)
    hand = default_hand(shape, M=3, psi0=psi0)
    db = GraspDatabase(shape, mu_deg)
    ls = sample_limit_state(hand, shape, db, np.random.default_rng(seed))
    if ls is None:
        return skip_rest("no state with exactly one limited grasping finger could be sampled")
    st, stay, rel, aux, d = ls.state, ls.stay, ls.release, ls.aux, ls.direction

    choice = make_gs(hand, shape, mu_deg).select(st, stay, aux, d)
    if not choice:
        res("GS_FC", "fails", f"Grasp Select returned no grasp: {choice.reason}: {choice.detail}")
        return skip_rest("no grasp selected")
    mover = make_fm(hand, shape)
    tried: list[str] = []
    place: Any = None
    u_aux = choice.u
    for u_c, elbow in [(choice.u, choice.elbow), *choice.alternatives][:5]:
        got = mover.place(st, aux, u_c, elbow)
        if got and getattr(got, "collision_free", True):
            place, u_aux = got, u_c
            break
        tried.append(f"u={u_c:.4f}: " + (f"{got.reason}: {got.detail}" if not got
                                          else "fcl finds contact along the path"))
        if got and place is None:
            place, u_aux = got, u_c  # the paper's mover returns its line regardless
    fc = bool(is_force_closure(ls.u_stay, u_aux, shape, mu_deg))
    res("GS_FC", "holds" if fc else "fails",
        f"stay {stay} at u={ls.u_stay:.4f}, aux {aux} at u={u_aux:.4f}: "
        + ("force closure" if fc else "not force closure"))
    if place is None:
        res("FM_place", "fails", f"Finger Move could not place finger {aux} on any of "
            f"{len(tried)} candidate(s): " + "; ".join(tried))
        return skip_rest("the auxiliary finger was not placed")
    clear = bool(getattr(place, "collision_free", True))
    res("FM_place", "holds" if clear else "fails",
        f"path of {len(place.theta)} samples, min clearance {place.min_clearance:.2e} m"
        + (f" ({len(tried)} earlier candidate(s) failed)" if tried and clear else "")
        + ("" if clear else " (fcl finds contact along it; the paper's mover goes on)"))
    theta = np.array(st.theta, float)
    theta[aux] = place.end
    p = np.array(st.p, bool)
    p[aux] = True
    u = np.array(st.u if st.u is not None else np.full(3, np.nan), float)
    u[aux] = u_aux
    pose = np.asarray(st.pose, float)
    st3 = st.with_(theta=theta, p=p, u=u)
    new = [f for f in (aux, stay) if finger_limited(hand, shape, theta[f], f, tuple(pose))]
    res("A4", "fails" if new else "holds",
        f"limited after the placement: {new}" if new else "no new limit after the placement")

    lift = mover.lift(st3, rel)
    if not lift:
        res("FM_lift", "fails", f"Finger Move could not lift finger {rel}: {lift.reason}: "
            f"{lift.detail}")
        return skip_rest("the limited finger was not lifted")
    lclear = bool(getattr(lift, "collision_free", True))
    res("FM_lift", "holds" if lclear else "fails",
        f"path of {len(lift.theta)} samples, min clearance {lift.min_clearance:.2e} m"
        + ("" if lclear else " (fcl finds contact along it; the paper's mover goes on)"))
    theta[rel] = lift.end
    p[rel] = False
    u[rel] = np.nan
    still = finger_limited(hand, shape, theta[rel], rel, tuple(pose))
    res("A2", "fails" if still else "holds",
        f"finger {rel} parked " + ("but still limited" if still else "and its limit cleared"))
    st4 = st3.with_(theta=theta, p=p, u=u)

    w = 2 * math.pi / N
    phi = st4.phi
    k = math.floor(phi / w)
    boundary = (k + 1) * w if d > 0 else k * w
    need = abs(boundary - phi) + 1e-6
    run = manipulate(hand, shape, st4, (stay, aux), 0.5 * d, max_rotation=need)
    got = abs(run.rotation)
    ok = run.reason != "limit" and run.reason != "already_limited" and got >= need - 1e-9
    res("A5", "holds" if ok else "fails",
        f"rotated {math.degrees(got):.2f} deg of the {math.degrees(need):.2f} deg to the next "
        f"sector boundary (N = {N}), stopped by {run.reason}", math.degrees(got))
    return out


def table2_sweep(cases: int = 3, primitives: str = "ours", N: int = 8,
                 seed0: int = 0,
                 progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Every Table II geometry (each friction angle), ``cases`` sampled limit states and hand
    placements each; returns ``{"rows": [...], "results": [...], "totals": {contract:
    {"holds", "fails", "skipped"}}}`` (JSON-ready). ``progress(line)`` gets a line per
    geometry done."""
    if isinstance(cases, bool) or not isinstance(cases, int) or cases < 1:
        raise InputError("cases", cases, "must be an integer >= 1", "table2_sweep")
    rows: list[dict[str, Any]] = []
    results = []
    rng = np.random.default_rng(seed0)
    n_geom = sum(len(mus) for mus, _a, _r in TABLE_II)
    for mus, a, ratio in TABLE_II:
        for mu in mus:
            counts = {c: {"holds": 0, "fails": 0, "skipped": 0} for c in CONTRACTS}
            for k in range(cases):
                psi0 = math.pi / 2 + float(rng.uniform(-0.3, 0.3)) if k else math.pi / 2
                for r in contract_case(a, ratio * a, mu, seed=seed0 + k, psi0=psi0,
                                       primitives=primitives, N=N):
                    counts[r.contract][r.status] += 1
                    results.append(asdict(r))
                if progress is not None and k + 1 < cases:
                    progress(f"  geometry {len(rows) + 1} of {n_geom}: case {k + 1} of {cases}")
            rows.append({"mu_deg": mu, "a": a, "b": f"{ratio}a", "counts": counts})
            if progress is not None:
                fails = [c for c, v in counts.items() if v["fails"]]
                progress(f"  geometry {len(rows)} of {n_geom} (mu = {mu:g}, a = {a}, b = "
                         f"{ratio}a) checked: " + (f"fails {', '.join(fails)}" if fails
                                                   else "nothing fails"))
    totals = {c: {k: 0 for k in ("holds", "fails", "skipped")} for c in CONTRACTS}
    for res in results:
        totals[res["contract"]][res["status"]] += 1
    return {"primitives": primitives, "N": N, "cases": cases, "rows": rows, "results": results,
            "totals": totals}


#: what the sweep's figures mean for a run (printed after the table)
MEANING = (
    "What this means: each case is one grasp switch from a randomly sampled limit state, "
    "with this primitive set's plain Grasp Select and no retries. A failing contract marks a "
    "place where the primitives do not by themselves deliver an assumption of the discrete "
    "model; there the synthesized guarantee rests on the executor, which `gaitopt run` backs "
    "with early limit declaration, the viability-kernel Grasp Select (ours_viable) and the "
    "online monitor (a broken assumption is named in the run record and the run does not "
    "count as working). A5 is an assumption of the Gait Planners only (the Gait Controller's "
    "spec has no A5); at N = {N} it asks one grasp for up to {w:g} deg, the closed-loop "
    "planners run at N = 256 ({w256:.1f} deg sectors).")


def summary_lines(rep: dict[str, Any]) -> list[str]:
    """The closing summary of a sweep: per contract, in how many evaluated cases it holds,
    and what that means (:data:`MEANING`)."""
    tot = rep["totals"]
    lines = ["summary (cases where the contract was evaluated; skipped: an earlier step failed):"]
    for c in CONTRACTS:
        t = tot[c]
        n = t["holds"] + t["fails"]
        verdict = ("holds in every case" if n and not t["fails"] else
                   "never evaluated" if not n else f"FAILS in {t['fails']} of {n}")
        lines.append(f"  {c:9} {verdict}" + (f" ({t['skipped']} skipped)" if t["skipped"]
                                             else ""))
    failing = [c for c in CONTRACTS if tot[c]["fails"]]
    lines.append("holding everywhere evaluated: "
                 + (", ".join(c for c in CONTRACTS if c not in failing
                              and tot[c]["holds"]) or "none")
                 + "; failing somewhere: " + (", ".join(failing) or "none"))
    n_sec = int(rep["N"])
    lines += textwrap.wrap(MEANING.format(N=n_sec, w=360.0 / n_sec, w256=360.0 / 256), 96)
    return lines


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m gaitopt_verify.contracts``."""
    ap = argparse.ArgumentParser(prog="python -m gaitopt_verify.contracts",
                                 description="Contracts of the abstraction over Table II.")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--cases", type=int, default=3, help="limit states per geometry")
    ap.add_argument("--primitives", default="ours", help="ours | paper")
    ap.add_argument("--N", type=int, default=8, help="sectors (for A5)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--strict", action="store_true",
                    help="exit 1 when any contract fails in any case (for scripts)")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m gaitopt_verify.contracts``: the Table II contract sweep as a table."""
    args = build_parser().parse_args(argv)
    try:
        rep = table2_sweep(args.cases, args.primitives, args.N, args.seed,
                           progress=lambda line: print(line, file=sys.stderr, flush=True))
    except GaitoptError as err:
        print(f"gaitopt_verify.contracts: error: {err}", file=sys.stderr)
        return err.exit_code
    rc = 1 if args.strict and any(t["fails"] for t in rep["totals"].values()) else 0
    if args.json:
        print(json.dumps(rep, indent=1, default=float))
        return rc
    print(f"contracts with primitives={rep['primitives']}, N={rep['N']}, {rep['cases']} "
          "case(s) per row: holds/fails/skipped")
    print(f"{'mu':>4} {'a':>6} {'b':>6} " + " ".join(f"{c:>9}" for c in CONTRACTS))
    for row in rep["rows"]:
        cells = [f"{v['holds']}/{v['fails']}/{v['skipped']}" for v in row["counts"].values()]
        print(f"{row['mu_deg']:4.0f} {row['a']:6.3f} {row['b']:>6} "
              + " ".join(f"{c:>9}" for c in cells))
    for r in rep["results"]:
        if r["status"] == "fails":
            p = r["params"]
            print(f"  {r['contract']} fails at a={p['a']} b={p['b']:.4f} mu={p['mu_deg']} "
                  f"seed={p['seed']} psi0={p['psi0']:.3f}: {r['detail']}")
    for line in summary_lines(rep):
        print(line)
    return rc


if __name__ == "__main__":
    sys.exit(main())
