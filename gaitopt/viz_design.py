"""Draw a designed hand (:mod:`gaitopt.design`): the object at phi = 0, the finger bases and
their reach, each finger's contact windows (where it can hold the boundary, per elbow
branch, :func:`gaitopt.core.placement.contact_arcs`) and one configuration per finger holding
the middle of its widest window."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np


def plot_design(d: Any, path: str | Path) -> None:
    """Write the drawing of design ``d`` (:class:`gaitopt.design.Design`) to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gaitopt.core.placement import contact_arcs
    from gaitopt.core.shapes import Ellipse

    hand = d.hand()
    shape = Ellipse(d.a, d.b)
    fig, ax = plt.subplots(figsize=(6.4, 6.4))
    u = np.linspace(0, 2 * math.pi, 400)
    pts = shape.point(u)
    ax.fill(pts[:, 0], pts[:, 1], color="0.85", zorder=1)
    ax.plot(pts[:, 0], pts[:, 1], color="0.3", lw=1, zorder=2)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    reach = hand.len1 + hand.len2
    for i in range(hand.M):
        c = colors[i % len(colors)]
        bx, by = hand.base_positions[i]
        ax.add_patch(plt.Circle((bx, by), reach, fill=False, ls=":", color=c, lw=0.8))
        ax.plot([bx], [by], "s", color=c, ms=7, zorder=4)
        ax.annotate(f"{i}", (bx, by), textcoords="offset points", xytext=(6, 6), color=c)
        arcs: Any = contact_arcs(hand, i, shape, 0.0, n=1440)
        best = None
        for k, elbow in enumerate((1, -1)):
            ok = arcs[elbow]["ok"]
            ang = arcs["angle"]
            psi = math.atan2(by, bx)
            # boundary points of the window, drawn just outside the object
            th = ang[ok] + psi
            r = 1.0 + 0.04 * (k + 1)
            xy = np.stack([np.cos(th), np.sin(th)], axis=1)
            rad = np.array([_radius(shape, t) for t in th]) * r
            ax.scatter(xy[:, 0] * rad, xy[:, 1] * rad, s=2, color=c,
                       marker="o" if elbow > 0 else "x", zorder=3)
            w = arcs[elbow]["window"]
            if w is not None and (best is None or w[1] - w[0] > best[1] - best[0]):
                best = (w[0], w[1], elbow)
        if best is not None:
            mid = 0.5 * (best[0] + best[1]) + math.atan2(by, bx)
            p = np.array([math.cos(mid), math.sin(mid)]) * _radius(shape, mid)
            th_i = hand.ik(p, i, best[2])
            if th_i is not None:
                seg = hand.capsules(th_i, i)
                chain = np.vstack([seg[0, 0], seg[:, 1]]) if seg.ndim == 3 else seg
                ax.plot(chain[:, 0], chain[:, 1], "-o", color=c, lw=2.5, ms=3, zorder=5)
    sc = d.scores
    ax.set_title(f"a = {d.a:g} m, b = {d.b:g} m, mu = {d.mu_deg:g} deg, M = {d.M}: "
                 f"viable {sc['viable']}\nmargin {sc['margin_deg']:.1f} deg, "
                 f"{sc['rotation_per_switch_deg']:.2f} deg per switch "
                 "(windows: o elbow +1, x elbow -1)", fontsize=9)
    ax.set_aspect("equal")
    lim = max(d.R_m) + 0.01
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("x (m, palm)")
    ax.set_ylabel("y (m, palm)")
    fig.tight_layout()
    fig.savefig(str(path), dpi=120)
    plt.close(fig)


def _radius(shape: Any, polar: float) -> float:
    """Distance (m) from the centre to the ellipse boundary along polar angle ``polar``."""
    c, s = math.cos(polar), math.sin(polar)
    return 1.0 / math.sqrt((c / shape.a) ** 2 + (s / shape.b) ** 2)
