"""Process and transport faults on the OS: what `kill`, `pause`, `restart`,
`disconnect` and `router_restart` do to the robot processes (by PID), their
network links (sim/faults/netns.py) and the router process
(sim/running/router_process.py). The Zenoh transport calls these at a
fault's start and end and keeps the bus-side books (who is offline, who
is back); each action records what it did on the fault (`fault.count`):
signals_sent, processes_started, links_cut, links_restored, router_stopped,
router_started.
"""
import signal


class FaultActions:
    def __init__(self, procs=None, links=None, router=None):
        self.procs = procs          # launcher.RobotProcesses
        self.links = links          # netns.Links
        self.router = router        # router_process.RouterProcess

    def _need(self, what, kind):
        if getattr(self, what) is None:
            raise RuntimeError("a %s fault needs %s started by the sim" % (kind, {
                "procs": "robot processes", "links": "robot network namespaces",
                "router": "a router process"}[what]))
        return getattr(self, what)

    def exited(self, i):
        """True when robot i's process (started by the sim) is not running."""
        return self.procs is not None and not self.procs.running(i)

    def kill(self, fault, ids):
        procs = self._need("procs", fault.kind)
        for i in ids:
            if procs.kill(i):
                fault.count("signals_sent")

    def pause(self, fault, ids):
        self._signal(fault, ids, signal.SIGSTOP)

    def resume(self, fault, ids):
        self._signal(fault, ids, signal.SIGCONT)

    def _signal(self, fault, ids, sig):
        procs = self._need("procs", fault.kind)
        for i in ids:
            if procs.signal(i, sig):
                fault.count("signals_sent")

    def start(self, fault, ids):
        procs = self._need("procs", fault.kind)
        for i in ids:
            procs.start(i)
            fault.count("processes_started")

    def cut(self, fault, ids):
        links = self._need("links", fault.kind)
        for i in ids:
            links.down(i)
            fault.count("links_cut")

    def restore(self, fault, ids):
        links = self._need("links", fault.kind)
        for i in ids:
            links.up(i)
            fault.count("links_restored")

    def stop_router(self, fault):
        if self._need("router", fault.kind).kill():
            fault.count("router_stopped")

    def start_router(self, fault):
        self._need("router", fault.kind).start()
        fault.count("router_started")
