"""CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, no reflection,
no final XOR (the check value of b"123456789" is 0x29B1; CPython's
binascii.crc_hqx(data, 0xFFFF) computes the same). Portable MicroPython /
CPython, allocation-free.

The polynomial is (x + 1) times a primitive polynomial of degree 15, so the
code detects every error of 1, 2 or 3 bits (every odd number of bits, and
every 2-bit error) in a codeword of up to 32767 bits, and every burst of up
to 16 bits. Used for the itinerary frame (firmware/itinerary.py) and the
non-volatile record (firmware/robot.py).

Table-driven, one byte per step, the table split into a high and a low byte
string (512 bytes instead of 256 list entries: 1 KB on a 32-bit board, and
bytes can stay in flash when frozen). Every intermediate value is below
2**16, a small int everywhere.
"""


def _tables():
    # built once at import (may allocate); the bit-wise definition itself
    hi = bytearray(256)
    lo = bytearray(256)
    for i in range(256):
        c = i << 8
        for _ in range(8):
            if c & 0x8000:
                c = ((c << 1) ^ 0x1021) & 0xFFFF
            else:
                c = (c << 1) & 0xFFFF
        hi[i] = c >> 8
        lo[i] = c & 0xFF
    return bytes(hi), bytes(lo)


_HI, _LO = _tables()
INIT = 0xFFFF


def crc16(buf, start, end, crc=INIT):
    """CRC of buf[start:end] continuing from `crc` (no slice is made).

    Items are masked to a byte, so an odd buffer (a memoryview of wider
    items) gives some CRC, never an exception.
    """
    hi = _HI
    lo = _LO
    while start < end:
        k = ((crc >> 8) ^ buf[start]) & 0xFF
        crc = (((crc & 0xFF) ^ hi[k]) << 8) | lo[k]
        start += 1
    return crc


def crc16_byte(crc, b):
    """One byte more (for values built on the fly, e.g. at start-up)."""
    k = ((crc >> 8) ^ b) & 0xFF
    return (((crc & 0xFF) ^ _HI[k]) << 8) | _LO[k]
