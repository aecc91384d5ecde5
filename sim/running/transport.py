"""How the sim talks to the robots: in one process, or over Zenoh.

Both offer `exchange(tick, sim_ms, inputs, wait)`: deliver each robot its
radio frames and GNSS message for the tick and return what each robot
answered, {id: (cmd, tx_frames)}. A robot missing from the answer did not
reply in time (lockstep) or has not replied yet (realtime).

ZenohTransport(stamps=True) (the launcher sets it for realtime runs) also
measures the radio's latency from the robots' timestamps (gateway/wire.py):
`uplink_us`, robot publishing a frame -> the air receiving it, and
`latency_us`, robot publishing a frame -> a receiving robot handing it to
its firmware, one value per frame and receiver.
"""
import threading
import time

import msgpack
import zenoh

from gateway import wire, zconf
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

    def __init__(self, configs):
        self.runners = {c["robot"]: RobotRunner(c) for c in configs}

    def exchange(self, tick, sim_ms, inputs, wait=True):
        out = {}
        for i in sorted(inputs):
            nmea, rx = inputs[i]
            out[i] = self.runners[i].step(tick, sim_ms, nmea, rx)
        return out

    def gone(self):
        return set()

    def close(self):
        pass


class ZenohTransport:
    name = "zenoh"

    def __init__(self, run_id, listen, configs, tick_timeout_s=5.0, stamps=False):
        self.run_id = run_id
        self.listen = listen
        self.configs = {c["robot"]: c for c in configs}
        self.tick_timeout_s = tick_timeout_s
        self.cond = threading.Condition()
        self.cmd = {}
        self.tx = {i: [] for i in self.configs}
        self.tx_taken = {i: 0 for i in self.configs}
        self.rx_sent = {i: 0 for i in self.configs}
        self.alive = set()
        self.left = set()            # robots whose liveliness token went away
        self.session = None
        self.stamps = {} if stamps else None    # frame -> its sender's stamp
        self.uplink_us = Samples()
        self.latency_us = Samples()

    def k(self, *parts):
        return wire.key(self.run_id, *parts)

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
        i = self._robot_of(query.key_expr, 3)
        if i in self.configs:
            query.reply(query.key_expr, msgpack.packb(self.configs[i]))

    def _on_cmd(self, sample):
        i = self._robot_of(sample.key_expr, 3)
        msg = wire.unpack(sample.payload.to_bytes())
        if i in self.configs and isinstance(msg, list) and len(msg) == 7:
            if self.stamps is not None and sample.attachment is not None:
                ages = wire.unpack(sample.attachment.to_bytes())
                if isinstance(ages, list):
                    for a in ages:
                        if isinstance(a, int):
                            self.latency_us.add(a)
            with self.cond:
                self.cmd[i] = msg
                self.cond.notify_all()

    def _on_tx(self, sample):
        i = self._robot_of(sample.key_expr, 4)
        if i in self.configs:
            f = sample.payload.to_bytes()
            if self.stamps is not None and sample.attachment is not None:
                att = sample.attachment.to_bytes()
                t = wire.stamp_ns(att)
                if t is not None:
                    self.uplink_us.add((time.monotonic_ns() - t) // 1000)
                    if len(self.stamps) > 100000:      # frames nobody received
                        self.stamps.clear()
                    self.stamps[f] = att
            with self.cond:
                self.tx[i].append(f)
                self.cond.notify_all()

    def _on_alive(self, sample):
        i = self._robot_of(sample.key_expr, 3)
        if i not in self.configs:
            return
        with self.cond:
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(i)
            else:
                self.alive.discard(i)
                self.left.add(i)
            self.cond.notify_all()

    def wait_ready(self, timeout_s, procs_ok=lambda: True):
        """Wait for every robot's liveliness token."""
        deadline = time.monotonic() + timeout_s
        with self.cond:
            while len(self.alive) < len(self.configs):
                if time.monotonic() > deadline:
                    missing = sorted(set(self.configs) - self.alive)
                    raise RunError("robots %s did not come up within %.0f s"
                                   % (missing, timeout_s))
                if not procs_ok():
                    raise RunError("a robot process exited before the run started")
                self.cond.wait(0.1)

    def _answered(self, i, tick):
        c = self.cmd.get(i)
        return c is not None and c[0] == tick and len(self.tx[i]) >= c[5] - self.tx_taken[i]

    def exchange(self, tick, sim_ms, inputs, wait=True):
        stamps = self.stamps if not wait else None
        for i in sorted(inputs):
            nmea, rx = inputs[i]
            for f in rx:
                if stamps is None:
                    self.pub_rx[i].put(f)
                else:
                    self.pub_rx[i].put(f, attachment=stamps.get(f))
            self.rx_sent[i] += len(rx)
            self.pub_gnss[i].put(wire.gnss_msg(tick, sim_ms, nmea,
                                               self.rx_sent[i] if wait else -1))
        if stamps is not None:
            # the air delivers a frame to all its receivers in one tick
            for i in inputs:
                for f in inputs[i][1]:
                    stamps.pop(f, None)
        out = {}
        deadline = time.monotonic() + (self.tick_timeout_s if wait else 0.0)
        with self.cond:
            if wait:
                self.cond.wait_for(lambda: all(self._answered(i, tick) or i in self.left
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

    def gone(self):
        with self.cond:
            return set(self.left)

    def radio_latency(self):
        """{"uplink_us": [...], "latency_us": [...]} measured so far (stamps=True)."""
        return {"uplink_us": list(self.uplink_us.values), "latency_us": list(self.latency_us.values)}

    def end(self):
        if self.session is not None:
            self.pub_ctl.put(wire.end_msg())

    def close(self):
        if self.session is not None:
            self.session.close()
            self.session = None
