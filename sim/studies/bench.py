"""`ridgelink bench`: how fast the firmware and the emulation run.

Three sections, each with ratios against a baseline measured in the same run
(machines differ; ratios travel better than absolute times):

- firmware tick: one robot's inputs (NMEA, peers' itinerary frames) are
  recorded in an in-process run of the paper field with 4 and 16 robots (3
  and 15 peers), then replayed through a fresh firmware by sim/studies/tickbench.py,
  the same script under CPython and under MicroPython (unix port): µs per
  `Firmware.tick`, fastest of a few repeats; bytes per itinerary frame.
- lockstep: ticks per second of whole runs, robot processes over Zenoh vs
  in-process, 4 and 16 robots.
- realtime: a fleet of robot processes at 10 Hz on the wall clock: missed
  deadlines, the sim's own late ticks and the itinerary latency (see
  sim/running/engine.py and sim/running/transport.py for the definitions).

Every run uses the paper field with the paper's load per robot: 35 targets
per 4 robots (35 * robots / 4, random, seed 1).
"""
import datetime
import json
import os
import platform
import shutil
import subprocess
import sys
import time

import firmware
from sim.running.configs import robot_configs
from sim.studies import fuel
from sim.running.engine import DECISIONS, Run
from sim.running.launcher import run as launch
from sim.scenario import load
from sim.running.transport import InprocTransport

SCENARIO = "paper"
PEERS = (3, 15)
SUBJECT = 0                     # the robot whose ticks are timed
MODES = {
    "full": {"tick_ticks": 3000, "tick_repeats": 3, "fuel_parts": True, "lockstep_robots": (4, 16),
             "lockstep_ticks": 1000, "realtime_robots": (4, 16, 32), "realtime_s": 20.0},
    "quick": {"tick_ticks": 1000, "tick_repeats": 2, "fuel_parts": False, "lockstep_robots": (4, 8),
              "lockstep_ticks": 300, "realtime_robots": (4, 8), "realtime_s": 5.0},
}
TICKBENCH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "tickbench.py")


class BenchError(Exception):
    """One-line, user-facing reason the bench cannot go on."""


def targets_for(robots):
    return 35 * robots // 4


def micropython_binary():
    """The unix-port `micropython`: next to this Python (a venv), else on PATH."""
    here = os.path.join(os.path.dirname(sys.executable), "micropython")
    return here if os.path.exists(here) else shutil.which("micropython")


def _root():
    # the folder that holds the firmware package (MICROPYPATH / PYTHONPATH)
    return os.path.dirname(os.path.dirname(os.path.abspath(firmware.__file__)))


def _scenario(robots, ticks=None, seconds=None):
    """The bench's scenario, stopped after `ticks` ticks or `seconds` of sim time."""
    sc = load(SCENARIO, robots=robots, targets=targets_for(robots))
    sc.timing.max_time = seconds if ticks is None else ticks * sc.timing.tick
    return sc


def _ratio(a, b):
    if a is None or b is None or not b > 0:
        return None
    return round(a / b, 3)


def _say(msg):
    sys.stderr.write("bench: %s\n" % msg)
    sys.stderr.flush()


# -- firmware tick ---------------------------------------------------------------

def record(robots, ticks, folder):
    """Record robot SUBJECT's inputs and commands in an in-process run into
    folder (config.txt, ticks.txt, inputs.bin, read by tickbench.py)."""
    os.makedirs(folder, exist_ok=True)
    sc = _scenario(robots, ticks=ticks)
    configs = robot_configs(sc, "itinerary")
    tr = InprocTransport(configs)
    runner = tr.runners[SUBJECT]
    step = runner.step
    rows, blob, sizes = [], bytearray(), []
    moving = [0]

    def recording_step(tick, sim_ms, nmea, rx):
        cmd, tx = step(tick, sim_ms, nmea, rx)
        rows.append(" ".join(str(v) for v in [sim_ms, cmd[1], cmd[2], cmd[3], len(nmea)]
                             + [len(f) for f in rx]))
        blob.extend(nmea)
        for f in rx:
            blob.extend(f)
        sizes.extend(len(f) for f in list(rx) + list(tx))
        moving[0] += cmd[1] != 0 or cmd[2] != 0
        return cmd, tx

    runner.step = recording_step
    Run(sc, configs, tr, folder, "itinerary", picture=False).run()
    c = configs[SUBJECT]
    cfg = ["robot %d" % c["robot"], "priority %d" % c["priority"],
           "a1 %d %d" % tuple(c["a1"]), "b1 %d %d" % tuple(c["b1"]),
           "origin %r %r" % tuple(c["origin"]), "garage %d %d" % tuple(c["garage"]),
           "targets " + " ".join("%d %d" % tuple(p) for p in c["targets"]),
           "avoid 1"]
    cfg += ["%s %d" % (k, c[k]) for k in ("spacing", "rows", "headland", "speed", "radius",
                                           "safe_distance", "spray_ms", "tick_ms",
                                           "peer_timeout_ms")]
    with open(os.path.join(folder, "config.txt"), "w") as f:
        f.write("\n".join(cfg) + "\n")
    with open(os.path.join(folder, "ticks.txt"), "w") as f:
        f.write("\n".join(rows) + "\n")
    with open(os.path.join(folder, "inputs.bin"), "wb") as f:
        f.write(blob)
    counters = runner.fw.counters
    return {"robots": robots, "peers": robots - 1, "targets": targets_for(robots),
            "subject_targets": len(c["targets"]), "ticks": len(rows),
            "moving_ticks": moving[0],
            "decisions": {DECISIONS[k]: getattr(counters, k) for k in DECISIONS
                          if getattr(counters, k, 0)},
            "frame_bytes": {"min": min(sizes), "max": max(sizes),
                            "mean": round(sum(sizes) / len(sizes), 2), "frames": len(sizes)}
            if sizes else None}


def _tickbench(cmd, env, folder, repeats):
    try:
        r = subprocess.run(cmd + [TICKBENCH, folder, str(repeats)], env=env,
                           capture_output=True, text=True, timeout=900)
    except (OSError, subprocess.TimeoutExpired) as e:
        return {"error": "%s: %s" % (os.path.basename(cmd[0]), e)}
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("tickbench ")]
    if r.returncode != 0 or not lines:
        why = (r.stderr.strip() or r.stdout.strip() or "no output").splitlines()[-1]
        return {"error": "%s exited %d: %s" % (os.path.basename(cmd[0]), r.returncode, why)}
    d = dict(kv.split("=", 1) for kv in lines[-1].split()[1:])
    out = {"implementation": d["impl"], "version": d.get("version"),
           "ticks": int(d["ticks"]), "repeats": int(d["repeats"])}
    for k in ("mean", "p50", "p99", "max"):
        out[k + "_us"] = round(int(d[k + "_ns"]) / 1000.0, 2)
    for k in ("mismatches", "peers", "frames_rx", "replans"):
        out[k] = int(d[k])
    return out


def interpreters():
    """(name, command, env) of CPython and MicroPython (command None: missing)."""
    root = _root()
    py_env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [root] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    mp = micropython_binary()
    return [("cpython", [sys.executable], py_env),
            ("micropython", [mp, "-X", "heapsize=64M"] if mp else None,
             dict(os.environ, MICROPYPATH=root))]


def firmware_tick(cfg, out):
    cases = []
    for peers in PEERS:
        _say("firmware tick, %d peers: recording %d ticks" % (peers, cfg["tick_ticks"]))
        folder = os.path.join(out, "runs", "tick-%dpeers" % peers)
        case = record(peers + 1, cfg["tick_ticks"], folder)
        for name, cmd, env in interpreters():
            if cmd is None:
                case[name] = {"error": "MicroPython is not installed (no micropython next "
                                       "to %s nor on PATH)" % sys.executable}
                continue
            _say("firmware tick, %d peers: %s" % (peers, name))
            case[name] = _tickbench(cmd, env, folder, cfg["tick_repeats"])
        _say("firmware tick, %d peers: fuel on the 32-bit WASI MicroPython" % peers)
        try:
            case["fuel"] = fuel.fuel(folder, parts=cfg["fuel_parts"])
        except (fuel.FuelError, ImportError) as e:
            case["fuel"] = {"error": str(e)}
        if "error" in case["cpython"]:
            raise BenchError("firmware tick under CPython: %s" % case["cpython"]["error"])
        cases.append(case)
    def mean(c, name):
        return c[name].get("mean_us")

    lo, hi = cases[0], cases[-1]
    sizes = [c["frame_bytes"] for c in cases if c["frame_bytes"]]
    return {
        "scenario": SCENARIO, "subject": SUBJECT, "cases": cases,
        "frame_bytes": {"min": min(s["min"] for s in sizes), "max": max(s["max"] for s in sizes),
                        "mean": round(sum(s["mean"] * s["frames"] for s in sizes)
                                      / sum(s["frames"] for s in sizes), 2),
                        "frames": sum(s["frames"] for s in sizes)} if sizes else None,
        "ratios": {
            "micropython_over_cpython": {str(c["peers"]): _ratio(mean(c, "micropython"),
                                                                 mean(c, "cpython"))
                                         for c in cases},
            "%d_over_%d_peers" % (hi["peers"], lo["peers"]): {
                name: _ratio(mean(hi, name), mean(lo, name)) for name in ("cpython", "micropython")},
        },
    }


# -- lockstep and realtime runs -------------------------------------------------------

def lockstep(robots, transport, ticks, folder):
    sc = _scenario(robots, ticks=ticks)
    s = launch(sc, "itinerary", folder, transport=transport, picture=False,
               ready_timeout_s=120.0)
    n = int(round(s["sim_time_s"] / sc.timing.tick))
    return {"robots": robots, "transport": transport, "ticks": n, "wall_s": s["wall_s"],
            "ticks_per_s": round(n / s["wall_s"], 1) if s["wall_s"] > 0 else None,
            "unresponsive": s["unresponsive"]}


def lockstep_section(cfg, out):
    cases = {}
    for robots in cfg["lockstep_robots"]:
        for transport in ("inproc", "zenoh"):
            _say("lockstep, %d robots, %s: %d ticks" % (robots, transport, cfg["lockstep_ticks"]))
            cases[(robots, transport)] = lockstep(
                robots, transport, cfg["lockstep_ticks"],
                os.path.join(out, "runs", "lockstep-%d-%s" % (robots, transport)))
    def tps(n, t):
        return cases[(n, t)]["ticks_per_s"]

    ns = cfg["lockstep_robots"]
    ratios = {"zenoh_over_inproc": {str(n): _ratio(tps(n, "zenoh"), tps(n, "inproc"))
                                    for n in ns}}
    for n in ns[1:]:
        ratios["%d_over_%d_robots" % (n, ns[0])] = {
            t: _ratio(tps(n, t), tps(ns[0], t)) for t in ("inproc", "zenoh")}
    return {"scenario": SCENARIO, "ticks": cfg["lockstep_ticks"],
            "cases": list(cases.values()), "ratios": ratios}


def realtime(robots, seconds, folder):
    sc = _scenario(robots, seconds=seconds)
    s = launch(sc, "itinerary", folder, transport="zenoh", clock="realtime", picture=False,
               ready_timeout_s=120.0)
    out = {"robots": robots, "seconds": seconds, "unresponsive": s["unresponsive"]}
    out.update(s["realtime"])
    return out


def realtime_section(cfg, out):
    cases = []
    for robots in cfg["realtime_robots"]:
        _say("realtime, %d robot processes: %g s" % (robots, cfg["realtime_s"]))
        cases.append(realtime(robots, cfg["realtime_s"],
                              os.path.join(out, "runs", "realtime-%d" % robots)))
    base = cases[0]
    ratios = {}
    for c in cases[1:]:
        r = {"miss_rate": _ratio(c["miss_rate"], base["miss_rate"])}
        for name in ("latency_ms", "uplink_ms", "arrival_ms"):
            for p in ("p50", "p99"):
                r["%s_%s" % (name[:-3], p)] = _ratio(c[name][p], base[name][p])
        ratios["%d_over_%d_robots" % (c["robots"], base["robots"])] = r
    return {"scenario": SCENARIO, "seconds": cfg["realtime_s"], "hz": 10, "cases": cases,
            "ratios": ratios}


# -- the whole bench --------------------------------------------------------------

def machine():
    from importlib.metadata import PackageNotFoundError, version
    try:
        zv = version("eclipse-zenoh")
    except PackageNotFoundError:
        zv = None
    return {"cpus": os.cpu_count(), "python": platform.python_version(),
            "implementation": platform.python_implementation(),
            "platform": platform.platform(), "machine": platform.machine(),
            "micropython": micropython_binary(), "zenoh": zv}


def bench(quick=False, out="bench"):
    """Run every section; write out/bench.json (after each section, so a
    failure keeps what was measured; "complete" tells); return the results."""
    mode = "quick" if quick else "full"
    cfg = MODES[mode]
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as e:
        raise BenchError("bench --out %s: %s" % (out, e.strerror or e))
    t0 = time.monotonic()
    res = {"mode": mode, "date": datetime.datetime.now(datetime.timezone.utc)
           .isoformat(timespec="seconds"), "complete": False, "machine": machine(),
           "settings": {k: list(v) if isinstance(v, tuple) else v for k, v in cfg.items()}}
    _write(out, res)
    res["firmware_tick"] = firmware_tick(cfg, out)
    # the contract's keys (DESIGN.md): per peer count, from the cases
    fu = {str(c["peers"]): c["fuel"] for c in res["firmware_tick"]["cases"]
          if "per_tick" in c.get("fuel", {})}
    res["fuel_per_tick"] = {k: f["per_tick"] for k, f in fu.items()}
    res["firmware_heap_bytes"] = {k: {"after_start": f["heap_start_bytes"],
                                      "added_by_ticks": f["heap_growth_bytes"]}
                                  for k, f in fu.items()}
    _say("board image: .mpy sizes")
    try:
        res["image"] = fuel.image_sizes()
    except Exception as e:          # (mpy-cross missing or failing)
        res["image"] = {"error": str(e)}
    mp = [c["micropython"] for c in res["firmware_tick"]["cases"]
          if "version" in c["micropython"]]
    res["machine"]["micropython"] = mp[0]["version"] if mp else None
    _write(out, res)
    res["lockstep"] = lockstep_section(cfg, out)
    _write(out, res)
    res["realtime"] = realtime_section(cfg, out)
    res["wall_s"] = round(time.monotonic() - t0, 1)
    res["complete"] = True
    _write(out, res)
    return res


def _write(out, res):
    path = os.path.join(out, "bench.json")
    try:
        with open(path, "w") as f:
            json.dump(res, f, indent=1)
            f.write("\n")
    except OSError as e:
        raise BenchError("bench --out %s: %s" % (out, e.strerror or e))


# -- the table ----------------------------------------------------------------------

def _x(v):
    return "-" if v is None else "%.2fx" % v


def _f(v, spec="%.1f"):
    return "-" if v is None else spec % v


def _pp(d, spec="%.2f"):
    return "%s/%s" % (_f(d["p50"], spec), _f(d["p99"], spec)) if d["n"] else "-"


def _us(d):
    if "error" in d:
        return "n/a"
    return "%.1f (%.0f/%.0f)" % (d["mean_us"], d["p50_us"], d["p99_us"])


def table(res):
    m = res["machine"]
    L = ["ridgelink bench (%s), %s: %s CPUs, %s, Python %s, MicroPython %s, wall %.0f s" % (
        res["mode"], res["date"][:10], m["cpus"], m["platform"], m["python"],
        m["micropython"] or "not installed", res["wall_s"])]
    ft = res["firmware_tick"]
    c0 = ft["cases"][0]
    L.append("")
    L.append("firmware tick: %s field, robot %d, %d recorded ticks replayed, fastest of %d; "
             "µs mean (p50/p99)" % (ft["scenario"], ft["subject"], c0["ticks"],
                                    c0["cpython"]["repeats"]))
    head = "%6s %13s %20s %20s %9s" % ("peers", "frame bytes", "CPython", "MicroPython",
                                       "MPy/CPy")
    L += [head, "-" * len(head)]
    r = ft["ratios"]
    for c in ft["cases"]:
        fb = c["frame_bytes"]
        L.append("%6d %13s %20s %20s %9s" % (
            c["peers"], "%d-%d" % (fb["min"], fb["max"]) if fb else "-", _us(c["cpython"]),
            _us(c["micropython"]), _x(r["micropython_over_cpython"][str(c["peers"])])))
    pk = [k for k in r if k.endswith("_peers")][0]
    L.append("%6s %13s %20s %20s" % (pk.replace("_over_", "/").replace("_peers", ""), "",
                                     _x(r[pk]["cpython"]), _x(r[pk]["micropython"])))
    fu = [c for c in ft["cases"] if "per_tick" in c.get("fuel", {})]
    if fu:
        w, n = fu[0]["fuel"]["window"]
        L.append("fuel (WebAssembly instructions) per tick on the 32-bit WASI MicroPython, "
                 "ticks %d-%d: %s; the HAL's copying (not counted) %s; firmware heap after "
                 "start %s bytes, +%s over the window" % (
                     w, w + n - 1,
                     ", ".join("%.2f M (%d peers)" % (c["fuel"]["per_tick"] / 1e6, c["peers"])
                               for c in fu),
                     ", ".join("%.2f M" % (c["fuel"]["hal_per_tick"] / 1e6) for c in fu),
                     "/".join(str(c["fuel"]["heap_start_bytes"]) for c in fu),
                     "/".join(str(c["fuel"]["heap_growth_bytes"]) for c in fu)))
    fp = [c for c in fu if "parts_per_tick" in c["fuel"]]
    if fp:
        L.append("fuel per tick in parts (measured apart): " + "; ".join(
            "%d peers: GNSS %.2f M, radio %.2f M, rest %.2f M" % (
                c["peers"], c["fuel"]["parts_per_tick"]["gnss"] / 1e6,
                c["fuel"]["parts_per_tick"]["radio"] / 1e6,
                c["fuel"]["parts_per_tick"]["rest"] / 1e6) for c in fp))
    for c in ft["cases"]:
        if "error" in c.get("fuel", {}):
            L.append("fuel, %d peers: %s" % (c["peers"], c["fuel"]["error"]))
        elif c.get("fuel", {}).get("mismatches"):
            L.append("fuel, %d peers: the replay differs from the recorded run in %d ticks"
                     % (c["peers"], c["fuel"]["mismatches"]))
    im = res.get("image", {})
    if "bytecode" in im:
        L.append("board image (%d modules): %d bytes of .mpy bytecode; native code: %s" % (
            im["modules"], im["bytecode"], ", ".join(
                "%s %d" % (k[len("native_"):], v) for k, v in im.items()
                if k.startswith("native_"))))
    elif "error" in im:
        L.append("board image: %s" % im["error"])
    fb = ft["frame_bytes"]
    if fb:
        L.append("itinerary frames: %d-%d bytes, mean %.1f, over %d frames" % (
            fb["min"], fb["max"], fb["mean"], fb["frames"]))
    for c in ft["cases"]:
        for name in ("cpython", "micropython"):
            d = c[name]
            if "error" in d:
                L.append("%s, %d peers: %s" % (name, c["peers"], d["error"]))
            elif d["mismatches"]:
                L.append("%s, %d peers: the replay differs from the recorded run in %d ticks"
                         % (name, c["peers"], d["mismatches"]))
    ls = res["lockstep"]
    L.append("")
    L.append("lockstep: %s field, %d ticks per run; ticks per second" % (ls["scenario"],
                                                                        ls["ticks"]))
    head = "%6s %10s %10s %13s" % ("robots", "inproc", "zenoh", "zenoh/inproc")
    L += [head, "-" * len(head)]
    tps = {(c["robots"], c["transport"]): c for c in ls["cases"]}
    ns = sorted({c["robots"] for c in ls["cases"]})
    for n in ns:
        L.append("%6d %10s %10s %13s" % (n, _f(tps[(n, "inproc")]["ticks_per_s"]),
                                         _f(tps[(n, "zenoh")]["ticks_per_s"]),
                                         _x(ls["ratios"]["zenoh_over_inproc"][str(n)])))
    for n in ns[1:]:
        rr = ls["ratios"]["%d_over_%d_robots" % (n, ns[0])]
        L.append("%6s %10s %10s" % ("%d/%d" % (n, ns[0]), _x(rr["inproc"]), _x(rr["zenoh"])))
    for c in ls["cases"]:
        if c["unresponsive"]:
            L.append("lockstep %d robots %s: unresponsive robots %s" % (
                c["robots"], c["transport"], c["unresponsive"]))
    rt = res["realtime"]
    L.append("")
    L.append("realtime: robot processes at %d Hz over Zenoh, %g s per fleet; ms p50/p99"
             % (rt["hz"], rt["seconds"]))
    head = "%6s %18s %10s %16s %14s %14s %14s" % ("robots", "missed deadlines", "sim late",
                                                  "itinerary age", "radio", "uplink",
                                                  "sim lateness")
    L += [head, "-" * len(head)]
    for c in rt["cases"]:
        L.append("%6d %18s %10s %16s %14s %14s %14s" % (
            c["robots"], "%d/%d %.1f%%" % (c["deadline_misses"], c["deadline_checks"],
                                           100.0 * c["miss_rate"]),
            "%d/%d" % (c["late_ticks"], c["ticks"]), _pp(c["latency_ms"], "%.1f"),
            _pp(c["arrival_ms"]), _pp(c["uplink_ms"]), _pp(c["lateness_ms"])))
    for key, rr in rt["ratios"].items():
        L.append("%6s %18s %10s %16s %14s %14s" % (
            key.replace("_over_", "/").replace("_robots", ""), _x(rr["miss_rate"]), "",
            "%s/%s" % (_x(rr["latency_p50"]), _x(rr["latency_p99"])),
            "%s/%s" % (_x(rr["arrival_p50"]), _x(rr["arrival_p99"])),
            "%s/%s" % (_x(rr["uplink_p50"]), _x(rr["uplink_p99"]))))
    for c in rt["cases"]:
        if c["unresponsive"]:
            L.append("realtime %d robots: robots %s left the run" % (c["robots"],
                                                                    c["unresponsive"]))
    return "\n".join(L)
