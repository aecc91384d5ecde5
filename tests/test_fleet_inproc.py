"""Many whole runs on the in-memory bus: 3 seeds (11-13, beside the sweep's
1-10) x {15, 25, 35, 45} targets with 4 robots, plus 2 robots and the
rotated field. Every run must be
collision-free, crop-safe and complete. Runs use both cores.

8 robots on this field, and larger fleets, are tests/test_coordination.py's."""
import tempfile

import pytest

from sim.running.launcher import run
from sim.scenario import load
from sim.studies.sweep import pool_results

pytestmark = pytest.mark.slow

CASES = ([("paper", 4, n, seed) for n in (15, 25, 35, 45) for seed in range(11, 14)]
         + [("paper", 2, n, seed) for n in (15, 35) for seed in range(1, 4)]
         + [("rotated", 4, n, seed) for n in (15, 35) for seed in range(1, 4)])


def one(case):
    name, robots, targets, seed = case
    sc = load(name, robots=robots, targets=targets, seed=seed)
    with tempfile.TemporaryDirectory() as out:
        s = run(sc, "itinerary", out, transport="inproc", picture=False)
    return case, {k: s[k] for k in ("collisions", "crop_damage", "complete", "targets_sprayed",
                                    "targets_total", "makespan_s", "min_distance_m")}


def test_fleet_runs_are_safe_and_complete():
    # (a forked pool could hang after Zenoh sessions ran in this process)
    results = list(pool_results(one, CASES, 2, ordered=True))
    bad = [(case, s) for case, s in results
           if s["collisions"] or s["crop_damage"] or not s["complete"]
           or s["targets_sprayed"] != s["targets_total"]]
    assert not bad, bad
    assert len(results) == 12 + 6 + 6
    assert min(s["min_distance_m"] for _, s in results if s["min_distance_m"]) >= 0.6
