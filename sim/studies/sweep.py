"""``ridgelink sweep``: target counts x seeds x methods, in-process runs on all
cores, one CSV row per run, and a report in the form of the paper's Tables 2
and 3 (Xu et al. 2024) with the lower bounds of :mod:`sim.studies.bounds`.

API::

    rows = sweep(scenario_path=None, targets=(15, 25, 35, 45), seeds=10, seed_base=1,
                 methods=None, robots=None, out_dir="sweep", jobs=None, progress=True)
    report(rows, out_dir, meta=None)      # report.md, makespan.png, saved.png
    rows = read_rows("sweep/runs.csv")     # runs.csv back into typed rows

``sweep`` writes ``out_dir/runs.csv``, ``out_dir/runs/<method>-t<targets>-s<seed>.json``
(each run's summary.json), ``out_dir/sweep.json`` (the sweep's parameters) and
then calls :func:`report`. Each run's trajectory and events go to a
temporary folder that is deleted, unless the run went wrong (incomplete, a
collision or crop damage): then the folder is kept in
``out_dir/runs/<method>-t<targets>-s<seed>/`` with field.png, timeline.png
and replay.html.

Besides the requested methods, every (targets, seed) gets one solo run per
robot (the interference-free bound) and, if ``single`` is not among the
methods, one ``single`` run for the perfect-split bound; those are not rows.
"""
from __future__ import annotations

import csv
import datetime
import json
import math
import os
import pathlib
import signal
import sys
import tempfile
import time

from sim.replay.views import keep, went_wrong

__all__ = ["sweep", "report", "read_rows", "columns", "Progress", "PAPER", "paper_value"]

# The paper's figures per target count (Xu et al. 2024, Section 4.5.1-4.5.2,
# the text beside its Tables 2 and 3): % of one robot's time four robots
# save, % the itinerary method finishes sooner than RVO and ORCA, and the
# collisions it avoided at that count, "in total" over its 10 runs.
PAPER = {
    15: {"saved": 55.6, "rvo": 5.2, "orca": 2.9, "avoided": 119},
    25: {"saved": 57.9, "rvo": 9.8, "orca": 3.8, "avoided": 130},
    35: {"saved": 48.9, "rvo": 14.9, "orca": 8.2, "avoided": 140},
    45: {"saved": 40.7, "rvo": 16.8, "orca": 9.5, "avoided": 145},
}


def paper_value(targets, key):
    """The paper's figure `key` at this target count, or None (it ran only
    15, 25, 35 and 45 targets)."""
    row = PAPER.get(targets)
    return None if row is None else row[key]


BASE_COLUMNS = ["method", "targets", "seed", "robots", "makespan_s", "time_sum_s", "avoidance"]
TAIL_COLUMNS = ["collisions", "crop_damage", "sprayed", "targets_total", "complete",
                "interference_free_s", "perfect_split_s", "ratio_interference_free",
                "ratio_perfect_split", "wall_s"]


def _avoid_types():
    from sim.running.engine import DECISIONS
    return list(DECISIONS.values())


def columns(rows=()):
    """The runs.csv header: base columns, one avoid_<type> per decision type
    (the engine's types first, then any others the rows have), then the rest."""
    types = _avoid_types()
    for r in rows:
        for k in r:
            if k.startswith("avoid_") and k[6:] not in types:
                types.append(k[6:])
    return BASE_COLUMNS + ["avoid_" + t for t in types] + TAIL_COLUMNS


# ---------------------------------------------------------------- progress

def _hms(s):
    if s is None or not math.isfinite(s):
        return "--:--"
    s = int(round(s))
    h, r = divmod(s, 3600)
    m, s = divmod(r, 60)
    return "%d:%02d:%02d" % (h, m, s) if h else "%d:%02d" % (m, s)


class Progress:
    """Text progress bar on a stream: rewritten in place on a TTY, otherwise
    one line at most every ``every_s`` seconds (and at the end)."""

    def __init__(self, total, label="runs", stream=None, enabled=True, every_s=10.0, width=30,
                 total_weight=None):
        self.total, self.label, self.width, self.every = total, label, width, every_s
        self.total_w = float(total if total_weight is None else total_weight)
        self.done_w = 0.0
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.monotonic()
        self.last = -1e9
        self.done = 0

    def line(self):
        el = time.monotonic() - self.t0
        frac = self.done / self.total if self.total else 1.0
        # ETA from the weighted work done (tasks differ in length)
        eta = el / self.done_w * (self.total_w - self.done_w) if self.done_w > 0 else None
        fill = int(round(frac * self.width))
        return "[%s%s] %d/%d %s  elapsed %s  ETA %s" % (
            "#" * fill, "." * (self.width - fill), self.done, self.total, self.label,
            _hms(el), _hms(eta) if self.done < self.total else "0:00")

    def update(self, weight=1.0):
        """One more task done; ``weight``: its share of the total_weight."""
        self.done += 1
        self.done_w += weight
        if not self.enabled:
            return
        now = time.monotonic()
        final = self.done >= self.total
        if self.tty:
            if final or now - self.last >= 0.2:
                self.last = now
                self.stream.write("\r" + self.line() + ("\n" if final else ""))
                self.stream.flush()
        elif final or now - self.last >= self.every:
            self.last = now
            self.stream.write(self.line() + "\n")
            self.stream.flush()


# ---------------------------------------------------------------- the work

def _scenario(spec):
    from sim.scenario import load
    sc = load(spec["scenario"], robots=spec["robots"], targets=spec["targets"],
              seed=spec["seed"], assignment=spec.get("assignment"))
    if spec.get("max_time"):
        sc.timing.max_time = spec["max_time"]
    return sc


def _clean(v):
    """JSON-safe plain Python values (numpy scalars become int/float)."""
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    if hasattr(v, "item"):
        v = v.item()
    return v


def pool_context():
    """The multiprocessing context for worker pools: workers forked from a
    clean server process ("forkserver") where there is one. A process that
    has had other threads (a Zenoh session's, in the test suite) cannot fork
    safely: a child can inherit a lock another thread held, and hang."""
    import multiprocessing as mp
    if "forkserver" in mp.get_all_start_methods():
        return mp.get_context("forkserver")
    return mp.get_context()


def pool_results(fn, specs, jobs, ordered=False):
    """fn over specs in a pool of worker processes, results as they finish
    (ordered: in the order of specs).

    The normal end closes the pool and joins its workers (each exits on the
    pool's sentinel); only an error or Ctrl-C terminates them. Pool.terminate
    with workers mid-exit can deadlock in the pool's own threads (CPython
    issues 78178 and 96995), which once hung a finished sweep in CI.
    Ctrl-C is held back while the pool starts: one that came half-way
    through would leave its workers running with nothing to end them."""
    pool = None
    held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        pool = pool_context().Pool(min(jobs, len(specs)), initializer=_worker_signals)
        signal.pthread_sigmask(signal.SIG_SETMASK, held)
        yield from (pool.imap if ordered else pool.imap_unordered)(fn, specs, chunksize=1)
        pool.close()
    except BaseException:
        if pool is not None:
            pool.terminate()
        raise
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)
        if pool is not None:
            pool.join()


def _worker_signals():
    # Workers are forked from the CLI, whose handlers turn SIGTERM into
    # KeyboardInterrupt (a traceback per worker when the pool ends them with
    # SIGTERM). SystemExit ends a worker quietly and still runs its cleanup
    # (the run's temporary folder); Ctrl-C is the parent's to handle.
    signal.signal(signal.SIGTERM, _worker_exit)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _worker_exit(signum, frame):
    sys.exit(1)


def _task(spec):
    """One unit of work in a worker: ("run", method) or ("solo", robot index)."""
    sc = _scenario(spec)
    try:
        if spec["kind"] == "solo":
            from sim.studies.bounds import solo_time
            return spec, solo_time(sc, spec["robot"])
        from sim.running.launcher import run
        with tempfile.TemporaryDirectory(prefix="ridgelink-sweep-") as d:
            s = run(sc, spec["method"], d, transport="inproc", picture=False)
            if spec.get("out") and went_wrong(s):
                # kept with its pictures and replay page (drawn only for
                # these: the other runs' folders are deleted)
                keep(d, pathlib.Path(spec["out"]) / "runs" / run_name(
                    spec["method"], spec["targets"], spec["seed"]))
        return spec, _clean(s)
    except Exception as e:     # name the run; the pool re-raises in the parent
        what = ("solo robot %d" % spec["robot"]) if spec["kind"] == "solo" else spec["method"]
        raise RuntimeError("sweep: %s, %d targets, seed %d: %s: %s"
                           % (what, spec["targets"], spec["seed"], type(e).__name__, e)) from None


def run_name(method, targets, seed):
    return "%s-t%d-s%d" % (method, targets, seed)


def _r(v, nd=4):
    return None if v is None else round(float(v), nd)


def _row(method, t, seed, s, free, split):
    avoid = s.get("avoidance") or {}
    times = [p.get("time_s") for p in s.get("per_robot", [])]
    ms = s.get("makespan_s")
    row = {
        "method": method, "targets": t, "seed": seed, "robots": s["robots"],
        "makespan_s": _r(ms, 3),
        "time_sum_s": None if (not times or any(x is None for x in times)) else _r(sum(times), 3),
        "avoidance": int(sum(avoid.values())),
    }
    for k in _avoid_types():
        row["avoid_" + k] = int(avoid.get(k, 0))
    for k in sorted(avoid):
        if "avoid_" + k not in row:
            row["avoid_" + k] = int(avoid[k])
    row.update({
        "collisions": s["collisions"], "crop_damage": s["crop_damage"],
        "sprayed": s["targets_sprayed"], "targets_total": s["targets_total"],
        "complete": bool(s["complete"]),
        "interference_free_s": _r(free, 3), "perfect_split_s": _r(split, 3),
        "ratio_interference_free": _r(ms / free) if ms is not None and free else None,
        "ratio_perfect_split": _r(ms / split) if ms is not None and split else None,
        "wall_s": _r(s.get("wall_s"), 3),
    })
    return row


def _cost(spec):
    """Rough relative cost, to start the long tasks first (better load balance)."""
    w = {"solo": 0.3, "single": 0.5}.get(spec["kind"] if spec["kind"] == "solo" else spec["method"], 1.0)
    return w * (spec["targets"] + 10)


def seed_range(seeds, seed_base):
    """Seeds seed_base .. seed_base + seeds - 1."""
    if int(seeds) < 1:
        raise ValueError("seeds must be >= 1: %r" % (seeds,))
    return list(range(int(seed_base), int(seed_base) + int(seeds)))


def sweep(scenario_path=None, targets=(15, 25, 35, 45), seeds=10, seed_base=1, methods=None,
          robots=None, out_dir="sweep", jobs=None, progress=True, max_time=None,
          assignment=None):
    """Run every (targets, seed, method) in-process on ``jobs`` worker processes
    (default: all cores), write runs.csv, the per-run summaries and the report;
    return the rows, ordered by (targets, seed, method order)."""
    from sim.studies.bounds import bounds
    from sim.running.configs import METHODS
    from sim.scenario import load

    methods = list(METHODS) if methods is None else list(methods)
    for m in methods:
        if m not in METHODS:
            raise ValueError("unknown method %r (choose from %s)" % (m, ", ".join(METHODS)))
    if len(set(methods)) != len(methods) or not methods:
        raise ValueError("methods must be a non-empty list without repeats: %r" % (methods,))
    targets = [int(t) for t in targets]
    if not targets or any(t < 0 for t in targets) or len(set(targets)) != len(targets):
        raise ValueError("target counts must be a non-empty list of distinct integers >= 0: %r"
                         % (targets,))
    seed_list = seed_range(seeds, seed_base)
    if scenario_path is not None:
        scenario_path = str(scenario_path)
    base = load(scenario_path, robots=robots, assignment=assignment)   # errors early
    n_robots = base.robots.count
    jobs = max(1, int(jobs or os.cpu_count() or 1))
    out = pathlib.Path(out_dir)
    (out / "runs").mkdir(parents=True, exist_ok=True)

    specs = []
    for t in targets:
        for s in seed_list:
            common = {"scenario": scenario_path, "robots": robots, "targets": t, "seed": s,
                      "max_time": max_time, "assignment": assignment, "out": str(out)}
            for m in methods:
                specs.append(dict(common, kind="run", method=m))
            if "single" not in methods:
                specs.append(dict(common, kind="run", method="single"))
            for i in range(n_robots):
                specs.append(dict(common, kind="solo", robot=i))
    specs.sort(key=lambda sp: -_cost(sp))

    bar = Progress(len(specs), "runs", enabled=progress,
                   total_weight=sum(_cost(sp) for sp in specs))
    runs, solos = {}, {}
    t0 = time.monotonic()

    def take(res):
        spec, val = res
        k = (spec["targets"], spec["seed"])
        if spec["kind"] == "solo":
            solos[k + (spec["robot"],)] = val
        else:
            runs[k + (spec["method"],)] = val
        bar.update(_cost(spec))

    if jobs == 1 or len(specs) == 1:
        for spec in specs:
            take(_task(spec))
    else:
        for res in pool_results(_task, specs, jobs):
            take(res)
    wall = time.monotonic() - t0

    rows = []
    for t in targets:
        for s in seed_list:
            sc = _scenario({"scenario": scenario_path, "robots": robots, "targets": t,
                            "seed": s, "max_time": max_time, "assignment": assignment})
            single = runs[(t, s, "single")]["makespan_s"]
            solo = [solos[(t, s, i)] for i in range(n_robots)]
            b = bounds(sc, single, solo=solo)
            for m in methods:
                summ = runs[(t, s, m)]
                with open(out / "runs" / (run_name(m, t, s) + ".json"), "w") as f:
                    json.dump(summ, f, indent=2, sort_keys=True)
                    f.write("\n")
                if m == "single":     # one robot, all targets: both bounds are its own run
                    rows.append(_row(m, t, s, summ, single, single))
                else:
                    rows.append(_row(m, t, s, summ, b["interference_free_s"], b["perfect_split_s"]))

    write_csv(rows, out / "runs.csv")
    meta = {
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "scenario": scenario_path or "paper", "scenario_name": base.name,
        "robots": n_robots, "targets": targets, "seeds": seed_list, "methods": methods,
        "assignment": base.targets.assignment,
        "jobs": jobs, "tasks": len(specs), "wall_s": round(wall, 1),
    }
    with open(out / "sweep.json", "w") as f:
        json.dump(meta, f, indent=2)
        f.write("\n")
    report(rows, out, meta)
    return rows


# ---------------------------------------------------------------- runs.csv

def _cell(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


def write_csv(rows, path):
    cols = columns(rows)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow([_cell(r.get(c, 0 if c.startswith("avoid_") else None)) for c in cols])


def read_rows(path):
    """runs.csv back into rows with typed values (ints, floats, bools, None)."""
    ints = {"targets", "seed", "robots", "avoidance", "collisions", "crop_damage", "sprayed",
            "targets_total"}
    rows = []
    with open(path, newline="") as f:
        for rec in csv.DictReader(f):
            r = {}
            for k, v in rec.items():
                if k == "method":
                    r[k] = v
                elif v == "":
                    r[k] = None
                elif k == "complete":
                    r[k] = v == "true"
                elif k in ints or k.startswith("avoid_"):
                    r[k] = int(v)
                else:
                    r[k] = float(v)
            rows.append(r)
    return rows


# ---------------------------------------------------------------- the report

def _stat(vals, nd=1, unit=""):
    """'mean [min–max]' of the non-None values; '—' if none; '(k of n)' when some are missing."""
    got = [v for v in vals if v is not None]
    if not got:
        return "—"
    def rd(x):                     # rounded, and no "-0.0"
        return round(x, nd) + 0.0

    mean = rd(sum(got) / len(got))
    s = "%.*f%s" % (nd, mean, unit)
    if len(got) > 1:
        lo, hi = rd(min(got)), rd(max(got))
        dash = " – " if lo < 0 or hi < 0 else "–"     # "[-5.6 – -2.9]", "[1.0–2.0]"
        s += " [%.*f%s%.*f]" % (nd, lo, dash, nd, hi)
    if len(got) < len(vals):
        s += " (%d of %d)" % (len(got), len(vals))
    return s


def _mean(vals):
    got = [v for v in vals if v is not None]
    return sum(got) / len(got) if got else None


def _index(rows):
    by = {}
    for r in rows:
        by[(r["method"], r["targets"], r["seed"])] = r
    return by


def _paired(by, a, b, t, seeds, f):
    """f(row_a, row_b) per seed where both runs exist and finished."""
    out = []
    for s in seeds:
        ra, rb = by.get((a, t, s)), by.get((b, t, s))
        if ra is None or rb is None:
            continue
        if ra["makespan_s"] is None or rb["makespan_s"] is None:
            out.append(None)
        else:
            out.append(f(ra, rb))
    return out


def _col(by, m, t, seeds, key):
    return [by[(m, t, s)][key] for s in seeds if (m, t, s) in by]


def report(rows, out_dir, meta=None):
    """Write out_dir/report.md, makespan.png and (with `single` in the rows)
    saved.png from the rows."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    meta = dict(meta or {})
    by = _index(rows)
    methods = []
    for r in rows:
        if r["method"] not in methods:
            methods.append(r["method"])
    tcounts = sorted({r["targets"] for r in rows})
    seeds = sorted({r["seed"] for r in rows})
    multi = [m for m in methods if m != "single"]
    robots = meta.get("robots") or max((r["robots"] for r in rows if r["method"] != "single"),
                                       default=1)

    L = []
    L.append("# ridgelink sweep report")
    L.append("")
    L.append("- date: %s" % meta.get("date", datetime.datetime.now().astimezone()
                                      .isoformat(timespec="seconds")))
    L.append("- scenario: %s" % meta.get("scenario", "?"))
    L.append("- robots: %d (method `single`: 1)" % robots)
    if meta.get("assignment"):
        L.append("- targets split among the robots: %s" % meta["assignment"])
    L.append("- seeds: %s (%d)" % (_span(seeds), len(seeds)))
    L.append("- target counts: %s" % ", ".join(str(t) for t in tcounts))
    L.append("- methods: %s" % ", ".join(methods))
    inc = [r for r in rows if not r["complete"]]
    L.append("- runs: %d, %d incomplete%s" % (
        len(rows), len(inc),
        "" if not inc else " (" + ", ".join("%s t%d s%d" % (r["method"], r["targets"], r["seed"])
                                            for r in inc[:10]) + (", ..." if len(inc) > 10 else "") + ")"))
    L.append("- collisions: %d, crop damage: %d (all runs)" % (
        sum(r["collisions"] for r in rows), sum(r["crop_damage"] for r in rows)))
    if "wall_s" in meta:
        L.append("- sweep wall time: %.1f s on %s worker processes (%s tasks incl. bound runs)"
                 % (meta["wall_s"], meta.get("jobs", "?"), meta.get("tasks", "?")))
    L.append("")
    L.append("Values are means over the seeds with [min–max]; a percentage is computed per "
             "seed (same targets, same owners) and then averaged. Times are completion "
             "times (makespan: every robot back in its garage) in seconds of sim time. "
             "Avoidance counts every avoidance decision of every robot (all types).")
    L.append("")

    subjects = [m for m in ("itinerary", "adaptive") if m in methods]
    for sub in subjects or ["itinerary"]:
        _table2(L, by, methods, sub, robots, tcounts, seeds)
    for sub in subjects or ["itinerary"]:
        _table3(L, by, methods, multi, sub, tcounts, seeds)

    # -- bounds
    L.append("## Makespan vs the lower bounds")
    L.append("")
    L.append("| method | targets | makespan (s) | interference-free bound (s) "
             "| makespan / interference-free | perfect-split bound (s) | makespan / perfect split |")
    L.append("|---|---:|---:|---:|---:|---:|---:|")
    for m in methods:
        for t in tcounts:
            L.append("| %s | %d | %s | %s | %s | %s | %s |" % (
                m, t, _stat(_col(by, m, t, seeds, "makespan_s")),
                _stat(_col(by, m, t, seeds, "interference_free_s")),
                _stat(_col(by, m, t, seeds, "ratio_interference_free"), 3),
                _stat(_col(by, m, t, seeds, "perfect_split_s")),
                _stat(_col(by, m, t, seeds, "ratio_perfect_split"), 3)))
    L.append("")
    L.append("Interference-free bound: the longest of the robots' solo times, each robot alone "
             "in the field doing only its own targets from its own garage (method itinerary); "
             "the ratio above 1 is what the conflicts cost. Perfect-split bound: the "
             "single-robot time of the same targets divided by the number of robots; the "
             "ratio above 1 is what the random split of the targets and the conflicts cost "
             "together. For `single` both bounds are its own run (ratio 1).")
    L.append("")
    L.append("![makespan vs targets](makespan.png)")
    L.append("")
    _went_wrong(L, rows, out, meta)
    if "single" in methods and multi:
        L.append("![time saved vs single](saved.png)")
        L.append("")
    with open(out / "report.md", "w") as f:
        f.write("\n".join(L))
    _plots(by, methods, multi, tcounts, seeds, out, meta, robots)
    return out / "report.md"


def _went_wrong(L, rows, out, meta):
    bad = [r for r in rows if went_wrong(r)]
    L.append("## Runs that went wrong")
    L.append("")
    if not bad:
        L.append("None: every run complete, without collisions or crop damage.")
    for r in bad:
        name = run_name(r["method"], r["targets"], r["seed"])
        what = ", ".join(w for w, c in (("incomplete", not r["complete"]),
                                        ("%d collisions" % r["collisions"], r["collisions"]),
                                        ("%d crop damage" % r["crop_damage"], r["crop_damage"]))
                         if c)
        page = "runs/%s/replay.html" % name
        link = "[replay](%s)" % page if (out / page).is_file() else "(run folder not kept)"
        L.append("- %s: %s, %s" % (name, what, link))
    L.append("")
    L.append("Every run of the sweep can be repeated with its replay page: `ridgelink run %s "
             "--robots %s --method M --targets T --seed S%s --transport inproc --out DIR` writes "
             "DIR/replay.html (`ridgelink replay DIR --gif FILE` for an animation)."
             % (meta.get("scenario", "paper"), meta.get("robots", "N"),
                " --assignment %s" % meta["assignment"]
                if meta.get("assignment") not in (None, "random", "explicit") else ""))
    L.append("")


def _pct(a, b):
    return (a - b) / a * 100.0          # (% of a)


def _paper_cell(targets, key, fmt="%.1f"):
    v = paper_value(targets, key)
    return "— (not run in the paper)" if v is None else fmt % v


def _table2(L, by, methods, sub, robots, tcounts, seeds):
    L.append("## Table 2 form: %d robots (%s) vs one robot" % (robots, sub))
    L.append("")
    if "single" in methods and sub in methods:
        L.append("| targets | single robot (s) | %d robots, %s (s) | time saved (%%) "
                 "| avoidance | paper: time saved (%%) | paper: collisions avoided |"
                 % (robots, sub))
        L.append("|---:|---:|---:|---:|---:|---:|---:|")
        for t in tcounts:
            L.append("| %d | %s | %s | %s | %s | %s | %s |" % (
                t, _stat(_col(by, "single", t, seeds, "makespan_s")),
                _stat(_col(by, sub, t, seeds, "makespan_s")),
                _stat(_paired(by, "single", sub, t, seeds,
                              lambda a, b: _pct(a["makespan_s"], b["makespan_s"]))),
                _stat(_col(by, sub, t, seeds, "avoidance")),
                _paper_cell(t, "saved"), _paper_cell(t, "avoided", "%d in total")))
        L.append("")
        L.append("Paper (Xu et al. 2024, Section 4.5.1): four robots with priorities 0–3 "
                 "on its 19-row field, 10 random target sets per count. Its avoidance "
                 "figure is the number of collisions avoided \"in total\" at that count "
                 "(over its 10 runs, as we read it); ours is the mean per run of "
                 "avoidance decisions. %s" % (
                     "" if robots == 4 else "This sweep ran %d robots, not the paper's four; "
                     "the paper's column is not a like-for-like comparison." % robots))
    else:
        L.append("Needs the methods `single` and `%s` in the sweep." % sub)
    L.append("")


def _table3(L, by, methods, multi, sub, tcounts, seeds):
    others = [m for m in multi if m != sub]
    known = [m for m in ("none", "itinerary", "rvo", "orca") if m in others]
    others = known + [m for m in others if m not in known]
    L.append("## Table 3 form: %s vs the other multi-robot methods" % sub)
    L.append("")
    if sub in methods and others:
        L.append("| targets | method | {0} (s) | method (s) | {0} faster (%) "
                 "| avoidance {0} | avoidance method | collisions {0} "
                 "| collisions method | paper: itinerary faster (%) |".format(sub))
        L.append("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|")
        for t in tcounts:
            for m in others:
                paper = (_paper_cell(t, m) if m in ("rvo", "orca")
                         else "— (not in the paper)")
                L.append("| %d | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
                    t, m, _stat(_col(by, sub, t, seeds, "makespan_s")),
                    _stat(_col(by, m, t, seeds, "makespan_s")),
                    _stat(_paired(by, m, sub, t, seeds,
                                  lambda a, b: _pct(a["makespan_s"], b["makespan_s"]))),
                    _stat(_col(by, sub, t, seeds, "avoidance")),
                    _stat(_col(by, m, t, seeds, "avoidance")),
                    _stat(_col(by, sub, t, seeds, "collisions")),
                    _stat(_col(by, m, t, seeds, "collisions")), paper))
        L.append("")
        L.append("% faster = (method − {0}) / method × 100: positive when {0} "
                 "finishes sooner. Paper (Xu et al. 2024, Section 4.5.2): the itinerary "
                 "method against its RVO and ORCA, each modified to stop, not swerve, in "
                 "the rows. `none` (no avoidance) is not in the paper: it shows the time "
                 "the rules cost and the collisions they prevent. `adaptive` is the "
                 "paper's rules with cost-aware type-1 choices (not in the paper)."
                 .format(sub))
    else:
        L.append("Needs `%s` and at least one other multi-robot method in the sweep." % sub)
    L.append("")


def _span(seeds):
    if seeds and seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 1:
        return "%d..%d" % (seeds[0], seeds[-1])
    return ", ".join(str(s) for s in seeds)


def _plots(by, methods, multi, tcounts, seeds, out, meta, robots):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def series(vals_of):
        xs, ys, lo, hi = [], [], [], []
        for t in tcounts:
            v = [x for x in vals_of(t) if x is not None]
            if not v:
                continue
            mu = sum(v) / len(v)
            xs.append(t); ys.append(mu); lo.append(mu - min(v)); hi.append(max(v) - mu)
        return xs, ys, [lo, hi]

    spread = 0.015 * ((tcounts[-1] - tcounts[0]) or 10) if tcounts else 0.0
    title = "%s, %d robots, seeds %s" % (meta.get("scenario", ""), robots, _span(seeds))
    colour = {m: "C%d" % (k % 10) for k, m in enumerate(methods)}   # one per method in both
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, m in enumerate(methods):
        xs, ys, err = series(lambda t: _col(by, m, t, seeds, "makespan_s"))
        if xs:
            off = (k - (len(methods) - 1) / 2) * spread   # keep the error bars apart
            ax.errorbar([x + off for x in xs], ys, yerr=err, marker="o", capsize=3, label=m,
                        color=colour[m])
    _finish(plt, fig, ax, "makespan (s), mean with min–max", tcounts, title, out / "makespan.png")

    if "single" not in methods or not multi:
        return                          # (nothing to draw against one robot)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    px = [t for t in tcounts if paper_value(t, "saved") is not None]
    if px:
        ax.plot(px, [paper_value(t, "saved") for t in px], "k*", markersize=10,
                label="paper: 4 robots")
    for k, m in enumerate(multi):
        xs, ys, err = series(lambda t: _paired(
            by, "single", m, t, seeds,
            lambda a, b: (a["makespan_s"] - b["makespan_s"]) / a["makespan_s"] * 100.0))
        if xs:
            off = (k - (len(multi) - 1) / 2) * spread
            ax.errorbar([x + off for x in xs], ys, yerr=err, marker="o", capsize=3, label=m,
                        color=colour[m])
    _finish(plt, fig, ax, "time saved vs single robot (%), mean with min–max", tcounts, title,
            out / "saved.png")


def _finish(plt, fig, ax, ylabel, tcounts, title, path):
    ax.set_xlabel("targets")
    ax.set_ylabel(ylabel)
    ax.set_xticks(tcounts)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
