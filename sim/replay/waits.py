"""Where a run's robots lost time waiting (`ridgelink waits RUN_DIR...`).

Each avoidance decision that held a robot for `min_s` or more, with what
the robot it waited for did meanwhile — drove or stood, in a row, on a
headland or at its garage — read from the true positions in
trajectory.csv, not from what the firmware believed. The waits of the
robot that finished last are what coordination cost the run: the others
had time to spare. Totals over many runs show which kind of wait to work
on (docs/results-history.md, 2026-12-24)."""
from __future__ import annotations

import collections

import numpy as np

from sim.replay.data import STATES, RunData

MIN_S = 2.0
_STILL_M = 0.005        # m in a tick: less is standing (0.05 m/s at 10 Hz)


def waits(run_dir, min_s=MIN_S):
    """The waits of one run: dicts with robot, last (it finished last),
    decision, peer, t_s, duration_s, and the peer's doing ('drove' or
    'stood'), where ('row', 'headland', 'garage') and state (its most
    frequent state name over the wait); None for a wait the firmware names
    no robot for (at the start, robots leave their garages one claim at a
    time)."""
    run = RunData(run_dir)
    per = run.summary.get("per_robot") or []
    last = max(per, key=lambda r: r.get("time_s") or 0)["id"] if per else None
    col = {r: k for k, r in enumerate(run.ids)}
    out = []
    for ev in run.events:
        if ev.get("type") != "avoid" or (ev.get("duration_s") or 0) < min_s:
            continue
        w = {"robot": ev["robot"], "last": ev["robot"] == last, "decision": ev["decision"],
             "peer": ev.get("peer"), "t_s": ev["t_ms"] / 1000.0,
             "duration_s": float(ev["duration_s"]), "doing": None, "where": None,
             "state": None}
        if w["peer"] in col:
            w.update(_doing(run, col[w["peer"]], w["t_s"], w["t_s"] + w["duration_s"]))
        out.append(w)
    return out


def _doing(run, k, t0, t1):
    i0 = run.at(t0)
    i1 = max(run.at(t1), i0 + 1)
    pos = run.pos[i0:i1 + 1, k]
    step = np.hypot(*np.diff(pos, axis=0).T)
    states = run.state[i0:i1 + 1, k]
    state = STATES[int(np.bincount(states).argmax())]
    g = run.geo
    s, t = g.to_field(pos)
    in_rows = (s >= 0) & (s <= g.length) & (t > -g.spacing / 2) & (t < g.row_t(g.rows) + g.spacing / 2)
    if state in ("garage", "done"):
        where = "garage"
    else:
        where = "row" if in_rows.mean() >= 0.5 else "headland"
    still = (step < _STILL_M).mean() if step.size else 1.0   # (a wait in the last tick)
    return {"doing": "stood" if still >= 0.5 else "drove",
            "where": where, "state": state}


def _kind(w):
    if w["doing"] is None:
        return w["decision"], "(no robot)"
    return w["decision"], "%s, %s (%s)" % (w["doing"], w["where"], w["state"])


def table(all_waits, runs, min_s=MIN_S):
    """Markdown: the waits by decision and what the robot waited for did,
    for the robot that finished last and for all robots."""
    last = collections.defaultdict(lambda: [0.0, 0])
    every = collections.defaultdict(lambda: [0.0, 0])
    for w in all_waits:
        key = _kind(w)
        for acc in (last, every) if w["last"] else (every,):
            acc[key][0] += w["duration_s"]
            acc[key][1] += 1
    lines = ["%d run%s; waits of %g s or more." % (runs, "" if runs == 1 else "s", min_s), "",
             "| decision | the robot waited for | last robot: s (waits) | all robots: s (waits) |",
             "|---|---|---:|---:|"]
    for key in sorted(every, key=lambda k: (-last[k][0], -every[k][0], k)):
        lines.append("| %s | %s | %.1f (%d) | %.1f (%d) |" % (
            key[0], key[1], last[key][0], last[key][1], every[key][0], every[key][1]))
    lines.append("| all | | %.1f (%d) | %.1f (%d) |" % (
        sum(v[0] for v in last.values()), sum(v[1] for v in last.values()),
        sum(v[0] for v in every.values()), sum(v[1] for v in every.values())))
    return "\n".join(lines)
