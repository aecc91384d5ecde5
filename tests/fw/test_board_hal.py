# The board HALs (firmware/boards/devices.py, espnow_radio.py, lora_radio.py)
# and the board's main loop (board_main.py) against the stand-in modules of
# standin.py: what each device does with its peripheral, what a pin map
# builds, and a whole mission of one robot on a differential drive whose
# only world is a UART of NMEA, two PWM wheels, a compass and a valve pin.
# Runs under CPython and MicroPython.
import math

import standin
from firmware.boards import board_main, devices
from firmware.boards.espnow_radio import EspNowRadio, BROADCAST
from firmware.boards.lora_radio import LoraRadio, airtime_us
from firmware.gnss import NmeaReader
from fwtest import IS_MICROPYTHON
from firmware.boards.hil import config_from_dict
from firmware.robot import Firmware
from sim.world import nmea
import world

ORIGIN = world.ORIGIN


def _y(j):
    return -9000 + (j - 1) * 1000


def _fix(x_mm, y_mm, t_s):
    lat, lon = nmea.to_latlon(ORIGIN[0], ORIGIN[1], x_mm / 1000.0, y_mm / 1000.0)
    return nmea.gga(lat, lon, t_s), nmea.rmc(lat, lon, t_s)


# -- GNSS on a UART ----------------------------------------------------------

def test_uart_gnss_reads_what_arrived_and_a_cut_sentence_still_parses():
    u = standin.UART(1, baudrate=115200, rxbuf=512, timeout=0)
    g = devices.UartGnss(u)
    buf = bytearray(512)
    assert g.read_into(buf) == 0                 # UART.readinto: None when empty
    gga, rmc = _fix(4000, _y(3), 3600.0)
    s = gga + rmc
    r = NmeaReader()
    u.feed(s[:50])                               # the burst cut between two ticks
    n = g.read_into(buf)
    assert n == 50 and not r.feed(buf, n)
    u.feed(s[50:])
    n = g.read_into(buf)
    assert n == len(s) - 50 and r.feed(buf, n)
    assert r.fixes >= 1 and r.quality == 4
    assert g.read_into(buf) == 0


# -- wheels, valve, drive ----------------------------------------------------

def _wheel(max_mm_s=600, reverse=False):
    return devices.Wheel(standin.PWM(standin.Pin(1)), standin.Pin(2, 1), max_mm_s, reverse)


def test_wheel_sets_duty_and_direction_within_its_range():
    w = _wheel()
    w.set(300)
    assert w.pwm.duty == 32767 and w.dir.v == 0
    w.set(-600)
    assert w.pwm.duty == 65535 and w.dir.v == 1
    w.set(5000)                                  # beyond the motor: full speed
    assert w.pwm.duty == 65535 and w.dir.v == 0 and w.mm_s == 600
    w.set(0)
    assert w.pwm.duty == 0
    r = _wheel(reverse=True)                     # mounted the other way round
    r.set(300)
    assert r.dir.v == 1


def test_valve_opens_at_its_active_level():
    hi = devices.Valve(standin.Pin(4, 1))
    assert hi.pin.v == 0
    hi.set(1)
    assert hi.pin.v == 1
    lo = devices.Valve(standin.Pin(5, 1), active=0)
    assert lo.pin.v == 1                         # closed at start
    lo.set(1)
    assert lo.pin.v == 0
    lo.set(0)
    assert lo.pin.v == 1


def _drive(heading):
    return devices.Drive(_wheel(), _wheel(), devices.Valve(standin.Pin(4, 1)), heading, 200)


def test_drive_turns_in_place_then_drives_and_never_blind():
    h = standin.Heading()
    d = _drive(h)
    h.d10 = 0                                    # facing north, asked to go east
    d.command(500, 0, 0)
    assert d.left.mm_s == 200 and d.right.mm_s == -200      # a right turn in place
    h.d10 = 900                                  # facing east
    d.command(500, 0, 1)
    assert d.left.mm_s == d.right.mm_s == 500 and d.valve.pin.v == 1
    h.d10 = 200                                  # 20 deg east of north, asked north
    d.command(0, 500, 0)
    assert 0 < d.left.mm_s < d.right.mm_s        # on the way, bearing left
    assert abs((d.left.mm_s + d.right.mm_s) // 2 - 470) <= 2     # v cos 20
    h.d10 = 1800                                 # facing south, asked north
    d.command(0, 500, 0)
    assert abs(d.left.mm_s) == abs(d.right.mm_s) == 200 and d.left.mm_s != d.right.mm_s
    d.command(0, 0, 0)
    assert d.left.mm_s == d.right.mm_s == 0
    h.d10 = -1                                   # no heading: stop, counted
    d.command(500, 0, 0)
    assert d.left.mm_s == d.right.mm_s == 0 and d.blind == 1
    assert devices.sin1024(30) == 512 and devices.sin1024(-90) == -1024
    assert devices.sin1024(450) == 1024 and devices.sin1024(200) == -350


class Unicycle:
    """A differential-drive body: wheel speeds from the PWM duty and the
    direction pins, integrated every millisecond."""
    TRACK = 400.0

    def __init__(self, x, y, heading_deg):
        self.x = float(x)
        self.y = float(y)
        self.th = math.radians(90.0 - heading_deg)     # from east, counter-clockwise
        self.left = self.right = None
        self.max = 600

    def heading_d10(self):
        return int(round((90.0 - math.degrees(self.th)) * 10)) % 3600

    def _speed(self, w):
        s = w.pwm.duty * w.max / 65535.0
        return -s if (w.dir.v ^ w.rev) else s

    def step(self, dt_s):
        vl = self._speed(self.left)
        vr = self._speed(self.right)
        v = (vl + vr) / 2.0
        self.th += (vr - vl) / self.TRACK * dt_s
        self.x += v * math.cos(self.th) * dt_s
        self.y += v * math.sin(self.th) * dt_s


def test_drive_on_a_body_goes_where_it_is_asked():
    for vx, vy in ((-400, -300), (0, 500), (350, -350)):
        body = Unicycle(0, 0, 0.0)
        d = _drive(standin.Heading(body))
        body.left, body.right = d.left, d.right
        for ms in range(4000):
            if ms % 100 == 0:
                d.command(vx, vy, 0)
            body.step(0.001)
        x0, y0 = body.x, body.y
        for ms in range(1000):
            if ms % 100 == 0:
                d.command(vx, vy, 0)
            body.step(0.001)
        dx, dy = body.x - x0, body.y - y0
        want = math.atan2(vy, vx)
        got = math.atan2(dy, dx)
        off = abs((got - want + math.pi) % (2 * math.pi) - math.pi)
        assert off < math.radians(3), (vx, vy, math.degrees(off))
        speed = math.sqrt(dx * dx + dy * dy)
        assert abs(speed - math.sqrt(vx * vx + vy * vy)) < 15, (vx, vy, speed)


# -- radios --------------------------------------------------------------------

def _espnow_pair():
    air = standin.Air()
    es = []
    for _ in range(2):
        e = standin.ESPNow(air)
        e.active(True)
        e.add_peer(BROADCAST)
        es.append(e)
    return air, EspNowRadio(es[0]), EspNowRadio(es[1])


def test_espnow_radio_broadcasts_and_receives_in_order():
    air, a, b = _espnow_pair()
    tx = bytearray(48)
    for k in range(3):
        for i in range(48):
            tx[i] = k
        a.send(tx, 20 + k)
    buf = bytearray(64)
    for k in range(3):
        n = b.recv_into(buf)
        assert n == 20 + k and buf[0] == k and buf[n - 1] == k
    assert b.recv_into(buf) == 0
    assert a.sent == 3 and a.e.sent[1] == bytes([1] * 21)


def test_espnow_radio_counts_what_it_cannot_carry():
    air, a, b = _espnow_pair()
    a.e.full = True                              # the driver's queue is full
    a.send(bytearray(48), 30)
    assert a.failed == 1 and a.sent == 0         # counted, not raised
    a.e.full = False
    a.send(bytearray(200), 100)                  # too long for the receiver's buffer
    a.send(bytearray(48), 10)
    buf = bytearray(64)
    assert b.recv_into(buf) == 10 and b.dropped == 1


def test_lora_radio_is_half_duplex_and_skips_a_send_on_the_air():
    clock = standin.Clock()
    air = standin.Air()
    ma = standin.LoraModem(clock, air, airtime_ms=25)
    mb = standin.LoraModem(clock, air, airtime_ms=25)
    a, b = LoraRadio(ma), LoraRadio(mb)
    tx = bytearray(48)
    a.send(tx, 40)
    a.send(tx, 40)                               # still on the air
    assert a.sent == 1 and a.busy == 1
    buf = bytearray(64)
    b.send(tx, 12)                               # b on the air: hears nothing meanwhile
    assert b.recv_into(buf) == 0
    clock.sleep_ms(25)
    assert b.recv_into(buf) == 40
    assert b.recv_into(buf) == 0
    assert a.recv_into(buf) == 12
    for _ in range(5):                           # the driver refills the same packet
        clock.sleep_ms(25)
        a.send(tx, 40)
        assert b.recv_into(buf) == 40
    assert mb.made == 1


def test_lora_airtime_matches_the_semtech_formula():
    # Semtech's calculator: 10 bytes, SF7, 125 kHz, CR 4/5, 8 symbols of
    # preamble, explicit header, CRC: 41.216 ms; SF12 (low data rate
    # optimisation on): 991.232 ms
    assert airtime_us(10, sf=7, bw_hz=125000) == 41216
    assert airtime_us(10, sf=12, bw_hz=125000) == 991232
    frame = airtime_us(48, sf=7, bw_hz=500000)
    assert 20000 < frame < 30000
    assert airtime_us(48, sf=7, bw_hz=125000) == 4 * frame


# -- the main loop's clock -------------------------------------------------------

def test_the_loop_ticks_once_per_fix_and_on_a_lost_fix():
    u = standin.UART(1, 115200, rxbuf=1024, timeout=0)
    gga, rmc = _fix(0, 0, 1.0)

    def receiver(t):
        if t < 2000 and t % 100 == 7:
            u.feed(gga)
        elif t < 2000 and t % 100 == 8:
            u.feed(rmc)

    clock = standin.Clock(receiver)
    fc = board_main.FixClock(100, clock)
    buf = bytearray(512)
    times = []
    for _ in range(25):
        times.append(fc.wait(u))
        u.readinto(buf)                          # what the tick reads
    # one tick per fix, 3 ms after the burst's last byte
    assert times[:20] == [8 + 3 + 100 * k for k in range(20)], times
    assert times[20] - times[19] == 150 and fc.unfixed == 5
    assert fc.ticks == 25


def test_the_clock_survives_the_ms_counter_wrapping():
    clock = standin.Clock()
    clock.t = 0x3fffffff - 120                   # ticks_ms wraps in 2**30 ms
    u = standin.UART(1)
    fc = board_main.FixClock(100, clock)
    times = [fc.wait(u) for _ in range(4)]
    assert times == [150, 300, 450, 600]


# -- a board from its pin map ----------------------------------------------------

BOARD = {
    "gnss": {"uart": 2, "baud": 115200, "tx": 17, "rx": 16},
    "radio": {"kind": "espnow", "channel": 6},
    "motors": {"left": {"pwm": 25, "dir": 26}, "right": {"pwm": 27, "dir": 14, "reverse": True},
               "freq": 20000, "max_mm_s": 600, "turn_mm_s": 200},
    "heading": {"module": "compass"},
    "valve": {"pin": 4, "active": 1},
    "nvs": "",
}


class _Compass:
    made = 0

    @staticmethod
    def make(machine, spec):
        _Compass.made += 1
        return standin.Heading()


def _modules(clock):
    return {"network": standin.Network(), "espnow": standin, "compass": _Compass,
            "lora": standin.Lora(clock)}


def _tmp(name):
    if IS_MICROPYTHON:
        import os
        path = "/tmp/ridgelink-%s" % name
        try:
            os.remove(path)         # (what an earlier run left)
        except OSError:
            pass
        return path
    import tempfile
    import os
    return os.path.join(tempfile.mkdtemp(), name)


def test_a_pin_map_builds_the_hal():
    m = standin.Machine()
    mods = _modules(standin.Clock())
    spec = dict(BOARD, nvs=_tmp("nvs-a.bin"))
    hal, uart = board_main.make_hal(spec, m, mods)
    assert uart.id == 2 and uart.baudrate == 115200 and uart.timeout == 0
    assert [p.n for p in uart.pins] == [17, 16] and len(uart.buf) == 1024
    assert isinstance(hal.radio, EspNowRadio) and hal.radio.e.peers == [BROADCAST]
    w = mods["network"].wlans[0]
    assert w.on and w.cfg == {"channel": 6} and hal.radio.e.on
    d = hal.motors
    assert d.left.pwm.pin.n == 25 and d.left.pwm.f == 20000 and d.right.rev == 1
    assert d.left.dir.n == 26 and d.left.dir.mode == standin.Pin.OUT
    assert d.valve.pin.n == 4 and _Compass.made >= 1
    assert hal.nvs.path == spec["nvs"]


def test_a_pin_map_with_a_lora_modem():
    clock = standin.Clock()
    mods = _modules(clock)
    lora = dict(kind="sx1262", spi=1, sck=5, mosi=6, miso=7, cs=8, busy=9, dio1=10, reset=11,
                freq_khz=868100, sf=7, bw="500", coding_rate=5, output_power=14)
    spec = dict(BOARD, radio=lora, nvs=_tmp("nvs-b.bin"))
    hal, _ = board_main.make_hal(spec, standin.Machine(), mods)
    modem = mods["lora"].modems[0]
    assert isinstance(hal.radio, LoraRadio) and modem.rx
    assert modem.kw["lora_cfg"] == {"freq_khz": 868100, "sf": 7, "bw": "500",
                                    "coding_rate": 5, "output_power": 14}
    assert modem.kw["busy"].n == 9 and modem.kw["spi"].pins[0].n == 5
    bad = dict(BOARD, radio={"kind": "wifi"}, nvs=_tmp("nvs-c.bin"))
    try:
        board_main.make_hal(bad, standin.Machine(), mods)
        assert False, "a radio kind nobody knows was taken"
    except ValueError as e:
        assert "wifi" in str(e) and "espnow" in str(e)


def test_file_nvs_keeps_the_record_across_a_reset():
    path = _tmp("nvs-d.bin")
    a = devices.FileNvs(path)
    buf = bytearray(64)
    assert a.read_into(buf) == 0                 # a new board
    rec = bytearray(b"\x02record!" * 4)
    a.write(rec, 20)
    b = devices.FileNvs(path)                    # after a reset
    assert b.read_into(buf) == 20 and buf[0:20] == rec[0:20]
    bad = devices.FileNvs("/nonexistent-dir/nvs.bin")
    bad.write(rec, 8)                            # flash full or gone: counted
    assert bad.errors == 1 and bad.read_into(buf) == 8


# -- a whole mission on the board stack ---------------------------------------------

GARAGE = (-2500, _y(3))
TARGETS = [(4000, _y(3)), (9000, _y(4))]


def _mission():
    return {"robot": 0, "priority": 0, "method": "itinerary", "a1": [0, -9000],
            "b1": [16000, -9000], "spacing": 1000, "rows": 19, "headland": 2000,
            "origin": [ORIGIN[0], ORIGIN[1]], "targets": [list(p) for p in TARGETS],
            "garage": list(GARAGE), "speed": 500, "radius": 300, "safe_distance": 1000,
            "spray_ms": 3000, "tick_ms": 100, "peer_timeout_ms": 1000,
            "radio_range_mm": 0, "coast_ms": 300}


def _write_json(path, d):
    import json
    with open(path, "w") as f:
        f.write(json.dumps(d))


def test_a_board_sprays_its_targets_and_comes_home():
    clock = standin.Clock()
    m = standin.Machine()
    body = Unicycle(GARAGE[0], GARAGE[1], 90.0)
    sprays = []                                  # (x, y) at each ms the valve is open
    state = {"hal": None}

    def world(t):
        hal = state["hal"]
        if hal is None:
            return
        body.step(0.001)
        if hal.motors.valve.pin.v:
            sprays.append((body.x, body.y))
        if t % 100 == 40:                        # the receiver's fix, at 10 Hz
            gga, rmc = _fix(body.x, body.y, 3600.0 + t / 1000.0)
            m.uarts[0].feed(gga + rmc)

    clock.on_ms = world
    mods = _modules(clock)
    heading = standin.Heading(body)
    # build, then run tick by tick until the robot is done
    spec = dict(BOARD, nvs=_tmp("nvs-e.bin"))
    hal, uart = board_main.make_hal(spec, m, mods, heading)
    body.left, body.right = hal.motors.left, hal.motors.right
    state["hal"] = hal
    fw = Firmware(config_from_dict(_mission()), hal)
    fc = board_main.FixClock(100, clock)
    wdt = standin.WDT()
    for _ in range(3000):
        board_main.run(fw, uart, fc, wdt, ticks=10)
        if fw.state == 7:
            break
    assert fw.state == 7, "not home after %d s (state %d)" % (clock.t // 1000, fw.state)
    assert fw.counters.sprayed == 2 and wdt.feeds == fc.ticks and fc.unfixed == 0
    # ground truth: the valve was open over each target for the spray time
    for tx, ty in TARGETS:
        near = [p for p in sprays if abs(p[0] - tx) < 100 and abs(p[1] - ty) < 100]
        assert len(near) >= 3000, (tx, ty, len(near))
    assert abs(body.x - GARAGE[0]) < 150 and abs(body.y - GARAGE[1]) < 150
    assert hal.radio.sent >= fc.ticks - 5        # an itinerary frame per tick


def test_main_reads_its_files():
    clock = standin.Clock()
    m = standin.Machine()
    board, mission = _tmp("board2.json"), _tmp("mission2.json")
    _write_json(board, dict(BOARD, nvs=_tmp("nvs-f.bin"), wdt_ms=2000))
    _write_json(mission, _mission())
    fw, hal = board_main.main(board, mission, m, _modules(clock), clock, standin.Heading(),
                              ticks=5)
    assert fw.cfg.targets == [tuple(p) for p in TARGETS] and fw.cfg.garage == GARAGE
    assert clock.t == 5 * 150                    # no fix came: a tick each 150 ms


class _Rig:
    # one object for the devices: a closure over them all would have a call
    # frame big enough for MicroPython to put it on the heap
    def __init__(self):
        self.air, self.a, self.b = _espnow_pair()
        self.u = standin.UART(1, rxbuf=512, timeout=0)
        self.g = devices.UartGnss(self.u)
        h = standin.Heading()
        h.d10 = 450                              # (a body's float heading would allocate)
        self.d = _drive(h)
        self.buf = bytearray(512)
        self.tx = bytearray(48)
        self.rx = bytearray(64)

    def tick(self):
        n = self.g.read_into(self.buf)
        self.a.send(self.tx, 30)
        self.b.recv_into(self.rx)
        self.d.command(300, -200, 1)
        self.d.command(0, 400, 0)
        return n


def test_the_board_hal_allocates_nothing_on_the_tick():
    if not IS_MICROPYTHON:
        return
    import micropython
    r = _Rig()
    s = b"".join(_fix(1000, 2000, 10.0))
    r.u.feed(s)
    r.tick()                                     # the send views, made once
    r.a.e.keep = False
    ok = True
    for _ in range(3):
        r.u.feed(s)
        r.b.e.inbox.append(bytes(30))
        micropython.heap_lock()
        try:
            r.tick()
            r.g.read_into(r.buf)
        except MemoryError:
            ok = False
        micropython.heap_unlock()
    assert ok, "MemoryError under heap_lock"
    assert r.a.e.count == 4 and r.a.sent == 4


def test_bno055_heading_from_its_registers():
    from firmware.boards import bno055
    m = standin.Machine()
    m.i2c_regs[0x28] = {0x00: 0xA0, 0x35: 0x00, 0x1A: 0x80, 0x1B: 0x0B}   # 2944 / 16 deg
    h = bno055.make(m, {"kind": "bno055", "i2c": 0, "sda": 21, "scl": 22, "offset_d10": 30})
    bus = m.i2cs[0]
    assert bus.writes == [(0x28, 0x3D, b"\x0c")]               # NDOF mode
    assert [p.n for p in bus.pins] == [22, 21]
    assert h.read() == -1                                    # magnetometer uncalibrated
    m.i2c_regs[0x28][0x35] = 0x03
    assert h.read() == 2944 * 10 // 16 + 30                 # 184.0 deg + 3.0
    m.i2c_regs[0x28][0x1A], m.i2c_regs[0x28][0x1B] = 0x60, 0x16     # 5728: 358 deg
    assert h.read() == (3580 + 30) % 3600
    del m.i2c_regs[0x28]                                     # a loose wire
    assert h.read() == -1 and h.errors == 1
    none = bno055.make(standin.Machine(), {"kind": "bno055", "sda": 1, "scl": 2})
    assert none.read() == -1 and none.errors == 1 and not none.ok
