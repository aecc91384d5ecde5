"""The `ridgelink` command."""
import argparse
import faulthandler
import math
import os
import signal
import sys

DEMO_OUT = "ridgelink-demo"


def _parser():
    p = argparse.ArgumentParser(
        prog="ridgelink",
        description="Distributed firmware emulation for fleets of row-crop spraying robots "
                    "(collision avoidance of Xu et al. 2024).")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    d = sub.add_parser("demo", help="the paper scenario: 4 robot processes over Zenoh, lockstep")
    d.add_argument("--out", default=DEMO_OUT, help="output folder (default %(default)s)")
    d.add_argument("--transport", choices=("zenoh", "inproc"), default="zenoh")
    d.add_argument("--no-record", action="store_true", help="no run.mcap")

    r = sub.add_parser("run", help="one run of a scenario")
    r.add_argument("scenario", help="scenario TOML file, or a built-in name: paper, rotated, headon, large")
    r.add_argument("--method", default="itinerary",
                   help="itinerary (the paper's), adaptive (the paper's + cost-aware type-1 choices), none (no avoidance), single (one robot), "
                        "rvo, orca (velocity-obstacle baselines)")
    r.add_argument("--robots", type=int, help="number of robots (overrides the file)")
    r.add_argument("--targets", type=int, help="number of random targets (overrides the file)")
    r.add_argument("--seed", type=int, help="target seed (overrides the file)")
    r.add_argument("--assignment", choices=("random", "balanced"),
                   help="how the targets are split among the robots: random (the paper's) or "
                        "balanced (contiguous rows, the longest route as short as can be)")
    r.add_argument("--radio-loss", type=float, metavar="P",
                   help="probability a frame is lost per receiver (overrides [radio] loss)")
    r.add_argument("--radio-delay", type=float, metavar="S",
                   help="radio delay in seconds (overrides [radio] delay)")
    r.add_argument("--radio-range", type=float, metavar="M",
                   help="radio range in metres, 0 = unlimited (overrides [radio] range)")
    r.add_argument("--fault", action="append", default=[], metavar="SPEC",
                   help='a fault, e.g. "partition at=60 duration=30 groups=0,1/2,3" '
                        '(repeatable; the keys of a [[faults]] table)')
    r.add_argument("--max-time", type=float, metavar="S",
                   help="seconds of sim time before the run is stopped (overrides [timing] max_time)")
    r.add_argument("--transport", choices=("zenoh", "inproc"), default="zenoh")
    r.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--listen", help="router endpoint (default tcp/127.0.0.1:<free port>)")
    r.add_argument("--external", action="store_true",
                   help="do not start robot processes; wait for robots started elsewhere")
    r.add_argument("--run-id", help="run id the robots join with (default: random)")
    r.add_argument("--zenoh-config", metavar="FILE",
                   help="json5 config of the sim's router (e.g. deploy/router.json5)")
    r.add_argument("--tick-timeout", type=float, default=5.0,
                   help="seconds a robot may take to answer one lockstep tick")
    r.add_argument("--ready-timeout", type=float, default=30.0,
                   help="seconds to wait for all robots to come up")
    r.add_argument("--quiet", action="store_true", help="no progress line, no table")
    r.add_argument("--no-record", action="store_true",
                   help="no run.mcap (the Foxglove recording of the run)")
    r.add_argument("--micropython", metavar="IDS",
                   help="run these robots (e.g. 1,3, or all) as the unix-port MicroPython "
                        "behind a serial link on a pseudo-terminal, as a board would run")
    _image_args(r)

    w = sub.add_parser("sweep", help="many in-process runs: targets x seeds x methods, "
                                      "runs.csv + report.md (the paper's Tables 2-3)")
    w.add_argument("--targets", help="target counts (default 15,25,35,45; with several "
                                      "--robots: one count, default the scenario's)")
    w.add_argument("--seeds", type=int, default=10, help="seeds per target count (default 10)")
    w.add_argument("--seed-base", type=int, default=1, help="first seed (seeds S..S+N-1)")
    w.add_argument("--methods", help="comma-separated methods (default: all)")
    w.add_argument("--robots", help="number of robots (overrides the scenario); several, "
                                     "e.g. 1,2,4,8,16: a scaling study (scaling.md, .png)")
    w.add_argument("--assignment", choices=("random", "balanced"),
                   help="how the targets are split among the robots: random (the paper's) or "
                        "balanced (contiguous rows, the longest route as short as can be)")
    w.add_argument("--scenario", default=None, help="scenario file or name (default: paper)")
    w.add_argument("--jobs", type=int, help="worker processes (default: all cores)")
    w.add_argument("--max-time", type=float, metavar="S",
                   help="seconds of sim time before a run is stopped (overrides [timing] max_time)")
    w.add_argument("--out", default="sweep", help="output folder (default %(default)s)")

    c = sub.add_parser("chaos", help="many runs under seeded fault schedules, judged by the "
                                      "checker: chaos.csv + report.md")
    c.add_argument("--runs", type=int, default=20, help="number of runs (default %(default)s)")
    c.add_argument("--seed", type=int, default=1, help="seed: run r uses scenario seed S + r")
    c.add_argument("--scenario", default=None, help="scenario file or name (default: paper)")
    c.add_argument("--robots", type=int, help="number of robots (overrides the scenario)")
    c.add_argument("--targets", type=int, help="number of random targets (overrides the scenario)")
    c.add_argument("--faults", help="comma-separated fault kinds to draw from (default: all "
                                    "this machine can inject)")
    c.add_argument("--intensity", choices=("low", "medium", "high", "extreme"), default="medium",
                   help="high: inside the safety envelope (README); extreme: beyond it")
    c.add_argument("--method", default="itinerary", help="method of every run")
    c.add_argument("--max-time", type=float, metavar="S",
                   help="seconds of sim time before a run is stopped (overrides [timing] max_time)")
    c.add_argument("--jobs", type=int, help="worker processes (default: all cores)")
    c.add_argument("--out", default="chaos", help="output folder (default %(default)s)")

    y = sub.add_parser("replay", help="a finished run as one self-contained HTML page "
                                       "(time slider, trails, decisions), or an animated GIF")
    y.add_argument("run_dir", metavar="RUN_DIR", help="the run's output folder")
    y.add_argument("--out", help="HTML file to write (default RUN_DIR/replay.html)")
    y.add_argument("--gif", metavar="FILE", help="also write an animated GIF of the run")
    y.add_argument("--fps", type=int, default=10, help="GIF frames per second (default 10)")
    y.add_argument("--gif-seconds", type=float, default=20.0, metavar="S",
                   help="length of the GIF in seconds (default 20)")
    y.add_argument("--open", action="store_true", help="open the page in a web browser")

    v = sub.add_parser("waits", help="where the robots of finished runs lost time waiting: "
                                      "each wait and what the robot waited for did, as a "
                                      "table over the runs")
    v.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="finished run folders")
    v.add_argument("--min", type=float, default=2.0, metavar="S",
                   help="shortest wait counted, seconds (default %(default)s)")
    v.add_argument("--list", action="store_true", help="also every wait, one line each")

    n = sub.add_parser("bench", help="firmware tick time (CPython, MicroPython), lockstep "
                                      "ticks/s (zenoh vs inproc), realtime fleet deadlines "
                                      "and latency; a table and bench.json")
    n.add_argument("--quick", action="store_true",
                   help="a short bench (~30 s) instead of the full one (~2 min)")
    n.add_argument("--out", default="bench", help="output folder (default %(default)s)")

    b = sub.add_parser("robot", help="one robot process (what the launcher starts)")
    b.add_argument("--id", type=int, required=True)
    b.add_argument("--run", required=True, help="run id printed by the sim")
    b.add_argument("--connect", required=True, help="router endpoint, e.g. tcp/HOST:7447")
    b.add_argument("--timeout", type=float, default=10.0,
                   help="seconds to reach the router and get the configuration, and how "
                        "long the sim may be gone before the robot gives up")
    b.add_argument("--nvs", metavar="FILE",
                   help="file behind the firmware's non-volatile store (kept across a restart)")
    hw = b.add_mutually_exclusive_group()
    hw.add_argument("--serial", metavar="DEVICE",
                    help="bridge a MicroPython board on this serial device into the run "
                         "(hardware in the loop) instead of running the firmware here")
    hw.add_argument("--micropython", action="store_true",
                    help="run the firmware on the unix-port MicroPython behind a serial "
                         "link on a pseudo-terminal (what run --micropython starts)")
    b.add_argument("--baud", type=int, default=115200, help="with --serial (default %(default)s)")
    _image_args(b)
    return p


def _image_args(p):
    p.add_argument("--board-heap", metavar="SIZE",
                   help="with --micropython: the MicroPython heap, e.g. 192K (default 512K, "
                        "with --mpy 256K)")
    p.add_argument("--mpy", action="store_true",
                   help="with --micropython: run the firmware from .mpy files compiled with "
                        "mpy-cross, as deploy/board/install.py puts it on a board")


def _image(a, with_micropython):
    """The board_image.Image of --board-heap and --mpy (None without them)."""
    from gateway.board_image import Image, ImageError
    if a.board_heap is None and not a.mpy:
        return None
    if not with_micropython:
        raise ImageError("--board-heap and --mpy go with --micropython")
    return Image(a.board_heap, a.mpy)


def _fail(msg):
    # one line, whatever the underlying library printed
    sys.stderr.write("ridgelink: error: %s\n" % " ".join(str(msg).split()))
    return 2


def _robot(a):
    from gateway.board_image import ImageError
    from gateway.robot_process import RobotError, main
    try:
        board = None
        if a.serial:
            board = ("serial", a.serial, a.baud)
        elif a.micropython:
            board = ("micropython", _image(a, True))
        else:
            _image(a, False)
        return main(a.id, a.run, a.connect, a.timeout, nvs_path=a.nvs, board=board)
    except (RobotError, ImageError) as e:
        return _fail(e)


def _radio(sc, a):
    from sim.scenario import ScenarioError
    for name, lo, hi in (("loss", 0.0, 1.0), ("delay", 0.0, None), ("range", 0.0, None)):
        v = getattr(a, "radio_" + name, None)
        if v is None:
            continue
        if not (v >= lo and (hi is None or v <= hi)):
            raise ScenarioError("--radio-%s = %r: must be %s" % (
                name, v, ">= %g" % lo if hi is None else "within [%g, %g]" % (lo, hi)))
        setattr(sc.radio, name, v)


def max_time(sc, v):
    """--max-time S onto a scenario."""
    from sim.scenario import ScenarioError
    if v is None:
        return
    if not (math.isfinite(v) and v > 0):
        raise ScenarioError("--max-time = %r: must be a number > 0 (seconds of sim time)" % v)
    sc.timing.max_time = v


def _run(a, scenario_path, method, robots, targets, seed, out, transport, clock="lockstep",
         listen=None, external=False, tick_timeout=5.0, ready_timeout=30.0, quiet=False,
         run_id=None, zenoh_config=None, micropython=None):
    from sim.faults.checker import one_line, passed
    from sim.faults.schedule import needs_processes
    from sim.studies import report
    from sim.running.configs import METHODS
    from sim.running.launcher import run
    from sim.running.outputs import OutputError, prepare
    from sim.scenario import ScenarioError, load
    from sim.running.transport import RunError
    from sim.replay.views import ReplayError, views
    from gateway.board_image import ImageError
    if method not in METHODS:
        return _fail("unknown method %r (choose from %s)" % (method, ", ".join(METHODS)))
    try:
        sc = load(scenario_path, robots=robots, targets=targets, seed=seed,
                  assignment=getattr(a, "assignment", None))
        _radio(sc, a)
        max_time(sc, getattr(a, "max_time", None))
        sc.add_faults(getattr(a, "fault", []))
        zenoh_kinds = needs_processes(sc.faults)
        if zenoh_kinds and transport != "zenoh":
            raise ScenarioError("fault %s needs robot processes: use --transport zenoh"
                                % ", ".join(zenoh_kinds))
        image = _image(a, bool(micropython)) if hasattr(a, "mpy") else None
        prepare(out)
        summary = run(sc, method, out, transport=transport, clock=clock, listen=listen,
                      external=external, tick_timeout_s=tick_timeout,
                      ready_timeout_s=ready_timeout, run_id=run_id,
                      zenoh_config=zenoh_config, micropython=_ids(micropython),
                      image=image, progress=None if quiet else report.progress,
                      record=not getattr(a, "no_record", False))
        made = views(out)
    except (ScenarioError, RunError, OutputError, ImageError, ReplayError) as e:
        return _fail(e)
    except KeyboardInterrupt:
        sys.stderr.write("\nridgelink: interrupted; robot processes stopped\n")
        return 130
    v = summary["verdict"]
    if not quiet:
        report.clear_progress()
        print(report.table(summary))
        print("outputs in %s" % os.path.abspath(out))
        print("replay: %s" % os.path.abspath(made["replay"]))
    else:
        print(one_line(v))
    return 0 if passed(v) else 1


def _ids(text):
    # --micropython IDS: "all", or comma-separated robot ids
    from sim.scenario import ScenarioError
    if not text:
        return ()
    if text.strip() == "all":
        return "all"
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise ScenarioError("--micropython %r: give robot ids like 1,3, or all" % text)


def _sweep(a):
    from sim.studies.sweep import sweep
    try:
        targets = tuple(int(v) for v in (a.targets or "15,25,35,45").split(",") if v.strip())
    except ValueError:
        return _fail("--targets %r: give comma-separated integers" % a.targets)
    methods = tuple(m.strip() for m in a.methods.split(",")) if a.methods else None
    try:
        robots = [int(v) for v in a.robots.split(",")] if a.robots else [None]
    except ValueError:
        return _fail("--robots %r: give an integer, or comma-separated ones" % a.robots)
    if any(n is not None and n < 1 for n in robots):
        return _fail("--robots must be >= 1, got %s" % a.robots)
    if len(robots) > 1:
        return _scaling(a, robots, methods)
    return _study(a, lambda: sweep(
        a.scenario, targets=targets, seeds=a.seeds, seed_base=a.seed_base, methods=methods,
        robots=robots[0], out_dir=a.out, jobs=a.jobs, max_time=a.max_time,
        assignment=a.assignment), "runs.csv and report.md")


def _study(a, run, wrote):
    """A sweep or scaling study: errors in one line, Ctrl-C ends it."""
    try:
        if a.max_time is not None and not (math.isfinite(a.max_time) and a.max_time > 0):
            return _fail("--max-time = %r: must be a number > 0 (seconds of sim time)" % a.max_time)
        run()
    except ValueError as e:
        return _fail(e)
    except KeyboardInterrupt:
        sys.stderr.write("\nridgelink: interrupted\n")
        return 130
    print("%s in %s" % (wrote, os.path.abspath(a.out)))
    return 0


def _scaling(a, robots, methods):
    from sim.studies.scaling import scaling
    if methods and len(methods) != 1:
        return _fail("--methods: a scaling study (several --robots) runs one method")
    method = methods[0] if methods else "itinerary"
    try:
        targets = [int(v) for v in a.targets.split(",")] if a.targets else [None]
    except ValueError:
        return _fail("--targets %r: give an integer" % a.targets)
    if len(targets) != 1:
        return _fail("--targets: a scaling study (several --robots) takes one target count")
    return _study(a, lambda: scaling(
        a.scenario, robots, targets=targets[0], seeds=a.seeds, seed_base=a.seed_base,
        method=method, assignment=a.assignment, out_dir=a.out, jobs=a.jobs,
        max_time=a.max_time), "runs.csv, scaling.md and scaling.png")


def _chaos(a):
    from sim.running.configs import METHODS
    from sim.scenario import ScenarioError
    from sim.studies.chaos import ChaosError, chaos
    if a.method not in METHODS:
        return _fail("unknown method %r (choose from %s)" % (a.method, ", ".join(METHODS)))
    for name in ("robots", "targets"):
        v = getattr(a, name)
        if v is not None and v < (1 if name == "robots" else 0):
            return _fail("--%s must be >= %d, got %d" % (name, 1 if name == "robots" else 0, v))
    if a.max_time is not None and not (math.isfinite(a.max_time) and a.max_time > 0):
        return _fail("--max-time = %r: must be a number > 0 (seconds of sim time)" % a.max_time)
    kinds = [k.strip() for k in a.faults.split(",") if k.strip()] if a.faults else None
    try:
        rows = chaos(a.runs, a.seed, scenario=a.scenario, robots=a.robots, targets=a.targets,
                     kinds=kinds, intensity=a.intensity, jobs=a.jobs, out_dir=a.out,
                     max_time=a.max_time, method=a.method)
    except (ChaosError, ScenarioError) as e:
        return _fail(e)
    except KeyboardInterrupt:
        sys.stderr.write("\nridgelink: interrupted\n")
        return 130
    bad = [r for r in rows if not r["passed"]]
    for r in bad:
        what = "unsafe" if not r["safe"] else "not live" if not r["live"] else "instrument fault"
        print("run %d FAILED (%s, %s): %s" % (r["run"], what, r["violations"], r["folder"]))
        if r.get("replay"):
            print("  replay page: %s" % os.path.abspath(r["replay"]))
        print("  repeat: %s" % r["command"])
    print("%d runs: %d unsafe, %d not live; chaos.csv and report.md in %s" % (
        len(rows), sum(1 for r in rows if not r["safe"]), sum(1 for r in rows if not r["live"]),
        os.path.abspath(a.out)))
    return 1 if bad else 0


def _bench(a):
    from sim.studies.bench import BenchError, bench, table
    from sim.scenario import ScenarioError
    from sim.running.transport import RunError
    try:
        res = bench(quick=a.quick, out=a.out)
    except (BenchError, ScenarioError, RunError) as e:
        return _fail(e)
    except OSError as e:
        return _fail("bench: %s" % (e.strerror or e))
    except KeyboardInterrupt:
        sys.stderr.write("\nridgelink: interrupted; what it started is stopped, "
                         "bench.json has the sections done\n")
        return 130
    print(table(res))
    print("results in %s" % os.path.abspath(os.path.join(a.out, "bench.json")))
    return 0


def _replay(a):
    from sim.replay.views import ReplayError, replay
    try:
        for p in replay(a.run_dir, out=a.out, gif=a.gif, fps=a.fps, gif_s=a.gif_seconds,
                        open_page=a.open):
            print("wrote %s" % os.path.abspath(p))
    except ReplayError as e:
        return _fail(e)
    except KeyboardInterrupt:
        sys.stderr.write("\nridgelink: interrupted\n")
        return 130
    return 0


def _waits(a):
    from sim.replay.data import ReplayError
    from sim.replay.waits import table, waits
    if not a.min >= 0:
        return _fail("--min must be >= 0, got %s" % a.min)
    got = []
    try:
        for d in a.run_dirs:
            ws = waits(d, a.min)
            got.extend(ws)
            for w in ws if a.list else ():
                print("%s: robot %d%s waited %.1f s at %.1f s (%s) for %s" % (
                    d, w["robot"], " (last)" if w["last"] else "", w["duration_s"], w["t_s"],
                    w["decision"], "nobody" if w["peer"] is None else "robot %d, which %s, %s (%s)" % (
                        w["peer"], w["doing"], w["where"], w["state"])))
    except ReplayError as e:
        return _fail(e)
    print(table(got, len(a.run_dirs), a.min))
    return 0


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    # `kill -USR1 PID` prints where every thread of a stuck ridgelink is
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    p = _parser()
    a = p.parse_args(argv)
    if a.command == "robot":
        return _robot(a)
    # Ctrl-C and SIGTERM stop the run and its robot processes, also when the
    # shell that started us made us ignore SIGINT (a background job)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    if a.command == "sweep":
        return _sweep(a)
    if a.command == "bench":
        return _bench(a)
    if a.command == "replay":
        return _replay(a)
    if a.command == "waits":
        return _waits(a)
    if a.command == "chaos":
        return _chaos(a)
    if a.command == "demo":
        return _run(a, None, "itinerary", None, None, None, a.out, a.transport)
    if a.command == "run":
        for name in ("robots", "targets"):
            v = getattr(a, name)
            if v is not None and v < (1 if name == "robots" else 0):
                return _fail("--%s must be >= %d, got %d" % (name, 1 if name == "robots" else 0, v))
        return _run(a, a.scenario, a.method, a.robots, a.targets, a.seed, a.out, a.transport,
                    a.clock, a.listen, a.external, a.tick_timeout, a.ready_timeout, a.quiet,
                    a.run_id, a.zenoh_config, a.micropython)
    p.print_help()
    return 0


if __name__ == "__main__":
    sys.exit(main())
