"""The home lane ([robots] home_lane, README "The home lane"): ways home on a
lane of their own, a corridor further out than the lane, where the field
has room; off by default."""
import copy

import pytest

from sim.running.configs import robot_configs
from sim.running.launcher import run
from sim.scenario import ScenarioError, from_dict, load


def test_off_by_default_and_laid_only_where_there_is_room():
    sc = load("paper")
    assert not sc.robots.home_lane
    assert {c["home_lane"] for c in robot_configs(sc, "itinerary")} == {0}
    sc.robots.home_lane = True
    # lane 0.5 m beyond the row ends, then a corridor (0.7 m) and 0.1 m
    assert {c["home_lane"] for c in robot_configs(sc, "itinerary")} == {1300}
    narrow = copy.deepcopy(sc)
    narrow.field.headland = 1.5                 # no disc's room out there
    assert {c["home_lane"] for c in robot_configs(narrow, "itinerary")} == {0}
    near = copy.deepcopy(sc)
    near.robots.garage[2] = (-1.8, -2.0)        # a garage within a corridor of it
    assert {c["home_lane"] for c in robot_configs(near, "itinerary")} == {0}


def test_a_bad_value_is_a_one_line_error():
    with pytest.raises(ScenarioError) as e:
        from_dict({"robots": {"home_lane": "yes"}})
    assert "home_lane" in str(e.value) and "true or false" in str(e.value)
    assert "\n" not in str(e.value)


def _with_faults(tmp_path, faults, **kw):
    # a chaos run's schedule re-run in process with the home lane
    sc = load("paper", **kw)
    sc.robots.home_lane = True
    sc.add_faults(faults)
    s = run(sc, "itinerary", str(tmp_path), transport="inproc", picture=False)
    assert s["collisions"] == 0 and s["verdict"]["safe"], s["min_distance_m"]
    assert s["verdict"]["live"], s["verdict"]["violations"]
    return s


def test_the_passing_lane_comes_with_the_home_lane_and_can_be_turned_off():
    sc = load("paper")
    assert sc.robots.passing_lane
    assert {c["passing"] for c in robot_configs(sc, "itinerary")} == {0}   # no home lane
    sc.robots.home_lane = True
    assert {c["passing"] for c in robot_configs(sc, "itinerary")} == {1}
    sc.robots.passing_lane = False
    assert {c["passing"] for c in robot_configs(sc, "itinerary")} == {0}
    with pytest.raises(ScenarioError) as e:
        from_dict({"robots": {"passing_lane": 1}})
    assert "passing_lane" in str(e.value) and "\n" not in str(e.value)


def test_ways_to_the_next_row_pass_on_the_home_lane(tmp_path):
    # 45 targets, seed 5 (2026-12-25): robots 0 and 2 run three ways from
    # one row to the next on the passing lane, round robots coming down
    # their lane, all safe
    sc = load("paper", targets=45, seed=5)
    sc.robots.home_lane = True
    s = run(sc, "itinerary", str(tmp_path), transport="inproc", picture=False)
    assert s["complete"] and s["verdict"]["safe"] and s["verdict"]["live"]
    assert s["min_distance_m"] >= 0.6
    assert sum(r["passes"] for r in s["per_robot"]) >= 2


def test_robots_homing_on_their_lane_pass_the_others_sooner(tmp_path):
    # seed 8, 35 targets: on one lane a robot going up the lane from row 9
    # waited 16.7 s in its row for one homing down from row 15 to its garage
    sc = load("paper", targets=35, seed=8)
    one = run(sc, "itinerary", str(tmp_path / "one"), transport="inproc", picture=False)
    sc.robots.home_lane = True
    two = run(sc, "itinerary", str(tmp_path / "two"), transport="inproc", picture=False)
    assert two["home_lane_m"] == 1.3 and one["home_lane_m"] is None
    for s in (one, two):
        assert s["complete"] and s["verdict"]["safe"] and s["verdict"]["live"]
        assert s["min_distance_m"] >= 0.6
    assert two["makespan_s"] < one["makespan_s"]
    assert two["avoidance"]["claim"] < one["avoidance"]["claim"]


def test_a_body_on_the_home_lane_is_passed(tmp_path):
    # test_coordination's dead-on-the-lane case (chaos run 94 of
    # 2026-12-17) with the home lane: robot 0 is killed on its way home, on
    # the home lane; robots 1 and 2 stopped behind its body for good until
    # a robot that finds a body on the home lane took its way home on the
    # lane (said in its frame: the lane bit)
    _with_faults(tmp_path, ["range at=130.8 duration=25 robots=1,2,3 range=4.43",
                            "delay at=26.9 duration=54.2 robots=0,1 delay=0.726 jitter=0.431",
                            "kill at=233.8 robots=0",
                            "pause at=231.3 duration=11.9 robots=0,1,2,3"], seed=95)


def test_a_detour_does_not_step_onto_a_way_on_the_home_lane(tmp_path):
    # run 17 (seed 18) of the 120-run high chaos of 2026-12-25 with the home
    # lane: under radio_off robot 1 detoured round robot 2 out onto the
    # detour lane (0.75 m beyond the lane: on top of the home lane) within
    # its claimed cells; robot 3, homing down the home lane and deaf to it,
    # came down into it (0.55 m); robot 3 itself "detoured" round robot 2
    # and stepped back onto the lane, where it held no claim.
    _with_faults(tmp_path, ["gnss_garbage at=127.7 duration=44.9 robots=0,1,2 p=0.505",
                            "pause at=382.2 duration=8.4 robots=0,1,3",
                            "burst at=148.1 duration=21 robots=2 p_gb=0.154 p_bg=0.23 "
                            "loss_good=0 loss_bad=1",
                            "radio_off at=293.4 duration=20.1 robots=1,3 direction=both",
                            "duplicate at=262.6 duration=31.7 p=0.525"], targets=35, seed=18)


def test_a_re_plan_takes_a_way_off_the_passing_lane(tmp_path):
    # run 25 (seed 26) of a high chaos with the passing lane, 2026-12-25:
    # robot 1 at its gate had moved its way out onto the passing lane when
    # robot 2's targets came to it (takeover: a re-plan); the new plan's
    # claim was on the lane, but its way still led out onto the home lane
    # and back, past robot 0, which died there, and robot 1 stood beside
    # the body to the end
    _with_faults(tmp_path, ["gnss_stuck at=161.0 duration=5.2 robots=3",
                            "gnss_noise at=132.2 duration=21.0 robots=0,1,3 sigma=0.0492",
                            "kill at=143.9 robots=2",
                            "kill at=183.7 robots=0"], targets=35, seed=26)
