"""The spray metric: plants stand on the ridges beside the path; a target is
sprayed from its projection onto its nearest working path."""
import numpy as np
import pytest

from sim.running.launcher import run
from sim.scenario import load
from sim.world.geometry import FieldGeometry
from sim.world.metrics import Metrics

PAPER = FieldGeometry((0.0, -9.0), (16.0, -9.0), 1.0, 19, 2.0)


def metrics(targets):
    return Metrics(PAPER, 0.3, np.array(targets, float), 3.0, 100, np.array([[-2.5, 0.0]]))


def stand(m, xy, ticks, spray=True, t0=0):
    ev = []
    for k in range(ticks):
        ev += m.update(t0 + 100 * k, np.array([xy]), [spray], [False])
    return ev


@pytest.mark.parametrize("lateral", [0.1, -0.25, 0.4])
def test_counted_from_the_projection(lateral):
    # working path 10 lies at y = 0; the plant stands beside it
    m = metrics([[6.0, lateral]])
    ev = stand(m, (6.03, 0.0), 30)
    assert m.sprayed[0] and [e["type"] for e in ev] == ["spray"]


def test_a_second_whole_spray_run_counts_as_a_respray():
    m = metrics([[6.0, 0.3], [6.05, -0.2]])   # two plants at one spray point
    stand(m, (6.02, 0.0), 30)
    stand(m, (6.02, 0.0), 30, spray=False, t0=3000)
    stand(m, (6.02, 0.0), 30, t0=6000)
    assert m.sprayed.all() and not m.resprayed.any()
    stand(m, (6.02, 0.0), 29, spray=False, t0=9000)
    stand(m, (6.02, 0.0), 29, t0=12000)       # a spray run cut short: not one
    assert not m.resprayed.any()
    stand(m, (6.02, 0.0), 1, spray=False, t0=15000)
    stand(m, (6.02, 0.0), 30, t0=16000)
    assert m.resprayed.sum() == 1


def test_not_counted_when_only_passing():
    m = metrics([[6.0, 0.3]])
    for k in range(60):                       # spray on, driving past at 0.5 m/s
        m.update(100 * k, np.array([[3.0 + 0.05 * k, 0.0]]), [True], [False])
    assert not m.sprayed[0]


def test_not_counted_from_the_wrong_path_or_off_the_line():
    m = metrics([[6.0, 0.4]])                 # nearest path: y = 0, not y = 1
    stand(m, (6.0, 1.0), 40)
    assert not m.sprayed[0]
    stand(m, (6.0, 0.2), 40, t0=5000)         # beside the path, not on it
    assert not m.sprayed[0]
    stand(m, (6.0, 0.0), 30, t0=10000)
    assert m.sprayed[0]


def test_not_counted_too_far_along():
    m = metrics([[6.0, 0.3]])
    stand(m, (6.15, 0.0), 40)
    assert not m.sprayed[0]


def test_targets_beside_the_path_all_sprayed_in_a_run(tmp_path):
    # explicit plants 0.1-0.4 m beside their paths, both sides, four robots
    rng = np.random.default_rng(5)
    pts, owners = [], []
    for k in range(24):
        row = int(rng.integers(1, 20))
        side = 1 if k % 2 else -1
        pts.append([round(float(rng.uniform(1.0, 15.0)), 3),
                    round(-9.0 + (row - 1) + side * float(rng.uniform(0.1, 0.4)), 3)])
        owners.append(k % 4)
    p = tmp_path / "beside.toml"
    p.write_text("[targets]\npoints = %s\nowners = %s\n" % (pts, owners))
    s = run(load(str(p)), "itinerary", str(tmp_path / "run"), transport="inproc", picture=False)
    assert s["targets_sprayed"] == 24 and s["complete"], s["unsprayed"]
