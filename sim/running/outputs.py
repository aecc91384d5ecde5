"""Files every run writes (DESIGN.md contract): summary.json,
trajectory.csv, events.jsonl, scenario.toml (the resolved scenario) and
field.png; the launcher adds one log per robot process."""
import json
import math
import pathlib

# what a run leaves in its folder: removed before a new run re-uses it
RUN_FILES = ("summary.json", "trajectory.csv", "events.jsonl", "scenario.toml", "field.png",
             "replay.html", "run.mcap", "foxglove-layout.json", "timeline.png", "router.log")
RUN_GLOBS = ("robot-*.log", "robot-*.nvs")

# the firmware's state codes (firmware/itinerary.py; trajectory.csv "state")
STATES = ("garage", "to_row", "in_row", "spraying", "waiting", "detour", "homing", "done",
          "no_fix")


class OutputError(Exception):
    """One-line reason the output folder cannot be used."""


def prepare(out_dir):
    """Make `out_dir` ready for a run: created if needed, an earlier run's
    files removed (nothing else is touched)."""
    d = pathlib.Path(out_dir)
    if d.exists() and not d.is_dir():
        raise OutputError("--out %s: is a file, not a folder" % out_dir)
    try:
        d.mkdir(parents=True, exist_ok=True)
        for name in RUN_FILES:
            (d / name).unlink(missing_ok=True)
        for pattern in RUN_GLOBS:
            for p in d.glob(pattern):
                p.unlink()
    except OSError as e:
        raise OutputError("--out %s: %s" % (out_dir, e.strerror or e))
    return d


class RunFiles:
    def __init__(self, out_dir):
        self.dir = pathlib.Path(out_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.traj = open(self.dir / "trajectory.csv", "w", newline="")
        self.traj.write("t_ms,robot,x_mm,y_mm,heading_mdeg,state\n")
        self.events = open(self.dir / "events.jsonl", "w")
        # held until the run ends: a decision's event is complete (its
        # duration known) only after it started, and the file stays in time order
        self._events = []

    def trajectory(self, t_ms, ids, pos, heading, states):
        w = self.traj.write
        for k, i in enumerate(ids):
            h = int(round(math.degrees(heading[k]) * 1000)) % 360000
            w("%d,%d,%d,%d,%d,%d\n" % (t_ms, i, int(round(pos[k][0] * 1000)),
                                       int(round(pos[k][1] * 1000)), h, states[k]))

    def event(self, ev):
        self._events.append(ev)

    def sorted_events(self):
        """The events so far in time order (sorted in place: stable, and
        cheap again for the next caller)."""
        self._events.sort(key=lambda ev: ev["t_ms"])
        return self._events

    def scenario(self, sc):
        """The resolved scenario: every value the run used, so that
        `ridgelink run DIR/scenario.toml` repeats it."""
        from sim.scenario import resolved_toml
        (self.dir / "scenario.toml").write_text(resolved_toml(sc))

    def summary(self, summary):
        with open(self.dir / "summary.json", "w") as f:
            json.dump(summary, f, indent=2, sort_keys=True)
            f.write("\n")

    def close(self):
        self.traj.close()
        if not self.events.closed:
            for ev in self.sorted_events():
                self.events.write(json.dumps(ev, sort_keys=True) + "\n")
            self.events.close()
