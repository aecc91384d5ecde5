"""End to end over Zenoh: the sim hosts the router, every robot is its own
OS process. Lockstep runs are deterministic and equal the in-process ones."""
import csv
import json
import os

import pytest

from runs import KILL, assert_clean, pid_alive, ridgelink, summary
from sim.running.launcher import run
from sim.scenario import load

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def paper_zenoh(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper-zenoh")
    r = ridgelink("run", "paper", "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    return out


def test_paper_scenario_four_processes(paper_zenoh):
    s = summary(paper_zenoh)
    assert s["transport"] == "zenoh" and s["clock"] == "lockstep"
    assert s["robots"] == 4 and s["targets_total"] == 35
    assert_clean(s)
    # every output file of the contract
    for name in ("summary.json", "trajectory.csv", "events.jsonl", "field.png"):
        assert (paper_zenoh / name).stat().st_size > 0
    with open(paper_zenoh / "trajectory.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t_ms", "robot", "x_mm", "y_mm", "heading_mdeg", "state"]
    assert len(rows) - 1 == 4 * int(round(s["sim_time_s"] * 10))
    events = [json.loads(l) for l in open(paper_zenoh / "events.jsonl")]
    assert sum(e["type"] == "spray" for e in events) == 35
    assert sum(e["type"] == "home" for e in events) == 4
    assert (paper_zenoh / "field.png").read_bytes()[:4] == b"\x89PNG"
    # every robot process logged nothing alarming and is gone
    for i in range(4):
        assert "Traceback" not in (paper_zenoh / ("robot-%d.log" % i)).read_text()


def test_zenoh_equals_inproc_byte_for_byte(paper_zenoh, tmp_path):
    r = ridgelink("run", "paper", "--transport", "inproc", "--out", tmp_path, "--quiet")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "trajectory.csv").read_bytes() == \
        (paper_zenoh / "trajectory.csv").read_bytes()
    a, b = summary(tmp_path), summary(paper_zenoh)
    for k in ("makespan_s", "collisions", "avoidance", "targets_sprayed", "frames"):
        assert a[k] == b[k]


def test_two_zenoh_runs_are_identical(tmp_path):
    outs = []
    for k in range(2):
        out = tmp_path / str(k)
        r = ridgelink("run", "paper", "--targets", "15", "--seed", "7", "--radio-loss", "0.2",
                      "--out", out, "--quiet")
        assert r.returncode == 0, r.stderr
        outs.append(out)
    assert (outs[0] / "trajectory.csv").read_bytes() == (outs[1] / "trajectory.csv").read_bytes()
    assert summary(outs[0])["frames"]["lost"] > 0


def test_killed_robot_process(tmp_path):
    sc = load("paper", targets=15, seed=3)
    box = {}

    def started(run_id, endpoint, procs):
        box["procs"] = procs

    def progress(r):
        # kill robot 1 once the fleet is busy in the field, while it drives
        # (called after every tick: lockstep, robot 1 has answered and waits
        # for the next tick, so the kill lands at the same tick on any
        # machine; by the wall clock it depended on the machine's speed)
        if r.tick > 400 and "killed" not in box and not r.cmd_spray[1] and r.cmd_v[1].any():
            os.kill(box["procs"].pids()[1], KILL)
            box["killed"] = r.tick

    s = run(sc, "itinerary", str(tmp_path), on_started=started, progress=progress,
            progress_every_s=0)
    assert "killed" in box
    assert s["unresponsive"] == [1]
    assert not s["complete"]
    r1 = [r for r in s["per_robot"] if r["id"] == 1][0]
    assert r1["unresponsive"]
    # the others took its targets over (firmware/takeover.py) and sprayed
    # them, none twice
    assert not s["unsprayed"] and s["targets_resprayed"] == 0
    assert sum(r["taken_over"] for r in s["per_robot"]) > 0 and r1["taken_over"] == 0
    faults = [json.loads(l) for l in open(tmp_path / "events.jsonl") if '"fault"' in l]
    assert faults and faults[0]["robot"] == 1
    for pid in box["procs"].pids().values():
        assert not pid_alive(pid)


def test_demo_command(tmp_path):
    r = ridgelink("demo", "--out", tmp_path / "demo")
    assert r.returncode == 0, r.stderr
    assert "makespan" in r.stdout and "collisions 0" in r.stdout
    assert_clean(summary(tmp_path / "demo"))


def _free_port():
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_external_robots_with_the_launch_script(tmp_path):
    # what a multi-host user does: sim waits, robots join from "elsewhere";
    # the script finds the checkout's venv without it on PATH, the sim says
    # who has joined each time that changes
    import subprocess
    import sys
    import threading
    from mpy import ROOT
    port = _free_port()
    endpoint = "tcp/127.0.0.1:%d" % port
    sim = subprocess.Popen([sys.executable, "-m", "sim.cli", "run", "paper", "--targets", "10",
                            "--external", "--run-id", "ext1", "--listen", endpoint,
                            "--out", str(tmp_path), "--quiet"], cwd=ROOT,
                           stderr=subprocess.PIPE, text=True)
    lines = []
    try:
        assert "--run ext1" in sim.stderr.readline()
        reader = threading.Thread(target=lambda: lines.extend(sim.stderr), daemon=True)
        reader.start()
        venv = os.path.dirname(sys.executable)
        env = {k: v for k, v in os.environ.items() if k not in ("RIDGELINK", "VIRTUAL_ENV")}
        env["PATH"] = os.pathsep.join(p for p in os.environ.get("PATH", "").split(os.pathsep)
                                      if p and os.path.abspath(p) != venv) or "/usr/bin:/bin"
        r = subprocess.run(["bash", str(ROOT / "deploy" / "launch_robots.sh"), "ext1", endpoint,
                            "4"], cwd=tmp_path, env=env, timeout=120)
        assert r.returncode == 0
        assert sim.wait(60) == 0
        reader.join(10)
    finally:
        if sim.poll() is None:
            sim.kill()
            sim.wait()
    assert_clean(summary(tmp_path))
    joined = [l.strip() for l in lines if l.startswith("robots joined: ")]
    assert joined and joined[-1] == "robots joined: 0, 1, 2, 3 (4 of 4)", lines
    counts = [int(l.split("(")[1].split()[0]) for l in joined]
    assert counts == sorted(set(counts))             # one line per change


def test_router_config_file(tmp_path):
    port = _free_port()
    conf = tmp_path / "router.json5"
    text = open(os.path.join(os.path.dirname(__file__), "..", "deploy", "router.json5")).read()
    conf.write_text(text.replace("tcp/0.0.0.0:7447", "tcp/127.0.0.1:%d" % port))
    r = ridgelink("run", "paper", "--targets", "8", "--zenoh-config", conf,
                  "--out", tmp_path / "o", "--quiet")
    assert r.returncode == 0, r.stderr
    assert_clean(summary(tmp_path / "o"))
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: ")
    r = ridgelink("run", "paper", "--zenoh-config", bad, "--out", tmp_path / "b")
    assert r.returncode == 2 and "bad.json5" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("signum", [2, 15])        # Ctrl-C (SIGINT), SIGTERM
def test_ctrl_c_stops_everything(signum, tmp_path):
    import subprocess
    import sys
    import time
    from mpy import ROOT
    run_id = "stop%d" % signum
    sim = subprocess.Popen([sys.executable, "-m", "sim.cli", "run", "paper", "--run-id", run_id,
                            "--out", str(tmp_path), "--quiet"], cwd=ROOT,
                           stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 30
    while time.time() < deadline and not (tmp_path / "trajectory.csv").exists():
        time.sleep(0.1)
    time.sleep(1.0)
    robots = _robot_pids(run_id)
    assert len(robots) == 4
    sim.send_signal(signum)
    assert sim.wait(30) == 130
    assert "interrupted" in sim.stderr.read()
    time.sleep(0.5)
    assert not [p for p in robots if pid_alive(p)]


def _robot_pids(run_id):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                cmd = open("/proc/%s/cmdline" % d, "rb").read().split(b"\0")
            except OSError:
                continue
            if b"robot" in cmd and run_id.encode() in cmd:
                out.append(int(d))
    return out


def test_realtime_clock(tmp_path):
    sc = tmp_path / "short.toml"
    sc.write_text("[timing]\nmax_time = 4.0\n")
    r = ridgelink("run", sc, "--clock", "realtime", "--out", tmp_path / "o", "--quiet")
    # it ran, but 4 s leave the work undone: the verdict is not live (status 1)
    assert r.returncode == 1 and r.stderr == "", r.stderr
    s = summary(tmp_path / "o")
    assert s["clock"] == "realtime" and s["timed_out"]
    assert abs(s["sim_time_s"] - 4.0) < 0.11
    assert s["wall_s"] >= 3.8                 # paced by the wall clock
    rows = open(tmp_path / "o" / "trajectory.csv").read().splitlines()[1:]
    first = {r.split(",")[1]: r.split(",")[2:4] for r in rows[:4]}
    last = {r.split(",")[1]: r.split(",")[2:4] for r in rows[-4:]}
    assert any(first[k] != last[k] for k in first)   # the robots drove
