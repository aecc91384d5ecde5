"""Regression tests for "safe and live under faults": headland coordination
under radio delay, short radio range, radio loss, GNSS noise, tight garages and
large fleets. Whole runs on the in-memory bus (inproc, lockstep). Every case
must be collision-free, crop-safe and complete (all targets sprayed, all
robots home).

Scenario files are in tests/scenarios/coordination/ (the two user reports are
copies of /work/shared/scenarios/); the small cases are built from dicts with
``sim.scenario.from_dict``. A failing case names its run folder: its
scenario.toml repeats the run with ``ridgelink run FILE --transport inproc``."""
import copy
import math
import pathlib

import pytest
from hypothesis import Phase, given, settings, strategies as st

from runs import assert_clean
from sim.faults.checker import one_line
from sim.running.launcher import run
from sim.scenario import ScenarioError, builtin_names, from_dict, load
from sim.studies.sweep import pool_results
from test_faults_runs import track

SCENARIOS = pathlib.Path(__file__).parent / "scenarios" / "coordination"
PAPER = load("paper")
# sim/scenario.py rejects garages closer than 2 * radius + 0.1 m ("would touch")
MIN_GAP = round(2.0 * PAPER.robots.radius + 0.1, 6)


# ---------------------------------------------------------------- helpers

def scenario(name, *, robots=None, targets=None, seed=None, **radio):
    """A built-in or a file of tests/scenarios/coordination, as `ridgelink run
    NAME --robots --targets --seed --radio-loss/-delay/-range` would load it."""
    path = name if name in builtin_names() else str(SCENARIOS / name)
    sc = load(path, robots=robots, targets=targets, seed=seed)
    for key, value in radio.items():
        setattr(sc.radio, key, value)
    return sc


def execute(job):
    """(scenario, out folder) -> summary; picklable, for a pool."""
    sc, out = job
    return run(sc, "itinerary", str(out), transport="inproc", picture=False)


def describe(s, out=None):
    """One line of what went wrong in a run."""
    not_home = [r["id"] for r in s["per_robot"] if r["time_s"] is None]
    end = "timed out" if s["timed_out"] else "stalled" if s["stalled"] else "ended"
    line = ("%s; collisions %d, crop damage %d, sprayed %d/%d, not home %s, %s at %.1f s"
            % (one_line(s["verdict"]), s["collisions"], s["crop_damage"], s["targets_sprayed"],
               s["targets_total"], not_home, end, s["sim_time_s"]))
    return line + ("; run in %s" % out if out else "")


def check(s, out=None):
    """Safe and complete (runs.assert_clean), with a readable failure."""
    try:
        assert_clean(s)
    except AssertionError as e:
        raise AssertionError(describe(s, out)) from e


def check_all(jobs, workers=2):
    """Run {label: (scenario, out)} on both cores; every run must be clean."""
    labels = list(jobs)
    # (not fork: this process may have run Zenoh sessions, see sweep.pool_context)
    results = list(pool_results(execute, [jobs[k] for k in labels], workers, ordered=True))
    bad = []
    for label, s in zip(labels, results):
        try:
            check(s, jobs[label][1])
        except AssertionError as e:
            bad.append("%s: %s" % (label, e))
    if bad:
        pytest.fail("%d of %d runs failed:\n" % (len(bad), len(labels)) + "\n".join(bad))


# ---------------------------------------------------------------- 1. radio delay

@pytest.mark.parametrize("seed", [3, 5])
def test_paper_radio_delay(seed, tmp_path):
    check(execute((scenario("paper", seed=seed, delay=0.5), tmp_path)), tmp_path)


# ---------------------------------------------------------------- 2. radio range

@pytest.mark.parametrize("seed", [1, 3, 4])
def test_paper_short_radio_range(seed, tmp_path):
    check(execute((scenario("paper", seed=seed, range=4.0), tmp_path)), tmp_path)


# ---------------------------------------------------------------- 2b. no faults at all

def test_paper_seed_86_crossing_into_a_last_row(tmp_path):
    # (chaos run 85 of 2026-12-17 stalled before its faults began) a robot
    # crossing round the field's end into a row was taken to enter it from
    # the side it was still on, and a robot whose last row that was flipped
    # its direction every tick, both ways taken
    check(execute((scenario("paper", seed=86), tmp_path)), tmp_path)


# ---------------------------------------------------------------- 3. centred garages, noisy GNSS

def test_centred_garages_noisy_gnss(tmp_path):
    sc = scenario("centred-garages-noisy.toml")
    assert sc.gnss.noise == 0.03 and {g[0] for g in sc.robots.garage} == {-2.5}
    check(execute((sc, tmp_path)), tmp_path)


# ---------------------------------------------------------------- 4. diagonal field, 5 robots

@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_diagonal_no_loss(seed, tmp_path):
    check(execute((scenario("diagonal-5-robots.toml", seed=seed, loss=0.0), tmp_path)),
          tmp_path)


@pytest.mark.parametrize("seed", [5, 2, 3])
def test_diagonal_own_loss(seed, tmp_path):
    sc = scenario("diagonal-5-robots.toml", seed=seed)
    assert sc.radio.loss == 0.2
    check(execute((sc, tmp_path)), tmp_path)


# ---------------------------------------------------------------- 5. parking beside a parked neighbour

def tight_garages(layout, robots, rows, spacing):
    """Garage slots MIN_GAP apart: a column 2.5 m before the A ends centred on
    the field ("column"), or the paper's column going on below row 1 ("tail")."""
    if layout == "tail":
        return [[-2.5, 0.0], [-2.5, -MIN_GAP]]     # the loader extends the step
    mid = (rows - 1) * spacing / 2.0
    return [[-2.5, round(mid + MIN_GAP * (k - (robots - 1) / 2.0), 6)] for k in range(robots)]


def test_loader_minimum_garage_gap():
    """Case 5 is at the limit: any closer and the loader refuses the garages."""
    d = {"robots": {"count": 2, "garage": [[-2.5, 0.0], [-2.5, -MIN_GAP]]}}
    assert from_dict(d).robots.garage[1] == (-2.5, -MIN_GAP)
    d["robots"]["garage"][1][1] += 0.001
    with pytest.raises(ScenarioError, match="would touch"):
        from_dict(d)


@pytest.mark.parametrize("layout", ["column", "tail"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_parking_beside_a_parked_neighbour(layout, seed, tmp_path):
    sc = from_dict({
        "name": "tight-garages-%s" % layout,
        "field": {"a1": [0.0, 0.0], "b1": [10.0, 0.0], "spacing": 1.0, "rows": 6},
        "robots": {"count": 4, "garage": tight_garages(layout, 4, 6, 1.0)},
        "targets": {"count": 12, "seed": seed, "assignment": "random"},
    })
    gaps = [math.dist(a, b) for a, b in zip(sc.robots.garage, sc.robots.garage[1:])]
    assert gaps == pytest.approx([MIN_GAP] * 3)
    s = execute((sc, tmp_path))
    check(s, tmp_path)
    # home means in the slot, not stopped a safe distance short of it
    for i, g in enumerate(sc.robots.garage):
        x, y, _ = track(tmp_path, i)[max(track(tmp_path, i))]
        assert math.dist((x / 1000.0, y / 1000.0), g) <= 0.1, (i, g, x, y)


# ---------------------------------------------------------------- 6. larger fleets

@pytest.mark.slow
@pytest.mark.parametrize("targets", [15, 25, 35, 45])
def test_eight_robots_on_the_paper_field(targets, tmp_path):
    check_all({"seed %d" % seed: (scenario("paper", robots=8, targets=targets, seed=seed),
                                  tmp_path / ("seed%d" % seed))
               for seed in range(1, 11)})


@pytest.mark.slow
def test_sixteen_robots_on_forty_rows(tmp_path):
    sc = scenario("paper-40-rows-16-robots.toml")
    assert (sc.robots.count, sc.field.rows, len(sc.targets.points)) == (16, 40, 80)
    assert (sc.field.length, sc.field.spacing) == (PAPER.field.length, PAPER.field.spacing)
    check(execute((sc, tmp_path)), tmp_path)


# ---------------------------------------------------------------- 7. more than 16 peers

@pytest.mark.slow
def test_thirty_two_robots_on_sixty_four_rows(tmp_path):
    # Each robot keeps the 16 nearest of its 31 peers (evicting the farthest
    # when a nearer one is heard), and asks for echoes only from the peers
    # that surely keep it (nearer than half its table's reach): safe and
    # complete.
    sc = scenario("paper-64-rows-32-robots.toml")
    assert (sc.robots.count, sc.field.rows) == (32, 64)
    s = execute((sc, tmp_path))
    check(s, tmp_path)


# ---------------------------------------------------------------- 8. partitions, dead robots

def faulted(seed, faults, transport="inproc", targets=None):
    sc = load("paper", seed=seed, targets=targets)
    sc.add_faults(list(faults))
    return sc, transport


PARTITIONS = {
    # chaos run 125 of 2026-12-15 (a collision under the time-based grant):
    # two overlapping partitions cut robot 1 off for 61 s
    "chaos-125": faulted(126, ["partition at=365.2 duration=35.4 groups=2,3/0,1",
                               "gnss_stuck at=396 duration=7.4 robots=0,1,2",
                               "corrupt at=225.4 duration=44.1 p=0.214",
                               "partition at=382 duration=44.5 groups=1/0,2,3"]),
    # cut-offs inside the envelope, each while robots change rows
    "halves": faulted(2, ["partition at=40 duration=25 groups=0,1/2,3",
                          "partition at=150 duration=25 groups=0,2/1,3"]),
    "one-alone": faulted(3, ["partition at=90 duration=28 groups=3/0,1,2",
                             "radio_off at=200 duration=20 robots=1 direction=rx"]),
    "deaf-and-late": faulted(4, ["radio_off at=30 duration=25 robots=0 direction=tx",
                                 "delay at=100 duration=120 delay=1.0 jitter=0.5"]),
}


@pytest.mark.parametrize("name", sorted(PARTITIONS))
def test_partitions(name, tmp_path):
    # A robot that is not heard gets no echo and claims nothing new; robots
    # cut off from each other finish the moves they hold and wait.
    sc, transport = PARTITIONS[name]
    s = run(sc, "itinerary", str(tmp_path), transport=transport, picture=False)
    assert s["verdict"]["safe"] and s["verdict"]["live"], describe(s, tmp_path)
    check(s, tmp_path)


# Cut off for longer than the takeover time (15 s here) and shorter than
# gone_ms: the others take the robot over; heard again, it is told so and
# gives away what it has not sprayed (firmware/takeover.py, rule 2). Both
# found while making that work: a taker that split after the cut healed
# gave the returning robot a block, and takers splitting at different
# times split different sets; in each case targets were left.
HEALED = {
    "one-back-in-a-row": (1, "partition at=150 duration=25 groups=1/0,2,3", 1, "inproc"),
    # (over Zenoh: robot processes, as a user runs them)
    "one-back-late": (3, "partition at=200 duration=25 groups=2/0,1,3", 2, "zenoh"),
}


@pytest.mark.parametrize("name", sorted(HEALED))
def test_a_robot_taken_over_and_heard_again_gives_its_targets_away(name, tmp_path):
    seed, fault, back, transport = HEALED[name]
    sc, _ = faulted(seed, [fault])
    sc.robots.takeover = 15.0
    s = run(sc, "itinerary", str(tmp_path), transport=transport, picture=False)
    assert s["verdict"]["safe"] and s["verdict"]["live"], describe(s, tmp_path)
    assert s["targets_sprayed"] == s["targets_total"], describe(s, tmp_path)
    robots = s["per_robot"]
    given = robots[back]["given_away"]
    assert given > 0 and robots[back]["taken_over"] == 0
    # it gives away only what the others took (less what it sprayed while
    # cut off: those they could not see sprayed, and spray again)
    taken = sum(r["taken_over"] for r in robots)
    assert given <= taken and s["targets_resprayed"] <= taken - given + 1, describe(s, tmp_path)
    assert all(r["given_away"] == 0 for r in robots if r["id"] != back)


def test_slow_fixes_at_a_lane_corner(tmp_path):
    # chaos run 114 of 2026-12-17: three robots follow each other down the
    # A lane to row 1 on slow fixes; the front one overshoots the corner,
    # took the lane to run the other way and detoured out of its follower's
    # way, which took it for an obstacle: a 400 s standoff at the corner
    sc, _ = faulted(115, ["gnss_slow at=7.2 duration=36.2 robots=0,2,3 rate=1.71",
                          "partition at=459.6 duration=23.2 groups=3/0,1,2"])
    s = run(sc, "itinerary", str(tmp_path), picture=False)
    assert s["verdict"]["safe"] and s["verdict"]["live"], describe(s, tmp_path)
    assert s["makespan_s"] < 800, describe(s, tmp_path)


def test_slow_fixes_do_not_overshoot_a_goal(tmp_path):
    # chaos run 86 of 2026-12-17: on fixes 2 Hz apart a robot drove on past
    # its lane point into the bottom strip (blind between fixes) and the one
    # following it, judging its goal clear, drove past its own into it
    sc, _ = faulted(87, ["gnss_noise at=181.1 duration=23 robots=2 sigma=0.022",
                         "partition at=215.5 duration=25 groups=1,2/0,3",
                         "gnss_slow at=7.8 duration=40.3 robots=0,1,2 rate=1.98",
                         "delay at=115.7 duration=46.1 robots=0,2 delay=0.627 jitter=0.455"])
    s = run(sc, "itinerary", str(tmp_path), picture=False)
    assert s["verdict"]["safe"] and s["verdict"]["live"], describe(s, tmp_path)


@pytest.mark.slow
def test_a_detour_passes_a_silent_robot_that_coasted_past_its_goal(tmp_path):
    # chaos run 185 of 2026-12-24: robot 1's process restarts on the A lane
    # 0.1 m short of its goal; its motors run on with the last command until
    # the watchdog stops them, 0.1 m past that goal. Robot 3 detours round
    # it and stepped back into the lane a corridor past where it could be
    # "along its announced way, not beyond its goal": onto the body (0.6 m,
    # two radii). Now a silent robot may stand up to a coast past its goal.
    sc, _ = faulted(186, ["restart at=202.3 duration=14.5 robots=1"])
    s = run(sc, "itinerary", str(tmp_path), transport="zenoh", picture=False)
    assert s["verdict"]["safe"] and s["verdict"]["live"], describe(s, tmp_path)
    assert s["min_distance_m"] > 0.7, describe(s, tmp_path)


DEAD = {
    # chaos runs 127 and 54 of 2026-12-15 (stalled behind the dead robots)
    "dead-in-a-row": faulted(128, ["kill at=202.2 robots=3",
                                   "duplicate at=289.6 duration=34.4 robots=0,1 p=0.238",
                                   "partition at=226.2 duration=15.3 groups=0,2,3/1",
                                   "gnss_degraded at=388.2 duration=18.8 quality=float",
                                   "range at=308.9 duration=50.6 range=4.67"], "zenoh"),
    "dead-at-a-row-end": faulted(55, ["duplicate at=385.5 duration=59.9 p=0.228",
                                      "gnss_noise at=123.7 duration=14.3 robots=0,2 sigma=0.0233",
                                      "kill at=131.2 robots=0", "kill at=233.9 robots=2",
                                      "gnss_garbage at=279.8 duration=50.4 robots=0,1,2,3 p=0.458"],
                                 "zenoh"),
    # chaos run 94 of 2026-12-17: killed while paused, the body coasted on
    # past where its last frame put it (the motor watchdog); a detour back
    # into the lane grazed it, and the robot in the row it blocks stalled
    "dead-on-the-lane": faulted(95, ["range at=130.8 duration=25 robots=1,2,3 range=4.43",
                                     "delay at=26.9 duration=54.2 robots=0,1 delay=0.726 jitter=0.431",
                                     "kill at=233.8 robots=0",
                                     "pause at=231.3 duration=11.9 robots=0,1,2,3"], "zenoh"),
    # chaos run 74 of 2026-12-17: killed in row 13, 0.44 m short of another
    # robot's target: no room to spray it from either end, the other turned
    # back from each end in turn until max_time; now given up (and put down
    # to the dead robot by the checker: its body stands where it is sprayed)
    "dead-beside-a-target": faulted(75, ["kill at=133.3 robots=3",
                                         "delay at=323.3 duration=54.2 delay=0.761 jitter=0.459",
                                         "gnss_stuck at=170.4 duration=4.7",
                                         "range at=235.5 duration=15.6 range=5.43",
                                         "gnss_stuck at=150.6 duration=5.5 robots=0,1,2"], "zenoh"),
    # found while trying MicroPython robots (2026-12-18): robot 2 restarts
    # 20 s after robot 1 died, with an empty peer table; it brushed the
    # body at 0.5999 m until the NVS record kept silent robots
    "restart-after-a-kill": faulted(2, ["kill at=60 robots=1",
                                        "restart at=80 duration=3 robots=2"], "zenoh", targets=8),
}


@pytest.mark.slow
@pytest.mark.parametrize("name,takeover", [(n, 30.0) for n in sorted(DEAD)]
                         + [("dead-beside-a-target", 0.0)])
def test_dead_robots_are_worked_round(name, takeover, tmp_path):
    # Silent for gone_ms, a robot is taken for dead: its claims no longer
    # bind, its body stays; the others finish all their own targets, and
    # with takeover on, the dead robot's too where there is room.
    sc, transport = DEAD[name]
    sc = copy.deepcopy(sc)
    sc.robots.takeover = takeover
    s = run(sc, "itinerary", str(tmp_path), transport=transport, picture=False)
    v = s["verdict"]
    assert v["safe"] and v["live"], describe(s, tmp_path)
    assert not v["unexplained_unsprayed"]
    # what the dead robots left is put down to them
    assert (s["targets_sprayed"] == s["targets_total"]) != bool(v["explained_unsprayed"])
    # a live robot gives a target up only for a dead body where it is sprayed
    live_left = [u["target"] for u in s["unsprayed"] if u["owner"] not in s["unresponsive"]]
    assert sorted(live_left) == sorted(
        int(t) for t, why in v["explained_unsprayed"].items() if why.startswith("no room"))
    assert sum(r["given_up"] for r in s["per_robot"]) >= len(live_left)


# ---------------------------------------------------------------- 9. property

@st.composite
def small_scenarios(draw):
    """A small field, 2-4 robots, automatic garages or a column beside the A
    ends at least MIN_GAP apart, 5-15 random targets, radio delay and loss,
    GNSS noise: a TOML-shaped dict for from_dict (printed when it fails)."""
    rows = draw(st.integers(3, 6))
    length = draw(st.integers(60, 120)) / 10.0          # 6-12 m
    spacing = draw(st.integers(90, 150)) / 100.0        # 0.9-1.5 m
    robots = draw(st.integers(2, 4))
    d = {
        "name": "coordination-property",
        "field": {"a1": [0.0, 0.0], "b1": [length, 0.0], "spacing": spacing, "rows": rows},
        "robots": {"count": robots},
        "targets": {"count": draw(st.integers(5, 15)), "seed": draw(st.integers(0, 9999)),
                    "assignment": "random"},
        # a live run of this size ends in a few hundred seconds
        "timing": {"max_time": 900.0},
        "radio": {"delay": draw(st.integers(0, 50)) / 100.0,
                  "loss": draw(st.integers(0, 30)) / 100.0},
        "gnss": {"noise": draw(st.integers(0, 30)) / 1000.0},
    }
    if draw(st.sampled_from(["automatic", "column"])) == "column":
        gap = draw(st.integers(round(MIN_GAP * 100), 120)) / 100.0
        x = -draw(st.integers(25, 35)) / 10.0
        mid = round((rows - 1) * spacing / 2.0, 3)
        d["robots"]["garage"] = [[x, round(mid + gap * (k - (robots - 1) / 2.0), 6)]
                                 for k in range(robots)]
    return d


@pytest.mark.slow
@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          phases=(Phase.explicit, Phase.generate))   # no shrinking: each example is a run
@given(d=small_scenarios())
def test_small_fields_are_safe_and_live(d, tmp_path_factory):
    out = tmp_path_factory.mktemp("prop")
    check(execute((from_dict(d), out)), out)


def test_every_row_left_worked_the_other_way(tmp_path):
    # Drawn by the test above once rows were worked from the nearer end
    # (2026-12-21): robots 0 and 1 at the B end of row 1, robots 2 and 3 at
    # the B ends of rows 2 and 3, each wanting row 1 last. Robot 0 deferred
    # rows 2 and 3 in turn every tick and nobody moved (stalled at 159 s);
    # now, every row left found worked towards it, it takes row 2 from the A
    # end, behind robot 2.
    d = {"name": "coordination-property",
         "field": {"a1": [0.0, 0.0], "b1": [9.9, 0.0], "spacing": 1.33, "rows": 4},
         "robots": {"count": 4, "garage": [[-3.4, 0.315], [-3.4, 1.435], [-3.4, 2.555],
                                           [-3.4, 3.675]]},
         "targets": {"count": 12, "seed": 87, "assignment": "random"},
         "timing": {"max_time": 900.0},
         "radio": {"delay": 0.47, "loss": 0.21}, "gnss": {"noise": 0.009}}
    s = execute((from_dict(d), tmp_path))
    check(s, tmp_path)
    assert s["per_robot"][0]["decisions"]["1a"] >= 2
