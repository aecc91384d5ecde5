"""A PNG picture of the field, the targets, the driven paths and what
happened where (matplotlib Agg, no window)."""
from __future__ import annotations

import numpy as np

from sim.replay.colours import robot_colour
from sim.world.geometry import FieldGeometry


def draw(path_png, geometry: FieldGeometry, targets, sprayed, paths, garages, title="",
         events=(), radius=0.3):
    """The field with each robot's driven path, where it ended (a disc of
    its size), the targets sprayed or not, and from `events` the avoidance
    decisions, collisions and crop damage where they happened."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    g = geometry
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 2)
    sprayed = np.asarray(sprayed, dtype=bool).reshape(-1)
    garages = np.asarray(garages, dtype=np.float64).reshape(-1, 2)

    fig = Figure(figsize=(14, 9), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)

    # headland outline
    out = g.outline()
    ax.plot(out[:, 0], out[:, 1], color="0.35", lw=1.0, label="headland")
    # working paths
    for j in range(1, g.rows + 1):
        a, b = g.row_ends(j)
        ax.plot([a[0], b[0]], [a[1], b[1]], color="0.7", lw=0.6, zorder=1)
    # crop rows
    for k in range(g.crop_rows):
        a, b = g.crop_row_ends(k)
        ax.plot([a[0], b[0]], [a[1], b[1]], color="tab:green", lw=1.0, ls="--",
                alpha=0.6, zorder=1)
    # garages
    if garages.size:
        ax.scatter(garages[:, 0], garages[:, 1], marker="s", s=90, facecolors="none",
                   edgecolors="k", linewidths=1.2, zorder=4, label="garage")
    # targets
    if targets.size:
        sp = sprayed if sprayed.shape[0] == targets.shape[0] else np.zeros(len(targets), bool)
        if sp.any():
            ax.scatter(targets[sp, 0], targets[sp, 1], marker="o", s=40, color="tab:green",
                       edgecolors="darkgreen", zorder=5, label="sprayed")
        if (~sp).any():
            ax.scatter(targets[~sp, 0], targets[~sp, 1], marker="x", s=50, color="red",
                       zorder=5, label="not sprayed")
    # driven paths
    cmap = [robot_colour(k) for k in range(len(paths))]
    for i, p in enumerate(paths):
        p = np.asarray(p, dtype=np.float64).reshape(-1, 2)
        if p.shape[0] == 0:
            continue
        # robots share rows and lanes: the first are drawn widest, so every
        # colour stays visible where paths overlap
        lw = 1.0 + 3.0 * (len(paths) - 1 - i) / max(1, len(paths) - 1)
        ax.plot(p[:, 0], p[:, 1], color=cmap[i], lw=lw, alpha=0.9, zorder=3,
                label=f"R{i}", solid_capstyle="butt")
        ax.plot(p[0, 0], p[0, 1], marker="o", ms=4, color=cmap[i], zorder=6)
        end = Circle(tuple(p[-1]), radius, facecolor=cmap[i], edgecolor="k", lw=1.0, zorder=7)
        ax.add_patch(end)
        ax.annotate("R%d" % i, tuple(p[-1]), xytext=(0, radius * 0 + 9),
                    textcoords="offset points", ha="center", fontsize=7, zorder=8)
    _events(ax, events)

    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title)
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False,
              ncol=1 + len(paths) // 25)
    fig.tight_layout()
    fig.savefig(path_png, format="png")
    return path_png


# event marks: black and yellow, clear of the targets' red and green
_MARKS = {"avoid": dict(marker="v", s=28, color="black", label="avoidance decision"),
          "collision": dict(marker="X", s=160, color="gold", edgecolors="black",
                            linewidths=1.2, label="collision"),
          "crop_damage": dict(marker="P", s=110, color="black", edgecolors="gold",
                              linewidths=0.8, label="crop damage")}


def _events(ax, events):
    for kind, style in _MARKS.items():
        xy = np.array([(ev["x"], ev["y"]) for ev in events
                       if ev.get("type") == kind and "x" in ev], dtype=float).reshape(-1, 2)
        if xy.size:
            ax.scatter(xy[:, 0], xy[:, 1], zorder=9, **style)
