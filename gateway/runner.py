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

from firmware.boards import memory
from firmware.boards.devices import FileNvs
from firmware.boards.hil import config_from_dict
from firmware.robot import Counters, Firmware

AVOID_COUNTERS = ("defer_1a", "defer_1b", "wait_1", "stop_2", "stop_3", "yield_4",
                  "detour_4", "stop_other", "head_on", "back_off", "vo_adjust", "claim_wait")


class _FileNvs(FileNvs):
    """The board's file store on a host: the new file is flushed to disk
    before it replaces the old one, so a process killed in the middle
    leaves the previous record or the new one, never half of one. A write
    that fails (disk full, folder gone) is reported once on stderr; the
    firmware goes on with its copy in memory, as it would on a board whose
    flash write failed."""
    MISSING = FileNotFoundError     # (any other reason not to read it is an error)

    def __init__(self, path):
        FileNvs.__init__(self, str(path))

    def _save(self, tmp):
        with open(tmp, "wb") as f:
            f.write(self.data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)

    def _failed(self, e):
        if self.errors == 1:
            sys.stderr.write("ridgelink robot: cannot write the NVS file %s: %s\n"
                             % (self.path, e))


def Hal(nvs_path=None):
    """The in-memory devices (firmware/boards/memory.py), the store in a
    file if nvs_path is given."""
    return memory.Hal(_FileNvs(nvs_path) if nvs_path else None)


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
        self.fw = firmware_class(config_dict["method"])(config_from_dict(config_dict), self.hal)
        self.tx_total = 0

    def step(self, tick, sim_ms, nmea, rx_frames):
        """Tick the firmware once; -> (cmd fields, frames sent this tick)."""
        self.hal.gnss.feed(nmea)
        self.hal.radio.deliver(rx_frames)
        self.fw.tick(sim_ms)
        tx = self.hal.radio.take()
        self.tx_total += len(tx)
        m = self.hal.motors
        c = self.fw.counters
        counters = [getattr(c, name) for name in Counters.NAMES]
        return (tick, m.vx, m.vy, m.spray, self.fw.state, self.tx_total, counters), tx
