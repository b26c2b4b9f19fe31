"""Figure 2 of the paper: the FC region of an ellipse with its rectangle approximation (left) and
the target grasps of one start interval (right). matplotlib lives here, never in gaitopt.core.

Left panel: the (u1, u2) plane (rad; ``x(u) = (a cos u, b sin u)``) with the FC region of
Proposition 1 sampled on a grid (grey), the certified inscribed rectangles of the database
(red) and the chosen start interval's row (outlined). Right panel: the ellipse in its body frame
(m), the start interval in red, its target intervals coloured along a spectrum, and chords from
the start interval's midpoint to each target interval's midpoint.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from gaitopt.core.database import GraspDatabase
from gaitopt.core.fc import fc_region
from gaitopt.core.shapes import Ellipse
from gaitopt.errors import InputError

__all__ = ["default_interval", "figure2", "save_figure2"]


def default_interval(db: GraspDatabase) -> int:
    """The start interval with the most targets (ties: the lowest index)."""
    return int(np.argmax(db.matrix.sum(axis=1)))


def figure2(db: GraspDatabase, interval: int | None = None, n_grid: int = 512) -> Figure:
    """Build the Figure 2 plot for ``db`` (an ellipse database) and start ``interval``."""
    shape = db.shape
    if not isinstance(shape, Ellipse):
        raise InputError("shape", shape, "Figure 2 is drawn for ellipses only", "figure2")
    k = default_interval(db) if interval is None else int(interval)
    if not 0 <= k < db.N:
        raise InputError("interval", interval, f"must be in 0..{db.N - 1}", "figure2")
    fig = Figure(figsize=(11.0, 5.2), dpi=110)
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    two_pi = 2.0 * math.pi

    # -- left: FC region and rectangles
    _, mask = fc_region(shape, db.mu_deg, n_grid)
    ax1.imshow(
        mask.T,
        origin="lower",
        extent=(0.0, two_pi, 0.0, two_pi),
        cmap=ListedColormap(["white", "0.75"]),
        interpolation="nearest",
    )
    h = db.h
    ii, jj = np.nonzero(db.matrix)
    rects = [Rectangle((i * h, j * h), h, h) for i, j in zip(ii, jj, strict=True)]
    ax1.add_collection(
        PatchCollection(rects, facecolor="tab:red", edgecolor="darkred", linewidth=0.2, alpha=0.6)
    )
    ax1.add_patch(Rectangle((k * h, 0.0), h, two_pi, fill=False, edgecolor="blue", linewidth=1.2))
    ax1.set_xlim(0.0, two_pi)
    ax1.set_ylim(0.0, two_pi)
    ax1.set_xlabel("$u_1$ (rad)")
    ax1.set_ylabel("$u_2$ (rad)")
    ax1.set_title(
        f"FC region (grey) and {int(db.matrix.sum())} rectangles (red)\n"
        f"N={db.N}, $\\mu$={db.mu_deg:g} deg, coverage={db.coverage:.3f}",
        fontsize=10,
    )
    ax1.set_aspect("equal")

    # -- right: the ellipse, the start interval and its targets
    uu = np.linspace(0.0, two_pi, 721)
    xy = shape.point(uu)
    ax2.plot(xy[:, 0], xy[:, 1], color="0.6", linewidth=1.0)
    targets = db.target_indices(k)
    cmap = colormaps["viridis"]
    mid_k = shape.point((k + 0.5) * h)
    chords = []
    for n, j in enumerate(targets):
        seg = shape.point(np.linspace(j * h, (j + 1) * h, 12))
        color = cmap(n / max(1, len(targets) - 1))
        ax2.plot(seg[:, 0], seg[:, 1], color=color, linewidth=4.0, solid_capstyle="butt")
        chords.append([mid_k, shape.point((j + 0.5) * h)])
    if chords:
        ax2.add_collection(LineCollection(chords, colors="0.5", linewidths=0.4, alpha=0.6))
    seg = shape.point(np.linspace(k * h, (k + 1) * h, 12))
    ax2.plot(seg[:, 0], seg[:, 1], color="tab:red", linewidth=6.0, solid_capstyle="butt")
    ax2.set_aspect("equal")
    lim = 1.15 * shape.r_max
    ax2.set_xlim(-lim, lim)
    ax2.set_ylim(-lim, lim)
    ax2.set_xlabel("x (m, body frame)")
    ax2.set_ylabel("y (m, body frame)")
    lo, hi = db.intervals[k]
    ax2.set_title(
        f"interval {k} = [{lo:.3f}, {hi:.3f}] rad (red): {len(targets)} targets\n"
        f"a={shape.a:g} m, b={shape.b:g} m",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def save_figure2(
    db: GraspDatabase,
    path: str | Path,
    interval: int | None = None,
    n_grid: int = 512,
    *,
    source: str = "save_figure2",
) -> Path:
    """Draw Figure 2 (:func:`figure2`) and write it to ``path`` (PNG). Returns the path.

    A bad or unwritable path raises :class:`InputError` (param ``plot``, from ``source``)
    instead of the imaging library's ``OSError``.
    """
    p = Path(path)
    if p.suffix.lower() != ".png":
        raise InputError("plot", str(path), "must be a .png file", source)
    if not p.parent.is_dir():
        raise InputError("plot", str(path), f"directory {str(p.parent)!r} does not exist",
                         source)
    fig = figure2(db, interval, n_grid)
    try:
        fig.savefig(p)
    except OSError as exc:
        raise InputError("plot", str(path), f"cannot write: {exc.strerror or exc}",
                         source) from None
    return p
