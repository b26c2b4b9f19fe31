"""Table II of the paper as data (``table2.json``) and the ``--row K[.J]`` cells of it.

Light on purpose (json only): ``gaitopt run`` checks ``--row`` with it before it imports the
closed loop.
"""

from __future__ import annotations

import functools
import json
from importlib import resources
from typing import Any

from gaitopt.errors import InputError


@functools.lru_cache(maxsize=1)
def table2() -> list[dict[str, Any]]:
    """The rows of ``gaitopt/sim/table2.json`` (see its ``doc``)."""
    data = json.loads(resources.files("gaitopt.sim").joinpath("table2.json").read_text())
    return list(data["rows"])


def row_cells(row: str) -> list[dict[str, Any]]:
    """The cells of ``--row K`` (every friction angle of row K) or ``--row K.J`` (the J-th):
    ``[{"row", "cell", "a", "b", "mu_deg", "paper": {...}}]``."""
    text = str(row).strip()
    k_s, _, j_s = text.partition(".")
    rows = table2()
    try:
        k = int(k_s)
        j = int(j_s) if j_s else None
    except ValueError:
        raise InputError("--row", row, "must be K or K.J (integers)", "gaitopt run") from None
    if not 1 <= k <= len(rows):
        raise InputError("--row", row, f"Table II has rows 1..{len(rows)}", "gaitopt run")
    r = rows[k - 1]
    cells = r["cells"]
    if j is not None and not 1 <= j <= len(cells):
        raise InputError("--row", row, f"row {k} has friction cells 1..{len(cells)}",
                         "gaitopt run")
    out = []
    for n, c in enumerate(cells, start=1):
        if j is not None and n != j:
            continue
        out.append({"row": k, "cell": n, "a": r["a"], "b": round(r["a"] * r["b_over_a"], 6),
                    "mu_deg": float(c["mu_deg"]), "paper": c})
    return out
