"""Build the force-closure grasp database of an ellipse (paper Section II, Figure 2).

The boundary x(u) = (a cos u, b sin u) (body frame, u in [0, 2 pi)) is cut into N intervals;
for each, the target ranges such that every pair of points in start x target is a force-closure
grasp (Proposition 1) with friction angle --mu (degrees; Coulomb coefficient tan(mu)).
--json prints {"a", "b", "mu_deg", "N", "intervals": [{"index", "u", "targets"}], "coverage"};
--plot FILE.png draws Figure 2 (FC region with rectangles; targets of --interval K).
--sweep prints the coverage for N = 32, 64, 128, 256.
The default hand (gaitopt.core.hand.default_hand) is built too, so an object the hand cannot
reach is rejected (exit 2); --skip-hand-check builds the database anyway.
Defaults: the first row of Table II (a = 0.06 m, b = 1.3a, mu = 45 deg), N = 64.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

from gaitopt.core.database import GraspDatabase
from gaitopt.core.fc import check_mu_deg
from gaitopt.core.hand import default_hand
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError

SOURCE = "gaitopt grasps"


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the ``gaitopt grasps`` options to ``parser``."""
    parser.add_argument("--a", type=float, default=0.06, help="semi-axis along body x (m)")
    parser.add_argument("--b", type=float, default=0.078, help="semi-axis along body y (m)")
    parser.add_argument(
        "--mu", type=float, default=45.0, help="friction angle (degrees, in (0, 90))"
    )
    parser.add_argument("--N", type=int, default=64, help="number of boundary intervals")
    parser.add_argument("--json", action="store_true", help="print the database as JSON")
    parser.add_argument("--plot", metavar="FILE.png", help="draw Figure 2 to FILE.png")
    parser.add_argument(
        "--interval", type=int, default=None, metavar="K",
        help="start interval shown in the plot (default: the one with most targets)",
    )
    parser.add_argument(
        "--sweep", action="store_true",
        help="print rectangles and coverage for N = 32, 64, 128, 256 and exit",
    )
    parser.add_argument(
        "--skip-hand-check", action="store_true",
        help="do not require the default hand to be able to reach the object",
    )


def _finite_positive(name: str, value: float) -> float:
    if not math.isfinite(value):
        raise InputError(name, value, "must be finite", f"{SOURCE} --{name}")
    if value <= 0.0:
        raise InputError(name, value, "must be > 0 (metres)", f"{SOURCE} --{name}")
    return value


def _sweep(shape: Ellipse, mu: float) -> int:
    """Coverage against N (the issue's N = 32, 64, 128, 256 report), with build times."""
    print(f"ellipse a={shape.a:g} m, b={shape.b:g} m, mu={mu:g} deg")
    print(f"{'N':>5} {'rectangles':>10} {'rect_area':>10} {'coverage':>9} {'build_s':>8}")
    for n in (32, 64, 128, 256):
        t0 = time.perf_counter()
        db = GraspDatabase(shape, mu, n)
        t_build = time.perf_counter() - t0
        print(
            f"{n:5d} {int(db.matrix.sum()):10d} {db.rectangle_fraction:10.4f} "
            f"{db.coverage:9.4f} {t_build:8.3f}"
        )
    print(f"FC region area fraction (grid {db.n_grid}^2): {db.fc_fraction:.4f}")
    return 0


def main(args: argparse.Namespace) -> int:
    """Run ``gaitopt grasps``; returns 0 (bad input raises InputError, exit 2 via the CLI)."""
    a = _finite_positive("a", args.a)
    b = _finite_positive("b", args.b)
    mu = check_mu_deg(args.mu, f"{SOURCE} --mu")
    if not 4 <= args.N <= 1024:
        raise InputError("N", args.N, "must be in 4..1024", f"{SOURCE} --N")
    if args.interval is not None and not 0 <= args.interval < args.N:
        raise InputError(
            "interval", args.interval, f"must be in 0..{args.N - 1}", f"{SOURCE} --interval"
        )
    if args.plot is not None and not str(args.plot).lower().endswith(".png"):
        raise InputError("plot", args.plot, "must be a .png file", f"{SOURCE} --plot")
    shape = Ellipse(a, b)
    hand = None
    if not args.skip_hand_check:
        hand = default_hand(shape)
    if args.sweep:
        return _sweep(shape, mu)
    db = GraspDatabase(shape, mu, args.N)
    if args.plot is not None:
        from gaitopt.viz_grasps import save_figure2  # matplotlib only when asked

        save_figure2(db, args.plot, args.interval)
    if args.json:
        doc = {"a": a, "b": b, **db.to_dict()}
        json.dump(doc, sys.stdout)
        sys.stdout.write("\n")
        return 0
    n_rect = int(db.matrix.sum())
    coef = math.tan(math.radians(mu))
    print(f"ellipse a={a:g} m, b={b:g} m; friction angle mu={mu:g} deg (tan mu = {coef:.3f})")
    if hand is not None:
        R = float(((hand.base_positions**2).sum(axis=1) ** 0.5)[0])
        print(f"default hand: {hand.M} fingers, bases on a circle of radius {R:.4f} m")
    print(f"N={db.N} intervals, {n_rect} FC rectangles, coverage {db.coverage:.4f} of FC region")
    for i in range(db.N):
        lo, hi = db.intervals[i]
        tg = ", ".join(f"[{x:.3f}, {y:.3f}]" for x, y in db.targets(i)) or "none"
        print(f"  {i:4d} [{lo:.3f}, {hi:.3f}] -> {tg}")
    if args.plot is not None:
        print(f"wrote {args.plot}")
    return 0
