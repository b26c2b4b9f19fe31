"""The paper's Table II (ICRA 2012), as data: the reference column of campaign reports.

Each row is one line of the paper's table; rows with several friction angles list one value
per angle (where the paper prints one value for several angles, it is repeated). ``dt_s`` is
the simulated time in seconds, ``None`` where the paper prints "n/a" (failed runs).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PaperRow:
    """One line of Table II: friction angles ``mu_deg`` (degrees), semi-minor axis ``a``
    (metres), ``b_over_a``, and per angle the net rotation ``dphi_deg`` (degrees), simulated
    time ``dt_s`` (seconds or None) and whether the gait worked."""

    mu_deg: tuple[float, ...]
    a: float
    b_over_a: float
    dphi_deg: tuple[float, ...]
    dt_s: tuple[float | None, ...]
    works: tuple[bool, ...]


TABLE2: tuple[PaperRow, ...] = (
    PaperRow((45.0,), 0.06, 1.3, (318.22,), (14.8,), (True,)),
    PaperRow((40.0, 35.0, 30.0), 0.07, 1.1, (643.3,) * 3, (29.3, 28.6, 26.2), (True,) * 3),
    PaperRow((35.0, 30.0), 0.07, 1.1, (643.3,) * 2, (28.6, 26.2), (True, True)),
    PaperRow((45.0,), 0.08, 1.1, (523.9,), (28.2,), (True,)),
    PaperRow((45.0, 35.0), 0.065, 1.25, (628.5, 234.9), (28.3, None), (True, False)),
    PaperRow((30.0, 25.0, 20.0), 0.08, 1.0, (612.4, 225.4, 225.4), (26.4, None, None),
             (True, False, False)),
)


def table2_cells() -> list[tuple[float, float, float]]:
    """The distinct (mu_deg, a, b_over_a) cells of Table II, in table order (10 cells)."""
    cells: list[tuple[float, float, float]] = []
    for row in TABLE2:
        for mu in row.mu_deg:
            c = (mu, row.a, row.b_over_a)
            if c not in cells:
                cells.append(c)
    return cells
