"""sim.world.geometry, sim.world.physics, sim.world.metrics, sim.studies.picture."""
import json
import math
import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from sim.world.geometry import FieldGeometry  # noqa: E402
from sim.world.metrics import Metrics  # noqa: E402
from sim.world.physics import Bodies  # noqa: E402

PAPER = dict(a1=(0.0, -9.0), b1=(16.0, -9.0), spacing=1.0, rows=19)


def paper_geometry():
    return FieldGeometry(**PAPER)


def rotated_geometry(deg, length=16.0, a1=(3.0, -2.0)):
    th = math.radians(deg)
    b1 = (a1[0] + length * math.cos(th), a1[1] + length * math.sin(th))
    return FieldGeometry(a1, b1, 1.0, 19)


# -- geometry ------------------------------------------------------------------

def test_paper_geometry():
    g = paper_geometry()
    assert g.length == 16.0
    np.testing.assert_allclose(g.u, [1, 0])
    np.testing.assert_allclose(g.n, [0, 1])
    a, b = g.row_ends(1)
    np.testing.assert_allclose(a, [0, -9])
    np.testing.assert_allclose(b, [16, -9])
    a, b = g.row_ends(19)
    np.testing.assert_allclose(a, [0, 9])
    np.testing.assert_allclose(b, [16, 9])
    assert g.crop_rows == 20
    ct = g.crop_row_t()
    assert len(ct) == 20
    np.testing.assert_allclose(ct[[0, -1]], [-0.5, 18.5])


@pytest.mark.parametrize("deg", [0.0, 30.0, 137.0, 90.0, -90.0, 180.0])
def test_geometry_round_trip_rotated(deg):
    g = rotated_geometry(deg)
    rng = np.random.default_rng(3)
    xy = rng.uniform(-30, 30, size=(50, 2))
    s, t = g.to_field(xy)
    np.testing.assert_allclose(g.to_world(s, t), xy, atol=1e-12)
    # A1 -> B1 along s, left normal is +90 deg from u
    np.testing.assert_allclose(g.to_field(g.b1), (16.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(g.n, [-g.u[1], g.u[0]])
    a19, b19 = g.row_ends(19)
    s, t = g.to_field(np.stack([a19, b19]))
    np.testing.assert_allclose(s, [0, 16], atol=1e-12)
    np.testing.assert_allclose(t, [18, 18], atol=1e-12)
    # the left normal really is to the left: cross(u, n) = +1
    assert g.u[0] * g.n[1] - g.u[1] * g.n[0] == pytest.approx(1.0)


def test_vertical_field():
    g = FieldGeometry((0.0, 0.0), (0.0, 10.0), 1.0, 5)
    np.testing.assert_allclose(g.n, [-1, 0], atol=1e-15)
    a, b = g.row_ends(3)
    np.testing.assert_allclose(a, [-2, 0], atol=1e-12)
    np.testing.assert_allclose(b, [-2, 10], atol=1e-12)


def test_bad_geometry():
    with pytest.raises(ValueError):
        FieldGeometry((1, 1), (1, 1), 1.0, 3)


# -- physics -------------------------------------------------------------------

def test_turn_in_place_takes_time():
    b = Bodies([[0.0, 0.0]], radius=0.3, max_speed=0.5, turn_rate=90.0, tick_s=0.1)
    cmd = np.array([[0.0, 0.5]])  # +y, 90 deg left of the initial heading +x
    for k in range(10):
        b.step(cmd)
        np.testing.assert_array_equal(b.pos, [[0.0, 0.0]])
        assert b.distance[0] == 0.0
        assert b.heading[0] == pytest.approx(math.radians(9.0 * (k + 1)))
    b.step(cmd)
    np.testing.assert_allclose(b.pos, [[0.0, 0.05]], atol=1e-12)
    assert b.heading[0] == pytest.approx(math.pi / 2)
    assert b.distance[0] == pytest.approx(0.05)


def test_turn_shortest_way():
    b = Bodies([[0.0, 0.0]], 0.3, 0.5, 90.0, 0.1, heading0=math.radians(170))
    b.step([[1.0, -0.2]])  # about -11 deg: shortest is through 180 (ccw)
    assert b.heading[0] == pytest.approx(math.radians(179))
    b.step([[1.0, -0.2]])
    assert b.heading[0] == pytest.approx(math.radians(-172), abs=1e-12)


def test_small_turn_drives_immediately():
    b = Bodies([[0.0, 0.0]], 0.3, 0.5, 90.0, 0.1)
    v = 0.4 * np.array([math.cos(math.radians(8)), math.sin(math.radians(8))])
    b.step([v])
    np.testing.assert_allclose(b.pos[0], v * 0.1)
    assert b.heading[0] == pytest.approx(math.radians(8))


def test_speed_clamp_and_zero_command():
    b = Bodies([[0.0, 0.0], [5.0, 5.0]], 0.3, 0.5, 90.0, 0.1)
    for _ in range(10):
        b.step([[3.0, 0.0], [0.0, 0.0]])
    np.testing.assert_allclose(b.pos, [[0.5, 0.0], [5.0, 5.0]], atol=1e-12)
    np.testing.assert_allclose(b.distance, [0.5, 0.0], atol=1e-12)
    assert b.heading[1] == 0.0


def test_inactive_body_stays():
    b = Bodies([[0.0, 0.0], [1.0, 0.0]], 0.3, 0.5, 90.0, 0.1)
    b.active[1] = False
    for _ in range(5):
        b.step([[0.5, 0.0], [0.0, 0.5]])
    np.testing.assert_allclose(b.pos, [[0.25, 0.0], [1.0, 0.0]], atol=1e-12)
    assert b.heading[1] == 0.0 and b.distance[1] == 0.0


def test_physics_deterministic():
    rng = np.random.default_rng(7)
    cmds = rng.normal(size=(50, 8, 2))
    runs = []
    for _ in range(2):
        b = Bodies(np.zeros((8, 2)), 0.3, 0.5, 90.0, 0.1)
        for c in cmds:
            b.step(c)
        runs.append((b.pos.copy(), b.heading.copy()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


# -- metrics -------------------------------------------------------------------

def make_metrics(n=2, targets=((100.0, 100.0),), garages=None, g=None, tick_ms=100):
    g = g or paper_geometry()
    if garages is None:
        garages = [[-2.5, -float(i)] for i in range(n)]
    return Metrics(g, 0.3, np.array(targets, float), 3.0, tick_ms, np.array(garages, float))


def test_head_on_collision_counted_once_per_contact():
    g = paper_geometry()
    # two robots on working path 10 (y = 0), heading at each other
    m = make_metrics(2, g=g)
    b = Bodies([[4.0, 0.0], [8.0, 0.0]], 0.3, 0.5, 90.0, 0.1, heading0=[0.0, math.pi])
    spray = np.zeros(2, bool)
    done = np.zeros(2, bool)
    events = []
    t = 0
    # approach and overlap for many ticks (they pass through each other: no physics
    # between bodies)
    for _ in range(60):
        b.step([[0.5, 0.0], [-0.5, 0.0]])
        t += 100
        events += m.update(t, b.pos, spray, done)
    col = [e for e in events if e["type"] == "collision"]
    assert len(col) == 1 and m.collisions == 1
    assert col[0]["robots"] == [0, 1]
    assert col[0]["distance_m"] < 0.6
    assert m.min_distance_m == pytest.approx(0.0, abs=1e-9)
    json.dumps(events)
    # now separated (8 - 4 = ... they are 2 m apart again, crossed) -> meet again
    d = np.hypot(*(b.pos[0] - b.pos[1]))
    assert d > 0.6
    for _ in range(60):
        b.step([[-0.5, 0.0], [0.5, 0.0]])
        t += 100
        events += m.update(t, b.pos, spray, done)
    assert m.collisions == 2
    assert m.crop_damage == 0


def test_touching_is_not_collision():
    m = make_metrics(2)
    ev = m.update(100, np.array([[0.0, 0.0], [0.6, 0.0]]), np.zeros(2, bool),
                  np.zeros(2, bool))
    assert m.collisions == 0 and ev == []
    assert m.min_distance_m == pytest.approx(0.6)
    m.update(200, np.array([[0.0, 0.0], [0.59, 0.0]]), np.zeros(2, bool), np.zeros(2, bool))
    assert m.collisions == 1


def test_min_distance_many_robots():
    rng = np.random.default_rng(5)
    pos = rng.uniform(-20, 20, size=(64, 2))
    m = make_metrics(64)
    m.update(100, pos, np.zeros(64, bool), np.zeros(64, bool))
    d = np.hypot(*(pos[:, None] - pos[None]).transpose(2, 0, 1))
    d[np.diag_indices(64)] = np.inf
    assert m.min_distance_m == pytest.approx(d.min())
    assert m.collisions == int((d[np.triu_indices(64, 1)] < 0.6).sum())


def drive_metrics(g, path_st, radius=0.3):
    """Feed one robot along a list of (s, t) points; return the metrics."""
    m = Metrics(g, radius, np.zeros((0, 2)), 3.0, 100, np.array([[-50.0, -50.0]]))
    events = []
    for k, (s, t) in enumerate(path_st):
        events += m.update(100 * (k + 1), g.to_world(s, t)[None, :], [False], [False])
    return m, events


@pytest.mark.parametrize("deg", [0.0, 30.0, 137.0, 90.0])
def test_crop_damage_crossing_rows(deg):
    g = rotated_geometry(deg)
    # cross from path 3 to path 6 at s = 8 (between the row ends): three crop rows
    ts = np.arange(2.0, 5.0 + 1e-9, 0.05)
    m, ev = drive_metrics(g, [(8.0, t) for t in ts])
    dmg = [e for e in ev if e["type"] == "crop_damage"]
    assert m.crop_damage == 3 == len(dmg)
    assert [e["crop_row"] for e in dmg] == [3, 4, 5]
    # each incursion: |t - tk| < 0.3 → 0.6 m at 0.05 m/tick ≈ 11-12 ticks
    assert m.crop_damage_s[0] == pytest.approx(3 * 1.2, abs=0.25)


@pytest.mark.parametrize("deg", [0.0, 30.0, 137.0, 90.0])
def test_no_crop_damage_on_paths_headland_perimeter(deg):
    g = rotated_geometry(deg)
    ss = np.arange(-1.0, 17.0 + 1e-9, 0.05)
    # along every working path
    for j in range(1, 20):
        m, _ = drive_metrics(g, [(s, g.row_t(j)) for s in ss])
        assert m.crop_damage == 0, j
    # in the headland beyond the row ends, across all rows
    ts = np.arange(-1.0, 19.0 + 1e-9, 0.05)
    for s in (-0.5, 16.5, -1.5):
        m, _ = drive_metrics(g, [(s, t) for t in ts])
        assert m.crop_damage == 0, s
    # along the perimeter t = -spacing and t = rows*spacing
    for t in (-1.0, 19.0):
        m, _ = drive_metrics(g, [(s, t) for s in ss])
        assert m.crop_damage == 0, t
    # but cutting the corner into a crop row end does damage
    m, _ = drive_metrics(g, [(-0.25, 0.5)])
    assert m.crop_damage == 1


def test_spray_needs_full_time():
    tgt = np.array([[4.0, 0.0], [8.0, 0.0]])
    need = 30  # 3 s at 100 ms
    m = make_metrics(1, targets=tgt)
    assert m.spray_ticks == need
    at = np.array([[4.05, 0.0]])
    for k in range(need - 1):
        assert m.update(100 * k, at, [True], [False]) == []
    # switch off for a tick: resets
    m.update(100 * need, at, [False], [False])
    for k in range(need - 1):
        assert m.update(100 * (need + 1 + k), at, [True], [False]) == []
    assert not m.sprayed.any()
    ev = m.update(10_000, at, [True], [False])
    assert [e["type"] for e in ev] == ["spray"]
    assert ev[0]["robot"] == 0 and ev[0]["target"] == 0
    assert m.sprayed.tolist() == [True, False]
    assert m.sprayed_by.tolist() == [0, -1]
    # target sprayed at most once
    for k in range(2 * need):
        assert m.update(20_000 + 100 * k, at, [True], [False]) == []


def test_spray_leaving_resets():
    tgt = np.array([[4.0, 0.0]])
    m = make_metrics(1, targets=tgt)
    at, away = np.array([[4.0, 0.0]]), np.array([[4.2, 0.0]])
    for k in range(20):
        m.update(100 * k, at, [True], [False])
    m.update(2000, away, [True], [False])
    for k in range(29):
        m.update(2100 + 100 * k, at, [True], [False])
    assert not m.sprayed[0]
    ev = m.update(9000, at, [True], [False])
    assert ev and ev[0]["type"] == "spray"


def test_spray_ticks_rounding():
    g = paper_geometry()
    mk = lambda spray_s, tick: Metrics(g, 0.3, np.zeros((0, 2)), spray_s, tick,
                                       np.zeros((1, 2))).spray_ticks
    assert mk(3.0, 100) == 30
    assert mk(0.3, 100) == 3
    assert mk(3.0, 70) == 43
    assert mk(0.05, 100) == 1


def test_home_and_makespan():
    gar = np.array([[-2.5, 0.0], [-2.5, -1.0]])
    m = make_metrics(2, garages=gar)
    off = np.zeros(2, bool)
    # at garage but not done: not home
    m.update(100, gar, off, np.array([False, False]))
    assert m.home_ms.tolist() == [-1, -1] and m.makespan_ms == -1
    ev = m.update(200, gar + [[0.05, 0.0], [1.0, 0.0]], off, np.array([True, True]))
    assert ev == [{"t_ms": 200, "type": "home", "robot": 0}]
    assert m.makespan_ms == -1
    ev = m.update(300, gar, off, np.array([True, True]))
    assert ev == [{"t_ms": 300, "type": "home", "robot": 1}]
    assert m.home_ms.tolist() == [200, 300]
    assert m.makespan_ms == 300
    assert m.update(400, gar, off, np.array([True, True])) == []
    assert m.summary()["makespan_s"] == pytest.approx(0.3)
    json.dumps(m.summary())


# -- picture -------------------------------------------------------------------

def test_picture_rotated(tmp_path):
    g = rotated_geometry(137.0)
    rng = np.random.default_rng(1)
    s = rng.uniform(0, 16, 10)
    t = rng.integers(0, 19, 10).astype(float)
    targets = g.to_world(s, t)
    sprayed = np.arange(10) % 2 == 0
    garages = g.to_world(np.full(4, -2.5), -np.arange(4.0))
    paths = [np.vstack([garages[i], g.row_ends(i + 1)[0], g.row_ends(i + 1)[1]])
             for i in range(4)]
    out = tmp_path / "field.png"
    from sim.studies.picture import draw
    draw(out, g, targets, sprayed, paths, garages, title="rotated 137°")
    data = out.read_bytes()
    assert data.startswith(b"\x89PNG")
    import struct
    w, h = struct.unpack(">II", data[16:24])
    assert (w, h) == (1400, 900)
