"""Files every run writes (DESIGN.md contract): summary.json,
trajectory.csv, events.jsonl, and field.png."""
import json
import math
import pathlib


class RunFiles:
    def __init__(self, out_dir):
        self.dir = pathlib.Path(out_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.traj = open(self.dir / "trajectory.csv", "w", newline="")
        self.traj.write("t_ms,robot,x_mm,y_mm,heading_mdeg,state\n")
        self.events = open(self.dir / "events.jsonl", "w")

    def trajectory(self, t_ms, ids, pos, heading, states):
        w = self.traj.write
        for k, i in enumerate(ids):
            h = int(round(math.degrees(heading[k]) * 1000)) % 360000
            w("%d,%d,%d,%d,%d,%d\n" % (t_ms, i, int(round(pos[k][0] * 1000)),
                                       int(round(pos[k][1] * 1000)), h, states[k]))

    def event(self, ev):
        self.events.write(json.dumps(ev, sort_keys=True) + "\n")

    def summary(self, summary):
        with open(self.dir / "summary.json", "w") as f:
            json.dump(summary, f, indent=2, sort_keys=True)
            f.write("\n")

    def close(self):
        self.traj.close()
        self.events.close()
