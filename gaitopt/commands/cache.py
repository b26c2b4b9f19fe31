"""Show or clear the on-disk cache of precomputations (`gaitopt cache path|list|clear`).

The cache (:mod:`gaitopt.cache`) holds the Grasp Select viability kernels, one file per
(hand, object, friction angle, grid, margin, ...) key, so a campaign builds each once per
machine. It lives in ``$GAITOPT_CACHE_DIR`` (``off`` disables it), else
``$XDG_CACHE_HOME/gaitopt`` or ``~/.cache/gaitopt``. Every entry can be deleted at any time:
the next run that needs it rebuilds it.

Exit codes: 0 done (also when the cache is off or empty).
"""

from __future__ import annotations

import argparse
import os

from gaitopt import cache


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=["path", "list", "clear"],
                        help="path: print the cache directory; list: its entries and sizes; "
                             "clear: delete them")


def main(args: argparse.Namespace) -> int:
    root = cache.root()
    if root is None:
        print(f"the disk cache is off ({cache.CACHE_ENV}={os.environ.get(cache.CACHE_ENV)!r})")
        return 0
    if args.action == "path":
        print(root)
    elif args.action == "list":
        files = cache.entries()
        for p in files:
            print(f"{p.stat().st_size / 1e6:8.2f} MB  {p}")
        total = sum(p.stat().st_size for p in files) / 1e6
        print(f"{len(files)} entries, {total:.2f} MB in {root}")
    else:
        n = cache.clear()
        print(f"removed {n} entries from {root}")
    return 0
