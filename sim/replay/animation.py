"""An animated GIF of a run (matplotlib's animation tools, Pillow writer):
the field, the targets turning sprayed, each robot's disc and trail."""
import pathlib

import numpy as np

from sim.replay.colours import robot_colour


def frame_times(run, fps, seconds):
    """Sim times of the frames: the run from 0 to its end in fps * seconds
    frames (at least 2)."""
    n = max(2, int(round(fps * seconds)))
    return np.linspace(0.0, run.end_s, n)


TRAIL_S = 60.0      # seconds of trail behind each robot (all of it clutters)


def write_gif(run, path, fps=10, seconds=20.0, dpi=80):
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    path = pathlib.Path(path)
    times = frame_times(run, fps, seconds)
    fig = Figure(figsize=(9, 6.5), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    outline, rows, crops = run.field_lines()
    ax.plot(outline[:, 0], outline[:, 1], color="0.35", lw=1.0)
    for r in rows:
        ax.plot(r[:, 0], r[:, 1], color="0.8", lw=0.5)
    for c in crops:
        ax.plot(c[:, 0], c[:, 1], color="tab:green", lw=0.8, ls="--", alpha=0.5)
    g = run.garages
    ax.scatter(g[:, 0], g[:, 1], marker="s", s=60, facecolors="none", edgecolors="k", lw=1.0)
    tg = run.targets
    sprayed_at = np.array([np.inf if s is None else s for s in run.sprayed_s])
    dots = ax.scatter(tg[:, 0], tg[:, 1], s=22, marker="o", zorder=3) if len(tg) else None
    cols = [robot_colour(k) for k in range(len(run.ids))]
    trails = [ax.plot([], [], color=cols[k], lw=1.5, alpha=0.7, zorder=4)[0]
              for k in range(len(run.ids))]
    discs = []
    for k in range(len(run.ids)):
        c = Circle(tuple(run.pos[0, k]), run.radius, color=cols[k], zorder=6)
        ax.add_patch(c)
        discs.append(c)
    labels = [ax.text(0, 0, "R%d" % i, fontsize=7, ha="center", va="center", color="white",
                      zorder=7) for i in run.ids]
    clock = ax.text(0.01, 0.99, "", transform=ax.transAxes, va="top", fontsize=10)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(run.title, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    fig.tight_layout()

    def update(f):
        t = times[f]
        k = run.at(t)
        k0 = run.at(t - TRAIL_S)
        for j in range(len(run.ids)):
            p = run.pos[k0:k + 1, j]
            trails[j].set_data(p[:, 0], p[:, 1])
            discs[j].center = tuple(run.pos[k, j])
            labels[j].set_position(tuple(run.pos[k, j]))
        if dots is not None:
            done = sprayed_at <= t
            dots.set_facecolors(np.where(done[:, None], [0.17, 0.63, 0.17, 1.0],
                                         [0.84, 0.15, 0.16, 1.0]))
        # (the time makes every frame differ: the writer keeps them all)
        clock.set_text("t = %.1f s   sprayed %d/%d" % (t, int((sprayed_at <= t).sum()),
                                                     len(tg)))
        return discs + trails + labels + [clock]

    anim = FuncAnimation(fig, update, frames=len(times), blit=False)
    anim.save(str(path), writer=PillowWriter(fps=fps), dpi=dpi)
    return path
