"""Helpers for tests that make whole runs."""
import json
import os
import signal
import subprocess
import sys
import time

from mpy import ROOT


def ridgelink(*args, timeout=300, record=False, watch=None):
    """Run the `ridgelink` command as a user would (module form, this venv).

    `ridgelink run` gets --no-record unless record=True: run.mcap costs a
    second or two per run and only tests/test_replay.py and the demo's test
    look at it. `watch(pid)`, if given, is called every half second while
    the command runs (to see what it starts).

    A command still running at the timeout is asked where it is stuck (SIGUSR1:
    the CLI's faulthandler prints every thread's stack) before it is killed,
    and the failure shows that."""
    args = [str(a) for a in args]
    if args[:1] == ["run"] and not record and "--no-record" not in args:
        args.append("--no-record")
    p = subprocess.Popen([sys.executable, "-m", "sim.cli"] + args,
                         cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + timeout
    try:
        while True:
            try:
                out, err = p.communicate(timeout=0.5 if watch else timeout)
                break
            except subprocess.TimeoutExpired:
                if not watch or time.monotonic() > deadline:
                    raise
                watch(p.pid)
    except subprocess.TimeoutExpired:
        p.send_signal(signal.SIGUSR1)
        try:
            out, err = p.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            out, err = p.communicate()
        raise AssertionError("ridgelink %s: still running after %d s; its stacks:\n%s"
                             % (" ".join(map(str, args)), timeout, err[-6000:]))
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


def summary(out):
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def pid_alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie that nobody reaped is not running either
    try:
        with open("/proc/%d/stat" % pid) as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def assert_clean(s):
    assert s["collisions"] == 0, s["collisions"]
    assert s["crop_damage"] == 0, s["crop_damage"]
    assert s["targets_sprayed"] == s["targets_total"], s["unsprayed"]
    # sprayed twice only what a robot cut off for the takeover time sprayed
    # before it was heard again (firmware/takeover.py, rule 2)
    assert s["targets_resprayed"] <= sum(r["taken_over"] for r in s["per_robot"]), \
        s["targets_resprayed"]
    assert s["complete"] and s["makespan_s"] is not None
    for r in s["per_robot"]:
        assert r["time_s"] is not None, r


KILL = signal.SIGKILL
