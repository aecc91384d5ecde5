"""How the sim talks to the robots: in one process, or over Zenoh.

Both offer `exchange(tick, sim_ms, inputs, wait)`: deliver each robot its
radio frames and GNSS message for the tick and return what each robot
answered, {id: (cmd, tx_frames)}. A robot missing from the answer did not
reply in time (lockstep) or has not replied yet (realtime).

ZenohTransport(stamps=True) (the launcher sets it for realtime runs) also
measures the radio's latency from the robots' timestamps (gateway/wire.py):
`uplink_us`, robot publishing a frame -> the air receiving it, and
`arrival_us`, robot publishing a frame -> the frame arriving in a receiving
robot process (the radio's latency), and `latency_us`, robot publishing a
frame -> a receiving robot handing it to its firmware at its next tick (the
itinerary age), one value per frame and receiver.

Realtime runs set `forward(robot_id, frame)`: each radio frame goes to it
the moment it arrives (outside the transport's lock) instead of waiting for
the next exchange(), and the engine hands copies back through
`deliver(robot_id, frames)`, published at once: a frame reaches its peers
within milliseconds, as a real radio's would.

Process and transport faults (sim/faults/schedule.py kinds kill, pause,
restart, disconnect, router_restart) go through `fault_start(fault)` and
`fault_end(fault)`, which act through a sim/faults/processes.FaultActions
(`attach()`). Each tick the engine asks `offline()`: robots it must neither
send to nor wait for (paused, cut off, down during a restart, everybody
while the router is down, and robots reconnecting after such a fault until
their liveliness token and subscriptions are back). `killed()`: robots a
kill took for good. `gone()`: robots whose process went away with no fault
to explain it (a fault's robots are not gone: they come back).
"""
import itertools
import sys
import threading
import time

import msgpack
import zenoh

from gateway import wire, zconf
from gateway.board_runner import BoardError, BoardRunner, MicroPythonBoard
from gateway.runner import RobotRunner



class Samples:
    """Measurements with bounded memory: once `cap` are held, every other one
    is dropped and only every 2nd (4th, ...) new one is kept, so a long
    realtime run keeps an evenly thinned sample of the whole run."""

    def __init__(self, cap=1 << 16):
        self.cap = cap
        self.values = []
        self.stride = 1
        self.n = 0

    def add(self, v):
        if self.n % self.stride == 0:
            self.values.append(v)
            if len(self.values) >= self.cap:
                self.values = self.values[::2]
                self.stride *= 2
        self.n += 1

class RunError(Exception):
    """One-line, user-facing reason a run cannot go on."""


class InprocTransport:
    name = "inproc"

    def __init__(self, configs, micropython=(), image=None):
        # robots in `micropython`: the unix-port MicroPython on a
        # pseudo-terminal, through the serial link (gateway/board_runner.py)
        self.runners = {}
        self.boards = []
        self.dead, self.down = set(), {}
        try:
            for c in configs:
                if c["robot"] in micropython:
                    try:
                        b = MicroPythonBoard(c["robot"], image=image)
                    except BoardError as e:
                        raise RunError("MicroPython robot %d: %s" % (c["robot"], e))
                    self.boards.append(b)
                    try:
                        self.runners[c["robot"]] = BoardRunner(c, b, c["robot"])
                    except BoardError as e:
                        raise RunError("MicroPython robot %d: %s" % (c["robot"], e))
                else:
                    self.runners[c["robot"]] = RobotRunner(c)
        except BaseException:
            self.close()
            raise

    def exchange(self, tick, sim_ms, inputs, wait=True):
        out = {}
        for i in sorted(inputs):
            if i in self.dead:
                continue
            nmea, rx = inputs[i]
            try:
                out[i] = self.runners[i].step(tick, sim_ms, nmea, rx)
            except BoardError as e:         # a MicroPython robot stopped
                raise RunError("MicroPython robot %d at tick %d: %s" % (i, tick, e))
        return out

    def gone(self):
        return set()

    # kill and pause act on the robots here as on processes: a killed robot
    # is ticked no more, a paused one misses the ticks while it lasts (as a
    # stopped process does); the other process and transport faults need
    # robot processes (the launcher refuses them)
    def fault_start(self, fault):
        ids = sorted(self.runners) if fault.robots is None else fault.robots
        for i in ids:
            if fault.kind == "kill":
                self.dead.add(i)
            elif fault.kind == "pause":
                self.down[i] = self.down.get(i, 0) + 1

    def fault_end(self, fault):
        if fault.kind == "pause":
            for i in sorted(self.runners) if fault.robots is None else fault.robots:
                self.down[i] -= 1

    def offline(self):
        return {i for i, n in self.down.items() if n > 0} - self.dead

    def killed(self):
        return set(self.dead)

    def close(self):
        for b in self.boards:
            b.close()
        self.boards = []


class ZenohTransport:
    name = "zenoh"
    # a token lost this soon after a fault that hit the robot ended is the
    # fault's late effect (its lease ran out just then): a reconnect, not gone
    GRACE_S = 2.5
    # lockstep: after a pause or a cut, wait until this long after the fault
    # began, so a lease that ran out during it has been noticed on both sides
    SETTLE_S = zconf.LEASE_MS / 1000.0 + 0.3
    STAMPS_CAP = 4096

    def __init__(self, run_id, listen, configs, tick_timeout_s=5.0, stamps=False,
                 clock="lockstep", rejoin_timeout_s=30.0, say=None):
        self.run_id = run_id
        self.listen = listen
        self.configs = {c["robot"]: c for c in configs}
        self.tick_timeout_s = tick_timeout_s
        self.lockstep = clock == "lockstep"
        self.rejoin_timeout_s = rejoin_timeout_s
        self.say = say or _say
        self.cond = threading.Condition()
        self.cmd = {}
        self.tx = {i: [] for i in self.configs}
        self.tx_taken = {i: 0 for i in self.configs}
        self.rx_sent = {i: 0 for i in self.configs}
        self.alive = set()
        self.left = set()            # robots whose token went away, no fault explaining it
        self.owner = {}              # robot -> nonce of the process holding its configuration
        self.session = None
        self.stamps = {} if stamps else None    # frame -> its sender's stamp
        self.stamps_lock = threading.Lock()
        self.uplink_us = Samples()
        self.latency_us = Samples()
        self.arrival_us = Samples()
        self.forward = None          # realtime: forward(robot_id, frame) for each frame
        # faults
        self.actions = None          # sim.faults.processes.FaultActions
        self.down = {i: 0 for i in self.configs}    # active faults holding robot i off
        self.router_down = 0
        self.dead = set()            # killed for good
        self.rejoin = {}             # robot -> (deadline, fault): back when ready
        self.grace = {}              # robot -> until when a token loss is a reconnect
        self.began = {}              # id(fault) -> monotonic time it started

    def k(self, *parts):
        return wire.key(self.run_id, *parts)

    def attach(self, actions):
        """What process and transport faults act through (FaultActions)."""
        self.actions = actions

    def open(self, conf=None):
        try:
            self.session = zenoh.open(conf if conf is not None else zconf.router(self.listen))
        except zenoh.ZError as e:
            raise RunError("cannot start the Zenoh router on %s: %s"
                           % (", ".join(self.listen), str(e).split(" at ")[0]))
        s = self.session
        # keep every declaration referenced: dropping one undeclares it
        self.decl = [
            s.declare_queryable(self.k("robot", "*", "config"), self._on_config),
            s.declare_subscriber(self.k("robot", "*", "cmd"), self._on_cmd),
            s.declare_subscriber(self.k("radio", "tx", "*"), self._on_tx),
            s.liveliness().declare_subscriber(self.k("robot", "*", "alive"), self._on_alive,
                                              history=True),
            s.liveliness().declare_token(self.k("sim", "alive")),
        ]
        self.pub_gnss = {i: s.declare_publisher(self.k("robot", i, "gnss")) for i in self.configs}
        self.pub_rx = {i: s.declare_publisher(self.k("radio", "rx", i)) for i in self.configs}
        self.pub_ctl = s.declare_publisher(self.k("ctl"))

    @staticmethod
    def _robot_of(key_expr, pos):
        try:
            return int(str(key_expr).split("/")[pos])
        except (ValueError, IndexError):
            return None

    def _on_config(self, query):
        # one process per robot id: the first to ask holds it (its nonce);
        # a restart fault frees it for the new process
        i = self._robot_of(query.key_expr, 3)
        if i not in self.configs:
            return
        nonce = query.payload.to_bytes() if query.payload is not None else b""
        with self.cond:
            ok = self.owner.setdefault(i, nonce) == nonce
        if ok:
            query.reply(query.key_expr, msgpack.packb(self.configs[i]))
        else:
            why = "robot %d of run %s is already taken by another process" % (i, self.run_id)
            query.reply_err(why.encode())
            self.say("refused a second process for robot %d (robot %d is already in the run)"
                     % (i, i))

    def _on_cmd(self, sample):
        i = self._robot_of(sample.key_expr, 3)
        msg = wire.unpack(sample.payload.to_bytes())
        if i in self.configs and isinstance(msg, list) and len(msg) == 7:
            if self.stamps is not None and sample.attachment is not None:
                att = wire.unpack(sample.attachment.to_bytes())
                if isinstance(att, list) and len(att) == 2 and all(isinstance(x, list) for x in att):
                    for sink, values in ((self.latency_us, att[0]), (self.arrival_us, att[1])):
                        for a in values:
                            if isinstance(a, int):
                                sink.add(a)
            with self.cond:
                self.cmd[i] = msg
                self.cond.notify_all()

    def _on_tx(self, sample):
        i = self._robot_of(sample.key_expr, 4)
        if i not in self.configs:
            return
        f = sample.payload.to_bytes()
        if self.stamps is not None and sample.attachment is not None:
            att = sample.attachment.to_bytes()
            t = wire.stamp_ns(att)
            if t is not None:
                self.uplink_us.add((time.monotonic_ns() - t) // 1000)
                with self.stamps_lock:
                    if len(self.stamps) >= self.STAMPS_CAP:   # the oldest half
                        for old in list(itertools.islice(self.stamps, self.STAMPS_CAP // 2)):
                            del self.stamps[old]
                    self.stamps[f] = att
        forward = self.forward
        if forward is not None:
            forward(i, f)
            return
        with self.cond:
            self.tx[i].append(f)
            self.cond.notify_all()

    def _on_alive(self, sample):
        i = self._robot_of(sample.key_expr, 3)
        if i not in self.configs:
            return
        now = time.monotonic()
        with self.cond:
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(i)
            else:
                self.alive.discard(i)
                if i in self.dead or self.down[i] or self.router_down:
                    pass                 # a fault took it; fault_end brings it back
                elif i in self.rejoin:
                    pass
                elif now < self.grace.get(i, 0.0):
                    self.rejoin[i] = (now + self.rejoin_timeout_s, None)
                else:
                    self.left.add(i)
            self.cond.notify_all()

    def wait_ready(self, timeout_s, procs_ok=lambda: True, joined=None):
        """Wait for every robot's liveliness token; joined(ids) is called
        each time the set of robots that have joined changes."""
        deadline = time.monotonic() + timeout_s
        seen = set()
        with self.cond:
            while len(self.alive) < len(self.configs):
                if joined is not None and self.alive != seen:
                    seen = set(self.alive)
                    joined(sorted(seen))
                if time.monotonic() > deadline:
                    missing = sorted(set(self.configs) - self.alive)
                    raise RunError("robots %s did not come up within %.0f s"
                                   % (missing, timeout_s))
                if not procs_ok():
                    raise RunError("a robot process exited before the run started")
                self.cond.wait(0.1)
        if joined is not None:
            joined(sorted(self.configs))

    def _answered(self, i, tick):
        c = self.cmd.get(i)
        return c is not None and c[0] == tick and len(self.tx[i]) >= c[5] - self.tx_taken[i]

    def exchange(self, tick, sim_ms, inputs, wait=True):
        stamps = self.stamps if not wait else None
        for i in sorted(inputs):
            nmea, rx = inputs[i]
            self._publish_rx(i, rx, stamps)
            self.pub_gnss[i].put(wire.gnss_msg(tick, sim_ms, nmea,
                                               self.rx_sent[i] if wait else -1))
        if stamps is not None and not self.forward:
            # the air delivers a frame to all its receivers in one tick
            with self.stamps_lock:
                for i in inputs:
                    for f in inputs[i][1]:
                        stamps.pop(f, None)
        out = {}
        deadline = time.monotonic() + (self.tick_timeout_s if wait else 0.0)
        with self.cond:
            if wait:
                # a robot whose token goes meanwhile is not waited for
                self.cond.wait_for(lambda: all(self._answered(i, tick) or i not in self.alive
                                               for i in inputs),
                                   max(0.0, deadline - time.monotonic()))
            for i in inputs:
                c = self.cmd.get(i)
                if c is None or (wait and not self._answered(i, tick)):
                    continue
                n = max(0, min(len(self.tx[i]), c[5] - self.tx_taken[i]))
                frames, self.tx[i] = self.tx[i][:n], self.tx[i][n:]
                self.tx_taken[i] += n
                out[i] = (tuple(c), frames)
        return out

    def _publish_rx(self, i, frames, stamps):
        pub = self.pub_rx[i]
        for f in frames:
            if stamps is None:
                pub.put(f)
            else:
                with self.stamps_lock:
                    att = stamps.get(f)
                pub.put(f, attachment=att)
        with self.cond:
            self.rx_sent[i] += len(frames)

    def deliver(self, robot_id, frames):
        """Publish frames on radio/rx/<robot_id> now (realtime: the air's
        copies due at once), with their senders' stamps when measuring."""
        if self.session is not None and robot_id in self.pub_rx and frames:
            self._publish_rx(robot_id, frames, self.stamps)

    def gone(self):
        with self.cond:
            return self.left - self.dead

    # -- process and transport faults ---------------------------------------------

    def _hit(self, fault):
        ids = sorted(self.configs) if fault.robots is None else fault.robots
        with self.cond:
            return [i for i in ids if i in self.configs and i not in self.dead]

    def fault_start(self, fault):
        """The fault begins: robots hit go offline first, then the action."""
        a, kind = self.actions, fault.kind
        self.began[id(fault)] = time.monotonic()
        ids = self._hit(fault)
        with self.cond:
            if kind == "kill":
                self.dead.update(ids)
            elif kind == "router_restart":
                self.router_down += 1
            else:
                for i in ids:
                    self.down[i] += 1
                    self.rejoin.pop(i, None)
        a = _Checked(a, fault)
        if kind in ("kill", "restart"):
            a.kill(fault, ids)
            if kind == "restart":
                # the old process's token and subscriptions are gone before
                # the new process may claim the id
                self._wait_until(lambda: not set(ids) & self.alive, 2.0)
                with self.cond:
                    for i in ids:
                        self.owner.pop(i, None)
        elif kind == "pause":
            a.pause(fault, ids)
        elif kind == "disconnect":
            a.cut(fault, ids)
        elif kind == "router_restart":
            a.stop_router(fault)
            # our session has noticed (no stale routes when the router is back)
            self._wait_until(lambda: not self.alive
                             and not list(self.session.info.routers_zid()), 3.0)

    @staticmethod
    def _wait_until(pred, timeout_s):
        # pred may ask the session: not under our lock (callbacks take it)
        deadline = time.monotonic() + timeout_s
        while not pred() and time.monotonic() < deadline:
            time.sleep(0.01)

    def fault_end(self, fault):
        """The fault ends: undo it; the robots rejoin once their token and
        subscriptions are back (lockstep: this waits for that)."""
        a, kind = _Checked(self.actions, fault), fault.kind
        if kind == "kill":
            return
        ids = sorted(set(self._hit(fault)))
        if kind == "router_restart":
            a.start_router(fault)
            ids = self._hit(fault)
        elif kind == "restart":
            with self.cond:
                for i in ids:               # the new process counts from 0
                    self.cmd.pop(i, None)
                    self.tx[i], self.tx_taken[i], self.rx_sent[i] = [], 0, 0
            a.start(fault, ids)
        elif kind == "pause":
            a.resume(fault, ids)
        elif kind == "disconnect":
            a.restore(fault, ids)
        now = time.monotonic()
        back = set()
        with self.cond:
            if kind == "router_restart":
                self.router_down -= 1
            else:
                for i in ids:
                    self.down[i] -= 1
            for i in ids:
                self.grace[i] = now + self.GRACE_S
                if not self.down[i] and not self.router_down:
                    self.rejoin[i] = (now + self.rejoin_timeout_s, fault)
                    back.add(i)
        if self.lockstep and back:
            if kind in ("pause", "disconnect"):
                time.sleep(max(0.0, self.began.get(id(fault), now) + self.SETTLE_S
                               - time.monotonic()))
            while self.offline() & back:
                time.sleep(0.01)

    def _ready(self, i):
        # its token is up and the router routes our publications to it
        return (i in self.alive and self.pub_gnss[i].matching_status.matching
                and self.pub_rx[i].matching_status.matching)

    def offline(self):
        with self.cond:
            waiting = dict(self.rejoin)
        # matching status asks the session: outside our lock
        ready = {i for i in waiting if self._ready(i)}
        now = time.monotonic()
        with self.cond:
            for i, entry in waiting.items():
                if self.rejoin.get(i) is not entry:
                    continue
                deadline, fault = entry
                if i in ready:
                    del self.rejoin[i]
                    self.grace[i] = now + self.GRACE_S
                    if fault is not None:
                        fault.count("robots_rejoined")
                elif now > deadline or (self.actions is not None and self.actions.exited(i)):
                    del self.rejoin[i]
                    self.left.add(i)
                    if fault is not None:
                        fault.count("robots_not_back")
                    self.say("robot %d did not come back after a fault" % i)
            out = {i for i, n in self.down.items() if n} | set(self.rejoin)
            if self.router_down:
                out |= set(self.configs)
            return out - self.dead

    def killed(self):
        with self.cond:
            return set(self.dead)

    def radio_latency(self):
        """{"uplink_us", "arrival_us", "latency_us": [...]} measured so far (stamps=True)."""
        return {"uplink_us": list(self.uplink_us.values),
                "arrival_us": list(self.arrival_us.values),
                "latency_us": list(self.latency_us.values)}

    def end(self):
        if self.session is not None:
            self.pub_ctl.put(wire.end_msg())

    def close(self):
        if self.session is not None:
            self.session.close()
            self.session = None


class _Checked:
    """FaultActions whose failures are RunErrors naming the fault."""

    def __init__(self, actions, fault):
        self.actions, self.fault = actions, fault

    def __getattr__(self, name):
        def call(*args):
            if self.actions is None:
                raise RunError("fault %s: this run has no robot processes to act on"
                               % self.fault.spec())
            try:
                return getattr(self.actions, name)(*args)
            except (RuntimeError, OSError, ValueError) as e:
                raise RunError("fault %s: %s" % (self.fault.spec(), " ".join(str(e).split())))
        return call


def _say(msg):
    sys.stderr.write("%s\n" % msg)
    sys.stderr.flush()
