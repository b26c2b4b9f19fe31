"""Write a campaign report (Markdown summary and plots) from a result database.

Reads the SQLite database written by `gaitopt campaign` and writes DIR/report.md (headline
success fractions, Table II in the paper's format with both primitive sets and the paper's
figures, success rate by cell, failure reasons) and the plots it links: success_map.png
(success over (mu, b/a) for each a), rotation_per_switch.png (ours against paper) and
net_rotation.png (net rotation distributions).

Exit codes: 0 report written, 2 bad input (no such database, no runs).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gaitopt.campaign.report import write_report


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("db", metavar="DB", help="result database of `gaitopt campaign`")
    parser.add_argument("--out", metavar="DIR", default=None,
                        help="output directory (default: <DB stem>-report)")
    parser.add_argument("--campaign", metavar="NAME", default=None,
                        help="only this campaign of the database (default: all)")
    parser.add_argument("--no-plots", action="store_true", help="write the Markdown only")


def main(args: argparse.Namespace) -> int:
    out = Path(args.out) if args.out else Path(args.db).with_name(Path(args.db).stem + "-report")
    path = write_report(args.db, out, campaign=args.campaign, plots=not args.no_plots)
    print(f"report written to {path}")
    return 0
