"""Figure 4 style pictures of a run: a panel figure (``--frames``) and an animation (``--gif``).

Each panel shows the ellipse at its measured pose, the fingers (links as thick segments, bases
as squares, fingertips in contact in red), and, at the end of a Manipulate, the grasp targets
of the finger that stays in green, as in the paper's Figure 4b. The hand and object are rebuilt
from the run's config (the same deterministic ``default_hand``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from gaitopt.core.hands import make_hand
from gaitopt.core.se2 import g, transform
from gaitopt.core.shapes import Ellipse
from gaitopt.sim.record import Frame, RunRecord


def pick_frames(frames: list[Frame], n: int = 6) -> list[Frame]:
    """Figure 4a-f: start, end of Manipulate, switch, end of Manipulate, switch, final (fewer
    when the run had fewer events)."""
    if not frames:
        return []
    start, final = frames[0], frames[-1]
    middle: list[Frame] = []
    want = "end of Manipulate"
    for f in frames[1:-1]:
        if len(middle) >= n - 2:
            break
        if f.label.startswith(want):
            middle.append(f)
            want = "switch of grasp" if want == "end of Manipulate" else "end of Manipulate"
    return [start, *middle, final]


def _draw(ax: Any, hand: Any, shape: Ellipse, fr: Frame, caption: str) -> None:
    pose = np.asarray(fr.pose, dtype=float)
    gpo = g(float(pose[0]), float(pose[1]), float(pose[2]))
    u = np.linspace(0.0, 2.0 * math.pi, 200)
    ring = transform(gpo, shape.point(u))
    ax.fill(ring[:, 0], ring[:, 1], color="#d8d8e8", zorder=1)
    ax.plot(ring[:, 0], ring[:, 1], color="#333366", lw=1.0, zorder=2)
    # a body-fixed mark so the rotation is visible
    mark = transform(gpo, np.array([[0.0, 0.0], [shape.a * 0.8, 0.0]]))
    ax.plot(mark[:, 0], mark[:, 1], color="#333366", lw=1.0, zorder=2)
    if fr.targets:
        tg = transform(gpo, np.asarray(fr.targets, dtype=float))
        ax.scatter(tg[:, 0], tg[:, 1], s=6, color="tab:green", zorder=3)
    theta = np.asarray(fr.theta, dtype=float)
    for i in range(hand.M):
        seg = hand.capsules(theta[i], i)
        xs = [seg[0, 0, 0], seg[0, 1, 0], seg[1, 1, 0]]
        ys = [seg[0, 0, 1], seg[0, 1, 1], seg[1, 1, 1]]
        ax.plot(xs, ys, color="#444444", lw=3.0, solid_capstyle="round", zorder=4)
        ax.scatter([xs[0]], [ys[0]], marker="s", s=30, color="black", zorder=5)
        ax.scatter([xs[-1]], [ys[-1]], s=18, color="tab:red" if fr.p[i] else "#777777",
                   zorder=6)
        ax.annotate(str(i), (xs[0], ys[0]), textcoords="offset points", xytext=(3, 3),
                    fontsize=7)
    ax.set_aspect("equal")
    r = float(np.max(np.linalg.norm(hand.bases[:, :2, 2], axis=1))) + hand.len1 + hand.len2
    ax.set_xlim(pose[0] - r, pose[0] + r)
    ax.set_ylim(pose[1] - r, pose[1] + r)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(caption, fontsize=8)


def _scene(record: RunRecord) -> tuple[Any, Ellipse]:
    cfg = record.config
    shape = Ellipse(float(cfg["a"]), float(cfg["b"]))
    hand = make_hand(str(cfg.get("hand", "default")), shape, int(cfg.get("M", 3)),
                     float(cfg.get("mu_deg", 45.0)))
    return hand, shape


def _caption(k: int, fr: Frame, phi0: float) -> str:
    net = math.degrees(float(fr.pose[2]) - phi0)
    return f"({chr(ord('a') + k)}) {fr.label}\nphi = {net:.1f} deg, t = {fr.sim_time:.2f} s"


def outcome(record: RunRecord) -> str:
    """How the run ended, for a figure's title: ``works``, ``dropped (reason)`` or
    ``does not work (stop reason)``."""
    if record.dropped:
        return f"dropped ({record.drop_reason})"
    if record.works:
        return "works"
    return f"does not work ({record.stop_reason})"


def draw_frames(record: RunRecord, path: str | Path) -> Path:
    """Write the Figure 4 style panel PNG of ``record`` to ``path`` (directories created)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hand, shape = _scene(record)
    frames = pick_frames(record.frames)
    n = max(1, len(frames))
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.3 * rows), squeeze=False)
    for k, ax in enumerate(axes.flat):
        if k < len(frames):
            _draw(ax, hand, shape, frames[k], _caption(k, frames[k], record.phi0))
        else:
            ax.axis("off")
    cfg = record.config
    fig.suptitle(f"{cfg['controller']}, a = {cfg['a']} m, b = {cfg['b']} m, mu = "
                 f"{cfg['mu_deg']} deg, {cfg['plant']}, primitives {cfg['primitives']}: "
                 f"{outcome(record)}", fontsize=9)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def draw_gif(record: RunRecord, path: str | Path, fps: int = 4) -> Path:
    """Write an animation of every recorded frame of ``record`` to ``path`` (GIF, Pillow)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    hand, shape = _scene(record)
    frames = record.frames or []
    fig, ax = plt.subplots(figsize=(4, 4))

    def update(k: int) -> list[Any]:
        ax.clear()
        _draw(ax, hand, shape, frames[k], _caption(k % 26, frames[k], record.phi0))
        return []

    anim = FuncAnimation(fig, update, frames=max(1, len(frames)), blit=False)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    anim.save(str(out), writer=PillowWriter(fps=fps))
    plt.close(fig)
    return out
