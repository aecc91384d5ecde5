"""`ridgelink robot --id N --run RUN --connect ENDPOINT`: one robot process.

It fetches its configuration from the sim, declares its liveliness token,
then ticks the firmware on every GNSS message (as on real hardware, GNSS at
10 Hz drives the control loop) and publishes its motor command and radio
frames. It ends when the sim says the run is over, when the sim has been
gone for `timeout_s` (a lost router is retried meanwhile: a router restart or
a cut link is survived), or on SIGINT / SIGTERM; the session is always
closed.

The configuration query carries a nonce of this process: the sim hands a
robot id to one process only, and a second process asking for the same id
is refused (RobotError, one line).
"""
import queue
import secrets
import signal
import sys
import threading
import time

import msgpack
import zenoh

from gateway import wire, zconf
from gateway.board_runner import BoardError, BoardRunner, MicroPythonBoard, SerialLine
from gateway.runner import RobotRunner


class RobotError(Exception):
    """One-line, user-facing reason the robot process cannot run."""


_END = object()


class RobotProcess:
    def __init__(self, robot, run, connect, timeout_s=10.0, rx_wait_s=5.0, nvs_path=None,
                 board=None):
        self.id = robot
        self.board = board           # None: the firmware here; else (kind, ...): a board
        self.line = None
        self.run_id = run
        self.connect = connect
        self.timeout_s = timeout_s
        self.rx_wait_s = rx_wait_s
        self.nvs_path = nvs_path
        self.nonce = secrets.token_bytes(8)
        self.sim_lost = None         # monotonic time the sim's token went, None while it is up
        self.events = queue.Queue()
        self.rx = []
        self.rx_t = []               # sender's stamp (ns) per frame, or None
        self.rx_arrival = []         # µs from a stamped frame's sending to its arrival here
        self.rx_cond = threading.Condition()
        self.rx_seen = 0
        self.reason = "the run ended"

    def k(self, *parts):
        return wire.key(self.run_id, *parts)

    def _fetch_config(self, session):
        deadline = time.monotonic() + self.timeout_s
        sel = self.k("robot", self.id, "config")
        while time.monotonic() < deadline:
            for reply in session.get(sel, payload=self.nonce, timeout=1.0):
                if reply.ok is not None:
                    cfg = msgpack.unpackb(reply.ok.payload.to_bytes())
                    if isinstance(cfg, dict):
                        return cfg
                elif reply.err is not None:
                    raise RobotError("the sim refused robot %d: %s" % (
                        self.id, reply.err.payload.to_bytes().decode(errors="replace")))
            time.sleep(0.2)
        raise RobotError("no ridgelink run %r with a robot %d at %s (no configuration within %.0f s)"
                         % (self.run_id, self.id, self.connect, self.timeout_s))

    def _on_rx(self, sample):
        t = wire.stamp_ns(sample.attachment)
        with self.rx_cond:
            self.rx.append(sample.payload.to_bytes())
            self.rx_t.append(t)
            if t is not None:           # the radio's own latency: sent -> here
                self.rx_arrival.append((time.monotonic_ns() - t) // 1000)
            self.rx_seen += 1
            self.rx_cond.notify_all()

    def _on_sim(self, sample):
        # the sim's token goes with the sim, or while we cannot reach the
        # router: give it timeout_s to come back
        self.sim_lost = time.monotonic() if sample.kind == zenoh.SampleKind.DELETE else None

    def _sim_gone(self):
        t = self.sim_lost
        return t is not None and time.monotonic() - t > self.timeout_s

    def _take_rx(self, rx_total):
        # wait until every frame the air sent before this tick is here
        with self.rx_cond:
            if rx_total >= 0 and not self.rx_cond.wait_for(lambda: self.rx_seen >= rx_total,
                                                           self.rx_wait_s):
                # frames lost on the way: say so, and count from here on
                sys.stderr.write("ridgelink robot %d: %d of %d radio frames arrived\n"
                                 % (self.id, self.rx_seen, rx_total))
                self.rx_seen = rx_total
            frames, self.rx = self.rx, []
            stamps, self.rx_t = self.rx_t, []
            arrival, self.rx_arrival = self.rx_arrival, []
        return frames, stamps, arrival

    def serve(self):
        self.line = self._line()        # a bad device fails before the run is joined
        try:
            return self._serve_line()
        finally:
            if self.line is not None:
                self.line.close()

    def _line(self):
        if self.board is None:
            return None
        try:
            if self.board[0] == "serial":
                return SerialLine(self.board[1], self.board[2])
            return MicroPythonBoard(self.id, nvs_path=self.nvs_path, image=self.board[1])
        except BoardError as e:
            raise RobotError("robot %d: %s" % (self.id, e))

    def _serve_line(self):
        try:
            session = zenoh.open(zconf.client(self.connect, self.timeout_s))
        except zenoh.ZError:
            raise RobotError("cannot reach the Zenoh router at %s within %.0f s"
                             % (self.connect, self.timeout_s))
        try:
            return self._serve(session)
        finally:
            session.close()

    def _serve(self, session):
        cfg = self._fetch_config(session)
        runner = self._runner(cfg)
        try:
            return self._loop(session, runner)
        except BoardError as e:                 # the board stopped answering
            raise RobotError("robot %d: %s" % (self.id, e))

    def _runner(self, cfg):
        if self.line is None:
            return RobotRunner(cfg, nvs_path=self.nvs_path)
        try:
            return BoardRunner(cfg, self.line, self.id, self.timeout_s)
        except BoardError as e:
            raise RobotError("robot %d: %s" % (self.id, e))

    def _loop(self, session, runner):
        self.sim_lost = time.monotonic()        # until its token shows (history)
        # keep every declaration referenced: dropping one undeclares it
        self.decl = [
            session.declare_subscriber(self.k("radio", "rx", self.id), self._on_rx),
            session.declare_subscriber(self.k("robot", self.id, "gnss"),
                                       lambda s: self.events.put(s.payload.to_bytes())),
            session.declare_subscriber(self.k("ctl"), lambda s: self.events.put(_END)),
            session.liveliness().declare_subscriber(self.k("sim", "alive"), self._on_sim,
                                                    history=True),
        ]
        pub_tx = session.declare_publisher(self.k("radio", "tx", self.id))
        pub_cmd = session.declare_publisher(self.k("robot", self.id, "cmd"))
        self.decl.append(session.liveliness().declare_token(self.k("robot", self.id, "alive")))
        ticks = 0
        while True:
            if self._sim_gone():
                self.reason = "the sim went away"
                return ticks
            try:
                item = self.events.get(timeout=0.5)
            except queue.Empty:
                continue
            if item is _END:
                return ticks
            msg = wire.unpack(item)
            if not (isinstance(msg, list) and len(msg) == 4):
                continue
            tick, sim_ms, nmea, rx_total = msg
            frames, stamps, arrival = self._take_rx(rx_total)
            ages = _ages_us(stamps)
            cmd, tx = runner.step(tick, sim_ms, nmea, frames)
            for f in tx:
                pub_tx.put(f, attachment=wire.stamp())
            pub_cmd.put(wire.cmd_msg(*cmd),
                        attachment=msgpack.packb([ages, arrival]) if ages else None)
            ticks += 1

    def stop(self, *_):
        self.reason = "stopped by a signal"
        self.events.put(_END)


def _ages_us(stamps):
    # how old each stamped frame is as the firmware gets it (realtime runs)
    now = time.monotonic_ns()
    return [(now - t) // 1000 for t in stamps if t is not None]


def main(robot, run, connect, timeout_s, nvs_path=None, board=None):
    """`ridgelink robot`; nvs_path: the file behind the firmware's
    non-volatile storage (survives a restart of the process); board: None
    (the firmware runs here), ("serial", device, baud) or ("micropython",
    image) (the firmware runs on a board behind a serial link; image: a
    gateway.board_image.Image)."""
    proc = RobotProcess(robot, run, connect, timeout_s, nvs_path=nvs_path, board=board)
    signal.signal(signal.SIGINT, proc.stop)
    signal.signal(signal.SIGTERM, proc.stop)
    ticks = proc.serve()
    sys.stderr.write("ridgelink robot %d: %s after %d ticks\n" % (robot, proc.reason, ticks))
    return 0
