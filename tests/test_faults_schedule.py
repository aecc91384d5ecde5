"""Fault schedules: --fault SPEC and [[faults]] tables, validation, round trips."""
import pytest

from sim.faults.schedule import KINDS, PARAMS, parse_spec, validate
from sim.scenario import ScenarioError, from_dict, load, resolved_toml


def err(where, value, why):
    return ValueError("%s = %r: %s" % (where, value, why))


def test_spec_parses_every_value_form():
    d = parse_spec("partition at=60 duration=30 groups=0,1/2,3")
    assert d == {"kind": "partition", "at": 60, "duration": 30, "groups": [[0, 1], [2, 3]]}
    assert parse_spec("loss p=0.3 robots=1") == {"kind": "loss", "p": 0.3, "robots": [1]}
    assert parse_spec("gnss_wrong offset=0.5,-0.2")["offset"] == [0.5, -0.2]
    assert parse_spec("kind=radio_off direction=tx")["direction"] == "tx"


@pytest.mark.parametrize("spec", [
    "partition at=60 duration=30 groups=0,1/2,3",
    "loss at=1.5 p=0.3 from=0 to=2,3",
    "burst p_gb=0.1 p_bg=0.3 loss_good=0 loss_bad=0.9",
    "delay at=10 duration=20 delay=0.5 jitter=0.25",
    "duplicate p=0.2 robots=1,2", "corrupt p=0.5", "radio_off direction=rx robots=3",
    "range range=3", "gnss_off at=5 duration=2 robots=0", "gnss_stuck duration=1",
    "gnss_wrong offset=0.5,-0.2", "gnss_degraded quality=single", "gnss_noise sigma=0.05",
    "gnss_garbage p=0.1", "gnss_slow rate=2", "kill at=30 robots=1", "pause at=3 duration=2",
    "restart at=3 duration=4 robots=2", "disconnect at=1 duration=5 robots=0",
    "router_restart at=2 duration=3",
])
def test_spec_round_trip(spec):
    f = validate([parse_spec(spec)], 4, err)[0]
    g = validate([parse_spec(f.spec())], 4, err)[0]
    assert f == g and f.spec() == g.spec()
    assert validate([f.as_dict()], 4, err)[0] == f


def test_every_kind_has_its_parameters():
    assert set(PARAMS) == set(KINDS)


def test_activity_window_and_hits():
    f = validate([parse_spec("loss at=2 duration=3 p=1 robots=1,2")], 4, err)[0]
    assert (f.start_ms, f.end_ms) == (2000, 5000)
    assert not f.active(1999) and f.active(2000) and f.active(4999) and not f.active(5000)
    assert f.hits(1) and not f.hits(0)
    g = validate([parse_spec("gnss_off at=1")], 4, err)[0]
    assert g.end_ms is None and g.active(10 ** 9) and g.hits(3)


@pytest.mark.parametrize("spec,msg", [
    ("loss p=2", "p = 2.0: must be a probability in [0, 1]"),
    ("loss", "p = None: missing"),
    ("lost p=0.1", 'kind = "lost": unknown fault kind'),
    ("loss p=0.1 q=3", "q = 3: unknown key for loss"),
    ("partition groups=0,1/1,2", "robot 1 is in two groups"),
    ("partition groups=0,1", "two or more groups"),
    ("kill duration=3", "a kill happens once"),
    ("restart at=3", "a restart needs a duration"),
    ("loss p=0.1 robots=7", "robot 7 is not in the run (ids 0..3)"),
    ("delay delay=-1", "delay = -1.0: must be >= 0"),
    ("radio_off direction=up", "must be one of tx, rx, both"),
    ("gnss_degraded quality=dgps", "must be one of float, single, none"),
    ("gnss_wrong offset=1", "must be a pair"),
    ("loss at=-1 p=0.1", "at = -1.0: must be >= 0"),
    ("loss duration=0 p=0.1", "must be > 0"),
    ("router_restart duration=1 robots=1", "give no robots"),
    ("loss p", "expected key=value"),
])
def test_bad_specs_give_one_line(spec, msg):
    sc = load("paper")
    with pytest.raises(ScenarioError) as e:
        sc.add_faults([spec])
    text = str(e.value)
    assert msg in text and "\n" not in text and text.startswith("--fault ")


def test_faults_table_in_a_scenario_file(tmp_path):
    p = tmp_path / "f.toml"
    p.write_text('[[faults]]\nkind = "partition"\nat = 60\nduration = 30\n'
                 'groups = [[0, 1], [2, 3]]\n\n[[faults]]\nkind = "loss"\np = 0.3\n'
                 'robots = [1]\n')
    sc = load(str(p))
    assert [f.kind for f in sc.faults] == ["partition", "loss"]
    assert sc.faults[0].params["groups"] == [[0, 1], [2, 3]]
    assert from_dict(sc.to_dict()) == sc
    p.write_text('[[faults]]\nkind = "loss"\np = 1.3\n')
    with pytest.raises(ScenarioError, match=r"f.toml: \[\[faults\]\]\[0\] \(loss\) p = 1.3: "
                                            r"must be a probability"):
        load(str(p))


def test_resolved_scenario_reloads_to_the_same(tmp_path):
    sc = load("paper", robots=6, targets=12, seed=3)
    sc.add_faults(["partition at=5 duration=3 groups=0,1/2,3,4,5", "gnss_noise sigma=0.02"])
    p = tmp_path / "scenario.toml"
    p.write_text(resolved_toml(sc))
    back = load(str(p))
    assert back.robots == sc.robots          # garages placed automatically, written out
    assert back.targets.points == sc.targets.points and back.targets.owners == sc.targets.owners
    assert back.faults == sc.faults and back.timing == sc.timing and back.seed == sc.seed
