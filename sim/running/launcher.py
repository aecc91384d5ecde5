"""Start a run: the router inside the sim, one OS process per robot (or
robots started elsewhere), the loop, and the clean-up — every child stopped
by PID, also on Ctrl-C or when a robot process dies."""
import os
import secrets
import signal
import socket
import subprocess
import sys
import time

from sim.running.configs import robot_configs
from sim.running.engine import Run
from sim.running.transport import InprocTransport, RunError, ZenohTransport


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class RobotProcesses:
    """Robot processes started by the launcher, logging into the run folder."""

    def __init__(self, ids, run_id, endpoint, log_dir):
        self.procs = {}
        self.logs = []
        for i in ids:
            log = open(os.path.join(log_dir, "robot-%d.log" % i), "wb")
            self.logs.append(log)
            cmd = [sys.executable, "-m", "sim.cli", "robot", "--id", str(i),
                   "--run", run_id, "--connect", endpoint]
            # own session: a terminal's Ctrl-C reaches the launcher, which
            # then stops the robots itself (in order, by PID)
            self.procs[i] = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log,
                                             stderr=subprocess.STDOUT, start_new_session=True)

    def all_running(self):
        return all(p.poll() is None for p in self.procs.values())

    def pids(self):
        return {i: p.pid for i, p in self.procs.items()}

    def stop(self, grace_s=5.0):
        deadline = time.monotonic() + grace_s
        for p in self.procs.values():
            while p.poll() is None and time.monotonic() < deadline:
                time.sleep(0.02)
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs.values():
            try:
                p.wait(2.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for log in self.logs:
            log.close()


def run(scenario, method, out_dir, transport="zenoh", clock="lockstep", listen=None,
        external=False, tick_timeout_s=5.0, ready_timeout_s=30.0, progress=None,
        on_started=None, run_id=None, zenoh_config=None, picture=True):
    """One run; returns its summary dict. Writes the run files into out_dir
    (field.png only with picture=True)."""
    os.makedirs(out_dir, exist_ok=True)
    configs = robot_configs(scenario, method)
    if transport == "inproc":
        if clock != "lockstep":
            raise RunError("--transport inproc runs lockstep only")
        return Run(scenario, configs, InprocTransport(configs), out_dir, method,
                   clock, progress, picture).run()
    run_id = run_id or "r" + secrets.token_hex(4)
    if not all(c.isalnum() or c in "-_" for c in run_id):
        raise RunError("run id %r: use letters, digits, - and _ only" % run_id)
    conf = None
    if zenoh_config:
        from gateway.zconf import router_from_file
        try:
            conf, listen = router_from_file(zenoh_config)
        except ValueError as e:
            raise RunError(str(e))
    listen = listen or "tcp/127.0.0.1:%d" % free_port()
    zt = ZenohTransport(run_id, [listen], configs, tick_timeout_s,
                        # monotonic stamps compare only on one host
                        stamps=clock == "realtime" and not external)
    procs = None
    try:
        zt.open(conf)
        if external:
            sys.stderr.write("waiting for %d robots: ridgelink robot --id N --run %s "
                             "--connect %s\n" % (len(configs), run_id, listen))
            sys.stderr.flush()
        else:
            procs = RobotProcesses([c["robot"] for c in configs], run_id, listen, out_dir)
        if on_started:
            on_started(run_id, listen, procs)
        zt.wait_ready(ready_timeout_s, procs.all_running if procs else (lambda: True))
        r = Run(scenario, configs, zt, out_dir, method, clock, progress, picture)
        summary = r.run()
        summary["run_id"] = run_id
        return summary
    finally:
        zt.end()
        if procs:
            procs.stop()
        zt.close()
