"""timeline.png: one lane per robot, its state over time, with the
avoidance decisions, sprays, collisions, crop damage and faults on it."""
import numpy as np

from sim.replay.colours import STATE_COLOURS
from sim.replay.data import STATES, segments


def draw(run, path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch
    from matplotlib.lines import Line2D

    n = len(run.ids)
    fig = Figure(figsize=(14, 1.6 + 0.55 * n), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    lane = {i: n - 1 - k for k, i in enumerate(run.ids)}
    for k, i in enumerate(run.ids):
        y = lane[i]
        t_ms = np.rint(run.times * 1000).astype(np.int64)
        for t0, t1, s in segments(t_ms, run.state[:, k]):
            name = STATES[s] if 0 <= s < len(STATES) else "no_fix"
            ax.broken_barh([(t0 / 1000.0, (t1 - t0) / 1000.0)], (y - 0.3, 0.6),
                           facecolors=STATE_COLOURS[name], edgecolor="none")
    marks = {"avoid": ("v", "black", 30), "spray": ("|", "#006d2c", 60),
             "collision": ("X", "red", 90), "crop_damage": ("*", "#a50f15", 90),
             "watchdog": ("s", "#636363", 25)}
    at = {k: [] for k in marks}
    lost = []
    faults = []
    for ev in run.events:
        kind = ev.get("type")
        t = ev["t_ms"] / 1000.0
        if kind == "fault":
            if ev.get("fault") == "unresponsive":
                lost.append((t, lane.get(ev["robot"], 0)))
            elif ev.get("phase") == "start":
                faults.append((t, ev.get("fault", "")))
        elif kind in marks:
            for r in ev.get("robots") or [ev.get("robot", 0)]:
                at[kind].append((t, lane.get(r, 0) + (0.4 if kind == "avoid" else 0.0)))
    # one scatter per kind (one per event is slow with thousands of events)
    for kind, pts in at.items():
        if pts:
            m, c, size = marks[kind]
            xy = np.array(pts)
            ax.scatter(xy[:, 0], xy[:, 1], marker=m, color=c, s=size, zorder=4,
                       linewidths=1.0)
    if lost:
        xy = np.array(lost)
        ax.scatter(xy[:, 0], xy[:, 1], marker="D", color="crimson", s=40, zorder=5)
    for t, name in faults:
        ax.axvline(t, color="crimson", lw=0.8, ls=":", zorder=1)
        ax.text(t, n - 0.45, name, color="crimson", fontsize=7, rotation=90, va="bottom",
                ha="right")
    ax.set_yticks([lane[i] for i in run.ids], ["R%d" % i for i in run.ids])
    ax.set_ylim(-0.7, n - 0.2 + (0.9 if faults else 0.3))
    ax.set_xlim(0, max(run.end_s, 1.0))
    ax.set_xlabel("sim time (s)")
    ax.set_title("timeline: " + run.title, fontsize=10)
    ax.grid(True, axis="x", lw=0.3, alpha=0.6)
    handles = [Patch(color=STATE_COLOURS[s], label=s) for s in STATES]
    handles += [Line2D([], [], ls="", marker=m, color=c, label=k.replace("_", " "))
                for k, (m, c, _) in marks.items()]
    handles.append(Line2D([], [], color="crimson", ls=":", label="fault"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=7,
              frameon=False)
    fig.tight_layout()
    fig.savefig(str(path), format="png")
    return path
