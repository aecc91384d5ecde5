"""Events of events.jsonl in words: the decisions' plain names and one
line per event, as the replay page, run.mcap's logs and reports show them."""
import json


# the decisions' plain names (summary "avoidance" keys)
DECISION_NAMES = {"1a": "type 1a: defer the row", "1b": "type 1b: defer the row",
                  "1_wait": "type 1: wait for the row", "2": "type 2: stop behind",
                  "3": "type 3: stop (crossing)", "4": "type 4: detour",
                  "4_yield": "type 4: yield", "other": "stop (other)",
                  "head_on": "stop (head-on)", "back_off": "back off",
                  "vo_adjust": "velocity-obstacle adjust", "claim": "wait for a lane claim"}


def describe(ev):
    """One line for an event of events.jsonl (every key but type/t_ms optional)."""
    kind = ev.get("type")
    at = (" at (%.3f, %.3f) m" % (ev["x"], ev["y"])
          if isinstance(ev.get("x"), (int, float)) and isinstance(ev.get("y"), (int, float))
          else "")
    r = ev.get("robot")
    who = "R%s " % r if r is not None else ""
    if kind == "avoid":
        d = ev.get("decision")
        peer = ev.get("peer")
        whom = " for R%s" % peer if peer is not None else ""
        dur = ev.get("duration_s")
        lasted = ", %.1f s" % dur if isinstance(dur, (int, float)) and dur else ""
        return "%savoidance %s%s%s%s" % (who, DECISION_NAMES.get(d, d), whom, lasted, at)
    if kind == "collision":
        rs = ev.get("robots") or []
        dist = ev.get("distance_m")
        apart = ", %.2f m apart" % dist if isinstance(dist, (int, float)) else ""
        return "collision %s%s%s" % ("-".join("R%s" % i for i in rs), apart, at)
    if kind == "crop_damage":
        row = ev.get("crop_row")
        return "%scrop damage%s%s" % (who, " on crop row %s" % row if row is not None else "", at)
    if kind == "fault":
        if ev.get("fault") == "unresponsive":
            return "%sunresponsive (%s)" % (who, ev.get("reason", "?"))
        return "fault %s %s: %s" % (ev.get("fault"), ev.get("phase", ""), ev.get("spec", ""))
    if kind == "watchdog":
        age = ev.get("cmd_age_ms")
        return "%smotor watchdog stop%s" % (who, " (command %s ms old)" % age if age is not None
                                            else "")
    if kind == "stalled":
        why = ev.get("why")
        return "stalled: robots %s%s" % (",".join("R%s" % i for i in ev.get("robots", [])),
                                         "; " + why if why else "")
    if kind == "spray":
        return "%ssprayed target %s%s" % (who, ev.get("target"), at)
    if kind == "home":
        return "%shome" % who
    return json.dumps(ev, sort_keys=True)
