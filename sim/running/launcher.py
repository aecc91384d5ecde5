"""Start a run: the router inside the sim, one OS process per robot (or
robots started elsewhere), the loop, and the clean-up — every child stopped
by PID, also on Ctrl-C or when a robot process dies.

Fault schedules change the set-up (sim/faults/processes.py acts on it):
with a `disconnect` fault every robot process runs in its own network
namespace joined to the router by a veth pair (sim/faults/netns.py); with a
`router_restart` fault the router is its own process
(sim/running/router_process.py) and the sim is a client of it like the
robots. Namespaces, veths and the router process go away on every exit.
"""
import os
import secrets
import signal
import socket
import subprocess
import sys
import time

from gateway import zconf
from sim.faults import netns
from sim.faults.processes import FaultActions
from sim.faults.schedule import needs_processes
from sim.running.configs import robot_configs
from sim.running.engine import Run
from sim.running.router_process import RouterProcess
from sim.running.transport import InprocTransport, RunError, ZenohTransport

# kinds that act on robot processes the sim itself started
OWN_PROCESSES = ("kill", "pause", "restart", "disconnect")


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def robot_command():
    """How to start `ridgelink robot`: the console script next to this Python
    (so the process list shows `ridgelink robot --id N ...`), else the module."""
    exe = os.path.join(os.path.dirname(sys.executable), "ridgelink")
    if os.path.isfile(exe) and os.access(exe, os.X_OK):
        return [exe]
    return [sys.executable, "-m", "sim.cli"]


class RobotProcesses:
    """Robot processes started by the launcher, logging into the run folder
    (robot-<id>.log; a restarted robot appends to its log)."""

    def __init__(self, ids, run_id, endpoints, log_dir, links=None, timeout_s=None, nvs=False,
                 micropython=(), image=None):
        self.run_id = run_id
        self.micropython = micropython  # these run their firmware on MicroPython
        self.image = image              # ... as this board_image.Image
        self.endpoints = endpoints if isinstance(endpoints, dict) else {i: endpoints for i in ids}
        self.log_dir = log_dir
        self.links = links              # netns.Links: each robot in its own namespace
        self.timeout_s = timeout_s      # the robots' --timeout
        self.nvs = nvs                  # pass --nvs <run folder>/robot-<id>.nvs
        self.procs = {}
        for i in ids:
            open(self._log(i), "wb").close()
            if nvs and os.path.exists(self._nvs(i)):
                os.remove(self._nvs(i))         # a first boot: its flash is blank
            self.start(i)

    def _log(self, i):
        return os.path.join(self.log_dir, "robot-%d.log" % i)

    def _nvs(self, i):
        return os.path.join(self.log_dir, "robot-%d.nvs" % i)

    def start(self, i):
        cmd = robot_command() + ["robot", "--id", str(i), "--run", self.run_id,
                                 "--connect", self.endpoints[i]]
        if self.timeout_s is not None:
            cmd += ["--timeout", "%g" % self.timeout_s]
        if self.nvs:
            cmd += ["--nvs", self._nvs(i)]
        if i in self.micropython:
            cmd += ["--micropython"] + (self.image.args() if self.image else [])
        if self.links is not None:
            cmd = self.links.prefix(i) + cmd
        with open(self._log(i), "ab") as log:
            # own session: a terminal's Ctrl-C reaches the launcher, which
            # then stops the robots itself (in order, by PID)
            self.procs[i] = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log,
                                             stderr=subprocess.STDOUT, start_new_session=True)

    def running(self, i):
        p = self.procs.get(i)
        return p is not None and p.poll() is None

    def all_running(self):
        return all(self.running(i) for i in self.procs)

    def pids(self):
        return {i: p.pid for i, p in self.procs.items()}

    def kill(self, i):
        """SIGKILL robot i's process and reap it; -> True when it was running."""
        if not self.running(i):
            return False
        self.procs[i].kill()
        self.procs[i].wait()
        return True

    def signal(self, i, sig):
        if not self.running(i):
            return False
        self.procs[i].send_signal(sig)
        return True

    def stop(self, grace_s=5.0):
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGCONT)       # a paused robot cannot exit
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


def _micropython(which, ids, method, external):
    """The robot ids to run on MicroPython: a set of ids, or "all"."""
    if not which:
        return frozenset()
    if which == "all":
        which = ids
    which = frozenset(which)
    unknown = sorted(which - set(ids))
    if unknown:
        raise RunError("--micropython: no robot %s in this run (robots %d..%d)"
                       % (",".join(map(str, unknown)), min(ids), max(ids)))
    if method in ("rvo", "orca"):
        raise RunError("--micropython: method %s is a CPython baseline, not firmware" % method)
    if external:
        raise RunError("--micropython starts those robots itself: not with --external")
    return which


def _split(endpoint):
    """tcp/HOST:PORT -> ("tcp", "HOST", "PORT")."""
    proto, _, rest = endpoint.partition("/")
    host, _, port = rest.rpartition(":")
    if not (proto and host and port.isdigit()):
        raise RunError("endpoint %r: expected PROTO/HOST:PORT, e.g. tcp/127.0.0.1:7447" % endpoint)
    return proto, host, port


def _robot_timeout(faults):
    """The robots' --timeout: long enough to outlast a cut or a router outage."""
    longest = max([f.duration or 0.0 for f in faults
                   if f.kind in ("disconnect", "router_restart")] or [0.0])
    return 10.0 + longest if longest else None


def _joined(n):
    def say(ids):
        sys.stderr.write("robots joined: %s (%d of %d)\n"
                         % (", ".join(str(i) for i in ids) or "none", len(ids), n))
        sys.stderr.flush()
    return say


def run(scenario, method, out_dir, transport="zenoh", clock="lockstep", listen=None,
        external=False, tick_timeout_s=5.0, ready_timeout_s=30.0, progress=None,
        on_started=None, run_id=None, zenoh_config=None, picture=True, micropython=(),
        image=None, record=False, progress_every_s=0.5):
    """One run; returns its summary dict. Writes the run files into out_dir
    (field.png only with picture=True, run.mcap only with record=True). micropython: ids of robots to run
    as the unix-port MicroPython behind a serial link (or "all"); image: how
    they run (gateway.board_image.Image: heap, .mpy files). progress(run) is
    called every progress_every_s of wall time (0: after every tick)."""
    os.makedirs(out_dir, exist_ok=True)
    configs = robot_configs(scenario, method)
    ids = [c["robot"] for c in configs]
    micropython = _micropython(micropython, ids, method, external)
    faults = list(getattr(scenario, "faults", None) or [])
    kinds = {f.kind for f in faults}
    if transport == "inproc":
        if needs_processes(faults):
            raise RunError("fault %s needs robot processes: use --transport zenoh"
                           % ", ".join(needs_processes(faults)))
        if clock != "lockstep":
            raise RunError("--transport inproc runs lockstep only")
        t = InprocTransport(configs, micropython, image)
        try:
            return Run(scenario, configs, t, out_dir, method, clock, progress, picture,
                       record, progress_every_s).run()
        finally:
            t.close()
    if external and kinds & set(OWN_PROCESSES):
        raise RunError("fault %s acts on robot processes the sim starts: not with --external"
                       % ", ".join(sorted(kinds & set(OWN_PROCESSES))))
    if zenoh_config and kinds & {"disconnect", "router_restart"}:
        raise RunError("fault %s sets up the router's endpoints itself: give --listen, "
                       "not --zenoh-config" % ", ".join(sorted(kinds & {"disconnect",
                                                                          "router_restart"})))
    run_id = run_id or "r" + secrets.token_hex(4)
    if not all(c.isalnum() or c in "-_" for c in run_id):
        raise RunError("run id %r: use letters, digits, - and _ only" % run_id)
    conf = None
    if zenoh_config:
        try:
            conf, listen = zconf.router_from_file(zenoh_config)
        except ValueError as e:
            raise RunError(str(e))
    listen = listen or "tcp/127.0.0.1:%d" % free_port()
    links = router = procs = zt = None
    try:
        endpoints = {i: listen for i in ids}
        listens = [listen]
        if "disconnect" in kinds:
            why = netns.unavailable()
            if why:
                raise RunError("disconnect faults need Linux network namespaces: %s" % why)
            try:
                links = netns.Links(ids)
            except netns.NetnsError as e:
                raise RunError("disconnect faults: %s" % e)
            proto, host, port = _split(listen)
            endpoints = {i: "%s/%s:%s" % (proto, links.host_address(i), port) for i in ids}
            if host not in ("0.0.0.0", "[::]"):        # a wildcard covers the veths
                listens += sorted(set(endpoints.values()))
        if "router_restart" in kinds:
            router = RouterProcess(listens, os.path.join(out_dir, "router.log"))
            try:
                router.start()
            except RuntimeError as e:
                raise RunError("router process: %s" % e)
            # the sim is a client of it, like the robots
            conf = zconf.client(listen.replace("0.0.0.0", "127.0.0.1"), 10.0)
        zt = ZenohTransport(run_id, listens, configs, tick_timeout_s,
                            # monotonic stamps compare only on one host
                            stamps=clock == "realtime" and not external,
                            clock=clock, rejoin_timeout_s=ready_timeout_s)
        zt.open(conf)
        if external:
            sys.stderr.write("waiting for %d robots: ridgelink robot --id N --run %s "
                             "--connect %s\n" % (len(configs), run_id, listen))
            sys.stderr.flush()
        else:
            procs = RobotProcesses(ids, run_id, endpoints, out_dir, links=links,
                                   timeout_s=_robot_timeout(faults), nvs="restart" in kinds,
                                   micropython=micropython, image=image)
        zt.attach(FaultActions(procs, links, router))
        if on_started:
            on_started(run_id, listen, procs)
        zt.wait_ready(ready_timeout_s, procs.all_running if procs else (lambda: True),
                      joined=_joined(len(ids)) if external else None)
        r = Run(scenario, configs, zt, out_dir, method, clock, progress, picture, record,
                progress_every_s)
        summary = r.run()
        summary["run_id"] = run_id
        return summary
    finally:
        if zt is not None:
            zt.end()
        if procs:
            procs.stop()
        if zt is not None:
            zt.close()
        if router is not None:
            router.stop()
        if links is not None:
            links.close()
