"""The balanced split of a field's targets among its robots
(`[targets] assignment = "balanced"`, `--assignment balanced`).

Computed on the host before the start and handed to each robot as its
targets, deterministically (the same scenario gives the same split). The
rows that hold targets are cut into contiguous blocks, one block per robot
— robots in the order of their garages across the rows, blocks in row
order, so that neighbours work neighbouring rows and nobody's route
crosses another's field part — and the cut minimises the longest robot's
estimated route time (dynamic programming over the cuts: exact for this
family of splits). A robot's route time is estimated with the firmware's
own planner (firmware/plan.py: garage_path and route, from its garage and
home again, in the firmware's units): the length of its waypoints over
its speed, plus a turn-in-place time at every corner, plus the spray time
of each of its targets. Conflicts between robots are not in the estimate;
contiguous blocks keep them to the headland lanes.
"""
import math

from firmware.boards.hil import config_from_dict
from firmware.plan import LocalPath, from_top, garage_path, route


def route_time(cfg, targets, turn_rate_deg):
    """Estimated seconds for the robot of firmware Config cfg to work
    `targets` (world mm) alone, from its garage and back."""
    if not targets:
        return 0.0
    gt = cfg.plm.t_of(cfg.garage[0], cfg.garage[1])
    return _paths_time(cfg, garage_path(cfg.plm, targets, gt, cfg.first_direction),
                       len(targets), turn_rate_deg)


def _paths_time(cfg, paths, n_targets, turn_rate_deg):
    plm = cfg.plm
    gs = plm.s_of(cfg.garage[0], cfg.garage[1])
    gt = plm.t_of(cfg.garage[0], cfg.garage[1])
    wps = route(plm, paths, (gs, gt), (gs, gt), cfg.lane_offset, 0, cfg.home_lane)
    length = 0.0
    turns = 0.0
    s, t, heading = gs, gt, None
    for w in wps:
        ds, dt = w[0] - s, w[1] - t
        d = math.hypot(ds, dt)
        if d > 0.5:
            h = math.atan2(dt, ds)
            if heading is not None:
                turns += abs((h - heading + math.pi) % (2 * math.pi) - math.pi)
            heading = h
            length += d
        s, t = w[0], w[1]
    return (length / cfg.speed + math.degrees(turns) / turn_rate_deg
            + n_targets * cfg.spray_ms / 1000.0)


class _Rows:
    """The targets of each row in working order both ways, sorted once, so
    that a block of rows becomes garage_path's local paths without
    regrouping (the same paths: rows in order, directions alternating from
    the robot's first direction, targets ordered along it, ties kept)."""

    def __init__(self, plm, rows, by_row, mm):
        self.rows = rows
        self.n = [len(by_row[j]) for j in rows]
        self.way = []
        for j in rows:
            pts = [mm[k] for k in by_row[j]]
            s_of = [plm.s_of(p[0], p[1]) for p in pts]
            a = [pts[i] for i in sorted(range(len(pts)), key=lambda i: s_of[i])]
            b = [pts[i] for i in sorted(range(len(pts)), key=lambda i: -s_of[i])]
            self.way.append((a, b))

    def time(self, cfg, a, b, turn):
        # worked from the end of the block nearer the garage (plan.garage_path)
        ks = range(a, b)
        if from_top(cfg.plm, cfg.plm.t_of(cfg.garage[0], cfg.garage[1]),
                    self.rows[a], self.rows[b - 1]):
            ks = range(b - 1, a - 1, -1)
        paths, d = [], cfg.first_direction
        for k in ks:
            paths.append(LocalPath(self.rows[k], d, self.way[k][d]))
            d = 1 - d
        return _paths_time(cfg, paths, sum(self.n[a:b]), turn)


_CACHE = {}


def balanced_owners(sc):
    """The owners (robot index per target of sc.targets.points) of the
    balanced split of scenario sc (cached per process: a sweep loads the
    same scenario for each of its runs)."""
    import json
    d = sc.to_dict()
    d["targets"].pop("owners", None)
    for k in ("name", "source", "seed", "radio", "gnss"):
        d.pop(k, None)
    key = json.dumps(d, sort_keys=True)
    if key not in _CACHE:
        _CACHE[key] = _balanced(sc)
    return list(_CACHE[key])


def _balanced(sc):
    from sim.running.configs import robot_configs
    pts = list(sc.targets.points)
    n = sc.robots.count
    if n == 1 or not pts:
        return [0] * len(pts)
    cfgs = [config_from_dict(dict(c, targets=[]))
            for c in robot_configs(_with_owners(sc, [0] * len(pts)), "itinerary")]
    plm = cfgs[0].plm
    mm = [(int(round(p[0] * 1000)), int(round(p[1] * 1000))) for p in pts]
    row_of = [plm.nearest_row(x, y) for x, y in mm]
    rows = sorted(set(row_of))
    by_row = {j: [k for k in range(len(pts)) if row_of[k] == j] for j in rows}
    # robots across the rows, as their garages stand (ties: lower index first)
    order = sorted(range(n), key=lambda i: (plm.t_of(*cfgs[i].garage), i))
    turn = float(sc.robots.turn_rate)
    blocks = _Rows(plm, rows, by_row, mm)
    memo = {}

    def cost(r, a, b):
        # robot order[r] working rows[a:b]
        key = (r, a, b)
        if key not in memo:
            memo[key] = blocks.time(cfgs[order[r]], a, b, turn)
        return memo[key]

    cuts = _partition(len(rows), n, cost)
    owners = [0] * len(pts)
    for r, (a, b) in enumerate(cuts):
        for j in rows[a:b]:
            for k in by_row[j]:
                owners[k] = order[r]
    return owners


def _partition(m, n, cost):
    """Cuts of m rows into n contiguous blocks [(a, b), ...] (some empty)
    minimising max(cost(r, a, b)); ties broken towards earlier cuts."""
    INF = float("inf")
    # best[r][b]: the least longest time for robots 0..r-1 working rows[0:b]
    best = [[INF] * (m + 1) for _ in range(n + 1)]
    cut = [[0] * (m + 1) for _ in range(n + 1)]
    best[0][0] = 0.0
    for r in range(1, n + 1):
        for b in range(m + 1):
            for a in range(b + 1):
                if best[r - 1][a] == INF:
                    continue
                v = max(best[r - 1][a], cost(r - 1, a, b) if b > a else 0.0)
                if v < best[r][b] - 1e-9:
                    best[r][b] = v
                    cut[r][b] = a
    out = []
    b = m
    for r in range(n, 0, -1):
        a = cut[r][b]
        out.append((a, b))
        b = a
    return out[::-1]


def _with_owners(sc, owners):
    import dataclasses
    t = dataclasses.replace(sc.targets, owners=list(owners))
    return dataclasses.replace(sc, targets=t)
