"""What a person sees: the progress line and the summary table."""
import sys
import time


_last = [0.0]


def progress(run):
    """One status line, rewritten in place on a terminal; in a log, a line
    every 10 s of wall time."""
    m = run.metrics
    home = int((m.home_ms >= 0).sum())
    line = "sim %7.1f s   robots home %d/%d   sprayed %d/%d   collisions %d " % (
        run.tick * run.tick_s, home, len(run.ids), int(m.sprayed.sum()), len(run.targets),
        m.collisions)
    if sys.stderr.isatty():
        sys.stderr.write("\r" + line)
    else:
        now = time.monotonic()
        if now - _last[0] < 10.0:
            return
        _last[0] = now
        sys.stderr.write(line.rstrip() + "\n")
    sys.stderr.flush()


def clear_progress():
    if sys.stderr.isatty():
        sys.stderr.write("\r" + " " * 78 + "\r")
        sys.stderr.flush()


def _fmt(v, spec="%.1f"):
    return "-" if v is None else spec % v


def table(s):
    dec = ["1a", "1b", "2", "3", "4"]
    lines = []
    lines.append("%s, method %s, %d robots, seed %d, %s/%s" % (
        s["scenario"], s["method"], s["robots"], s["seed"], s["transport"], s["clock"]))
    head = "%-6s %9s %10s %9s  " % ("robot", "sprayed", "distance", "time") + \
        " ".join("%4s" % d for d in dec) + "  %5s %5s" % ("wait", "other")
    lines.append(head)
    lines.append("-" * len(head))
    for r in s["per_robot"]:
        d = r["decisions"]
        lines.append("%-6s %4d/%-4d %8.1f m %7s s  " % (
            "R%d" % r["id"], r["sprayed"], r["targets"], r["distance_m"],
            _fmt(r["time_s"])) + " ".join("%4d" % d[k] for k in dec)
            + "  %5d %5d" % (d["1_wait"] + d["4_yield"], d["other"])
            + ("  UNRESPONSIVE" if r["unresponsive"] else ""))
    lines.append("-" * len(head))
    fr = s["frames"]
    lines.append("makespan %s s   collisions %d   crop damage %d   sprayed %d/%d   "
                 "frames %d sent, %d delivered, %d lost   wall %.1f s" % (
                     _fmt(s["makespan_s"]), s["collisions"], s["crop_damage"],
                     s["targets_sprayed"], s["targets_total"], fr["sent"], fr["delivered"],
                     fr["lost"], s["wall_s"]))
    from sim.faults.checker import one_line
    lines.append(one_line(s["verdict"]))
    if s["unresponsive"]:
        left = ", ".join("#%d (R%d) at (%.2f, %.2f)" % (u["target"], u["owner"], u["x"], u["y"])
                         for u in s["unsprayed"])
        lines.append("unresponsive robots: %s; targets left unsprayed: %s" % (
            ", ".join("R%d" % i for i in s["unresponsive"]), left or "none"))
    elif s["timed_out"]:
        lines.append("the run hit max_time before every robot was home")
    return "\n".join(lines)
