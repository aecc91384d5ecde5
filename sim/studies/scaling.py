"""`ridgelink sweep --robots 1,2,4,8,16`: how a fleet scales. The same
field and targets worked by fleets of each size (in-process, lockstep), each
with its interference-free bound (every robot alone on its own targets):
makespan, speed-up over one robot and its efficiency (speed-up / robots),
the makespan against the bound (what the robots cost each other),
avoidance decisions, and the sim's ticks per second of wall time. Writes
runs.csv (a row per run, as `ridgelink sweep`), scaling.json, scaling.md
and scaling.png (makespan and avoidance against fleet size).
"""
import datetime
import json
import os
import pathlib
import time

from sim.studies.sweep import (Progress, _cost, _row, _span, _task, pool_results, seed_range,
                               write_csv)


def scaling(scenario_path=None, robots=(1, 2, 4, 8, 16), targets=None, seeds=1, seed_base=1,
            method="itinerary", assignment=None, out_dir="scaling", jobs=None, progress=True,
            max_time=None):
    from sim.scenario import load
    robots = sorted({int(n) for n in robots})
    if not robots or robots[0] < 1:
        raise ValueError("robot counts must be integers >= 1: %r" % (robots,))
    seed_list = seed_range(seeds, seed_base)
    scenario_path = None if scenario_path is None else str(scenario_path)
    base = load(scenario_path, robots=robots[-1], targets=targets, assignment=assignment)
    t = base.targets.count
    out = pathlib.Path(out_dir)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    specs = []
    for n in robots:
        for s in seed_list:
            common = {"scenario": scenario_path, "robots": n, "targets": t, "seed": s,
                      "max_time": max_time, "assignment": assignment}
            specs.append(dict(common, kind="run", method=method if n > 1 else "itinerary"))
            for i in range(n):
                specs.append(dict(common, kind="solo", robot=i))
    specs.sort(key=lambda sp: -_cost(sp) * (1 if sp["kind"] == "solo" else 4 / sp["robots"]))
    jobs = max(1, int(jobs or os.cpu_count() or 1))
    bar = Progress(len(specs), "runs", enabled=progress)
    runs, solos = {}, {}
    t0 = time.monotonic()
    for spec, val in (pool_results(_task, specs, jobs) if jobs > 1 and len(specs) > 1
                      else map(_task, specs)):
        k = (spec["robots"], spec["seed"])
        if spec["kind"] == "solo":
            solos[k + (spec["robot"],)] = val
        else:
            runs[k] = val
        bar.update()
    wall = time.monotonic() - t0
    rows = []
    for n in robots:
        for s in seed_list:
            summ = runs[(n, s)]
            solo = [solos[(n, s, i)] for i in range(n)]
            free = None if any(v is None for v in solo) else max(solo)
            one = runs[(robots[0], s)]["makespan_s"] if robots[0] == 1 else None
            m = method if n > 1 else "itinerary"
            with open(out / "runs" / ("%s-r%d-s%d.json" % (m, n, s)), "w") as f:
                json.dump(summ, f, indent=2, sort_keys=True)
                f.write("\n")
            row = _row(m, t, s, summ, free, one / n if one else None)
            row["ticks_per_s"] = (round(summ["sim_time_s"] / base.timing.tick / summ["wall_s"], 1)
                                  if summ.get("sim_time_s") and summ.get("wall_s") else None)
            rows.append(row)
    write_csv(rows, out / "runs.csv")
    meta = {"date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
            "scenario": scenario_path or "paper", "field": "%d rows x %.0f m" % (
                base.field.rows, base.field.length), "targets": t, "robots": robots,
            "seeds": seed_list, "method": method, "assignment": base.targets.assignment,
            "jobs": jobs, "tasks": len(specs), "wall_s": round(wall, 1)}
    table = summarise(rows, robots)
    with open(out / "scaling.json", "w") as f:
        json.dump({"meta": meta, "by_robots": table}, f, indent=2)
        f.write("\n")
    (out / "scaling.md").write_text(report(table, meta))
    plot(table, meta, out / "scaling.png")
    return rows, table


def _mean(v):
    v = [x for x in v if x is not None]
    return round(sum(v) / len(v), 3) if v else None


def summarise(rows, robots):
    """Per fleet size: means over the seeds."""
    one = {r["seed"]: r["makespan_s"] for r in rows if r["robots"] == 1}
    out = []
    for n in robots:
        rs = [r for r in rows if r["robots"] == n]
        speed = [one[r["seed"]] / r["makespan_s"] for r in rs
                 if r["seed"] in one and r["makespan_s"]]
        out.append({
            "robots": n, "runs": len(rs),
            "complete": sum(1 for r in rs if r["complete"]),
            "collisions": sum(r["collisions"] for r in rs),
            "crop_damage": sum(r["crop_damage"] for r in rs),
            "makespan_s": _mean(r["makespan_s"] for r in rs),
            "interference_free_s": _mean(r["interference_free_s"] for r in rs),
            "ratio_interference_free": _mean(r["ratio_interference_free"] for r in rs),
            "speedup": _mean(speed) if speed else None,
            "efficiency": _mean(s / n for s in speed) if speed else None,
            "avoidance": _mean(r["avoidance"] for r in rs),
            "ticks_per_s": _mean(r["ticks_per_s"] for r in rs),
        })
    return out


def _f(v, spec="%.1f"):
    return "–" if v is None else spec % v


def report(table, meta):
    L = ["# ridgelink scaling study", "",
         "- date: %s" % meta["date"],
         "- scenario: %s (%s), %d targets, split: %s" % (meta["scenario"], meta["field"],
                                                        meta["targets"], meta["assignment"]),
         "- method: %s; seeds %s" % (meta["method"], _span(meta["seeds"])),
         "- wall time: %.1f s on %d worker processes (%d tasks incl. bound runs)" % (
             meta["wall_s"], meta["jobs"], meta["tasks"]), "",
         "Means over the seeds. Speed-up: one robot's makespan / the fleet's; efficiency: "
         "speed-up / robots. Interference-free: every robot alone on its own targets (the "
         "fleet cannot finish sooner); the ratio is what the robots cost each other. "
         "Ticks/s: the in-process sim's lockstep ticks per second of wall time (this "
         "machine, noisy).", "",
         "| robots | makespan (s) | speed-up | efficiency | interference-free (s) | "
         "makespan / interference-free | avoidance | ticks/s | complete | collisions | "
         "crop damage |",
         "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in table:
        L.append("| %d | %s | %s | %s | %s | %s | %s | %s | %d/%d | %d | %d |" % (
            r["robots"], _f(r["makespan_s"]), _f(r["speedup"], "%.2f×"),
            _f(r["efficiency"], "%.2f"), _f(r["interference_free_s"]),
            _f(r["ratio_interference_free"], "%.3f"), _f(r["avoidance"]),
            _f(r["ticks_per_s"], "%.0f"), r["complete"], r["runs"], r["collisions"],
            r["crop_damage"]))
    return "\n".join(L) + "\n"


def plot(table, meta, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    ns = [r["robots"] for r in table]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.2))
    ms = [r["makespan_s"] for r in table]
    a1.plot(ns, [r["interference_free_s"] for r in table], marker="s", ms=9, ls="--",
            color="#98df8a", label="interference-free bound")
    a1.plot(ns, ms, marker="o", color="#1f77b4", label="makespan")
    if table[0]["robots"] == 1 and ms[0]:
        a1.plot(ns, [ms[0] / n for n in ns], ls=":", color="grey", label="one robot / N")
    a1.set_xscale("log", base=2)
    a1.set_yscale("log")
    a1.set_xticks(ns, [str(n) for n in ns])
    fmt = matplotlib.ticker.FuncFormatter(lambda v, _: "%g" % v)
    a1.yaxis.set_major_formatter(fmt)
    a1.yaxis.set_minor_formatter(fmt)
    a1.tick_params(axis="y", which="minor", labelsize=7)
    a1.set_xlabel("robots")
    a1.set_ylabel("seconds of sim time")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3, which="both")
    a2.bar([str(n) for n in ns], [r["avoidance"] or 0 for r in table], color="#ff7f0e")
    a2.set_xlabel("robots")
    a2.set_ylabel("avoidance decisions per run")
    a2.grid(alpha=0.3, axis="y")
    fig.suptitle("%s (%s), %d targets, %s split, seeds %s" % (
        meta["scenario"], meta["field"], meta["targets"], meta["assignment"],
        _span(meta["seeds"])), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
