"""The force-closure grasp database of paper Section II, step 3.

The boundary is cut into ``N`` subintervals ``I_k = [2 pi k/N, 2 pi (k+1)/N]`` of the shape's
parameter ``u`` (rad; for the ellipse ``x(u) = (a cos u, b sin u)``). Interval ``j`` is a
*target* of start interval ``i`` when **every** pair ``(u1, u2)`` in the rectangle
``I_i x I_j`` is force closure (Proposition 1, :mod:`gaitopt.core.fc`, friction angle
``mu_deg`` in degrees, coefficient ``tan(mu_deg)``): the rectangles are inscribed in the FC
region. Adjacent targets are merged into maximal contiguous ranges; the merge is always sound,
since every pair of the union lies in one of the rectangles. A range that wraps past ``2 pi`` is
reported as two ranges, ``[lo, 2 pi]`` and ``[0, hi]``, so every ``u`` stays in ``[0, 2 pi]``.

Soundness is *proved*, not sampled. A rectangle is FC iff each of the four functions
``g_k(u1, u2)`` of Proposition 1 is > 0 on all of it. Each ``g_k`` is Lipschitz with the explicit
constants of :func:`gaitopt.core.fc.fc_lipschitz` (``L_own`` in its own contact's parameter,
``L_other`` in the other's), so on a cell with centre ``c`` and half-widths ``w1, w2``:
``g_k >= g_k(c) - L_1 w1 - L_2 w2``. A branch-and-bound per rectangle and function certifies a
cell when this lower bound is > 0, rejects the rectangle as soon as a cell centre has
``g_k <= 0`` (a non-FC point inside), and otherwise splits the cell in four, up to
``max_depth`` levels; a rectangle still undecided there, or dropped by the per-level work
budget ``max_cells`` (which only bites near ``mu_deg = 90``), is rejected (conservative). So every
reported rectangle is FC up to floating-point rounding (the bounds have margins of order 1e-6 m,
far above rounding at 1e-17 m), and only rectangles within ~``L h / 2^max_depth`` of the FC
region's boundary can be lost. We chose this over dense sampling of corners and edges because
sampling cannot rule out a thin non-FC sliver between samples; the Lipschitz bound can. The tests
still sample every rectangle densely and check the bound itself against finite differences.

``coverage`` = area of the certified rectangles / area of the FC region, the latter estimated on
a fine grid (``n_grid^2`` cell centres, default 1024^2; 2048^2 changes it by < 1e-4).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from gaitopt.core.fc import check_mu_deg, fc_area_fraction, fc_inequalities, fc_lipschitz
from gaitopt.core.shapes import ConvexShape
from gaitopt.errors import InputError

__all__ = ["GraspDatabase", "certify_rectangles"]

Array = NDArray[np.float64]
TWO_PI = 2.0 * math.pi


#: the most sub-cells one refinement level of :func:`certify_rectangles` evaluates
MAX_CELLS = 1 << 20


def _within_budget(
    open_: NDArray[np.bool_], cell_rect: NDArray[np.int64], ok: NDArray[np.bool_], budget: int
) -> NDArray[np.bool_]:
    """Keep at most ``budget`` open cells: the rectangles with the fewest open cells go on,
    the others are rejected in ``ok`` (conservative, so the result stays sound)."""
    n_open = int(np.count_nonzero(open_))
    if n_open <= budget:
        return open_
    rects, counts = np.unique(cell_rect[open_], return_counts=True)
    order = np.argsort(counts, kind="stable")
    keep = order[np.cumsum(counts[order]) <= budget]
    dropped = np.setdiff1d(rects, rects[keep])
    ok[dropped] = False
    return open_ & ~np.isin(cell_rect, dropped)


def certify_rectangles(
    shape: ConvexShape, mu_deg: float, N: int, max_depth: int = 10, max_cells: int = MAX_CELLS
) -> NDArray[np.bool_]:
    """(N, N) boolean matrix: ``M[i, j]`` is True iff the rectangle ``I_i x I_j`` is certified
    FC by the Lipschitz branch-and-bound of the module docstring. ``mu_deg`` in degrees.

    ``max_cells`` bounds the work and memory of one refinement level (near ``mu_deg = 90`` the
    FC region hugs the diagonal ``u1 = u2``, where ``g_k`` vanishes quadratically, and an
    unbounded refinement took minutes and gigabytes at N = 1024): past it, the rectangles with
    the most undecided cells are rejected, which is conservative (never unsound)."""
    h = TWO_PI / N
    L_own, L_other = fc_lipschitz(shape, mu_deg)
    idx = np.arange(N)
    c1 = ((idx[:, None] + 0.5) * h) * np.ones((1, N))
    c2 = ((idx[None, :] + 0.5) * h) * np.ones((N, 1))
    g = fc_inequalities(c1, c2, shape, mu_deg)  # (N, N, 4)
    alive = np.all(g > 0.0, axis=-1)  # a non-FC centre rejects the rectangle at once
    rect = np.flatnonzero(alive.ravel())
    # one cell per (rectangle, function): centre, half-width (the same in u1 and u2)
    cell_rect = np.repeat(rect, 4)
    cell_k = np.tile(np.arange(4), len(rect))
    cell_c1 = c1.ravel()[cell_rect]
    cell_c2 = c2.ravel()[cell_rect]
    cell_val = g.reshape(-1, 4)[cell_rect, cell_k]
    w = h / 2.0
    ok = alive.ravel().copy()
    offs = np.array([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]])
    for depth in range(max_depth + 1):
        if cell_rect.size == 0:
            break
        # own parameter is u1 for g1, g2 and u2 for g3, g4; half-widths are equal here
        lower = cell_val - (L_own + L_other) * w
        bad = cell_val <= 0.0
        ok[np.unique(cell_rect[bad])] = False
        open_ = (lower <= 0.0) & ok[cell_rect]
        if depth == max_depth:
            ok[np.unique(cell_rect[open_])] = False
            break
        open_ = _within_budget(open_, cell_rect, ok, max_cells // 4)
        cell_rect = np.repeat(cell_rect[open_], 4)
        cell_k = np.repeat(cell_k[open_], 4)
        w = w / 2.0
        cell_c1 = (np.repeat(cell_c1[open_], 4).reshape(-1, 4) + offs[:, 0] * w).ravel()
        cell_c2 = (np.repeat(cell_c2[open_], 4).reshape(-1, 4) + offs[:, 1] * w).ravel()
        if cell_rect.size:
            gv = fc_inequalities(cell_c1, cell_c2, shape, mu_deg)
            cell_val = gv[np.arange(cell_rect.size), cell_k]
        else:
            cell_val = np.zeros(0)
    mat = ok.reshape(N, N)
    # FC is symmetric in the two contacts; keep only pairs certified both ways (conservative)
    return np.asarray(mat & mat.T)


class GraspDatabase:
    """Force-closure grasp database for ``shape`` with friction angle ``mu_deg`` (degrees,
    coefficient ``tan(mu_deg)``) and ``N`` boundary subintervals (default 64).

    Attributes: ``intervals`` (N, 2) ``[u_lo, u_hi]`` (rad); ``matrix`` (N, N) bool, ``matrix[i,
    j]`` True iff ``I_i x I_j`` is a certified FC rectangle. Bad input raises
    :class:`gaitopt.errors.InputError`.
    """

    def __init__(
        self,
        shape: ConvexShape,
        mu_deg: float,
        N: int = 64,
        max_depth: int = 10,
        n_grid: int = 1024,
    ) -> None:
        self.shape = shape
        self.mu_deg = check_mu_deg(mu_deg, "GraspDatabase")
        if isinstance(N, bool) or int(N) != N or not 4 <= int(N) <= 4096:
            raise InputError("N", N, "must be an integer in 4..4096", "GraspDatabase")
        if int(max_depth) != max_depth or not 0 <= int(max_depth) <= 20:
            raise InputError("max_depth", max_depth, "must be an integer in 0..20", "GraspDatabase")
        if int(n_grid) != n_grid or not 16 <= int(n_grid) <= 8192:
            raise InputError("n_grid", n_grid, "must be an integer in 16..8192", "GraspDatabase")
        self.N = int(N)
        self.n_grid = int(n_grid)
        edges = np.arange(self.N + 1) * (TWO_PI / self.N)
        self.intervals: Array = np.stack([edges[:-1], edges[1:]], axis=-1)
        self.matrix: NDArray[np.bool_] = certify_rectangles(
            shape, self.mu_deg, self.N, int(max_depth)
        )
        self._fc_fraction: float | None = None

    def __repr__(self) -> str:
        return f"GraspDatabase({self.shape!r}, mu_deg={self.mu_deg}, N={self.N})"

    @property
    def h(self) -> float:
        """Interval width ``2 pi / N`` (rad)."""
        return TWO_PI / self.N

    def index_of(self, u: float) -> int:
        """Index of the interval containing ``u`` (rad, taken modulo 2 pi)."""
        uu = float(u)
        if not math.isfinite(uu):
            raise InputError("u", u, "must be finite", "GraspDatabase.index_of")
        return math.floor((uu % TWO_PI) / self.h) % self.N

    def target_indices(self, i: int) -> NDArray[np.int64]:
        """Indices (sorted) of the target intervals of start interval ``i``."""
        return np.flatnonzero(self.matrix[self._check_i(i)]).astype(np.int64)

    def target_ranges(self, i: int) -> list[tuple[int, int]]:
        """Maximal runs of consecutive target indices ``(first, last)`` of start interval ``i``,
        cyclic: a run through ``N - 1 -> 0`` is returned as ``(first, last)`` with
        ``first > last``."""
        row = self.matrix[self._check_i(i)]
        if row.all():
            return [(0, self.N - 1)]
        if not row.any():
            return []
        start = int(np.flatnonzero(~row)[0])  # rotate so we start just after a non-target
        runs: list[tuple[int, int]] = []
        k = 0
        while k < self.N:
            j = (start + k) % self.N
            if row[j]:
                first = j
                while k + 1 < self.N and row[(start + k + 1) % self.N]:
                    k += 1
                runs.append((first, (start + k) % self.N))
            k += 1
        return sorted(runs)

    def targets(self, i: int) -> list[tuple[float, float]]:
        """Target ranges ``[(u_lo, u_hi), ...]`` (rad, within ``[0, 2 pi]``) of start interval
        ``i``: merged contiguous targets; a range wrapping past 2 pi is split in two."""
        out: list[tuple[float, float]] = []
        for first, last in self.target_ranges(i):
            lo = float(self.intervals[first, 0])
            hi = float(self.intervals[last, 1])
            if first <= last:
                out.append((lo, hi))
            else:
                out.append((lo, TWO_PI))
                out.append((0.0, hi))
        return sorted(out)

    def is_fc_pair(self, u1: float, u2: float) -> bool:
        """True if ``(u1, u2)`` (rad) lies in a certified rectangle (hence is FC)."""
        return bool(self.matrix[self.index_of(u1), self.index_of(u2)])

    @property
    def fc_fraction(self) -> float:
        """Fraction of the (u1, u2) torus that is FC, grid estimate with ``n_grid^2`` cells."""
        if self._fc_fraction is None:
            self._fc_fraction = fc_area_fraction(self.shape, self.mu_deg, self.n_grid)
        return self._fc_fraction

    @property
    def rectangle_fraction(self) -> float:
        """Fraction of the torus covered by the certified rectangles (exact: count / N^2)."""
        return float(self.matrix.sum()) / self.N**2

    @property
    def coverage(self) -> float:
        """Area of the rectangles / area of the FC region (0 if the FC region is empty)."""
        f = self.fc_fraction
        return self.rectangle_fraction / f if f > 0.0 else 0.0

    def to_dict(self) -> dict[str, object]:
        """The ``gaitopt grasps --json`` document (``a``, ``b`` added by the caller for ellipses):
        ``{"mu_deg", "N", "intervals": [{"index", "u", "targets"}], "coverage"}``."""
        return {
            "mu_deg": self.mu_deg,
            "N": self.N,
            "intervals": [
                {
                    "index": i,
                    "u": [float(self.intervals[i, 0]), float(self.intervals[i, 1])],
                    "targets": [[lo, hi] for lo, hi in self.targets(i)],
                }
                for i in range(self.N)
            ],
            "coverage": self.coverage,
        }

    def _check_i(self, i: int) -> int:
        ii = int(i)
        if not 0 <= ii < self.N:
            raise InputError("i", i, f"interval index must be in 0..{self.N - 1}", "GraspDatabase")
        return ii

