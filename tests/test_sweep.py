"""ridgelink sweep: a small sweep of the paper scenario (2 target counts x 2
seeds x every method) — runs.csv filled, report tables, plots, the
lower bounds, and determinism."""
import csv
import signal
import subprocess
import sys
import time

import pytest

from sim.studies import bounds as bounds_mod
from sim import scenario
from sim.running.configs import METHODS
from sim.studies.sweep import paper_value, read_rows, report, sweep
from mpy import ROOT
from runs import pid_alive

TARGETS = (6, 10)
SEEDS = 2


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    rows = sweep(targets=TARGETS, seeds=SEEDS, methods=METHODS, out_dir=out, progress=False)
    return out, rows


def _csv(path):
    with open(path, newline="") as f:
        r = csv.reader(f)
        return next(r), list(r)


def test_runs_csv_every_column_filled(small):
    out, rows = small
    header, body = _csv(out / "runs.csv")
    for col in ("method", "targets", "seed", "robots", "makespan_s", "time_sum_s", "avoidance",
                "avoid_1a", "avoid_1b", "avoid_2", "avoid_3", "avoid_4", "collisions",
                "crop_damage", "sprayed", "targets_total", "complete", "interference_free_s",
                "perfect_split_s", "ratio_interference_free", "ratio_perfect_split", "wall_s"):
        assert col in header, col
    assert len(body) == len(TARGETS) * SEEDS * len(METHODS) == len(rows)
    for rec in body:
        assert len(rec) == len(header)
        empty = [h for h, v in zip(header, rec) if v == ""]
        assert not empty, (rec[:3], empty)
    # deterministic order: targets, seed, method (in the order given)
    keys = [(int(r[1]), int(r[2]), METHODS.index(r[0])) for r in body]
    assert keys == sorted(keys)
    assert {(r[0], int(r[1]), int(r[2])) for r in body} == {
        (m, t, s) for m in METHODS for t in TARGETS for s in (1, 2)}
    for r in rows:
        assert r["robots"] == (1 if r["method"] == "single" else 4)
        assert r["complete"] and r["sprayed"] == r["targets_total"] == r["targets"]
        assert r["avoidance"] == sum(v for k, v in r.items() if k.startswith("avoid_"))
        if r["method"] == "single":
            assert r["time_sum_s"] == r["makespan_s"]
        else:
            assert r["time_sum_s"] >= r["makespan_s"]
    assert read_rows(out / "runs.csv") == rows
    for m in METHODS:
        for t in TARGETS:
            for s in (1, 2):
                assert (out / "runs" / ("%s-t%d-s%d.json" % (m, t, s))).is_file()
    # run folders are temporary, but those of runs that went wrong (method
    # none collides) are kept with their replay pages, and the report links them
    bad = {"%s-t%d-s%d" % (r["method"], r["targets"], r["seed"]) for r in rows
           if not r["complete"] or r["collisions"] or r["crop_damage"]}
    assert bad and {p.parent.name for p in out.rglob("trajectory.csv")} == bad
    report = (out / "report.md").read_text()
    for name in bad:
        assert (out / "runs" / name / "replay.html").is_file()
        assert "(runs/%s/replay.html)" % name in report


def test_bounds_hold(small):
    _, rows = small
    for r in rows:
        if not r["complete"]:
            continue
        assert r["makespan_s"] >= r["interference_free_s"] - 1e-6, r
        assert r["makespan_s"] >= r["perfect_split_s"] - 1e-6, r
        assert r["ratio_interference_free"] >= 1.0 - 1e-4
        assert r["ratio_perfect_split"] >= 1.0 - 1e-4
    # no avoidance: nobody waits, so each robot's time is its solo time
    for r in rows:
        if r["method"] == "none":
            assert r["ratio_interference_free"] == pytest.approx(1.0, abs=1e-4)
    # perfect split = single / 4, from the same (targets, seed)
    single = {(r["targets"], r["seed"]): r["makespan_s"] for r in rows if r["method"] == "single"}
    for r in rows:
        if r["method"] != "single":
            assert r["perfect_split_s"] == pytest.approx(single[(r["targets"], r["seed"])] / 4,
                                                         abs=1e-3)


def test_solo_scenario_keeps_the_robot():
    sc = scenario.load(None, targets=10, seed=2)
    for i in range(sc.robots.count):
        solo = bounds_mod.solo_scenario(sc, i)
        assert solo.robots.count == 1
        assert solo.robots.garage == [sc.robots.garage[i]]
        assert solo.robots.priorities == [sc.robots.priorities[i]]
        assert solo.targets.points == sc.targets.of(i)
        assert solo.targets.owners == [0] * len(sc.targets.of(i))
        assert solo.seed == sc.seed and solo.field == sc.field and solo.timing == sc.timing
    b = bounds_mod.bounds(sc, 400.0, solo=[10.0, 30.0, 20.0, 5.0])
    assert b == {"interference_free_s": 30.0, "perfect_split_s": 100.0}


def test_report_tables_and_plots(small):
    out, rows = small
    md = (out / "report.md").read_text()
    assert "Table 2" in md and "Table 3" in md and "lower bounds" in md
    # the paper ran 15, 25, 35 and 45 targets: nothing to show beside 6 or
    # 10 (its figures, e.g. 55.6 % saved at 15, are in no paper cell)
    tables = md.split("## Table 2")[1].split("## Makespan")[0]
    lines = [ln for ln in tables.splitlines() if ln.startswith(("| 6 |", "| 10 |"))]
    assert lines and all(ln.endswith((" (not run in the paper) |", " (not in the paper) |"))
                         for ln in lines), lines
    assert any(ln.endswith(" (not run in the paper) |") for ln in lines)
    assert "seeds: 1..2" in md and "robots: 4" in md
    # one Table 2 row per target count; Table 3: itinerary vs each method per count;
    # bounds per method
    t2 = md.split("## Table 2")[1].split("## Table 3")[0]
    t3 = md.split("## Table 3")[1].split("## Makespan")[0]
    bt = md.split("## Makespan vs the lower bounds")[1]
    for t in TARGETS:
        assert ("\n| %d | " % t) in t2
        for m in ("none", "rvo", "orca"):
            assert ("\n| %d | %s | " % (t, m)) in t3
        for m in METHODS:
            assert ("\n| %s | %d | " % (m, t)) in bt
    # the Table 2 numbers come from the rows
    single = [r["makespan_s"] for r in rows if r["method"] == "single" and r["targets"] == 10]
    assert ("| 10 | %.1f [" % (sum(single) / len(single))) in t2
    for png in ("makespan.png", "saved.png"):
        data = (out / png).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 1000


def test_a_method_has_the_same_colour_in_both_plots(small, tmp_path, monkeypatch):
    import matplotlib.colors
    from sim.studies import sweep as sweep_mod
    _, rows = small
    seen = {}
    real = sweep_mod._finish

    def finish(plt, fig, ax, ylabel, tcounts, title, path):
        for h, label in zip(*ax.get_legend_handles_labels()):
            if label in METHODS:
                c = matplotlib.colors.to_hex(h.lines[0].get_color())
                seen.setdefault(label, set()).add(c)
        real(plt, fig, ax, ylabel, tcounts, title, path)

    monkeypatch.setattr(sweep_mod, "_finish", finish)
    report(rows, tmp_path, {"scenario": "paper"})
    assert (tmp_path / "saved.png").is_file()
    assert set(seen) == set(METHODS)
    assert all(len(c) == 1 for c in seen.values()), seen
    assert len({next(iter(c)) for c in seen.values()}) == len(METHODS)


def test_report_omits_missing_methods(small, tmp_path):
    _, rows = small
    report([r for r in rows if r["method"] not in ("none", "rvo")], tmp_path,
           {"scenario": "paper"})
    md = (tmp_path / "report.md").read_text()
    assert "| none |" not in md and "| rvo |" not in md
    assert "| orca |" in md and "Needs `itinerary`" not in md
    assert (tmp_path / "makespan.png").is_file()
    report([r for r in rows if r["method"] in ("itinerary", "single")], tmp_path / "two",
           {"scenario": "paper"})
    md = (tmp_path / "two" / "report.md").read_text()
    assert "## Table 3" in md and "Needs `itinerary` and at least one other" in md


def test_sweep_is_deterministic(small, tmp_path):
    # a second sweep of some of the methods gives the same rows (bar wall time)
    out, _ = small
    again = ("itinerary", "single", "rvo")
    sweep(targets=TARGETS[:1], seeds=SEEDS, methods=again, out_dir=tmp_path, progress=False)
    h1, b1 = _csv(out / "runs.csv")
    h2, b2 = _csv(tmp_path / "runs.csv")
    assert h1 == h2
    w = h1.index("wall_s")
    b1 = [r for r in b1 if r[0] in again and int(r[1]) == TARGETS[0]]
    assert len(b2) == len(b1) == SEEDS * len(again)
    assert [r[:w] + r[w + 1:] for r in b1] == [r[:w] + r[w + 1:] for r in b2]


def test_progress_lines_and_bad_arguments(tmp_path):
    import io
    from sim.studies.sweep import Progress
    buf = io.StringIO()
    bar = Progress(3, "runs", stream=buf, every_s=0.0, total_weight=6.0)
    for w in (3.0, 2.0, 1.0):
        bar.update(w)
    lines = buf.getvalue().splitlines()
    assert lines[0].startswith("[") and "1/3 runs" in lines[0] and "ETA" in lines[0]
    assert "3/3 runs" in lines[-1] and "\r" not in buf.getvalue()
    for kw in ({"methods": ("itinerary", "nope")}, {"targets": (-1,)}, {"seeds": 0},
               {"methods": ()}):
        with pytest.raises(ValueError):
            sweep(out_dir=tmp_path, progress=False, **kw)


def _descendants(pid):
    """Every process below pid (from /proc's children lists)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            with open("/proc/%d/task/%d/children" % (p, p)) as f:
                kids = [int(k) for k in f.read().split()]
        except OSError:
            kids = []
        out += kids
        todo += kids
    return out


def test_ctrl_c_ends_a_sweep_and_its_workers(tmp_path):
    p = subprocess.Popen([sys.executable, "-m", "sim.cli", "sweep", "--targets", "15",
                          "--seeds", "2", "--jobs", "2", "--out", str(tmp_path)],
                         cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        workers = []
        deadline = time.monotonic() + 60
        while len(workers) < 2 and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.2)
            workers = _descendants(p.pid)
        assert p.poll() is None and len(workers) >= 2, workers
        p.send_signal(signal.SIGINT)
        try:
            _, err = p.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            p.send_signal(signal.SIGUSR1)       # the CLI's faulthandler: its stacks
            time.sleep(1)
            p.kill()
            _, err = p.communicate()
            raise AssertionError("the sweep did not end after Ctrl-C (workers %s alive):\n%s"
                                 % ([w for w in workers if pid_alive(w)], err[-3000:]))
    finally:
        p.kill()
        p.wait()
    assert p.returncode != 0
    assert "interrupted" in err, err[-500:]
    time.sleep(0.5)
    assert not [w for w in workers if pid_alive(w)]


def test_report_shows_the_papers_figure_per_target_count(small, tmp_path):
    # The same rows relabelled as the paper's target counts: each row of the
    # Table 2 and Table 3 forms carries the paper's figure for that count
    # (Xu et al. 2024, Section 4.5).
    _, rows = small
    as_paper = {6: 15, 10: 45}
    report([dict(r, targets=as_paper[r["targets"]]) for r in rows], tmp_path)
    md = (tmp_path / "report.md").read_text()
    t2 = md.split("## Table 2")[1].split("## Table 3")[0]
    t3 = md.split("## Table 3")[1].split("## Makespan")[0]
    row = {t: [ln for ln in t2.splitlines() if ln.startswith("| %d | " % t)][0] for t in (15, 45)}
    assert row[15].endswith("| 55.6 | 119 in total |") and row[45].endswith("| 40.7 | 145 in total |")
    for t, m, v in ((15, "rvo", "5.2"), (15, "orca", "2.9"), (45, "rvo", "16.8"),
                    (45, "orca", "9.5"), (15, "none", "— (not in the paper)")):
        line = [ln for ln in t3.splitlines() if ln.startswith("| %d | %s | " % (t, m))][0]
        assert line.endswith("| %s |" % v), line
    assert paper_value(25, "saved") == 57.9 and paper_value(35, "orca") == 8.2
    assert paper_value(20, "saved") is None
