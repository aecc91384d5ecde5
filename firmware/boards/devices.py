# HAL devices on a board's peripherals (machine.UART, machine.PWM,
# machine.Pin): the GNSS receiver on a UART, a differential drive on two PWM
# channels, the spray valve on a pin, and the non-volatile record in a file
# of the board's flash. Each takes the peripheral objects it drives, made by
# board_main.make_hal from the board's pin map, so the same classes run on
# the unix port against stand-ins (tests/fw/standin.py). Nothing a tick
# calls allocates.
import os

from firmware.boards import memory
from firmware.fixed import hypot

# sin of 0..90 degrees, x1024: the drive needs a heading's unit vector
_SIN = (0, 18, 36, 54, 71, 89, 107, 125, 143, 160, 178, 195, 213, 230, 248, 265, 282,
        299, 316, 333, 350, 367, 384, 400, 416, 433, 449, 465, 481, 496, 512, 527,
        543, 558, 573, 587, 602, 616, 630, 644, 658, 672, 685, 698, 711, 724, 737,
        749, 761, 773, 784, 796, 807, 818, 828, 839, 849, 859, 868, 878, 887, 896,
        904, 912, 920, 928, 935, 943, 949, 956, 962, 968, 974, 979, 984, 989, 994,
        998, 1002, 1005, 1008, 1011, 1014, 1016, 1018, 1020, 1022, 1023, 1023, 1024,
        1024)


def sin1024(deg):
    """sin(deg) x 1024 for a whole number of degrees (any sign)."""
    deg %= 360
    if deg < 90:
        return _SIN[deg]
    if deg < 180:
        return _SIN[180 - deg]
    if deg < 270:
        return -_SIN[deg - 180]
    return -_SIN[360 - deg]


class UartGnss:
    """NMEA from a receiver on a UART opened with timeout=0 and an rxbuf
    that holds a burst (GGA + RMC, ~160 bytes at 10 Hz): each tick reads
    what arrived since the last one. The reader in the firmware keeps a
    sentence cut between two reads."""

    def __init__(self, uart):
        self.uart = uart

    def read_into(self, buf):
        n = self.uart.readinto(buf)
        return n if n else 0      # None: nothing arrived


class Wheel:
    """One motor: a PWM channel for the speed and a pin for the direction
    (an H-bridge's PWM/DIR inputs). set(mm_s) with |mm_s| up to max_mm_s."""

    def __init__(self, pwm, direction, max_mm_s, reverse=False):
        self.pwm = pwm
        self.dir = direction
        self.max = max_mm_s
        self.rev = 1 if reverse else 0      # a motor mounted the other way round
        self.mm_s = 0

    def set(self, mm_s):
        if mm_s > self.max:
            mm_s = self.max
        elif mm_s < -self.max:
            mm_s = -self.max
        self.mm_s = mm_s
        back = 1 if mm_s < 0 else 0
        self.dir.value(back ^ self.rev)
        self.pwm.duty_u16((-mm_s if back else mm_s) * 65535 // self.max)


class Valve:
    """The spray valve (a MOSFET or relay on a pin); active: the level
    that opens it."""

    def __init__(self, pin, active=1):
        self.pin = pin
        self.on = active
        self.pin.value(1 - active)

    def set(self, spray):
        self.pin.value(self.on if spray else 1 - self.on)


class Drive:
    """The firmware's command (vx, vy in the field's east/north frame, mm/s;
    spray) on a differential drive. heading.read() gives the body's heading
    in tenths of a degree clockwise from north (a compass, an IMU, a dual-
    antenna receiver), or -1 when it has none: then the wheels stop (no
    driving blind; counted in `blind`).

    The body turns in place while the wanted direction is more than 30
    degrees off its heading, and otherwise drives at the command's speed
    along its heading (v cos e) while steering by turn_mm_s x sin e (the
    difference between the wheels' speeds), so that it drives where the
    firmware asks and never sideways."""
    COS30 = 887                 # x1024

    def __init__(self, left, right, valve, heading, turn_mm_s=200):
        self.left = left
        self.right = right
        self.valve = valve
        self.heading = heading
        self.turn = turn_mm_s
        self.vx = self.vy = self.spray = 0
        self.blind = 0

    def command(self, vx, vy, spray):
        self.vx = vx
        self.vy = vy
        self.spray = spray
        self.valve.set(spray)
        if vx == 0 and vy == 0:
            self._wheels(0, 0)
            return
        h = self.heading.read()
        if h < 0:
            self.blind += 1
            self._wheels(0, 0)
            return
        self._steer(vx, vy, h // 10)

    # (small methods: MicroPython puts a call's frame on the heap when its
    # arguments, locals and stack pass about 11 words)
    def _steer(self, vx, vy, deg):
        hx = sin1024(deg)           # east
        hy = sin1024(90 - deg)      # north
        v = hypot(vx, vy)
        dot = (hx * vx + hy * vy) >> 10     # v cos e
        crs = (hx * vy - hy * vx) >> 10     # v sin e; > 0: turn left
        self._split(v, dot, crs)

    def _split(self, v, dot, crs):
        if dot * 1024 >= v * self.COS30:
            fwd = dot
        else:
            fwd = 0                 # more than 30 degrees off: turn in place
        if dot <= 0:                # more than 90 degrees off: full turn
            turn = -self.turn if crs < 0 else self.turn
        else:
            turn = crs * self.turn // v
        self._wheels(fwd - turn, fwd + turn)

    def _wheels(self, left, right):
        self.left.set(left)
        self.right.set(right)


class FileNvs(memory.Nvs):
    """The non-volatile record in a file of the board's flash filesystem
    (or the unix port's), read once at start. A write goes to a new file
    renamed over the old one, so a reset in the middle leaves the previous
    record or the new one; a write that fails (flash full) is counted in
    `errors` and the firmware goes on with its copy in memory. (A write
    allocates: once per completed spray, off the steady-state tick.)
    gateway/runner.py's host store is this one, flushed to disk."""
    MISSING = OSError           # what opening a file that is not there raises

    def __init__(self, path):
        memory.Nvs.__init__(self)
        self.path = path
        self.errors = 0
        try:
            with open(path, "rb") as f:
                self.data = f.read()
        except self.MISSING:
            pass                # a new board

    def write(self, buf, n):
        memory.Nvs.write(self, buf, n)
        try:
            self._save(self.path + ".new")
        except OSError as e:
            self.errors += 1
            self._failed(e)

    def _save(self, tmp):
        with open(tmp, "wb") as f:
            f.write(self.data)
        try:
            os.rename(tmp, self.path)       # LittleFS (ESP32, RP2040): replaces
        except OSError:
            os.remove(self.path)            # FAT will not rename over a file
            os.rename(tmp, self.path)

    def _failed(self, e):
        pass
