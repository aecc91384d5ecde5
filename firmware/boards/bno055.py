# The drive's heading from a Bosch BNO055 (9-axis IMU with on-chip fusion)
# on I2C: the fused Euler heading in NDOF mode, 1/16 degree per bit,
# clockwise from magnetic north. read() -> tenths of a degree clockwise
# from true north (plus the declination and how the chip is mounted), or -1
# while the magnetometer is uncalibrated or the chip does not answer (the
# drive then stops; a failed I2C read is counted in `errors`, not raised).
_ADDR = 0x28
_CHIP_ID = 0x00         # reads 0xA0
_HEADING = 0x1A         # EUL_Heading_LSB, MSB at 0x1B
_CALIB = 0x35           # CALIB_STAT: sys 7-6, gyr 5-4, acc 3-2, mag 1-0
_OPR_MODE = 0x3D
_NDOF = 0x0C


class Bno055:
    def __init__(self, i2c, addr=_ADDR, offset_d10=0, sleep_ms=None):
        self.i2c = i2c
        self.addr = addr
        self.offset = offset_d10    # declination + mounting, tenths of a degree
        self.b2 = bytearray(2)
        self.b1 = bytearray(1)
        self.errors = 0
        self.ok = False
        try:
            i2c.readfrom_mem_into(addr, _CHIP_ID, self.b1)
            self.ok = self.b1[0] == 0xA0
            self.b1[0] = _NDOF
            i2c.writeto_mem(addr, _OPR_MODE, self.b1)     # from CONFIG: 7 ms
            if sleep_ms is not None:
                sleep_ms(20)
        except OSError:
            self.errors += 1

    def read(self):
        if not self.ok:
            return -1
        try:
            self.i2c.readfrom_mem_into(self.addr, _CALIB, self.b1)
            if self.b1[0] & 3 == 0:
                return -1                   # no magnetic north yet
            self.i2c.readfrom_mem_into(self.addr, _HEADING, self.b2)
        except OSError:
            self.errors += 1
            return -1
        raw = self.b2[0] | (self.b2[1] << 8)
        return (raw * 10 // 16 + self.offset) % 3600


def make(machine, spec):
    """From board.json's "heading": {"kind": "bno055", "i2c": 0, "sda": 21,
    "scl": 22, "addr": 40, "offset_d10": 0}."""
    import time
    i2c = machine.I2C(spec.get("i2c", 0), scl=machine.Pin(spec["scl"]),
                      sda=machine.Pin(spec["sda"]), freq=spec.get("freq", 400000))
    return Bno055(i2c, spec.get("addr", _ADDR), spec.get("offset_d10", 0),
                  getattr(time, "sleep_ms", None))
