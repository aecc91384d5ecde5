"""Whole runs on the in-memory bus (fast), and the command's error handling."""
import socket

import pytest

from runs import assert_clean, ridgelink
from sim.running.launcher import run
from sim.scenario import load


def test_measurement_sees_a_forced_head_on(tmp_path):
    s_none = run(load("headon"), "none", str(tmp_path / "none"), transport="inproc")
    assert s_none["collisions"] > 0
    s_it = run(load("headon"), "itinerary", str(tmp_path / "it"), transport="inproc")
    assert s_it["collisions"] == 0
    assert_clean(s_it)
    assert s_it["avoidance"]["1b"] + s_it["avoidance"]["1a"] + s_it["avoidance"]["1_wait"] >= 1


def test_single_robot_does_every_target(tmp_path):
    s = run(load("paper", targets=15), "single", str(tmp_path), transport="inproc")
    assert s["robots"] == 1 and s["per_robot"][0]["sprayed"] == 15
    assert_clean(s)


def test_rotated_field(tmp_path):
    assert_clean(run(load("rotated"), "itinerary", str(tmp_path), transport="inproc"))


def test_radio_loss_is_survived(tmp_path):
    sc = load("paper", targets=25, seed=4)
    sc.radio.loss = 0.3
    s = run(sc, "itinerary", str(tmp_path), transport="inproc")
    assert s["frames"]["lost"] > 0
    assert_clean(s)


BAD = {
    "zero spacing": ("[field]\nspacing = 0.0\n", "spacing"),
    "a1 == b1": ("[field]\na1 = [1.0, 1.0]\nb1 = [1.0, 1.0]\n", "b1"),
    "priorities": ("[robots]\ncount = 2\npriorities = [0, 1, 2]\n", "priorities"),
    "target outside": ("[targets]\npoints = [[40.0, 0.0]]\nowners = [0]\n", "points"),
    "unknown key": ("[radio]\nlos = 0.1\n", "los"),
    "bad toml": ("[field\n", "paper"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_one_line_error(case, tmp_path):
    text, word = BAD[case]
    f = tmp_path / "paper-bad.toml"
    f.write_text(text)
    r = ridgelink("run", f, "--transport", "inproc", "--out", tmp_path / "o", "--quiet")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ridgelink: error:"), r.stderr
    assert word in lines[0]
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("args, word", [
    (["run", "no-such-scenario", "--out", "x"], "no-such-scenario"),
    (["run", "paper", "--method", "psychic", "--out", "x"], "psychic"),
    (["run", "paper", "--robots", "0", "--out", "x"], "--robots"),
    (["run", "paper", "--radio-loss", "1.5", "--out", "x"], "radio-loss"),
])
def test_bad_arguments_one_line_error(args, word):
    r = ridgelink(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and word in lines[0], r.stderr


def test_unreachable_router_one_line_error():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]        # nobody listens here
    r = ridgelink("robot", "--id", "0", "--run", "nope", "--connect",
                  "tcp/127.0.0.1:%d" % port, "--timeout", "1", timeout=30)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot reach the Zenoh router" in lines[0], r.stderr


def test_no_run_on_the_router(tmp_path):
    # a router that is up, but no run with that id: the robot says so
    from gateway import zconf
    import zenoh
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with zenoh.open(zconf.router(["tcp/127.0.0.1:%d" % port])):
        r = ridgelink("robot", "--id", "0", "--run", "nope", "--connect",
                      "tcp/127.0.0.1:%d" % port, "--timeout", "2", timeout=30)
    assert r.returncode == 2
    assert "no ridgelink run 'nope'" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_sweep_command(tmp_path):
    r = ridgelink("sweep", "--targets", "4", "--seeds", "1", "--methods", "itinerary,single",
                  "--out", tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    for name in ("runs.csv", "report.md", "makespan.png", "saved.png"):
        assert (tmp_path / name).exists(), name
    assert "Table 2" in (tmp_path / "report.md").read_text()
    bad = ridgelink("sweep", "--targets", "x", "--out", tmp_path / "b")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_gnss_noise_and_rtk_float(tmp_path):
    f = tmp_path / "noisy.toml"
    f.write_text('[gnss]\nnoise = 0.05\nfix = "float"\n[targets]\ncount = 15\n')
    assert_clean(run(load(str(f)), "itinerary", str(tmp_path / "o"), transport="inproc"))


def test_plain_gps_fix_keeps_the_robots_still(tmp_path):
    f = tmp_path / "gps.toml"
    f.write_text('[gnss]\nfix = "gps"\n[timing]\nmax_time = 5.0\n')
    s = run(load(str(f)), "itinerary", str(tmp_path / "o"), transport="inproc")
    assert s["timed_out"] and all(r["distance_m"] == 0 for r in s["per_robot"])
    states = {line.split(",")[-1] for line in
              open(tmp_path / "o" / "trajectory.csv").read().splitlines()[1:]}
    assert states == {"8"}                      # NO_FIX
