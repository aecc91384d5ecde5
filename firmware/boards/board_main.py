# The main loop of a board that is a robot in the field: the firmware on
# the board's own GNSS receiver, radio, motors and valve, configured from
# two files on the board's flash:
#
#   mission.json  the robot's configuration, as the sim hands it to a robot
#                 process (deploy/board/install.py writes it from a scenario)
#   board.json    which pins and devices the board has (deploy/board/*.json)
#
# main.py on the board is `from firmware.boards import board_main;
# board_main.main()`. The loop ticks the firmware once per GNSS fix: a
# receiver at 10 Hz sends its sentences in a burst, and the tick comes when
# the burst has ended (the UART quiet for QUIET_MS), so the firmware reads
# a whole fix at once. If no fix comes, it ticks anyway 1.5 ticks after the
# last one (the firmware sees the fix age and stops on a lost fix).
import json
import time

from firmware.boards import devices
from firmware.boards.hil import config_from_dict
from firmware.robot import Firmware

MISSION = "mission.json"
BOARD = "board.json"
QUIET_MS = 3            # at 115200 baud a sentence's bytes are 87 µs apart


class FixClock:
    """Waits for the next tick; -> ms since start (never wraps: built from
    ticks_diff steps). clock: what has ticks_ms, ticks_diff and sleep_ms
    (the `time` module on a board)."""

    def __init__(self, tick_ms, clock=time, quiet_ms=QUIET_MS):
        self.c = clock
        self.tick_ms = tick_ms
        self.late = tick_ms * 3 // 2
        self.quiet = quiet_ms
        self.last = clock.ticks_ms()
        self.now = 0
        self.n = 0              # bytes waiting at the last look
        self.changed = self.last
        self.ticks = 0
        self.unfixed = 0        # ticks that came with no fix arriving

    def wait(self, uart):
        c = self.c
        while True:
            t = c.ticks_ms()
            n = uart.any()
            if n != self.n:
                self.n = n
                self.changed = t
            since = c.ticks_diff(t, self.last)
            if n and (since >= self.tick_ms // 2 or not self.ticks) \
                    and c.ticks_diff(t, self.changed) >= self.quiet:
                return self._tick(t, since)
            if since >= self.late:
                self.unfixed += 1
                return self._tick(t, since)
            c.sleep_ms(1)

    def _tick(self, t, since):
        self.now += since
        self.last = t
        self.ticks += 1
        return self.now


class BoardHal:
    """The firmware's four devices on the board's peripherals."""

    def __init__(self, gnss, radio, motors, nvs):
        self.gnss = gnss
        self.radio = radio
        self.motors = motors
        self.nvs = nvs


def _module(name, modules):
    if modules and name in modules:
        return modules[name]
    return __import__(name)


def _uart(spec, machine):
    g = spec["gnss"]
    return machine.UART(g.get("uart", 1), baudrate=g.get("baud", 115200),
                        tx=machine.Pin(g["tx"]), rx=machine.Pin(g["rx"]),
                        rxbuf=g.get("rxbuf", 1024), timeout=0)


def _espnow(r, modules):
    network = _module("network", modules)
    espnow = _module("espnow", modules)
    sta = network.WLAN(network.STA_IF)
    sta.active(True)
    if "channel" in r:
        sta.config(channel=r["channel"])    # every robot on the same channel
    e = espnow.ESPNow()
    e.active(True)
    from firmware.boards.espnow_radio import BROADCAST, EspNowRadio
    e.add_peer(BROADCAST)
    return EspNowRadio(e)


_LORA_CFG = ("freq_khz", "sf", "bw", "coding_rate", "preamble_len", "output_power", "syncword")


def _lora(r, machine, modules):
    lora = _module("lora", modules)
    pin = machine.Pin
    spi = machine.SPI(r.get("spi", 1), baudrate=r.get("spi_baud", 2000000),
                      sck=pin(r["sck"]), mosi=pin(r["mosi"]), miso=pin(r["miso"]))
    cfg = {}
    for k in _LORA_CFG:
        if k in r:
            cfg[k] = r[k]
    if r["kind"] == "sx1262":
        modem = lora.SX1262(spi=spi, cs=pin(r["cs"]), busy=pin(r["busy"]), dio1=pin(r["dio1"]),
                            reset=pin(r["reset"]), lora_cfg=cfg,
                            dio3_tcxo_millivolts=r.get("tcxo_mv"))
    else:
        modem = lora.SX1276(spi=spi, cs=pin(r["cs"]), dio0=pin(r["dio0"]),
                            dio1=pin(r["dio1"]) if "dio1" in r else None,
                            reset=pin(r["reset"]), lora_cfg=cfg)
    from firmware.boards.lora_radio import LoraRadio
    return LoraRadio(modem)


def _radio(spec, machine, modules):
    r = spec["radio"]
    if r["kind"] == "espnow":
        return _espnow(r, modules)
    if r["kind"] in ("sx1262", "sx1276"):
        return _lora(r, machine, modules)
    raise ValueError("board.json: radio kind %r: choose espnow, sx1262 or sx1276" % r["kind"])


def _wheel(w, m, machine):
    pwm = machine.PWM(machine.Pin(w["pwm"]))
    pwm.freq(m.get("freq", 20000))
    pwm.duty_u16(0)
    return devices.Wheel(pwm, machine.Pin(w["dir"], machine.Pin.OUT), m["max_mm_s"],
                         w.get("reverse", False))


def _heading(h, machine, modules):
    # a BNO055, or a module of the user's on the board: make(machine, spec)
    if h.get("kind") == "bno055":
        from firmware.boards import bno055
        return bno055.make(machine, h)
    if "module" not in h:
        raise ValueError("board.json: heading needs kind bno055 or a module with make()")
    return _module(h["module"], modules).make(machine, h)


def make_hal(spec, machine=None, modules=None, heading=None):
    """The HAL and the GNSS UART from a board.json dict. machine, modules
    (name -> module for network, espnow, lora and the heading module) and
    heading stand in for the board's own in the tests."""
    if machine is None:
        import machine
    uart = _uart(spec, machine)
    m = spec["motors"]
    if heading is None:
        heading = _heading(spec["heading"], machine, modules)
    v = spec["valve"]
    valve = devices.Valve(machine.Pin(v["pin"], machine.Pin.OUT), v.get("active", 1))
    drive = devices.Drive(_wheel(m["left"], m, machine), _wheel(m["right"], m, machine),
                          valve, heading, m.get("turn_mm_s", 200))
    hal = BoardHal(devices.UartGnss(uart), _radio(spec, machine, modules), drive,
                   devices.FileNvs(spec.get("nvs", "nvs.bin")))
    return hal, uart


def _load(path):
    with open(path) as f:
        return json.load(f)


def run(fw, uart, clock, wdt=None, ticks=-1):
    """Tick fw on each fix, for ever (or `ticks` times)."""
    k = 0
    while k != ticks:
        fw.tick(clock.wait(uart))
        if wdt is not None:
            wdt.feed()          # a stuck loop resets the board: motors stop
        k += 1


def main(board=BOARD, mission=MISSION, machine=None, modules=None, clock=time,
         heading=None, ticks=-1):
    spec = _load(board)
    cfg = config_from_dict(_load(mission))
    if machine is None:
        import machine
    hal, uart = make_hal(spec, machine, modules, heading)
    fw = Firmware(cfg, hal)
    wdt = machine.WDT(timeout=spec["wdt_ms"]) if spec.get("wdt_ms") else None
    run(fw, uart, FixClock(cfg.tick_ms, clock), wdt, ticks)
    return fw, hal
