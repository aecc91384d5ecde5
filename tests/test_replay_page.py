"""replay.html (sim/replay/page.py) looked at in a headless Chromium: the
robots are drawn where the trajectory says at the time shown, the slider
and the timeline's markers move the time, nothing is fetched from outside
and the page logs no errors. Pixels are read from Playwright screenshots
(device pixel ratio 2, so the page's DPR handling is exercised too)."""
import fcntl
import io
import json
import os
import re

import numpy as np
import pytest
from PIL import Image

import browser
from sim.replay import page as replay_page
from sim.replay.data import RunData
from sim.running.launcher import run as launch_run
from sim.scenario import load

DPR = 2
VIEWPORT = {"width": 1180, "height": 1100}
# three robots, eight targets and a radio fault: decisions at t > 0 and a
# fault band on the timeline, in about two seconds of wall time
FAULTS = ["partition at=50 duration=10 groups=0,1/2"]
TOL = 14            # colour channels: a disc's centre is its colour, give or take rounding


def _make_run(d):
    sc = load(None, robots=3, targets=8, seed=4)
    sc.add_faults(list(FAULTS))
    launch_run(sc, "itinerary", str(d), transport="inproc", picture=False)
    return d


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    # under pytest-xdist (worksteal) this module's tests may land on several
    # workers: the first one makes the run, the others read it
    uid = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    if not uid:
        return _make_run(tmp_path_factory.mktemp("replay-page") / "run")
    shared = tmp_path_factory.getbasetemp().parent / ("replay-page-" + uid)
    shared.mkdir(exist_ok=True)
    with open(shared / "lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if not (shared / "run" / "done").exists():
                _make_run(shared / "run")
                (shared / "run" / "done").write_text("")
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return shared / "run"


@pytest.fixture(scope="module")
def run(run_dir):
    return RunData(run_dir)


@pytest.fixture(scope="module")
def html(run, tmp_path_factory):
    return replay_page.write(run, tmp_path_factory.mktemp("page") / "replay.html")


@pytest.fixture(scope="module")
def chromium():
    with browser.launch() as b:
        yield b


class Viewer:
    """One open page, what it logged and what it fetched."""

    def __init__(self, b, path):
        self.context = b.new_context(viewport=VIEWPORT, device_scale_factor=DPR)
        self.page = self.context.new_page()
        self.errors, self.requests = [], []
        self.page.on("console", self._console)
        self.page.on("pageerror", lambda e: self.errors.append("pageerror: %s" % e))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(path.resolve().as_uri())
        self.page.wait_for_function("window.replay && window.replay.ready === true", timeout=10000)

    def _console(self, m):
        if m.type == "error":
            self.errors.append("console error: %s" % m.text)

    def js(self, expr, arg=None):
        return self.page.evaluate(expr, arg)

    def seek(self, t):
        return self.js("t => replay.seek(t)", float(t))

    def shot(self):
        return Image.open(io.BytesIO(self.page.screenshot())).convert("RGB")

    def pixel(self, img, xy):
        px, py = self.js("([x, y]) => replay.toPixel(x, y)", [float(xy[0]), float(xy[1])])
        dpr = self.js("window.devicePixelRatio")
        assert dpr == DPR
        return img.getpixel((int(px * dpr), int(py * dpr)))

    def color(self, k):
        return tuple(self.js("k => replay.robotColor(k)", k))


@pytest.fixture(scope="module")
def viewer(chromium, html):
    v = Viewer(chromium, html)
    yield v
    v.context.close()


def _close(c, want, tol=TOL):
    return max(abs(a - b) for a, b in zip(c, want)) <= tol


def _clear(run, i, k, where, keep_out=4.0):
    """No robot but k within keep_out radii of where at tick i."""
    r = run.radius
    return all(np.hypot(*(run.pos[i, j] - where)) > keep_out * r
               for j in range(len(run.ids)) if j != k)


def _away_robot(run, i):
    """A robot at tick i well away from its garage, clear of the others,
    with nobody else at its garage either; None if there is none."""
    for k in range(len(run.ids)):
        p, g = run.pos[i, k], run.garages[k]
        if (np.hypot(*(p - g)) > 2.0 and _clear(run, i, k, p) and _clear(run, i, k, g)):
            return k
    return None


def test_page_loads_without_errors_or_outside_requests(viewer, html):
    assert viewer.js("replay.time()") == 0
    assert viewer.js("document.querySelectorAll('#timeline .marker').length") > 0
    assert viewer.errors == []
    outside = [u for u in viewer.requests if not u.startswith(("file:", "data:", "blob:"))]
    assert outside == []


def test_page_is_self_contained_and_compact(run, html):
    text = html.read_text()
    assert "http://" not in text and "https://" not in text
    assert not re.search(r"""\b(src|href)\s*=\s*["']?\s*(//|[a-z]+:)""", text, re.I)
    assert "<link" not in text.lower()
    m = re.search(r'<script type="application/json" id="run-data">(.*?)</script>', text, re.S)
    data = json.loads(m.group(1))
    n = len(run.ids)
    assert data["ids"] == list(run.ids) and data["stride"] == 1
    assert len(data["t_ms"]) == len(run.times) and len(data["x"]) == n
    for key in ("x", "y", "h", "s"):
        assert all(isinstance(v, int) for row in data[key] for v in row), key
    assert all(0 <= v < 360 for row in data["h"] for v in row)
    assert data["x"][0][0] == int(round(run.pos[0, 0, 0] * 1000))
    # the summary line is on the page
    assert "makespan" in data["summary"] and "verdict" in data["verdict"]


def test_robots_at_garages_at_start_and_end(viewer, run):
    end = viewer.js("replay.data.end_ms") / 1000
    assert end == pytest.approx(run.end_s)
    for t in (0.0, end):
        assert viewer.seek(t) == t
        img = viewer.shot()
        i = run.at(t)
        for k in range(len(run.ids)):
            # the run starts and ends with every robot home
            assert np.hypot(*(run.pos[i, k] - run.garages[k])) < run.radius / 2
            c = viewer.pixel(img, run.garages[k])
            assert _close(c, viewer.color(k)), (t, k, c, viewer.color(k))
    assert viewer.errors == []


def test_mid_run_robot_drawn_at_its_trajectory_not_its_garage(viewer, run):
    T = len(run.times)
    i = next((i for i in range(T // 3, T) if _away_robot(run, i) is not None), None)
    assert i is not None, "no tick with a robot away from home and clear of the others"
    k = _away_robot(run, i)
    t = float(run.times[i])
    viewer.seek(t)
    assert viewer.js("replay.time()") == pytest.approx(t)
    img = viewer.shot()
    want = viewer.color(k)
    at = viewer.pixel(img, run.pos[i, k])
    home = viewer.pixel(img, run.garages[k])
    assert _close(at, want), (k, t, at, want)
    assert not _close(home, want, 40), (k, t, home, want)
    # the panel says the same
    row = viewer.js("k => document.querySelectorAll('#robots tbody tr')[k].textContent", k)
    assert "(%.2f, %.2f)" % tuple(run.pos[i, k]) in row
    assert viewer.errors == []


def _check_drawn_where_the_trajectory_says(viewer, run, t0):
    t = viewer.js("replay.time()")
    assert t != t0
    i, i0 = run.at(t), run.at(t0)
    moved = [k for k in range(len(run.ids))
             if np.hypot(*(run.pos[i, k] - run.pos[i0, k])) > 3 * run.radius
             and _clear(run, i, k, run.pos[i, k])]
    assert moved, "no robot moved clear of the others between %.1f and %.1f s" % (t0, t)
    img = viewer.shot()
    for k in moved:
        c = viewer.pixel(img, run.pos[i, k])
        assert _close(c, viewer.color(k)), (k, t, c)
    return t


def test_slider_moves_time_and_robots(viewer, run):
    viewer.seek(0)
    slider = viewer.page.locator("#slider")
    box = slider.bounding_box()
    end = run.end_s

    # drag the thumb from 0 to about 40 % of the run, as a user does
    y = box["y"] + box["height"] / 2
    x0 = box["x"] + 7                               # the thumb's centre at 0 (14 px thumb)
    x1 = box["x"] + 7 + 0.4 * (box["width"] - 14)
    viewer.page.mouse.move(x0, y)
    viewer.page.mouse.down()
    viewer.page.mouse.move((x0 + x1) / 2, y, steps=3)
    viewer.page.mouse.move(x1, y, steps=3)
    viewer.page.mouse.up()
    t = _check_drawn_where_the_trajectory_says(viewer, run, 0.0)
    assert t == pytest.approx(0.4 * end, abs=0.02 * end)
    assert float(slider.input_value()) == pytest.approx(t)

    # set the value and send "input", as a script or the keyboard does
    t_set = round(0.6 * end, 1)
    viewer.js("""t => { const s = document.getElementById('slider');
                        s.value = t; s.dispatchEvent(new Event('input', {bubbles: true})); }""", t_set)
    assert viewer.js("replay.time()") == pytest.approx(t_set)
    _check_drawn_where_the_trajectory_says(viewer, run, t)
    assert viewer.errors == []


def test_play_advances_time(viewer, run):
    viewer.seek(10.0)
    viewer.page.select_option("#speed", "50")
    viewer.page.click("#play")
    viewer.page.wait_for_function("replay.time() > 12", timeout=5000)
    viewer.page.click("#play")
    t = viewer.js("replay.time()")
    assert not viewer.js("replay.playing()")
    viewer.page.wait_for_timeout(200)
    assert viewer.js("replay.time()") == t      # paused
    assert viewer.errors == []


def test_clicking_a_decision_marker_jumps_to_its_time(viewer, run):
    events = [json.loads(line) for line in
              (run.dir / "events.jsonl").read_text().splitlines() if line.strip()]
    assert any(e["type"] == "avoid" and e["t_ms"] > 0 for e in events)
    viewer.seek(0)
    # a decision marker after t = 0 that nothing else covers (the topmost at its centre)
    found = viewer.js("""() => {
        for (const m of document.querySelectorAll('#timeline .marker[data-kind=avoid]')) {
            if (!(parseFloat(m.dataset.t) > 0)) continue;
            m.scrollIntoView({block: 'center'});
            const r = m.getBoundingClientRect(), x = r.left + r.width / 2, y = r.top + r.height / 2;
            const hit = document.elementFromPoint(x, y);
            if (hit && hit.closest('.marker') === m)
                return {x: x, y: y, t: parseFloat(m.dataset.t), i: parseInt(m.dataset.index),
                        lane: parseInt(m.dataset.lane), title: m.querySelector('title').textContent};
        }
        return null; }""")
    assert found, "no clickable decision marker after t = 0"
    ev = viewer.js("i => replay.data.events[i]", found["i"])
    assert ev["k"] == "avoid" and ev["t"] / 1000 == found["t"]
    # it is an event of events.jsonl: that robot's decision at that time
    src = [e for e in events if e["type"] == "avoid" and e["t_ms"] == ev["t"]
           and e["robot"] == run.ids[found["lane"]] and e["decision"] == ev["d"]]
    assert src, ev
    assert ev["text"] in found["title"]
    viewer.page.mouse.click(found["x"], found["y"])
    assert viewer.js("replay.time()") == pytest.approx(src[0]["t_ms"] / 1000)
    assert viewer.js("document.getElementById('slider').value") == str(found["t"])
    # the robot's decision shows in its panel row while it lasts
    row = viewer.js("k => document.querySelectorAll('#robots tbody tr')[k].textContent",
                    found["lane"])
    assert replay_page.DECISION_NAMES.get(ev["d"], ev["d"]) in row
    viewer.js("window.scrollTo(0, 0)")
    assert viewer.errors == []


def test_large_run_keeps_every_kth_tick_and_says_so(run, chromium, tmp_path):
    n = run.pos.shape[0] * run.pos.shape[1] * 4
    data = replay_page.payload(run, max_numbers=n // 5)
    assert data["stride"] == 5 or data["stride"] == 6
    assert data["t_ms"][-1] == int(round(run.end_s * 1000))       # the end is kept
    assert len(data["t_ms"]) * len(run.ids) * 4 <= n // 5 + 4 * len(run.ids)
    path = replay_page.write(run, tmp_path / "small.html", max_numbers=n // 5)
    v = Viewer(chromium, path)
    try:
        assert "one tick in %d " % data["stride"] in v.js("document.getElementById('note').textContent")
        v.seek(run.end_s)
        img = v.shot()
        for k in range(len(run.ids)):
            assert _close(v.pixel(img, run.garages[k]), v.color(k))
        assert v.errors == []
    finally:
        v.context.close()
