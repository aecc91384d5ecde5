"""The balanced split of the targets (sim/assign.py, `assignment =
"balanced"`, `--assignment balanced`): deterministic, every target once,
each robot's estimated route time is its solo run's time, the longest
route close to the best split of the rows that exhaustive search finds,
and a balanced fleet is safe and finishes far sooner than one robot."""
import json
import random

import pytest

from firmware.boards.hil import config_from_dict
from runs import ridgelink, summary
from sim.assign import _partition, route_time
from sim.running.configs import robot_configs
from sim.scenario import ScenarioError, from_dict, load, resolved_toml
from sim.studies.bounds import solo_time


def _routes(sc):
    return [route_time(config_from_dict(c), [tuple(p) for p in c["targets"]],
                       sc.robots.turn_rate) for c in robot_configs(sc, "itinerary")]


def test_deterministic_and_every_target_once():
    a = load("paper", seed=3, assignment="balanced")
    b = load("paper", seed=3, assignment="balanced")
    assert a.targets.owners == b.targets.owners
    assert a.targets.points == load("paper", seed=3).targets.points   # the same plants
    assert len(a.targets.owners) == len(a.targets.points) == 35
    assert set(a.targets.owners) == {0, 1, 2, 3}
    # as a file: the section key, and through to_dict / from_dict and the
    # resolved scenario a run writes
    c = from_dict(a.to_dict())
    assert c.targets.owners == a.targets.owners and c.targets.assignment == "balanced"


def test_the_resolved_scenario_repeats_the_split(tmp_path):
    a = load("paper", targets=25, seed=6, assignment="balanced")
    f = tmp_path / "resolved.toml"
    f.write_text(resolved_toml(a))
    b = load(str(f))
    assert b.targets.assignment == "explicit"
    assert b.targets.owners == a.targets.owners and b.targets.points == a.targets.points


def test_blocks_of_rows_in_garage_order():
    sc = load("paper", targets=45, seed=2, assignment="balanced")
    plm = config_from_dict(robot_configs(sc, "itinerary")[0]).plm
    rows = {}
    for p, o in zip(sc.targets.points, sc.targets.owners):
        rows.setdefault(o, set()).add(plm.nearest_row(int(round(p[0] * 1000)),
                                                      int(round(p[1] * 1000))))
    # robots sorted by their garage's offset across the rows work row blocks in order
    by_garage = sorted(range(4), key=lambda i: plm.t_of(int(sc.robots.garage[i][0] * 1000),
                                                        int(sc.robots.garage[i][1] * 1000)))
    spans = [(min(rows[i]), max(rows[i])) for i in by_garage if i in rows]
    for (a0, a1), (b0, b1) in zip(spans, spans[1:]):
        assert a1 < b0, spans


def test_the_estimate_is_the_solo_run():
    # the estimate drives the firmware's own planner: each robot's route
    # time is what the sim measures for it alone
    sc = load("paper", targets=15, seed=4, assignment="balanced")
    est = _routes(sc)
    for i in range(4):
        assert abs(est[i] - solo_time(sc, i)) <= 1.0, (i, est[i])


def _exhaustive(sc):
    # the least longest route over every split of the rows among the robots
    cfgs = [config_from_dict(dict(c, targets=[])) for c in robot_configs(sc, "itinerary")]
    plm = cfgs[0].plm
    pts = [(int(round(p[0] * 1000)), int(round(p[1] * 1000))) for p in sc.targets.points]
    rows = sorted({plm.nearest_row(*p) for p in pts})
    by = {j: [p for p in pts if plm.nearest_row(*p) == j] for j in rows}
    m, n = len(rows), len(cfgs)
    cost = [[route_time(cfgs[r], [p for k in range(m) if mask >> k & 1 for p in by[rows[k]]],
                        sc.robots.turn_rate) for mask in range(1 << m)] for r in range(n)]
    f = cost[0][:]
    for r in range(1, n):
        g = []
        for mask in range(1 << m):
            best, sub = f[mask], mask
            while sub:
                best = min(best, max(f[mask ^ sub], cost[r][sub]))
                sub = (sub - 1) & mask
            g.append(best)
        f = g
    return f[-1]


@pytest.mark.parametrize("seed", [1, 5, 9])
def test_the_longest_route_is_near_the_best_split_of_the_rows(seed):
    # constructed fields: 8 rows of the paper field, 12 targets, 3 robots with
    # garages on the A side; exhaustive search over every split of the rows
    rng = random.Random(seed)
    pts = [[round(rng.uniform(1.0, 15.0), 3), round(-9.0 + rng.randrange(8) + rng.uniform(-0.3, 0.3),
                                                    3)] for _ in range(12)]
    d = load("paper").to_dict()
    d["robots"].update(count=3, priorities=[0, 1, 2], garage=[[-2.5, -6.0], [-2.5, -5.0],
                                                               [-2.5, -4.0]])
    d["targets"] = {"count": 12, "seed": 1, "assignment": "balanced", "points": pts}
    sc = from_dict(d)
    longest = max(_routes(sc))
    best = _exhaustive(sc)
    assert best <= longest <= 1.05 * best, (longest, best)


def test_partition_is_exact_for_its_blocks():
    # every way of cutting 7 rows into 3 blocks: the DP finds the least max
    w = [5, 1, 8, 2, 7, 3, 4]
    cost = lambda r, a, b: (r + 1) * 0.5 + sum(w[a:b])
    best = min(max(cost(0, 0, i), cost(1, i, j), cost(2, j, 7))
               for i in range(8) for j in range(i, 8))
    cuts = _partition(7, 3, cost)
    assert cuts[0][0] == 0 and cuts[-1][1] == 7
    assert max(cost(r, a, b) if b > a else 0 for r, (a, b) in enumerate(cuts)) == best


def test_one_robot_and_no_targets():
    assert set(load("paper", robots=1, assignment="balanced").targets.owners) == {0}
    assert load("paper", targets=0, assignment="balanced").targets.owners == []


def test_bad_uses_are_one_line(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[targets]\nassignment = "balanced"\npoints = [[3.0, -9.0]]\nowners = [0]\n')
    with pytest.raises(ScenarioError, match="owners.*balanced"):
        load(str(f))
    f.write_text('[targets]\nassignment = "explicit"\npoints = [[3.0, -9.0]]\nowners = [0]\n')
    with pytest.raises(ScenarioError, match="--assignment random"):
        load(str(f), assignment="random")
    one = load(str(f), assignment="balanced")            # the given point, split
    assert one.targets.points == [(3.0, -9.0)] and len(one.targets.owners) == 1
    r = ridgelink("run", "paper", "--assignment", "even", "--out", tmp_path / "x")
    assert r.returncode == 2 and "--assignment" in r.stderr


def test_a_balanced_fleet_is_safe_and_much_faster(tmp_path):
    args = ("run", "paper", "--transport", "inproc", "--targets", "35", "--seed", "12",
            "--quiet")
    r = ridgelink(*args, "--assignment", "balanced", "--out", tmp_path / "b")
    assert r.returncode == 0, r.stderr
    b = summary(tmp_path / "b")
    assert b["collisions"] == 0 and b["crop_damage"] == 0 and b["complete"]
    # one robot with every target: its route time (= its run, see above)
    sc = load("paper", targets=35, seed=12)
    c0 = robot_configs(sc, "single")[0]
    one = route_time(config_from_dict(c0), [tuple(p) for p in c0["targets"]], 90.0)
    assert b["makespan_s"] <= 0.40 * one, (b["makespan_s"], one)
    resolved = (tmp_path / "b" / "scenario.toml").read_text()
    assert 'assignment = "explicit"' in resolved and json.dumps(
        load("paper", targets=35, seed=12, assignment="balanced").targets.owners) in resolved


def test_blocks_of_rows_cost_what_the_planner_says():
    # the DP's per-block time (rows sorted once) equals route_time on the
    # block's targets (global_path regrouping them)
    from sim.assign import _Rows
    sc = load("paper", targets=45, seed=8)
    cfgs = [config_from_dict(dict(c, targets=[])) for c in robot_configs(sc, "itinerary")]
    plm = cfgs[0].plm
    mm = [(int(round(p[0] * 1000)), int(round(p[1] * 1000))) for p in sc.targets.points]
    rows = sorted({plm.nearest_row(*p) for p in mm})
    by = {j: [k for k in range(len(mm)) if plm.nearest_row(*mm[k]) == j] for j in rows}
    blocks = _Rows(plm, rows, by, mm)
    for r in range(4):
        for a, b in ((0, 3), (2, 9), (5, len(rows)), (0, len(rows))):
            tg = [mm[k] for j in rows[a:b] for k in by[j]]
            assert blocks.time(cfgs[r], a, b, 90.0) == route_time(cfgs[r], tg, 90.0), (r, a, b)
