# Hardware in the loop: a board whose world is the sim, over one serial
# line to its gateway (`ridgelink robot --serial`, gateway/board_runner.py).
# The board says HELLO, gets its configuration (CONFIG), then ticks the
# firmware once per TICK message - the GNSS bytes and radio frames of that
# tick - and answers each with a CMD message: the motor command, the frames
# the firmware sent and its counters (firmware/boards/link.py has the
# protocol). The firmware sees only the in-memory devices of memory.py, fed
# in place from the received frame: nothing on the tick path allocates.
#
# `port` is the line: readinto(buf) -> bytes read (0 or None: none yet) and
# write(buf); a machine.UART on a board, a pseudo-terminal on the unix port
# (unix_main.py).
from firmware.boards import link, memory
from firmware.field import PointLineMap
from firmware.gnss import LocalFrame
from firmware.robot import MAX_FRAME, Config, Counters, Firmware

MAX_RX = 64             # radio frames a TICK may carry (more are dropped)
MAX_TX = 4              # frames the firmware may send in a tick
_PAD = 32               # frames go out padded with 0x00 to a multiple of this


def config_from_dict(d):
    """The firmware's Config from the configuration the sim hands out (a
    dict in firmware units: mm, ms, mm/s)."""
    plm = PointLineMap(tuple(d["a1"]), tuple(d["b1"]), d["spacing"], d["rows"])
    frame = LocalFrame(d["origin"][0], d["origin"][1])
    return Config(d["robot"], d["priority"], plm, frame,
                  [tuple(p) for p in d["targets"]], tuple(d["garage"]),
                  speed=d["speed"], safe_distance=d["safe_distance"],
                  spray_ms=d["spray_ms"], tick_ms=d["tick_ms"], radius=d["radius"],
                  headland=d["headland"], peer_timeout_ms=d["peer_timeout_ms"],
                  avoid=d["method"] != "none", radio_range_mm=d.get("radio_range_mm", 0),
                  coast_ms=d.get("coast_ms", 300), adaptive=d["method"] == "adaptive",
                  turn_ms=d.get("turn_ms", 0),
                  mission=[tuple(p) for p in d["mission"]] if "mission" in d else None,
                  owners=d.get("owners"), fleet=d.get("fleet", 0),
                  takeover_ms=d.get("takeover_ms", 0), home_lane=d.get("home_lane", 0),
                  passing=d.get("passing", 1))


class _PoolRadio(memory.Radio):
    # frames sent go into buffers made once (the board answers with them)
    def __init__(self):
        memory.Radio.__init__(self, keep=False)
        self.pool = [bytearray(MAX_FRAME) for _ in range(MAX_TX)]
        self.plen = [0] * MAX_TX
        self.np = 0
        self.lost = 0           # frames beyond MAX_TX in one tick

    def send(self, buf, n):
        self.sent += 1
        if self.np >= MAX_TX:
            self.lost += 1
            return
        memory.copy_into(self.pool[self.np], buf, 0, n)
        self.plen[self.np] = n
        self.np += 1


# the longest message from the host, as it comes over the line (COBS):
# a TICK with MAX_RX frames, the CONFIG of a mission of a few hundred
# targets (the host refuses a longer one, gateway/board_runner.py)
LINE_MAX = 4096


class Board:
    # what the board sends is short (CMD_MAX)
    CMD_MAX = 512

    def __init__(self, port, robot, size=LINE_MAX):
        self.port = port
        self.robot = robot
        self.d = link.Deframer(size)
        self.r = link.Reader()
        self.w = link.Writer(self.CMD_MAX)
        self.rbuf = bytearray(256)
        self.out = bytearray(self.CMD_MAX + self.CMD_MAX // 254 + 8 + _PAD)
        mv = memoryview(self.out)
        # one view per padded length, made once: a slice read allocates
        self.views = [mv[0:_PAD * k] for k in range(len(self.out) // _PAD + 1)]
        self.lo = [0] * MAX_RX
        self.hi = [0] * MAX_RX
        self.hal = memory.Hal(keep=False)
        self.hal.radio = _PoolRadio()
        self.hal.radio.source(self.d.frame, self.lo, self.hi)
        self.fw = None
        self.tk = self.ms = self.nl = self.nat = self.nrx = 0   # the TICK read
        self.ticks = 0
        self.bad = 0            # messages that were not what they should be
        self.dropped_rx = 0     # radio frames beyond MAX_RX in a TICK

    def hello(self):
        w = self.w
        w.start()
        w.array(3)
        w.int(link.HELLO)
        w.int(self.robot)
        w.int(link.VERSION)
        self._send()

    def poll(self):
        """Read what the line has; handle every message completed."""
        n = self.port.readinto(self.rbuf)
        if not n:
            return 0
        i = 0
        while i < n:
            i = self.d.take(self.rbuf, i, n)
            if self.d.ready:
                self._message()
        return n

    def _message(self):
        r = self.r
        r.start(self.d.frame, self.d.ready)
        c = r.array()
        t = r.int()
        if not r.ok or c < 1:
            self.bad += 1
        elif t == link.TICK:
            self._tick(c)
        elif t == link.CONFIG:
            self._config()
        else:
            self.bad += 1

    def _config(self):
        # (at start: may allocate)
        v, ok = link.unpack(self.d.frame, self.d.ready)
        if not ok or len(v) != 2 or not isinstance(v[1], dict):
            self.bad += 1
            return
        cfg = config_from_dict(v[1])
        self.fw = Firmware(cfg, self.hal)
        self.robot = cfg.robot

    # (small methods: MicroPython puts a call's frame on the heap when its
    # arguments, locals and stack pass about 11 words)
    def _tick(self, c):
        if not self._parse_tick(c) or self.fw is None:
            self.bad += 1
            return
        self._feed()
        self.fw.tick(self.ms)
        self.ticks += 1
        self._cmd()

    def _parse_tick(self, c):
        r = self.r
        self.tk = r.int()
        self.ms = r.int()
        self.nl = r.bin()
        self.nat = r.at
        self.nrx = 0
        for _ in range(c - 4):
            self._frame_span()
        return r.ok

    def _frame_span(self):
        ln = self.r.bin()
        if self.nrx < MAX_RX:
            self.lo[self.nrx] = self.r.at
            self.hi[self.nrx] = self.r.at + ln
            self.nrx += 1
        else:
            self.dropped_rx += 1

    def _feed(self):
        h = self.hal
        h.gnss.feed(self.d.frame, self.nat, self.nat + self.nl)
        h.radio.due(0, self.nrx)
        h.radio.np = 0

    def _cmd(self):
        w = self.w
        w.start()
        w.array(8 + self.hal.radio.np)
        w.int(link.CMD)
        w.int(self.tk)
        self._motors()
        self._counters()
        self._frames()
        self._send()

    def _motors(self):
        m = self.hal.motors
        w = self.w
        w.int(m.vx)
        w.int(m.vy)
        w.int(m.spray)
        w.int(self.fw.state)
        w.int(self.hal.radio.sent)

    def _frames(self):
        rd = self.hal.radio
        for k in range(rd.np):
            self.w.bin(rd.pool[k], rd.plen[k])

    def _counters(self):
        self.w.array(len(Counters.NAMES))
        for name in Counters.NAMES:
            self._counter(name)

    def _counter(self, name):
        self.w.int(getattr(self.fw.counters, name))

    def _send(self):
        if not self.w.ok:
            self.bad += 1
            return
        n = link.frame_into(self.w.buf, self.w.n, self.out)
        k = (n + _PAD - 1) // _PAD
        self._pad(n, k * _PAD)
        self.port.write(self.views[k])

    def _pad(self, i, end):
        while i < end:
            self.out[i] = 0         # (empty frames: ignored at the other end)
            i += 1
