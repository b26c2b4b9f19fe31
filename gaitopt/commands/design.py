"""Design a hand for an object and a friction angle: base placement (and link lengths).

``gaitopt design --a A --b B --mu DEG [--M M] [--links paper|free]
[--fingers default|paper2012] [--no-cache] [--no-verify] [--max-evals K] [--json]
[--plot FILE.png]`` runs
:func:`gaitopt.design.design` (scipy search over the continuous base placement, scored by the
viability kernel; module docstring there) and
prints the placement, the scores and why the runner-up lost; ``--json`` prints the whole
design. Designs are cached on disk (:func:`gaitopt.design.cache_dir`), keyed by the inputs;
``--no-cache`` searches again and leaves the cache as it is. ``gaitopt run --hand designed``
and the campaign axis ``hand = "designed"`` use the same cache.
Exit 0 when the design has a sustained gait in the model (non-empty kernel), 1 when it has none.
"""

from __future__ import annotations

import argparse
import json
import sys

from gaitopt.errors import InputError

SOURCE = "gaitopt design"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--a", default="0.06", metavar="A", help="semi-axis along body x (m)")
    parser.add_argument("--b", default="0.078", metavar="B", help="semi-axis along body y (m)")
    parser.add_argument("--mu", default="45", metavar="DEG", help="friction angle (deg)")
    parser.add_argument("--M", default="3", metavar="M", help="fingers (3..6)")
    parser.add_argument("--links", default="paper", help="paper (the paper's lengths) or free "
                        "(also chosen, 1x..2x the paper's)")
    parser.add_argument("--fingers", default="default",
                        help="finger model: default (theta_preset 15 deg) or paper2012 (3 deg, "
                        "no fold-back limit)")
    parser.add_argument("--no-cache", action="store_true",
                        help="search again, do not read or write the cache")
    parser.add_argument("--no-verify", action="store_true",
                        help="skip the closed-loop check of the design's claimed gait")
    parser.add_argument("--max-evals", default=None, metavar="K",
                        help="objective evaluations per optimizer start beyond its simplex "
                        "(default: gaitopt.design.MAX_EVALS)")
    parser.add_argument("--json", action="store_true", help="print the design as JSON")
    parser.add_argument("--plot", metavar="FILE.png", help="draw the hand, the object and the "
                        "contact windows")


def _number(name: str, value: object) -> float:
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(name, value, "must be a number", f"{SOURCE} --{name}") from None


def main(args: argparse.Namespace) -> int:
    from gaitopt.design import design

    a, b, mu = _number("a", args.a), _number("b", args.b), _number("mu", args.mu)
    try:
        M = int(str(args.M).strip())
    except ValueError:
        raise InputError("M", args.M, "must be an integer", f"{SOURCE} --M") from None
    from gaitopt.design import MAX_EVALS

    max_evals = MAX_EVALS
    if args.max_evals is not None:
        try:
            max_evals = int(str(args.max_evals).strip())
        except ValueError:
            raise InputError("max-evals", args.max_evals, "must be an integer",
                             f"{SOURCE} --max-evals") from None
    plot = None
    if args.plot is not None:
        from gaitopt.commands.grasps import _check_plot_path

        plot = _check_plot_path(str(args.plot))

    def say(text: str) -> None:
        print(f"  {text}", file=sys.stderr, flush=True)

    d = design(a, b, mu, M, links=str(args.links), fingers=str(args.fingers),
               cache=not args.no_cache, progress=say, max_evals=max_evals,
               verify=not args.no_verify)
    if args.json:
        print(json.dumps(d.to_json(), indent=1))
    else:
        sc = d.scores
        print(f"design for a = {d.a:g} m, b = {d.b:g} m, mu = {d.mu_deg:g} deg, M = {d.M} "
              f"({d.links} links, {d.fingers} fingers)")
        print("  bases (psi deg, R mm): " + ", ".join(
            f"({p:.1f}, {r * 1000:.1f})" for p, r in zip(d.psi_deg, d.R_m, strict=True)))
        print(f"  links: {d.len1 * 1000:.1f} mm, {d.len2 * 1000:.1f} mm")
        print(f"  viable: {sc['viable']} ({sc['viable_states']} states); friction margin "
              f"{sc['margin_deg']:.1f} deg; rotation per switch "
              f"{sc['rotation_per_switch_deg']:.2f} deg")
        if sc.get("closed_loop"):
            print(f"  closed loop (kinematic, 720 deg): {sc['closed_loop']}")
        if d.runner_up is not None:
            print(f"  runner-up lost: {d.runner_up['why_lost']}")
        print(f"  search: {d.search['evaluations']} kernels, {d.search['total_s']:.1f} s")
    if plot is not None:
        from gaitopt.viz_design import plot_design

        plot_design(d, plot)
        print(f"  plot: {plot}", file=sys.stderr)
    return 0 if d.scores["viable"] else 1
