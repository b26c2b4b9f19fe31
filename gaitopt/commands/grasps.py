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
import os
import sys
import time
from pathlib import Path

from gaitopt.core.database import GraspDatabase
from gaitopt.core.fc import check_mu_deg
from gaitopt.core.hand import Hand, default_hand
from gaitopt.core.shapes import Ellipse, check_positive
from gaitopt.errors import InputError

SOURCE = "gaitopt grasps"


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the ``gaitopt grasps`` options to ``parser``.

    Numbers are read as text and converted in :func:`main`, so that a malformed value gets the
    project's one-line error naming the option (argparse would print its usage block too).
    """
    parser.add_argument("--a", default="0.06", metavar="A", help="semi-axis along body x (m)")
    parser.add_argument("--b", default="0.078", metavar="B", help="semi-axis along body y (m)")
    parser.add_argument(
        "--mu", default="45", metavar="DEG", help="friction angle (degrees, in (0, 90))"
    )
    parser.add_argument("--N", default="64", metavar="N",
                        help="number of boundary intervals (4..1024)")
    parser.add_argument("--json", action="store_true", help="print the database as JSON")
    parser.add_argument("--plot", metavar="FILE.png", help="draw Figure 2 to FILE.png")
    parser.add_argument(
        "--interval", default=None, metavar="K",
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


def _number(name: str, value: object) -> float:
    """``--name``'s value as a float (non-finite values pass; the range checks follow)."""
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(name, value, "must be a number", f"{SOURCE} --{name}") from None


def _integer(name: str, value: object) -> int:
    """``--name``'s value as an int; ``2.5`` or ``abc`` is an :class:`InputError`."""
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    try:
        return int(str(value).strip())
    except ValueError:
        raise InputError(name, value, "must be an integer", f"{SOURCE} --{name}") from None


def _check_plot_path(plot: str) -> Path:
    """Validate ``--plot`` before any work: a ``.png`` path in an existing, writable directory."""
    path = Path(plot)
    src = f"{SOURCE} --plot"
    if path.suffix.lower() != ".png":
        raise InputError("plot", plot, "must be a .png file", src)
    parent = path.parent
    if not parent.is_dir():
        raise InputError("plot", plot, f"directory {str(parent)!r} does not exist"
                         if not parent.exists() else f"{str(parent)!r} is not a directory", src)
    if path.is_dir():
        raise InputError("plot", plot, "is a directory", src)
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise InputError("plot", plot, "is not writable", src)
    return path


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
    """Run ``gaitopt grasps``; returns 0 (bad input raises InputError, exit 2 via the CLI).

    Every option is validated before the database is built; the results are printed before the
    plot is drawn, so a failing plot loses no data.
    """
    a = check_positive("a", _number("a", args.a), f"{SOURCE} --a")
    b = check_positive("b", _number("b", args.b), f"{SOURCE} --b")
    mu = check_mu_deg(_number("mu", args.mu), f"{SOURCE} --mu")
    N = _integer("N", args.N)
    if not 4 <= N <= 1024:
        raise InputError("N", N, "must be in 4..1024", f"{SOURCE} --N")
    interval = None if args.interval is None else _integer("interval", args.interval)
    if interval is not None and not 0 <= interval < N:
        raise InputError("interval", interval, f"must be in 0..{N - 1}", f"{SOURCE} --interval")
    plot = None if args.plot is None else _check_plot_path(str(args.plot))
    if args.sweep and (args.json or plot is not None):
        raise InputError("sweep", True, "prints its own table; drop --json and --plot",
                         f"{SOURCE} --sweep")
    shape = Ellipse(a, b)
    hand = None
    if not args.skip_hand_check:
        hand = default_hand(shape)
    if args.sweep:
        return _sweep(shape, mu)
    db = GraspDatabase(shape, mu, N)
    if args.json:
        doc = {"a": a, "b": b, **db.to_dict()}
        json.dump(doc, sys.stdout)
        sys.stdout.write("\n")
    else:
        _print_summary(shape, db, hand)
    if plot is not None:
        sys.stdout.flush()
        from gaitopt.viz_grasps import save_figure2  # matplotlib only when asked

        save_figure2(db, plot, interval, source=f"{SOURCE} --plot")
        if not args.json:
            print(f"wrote {plot}")
    return 0


def _print_summary(shape: Ellipse, db: GraspDatabase, hand: Hand | None) -> None:
    """The human-readable database: one line per start interval with its target ranges."""
    mu = db.mu_deg
    coef = math.tan(math.radians(mu))
    print(f"ellipse a={shape.a:g} m, b={shape.b:g} m; friction angle mu={mu:g} deg "
          f"(tan mu = {coef:.3f})")
    if hand is not None:
        R = float(((hand.base_positions**2).sum(axis=1) ** 0.5)[0])
        print(f"default hand: {hand.M} fingers, bases on a circle of radius {R:.4f} m")
    n_rect = int(db.matrix.sum())
    print(f"N={db.N} intervals, {n_rect} FC rectangles, coverage {db.coverage:.4f} of FC region")
    for i in range(db.N):
        lo, hi = db.intervals[i]
        tg = ", ".join(f"[{x:.3f}, {y:.3f}]" for x, y in db.targets(i)) or "none"
        print(f"  {i:4d} [{lo:.3f}, {hi:.3f}] -> {tg}")
