"""A finished run read back from its folder (trajectory.csv, events.jsonl,
summary.json, scenario.toml): what the replay page, the animation and the
timeline picture draw. Positions in metres, times in seconds."""
from __future__ import annotations

import json
import pathlib

import numpy as np

from sim.running.outputs import STATES
from sim.world.geometry import FieldGeometry

__all__ = ["STATES", "ReplayError", "RunData"]


class ReplayError(Exception):
    """One-line reason a run folder cannot be replayed."""


class RunData:
    """times (T,), pos (T, N, 2), heading (T, N) radians, state (T, N),
    ids (N,), the field, targets with the time each was sprayed (None: not),
    events and the summary."""

    def __init__(self, run_dir):
        d = pathlib.Path(run_dir)
        self.dir = d
        for name in ("trajectory.csv", "scenario.toml", "summary.json", "events.jsonl"):
            if not (d / name).is_file():
                raise ReplayError("%s: no %s (not a finished ridgelink run folder?)" % (d, name))
        import tomllib
        try:
            sc = tomllib.loads((d / "scenario.toml").read_text())
            self.summary = json.loads((d / "summary.json").read_text())
            self.events = [json.loads(line) for line in
                           (d / "events.jsonl").read_text().splitlines() if line.strip()]
        except (ValueError, OSError) as e:
            raise ReplayError("%s: %s" % (d, e))
        self.scenario = sc
        f, r, tg = sc["field"], sc["robots"], sc["targets"]
        self.geo = FieldGeometry(f["a1"], f["b1"], f["spacing"], f["rows"], f["headland"])
        self.radius = float(r["radius"])
        self._trajectory(d / "trajectory.csv")
        self.garages = np.array(r["garage"], dtype=float).reshape(-1, 2)[:len(self.ids)]
        self.targets = np.array(tg.get("points", []), dtype=float).reshape(-1, 2)
        self.owners = list(tg.get("owners", []))
        self.sprayed_s = [None] * len(self.targets)
        for ev in self.events:
            if ev.get("type") == "spray" and 0 <= ev.get("target", -1) < len(self.targets):
                self.sprayed_s[ev["target"]] = ev["t_ms"] / 1000.0
        self.title = "%s, %s, %d robots, seed %s" % (
            self.summary.get("scenario"), self.summary.get("method"), len(self.ids),
            self.summary.get("seed"))

    def _trajectory(self, path):
        try:
            a = np.loadtxt(path, delimiter=",", skiprows=1, dtype=np.int64, ndmin=2)
        except ValueError as e:
            raise ReplayError("%s: %s" % (path, e))
        if a.shape[0] == 0:
            raise ReplayError("%s: no rows" % path)
        ids = sorted(set(a[:, 1].tolist()))
        n = len(ids)
        if a.shape[0] % n:
            raise ReplayError("%s: not one row per robot per tick" % path)
        a = a.reshape(-1, n, a.shape[1])
        self.ids = ids
        self.times = a[:, 0, 0] / 1000.0
        self.pos = a[:, :, 2:4] / 1000.0
        self.heading = np.radians(a[:, :, 4] / 1000.0)
        self.state = a[:, :, 5].astype(np.int64)

    @property
    def end_s(self):
        return float(self.times[-1])

    def at(self, t_s):
        """Index of the last tick at or before t_s (0 before the first)."""
        return max(0, int(np.searchsorted(self.times, t_s, side="right")) - 1)

    def field_lines(self):
        """Polylines of the field in metres: (outline, working paths, crop rows)."""
        g = self.geo
        rows = [np.array(g.row_ends(j)) for j in range(1, g.rows + 1)]
        crops = [np.array(g.crop_row_ends(k)) for k in range(g.crop_rows)]
        return g.outline(), rows, crops


def segments(t_ms, states):
    """[start_ms, end_ms, state] runs of one robot's state; a tick's state
    holds from the previous tick to it."""
    if len(states) == 0:
        return []
    cut = np.flatnonzero(np.diff(states)) + 1
    starts = np.concatenate([[0], cut])
    ends = np.concatenate([cut, [len(states)]])
    dt = int(t_ms[1] - t_ms[0]) if len(t_ms) > 1 else 100
    out = []
    for a, b in zip(starts, ends):
        t0 = max(0, int(t_ms[0]) - dt) if a == 0 else int(t_ms[a - 1])
        out.append([t0, int(t_ms[b - 1]), int(states[a])])
    return out
