"""replay.html: a finished run as ONE self-contained interactive page.

The page (page.html with page.css and page.js inlined; no network needed to
view it) draws the field on a canvas with the robots as discs of their true
radius, their trails and the targets turning sprayed; a time slider with
play/pause and speed; a timeline of every robot's state with the avoidance
decisions, sprays, faults, collisions and crop damage as clickable markers;
a per-robot state panel and the run's summary line.

The run is embedded as JSON in <script type="application/json"
id="run-data">: times in ms, positions in integer mm, headings in integer
degrees, states as the firmware's codes. A run with more than MAX_NUMBERS
trajectory numbers keeps every k-th tick (and the last), and the page says so.

The page's JS API, `window.replay`: seek(t_s), time(), play(), pause(),
toPixel(x_m, y_m) -> [px, py] (CSS pixels in the viewport, the canvas's
getBoundingClientRect plus the field transform), robotColor(i) -> [r, g, b],
ready (true after the first draw), data (the embedded JSON).
"""
from __future__ import annotations

import html
import json
import math
import pathlib

import numpy as np

from sim.replay.colours import STATE_COLOURS, TARGET_RGB, robot_rgb
from sim.replay.data import STATES, segments
from sim.replay.events import DECISION_NAMES, describe

MAX_NUMBERS = 2_000_000     # x, y, heading, state per robot per tick

_HERE = pathlib.Path(__file__).parent
_DATA_MARK = "__RIDGELINK_RUN_DATA__"


def _mm(a):
    return np.rint(np.asarray(a, dtype=float) * 1000.0).astype(np.int64)


def _decision_ends(run, t_ms, lane_of):
    """For every avoid event (by index into run.events): when the decision
    is over (ms): its duration_s when the event gives one, else the robot's
    first state change after it (at least 1 s after it, at most 120 s)."""
    ends = {}
    for k, ev in enumerate(run.events):
        if ev.get("type") != "avoid":
            continue
        t0 = int(ev.get("t_ms", 0))
        dur = ev.get("duration_s")
        if isinstance(dur, (int, float)) and dur > 0:
            ends[k] = t0 + int(round(dur * 1000))
            continue
        j = lane_of.get(ev.get("robot"))
        if j is None:
            continue
        s = run.state[:, j]
        i = int(np.searchsorted(t_ms, t0, side="left"))
        i1 = min(i + 1, len(s) - 1)
        later = np.flatnonzero(s[i1:] != s[i1])
        end = int(t_ms[i1 + later[0]]) if len(later) else int(t_ms[-1])
        ends[k] = max(t0 + 1000, min(end, t0 + 120000))
    return ends


def summary_line(summary):
    """(line, verdict text, passed or None) of summary.json."""
    s = summary
    parts = []
    mk = s.get("makespan_s")
    parts.append("makespan %s" % ("%.1f s" % mk if isinstance(mk, (int, float)) else "none"))
    for key, name in (("collisions", "collisions"), ("crop_damage", "crop damage")):
        if key in s:
            parts.append("%s %s" % (name, s[key]))
    if "targets_total" in s:
        parts.append("sprayed %s/%s" % (s.get("targets_sprayed"), s["targets_total"]))
    v = s.get("verdict")
    text, ok = "", None
    if isinstance(v, dict):
        from sim.faults.checker import one_line, passed
        try:
            text, ok = one_line(v), bool(passed(v))
        except (KeyError, TypeError):
            text = "verdict: %s" % json.dumps(v, sort_keys=True)
    elif v is not None:
        text = "verdict: %s" % v
    return "   ".join(parts), text, ok


def payload(run, max_numbers=MAX_NUMBERS):
    """The JSON the page embeds (a dict)."""
    T, N = run.pos.shape[0], run.pos.shape[1]
    t_ms = np.rint(run.times * 1000.0).astype(np.int64)
    stride = max(1, math.ceil(T * N * 4 / max_numbers))
    keep = np.arange(0, T, stride)
    if keep[-1] != T - 1:
        keep = np.append(keep, T - 1)
    pos = _mm(run.pos[keep])
    head = np.rint(np.degrees(run.heading[keep])).astype(np.int64) % 360
    state = run.state[keep]
    ids = [int(i) for i in run.ids]
    lane_of = {i: k for k, i in enumerate(ids)}
    outline, rows, crops = run.field_lines()

    ends = _decision_ends(run, t_ms, lane_of)
    fault_open = {}
    events = []
    for k, ev in enumerate(run.events):
        kind = ev.get("type")
        if kind is None or "t_ms" not in ev:
            continue
        e = {"t": int(ev["t_ms"]), "k": kind, "text": describe(ev)}
        robots = ev.get("robots") if isinstance(ev.get("robots"), list) else (
            [ev["robot"]] if ev.get("robot") is not None else [])
        e["lanes"] = [lane_of[r] for r in robots if r in lane_of]
        if isinstance(ev.get("x"), (int, float)) and isinstance(ev.get("y"), (int, float)):
            e["x"], e["y"] = int(round(ev["x"] * 1000)), int(round(ev["y"] * 1000))
        if kind == "avoid":
            e["d"] = str(ev.get("decision"))
            e["name"] = DECISION_NAMES.get(e["d"], e["d"])
            if k in ends:
                e["end"] = ends[k]
        if kind == "fault":
            e["fault"] = ev.get("fault")
            e["phase"] = ev.get("phase")
            key = (ev.get("fault"), ev.get("index"), ev.get("spec"))
            if ev.get("phase") == "start":
                fault_open[key] = e
            elif ev.get("phase") == "end" and key in fault_open:
                fault_open.pop(key)["end"] = e["t"]
        events.append(e)
    for e in fault_open.values():   # never ended: to the end of the run
        e["end"] = int(t_ms[-1])
    events.sort(key=lambda e: e["t"])

    allpts = [outline.reshape(-1, 2), run.garages.reshape(-1, 2),
              run.targets.reshape(-1, 2), run.pos.reshape(-1, 2)]
    allpts += [r.reshape(-1, 2) for r in rows] + [c.reshape(-1, 2) for c in crops]
    allpts = np.concatenate([p for p in allpts if len(p)])
    lo, hi = allpts.min(axis=0) - run.radius, allpts.max(axis=0) + run.radius

    owners = list(run.owners) + [None] * (len(run.targets) - len(run.owners))
    per_robot = {r.get("id"): r for r in run.summary.get("per_robot", []) or []}
    own = []
    for k, i in enumerate(ids):
        n = per_robot.get(i, {}).get("targets")
        own.append(int(n) if isinstance(n, int) else sum(1 for o in owners if o == i))
    line, verdict, ok = summary_line(run.summary)
    dt = int(t_ms[1] - t_ms[0]) if T > 1 else 100
    return {
        "title": run.title, "summary": line, "verdict": verdict, "passed": ok,
        "ids": ids, "radius_mm": int(round(run.radius * 1000)),
        "colors": [list(robot_rgb(k)) for k in range(N)],
        "target_colors": {k: list(v) for k, v in TARGET_RGB.items()},
        "states": list(STATES), "state_colors": [STATE_COLOURS.get(s, "#888888") for s in STATES],
        "decisions": DECISION_NAMES,
        "end_ms": int(t_ms[-1]), "tick_ms": dt, "ticks_total": int(T),
        "stride": int(stride), "ticks_kept": int(len(keep)),
        "t_ms": t_ms[keep].tolist(),
        "x": pos[:, :, 0].T.tolist(), "y": pos[:, :, 1].T.tolist(),
        "h": head.T.tolist(), "s": state.T.tolist(),
        "segments": [segments(t_ms, run.state[:, k]) for k in range(N)],
        "bounds_mm": [int(v) for v in _mm(lo)] + [int(v) for v in _mm(hi)],
        "field": {"outline": _mm(outline).tolist(),
                  "rows": [_mm(r).tolist() for r in rows],
                  "crops": [_mm(c).tolist() for c in crops]},
        "garages": _mm(run.garages).tolist(),
        "targets": [[int(p[0]), int(p[1]),
                     -1 if owners[k] is None else int(owners[k]),
                     -1 if run.sprayed_s[k] is None else int(round(run.sprayed_s[k] * 1000))]
                    for k, p in enumerate(_mm(run.targets).reshape(-1, 2))],
        "own_targets": own,
        "events": events,
    }


def _json_for_script(obj):
    # compact, and nothing in it can end the <script> element
    text = json.dumps(obj, separators=(",", ":"), ensure_ascii=True)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def render(run, max_numbers=MAX_NUMBERS):
    """The page's HTML text."""
    data = payload(run, max_numbers)
    page = (_HERE / "page.html").read_text(encoding="utf-8")
    css = (_HERE / "page.css").read_text(encoding="utf-8")
    js = (_HERE / "page.js").read_text(encoding="utf-8")
    # JS and CSS go in verbatim: they must not close their own element
    assert "</script" not in js.lower() and "</style" not in css.lower()
    parts = {"/*__RIDGELINK_CSS__*/": css, "/*__RIDGELINK_JS__*/": js,
             "__RIDGELINK_TITLE__": html.escape("ridgelink replay: %s" % run.title),
             _DATA_MARK: _json_for_script(data)}
    out = page
    for mark, text in parts.items():
        assert out.count(mark) == 1, mark
        head, tail = out.split(mark)
        out = head + text + tail
    return out


def write(run, out_path, max_numbers=MAX_NUMBERS):
    """Write the replay page of run (a RunData) to out_path; the path."""
    path = pathlib.Path(out_path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    text = render(run, max_numbers)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
    return path
