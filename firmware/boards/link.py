# The serial link between a board and its gateway (hardware in the loop):
# the board side, allocation-free on every per-tick path, MicroPython-safe.
#
# A frame on the line is COBS(payload + CRC-16/CCITT of the payload, big
# endian) followed by one 0x00 byte, so a receiver that joins mid-stream or
# loses bytes resynchronises at the next 0x00. The payload is a msgpack
# array whose first element is the message type:
#
#   HELLO  board -> host  [0, robot id, link version]   (asks for its config)
#   CONFIG host -> board  [1, {configuration}]          (once, at start)
#   TICK   host -> board  [2, tick, sim_ms, nmea, frame, frame, ...]
#   CMD    board -> host  [3, tick, vx, vy, spray, state, tx_total,
#                          [counters...], frame, frame, ...]
#
# nmea and frames are msgpack bin; ints take msgpack's smallest encodings
# (what the msgpack library writes and reads on the host). Bad frames (COBS
# errors, CRC, too long, a payload that is not a message) are dropped and
# counted, never raised. gateway/serial_link.py is the host side.
from firmware.crc import crc16

VERSION = 1
HELLO = 0
CONFIG = 1
TICK = 2
CMD = 3


class Deframer:
    """Bytes from the line in, whole payloads out: take(src, i, n) scans
    src[i:n] and returns where it stopped; when a frame is complete, its
    payload is frame[0:ready] (valid until the next take). Every run of
    bytes ended by a 0x00 is either a payload (of at least one byte) or
    counted in `bad`."""

    def __init__(self, size=1024):
        self.frame = bytearray(size)
        self.n = 0              # bytes of the frame being received
        self.ready = 0
        self.bad = 0            # frames dropped: COBS, CRC, length
        self.over = False       # the frame being received overflowed

    def take(self, src, i, n):
        # (small frames: MicroPython puts a call's frame on the heap when
        # its arguments, locals and stack pass about 11 words)
        self.ready = 0
        while i < n:
            b = src[i]
            i += 1
            if b:
                self._byte(b)
            elif self.n or self.over:
                self._end()
                if self.ready:
                    return i
        return i

    def _byte(self, b):
        if self.n < len(self.frame):
            self.frame[self.n] = b
            self.n += 1
        else:
            self.over = True

    def _end(self):
        m = self.n
        self.n = 0
        if self.over:
            self.over = False
            self.bad += 1
            return
        m = _uncobs(self.frame, m)
        if m < 3:
            self.bad += 1
            return
        c = crc16(self.frame, 0, m - 2)
        if c != (self.frame[m - 2] << 8) | self.frame[m - 1]:
            self.bad += 1
            return
        self.ready = m - 2


def _uncobs(f, m):
    # COBS-decode f[0:m] in place (the output is never longer, and never
    # ahead of the input); -> length, or -1 if it is not a COBS block
    i = 0
    o = 0
    while i < m:
        code = f[i]
        end = i + code
        if code == 0 or end > m:
            return -1
        i += 1
        while i < end:
            f[o] = f[i]
            o += 1
            i += 1
        if code < 0xff and i < m:
            f[o] = 0
            o += 1
    return o


def frame_into(payload, n, out):
    """COBS(payload[0:n] + CRC) + 0x00 into out; -> its length, 0 if out is
    too short (a frame of n bytes needs n + n // 254 + 6)."""
    if len(out) < n + n // 254 + 6:
        return 0
    _e[0] = 0
    _e[1] = 1
    _e[2] = 1
    _stuff_run(out, payload, n)
    c = crc16(payload, 0, n)
    _stuff(out, c >> 8)
    _stuff(out, c & 0xff)
    out[_e[0]] = _e[2]
    out[_e[1]] = 0
    return _e[1] + 1


# the COBS encoder's state: where the open block's code goes, where the
# next byte goes, the open block's code
_e = [0, 0, 0]


def _stuff_run(out, payload, n):
    for k in range(n):
        _stuff(out, payload[k])


def _stuff(out, b):
    if b == 0:
        _close(out, _e[2])
        return
    out[_e[1]] = b
    _e[1] += 1
    _e[2] += 1
    if _e[2] == 0xff:
        _close(out, 0xff)


def _close(out, code):
    out[_e[0]] = code
    _e[0] = _e[1]
    _e[1] += 1
    _e[2] = 1


class Writer:
    """A msgpack payload built in place: array, int, bin."""

    def __init__(self, size=1024):
        self.buf = bytearray(size)
        self.n = 0
        self.ok = True          # False once something did not fit

    def start(self):
        self.n = 0
        self.ok = True

    def _room(self, k):
        if self.n + k > len(self.buf):
            self.ok = False
            return False
        return True

    def array(self, count):
        if count < 16:
            if self._room(1):
                self.buf[self.n] = 0x90 | count
                self.n += 1
        elif self._room(3):
            self.buf[self.n] = 0xdc
            self.buf[self.n + 1] = count >> 8
            self.buf[self.n + 2] = count & 0xff
            self.n += 3

    def int(self, v):
        if -32 <= v < 128:
            if self._room(1):
                self.buf[self.n] = v & 0xff
                self.n += 1
        elif v > 0:
            self._wide(v, 0xcc, 1 if v <= 0xff else (2 if v <= 0xffff else 4))
        else:
            self._wide(v, 0xd0, 1 if v >= -0x80 else (2 if v >= -0x8000 else 4))

    def _wide(self, v, tag, w):
        if not self._room(w + 1):
            return
        self.buf[self.n] = tag + (w >> 1)
        self.n += w + 1
        self._be_into(v, w)

    def _be_into(self, v, w):
        # v big-endian into the w bytes before buf[n]
        k = self.n - 1
        while w:
            self.buf[k] = v & 0xff
            v >>= 8
            k -= 1
            w -= 1

    def bin(self, src, n):
        if n < 256:
            if not self._room(n + 2):
                return
            self.buf[self.n] = 0xc4
            self.buf[self.n + 1] = n
            self.n += 2
        else:
            if not self._room(n + 3):
                return
            self.buf[self.n] = 0xc5
            self.buf[self.n + 1] = n >> 8
            self.buf[self.n + 2] = n & 0xff
            self.n += 3
        k = 0
        while k < n:
            self.buf[self.n + k] = src[k]
            k += 1
        self.n += n


class Reader:
    """Reads a msgpack payload in place: array() -> count, int() -> value,
    bin() -> length (the bytes at buf[at:at + length]); any element of
    another type or running past the end clears `ok` (and reads 0)."""

    def __init__(self):
        self.buf = b""
        self.i = self.n = 0
        self.at = 0
        self.ok = True

    def start(self, buf, n):
        self.buf = buf
        self.i = 0
        self.n = n
        self.ok = True

    def _byte(self):
        if self.i >= self.n:
            self.ok = False
            return 0
        b = self.buf[self.i]
        self.i += 1
        return b

    def _be(self, w):
        v = 0
        for _ in range(w):
            v = (v << 8) | self._byte()
        return v

    def array(self):
        t = self._byte()
        if 0x90 <= t <= 0x9f:
            return t & 0x0f
        if t == 0xdc:
            return self._be(2)
        self.ok = False
        return 0

    def int(self):
        t = self._byte()
        if t < 0x80:
            return t
        if t >= 0xe0:
            return t - 256
        if 0xcc <= t <= 0xce:
            return self._uint(1 << (t - 0xcc))
        if 0xd0 <= t <= 0xd2:
            return self._sint(1 << (t - 0xd0))
        self.ok = False
        return 0

    def _top(self):
        # the next byte, not taken (0 past the end)
        return self.buf[self.i] if self.i < self.n else 0

    def _uint(self, w):
        if w == 4 and self._top() > 0x3f:
            self.ok = False     # beyond 2**30: no bigint on the board
            return 0
        return self._be(w)

    def _sint(self, w):
        hi = self._top()
        if w == 4 and 0x3f < hi < 0xc0:
            self.ok = False
            return 0
        v = self._be(w)
        return v - (1 << (8 * w)) if hi >= 0x80 else v

    def bin(self):
        t = self._byte()
        if t == 0xc4:
            m = self._byte()
        elif t == 0xc5:
            m = self._be(2)
        else:
            self.ok = False
            return 0
        if self.i + m > self.n:
            self.ok = False
            return 0
        self.at = self.i
        self.i += m
        return m


def unpack(buf, n):
    """A whole msgpack value from buf[0:n] (any of nil, bool, int, float,
    str, bin, array, map), or None if it is not one: for the CONFIG message
    at start, which may allocate. -> (value, ok)."""
    _u[0] = 0
    _u[1] = True
    v = _value(buf, n)
    return v, _u[1] and _u[0] == n


_u = [0, True]      # unpack's position, and whether all went well


def _next(buf, n, k):
    i = _u[0]
    if i + k > n:
        _u[1] = False
        return -1
    _u[0] = i + k
    return i


def _uint(buf, n, k):
    i = _next(buf, n, k)
    v = 0
    if i >= 0:
        for j in range(i, i + k):
            v = (v << 8) | buf[j]
    return v


def _value(buf, n):
    i = _next(buf, n, 1)
    if i < 0:
        return None
    t = buf[i]
    if t < 0x80:
        return t
    if t >= 0xe0:
        return t - 256
    if 0x80 <= t <= 0x8f:
        return _map(buf, n, t & 0x0f)
    if 0x90 <= t <= 0x9f:
        return _list(buf, n, t & 0x0f)
    if 0xa0 <= t <= 0xbf:
        return _str(buf, n, t & 0x1f)
    if t == 0xc0:
        return None
    if t == 0xc2 or t == 0xc3:
        return t == 0xc3
    if 0xc4 <= t <= 0xc6:
        k = _uint(buf, n, 1 << (t - 0xc4))
        i = _next(buf, n, k)
        return bytes(buf[i:i + k]) if i >= 0 else None
    if t == 0xca or t == 0xcb:
        import struct
        k = 4 if t == 0xca else 8
        i = _next(buf, n, k)
        return struct.unpack(">f" if k == 4 else ">d", bytes(buf[i:i + k]))[0] if i >= 0 else None
    if 0xcc <= t <= 0xcf:
        return _uint(buf, n, 1 << (t - 0xcc))
    if 0xd0 <= t <= 0xd3:
        k = 1 << (t - 0xd0)
        v = _uint(buf, n, k)
        return v - (1 << (8 * k)) if v >> (8 * k - 1) else v
    if 0xd9 <= t <= 0xdb:
        return _str(buf, n, _uint(buf, n, 1 << (t - 0xd9)))
    if t == 0xdc or t == 0xdd:
        return _list(buf, n, _uint(buf, n, 2 if t == 0xdc else 4))
    if t == 0xde or t == 0xdf:
        return _map(buf, n, _uint(buf, n, 2 if t == 0xde else 4))
    _u[1] = False
    return None


def _str(buf, n, k):
    i = _next(buf, n, k)
    return bytes(buf[i:i + k]).decode() if i >= 0 else None


def _list(buf, n, k):
    out = []
    for _ in range(k):
        if not _u[1]:
            break
        out.append(_value(buf, n))
    return out


def _map(buf, n, k):
    out = {}
    for _ in range(k):
        if not _u[1]:
            break
        key = _value(buf, n)
        out[key] = _value(buf, n)
    return out
