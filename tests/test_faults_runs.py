"""Radio and GNSS faults in whole runs (in-process, lockstep): each one's effect
shows in ground truth or in the counters; fault events; the motor watchdog."""
import csv
import json

import numpy as np
import pytest

from sim.running.configs import robot_configs
from sim.running.engine import Run
from sim.running.launcher import run
from sim.running.transport import InprocTransport
from sim.scenario import load


def faulted(tmp_path, *specs, targets=6, seed=2, **over):
    sc = load("paper", targets=targets, seed=seed)
    for k, v in over.items():
        setattr(sc.timing, k, v)
    sc.add_faults(list(specs))
    return run(sc, "itinerary", str(tmp_path), transport="inproc", picture=False)


def events(tmp_path, kind=None):
    with open(tmp_path / "events.jsonl") as f:
        evs = [json.loads(line) for line in f]
    return [e for e in evs if kind is None or e["type"] == kind]


def track(tmp_path, robot):
    """{t_ms: (x_mm, y_mm, state)} of one robot."""
    out = {}
    with open(tmp_path / "trajectory.csv") as f:
        for r in csv.DictReader(f):
            if int(r["robot"]) == robot:
                out[int(r["t_ms"])] = (int(r["x_mm"]), int(r["y_mm"]), int(r["state"]))
    return out


def per(s, i):
    return s["per_robot"][i]


def test_partition_no_frame_crosses(tmp_path):
    s = faulted(tmp_path, "partition groups=0/1,2,3")
    assert per(s, 0)["frames_rx"] == 0
    assert all(per(s, i)["frames_rx"] > 0 for i in (1, 2, 3))
    f = s["faults"][0]
    assert f["started"] and f["ended"] and f["injected"]["frames_dropped"] > 0
    # the fault's start and its end (at the end of the run) are events
    ev = [e for e in events(tmp_path, "fault") if e.get("index") == 0]
    assert [e["phase"] for e in ev] == ["start", "end"]
    assert ev[1]["injected"]["frames_dropped"] == f["injected"]["frames_dropped"]


def test_partition_heals(tmp_path):
    s = faulted(tmp_path, "partition at=10 duration=20 groups=0,1/2,3")
    ev = [e for e in events(tmp_path, "fault") if e.get("index") == 0]
    assert [(e["phase"], e["t_ms"]) for e in ev] == [("start", 10000), ("end", 30000)]
    assert s["verdict"]["safe"] and s["verdict"]["live"], s["verdict"]


def test_loss_one_direction(tmp_path):
    s = faulted(tmp_path, "loss p=1 from=0 to=1", "radio_off direction=tx robots=2")
    # robot 1 hears 3 only (0 cut one way, 2 silent); 0 still hears 1 and 3
    frames = {i: per(s, i)["frames_tx"] for i in range(4)}
    # (a sender's last frame or two are still in the air when the run ends)
    assert 0 <= frames[3] - per(s, 1)["frames_rx"] <= 1
    assert 0 <= frames[1] + frames[3] - per(s, 0)["frames_rx"] <= 2
    assert s["faults"][1]["injected"]["frames_dropped"] == 3 * frames[2]


def test_duplicates_and_delay_with_jitter(tmp_path):
    s = faulted(tmp_path, "duplicate p=1", "delay delay=0.2 jitter=0.3")
    inj = [f["injected"] for f in s["faults"]]
    assert inj[0]["frames_duplicated"] > 0 and inj[1]["frames_delayed"] > 0
    assert sum(per(s, i)["frames_rx"] for i in range(4)) == s["frames"]["delivered"]
    assert s["verdict"]["safe"], s["verdict"]


def test_burst_and_range(tmp_path):
    s = faulted(tmp_path, "burst p_gb=0.2 p_bg=0.2 loss_bad=1", "range at=5 duration=20 range=3")
    assert all(f["injected"]["frames_dropped"] > 0 for f in s["faults"])


def test_corrupted_frames_are_rejected_and_counted(tmp_path):
    s = faulted(tmp_path, "corrupt p=0.5")
    corrupted = s["frames"]["corrupted"]
    assert corrupted > 1000
    assert sum(per(s, i)["frames_rejected"] for i in range(4)) == corrupted
    assert not [v for v in s["verdict"]["violations"] if v["type"] == "corrupt_accepted"]


def test_gnss_off_stops_the_robot_and_it_resumes(tmp_path):
    s = faulted(tmp_path, "gnss_off at=20 duration=5 robots=1")
    tr = track(tmp_path, 1)
    assert tr[19000][:2] != tr[20000][:2]              # driving before
    still = {tr[t][:2] for t in range(21000, 25001, 100)}
    assert len(still) == 1                             # stopped within its fix timeout
    assert tr[26000][:2] != tr[25100][:2]              # and off again after
    assert per(s, 1)["decisions"] is not None and s["faults"][0]["injected"]["sentences_withheld"] > 0
    assert s["verdict"]["safe"] and s["verdict"]["live"]


def test_gnss_degraded_and_garbage(tmp_path):
    s = faulted(tmp_path, "gnss_degraded at=20 duration=3 quality=none robots=0",
                "gnss_garbage at=30 duration=10 p=0.5 robots=2")
    assert per(s, 2)["nmea_rejected"] > 0
    tr = track(tmp_path, 0)
    assert {tr[t][2] for t in range(20500, 23001, 100)} == {8}      # NO_FIX
    assert s["verdict"]["safe"] and s["verdict"]["live"]


def test_gnss_wrong_moves_the_true_path(tmp_path):
    # the robot believes it is 0.1 m off: on its row its true path shifts the other way
    s = faulted(tmp_path, "gnss_wrong at=0 offset=0,0.1 robots=1", targets=0)
    clean = faulted(tmp_path / "clean", targets=0)
    assert s["per_robot"][1]["distance_m"] != clean["per_robot"][1]["distance_m"]
    assert s["faults"][0]["injected"]["fixes_shifted"] > 0


def test_gnss_noise_stuck_slow(tmp_path):
    s = faulted(tmp_path, "gnss_noise sigma=0.02", "gnss_stuck at=40 duration=0.5 robots=3",
                "gnss_slow at=50 duration=10 rate=2")
    inj = [f["injected"] for f in s["faults"]]
    assert inj[0]["fixes_noised"] > 0 and inj[1]["sentences_repeated"] > 0
    assert inj[2]["sentences_withheld"] > 0


def test_fault_starting_after_the_end_never_starts(tmp_path):
    s = faulted(tmp_path, "loss at=5000 p=1")
    assert not s["faults"][0]["started"]
    assert s["verdict"]["live"] and not s["verdict"]["violations"]


def test_stalled_run_ends_early_and_says_why(tmp_path):
    sc = load("paper", targets=3)
    sc.gnss.fix = "dgps"                  # the firmware's RTK gate refuses it
    sc.timing.stall_time = 5.0
    s = run(sc, "itinerary", str(tmp_path), transport="inproc", picture=False)
    assert s["stalled"] and s["sim_time_s"] == pytest.approx(5.0)
    v = s["verdict"]
    stalled = [x for x in v["violations"] if x["type"] == "stalled"][0]
    assert stalled["robots"] == [0, 1, 2, 3] and "GNSS fix" in stalled["why"]
    assert not v["live"] and v["safe"] and not s["complete"]


class _Deaf(InprocTransport):
    """Robot 1 stops answering from tick 50 on (as a paused process would)."""

    def offline(self):
        return {1} if self.tick >= 50 else set()

    def exchange(self, tick, sim_ms, inputs, wait=True):
        self.tick = tick + 1
        return super().exchange(tick, sim_ms, inputs, wait)


def test_motor_watchdog_stops_a_silent_robot(tmp_path):
    sc = load("paper", targets=4)
    sc.timing.max_time = 10.0
    configs = robot_configs(sc, "itinerary")
    tr = _Deaf(configs)
    tr.tick = 0
    r = Run(sc, configs, tr, str(tmp_path), "itinerary", picture=False)
    r.run()
    path = np.array([p[1] for p in r.path_log])
    step = np.hypot(*np.diff(path, axis=0).T)
    # step[k - 1]: how far it moved in tick k; its last answer was tick 49
    assert step[40:49].min() > 0          # driving before it went silent
    # its last command drives on while it is no older than cmd_timeout (0.3 s)
    # by the end of the tick (ticks 50 and 51), then the body stops
    assert step[49:51].min() > 0 and step[51:].max() == 0
    assert r.watchdog_stops[1] == 1
    assert [e for e in events(tmp_path, "watchdog") if e["robot"] == 1]


class _Gap(InprocTransport):
    """Robot 0 neither hears nor answers during ticks [a, b) (a process paused)."""

    def __init__(self, configs, a, b):
        super().__init__(configs)
        self.a, self.b, self.tick = a, b, 0

    def offline(self):
        return {0} if self.a <= self.tick < self.b else set()

    def exchange(self, tick, sim_ms, inputs, wait=True):
        self.tick = tick + 1
        return super().exchange(tick, sim_ms, inputs, wait)


def test_a_spray_cut_by_an_outage_starts_again(tmp_path):
    sc = load("paper", targets=6, seed=2)
    clean = run(sc, "itinerary", str(tmp_path / "clean"), transport="inproc", picture=False)
    first = min(e["t_ms"] for e in events(tmp_path / "clean", "spray") if e["robot"] == 0)
    # robot 0 goes silent 1.5 s into its first 3 s spray, for 1 s: the
    # watchdog closes its valve, so the firmware must spray that plant anew
    a = (first - 1500) // 100
    configs = robot_configs(sc, "itinerary")
    r = Run(sc, configs, _Gap(configs, a, a + 10), str(tmp_path / "gap"), "itinerary",
            picture=False)
    s = r.run()
    assert s["targets_sprayed"] == clean["targets_sprayed"] == 6
    assert s["verdict"]["live"], s["verdict"]
    again = min(e["t_ms"] for e in events(tmp_path / "gap", "spray") if e["robot"] == 0)
    assert again >= first + 1000 + 1500


def test_waiting_out_a_fault_is_not_a_stall(tmp_path):
    # the robots stand without a fix for 100 s; the fault ends: they finish
    s = faulted(tmp_path, "gnss_off at=5 duration=100", targets=4)
    assert not s["stalled"] and s["complete"] and s["verdict"]["live"]
    assert s["sim_time_s"] > 105


def test_spraying_is_not_a_stall(tmp_path):
    sc = load("paper", robots=1, targets=4)
    # shorter than one 3 s spray (longer than the 2.3 s a lane claim settles)
    sc.timing.stall_time = 2.5
    s = run(sc, "itinerary", str(tmp_path), transport="inproc", picture=False)
    assert not s["stalled"] and s["complete"]


class _Dies(InprocTransport):
    """Robot `robot` answers no tick from `at_ms` on (a killed process): the
    run gives it up at once."""

    def __init__(self, configs, robot, at_ms):
        super().__init__(configs)
        self.robot, self.at_ms = robot, at_ms

    def exchange(self, tick, sim_ms, inputs, wait=True):
        if sim_ms >= self.at_ms:
            inputs = {i: v for i, v in inputs.items() if i != self.robot}
        return super().exchange(tick, sim_ms, inputs, wait)


def test_a_robot_dying_after_the_others_got_home_is_taken_over(tmp_path):
    # The run used to end when the last survivor was home: a robot that died
    # after the others were home ended the run at once, before the takeover
    # (30 s later) would have sent them out again for its targets -- which
    # the checker then put down to the kill. Now the run waits out the
    # takeover time, and a robot that sets out again from home counts from
    # its next homecoming.
    sc = load("paper", targets=8, seed=1)
    clean = run(sc, "itinerary", str(tmp_path / "clean"), transport="inproc", picture=False)
    homes = sorted((r["time_s"], r["id"]) for r in clean["per_robot"])
    last, t_kill = homes[-1][1], homes[-2][0] + 1.0
    left = [e for e in events(tmp_path / "clean", "spray")
            if e["robot"] == last and e["t_ms"] > t_kill * 1000]
    assert left                                 # (the case: it still has work)
    configs = robot_configs(sc, "itinerary")
    s = Run(sc, configs, _Dies(configs, last, int(t_kill * 1000)), str(tmp_path / "dies"),
            "itinerary", picture=False).run()
    assert s["targets_sprayed"] == 8 and s["verdict"]["safe"]
    # (not a kill fault the checker knows of: only the dead robot is left)
    assert [v["type"] for v in s["verdict"]["violations"]] == ["not_home"]
    took = sum(r["taken_over"] for r in s["per_robot"])
    assert took >= len(left)
    survivors = [r for r in s["per_robot"] if r["id"] != last]
    assert all(r["time_s"] is not None for r in survivors)
    # those that went out again are timed by their second homecoming
    assert s["makespan_survivors_s"] > t_kill + sc.robots.takeover
    assert max(r["time_s"] for r in survivors) == s["makespan_survivors_s"]
    again = [e["robot"] for e in events(tmp_path / "dies", "home")
             if e["t_ms"] > t_kill * 1000]
    assert again and len(again) == len(set(again))


def _mission(tmp_path, *specs, fw_takeover=None, **load_kw):
    """A run of the paper field with kill/pause faults in-process; the
    firmware's takeover time may differ from the scenario's (which the
    checker goes by), to stand in for a takeover that fails."""
    sc = load("paper", **load_kw)
    sc.add_faults(list(specs))
    fw_sc = sc
    if fw_takeover is not None:
        fw_sc = load("paper", **load_kw)
        fw_sc.robots.takeover = fw_takeover
    configs = robot_configs(fw_sc, "itinerary")
    t = InprocTransport(configs)
    return Run(sc, configs, t, str(tmp_path), "itinerary", picture=False).run()


def test_a_killed_robots_targets_are_taken_over_in_process(tmp_path):
    s = _mission(tmp_path, "kill at=60 robots=1", targets=12, seed=3)
    v = s["verdict"]
    assert s["unresponsive"] == [1] and v["safe"] and v["live"], v
    assert s["targets_sprayed"] == 12 and sum(r["taken_over"] for r in s["per_robot"]) > 0


def test_a_takeover_that_fails_is_not_live(tmp_path):
    # The checker used to put every target a killed robot left down to the
    # kill, so a takeover that failed passed as live. Here the firmware
    # never takes over (its takeover time is 0) while the scenario says 30 s:
    # the dead robot's targets are left with a majority alive and time to
    # spare -- a liveness violation.
    s = _mission(tmp_path, "kill at=60 robots=1", targets=12, seed=3, fw_takeover=0.0)
    v = s["verdict"]
    left = [u["target"] for u in s["unsprayed"]]
    assert left and all(u["owner"] == 1 for u in s["unsprayed"])
    assert v["safe"] and not v["live"]
    assert sorted(v["unexplained_unsprayed"]) == sorted(left)


def test_what_no_takeover_can_cover_is_explained(tmp_path):
    # takeover off in the scenario: the kill explains what is left
    sc = load("paper", targets=12, seed=3)
    sc.robots.takeover = 0.0
    sc.add_faults(["kill at=60 robots=1"])
    s = run(sc, "itinerary", str(tmp_path / "off2"), transport="inproc", picture=False)
    v = s["verdict"]
    assert v["live"] and s["targets_sprayed"] < 12
    assert all("takeover off" in w for w in v["explained_unsprayed"].values())
    # two of four dead: no majority; robot 0 among the dead, so the other
    # half may not take over either
    sc = load("paper", targets=12, seed=3)
    sc.add_faults(["kill at=60 robots=0,1"])
    s = run(sc, "itinerary", str(tmp_path / "half"), transport="inproc", picture=False)
    v = s["verdict"]
    assert v["live"] and s["targets_sprayed"] < 12, v
    assert any("no majority" in w for w in v["explained_unsprayed"].values())


def test_a_robot_paused_to_the_end_is_taken_over(tmp_path):
    # paused, it is silent but never given up: the others take it over; the
    # run ends stalled once they are home (it never moves again), and its
    # homecoming is put down to the pause
    s = _mission(tmp_path, "pause at=60 robots=2", targets=12, seed=3)
    v = s["verdict"]
    assert s["targets_sprayed"] == 12 and v["safe"] and v["live"], v
    assert s["stalled"] and not s["complete"] and v["violations"] == []
