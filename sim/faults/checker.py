"""The run checker: a verdict from the history, not from the firmware's beliefs.

After a run, ground truth (collisions and crop damage as the sim measured
them from the true positions, sprays, homecomings) and the fault schedule
decide (Jepsen-style):

- `safe`: no collision and no crop damage.
- `live`: every target sprayed and every robot home, or each target left
  and each robot not home explained by a fault. A robot not home is
  explained by a fault that took it out of the work to the end of the run
  (kill, pause, disconnect, GNSS off, stuck or degraded below RTK float).
  A target left is explained:
  - when a robot so taken out stands where it is sprayed from (within the
    clearance the fleet keeps, 2 1/3 radii, plus the way a dead body may
    have coasted after its last frame, which the others cannot see: its
    speed over the motor watchdog's time and two ticks);
  - when its owner is out of the work but still talks (GNSS off, stuck or
    degraded): the others hear it, so nobody takes it over;
  - when its owner fell silent (killed, given up, paused, cut off) and the
    takeover (firmware/takeover.py) could not cover it: takeover off, the
    run over before it was due, no majority of talking robots left when
    it was, a talking taker itself out of the work, limited radio range
    (a silent robot may be taken to have driven away), max_time reached
    while the others still worked, or a robot that may have taken the
    target over falling silent later with no takeover possible for it.
  A dead robot's target left for any other reason is a takeover failure.
- `violations`: what went wrong and when: collision, crop_damage, stalled,
  timed_out, unsprayed (unexplained), not_home (unexplained), and broken
  invariants: a corrupted frame some firmware did not reject
  (`corrupt_accepted`), a fault whose start (end) time the run reached but
  which never started (ended) (`fault_not_started` / `fault_not_ended`).
"""

import numpy as np

from firmware.itinerary import DONE

# faults that take a robot out of the work while they last
DISABLING = ("kill", "pause", "disconnect", "gnss_off", "gnss_stuck", "restart",
             "router_restart")
# violations of the instrument itself: the run's history cannot be trusted
INVARIANTS = ("corrupt_accepted", "fault_not_started", "fault_not_ended")
# faults that make a robot silent to the others (so it can be taken over)
SILENCING = ("kill", "pause", "disconnect", "restart", "router_restart")
# after the takeover time, the ticks a survivor at home takes to decide and
# report that it sets out again (a tick or two), with room to spare: the run
# goes on so long after a robot is given up (engine.finished)
TAKEOVER_SLACK_MS = 2000


def _disables(f):
    if f.kind == "gnss_degraded":
        return f.params.get("quality") != "float"
    return f.kind in DISABLING


def explanation(run, robot, t_max):
    """The fault that explains why `robot` did not finish, or None. A fault
    explains it when it lasts to the end of the run: to max_time (a run
    that ended early, stalled, does not shorten a fault that would end)."""
    if robot in run.killed:
        for f in run.faults:
            if f.kind == "kill" and f.started and f.hits(robot):
                return f.spec()
    for f in run.faults:
        if f.started and f.hits(robot) and _disables(f) and (f.end_ms is None or f.end_ms >= t_max):
            return f.spec()
    return None


def _silent_from(run, robot, t_max):
    """When `robot` fell silent to the end of the run, or None."""
    ts = [t for t in (run.killed.get(robot), run.unresponsive.get(robot)) if t is not None]
    for f in run.faults:
        if (f.kind in SILENCING and f.started and f.hits(robot)
                and (f.end_ms is None or f.end_ms >= t_max)):
            ts.append(f.start_ms)
    return min(ts) if ts else None


def _not_taken_over(run, t_max, why_robot):
    """robot -> why the takeover could not cover the targets of this robot,
    silent to the end, or None when it should have (firmware/takeover.py,
    rule 1: after takeover_ms of silence, by a majority that hears each
    other, or exactly half with robot 0)."""
    t_end = run.tick * run.tick_ms
    silent = {i: _silent_from(run, i, t_max) for i in run.ids}
    fleet = len(run.ids)
    out = {}
    for i, t_s in silent.items():
        if t_s is None:
            continue
        t_due = t_s + run.takeover_ms
        talking = [k for k in run.ids if silent[k] is None or silent[k] > t_due]
        idle = [k for k in talking if silent[k] is None and why_robot[k] is not None]
        working = [k for k in talking
                   if run.metrics.home_ms[run.ids.index(k)] < 0
                   or run.states[run.ids.index(k)] != DONE]
        if not run.takeover_ms:
            out[i] = "takeover off"
        elif run.sc.radio.range > 0:
            out[i] = "radio range limited: it may be taken to have driven away"
        elif t_end < t_due + TAKEOVER_SLACK_MS:
            out[i] = "the run ended before its takeover was due at %.1f s" % (t_due / 1000.0)
        elif 2 * len(talking) < fleet or (2 * len(talking) == fleet and run.ids[0] not in talking):
            out[i] = "no majority left to take it over at %.1f s" % (t_due / 1000.0)
        elif idle:
            out[i] = "robot %d, out of the work (%s), may hold it" % (idle[0], why_robot[idle[0]])
        elif t_end >= t_max and working:
            out[i] = "max_time reached while robot %d still worked" % working[0]
        else:
            out[i] = None
    # what a robot took over passes on when it falls silent in turn
    for i, t_s in silent.items():
        if t_s is None or out[i] is not None:
            continue
        for k, t_k in silent.items():
            if t_k is not None and t_k >= t_s and k != i and out[k] is not None:
                out[i] = "robot %d may have taken it over, then fell silent (%s)" % (k, out[k])
                break
    return {i: w for i, w in out.items() if silent[i] is not None}


def _blockers(run, why_robot):
    """Targets that a robot taken out of the work to the end leaves no room
    to spray: its body stands within the fleet's clearance (two radii and a
    third, the corridor the firmware keeps) of the point it is sprayed from,
    or within the way it may have coasted beyond that (firmware/avoid.py's
    _coast: the others know only its last frame). target -> explanation."""
    out = {}
    if not len(run.targets):
        return out
    r = run.sc.robots
    clear = (run.bodies.radius * (2.0 + 1.0 / 3.0)
             + r.speed * (r.cmd_timeout + 2 * run.tick_ms / 1000.0))
    room = run.metrics.spray_room(run.bodies.pos)
    for j, i in enumerate(run.ids):
        if why_robot[i] is None:
            continue
        for t in np.nonzero(room[j] < clear)[0]:
            out.setdefault(int(t), "no room beside robot %d's body (%s)" % (i, why_robot[i]))
    return out


def verdict(run, summary):
    m = run.metrics
    t_end = run.tick * run.tick_ms
    violations = []
    for ev in run.history:
        v = {"t_ms": ev["t_ms"], "type": ev["type"]}
        if ev["type"] == "collision":
            v["robots"] = [run.ids[k] for k in ev["robots"]]
        else:
            v["robot"] = run.ids[ev["robot"]]
        v["x"], v["y"] = round(ev["x"], 3), round(ev["y"], 3)
        violations.append(v)
    safe = m.collisions == 0 and m.crop_damage == 0

    t_max = run.max_ticks * run.tick_ms
    why_robot = {i: explanation(run, i, t_max) for i in run.ids}
    blocker = _blockers(run, why_robot)
    untaken = _not_taken_over(run, t_max, why_robot)
    unexplained, explained = [], {}
    for t in range(len(run.targets)):
        if m.sprayed[t]:
            continue
        owner = run.owners[t]
        why = blocker.get(t)
        if why is None and why_robot.get(owner) is not None:
            if owner not in untaken:
                why = why_robot[owner]          # it talks: nobody takes it over
            elif untaken[owner] is not None:
                why = "%s; %s" % (why_robot[owner], untaken[owner])
        if why is None:
            unexplained.append(t)
        else:
            explained[t] = why
    not_home = [i for j, i in enumerate(run.ids) if m.home_ms[j] < 0]
    not_home_unexplained = [i for i in not_home if why_robot[i] is None]
    if run.stalled is not None and (unexplained or not_home_unexplained):
        violations.append(dict(run.stalled))
    elif summary.get("timed_out") and (unexplained or not_home_unexplained):
        violations.append({"t_ms": t_end, "type": "timed_out",
                           "robots": not_home_unexplained})
    if unexplained:
        violations.append({"t_ms": t_end, "type": "unsprayed", "targets": unexplained})
    if not_home_unexplained:
        violations.append({"t_ms": t_end, "type": "not_home", "robots": not_home_unexplained})

    # invariants of the instrument itself
    corrupted = getattr(run.air, "corrupted_to", None)
    if corrupted:
        items = corrupted.items() if isinstance(corrupted, dict) else enumerate(corrupted)
        for i, n in items:
            if not n or i not in run.ids:
                continue
            j = run.ids.index(i)
            rejected = summary["per_robot"][j]["frames_rejected"]
            if rejected < n and i not in run.unresponsive:
                violations.append({"t_ms": t_end, "type": "corrupt_accepted", "robot": i,
                                   "corrupted": int(n), "rejected": int(rejected)})
    last_tick = (run.tick - 1) * run.tick_ms     # faults start and end at tick starts
    for f in run.faults:
        if last_tick >= f.start_ms and not f.started:
            violations.append({"t_ms": t_end, "type": "fault_not_started", "fault": f.spec()})
        if f.started and not f.ended:
            violations.append({"t_ms": t_end, "type": "fault_not_ended", "fault": f.spec()})
    live = not unexplained and not not_home_unexplained
    violations.sort(key=lambda v: v["t_ms"])
    return {"safe": bool(safe), "live": bool(live),
            "instrument_ok": not any(v["type"] in INVARIANTS for v in violations),
            "violations": violations,
            "unexplained_unsprayed": unexplained,
            "explained_unsprayed": {str(t): w for t, w in sorted(explained.items())}}


def passed(v):
    """Safe, live, and the instrument kept its own invariants."""
    return v["safe"] and v["live"] and v.get("instrument_ok", True)


def one_line(v):
    """The verdict as one line for the printed summary."""
    if passed(v):
        return "verdict: safe and live"
    words = []
    kinds = {}
    for x in v["violations"]:
        kinds[x["type"]] = kinds.get(x["type"], 0) + 1
    what = ", ".join("%s x%d" % (k, n) if n > 1 else k for k, n in sorted(kinds.items()))
    words.append("safe" if v["safe"] else "UNSAFE")
    words.append("live" if v["live"] else "NOT LIVE")
    if not v.get("instrument_ok", True):
        words.append("INSTRUMENT FAULT")
    line = "verdict: %s (%s)" % (", ".join(words), what)
    for x in v["violations"]:
        if x.get("why"):
            line += "; " + x["why"]
            break
    return line
