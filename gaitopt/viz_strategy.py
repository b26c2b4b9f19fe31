"""Drawings of strategies in the style of the paper's Figure 3: DOT text and a PNG.

Each node is labelled by the variables true in it (booleans by name, integers as ``name=value``;
a variable not shown is false), one per line, with the node id on top. The DOT text is written
directly (graphviz is not needed); the PNG is drawn with matplotlib on a networkx layout
(Kamada-Kawai for small strategies, spring layout for large ones; strategies with an integer
variable, the planners' sector ``t``, are drawn in one column per value with one-line labels).
Self-loops (the paper's *free manipulation* states) are drawn as small loops above the node.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gaitopt.errors import InputError


def node_label(state: dict[str, Any], order: list[str]) -> list[str]:
    """The Figure 3 label lines of a valuation: true booleans by name, integers ``name=value``."""
    out = []
    for name in order:
        v = state[name]
        if isinstance(v, bool):
            if v:
                out.append(name)
        else:
            out.append(f"{name}={v}")
    return out


def _strategy_dict(strategy: Any) -> dict[str, Any]:
    d = strategy.to_json() if hasattr(strategy, "to_json") else strategy
    if not isinstance(d, dict) or "nodes" not in d:
        raise InputError("strategy", type(strategy).__name__,
                         "expected a Strategy or a strategy-file dict", "viz_strategy")
    return d


def to_dot(strategy: Any, title: str | None = None) -> str:
    """DOT text of ``strategy`` (a :class:`~gaitopt.synth.Strategy` or its JSON dict).

    Initial nodes are drawn with a double border; labels are :func:`node_label` lines.
    """
    d = _strategy_dict(strategy)
    order = list(d["env"]) + list(d["sys"])
    lines = [f'digraph "{title or d["spec"]}" {{', '  node [shape=ellipse, fontsize=10];']
    for n in d["nodes"]:
        lab = "\\n".join([str(n["id"]), *node_label(n["state"], order)])
        shape = ', peripheries=2' if n.get("initial") else ""
        lines.append(f'  n{n["id"]} [label="{lab}"{shape}];')
    for n in d["nodes"]:
        for s in n["succ"]:
            lines.append(f"  n{n['id']} -> n{s};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _columns(nodes: list[dict[str, Any]], key: str) -> dict[int, tuple[float, float]]:
    """Layered layout: one column per value of the integer variable ``key`` (the sector ``t``
    of the planners), nodes stacked by id inside a column."""
    values = sorted({n["state"][key] for n in nodes})
    col = {v: i for i, v in enumerate(values)}
    rows: dict[Any, int] = {}
    pos: dict[int, tuple[float, float]] = {}
    for n in nodes:
        v = n["state"][key]
        pos[n["id"]] = (float(col[v]) * 4.0, -float(rows.get(v, 0)))
        rows[v] = rows.get(v, 0) + 1
    return pos


def write_dot(strategy: Any, path: str | Path) -> None:
    """Write :func:`to_dot` of ``strategy`` to ``path``."""
    try:
        Path(path).write_text(to_dot(strategy))
    except OSError as exc:
        raise InputError("path", str(path), f"cannot write: {exc.strerror}", "write_dot") from None


#: points between an arrow's end and its node's centre
SHRINK_PT = 14.0


def draw_png(strategy: Any, path: str | Path, title: str | None = None, seed: int = 0) -> None:
    """Draw ``strategy`` to the PNG file ``path`` (matplotlib's Agg canvas; no display needed).

    Figure size grows with the node count; ``seed`` fixes the spring layout. The figure is
    built without pyplot (its import is about a third of a small drawing's time, and it would
    switch the process's backend), and networkx is imported only for the layouts it computes.
    """
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import FancyArrowPatch

    d = _strategy_dict(strategy)
    order = list(d["env"]) + list(d["sys"])
    ids = [n["id"] for n in d["nodes"]]
    edges = list(dict.fromkeys((n["id"], s) for n in d["nodes"] for s in n["succ"]))
    count = max(1, len(d["nodes"]))
    ints = [k for k in order if d["nodes"] and not isinstance(d["nodes"][0]["state"][k], bool)]
    pos: dict[int, tuple[float, float]]
    if ints and count > 12:
        pos = _columns(d["nodes"], ints[0])
    elif count <= 1:
        pos = {n: (0.0, 0.0) for n in ids}
    else:
        import networkx as nx

        g = nx.DiGraph()
        g.add_nodes_from(ids)
        g.add_edges_from(edges)
        if count <= 60:
            und = nx.Graph(g)
            und.remove_edges_from(nx.selfloop_edges(und))
            pos = nx.kamada_kawai_layout(und)
        else:
            pos = nx.spring_layout(g, seed=seed, k=2.0 / count ** 0.5)
    xs = [p[0] for p in pos.values()]
    ys = [p[1] for p in pos.values()]
    layered = bool(ints) and count > 12
    if layered:
        fig = Figure(figsize=(min(80.0, 2.0 + 2.6 * len(set(xs))),
                              min(80.0, 2.0 + 0.32 * (max(ys) - min(ys) + 1))))
    else:
        side = min(40.0, 5.0 + 1.1 * count ** 0.5 * 2)
        fig = Figure(figsize=(side, side * 0.8))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_axis_off()
    span = max(max(xs) - min(xs), max(ys) - min(ys), 1e-9)
    r = (0.3 if layered else 0.035 * span) if count > 1 else 0.1
    fontsize = 7 if layered else 9 if count <= 30 else 7 if count <= 80 else 5
    for n in d["nodes"]:
        x, y = pos[n["id"]]
        text = (" " if layered else "\n").join(node_label(n["state"], order)) or "(all false)"
        ax.text(x, y, text, ha="center", va="center", fontsize=fontsize,
                bbox={"boxstyle": "round,pad=0.3", "fc": "#fff7d6" if n.get("initial") else "white",
                      "ec": "black", "lw": 1.6 if n.get("initial") else 0.8})
    ax.set_xlim(min(xs) - (2.0 if layered else 3 * r), max(xs) + (2.0 if layered else 3 * r))
    ax.set_ylim(min(ys) - 3 * r, max(ys) + 4 * r)
    ax.set_title(title or f"{d['spec']} ({len(d['nodes'])} states)")
    # the axes fill the figure (the limits above keep a margin round the nodes), so the PNG
    # needs no bbox_inches="tight", which draws every patch twice (half the time of a drawing)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=1.0 - 0.5 / fig.get_figheight())
    # edges last, once the limits and the axes' place are fixed: each arrow is shortened by
    # SHRINK_PT at both ends here, in display coordinates, with numpy; matplotlib's own
    # shrinkA/shrinkB clip every path with a bezier search (a quarter of a large drawing).
    # They are added with add_artist, not add_patch: the limits are set, and add_patch's
    # update of the data limits from each curved path is a fifth of a large drawing.
    to_px = ax.transData
    px = SHRINK_PT * fig.dpi / 72.0
    for u, v in edges:
        if u == v:
            x, y = pos[u]
            loop = FancyArrowPatch((x - r * 0.5, y + r * 0.8), (x + r * 0.5, y + r * 0.8),
                                   connectionstyle="arc3,rad=-2.2", arrowstyle="-|>",
                                   mutation_scale=10, lw=0.8, color="0.3", shrinkA=0,
                                   shrinkB=0)
            ax.add_artist(loop)
            continue
        a, b = to_px.transform([pos[u], pos[v]])
        length = float(np.hypot(*(b - a)))
        if length <= 2.0 * px:
            continue  # the two boxes touch: no room for an arrow
        step = (b - a) * (px / length)
        start, end = to_px.inverted().transform([a + step, b - step])
        arrow = FancyArrowPatch(tuple(start), tuple(end), arrowstyle="-|>", mutation_scale=10,
                                lw=0.4 if layered else 0.7, color="0.45", shrinkA=0,
                                shrinkB=0, connectionstyle="arc3,rad=0.08",
                                alpha=0.6 if layered else 1.0)
        ax.add_artist(arrow)
    try:
        fig.savefig(str(path), dpi=90)
    except OSError as exc:
        raise InputError("path", str(path), f"cannot write: {exc.strerror}", "draw_png") from None
