# Stand-ins for a board's modules (machine, network, espnow, lora, time),
# so the board HALs and main loop run on the unix port and CPython. They
# keep the real modules' semantics that the HALs rely on: UART.readinto
# returns None when nothing arrived, ESPNow.recvinto returns the length (0:
# none) and needs a 250-byte buffer, a LoRa modem's poll_recv returns True
# while receiving and a packet when one came, PWM takes duty_u16. The read
# paths copy without allocating, so a HAL's own allocations can be measured.
# Time is virtual: sleep_ms advances it and runs the world's events.
from firmware.boards.memory import copy_into


class Clock:
    """time's ticks_ms / ticks_diff / sleep_ms on a virtual millisecond;
    on_ms(t) is called for every millisecond passed (the world steps)."""

    def __init__(self, on_ms=None):
        self.t = 0
        self.on_ms = on_ms

    def ticks_ms(self):
        return self.t & 0x3fffffff             # wraps as MicroPython's does

    def ticks_diff(self, a, b):
        d = (a - b) & 0x3fffffff
        return d - 0x40000000 if d >= 0x20000000 else d

    def sleep_ms(self, n):
        for _ in range(n):
            self.t += 1
            if self.on_ms is not None:
                self.on_ms(self.t)


class Pin:
    OUT = 1
    IN = 0

    def __init__(self, n, mode=0):
        self.n = n
        self.mode = mode
        self.v = 0
        self.changes = 0

    def value(self, v=None):
        if v is None:
            return self.v
        if v != self.v:
            self.changes += 1
        self.v = v


class PWM:
    def __init__(self, pin):
        self.pin = pin
        self.f = 0
        self.duty = 0

    def freq(self, f=None):
        if f is None:
            return self.f
        self.f = f

    def duty_u16(self, d=None):
        if d is None:
            return self.duty
        if not 0 <= d <= 65535:
            raise ValueError("duty_u16 out of range: %d" % d)
        self.duty = d


class UART:
    """Bytes the receiver sent wait in rxbuf (the oldest are lost when it
    overflows, as on a board)."""

    def __init__(self, uid, baudrate=9600, tx=None, rx=None, rxbuf=256, timeout=1000):
        self.id = uid
        self.baudrate = baudrate
        self.pins = (tx, rx)
        self.timeout = timeout
        self.buf = bytearray(rxbuf)
        self.a = self.b = 0          # waiting: buf[a:b]
        self.overflow = 0

    def feed(self, data):
        if self.a:                   # (host side: may move bytes)
            self.buf[0:self.b - self.a] = self.buf[self.a:self.b]
            self.b -= self.a
            self.a = 0
        for c in data:
            if self.b == len(self.buf):
                self.overflow += 1
                continue
            self.buf[self.b] = c
            self.b += 1

    def any(self):
        return self.b - self.a

    def readinto(self, buf):
        if self.b == self.a:
            return None
        n = copy_into(buf, self.buf, self.a, self.b)
        self.a += n
        if self.a == self.b:
            self.a = self.b = 0
        return n


class SPI:
    def __init__(self, sid, baudrate=1000000, sck=None, mosi=None, miso=None):
        self.id = sid
        self.baudrate = baudrate
        self.pins = (sck, mosi, miso)


class I2C:
    """Registers of the devices on the bus: regs[addr][reg] = byte; a
    missing device raises OSError (ENODEV) as on a board."""

    def __init__(self, iid, scl=None, sda=None, freq=400000):
        self.id = iid
        self.pins = (scl, sda)
        self.freq = freq
        self.regs = {}
        self.writes = []

    def readfrom_mem_into(self, addr, reg, buf):
        if addr not in self.regs:
            raise OSError(19)
        r = self.regs[addr]
        for i in range(len(buf)):
            buf[i] = r.get(reg + i, 0)

    def writeto_mem(self, addr, reg, buf):
        if addr not in self.regs:
            raise OSError(19)
        self.writes.append((addr, reg, bytes(buf)))
        for i in range(len(buf)):
            self.regs[addr][reg + i] = buf[i]


class WDT:
    def __init__(self, timeout=5000):
        self.timeout = timeout
        self.feeds = 0

    def feed(self):
        self.feeds += 1


class Machine:
    """The `machine` module (an object: one per test, nothing shared)."""
    Pin = Pin
    PWM = PWM
    SPI = SPI
    WDT = WDT

    def __init__(self):
        self.uarts = []
        self.i2cs = []
        self.i2c_regs = {}           # what the next I2C bus has on it

    def I2C(self, *args, **kw):
        b = I2C(*args, **kw)
        b.regs = self.i2c_regs
        self.i2cs.append(b)
        return b

    def UART(self, *args, **kw):
        u = UART(*args, **kw)
        self.uarts.append(u)
        return u


class Air:
    """Frames between stand-in radios: a frame sent reaches every other
    radio on the air (lost ones: drop(frame) -> True)."""

    def __init__(self):
        self.radios = []
        self.drop = None

    def carry(self, sender, data):
        if self.drop is not None and self.drop(data):
            return
        for r in self.radios:
            if r is not sender:
                r.inbox.append(bytes(data))


class ESPNow:
    """espnow.ESPNow on an Air."""
    MAX_DATA_LEN = 250

    def __init__(self, air=None):
        self.air = air if air is not None else Air()
        self.air.radios.append(self)
        self.on = False
        self.peers = []
        self.inbox = []
        self.sent = []
        self.full = False            # True: send raises as the driver's full queue does
        self.keep = True
        self.count = 0

    def active(self, on=None):
        if on is not None:
            self.on = on
        return self.on

    def add_peer(self, mac):
        if len(mac) != 6:
            raise ValueError("peer: 6 bytes")
        self.peers.append(bytes(mac))

    def send(self, peer, msg, sync=True):
        if not self.on or peer not in self.peers:
            raise OSError("ESP_ERR_ESPNOW_NOT_FOUND")
        if self.full:
            raise OSError(12)
        if len(msg) > self.MAX_DATA_LEN:
            raise ValueError("ESPNow.send: message too long")
        self.count += 1
        if self.keep:                # (keep=False: only counted, allocation-free)
            self.sent.append(bytes(msg))
            self.air.carry(self, msg)
        return True

    def recvinto(self, data, timeout_ms=None):
        if len(data) < 2 or len(data[1]) < self.MAX_DATA_LEN:
            raise ValueError("ESPNow.recvinto(): Invalid argument")
        if not self.inbox:
            return 0
        m = self.inbox.pop(0)
        return copy_into(data[1], m, 0, len(m))


class Network:
    STA_IF = 0

    def __init__(self):
        self.wlans = []

    def WLAN(self, iface):
        w = _Wlan(iface)
        self.wlans.append(w)
        return w


class _Wlan:
    def __init__(self, iface):
        self.iface = iface
        self.on = False
        self.cfg = {}

    def active(self, on=None):
        if on is not None:
            self.on = on
        return self.on

    def config(self, **kw):
        self.cfg.update(kw)


class RxPacket(bytearray):
    pass


class LoraModem:
    """A modem with micropython-lib lora's non-blocking API. A send stays
    on the air for airtime_ms of virtual time (clock)."""

    def __init__(self, clock, air=None, airtime_ms=25, **kw):
        self.clock = clock
        self.air = air if air is not None else Air()
        self.air.radios.append(self)
        self.kw = kw
        self.airtime = airtime_ms
        self.inbox = []
        self.sent = []
        self.rx = False
        self.tx_until = -1
        self.made = 0                # packets the "driver" allocated

    def start_recv(self, timeout_ms=None, continuous=False, rx_length=0xFF):
        self.rx = continuous

    def poll_recv(self, rx_packet=None):
        if not self.rx:
            return False
        if self.clock.t < self.tx_until or not self.inbox:
            return True
        m = self.inbox.pop(0)
        if rx_packet is None or len(rx_packet) != len(m):
            rx_packet = RxPacket(len(m))
            self.made += 1
        rx_packet[0:len(m)] = m
        return rx_packet

    def prepare_send(self, packet):
        self.pending = bytes(packet)

    def start_send(self):
        self.tx_until = self.clock.t + self.airtime
        self.sent.append(self.pending)
        self.air.carry(self, self.pending)

    def poll_send(self):
        if self.tx_until < 0:
            return False
        if self.clock.t < self.tx_until:
            return True
        done = self.tx_until
        self.tx_until = -1
        return done


class Lora:
    """The `lora` package: SX1262 / SX1276 constructors."""

    def __init__(self, clock, air=None):
        self.clock = clock
        self.air = air
        self.modems = []

    def SX1262(self, **kw):
        m = LoraModem(self.clock, self.air, **kw)
        self.modems.append(m)
        return m

    def SX1276(self, **kw):
        return self.SX1262(**kw)


class Heading:
    """A compass: read() -> tenths of a degree clockwise from north (-1:
    none yet), from a body's heading."""

    def __init__(self, body=None):
        self.body = body
        self.d10 = -1

    def read(self):
        if self.body is not None:
            return self.body.heading_d10()
        return self.d10
