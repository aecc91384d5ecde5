"""One robot's firmware with in-memory devices: what both the robot process
(Zenoh) and the in-process transport run, so the two give identical results.

The configuration arrives as a plain dict (msgpack-able; built by the sim
from the scenario) in firmware units: mm, ms, mm/s.
"""
from firmware.field import PointLineMap
from firmware.gnss import LocalFrame
from firmware.robot import Config, Counters, Firmware

AVOID_COUNTERS = ("defer_1a", "defer_1b", "wait_1", "stop_2", "stop_3", "yield_4",
                  "detour_4", "stop_other", "head_on", "back_off", "vo_adjust")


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


class Hal:
    def __init__(self):
        self.gnss = _Gnss()
        self.radio = _Radio()
        self.motors = _Motors()


def make_config(d):
    plm = PointLineMap(tuple(d["a1"]), tuple(d["b1"]), d["spacing"], d["rows"])
    frame = LocalFrame(d["origin"][0], d["origin"][1])
    return Config(d["robot"], d["priority"], plm, frame,
                  [tuple(p) for p in d["targets"]], tuple(d["garage"]),
                  speed=d["speed"], safe_distance=d["safe_distance"],
                  spray_ms=d["spray_ms"], tick_ms=d["tick_ms"], radius=d["radius"],
                  headland=d["headland"], peer_timeout_ms=d["peer_timeout_ms"],
                  avoid=d["method"] != "none")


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
    def __init__(self, config_dict):
        self.config = config_dict
        self.hal = Hal()
        self.fw = firmware_class(config_dict["method"])(make_config(config_dict), self.hal)
        self.tx_total = 0

    def step(self, tick, sim_ms, nmea, rx_frames):
        """Tick the firmware once; -> (cmd fields, frames sent this tick)."""
        self.hal.gnss.data = nmea
        self.hal.radio.inbox = list(rx_frames)
        self.fw.tick(sim_ms)
        tx = self.hal.radio.outbox
        self.hal.radio.outbox = []
        self.tx_total += len(tx)
        m = self.hal.motors
        c = self.fw.counters
        counters = [getattr(c, name) for name in Counters.NAMES]
        return (tick, m.vx, m.vy, m.spray, self.fw.state, self.tx_total, counters), tx
