"""One robot's firmware with in-memory devices: what both the robot process
(Zenoh) and the in-process transport run, so the two give identical results.

The configuration arrives as a plain dict (msgpack-able; built by the sim
from the scenario) in firmware units: mm, ms, mm/s.

The HAL's non-volatile store (hal.nvs, what a board keeps in flash: the
firmware records there which targets are sprayed, see firmware/robot.py)
is in memory by default, so it lasts as long as the RobotRunner; given a
file path it is that file, so a robot process that is killed and started
again with the same path finds it.
"""
import os
import sys

from firmware.field import PointLineMap
from firmware.gnss import LocalFrame
from firmware.robot import Config, Counters, Firmware

AVOID_COUNTERS = ("defer_1a", "defer_1b", "wait_1", "stop_2", "stop_3", "yield_4",
                  "detour_4", "stop_other", "head_on", "back_off", "vo_adjust", "claim_wait")


class _Gnss:
    def __init__(self):
        self.data = b""

    def read_into(self, buf):
        n = len(self.data)
        if n > len(buf):
            n = len(buf)        # a real UART would drop the overflow too
        buf[0:n] = self.data[0:n]
        self.data = b""
        return n


class _Radio:
    # frames the radio holds for the firmware: it reads up to 32 a tick, and
    # what it has not read yet waits for the next tick, up to this many
    QUEUE = 256

    def __init__(self):
        self.inbox = []
        self.outbox = []
        self.dropped = 0

    def send(self, buf, n):
        self.outbox.append(bytes(buf[0:n]))

    def recv_into(self, buf):
        while self.inbox:
            f = self.inbox.pop(0)
            if 0 < len(f) <= len(buf):
                buf[0:len(f)] = f
                return len(f)
            self.dropped += 1  # empty or oversize: the radio chip rejects it
        return 0


class _Motors:
    def __init__(self):
        self.vx = self.vy = self.spray = 0

    def command(self, vx, vy, spray):
        self.vx, self.vy, self.spray = int(vx), int(vy), int(spray)


class _Nvs:
    """In memory: the last record written."""

    def __init__(self):
        self.data = b""
        self.writes = 0

    def read_into(self, buf):
        n = min(len(self.data), len(buf))
        buf[0:n] = self.data[0:n]
        return n

    def write(self, buf, n):
        self.data = bytes(buf[0:n])
        self.writes += 1


class _FileNvs(_Nvs):
    """Backed by a file. A write replaces the file atomically (a new file,
    flushed to disk, renamed over the old one), so a process killed in the
    middle leaves the previous record or the new one, never half of one.
    A write that fails (disk full, folder gone) is counted in `errors` and
    reported once on stderr; the firmware goes on with its copy in memory,
    as it would on a board whose flash write failed."""

    def __init__(self, path):
        _Nvs.__init__(self)
        self.path = str(path)
        self.errors = 0
        try:
            with open(self.path, "rb") as f:
                self.data = f.read()
        except FileNotFoundError:
            self.data = b""         # a new board: nothing stored yet

    def write(self, buf, n):
        _Nvs.write(self, buf, n)
        tmp = self.path + ".tmp"
        try:
            with open(tmp, "wb") as f:
                f.write(self.data)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        except OSError as e:
            self.errors += 1
            if self.errors == 1:
                sys.stderr.write("ridgelink robot: cannot write the NVS file %s: %s\n"
                                 % (self.path, e))


class Hal:
    def __init__(self, nvs_path=None):
        self.gnss = _Gnss()
        self.radio = _Radio()
        self.motors = _Motors()
        self.nvs = _FileNvs(nvs_path) if nvs_path else _Nvs()


def make_config(d):
    plm = PointLineMap(tuple(d["a1"]), tuple(d["b1"]), d["spacing"], d["rows"])
    frame = LocalFrame(d["origin"][0], d["origin"][1])
    return Config(d["robot"], d["priority"], plm, frame,
                  [tuple(p) for p in d["targets"]], tuple(d["garage"]),
                  speed=d["speed"], safe_distance=d["safe_distance"],
                  spray_ms=d["spray_ms"], tick_ms=d["tick_ms"], radius=d["radius"],
                  headland=d["headland"], peer_timeout_ms=d["peer_timeout_ms"],
                  avoid=d["method"] != "none", radio_range_mm=d.get("radio_range_mm", 0),
                  coast_ms=d.get("coast_ms", 300))


def firmware_class(method):
    """The firmware for a method: the paper's, or a CPython baseline."""
    if method == "orca":
        from gateway.baselines import OrcaFirmware
        return OrcaFirmware
    if method == "rvo":
        from gateway.baselines import RvoFirmware
        return RvoFirmware
    return Firmware


class RobotRunner:
    def __init__(self, config_dict, nvs_path=None):
        """nvs_path: the file that holds the robot's non-volatile store
        (created at the first write); None: in memory."""
        self.config = config_dict
        self.hal = Hal(nvs_path)
        self.fw = firmware_class(config_dict["method"])(make_config(config_dict), self.hal)
        self.tx_total = 0

    def step(self, tick, sim_ms, nmea, rx_frames):
        """Tick the firmware once; -> (cmd fields, frames sent this tick)."""
        self.hal.gnss.data = nmea
        radio = self.hal.radio
        radio.inbox.extend(rx_frames)
        over = len(radio.inbox) - radio.QUEUE
        if over > 0:                    # a full receive queue drops the oldest
            del radio.inbox[:over]
            radio.dropped += over
        self.fw.tick(sim_ms)
        tx = self.hal.radio.outbox
        self.hal.radio.outbox = []
        self.tx_total += len(tx)
        m = self.hal.motors
        c = self.fw.counters
        counters = [getattr(c, name) for name in Counters.NAMES]
        return (tick, m.vx, m.vy, m.spray, self.fw.state, self.tx_total, counters), tx
