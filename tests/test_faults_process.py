"""Process and transport faults over Zenoh, for real: kill (SIGKILL), pause
(SIGSTOP / SIGCONT), restart (kill, then a new process), disconnect (the
robot's veth link down, its process in its own network namespace) and
router_restart (the router as its own process, killed and started again),
each in lockstep and in realtime; every run leaves no process and no
namespace behind. Also: one process per robot id, the process name, the
joined-robots line."""
import csv
import os
import subprocess
import sys
import threading
import time

import pytest

from mpy import ROOT
from runs import pid_alive
from sim.faults import netns
from sim.running.launcher import run
from sim.running.transport import RunError
from sim.scenario import load

pytestmark = pytest.mark.slow

TICK_MS = 100
CMD_TIMEOUT_MS = 300


def _scenario(faults, targets=6, max_time=None):
    sc = load("paper", targets=targets, seed=1)
    if max_time:
        sc.timing.max_time = max_time
    sc.add_faults(list(faults))
    return sc


class Watch:
    """Every robot PID a run started (restarted ones too) and its endpoint."""

    def __init__(self):
        self.pids = set()
        self.procs = None

    def started(self, run_id, endpoint, procs):
        self.run_id, self.endpoint, self.procs = run_id, endpoint, procs
        self.pids |= set(procs.pids().values())

    def progress(self, r):
        self.pids |= set(self.procs.pids().values())


def _run(tmp_path, faults, clock="lockstep", **kw):
    w = Watch()
    s = run(_scenario(faults, **kw), "itinerary", str(tmp_path), clock=clock,
            on_started=w.started, progress=w.progress)
    w.progress(None)
    return s, w


def _nothing_left(w):
    assert not [p for p in w.pids if pid_alive(p)]
    # nothing that names the run (robots) or listens on its endpoint (router)
    for pattern in ("--run %s" % w.run_id, "router_process --listen %s" % w.endpoint):
        r = subprocess.run(["pgrep", "-f", pattern], capture_output=True, text=True)
        assert r.stdout.strip() == "", (pattern, r.stdout)
    r = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True)
    assert "rl-%d-" % os.getpid() not in r.stdout, r.stdout


def _fault(s, kind):
    return [f for f in s["faults"] if f["kind"] == kind][0]


def _positions(folder, robot):
    with open(os.path.join(folder, "trajectory.csv")) as f:
        return {int(r["t_ms"]): (int(r["x_mm"]), int(r["y_mm"]))
                for r in csv.DictReader(f) if int(r["robot"]) == robot}


def _still(pos, t0, t1):
    """The body did not move from t0 to t1 (ms)."""
    return len({p for t, p in pos.items() if t0 <= t <= t1}) == 1


def _moved(pos, t0, t1):
    return pos[t0] != pos[t1]


@pytest.fixture
def namespaces():
    why = netns.unavailable()
    if why:
        pytest.skip(why)


# -- lockstep: whole runs of the paper field, 6 targets -----------------------------

def _finished(s, ids=(0, 1, 2, 3)):
    per = {r["id"]: r for r in s["per_robot"]}
    for i in ids:
        assert per[i]["time_s"] is not None, per[i]
    assert s["collisions"] == 0 and s["crop_damage"] == 0


def _same_in_process(tmp_path, faults):
    """A kill or a pause in-process (robots in one process, skipped while
    down) gives the run the processes over Zenoh gave, byte for byte."""
    run(_scenario(faults), "itinerary", str(tmp_path / "inproc"), transport="inproc")
    assert ((tmp_path / "inproc" / "trajectory.csv").read_bytes()
            == (tmp_path / "trajectory.csv").read_bytes())


def test_kill_lockstep(tmp_path):
    s, w = _run(tmp_path, ["kill at=20 robots=1"])
    assert s["unresponsive"] == [1]
    assert _fault(s, "kill")["injected"]["signals_sent"] == 1
    _finished(s, (0, 2, 3))
    pos = _positions(tmp_path, 1)
    assert _still(pos, 20000 + CMD_TIMEOUT_MS + TICK_MS, max(pos))
    _nothing_left(w)
    _same_in_process(tmp_path, ["kill at=20 robots=1"])


def test_pause_lockstep(tmp_path):
    s, w = _run(tmp_path, ["pause at=10 duration=5 robots=0"])
    f = _fault(s, "pause")
    assert f["injected"]["signals_sent"] == 2 and f["injected"]["robots_rejoined"] == 1
    assert s["unresponsive"] == [] and s["complete"], s["verdict"]
    _finished(s)
    pos = _positions(tmp_path, 0)
    assert _moved(pos, 9000, 10000)                  # it was driving
    assert _still(pos, 10000 + CMD_TIMEOUT_MS + TICK_MS, 15000)   # the watchdog stopped it
    assert len(w.pids) == 4
    _nothing_left(w)
    _same_in_process(tmp_path, ["pause at=10 duration=5 robots=0"])


def test_restart_lockstep(tmp_path):
    s, w = _run(tmp_path, ["restart at=10 duration=3 robots=0"])
    f = _fault(s, "restart")
    assert f["injected"] == {"processes_started": 1, "robots_rejoined": 1, "signals_sent": 1}
    assert s["unresponsive"] == [] and s["complete"], s["verdict"]
    _finished(s)
    pos = _positions(tmp_path, 0)
    assert _still(pos, 10000 + CMD_TIMEOUT_MS + TICK_MS, 13000)
    assert len(w.pids) == 5                          # robot 0 ran twice
    log = (tmp_path / "robot-0.log").read_text()
    assert "Traceback" not in log and "the run ended" in log
    _nothing_left(w)


def test_disconnect_lockstep(tmp_path, namespaces):
    s, w = _run(tmp_path, ["disconnect at=10 duration=5 robots=0,2"])
    f = _fault(s, "disconnect")
    assert f["injected"] == {"links_cut": 2, "links_restored": 2, "robots_rejoined": 2}
    assert s["unresponsive"] == [] and s["complete"], s["verdict"]
    _finished(s)
    assert _still(_positions(tmp_path, 0), 10000 + CMD_TIMEOUT_MS + TICK_MS, 15000)
    _nothing_left(w)


def test_router_restart_lockstep(tmp_path):
    s, w = _run(tmp_path, ["router_restart at=10 duration=3"])
    f = _fault(s, "router_restart")
    assert f["injected"] == {"robots_rejoined": 4, "router_started": 1, "router_stopped": 1}
    assert s["unresponsive"] == [] and s["complete"], s["verdict"]
    _finished(s)
    for i in range(4):
        assert _still(_positions(tmp_path, i), 10000 + CMD_TIMEOUT_MS + TICK_MS, 13000)
    assert (tmp_path / "router.log").exists()
    _nothing_left(w)


def test_lockstep_fault_runs_are_deterministic(tmp_path):
    # the robots hit are offline for exactly the fault's ticks: a replay of
    # the schedule gives the same trajectory, byte for byte
    faults = ["router_restart at=5 duration=1", "pause at=8 duration=2 robots=0",
              "kill at=30 robots=3"]
    if not netns.unavailable():
        faults.append("disconnect at=12 duration=3 robots=1,2")
    outs = []
    for k in range(2):
        out = tmp_path / str(k)
        s, w = _run(out, faults, targets=8)
        assert s["unresponsive"] == [3]
        _nothing_left(w)
        outs.append((out / "trajectory.csv").read_bytes())
    assert outs[0] == outs[1]


# -- realtime: 12 s by the wall clock, the fault from 5 s to 8 s ------------------------

REALTIME = {
    "kill": "kill at=5 robots=0",
    "pause": "pause at=5 duration=3 robots=0",
    "restart": "restart at=5 duration=3 robots=0",
    "disconnect": "disconnect at=5 duration=3 robots=0",
    "router_restart": "router_restart at=5 duration=3",
}


@pytest.mark.parametrize("kind", sorted(REALTIME))
def test_realtime(kind, tmp_path):
    if kind == "disconnect" and netns.unavailable():
        pytest.skip(netns.unavailable())
    s, w = _run(tmp_path, [REALTIME[kind]], clock="realtime", max_time=12.0)
    f = _fault(s, kind)
    assert f["started"] and f["ended"]
    pos = _positions(tmp_path, 0)
    assert _moved(pos, 4000, 5000)                   # robot 0 was driving
    # its body stops within cmd_timeout (a tick of slack: realtime)
    assert _still(pos, 5000 + CMD_TIMEOUT_MS + 2 * TICK_MS, 8000)
    if kind == "kill":
        assert s["unresponsive"] == [0] and f["injected"] == {"signals_sent": 1}
        assert _still(pos, 5000 + CMD_TIMEOUT_MS + 2 * TICK_MS, max(pos))
    else:
        # back: it drives again before the end, nobody given up
        assert s["unresponsive"] == []
        assert f["injected"]["robots_rejoined"] == (4 if kind == "router_restart" else 1)
        assert _moved(pos, 9000, 12000)
    _nothing_left(w)


# -- set-up errors --------------------------------------------------------------------

def test_no_namespaces_is_a_one_line_error(tmp_path, monkeypatch):
    monkeypatch.setattr(netns, "unavailable", lambda: "network namespaces need root (test)")
    with pytest.raises(RunError) as e:
        run(_scenario(["disconnect at=1 duration=1"]), "itinerary", str(tmp_path))
    msg = str(e.value)
    assert "network namespaces need root (test)" in msg and "\n" not in msg


def test_process_faults_need_zenoh_and_own_processes(tmp_path):
    with pytest.raises(RunError, match="--transport zenoh"):
        run(_scenario(["restart at=1 duration=1"]), "itinerary", str(tmp_path),
            transport="inproc")
    with pytest.raises(RunError, match="not with --external"):
        run(_scenario(["kill at=1"]), "itinerary", str(tmp_path), external=True)


# -- robot processes as users see them --------------------------------------------------

def test_robot_processes_are_named_ridgelink_robot(tmp_path):
    seen = {}

    def started(run_id, endpoint, procs):
        for i, pid in procs.pids().items():
            r = subprocess.run(["pgrep", "-f", "ridgelink robot --id %d --run %s" % (i, run_id)],
                               capture_output=True, text=True)
            seen[i] = (pid, [int(p) for p in r.stdout.split()])

    sc = load("paper", targets=2, seed=1)
    sc.timing.max_time = 2.0
    run(sc, "itinerary", str(tmp_path), on_started=started)
    assert sorted(seen) == [0, 1, 2, 3]
    for pid, found in seen.values():
        assert found == [pid]


def _free_port():
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _lines(stream, out):
    for line in stream:
        out.append(line.rstrip("\n"))


def _robot(i, run_id, endpoint):
    exe = os.path.join(os.path.dirname(sys.executable), "ridgelink")
    return subprocess.Popen([exe, "robot", "--id", str(i), "--run", run_id, "--connect", endpoint],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _wait_for(pred, timeout_s):
    deadline = time.monotonic() + timeout_s
    while not pred():
        assert time.monotonic() < deadline
        time.sleep(0.05)


def test_a_robot_id_claimed_twice_is_refused(tmp_path):
    endpoint = "tcp/127.0.0.1:%d" % _free_port()
    run_id = "dup%d" % os.getpid()
    sim = subprocess.Popen([sys.executable, "-m", "sim.cli", "run", "paper", "--targets", "4",
                            "--external", "--run-id", run_id, "--listen", endpoint,
                            "--out", str(tmp_path), "--quiet"], cwd=ROOT,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    err = []
    threading.Thread(target=_lines, args=(sim.stderr, err), daemon=True).start()
    robots = []
    try:
        robots.append(_robot(0, run_id, endpoint))
        _wait_for(lambda: any(l.startswith("robots joined: 0 ") for l in err), 30)
        second = _robot(0, run_id, endpoint)
        assert second.wait(30) == 2
        lines = second.stderr.read().strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("ridgelink: error: ") \
            and "refused robot 0" in lines[0], lines
        robots += [_robot(i, run_id, endpoint) for i in (1, 2, 3)]
        assert sim.wait(120) == 0
        assert [r.wait(30) for r in robots] == [0, 0, 0, 0]
    finally:
        for p in [sim] + robots:
            if p.poll() is None:
                p.kill()
                p.wait()
    refused = [l for l in err if "refused" in l]
    assert len(refused) == 1 and "robot 0" in refused[0], err


# -- clean-up on every exit path ---------------------------------------------------------

def test_ctrl_c_in_a_fault_run_leaves_nothing(tmp_path, namespaces):
    # namespaces, veths, the router process and the robots all go on SIGINT
    endpoint = "tcp/127.0.0.1:%d" % _free_port()
    run_id = "int%d" % os.getpid()
    sim = subprocess.Popen([sys.executable, "-m", "sim.cli", "run", "paper", "--run-id", run_id,
                            "--listen", endpoint, "--out", str(tmp_path), "--quiet",
                            "--clock", "realtime",
                            "--fault", "disconnect at=2 duration=30 robots=1",
                            "--fault", "router_restart at=60 duration=2"], cwd=ROOT,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    prefix = "rl-%d-" % sim.pid
    try:
        _wait_for(lambda: (tmp_path / "trajectory.csv").exists(), 30)
        time.sleep(3.0)                                  # robot 1 is cut off now
        ns = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
        assert ns.count(prefix) == 4, ns
        sim.send_signal(2)
        assert sim.wait(30) == 130
    finally:
        if sim.poll() is None:
            sim.kill()
            sim.wait()
    time.sleep(0.5)
    for pattern in ("--run %s" % run_id, "router_process --listen %s" % endpoint):
        r = subprocess.run(["pgrep", "-f", pattern], capture_output=True, text=True)
        assert r.stdout.strip() == "", pattern
    assert prefix not in subprocess.run(["ip", "netns", "list"], capture_output=True,
                                        text=True).stdout


def test_namespaces_of_a_killed_sim_are_removed_by_the_next(namespaces):
    dead = subprocess.Popen(["true"])
    dead.wait()                                          # a PID nobody has now
    name = "rl-%d-99999" % dead.pid
    subprocess.run(["ip", "netns", "add", name], check=True)
    try:
        links = netns.Links([0])
        try:
            assert links.host_address(0).startswith("10.201.")
        finally:
            links.close()
        out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
        assert name not in out
    finally:
        subprocess.run(["ip", "netns", "del", name], capture_output=True)
