"""Robot configurations (firmware units) built from a scenario and a method."""
from firmware.field import PointLineMap
from firmware.plan import home_lane, lane_offset

METHODS = ("itinerary", "adaptive", "none", "single", "rvo", "orca")


def _mm(v):
    return int(round(v * 1000))


def robot_configs(sc, method):
    """One config dict per robot, in robot order. `single`: robot 0 alone
    does every target (the paper's one-robot baseline)."""
    if method not in METHODS:
        raise ValueError("unknown method %r (choose from %s)" % (method, ", ".join(METHODS)))
    f, r, tg, tm = sc.field, sc.robots, sc.targets, sc.timing
    n = 1 if method == "single" else r.count
    home = _home_lane(sc, n) if r.home_lane else 0
    out = []
    for i in range(n):
        mine = [p for p, o in zip(tg.points, tg.owners) if method == "single" or o == i]
        out.append({
            "robot": i,
            "priority": r.priorities[i],
            "method": "itinerary" if method == "single" else method,
            "a1": [_mm(f.a1[0]), _mm(f.a1[1])],
            "b1": [_mm(f.b1[0]), _mm(f.b1[1])],
            "spacing": _mm(f.spacing),
            "rows": f.rows,
            "headland": _mm(f.headland),
            "origin": [f.origin[0], f.origin[1]],
            "targets": [[_mm(p[0]), _mm(p[1])] for p in mine],
            "garage": [_mm(r.garage[i][0]), _mm(r.garage[i][1])],
            "speed": _mm(r.speed),
            "radius": _mm(r.radius),
            "safe_distance": _mm(tm.safe_distance),
            "spray_ms": _mm(tm.spray),
            "tick_ms": _mm(tm.tick),
            "peer_timeout_ms": max(1000, 10 * _mm(tm.tick)),
            # the range the radio is built for (0: the field is in range)
            "radio_range_mm": _mm(sc.radio.range),
            # the motor watchdog: how far a dead robot's body may coast
            "coast_ms": _mm(r.cmd_timeout),
            # the whole mission, for taking over a silent robot's targets
            # (firmware/takeover.py; `single`: robot 0 owns every target)
            "mission": [[_mm(p[0]), _mm(p[1])] for p in tg.points],
            "owners": [0 if method == "single" else o for o in tg.owners],
            "fleet": n,
            "takeover_ms": _mm(r.takeover),
            # a quarter turn in place (the adaptive method's cost of a corner)
            "turn_ms": int(round(90000.0 / r.turn_rate)),
            # the lane robots take home, the same for every robot (0: none)
            "home_lane": home,
            # a blocked way to the next row may run on the home lane (README, "The passing lane")
            "passing": 1 if home and r.passing_lane else 0,
        })
    return out


def _home_lane(sc, n):
    """firmware.plan.home_lane for the fleet: every garage must lie beyond
    it (the least distance of the first n garages beyond their row ends)."""
    f, r = sc.field, sc.robots
    plm = PointLineMap((_mm(f.a1[0]), _mm(f.a1[1])), (_mm(f.b1[0]), _mm(f.b1[1])),
                       _mm(f.spacing), f.rows)
    beyond = None
    for g in r.garage[:n]:
        s = plm.s_of(_mm(g[0]), _mm(g[1]))
        d = max(-s, s - plm.length)
        beyond = d if beyond is None else min(beyond, d)
    radius = _mm(r.radius)
    return home_lane(lane_offset(radius), radius, _mm(f.headland), beyond or 0)
