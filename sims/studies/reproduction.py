"""How each open choice moves the paper's primitives on Table II (issue 21).

Prints, for the Gait Controller in the kinematic plant (goal 720 deg, the paper's primitives),
one line per configuration: the paper's 7 working cells reached at the paper's net rotation,
the paper's 3 failing cells that fail for the paper's reason (Grasp Select's feasible list is
empty and some target's line is in reach but collides: "no simple collision-free trajectory"
rather than "no target in reach"), the
median and largest net rotation over the 10 distinct cells, and how the runs stopped. The
first configuration is what ``--primitives paper`` ran before the reproduction settings
(``default`` hand, ``gaitopt`` settings); the second is the reproduction configuration
(``--hand paper2012``, ``paper2012`` settings); every other changes one choice of the second.
Run from the repository root (about 15 minutes on a 2-core machine; ``--only NAME`` runs one)::

    python sims/studies/reproduction.py [--only paper2012] [--cells]

``--cells`` also prints every cell of every configuration. The figures are in
``docs/reproduction.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import time
from collections import Counter
from typing import Any

from gaitopt.core.hand import base_radius_window, default_hand
from gaitopt.core.hands import HANDS, PAPER2012_THETA2_MAX
from gaitopt.errors import GaitoptError
from gaitopt.primitives.paper import PAPER_SETTINGS
from gaitopt.sim.api import RunConfig, run, table2


def _cells() -> list[tuple[float, float, float, dict[str, Any]]]:
    out: list[tuple[float, float, float, dict[str, Any]]] = []
    for r in table2():
        for c in r["cells"]:
            key = (float(c["mu_deg"]), float(r["a"]), round(r["a"] * r["b_over_a"], 6))
            if key not in [(m, a, b) for m, a, b, _ in out]:
                out.append((*key, c))
    return out


def _hand_variant(name: str, frac: float | None = None, theta_preset_deg: float = 3.0,
                  theta2_max: float = PAPER2012_THETA2_MAX) -> str:
    """Register (in this process only) a variant of the ``paper2012`` hand: base radius at
    ``frac`` of the admissible window (None: its middle), another theta_preset or fold-back
    limit."""
    def factory(shape: Any, M: int, mu_deg: float) -> Any:
        lo, hi = base_radius_window(shape)
        R = None if frac is None else lo + frac * (hi - lo)
        return default_hand(shape, M=M, R=R, theta_preset=math.radians(theta_preset_deg),
                            theta2_max=theta2_max)

    if name not in HANDS:
        HANDS.register(name)(factory)
    return name


def _settings_variant(name: str, **changes: Any) -> str:
    """Register (in this process only) the ``paper2012`` settings with ``changes``."""
    if name not in PAPER_SETTINGS:
        PAPER_SETTINGS[name] = dataclasses.replace(PAPER_SETTINGS["paper2012"], name=name,
                                                   **changes)
    return name


def configurations() -> list[tuple[str, str, str, dict[str, Any]]]:
    """``(label, hand, paper settings, other RunConfig fields)`` of every configuration."""
    P = "paper2012"
    return [
        ("before (default hand, gaitopt settings)", "default", "gaitopt", {}),
        ("paper2012", P, P, {}),
        ("start = gaitopt (any finger limited first)", P,
         _settings_variant("start_gaitopt", start="gaitopt"), {}),
        ("elbow = any (each start finger its own)", P,
         _settings_variant("elbow_any", elbow="any"), {}),
        ("limits read at every step (always)", P,
         _settings_variant("always", measure_limits="always"), {}),
        ("park = clear", P, _settings_variant("park_clear", park="clear"), {}),
        ("friction cascade 0.7/0.85/1.0 mu", P,
         _settings_variant("cascade", fc_fractions=(0.7, 0.85, 1.0)), {}),
        ("GET_FEASIBLE palm x", P, _settings_variant("palm_x", get_feasible="palm_x"), {}),
        ("database N = 64", P, _settings_variant("n64", database_N=64), {}),
        ("database N = 8", P, _settings_variant("n8", database_N=8), {}),
        ("theta_preset 15 deg (gaitopt's)", _hand_variant("v_tp15", theta_preset_deg=15.0),
         P, {}),
        ("theta_preset 5 deg", _hand_variant("v_tp5", theta_preset_deg=5.0), P, {}),
        ("theta_preset 10 deg", _hand_variant("v_tp10", theta_preset_deg=10.0), P, {}),
        ("fold-back limit 170 deg", _hand_variant("v_fold", theta2_max=math.radians(170.0)),
         P, {}),
        ("base radius 0.25 of window", _hand_variant("v_r25", frac=0.25), P, {}),
        ("base radius 0.8 of window", _hand_variant("v_r80", frac=0.8), P, {}),
        ("limit declared at the collision (early 0)", P, P, {"limit_early_deg": 0.0}),
        ("limit declared 3 deg early", P, P, {"limit_early_deg": 3.0}),
    ]


def run_configuration(hand: str, settings: str, extra: dict[str, Any],
                      rotation: float = 720.0) -> list[dict[str, Any]]:
    rows = []
    for mu, a, b, paper in _cells():
        cfg = RunConfig(controller="gait_controller", a=a, b=b, mu_deg=mu, plant="kinematic",
                        primitives="paper", rotation_deg=rotation, hand=hand,
                        paper_settings=settings, frames=False, **extra)
        try:
            s = run(cfg).summary()
        except GaitoptError as exc:  # e.g. no start grasp for this hand variant
            rows.append({"mu": mu, "a": a, "b": b, "paper": paper, "net": 0.0, "switches": 0,
                         "works": False, "stop": "could not start", "detail": str(exc)})
            continue
        last = s["primitive_failures"][-1]["detail"] if s["primitive_failures"] else ""
        if last.startswith("none_reachable"):
            # "... N targets, K out of reach on the line, C lines collide"
            n_collide = int(last.rsplit(",", 1)[1].split()[0])
            kind = "GS: lines collide" if n_collide > 0 else "GS: targets out of reach"
        elif "lift" in last and "unreachable" in last:
            kind = "lift unreachable"
        elif "unreachable" in last:
            kind = "place unreachable"
        else:
            kind = s["stop_reason"]
        rows.append({"mu": mu, "a": a, "b": b, "paper": paper, "net": s["net_rotation_deg"],
                     "switches": s["grasp_switches"], "works": s["works"], "stop": kind,
                     "detail": last})
    return rows


def score(rows: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in rows if r["paper"]["works"]]
    bad = [r for r in rows if not r["paper"]["works"]]
    reached = sum(r["net"] >= r["paper"]["net_rotation_deg"] for r in ok)
    failed_paper_reason = sum((not r["works"]) and r["stop"] == "GS: lines collide"
                              for r in bad)
    nets = [r["net"] for r in rows]
    return {"reached": reached, "of": len(ok), "failed_reason": failed_paper_reason,
            "of_bad": len(bad), "median": statistics.median(nets), "max": max(nets),
            "stops": Counter(r["stop"] for r in rows)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=None, help="run the configuration with this label")
    ap.add_argument("--cells", action="store_true", help="print every cell")
    args = ap.parse_args()
    print(f"{'configuration':44s} {'reach':>6} {'fail*':>6} {'median':>7} {'max':>7}  stops")
    for label, hand, settings, extra in configurations():
        if args.only and args.only != label:
            continue
        t0 = time.perf_counter()
        rows = run_configuration(hand, settings, extra)
        sc = score(rows)
        stops = ", ".join(f"{k} {v}" for k, v in sorted(sc["stops"].items()))
        print(f"{label:44s} {sc['reached']:>3}/{sc['of']:<2} {sc['failed_reason']:>3}/"
              f"{sc['of_bad']:<2} {sc['median']:7.1f} {sc['max']:7.1f}  {stops}  "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
        if args.cells:
            for r in rows:
                print(f"    mu {r['mu']:>4} a {r['a']} b {r['b']:.4f}: {r['net']:6.1f} deg, "
                      f"{r['switches']} switches, {r['stop']} (paper "
                      f"{r['paper']['net_rotation_deg']}, "
                      f"{'works' if r['paper']['works'] else 'fails'})", flush=True)


if __name__ == "__main__":
    main()
