"""What `ridgelink run` and `ridgelink replay` write from a run's folder:
replay.html (sim/replay/page.py), timeline.png (sim/replay/timeline.py)
and on request an animated GIF (sim/replay/gif.py)."""
import pathlib
import webbrowser

from sim.replay.data import ReplayError, RunData

__all__ = ["ReplayError", "views", "replay", "keep", "went_wrong"]


def views(run_dir, field=False):
    """replay.html and timeline.png of a finished run (and with field=True
    its field.png, for runs made without the picture); their paths."""
    from sim.replay import page, timeline
    run = RunData(run_dir)
    d = pathlib.Path(run_dir)
    try:
        made = {"replay": page.write(run, d / "replay.html"),
                "timeline": timeline.draw(run, d / "timeline.png")}
        if field:
            made["field"] = field_png(run, d / "field.png")
        return made
    except OSError as e:
        raise ReplayError("%s: %s" % (e.filename or d, e.strerror or e))


def went_wrong(s):
    """A run's summary (or a sweep row) says it went wrong: incomplete, a
    collision or crop damage."""
    return not s["complete"] or bool(s["collisions"]) or bool(s["crop_damage"])


def keep(folder, dest):
    """Copy a run's folder to dest (replacing it) with its pictures and
    replay page; the page's path, or None when the run left no trajectory
    to draw."""
    import shutil
    shutil.rmtree(dest, ignore_errors=True)
    shutil.copytree(folder, dest)
    try:
        return views(dest, field=True)["replay"]
    except ReplayError:
        return None


def field_png(run, path):
    """field.png from the run's folder, as the run itself draws it."""
    from sim.studies.picture import draw
    sprayed = [t is not None for t in run.sprayed_s]
    paths = [run.pos[:, k] for k in range(len(run.ids))]
    return draw(str(path), run.geo, run.targets, sprayed, paths, run.garages,
                title=run.title, events=run.events, radius=run.radius)


def replay(run_dir, out=None, gif=None, fps=10, gif_s=20.0, open_page=False):
    """`ridgelink replay`: the page (default RUN_DIR/replay.html) and, with
    gif, the animation; the paths written."""
    from sim.replay import page
    run = RunData(run_dir)
    target = pathlib.Path(out) if out else pathlib.Path(run_dir) / "replay.html"
    try:
        written = [page.write(run, target)]
        if gif:
            from sim.replay import animation
            written.append(animation.write_gif(run, gif, fps=fps, seconds=gif_s))
    except OSError as e:
        raise ReplayError("%s: %s" % (e.filename or target, e.strerror or e))
    if open_page:
        webbrowser.open(pathlib.Path(written[0]).resolve().as_uri())
    return written
