"""`ridgelink chaos`: many runs, each under a fault schedule drawn by a
seeded nemesis, judged by the checker.

Run r uses the scenario seed S + r. It first runs fault-free (in-process,
lockstep) for the baseline makespan T0, then draws its schedule from
numpy.random.default_rng([S, r]): a few overlapping faults (low 1-2,
medium 2-3, high 3-5, extreme 4-6), kinds from the allowed list, each
starting within the first 80 % of T0, with parameters and durations by
intensity; every fault ends before max_time unless it is a kill.

`high` stays inside the safety envelope the firmware is designed for (the
README, "Coordination between the rows"): a robot cut off from the others
(partition, radio off, out of range, disconnected, paused) for less than
`Config.gone_ms` at a time (cut-offs do not overlap), GNSS errors within
5 cm, and no robot restarted in a run where one dies (a rebooted robot has
never heard the dead one). `extreme` goes beyond it: longer and
overlapping cut-offs, larger GNSS errors, longer delays, kills with
restarts. The faulted run goes
in-process where every kind allows it, else as robot processes over Zenoh;
both lockstep, so a run repeats byte for byte from its printed command.

Outputs in --out: chaos.csv (one row per run), report.md (by fault kind:
runs, unsafe, not live, makespan overhead), chaos.json (the settings) and
runs/run-NNN/ for every failing run (its whole run folder).
"""
from __future__ import annotations

import csv
import datetime
import json
import os
import pathlib
import shlex
import shutil
import tempfile
import time

import numpy as np

from sim.faults.checker import passed
from sim.faults.schedule import GNSS, PROCESS, RADIO, TRANSPORT, needs_zenoh
from sim.replay.views import keep
from sim.studies.sweep import pool_results

INTENSITIES = ("low", "medium", "high", "extreme")
_COUNT = {"low": (1, 2), "medium": (2, 3), "high": (3, 5), "extreme": (4, 6)}

# per kind and intensity: ranges the nemesis draws from (uniform), and the
# duration range in seconds
_DUR = {"low": (2.0, 10.0), "medium": (5.0, 30.0), "high": (10.0, 60.0),
        "extreme": (20.0, 120.0)}
# faults that cut robots off from each other while they last; inside the
# envelope (up to high) each is shorter than the firmware's gone_ms (30 s)
# and none overlaps another
CUTS = ("partition", "radio_off", "range", "disconnect", "pause", "restart")
_CUT_MAX_S = 25.0
_CUT_GAP_S = 5.0
_PARAMS = {
    "loss": {"low": {"p": (0.05, 0.2)}, "medium": {"p": (0.1, 0.3)}, "high": {"p": (0.2, 0.5)},
             "extreme": {"p": (0.5, 0.8)}},
    "burst": {"low": {"p_gb": (0.01, 0.05), "p_bg": (0.3, 0.6)},
              "medium": {"p_gb": (0.02, 0.1), "p_bg": (0.2, 0.5)},
              "high": {"p_gb": (0.05, 0.2), "p_bg": (0.1, 0.3)},
              "extreme": {"p_gb": (0.1, 0.3), "p_bg": (0.03, 0.1)}},
    "delay": {"low": {"delay": (0.05, 0.2), "jitter": (0.0, 0.1)},
              "medium": {"delay": (0.1, 0.5), "jitter": (0.0, 0.3)},
              "high": {"delay": (0.2, 1.0), "jitter": (0.1, 0.5)},
              "extreme": {"delay": (1.0, 3.0), "jitter": (0.5, 1.5)}},
    "duplicate": {"low": {"p": (0.05, 0.2)}, "medium": {"p": (0.1, 0.4)}, "high": {"p": (0.2, 0.6)},
                  "extreme": {"p": (0.5, 0.9)}},
    "corrupt": {"low": {"p": (0.05, 0.2)}, "medium": {"p": (0.1, 0.4)}, "high": {"p": (0.2, 0.6)},
                "extreme": {"p": (0.5, 0.9)}},
    "partition": {},
    "radio_off": {},
    "range": {"low": {"range": (6.0, 10.0)}, "medium": {"range": (4.0, 8.0)},
              "high": {"range": (3.0, 6.0)}, "extreme": {"range": (1.5, 3.0)}},
    "gnss_off": {},
    "gnss_stuck": {},
    "gnss_wrong": {"low": {"offset": (0.01, 0.03)}, "medium": {"offset": (0.02, 0.05)},
                   "high": {"offset": (0.02, 0.05)}, "extreme": {"offset": (0.05, 0.15)}},
    "gnss_degraded": {},
    "gnss_noise": {"low": {"sigma": (0.005, 0.015)}, "medium": {"sigma": (0.01, 0.03)},
                   "high": {"sigma": (0.02, 0.05)}, "extreme": {"sigma": (0.05, 0.1)}},
    "gnss_garbage": {"low": {"p": (0.05, 0.2)}, "medium": {"p": (0.1, 0.4)}, "high": {"p": (0.2, 0.6)},
                     "extreme": {"p": (0.5, 0.9)}},
    "gnss_slow": {"low": {"rate": (4.0, 8.0)}, "medium": {"rate": (2.0, 5.0)},
                  "high": {"rate": (1.0, 3.0)}, "extreme": {"rate": (0.5, 1.5)}},
}
# GNSS and process outages are short: a robot without its position stops
_SHORT = {"gnss_off": 0.3, "gnss_stuck": 0.2, "gnss_degraded": 0.5, "pause": 0.3,
          "restart": 0.3, "disconnect": 0.3, "router_restart": 0.15, "radio_off": 0.5}


class ChaosError(ValueError):
    """Bad chaos arguments (one line)."""


def available_kinds():
    """Every fault kind this machine can inject, and why the others cannot."""
    kinds = list(RADIO + GNSS + PROCESS + TRANSPORT)
    missing = {}
    try:
        from sim.faults import netns
        why = netns.unavailable()
    except ImportError:
        why = "network namespaces are not supported by this build"
    if why:
        kinds.remove("disconnect")
        missing["disconnect"] = why
    return kinds, missing


def draw_schedule(rng, kinds, intensity, n_robots, baseline_s, max_time_s):
    """A list of --fault SPEC strings."""
    lo, hi = _COUNT[intensity]
    k = int(rng.integers(lo, hi + 1))
    inside = intensity != "extreme"        # inside the safety envelope
    # every fault starts and (but a kill) ends at least a second before max_time
    horizon = min(max(5.0, 0.8 * (baseline_s or max_time_s / 2)), max_time_s - 1.5)
    specs = []
    cuts = []                              # (start, end) of the cut-offs drawn
    drawn = []
    for _ in range(k):
        kind = kinds[int(rng.integers(len(kinds)))]
        at = round(float(rng.uniform(0.0, max(0.0, horizon))), 1)
        d0, d1 = _DUR[intensity]
        dur = round(float(rng.uniform(d0, d1)) * _SHORT.get(kind, 1.0), 1)
        dur = min(max(0.5, dur), round(max_time_s - at - 1.0, 1))
        if dur <= 0:
            continue
        if inside and ({kind} | set(drawn)) >= {"kill", "restart"}:
            continue                       # a reboot after a death: beyond the envelope
        if inside and kind in CUTS:
            dur = min(dur, _CUT_MAX_S)
            at = _after_cuts(cuts, at, dur)
            if at is None or at > horizon:
                continue
            cuts.append((at, at + dur))
        drawn.append(kind)
        words = [kind, "at=%g" % at]
        if kind != "kill":
            words.append("duration=%g" % dur)
        if kind == "partition":
            ids = rng.permutation(n_robots).tolist()
            cut = int(rng.integers(1, n_robots)) if n_robots > 1 else 1
            groups = [sorted(ids[:cut]), sorted(ids[cut:])]
            if not groups[1]:
                continue
            words.append("groups=%s" % "/".join(",".join(map(str, g)) for g in groups))
        elif kind != "router_restart":
            # one robot, a few, or all
            if kind in ("kill", "restart", "pause", "disconnect") or rng.random() < 0.5:
                m = 1 if kind == "kill" else int(rng.integers(1, n_robots + 1))
                who = sorted(rng.choice(n_robots, size=min(m, n_robots), replace=False).tolist())
                words.append("robots=%s" % ",".join(map(str, who)))
        for key, (a, b) in _PARAMS.get(kind, {}).get(intensity, {}).items():
            val = float(rng.uniform(a, b))
            if key == "offset":
                ang = float(rng.uniform(0, 2 * np.pi))
                words.append("offset=%.3f,%.3f" % (val * np.cos(ang), val * np.sin(ang)))
            else:
                words.append("%s=%.3g" % (key, val))
        if kind == "burst":
            words += ["loss_good=0", "loss_bad=%.2g" % {"low": 0.5, "medium": 0.8, "high": 1.0, "extreme": 1.0}[intensity]]
        if kind == "radio_off":
            words.append("direction=%s" % ("tx", "rx", "both")[int(rng.integers(3))])
        if kind == "gnss_degraded":
            q = ("float", "single", "none")
            words.append("quality=%s" % q[int(rng.integers(3 if intensity != "low" else 2))])
        specs.append(" ".join(words))
    return specs


def _after_cuts(cuts, at, dur):
    # the first start >= at where [at, at + dur] keeps _CUT_GAP_S from every
    # cut-off drawn before (robots hear each other again in between)
    at = round(at, 1)
    for _ in range(len(cuts) + 1):
        clash = [e for s, e in cuts if at < e + _CUT_GAP_S and s < at + dur + _CUT_GAP_S]
        if not clash:
            return at
        at = round(max(clash) + _CUT_GAP_S, 1)
    return None


def replay_command(spec, out="replay"):
    """The exact `ridgelink run` that repeats one chaos run."""
    words = ["ridgelink", "run", spec["scenario"] or "paper", "--seed", str(spec["seed"]),
             "--method", spec["method"]]
    for k in ("robots", "targets"):
        if spec.get(k) is not None:
            words += ["--" + k, str(spec[k])]
    if spec.get("max_time"):
        words += ["--max-time", "%g" % spec["max_time"]]
    words += ["--transport", spec["transport"]]
    for f in spec["faults"]:
        words += ["--fault", f]
    words += ["--out", out]
    return " ".join(shlex.quote(w) for w in words)


def _scenario(spec, faults=(), clean=False):
    """The run's scenario plus `faults`; clean: without the file's own faults."""
    from sim.scenario import load
    sc = load(spec["scenario"], robots=spec["robots"], targets=spec["targets"], seed=spec["seed"])
    if spec.get("max_time"):
        sc.timing.max_time = spec["max_time"]
    if clean:
        sc.faults = []
    sc.add_faults(list(faults))
    return sc


def _task(spec):
    """One chaos run in a worker: baseline, schedule, faulted run."""
    from sim.running.launcher import run
    with tempfile.TemporaryDirectory(prefix="ridgelink-chaos-") as tmp:
        # the baseline is fault-free: without the scenario file's own faults too
        sc0 = _scenario(spec, clean=True)
        base = run(sc0, spec["method"], os.path.join(tmp, "base"), transport="inproc",
                   picture=False)
        rng = np.random.default_rng([spec["chaos_seed"], spec["run"]])
        faults = draw_schedule(rng, spec["kinds"], spec["intensity"], sc0.robots.count,
                               base["makespan_s"], sc0.timing.max_time)
        sc = _scenario(spec, faults)
        spec = dict(spec, faults=faults,
                    transport="zenoh" if needs_zenoh(sc.faults) else "inproc")
        folder = os.path.join(tmp, "run")
        error = None
        try:
            s = run(sc, spec["method"], folder, transport=spec["transport"], picture=False)
        except Exception as e:          # a run that could not run is a failure, named
            s, error = None, "%s: %s" % (type(e).__name__, " ".join(str(e).split()))
        ok = s is not None and passed(s["verdict"])
        kept = None
        if not ok:
            kept = os.path.join(spec["out"], "runs", "run-%03d" % spec["run"])
            if os.path.isdir(folder):
                keep(folder, kept)
            else:
                shutil.rmtree(kept, ignore_errors=True)
                os.makedirs(kept, exist_ok=True)
        return _row(spec, base, s, error, kept)


def _row(spec, base, s, error, kept):
    row = {"run": spec["run"], "seed": spec["seed"], "faults": " ; ".join(spec["faults"]),
           "transport": spec["transport"], "baseline_makespan_s": base["makespan_s"]}
    if s is None:
        row.update(safe=False, live=False, passed=False, collisions=None, crop_damage=None,
                   targets_sprayed=None, targets_total=base["targets_total"], makespan_s=None,
                   violations="error: " + error)
    else:
        v = s["verdict"]
        row.update(safe=v["safe"], live=v["live"], passed=passed(v), collisions=s["collisions"],
                   crop_damage=s["crop_damage"], targets_sprayed=s["targets_sprayed"],
                   targets_total=s["targets_total"], makespan_s=s["makespan_s"],
                   violations=" ".join(sorted({x["type"] for x in v["violations"]})))
    row["folder"] = kept or ""
    page = os.path.join(kept, "replay.html") if kept else ""
    row["replay"] = page if page and os.path.isfile(page) else ""
    row["command"] = replay_command(
        spec, out=os.path.join(spec["out"], "replay", "run-%03d" % spec["run"])) if kept else ""
    return row


COLUMNS = ("run", "seed", "faults", "transport", "safe", "live", "passed", "collisions",
           "crop_damage",
           "targets_sprayed", "targets_total", "makespan_s", "baseline_makespan_s",
           "violations", "folder", "replay", "command")


def chaos(runs, seed, scenario=None, robots=None, targets=None, kinds=None, intensity="medium",
          jobs=None, out_dir="chaos", max_time=None, method="itinerary", progress=True):
    """Run the chaos study; returns the rows (ordered by run)."""
    from sim.studies.sweep import Progress
    if runs < 1:
        raise ChaosError("--runs must be >= 1, got %d" % runs)
    if intensity not in INTENSITIES:
        raise ChaosError("--intensity %r: choose from %s" % (intensity, ", ".join(INTENSITIES)))
    have, missing = available_kinds()
    if kinds:
        for k in kinds:
            if k in missing:
                raise ChaosError("fault kind %s cannot be injected here: %s" % (k, missing[k]))
            if k not in have:
                raise ChaosError("unknown fault kind %r (known: %s)" % (k, ", ".join(have)))
        kinds = list(kinds)
    else:
        kinds = have
    spec0 = {"scenario": scenario, "robots": robots, "targets": targets, "max_time": max_time,
             "method": method, "seed": seed}
    _scenario(spec0)                   # a bad scenario fails here, in one line
    try:
        # the schedule runs on the baseline's scenario: check it can run here
        _scenario(dict(spec0, seed=seed), clean=True)
    except Exception as e:
        raise ChaosError("chaos: %s" % e)
    out = pathlib.Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ChaosError("--out %s: is a file, not a folder" % out_dir)
    shutil.rmtree(out / "runs", ignore_errors=True)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    specs = [dict(spec0, run=r, seed=seed + r, chaos_seed=seed, kinds=kinds,
                  intensity=intensity, out=str(out)) for r in range(runs)]
    jobs = max(1, int(jobs or os.cpu_count() or 1))
    bar = Progress(len(specs), "chaos runs", enabled=progress)
    rows = []
    t0 = time.monotonic()
    if jobs == 1 or len(specs) == 1:
        for sp in specs:
            rows.append(_task(sp))
            bar.update()
    else:
        for row in pool_results(_task, specs, jobs):
            rows.append(row)
            bar.update()
    rows.sort(key=lambda r: r["run"])
    wall = time.monotonic() - t0
    with open(out / "chaos.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow(["" if r[c] is None else (str(r[c]).lower() if isinstance(r[c], bool)
                                                  else r[c]) for c in COLUMNS])
    meta = {"date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
            "runs": runs, "seed": seed, "scenario": scenario or "paper", "robots": robots,
            "targets": targets, "kinds": kinds, "not_available": missing,
            "intensity": intensity, "method": method, "max_time": max_time, "jobs": jobs,
            "wall_s": round(wall, 1)}
    with open(out / "chaos.json", "w") as f:
        json.dump(meta, f, indent=2)
        f.write("\n")
    (out / "report.md").write_text(report(rows, meta))
    return rows


def _kinds_of(row):
    return sorted({f.split()[0] for f in row["faults"].split(" ; ") if f})


def report(rows, meta):
    """report.md: totals, the table by fault kind, the failing runs."""
    n = len(rows)
    unsafe = [r for r in rows if not r["safe"]]
    dead = [r for r in rows if not r["live"]]
    lines = ["# ridgelink chaos", "",
             "%d runs, seed %d, intensity %s, scenario %s, method %s (%s, %.0f s wall)." % (
                 n, meta["seed"], meta["intensity"], meta["scenario"], meta["method"],
                 meta["date"], meta["wall_s"]), "",
             "- unsafe (collision or crop damage): **%d**" % len(unsafe),
             "- not live (a target or robot left that no fault explains, a stall): **%d**" % len(dead),
             ""]
    if meta.get("not_available"):
        for k, why in meta["not_available"].items():
            lines.append("- not injected here: %s (%s)" % (k, why))
        lines.append("")
    lines += ["## By fault kind", "",
              "A run counts under every kind its schedule has. Overhead: makespan against the "
              "same seed's fault-free run, over the runs that finished.", "",
              "| kind | runs | unsafe | not live | makespan overhead (mean) |",
              "|---|---:|---:|---:|---:|"]
    kinds = sorted({k for r in rows for k in _kinds_of(r)})
    for k in kinds:
        rs = [r for r in rows if k in _kinds_of(r)]
        over = [r["makespan_s"] / r["baseline_makespan_s"] - 1.0 for r in rs
                if r["makespan_s"] and r["baseline_makespan_s"]]
        lines.append("| %s | %d | %d | %d | %s |" % (
            k, len(rs), sum(1 for r in rs if not r["safe"]), sum(1 for r in rs if not r["live"]),
            "%+.1f %%" % (100 * np.mean(over)) if over else "–"))
    fails = [r for r in rows if not r["passed"]]
    lines += ["", "## Failing runs", ""]
    if not fails:
        lines.append("None.")
    for r in fails:
        lines += ["- run %d (seed %d): %s; %s" % (
            r["run"], r["seed"], "unsafe" if not r["safe"] else
            "not live" if not r["live"] else "instrument fault", r["violations"]),
            # (report.md sits in the chaos folder, the run in runs/ under it)
            "  replay page: %s" % ("[runs/run-%03d/replay.html](runs/run-%03d/replay.html)"
                                   % (r["run"], r["run"]) if r.get("replay")
                                   else "none (no trajectory)"),
            "  repeat: `%s`" % r["command"]]
    return "\n".join(lines) + "\n"
