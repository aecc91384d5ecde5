"""sim.scenario: loading, defaults, overrides, random targets, validation."""
import json
import math
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from sim import scenario as sc  # noqa: E402
from sim.scenario import ScenarioError  # noqa: E402


def _on_row(field, p, tol=1e-3):
    """(j, along) if p lies within `tol` of a working path line within the row ends, else None."""
    al, off = field.local(*p)
    k = round(off / field.spacing)
    if not 0 <= k <= field.rows - 1:
        return None
    if abs(off - k * field.spacing) > tol:
        return None
    if not -tol <= al <= field.length + tol:
        return None
    return k + 1, al


# ---------------------------------------------------------------- the paper scenario

def test_paper_values():
    s = sc.load()
    assert s.name == "paper" and s.source == "paper"
    f = s.field
    assert f.a1 == (0.0, -9.0) and f.b1 == (16.0, -9.0)
    assert f.spacing == 1.0 and f.rows == 19 and f.headland == 2.0
    assert f.origin == (34.2, 117.2)
    r = s.robots
    assert r.count == 4 and r.priorities == [0, 1, 2, 3]
    assert r.speed == 0.5 and r.radius == 0.3 and r.turn_rate == 90.0
    assert r.garage == [(-2.5, 0.0), (-2.5, -1.0), (-2.5, -2.0), (-2.5, -3.0)]
    t = s.targets
    assert t.count == 35 and t.seed == 1 and t.assignment == "random"
    assert len(t.points) == 35 and len(t.owners) == 35
    assert all(0 <= o < 4 for o in t.owners)
    assert s.timing.tick == 0.1 and s.timing.spray == 3.0
    assert s.timing.safe_distance == 1.0 and s.timing.max_time == 1800.0
    assert (s.radio.loss, s.radio.delay, s.radio.range) == (0.0, 0.0, 0.0)
    assert (s.gnss.rate, s.gnss.noise, s.gnss.fix) == (10.0, 0.0, "rtk")
    assert s.seed == 1


def test_paper_path_and_builtins():
    p = sc.paper_path()
    assert p.name == "paper.toml" and p.is_file()
    for name in ("paper", "rotated", "headon", "large"):
        q = sc.builtin(name)
        assert q.is_file() and q.name == name + ".toml"
        s = sc.load(name)
        assert s.source == name and s.name == name
    assert sc.load("paper") == sc.load(None)
    assert sc.load("paper.toml") == sc.load(None)
    by_path = sc.load(sc.paper_path())
    assert by_path.source == str(sc.paper_path()) and by_path.name == "paper"
    assert by_path.to_dict() | {"source": "paper"} == sc.load().to_dict()
    with pytest.raises(ScenarioError, match="nosuch"):
        sc.builtin("nosuch")


def test_row_geometry_paper():
    f = sc.load().field
    assert f.row(1) == ((0.0, -9.0), (16.0, -9.0))
    assert f.row(10) == ((0.0, 0.0), (16.0, 0.0))
    assert f.row(19) == ((0.0, 9.0), (16.0, 9.0))
    assert f.normal == (-0.0, 1.0) or f.normal == (0.0, 1.0)


def test_to_dict_json_and_round_trip():
    s = sc.load()
    d = s.to_dict()
    text = json.dumps(d)
    back = json.loads(text)
    assert back["field"]["a1"] == [0.0, -9.0]
    assert back["targets"]["points"] == [list(p) for p in s.targets.points]
    assert sc.from_dict(back) == s
    h = sc.load("headon")
    assert sc.from_dict(json.loads(json.dumps(h.to_dict()))) == h


# ---------------------------------------------------------------- overrides

def test_override_robots_targets_seed():
    base = sc.load()
    s = sc.load(robots=2, targets=10, seed=7)
    assert s.robots.count == 2 and s.robots.priorities == [0, 1]
    assert s.robots.garage == [(-2.5, 0.0), (-2.5, -1.0)]
    assert s.targets.count == 10 and len(s.targets.points) == 10
    assert all(o in (0, 1) for o in s.targets.owners)
    assert s.targets.seed == 7 and s.seed == 7
    assert s.targets.points != base.targets.points[:10]
    one = sc.load(robots=1)
    assert one.robots.priorities == [0] and one.targets.owners == [0] * 35
    # the target set does not depend on the robot count (only the owners do)
    assert one.targets.points == base.targets.points


def test_override_robots_keeps_priorities_given_for_n(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[robots]\ncount = 2\npriorities = [1, 0]\n")
    assert sc.load(p).robots.priorities == [1, 0]
    assert sc.load(p, robots=2).robots.priorities == [1, 0]
    assert sc.load(p, robots=3).robots.priorities == [0, 1, 2]


def test_garage_extension_8_robots():
    s = sc.load(robots=8)
    assert s.robots.count == 8 and s.robots.priorities == list(range(8))
    assert s.robots.garage == [(-2.5, -float(i)) for i in range(8)]


def test_garage_extension_one_slot_and_diagonal(tmp_path):
    p = tmp_path / "g1.toml"
    p.write_text("[robots]\ncount = 3\ngarage = [[-3.0, 2.0]]\n")
    assert sc.load(p).robots.garage == [(-3.0, 2.0), (-3.0, 1.0), (-3.0, 0.0)]
    q = tmp_path / "g2.toml"
    q.write_text("[robots]\ncount = 4\ngarage = [[-3.0, 0.0], [-3.5, -0.5]]\n")
    assert sc.load(q).robots.garage == [(-3.0, 0.0), (-3.5, -0.5), (-4.0, -1.0), (-4.5, -1.5)]


def test_garage_extension_rotated_stays_outside():
    s = sc.load("rotated", robots=10)
    f = s.field
    assert len(s.robots.garage) == 10
    for g in s.robots.garage:
        al, _ = f.local(*g)
        assert al == pytest.approx(-2.5, abs=1e-5)


# ---------------------------------------------------------------- random targets

def test_targets_deterministic_per_seed():
    a = sc.load(seed=3)
    b = sc.load(seed=3)
    c = sc.load(seed=4)
    assert a.targets.points == b.targets.points and a.targets.owners == b.targets.owners
    assert a.targets.points != c.targets.points


def test_targets_known_values_seed1():
    # pins the generator (numpy default_rng / PCG64 is stable across versions and machines)
    t = sc.load().targets
    assert t.points[:3] == [(3.552, -1.007), (4.435, -0.311), (11.755, 4.681)]
    assert t.owners[:5] == [1, 2, 3, 1, 0]


@pytest.mark.parametrize("name", ["paper", "rotated"])
@pytest.mark.parametrize("seed", [1, 2, 99])
def test_targets_beside_row_lines(name, seed):
    # plants on the ridges: within 0.4 spacing of their working path, some of them far off it
    s = sc.load(name, seed=seed, targets=200)
    f = s.field
    rows_seen = set()
    offsets = []
    for p in s.targets.points:
        hit = _on_row(f, p, tol=0.4 * f.spacing + 1e-3)
        al, off = f.local(*p)
        offsets.append(abs(off - round(off / f.spacing) * f.spacing))
        assert hit is not None, p
        j, al = hit
        assert 0.5 - 1e-3 <= al <= f.length - 0.5 + 1e-3
        rows_seen.add(j)
        # mm resolution
        assert abs(p[0] * 1000 - round(p[0] * 1000)) < 1e-6
        assert abs(p[1] * 1000 - round(p[1] * 1000)) < 1e-6
    assert len(rows_seen) > 10
    assert set(s.targets.owners) == {0, 1, 2, 3}
    assert max(offsets) > 0.3 * f.spacing and min(offsets) < 0.05 * f.spacing


def test_zero_targets():
    s = sc.load(targets=0)
    assert s.targets.count == 0 and s.targets.points == [] and s.targets.owners == []


def test_rotated_geometry():
    s = sc.load("rotated")
    f = s.field
    assert f.length == pytest.approx(16.0, abs=1e-6)
    ux, uy = f.unit
    assert math.degrees(math.atan2(uy, ux)) == pytest.approx(30.0, abs=1e-6)
    paper = sc.load()
    # garages are the paper's rotated about a1: same (along, offset)
    for g, h in zip(s.robots.garage, paper.robots.garage):
        assert f.local(*g) == pytest.approx(paper.field.local(*h), abs=1e-5)


# ---------------------------------------------------------------- headon

def test_headon_geometry():
    s = sc.load("headon")
    f = s.field
    assert s.robots.count == 2 and s.robots.priorities == [0, 1]
    g0, g1 = s.robots.garage
    assert g0[0] < 0 and g1[0] > f.length
    assert s.targets.assignment == "explicit"
    assert s.targets.owners == [0, 1]
    assert s.targets.of(0) == [(12.0, 0.0)] and s.targets.of(1) == [(4.0, 0.0)]
    for p in s.targets.points:
        assert f.nearest_row(*p) == 10
        assert _on_row(f, p)[0] == 10
    # symmetric approach: both garages equally far from their row-10 end
    a10, b10 = f.row(10)
    assert math.dist(g0, a10) == pytest.approx(math.dist(g1, b10))


def test_explicit_targets_robot_override_keeps_points(tmp_path):
    s = sc.load("headon", seed=5)
    assert s.targets.points == [(12.0, 0.0), (4.0, 0.0)] and s.seed == 5
    # --targets with another count replaces the explicit points by random ones
    r = sc.load("headon", targets=6)
    assert r.targets.assignment == "random" and len(r.targets.points) == 6


# ---------------------------------------------------------------- validation

BAD = [
    # (id, toml text, key the message must name)
    ("syntax", "[field\nspacing = 1", "TOML"),
    ("unknown-section", "[feild]\nspacing = 1.0", "feild"),
    ("unknown-key", "[field]\nspaceing = 1.0", "spaceing"),
    ("unknown-top", "robots = 3", "robots"),
    ("unknown-top-key", "colour = 3", "colour"),
    ("unknown-top-table", "[colour]\nred = 1", "colour"),
    ("spacing-zero", "[field]\nspacing = 0.0", "spacing"),
    ("spacing-neg", "[field]\nspacing = -1.0", "spacing"),
    ("spacing-type", "[field]\nspacing = \"1\"", "spacing"),
    ("a1-eq-b1", "[field]\na1 = [1.0, 1.0]\nb1 = [1.0, 1.0]", "b1"),
    ("a1-type", "[field]\na1 = [1.0]", "a1"),
    ("rows-zero", "[field]\nrows = 0", "rows"),
    ("rows-float", "[field]\nrows = 19.0", "rows"),
    ("rows-too-many", "[field]\nrows = 255", "rows"),
    ("headland-neg", "[field]\nheadland = -1.0", "headland"),
    ("headland-narrow", "[field]\nheadland = 0.7", "headland"),
    ("lat", "[field]\norigin = [89.5, 0.0]", "origin"),
    ("lat-neg", "[field]\norigin = [-89.0, 0.0]", "origin"),
    ("lon", "[field]\norigin = [34.0, 181.0]", "origin"),
    ("count-zero", "[robots]\ncount = 0", "count"),
    ("count-bool", "[robots]\ncount = true", "count"),
    ("prio-more", "[robots]\ncount = 2\npriorities = [0, 1, 2]", "priorities"),
    ("prio-fewer", "[robots]\ncount = 3\npriorities = [0, 1]", "priorities"),
    ("prio-dup", "[robots]\ncount = 2\npriorities = [1, 1]", "priorities"),
    ("prio-type", "[robots]\ncount = 2\npriorities = [0, \"1\"]", "priorities"),
    ("speed", "[robots]\nspeed = 0.0", "speed"),
    ("radius", "[robots]\nradius = -0.1", "radius"),
    ("turn-rate", "[robots]\nturn_rate = 0", "turn_rate"),
    ("garage-type", "[robots]\ngarage = [1.0, 2.0]", "garage"),
    ("garage-triple", "[robots]\ngarage = [[1.0, 2.0, 3.0]]", "garage"),
    ("garage-empty", "[robots]\ngarage = []", "garage"),
    ("garage-inside", "[robots]\ncount = 1\ngarage = [[8.0, 0.3]]", "garage"),
    ("garage-extended-inside",
     "[robots]\ncount = 3\ngarage = [[-2.5, 0.0], [-1.0, 0.0]]", "garage"),
    ("targets-neg", "[targets]\ncount = -1", "count"),
    ("assignment", "[targets]\nassignment = \"roundrobin\"", "assignment"),
    ("owners-range", "[targets]\npoints = [[1.0, 0.0]]\nowners = [4]", "owners"),
    ("owners-neg", "[targets]\npoints = [[1.0, 0.0]]\nowners = [-1]", "owners"),
    ("owners-len", "[targets]\npoints = [[1.0, 0.0], [2.0, 0.0]]\nowners = [0]", "owners"),
    ("owners-missing", "[targets]\npoints = [[1.0, 0.0]]", "points"),
    ("count-mismatch", "[targets]\ncount = 3\npoints = [[1.0, 0.0]]\nowners = [0]", "count"),
    ("explicit-no-points", "[targets]\nassignment = \"explicit\"", "assignment"),
    ("target-past-end", "[targets]\npoints = [[16.5, 0.0]]\nowners = [0]", "points"),
    ("target-before-start", "[targets]\npoints = [[-0.1, 0.0]]\nowners = [0]", "points"),
    ("target-beyond-rows", "[targets]\npoints = [[3.0, 9.6]]\nowners = [0]", "points"),
    ("target-below-rows", "[targets]\npoints = [[3.0, -9.6]]\nowners = [0]", "points"),
    ("tick", "[timing]\ntick = 0.0", "tick"),
    ("spray", "[timing]\nspray = -1.0", "spray"),
    ("safe-touch", "[timing]\nsafe_distance = 0.6", "safe_distance"),
    ("max-time", "[timing]\nmax_time = 0.0", "max_time"),
    ("loss-high", "[radio]\nloss = 1.5", "loss"),
    ("loss-neg", "[radio]\nloss = -0.1", "loss"),
    ("delay", "[radio]\ndelay = -0.5", "delay"),
    ("range", "[radio]\nrange = -1.0", "range"),
    ("rate", "[gnss]\nrate = 0.0", "rate"),
    ("noise", "[gnss]\nnoise = -0.01", "noise"),
    ("fix", "[gnss]\nfix = \"rtkk\"", "fix"),
    ("nan", "[gnss]\nnoise = nan", "noise"),
    ("section-not-table", "field = 3", "field"),
]


@pytest.mark.parametrize("text,key", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_validation_errors(tmp_path, text, key):
    p = tmp_path / "bad.toml"
    p.write_text(text + "\n")
    with pytest.raises(ScenarioError) as ei:
        sc.load(p)
    msg = str(ei.value)
    assert "\n" not in msg
    assert "bad.toml" in msg
    assert key in msg
    assert isinstance(ei.value, ValueError)


def test_error_message_format(tmp_path):
    p = tmp_path / "paper.toml"
    p.write_text("[field]\nspacing = 0.0\n")
    with pytest.raises(ScenarioError) as ei:
        sc.load(p)
    assert str(ei.value).endswith("[field] spacing = 0.0: must be > 0")


def test_unreadable_file(tmp_path):
    with pytest.raises(ScenarioError) as ei:
        sc.load(tmp_path / "missing.toml")
    assert "missing.toml" in str(ei.value) and "\n" not in str(ei.value)
    with pytest.raises(ScenarioError) as ei:
        sc.load(tmp_path)          # a directory
    assert "\n" not in str(ei.value)
    b = tmp_path / "bin.toml"
    b.write_bytes(b"\xff\xfe\x00[field]")
    with pytest.raises(ScenarioError) as ei:
        sc.load(b)
    assert "bin.toml" in str(ei.value) and "\n" not in str(ei.value)


def test_syntax_error_names_file_and_line(tmp_path):
    p = tmp_path / "syn.toml"
    p.write_text("[field]\nspacing = = 1\n")
    with pytest.raises(ScenarioError) as ei:
        sc.load(p)
    msg = str(ei.value)
    assert msg.startswith(str(p)) and "line 2" in msg and "\n" not in msg


@pytest.mark.parametrize("kw,key", [
    ({"robots": 0}, "count"), ({"targets": -1}, "count"), ({"robots": 2.5}, "count"),
    ({"seed": "x"}, "seed"),
])
def test_override_errors(kw, key):
    with pytest.raises(ScenarioError) as ei:
        sc.load(**kw)
    assert key in str(ei.value) and "\n" not in str(ei.value)


def test_override_owners_out_of_range_for_explicit():
    with pytest.raises(ScenarioError, match="owners"):
        sc.load("headon", robots=1)


def test_minimal_file_takes_paper_defaults(tmp_path):
    p = tmp_path / "empty.toml"
    p.write_text("")
    s = sc.load(p)
    paper = sc.load()
    assert s.name == "empty" and s.source == str(p)
    assert (s.field, s.robots, s.targets, s.timing, s.radio, s.gnss) == (
        paper.field, paper.robots, paper.targets, paper.timing, paper.radio, paper.gnss)


def test_more_robots_without_priorities_in_file(tmp_path):
    p = tmp_path / "six.toml"
    p.write_text("name = \"six\"\nseed = 42\n[robots]\ncount = 6\n")
    s = sc.load(p)
    assert s.name == "six" and s.seed == 42 and s.targets.seed == 1
    assert s.robots.priorities == list(range(6))
    assert s.robots.garage[-1] == (-2.5, -5.0)


def test_explicit_points_inside_tolerance(tmp_path):
    p = tmp_path / "ok.toml"
    # half a spacing off row 1 (toward outside) is still in; row ends inclusive
    p.write_text("[targets]\npoints = [[0.0, -9.5], [16.0, 9.5005], [8.0, 0.4]]\nowners = [0, 1, 3]\n")
    s = sc.load(p)
    assert s.targets.assignment == "explicit" and s.targets.count == 3


def test_vertical_rows_any_orientation(tmp_path):
    # rows parallel to the y axis: left normal of +y is -x
    p = tmp_path / "vert.toml"
    p.write_text("[field]\na1 = [0.0, 0.0]\nb1 = [0.0, 10.0]\nrows = 5\n"
                 "[robots]\ngarage = [[1.0, -3.0], [0.0, -3.0]]\n")
    s = sc.load(p)
    f = s.field
    assert f.row(3)[0] == pytest.approx((-2.0, 0.0))
    for pt in s.targets.points:
        assert _on_row(f, pt, tol=0.4 * f.spacing + 1e-3) is not None
