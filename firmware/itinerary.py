"""Itinerary record and its radio frame (portable MicroPython / CPython).

Every robot broadcasts its itinerary (the paper's Table 1) in one frame:

    one msgpack fixarray of 15 ints (first byte 0x9f)
    [VERSION, robot, seq, priority, path_type, direction,
     x, y, tx, ty, jc, jl, state, claim, crc]

Beyond the paper's Table 1, `claim` packs the two things the headland
rules need (see firmware/claims.py) into one int of 30 bits, so that the
frame stays a fixarray (at most 15 elements) and short:

    bits 0..7    tm: the sender's GNSS time of day when it sent the frame,
                 in 20 ms units, modulo 256 (5.12 s; 86 400 s is a multiple
                 of it, so midnight does not break it). A receiver takes the
                 difference with its own GNSS time as the frame's age.
    bit  8       held: the lane claim is in use (else only posted)
    bit  9       ldir: the claim's way along the lane (0 = to higher cells)
    bits 10..11  sides: headland sides claimed (1 = A, 2 = B; 0 = no claim)
    bits 12..19  lo: first lane cell claimed (0..255)
    bits 20..27  hi: last lane cell claimed
    bit  28      into: the way ends in a row (its entry), not at a garage
    bit  29      dside: the side the way ends on (0 = A, 1 = B)

and `state` is a word too, so that a robot can echo the claims it hears
(rule 5 of the headland rules: a claim is granted only when every peer that
could contest it is known to have heard it):

    bits 0..3    state (0..8, below)
    bit  4       echo: the next two parts are set
    bits 5..12   echo_robot: a robot whose posted claim I heard
    bits 13..28  echo_seq: the seq of its last frame I took
                 (echo_robot = the sender itself: not an echo but a note,
                 echo_seq then a robot it took over and hears again;
                 firmware/takeover.py, rule 2)
    bit  29      yields: my held claim yields to held ones it overlaps (I
                 stop on the lane short of their cells until they are
                 released; see firmware/claims.py)

Each of the first 14 ints uses the smallest msgpack encoding, chosen exactly
as msgpack-python's packer does (positive fixint, negative fixint, uint8/16/32
for values > 127, int8/16/32 for values < -32), so the frame up to the CRC is
``msgpack.packb(values)`` with the array header of 15, and any standard
msgpack decoder reads a frame.

The last element, crc, is always a uint16 (0xcd, high byte, low byte): the
CRC-16/CCITT-FALSE (firmware/crc.py: poly 0x1021, init 0xFFFF) of every byte
of the frame before its two CRC bytes, the 0xcd tag included. So the CRC of
a whole frame is 0, and the frame is one CRC codeword of at most 47 bytes
(376 bits): every error of 1, 2 or 3 bits anywhere in it, and every burst of
up to 16 bits, is detected. The fixed width is deliberate (the one exception
to smallest encodings): with a value-dependent width the check bits would
not sit at a fixed place and a flip in the tag could shift them, so that
guarantee would not hold. A truncated frame fails without the CRC: its 14
values end where they did in the whole frame, not 3 bytes before its end.

Valid ranges (anything else is never sent and never accepted):

    VERSION 6 | robot, priority, jc, jl 0..255 | seq 0..65535 | state 0..2**30 - 1
    claim 0..2**30 - 1
    path_type 0..1 | direction 0..3 | x, y, tx, ty -(2**30 - 1) .. 2**30 - 1 (mm)

The `direction` element carries the direction in bit 0 and, in bit 1,
`lane`: the claimed way runs on the home lane (firmware/claims.py; a field
with a home lane), so that every robot knows which lane a claim is on.

The largest frame is 48 bytes (MAX_FRAME); on the paper field 18..36
(most are 32: coordinates beyond 255 mm take 3 bytes, the claim 5 once a
claim was made, and the state 5 while it echoes a claim). Rows (jc, jl)
are 0..255 as the lane cells are.
The coordinate bound keeps every value a small int on 32-bit boards.

The decoder is tolerant in one way only: it accepts any msgpack int encoding
of an in-range value among the 14 (other encoders may not minimise). It
rejects: a header other than fixarray-15 (array16/array32 included), a
version other than VERSION, non-int elements, 64-bit ints (0xcf/0xd3: never
needed, and a 32-bit board could not read them without bigints),
out-of-range values, a CRC not encoded as uint16 or not matching, truncation
and trailing bytes. Versions 1 (no CRC), 2 (no claim) and 3 (no echo) are
, 4 (no yield bit)
and 5 (no lane bit) are not accepted: a fleet runs one firmware version.

Both encode_into and decode_into are allocation-free on MicroPython and never
raise on bad input. They share a module-level scratch list, so they are not
reentrant: do not call them from an interrupt handler.
"""
import sys

from firmware.crc import crc16

try:
    from micropython import const
except ImportError:
    def const(x):
        return x

_IS_MP = sys.implementation.name == "micropython"

VERSION = const(6)
MAX_FRAME = const(48)

# path_type
WORKING = const(0)
TRANSITION = const(1)

# direction on a working path (same values as plan.py)
A_TO_B = const(0)
B_TO_A = const(1)
# direction on a transition path: towards higher row numbers (jc > jl) or lower
UP = const(0)
DOWN = const(1)

# state
GARAGE = const(0)
TO_ROW = const(1)      # on a transition path towards row jc
IN_ROW = const(2)      # driving on a working path
SPRAYING = const(3)
WAITING = const(4)
DETOUR = const(5)
HOMING = const(6)      # returning to the garage
DONE = const(7)
NO_FIX = const(8)

_N = const(14)         # values per frame (the CRC follows them)
_HEADER = const(0x9f)  # fixarray of 15: the values and the CRC
_U16 = const(0xcd)     # the CRC's tag: always uint16, so its bytes are the last two
_XY = const(0x3fffffff)

# Per-element bounds, in frame order (element 0 is the version).
_LO = (VERSION, 0, 0, 0, 0, 0, -_XY, -_XY, -_XY, -_XY, 0, 0, 0, 0)
_HI = (VERSION, 255, 65535, 255, 1, 3, _XY, _XY, _XY, _XY, 255, 255, _XY, _XY)

# Payload bytes for the tags 0xcc..0xd3; 0 marks the 64-bit ints we reject.
_WIDTH = (1, 2, 4, 0, 1, 2, 4, 0)

# Values move between the frame and an Itinerary through this list, so that
# validation can finish before the caller's object is touched.
_vals = [0] * _N


class Itinerary:
    def __init__(self):
        self.robot = 0
        self.seq = 0
        self.priority = 0
        self.path_type = 0
        self.direction = 0
        self.x = 0
        self.y = 0
        self.tx = 0
        self.ty = 0
        self.jc = 0       # current row (transition path: the row headed for); 0 = none
        self.jl = 0       # last row; 0 = none (garage)
        self.state = 0
        self.tm = 0       # GNSS time of sending, 20 ms units mod 256
        self.held = 0     # 1: the lane claim is in use
        self.ldir = 0     # the claim's way along the lane: 0 up, 1 down
        self.sides = 0    # lane claim: 1 = side A, 2 = side B, 3 = both, 0 = none
        self.lo = 0       # lane cells claimed, lo..hi (firmware/claims.py)
        self.hi = 0
        self.into = 0     # 1: the claimed way ends at a row entry
        self.dside = 0    # the side it ends on (0 A, 1 B)
        self.echo = 0     # 1: echo_robot, echo_seq are set
        self.echo_robot = 0   # a robot whose posted claim I heard ...
        self.echo_seq = 0     # ... and the seq of its last frame I took
        self.yields = 0   # 1: the held claim yields to held ones it overlaps
        self.lane = 0     # 1: the claimed way runs on the home lane (claims.py)

    def copy_from(self, other):
        self.robot = other.robot
        self.seq = other.seq
        self.priority = other.priority
        self.path_type = other.path_type
        self.direction = other.direction
        self.x = other.x
        self.y = other.y
        self.tx = other.tx
        self.ty = other.ty
        self.jc = other.jc
        self.jl = other.jl
        self.state = other.state
        self.tm = other.tm
        self.held = other.held
        self.ldir = other.ldir
        self.sides = other.sides
        self.lo = other.lo
        self.hi = other.hi
        self.into = other.into
        self.dside = other.dside
        self.echo = other.echo
        self.echo_robot = other.echo_robot
        self.echo_seq = other.echo_seq
        self.yields = other.yields
        self.lane = other.lane


def _load(it):
    v = _vals
    v[0] = VERSION
    v[1] = it.robot
    v[2] = it.seq
    v[3] = it.priority
    v[4] = it.path_type
    v[5] = it.direction | (it.lane << 1) if _bit(it.direction) and _bit(it.lane) else -1
    v[6] = it.x
    v[7] = it.y
    v[8] = it.tx
    v[9] = it.ty
    v[10] = it.jc
    v[11] = it.jl
    v[12] = _pack_state(it)
    v[13] = _pack(it)


def _pack(it):
    # out of range parts make the word invalid (encode_into then sends nothing)
    tm = it.tm
    lo = it.lo
    hi = it.hi
    sd = it.sides
    if not (_int(tm) and _int(lo) and _int(hi) and _int(sd) and _bit(it.held)
            and _bit(it.ldir) and _bit(it.into) and _bit(it.dside)):
        return -1
    if not (0 <= tm <= 255 and 0 <= lo <= 255 and 0 <= hi <= 255 and 0 <= sd <= 3):
        return -1
    return (tm | (sd << 10) | (lo << 12) | (hi << 20)
            | (it.held << 8) | (it.ldir << 9) | (it.into << 28) | (it.dside << 29))


def _pack_state(it):
    st = it.state
    r = it.echo_robot
    q = it.echo_seq
    if not (_int(st) and _int(r) and _int(q) and _bit(it.echo) and _bit(it.yields)):
        return -1
    if not (0 <= st <= 15 and 0 <= r <= 255 and 0 <= q <= 65535):
        return -1
    if not it.echo:
        return st | (it.yields << 29) if r == 0 and q == 0 else -1
    return st | 16 | (r << 5) | (q << 13) | (it.yields << 29)


def _int(v):
    return type(v) is int


def _bit(v):
    return type(v) is int and (v == 0 or v == 1)


def _store(it):
    v = _vals
    it.robot = v[1]
    it.seq = v[2]
    it.priority = v[3]
    it.path_type = v[4]
    it.direction = v[5] & 1
    it.lane = v[5] >> 1
    it.x = v[6]
    it.y = v[7]
    it.tx = v[8]
    it.ty = v[9]
    it.jc = v[10]
    it.jl = v[11]
    w = v[12]
    it.state = w & 15
    it.echo = (w >> 4) & 1
    it.echo_robot = (w >> 5) & 255
    it.echo_seq = (w >> 13) & 0xFFFF
    it.yields = (w >> 29) & 1
    w = v[13]
    it.tm = w & 255
    it.held = (w >> 8) & 1
    it.ldir = (w >> 9) & 1
    it.sides = (w >> 10) & 3
    it.lo = (w >> 12) & 255
    it.hi = (w >> 20) & 255
    it.into = (w >> 28) & 1
    it.dside = (w >> 29) & 1


def _valid(k):
    v = _vals[k]
    # bool is an int subclass but msgpack would send it as true/false
    return type(v) is int and _LO[k] <= v <= _HI[k]


def _put_be(buf, j, v, w):
    # big-endian, w bytes; >> on a negative int keeps the two's complement
    end = j + w
    k = end
    while k > j:
        k -= 1
        buf[k] = v & 0xff
        v >>= 8
    return end


def _put(buf, i, v):
    if -32 <= v < 128:
        buf[i] = v & 0xff
        return i + 1
    if v > 0:
        w = 1 if v <= 0xff else (2 if v <= 0xffff else 4)
        buf[i] = 0xcc + (w >> 1)
    else:
        w = 1 if v >= -0x80 else (2 if v >= -0x8000 else 4)
        buf[i] = 0xd0 + (w >> 1)
    return _put_be(buf, i + 1, v, w)


def encode_into(it, buf):
    """Write the frame for `it` at buf[0:]; return its length.

    Returns 0 (nothing to send) if a field is not an int or is out of range,
    or if buf is shorter than MAX_FRAME. buf must be a writable byte buffer.
    """
    if len(buf) < MAX_FRAME:
        return 0
    _load(it)
    for k in range(_N):
        if not _valid(k):
            return 0
    buf[0] = _HEADER
    i = 1
    for k in range(_N):
        i = _put(buf, i, _vals[k])
    buf[i] = _U16
    c = crc16(buf, 0, i + 1)
    buf[i + 1] = c >> 8
    buf[i + 2] = c & 0xff
    return i + 3


# MicroPython allocates the frame of a call on the heap once its args + locals
# + stack exceed ~11 words, so the reader is split into small functions.

def _be(buf, i, t):
    # Payload of the tag 0xcc + t at buf[i]; t >= 4 is signed.
    end = i + 1 + _WIDTH[t]
    i += 1
    v = buf[i]
    if t >= 4 and v >= 0x80:
        v -= 256
    i += 1
    while i < end:
        v = (v << 8) | buf[i]  # |v| never exceeds the final value's
        i += 1
    return v


def _wide_ok(buf, i, t):
    # A 32-bit payload whose top byte would take the value beyond +-(2**30 - 1)
    # is out of every range: refuse it before shifting so no bigint is made.
    hi = buf[i + 1]
    if t == 2:
        return hi <= 0x3f
    return hi <= 0x3f or hi >= 0xc0


def _read_tagged(buf, n, i, k):
    # uint8/16/32 or int8/16/32 at buf[i] into _vals[k]; next index, or 0.
    t = buf[i] - 0xcc
    if t < 0 or t > 7:
        return 0
    w = _WIDTH[t]
    if w == 0 or i + w >= n:
        return 0
    if w == 4 and not _wide_ok(buf, i, t):
        return 0
    _vals[k] = _be(buf, i, t)
    return i + w + 1


def _buf_ok(buf, n):
    if type(n) is not int or n < 1 or n > MAX_FRAME:
        return False
    if type(buf) is memoryview and not _IS_MP:
        # a memoryview must index to one unsigned byte per item
        if buf.ndim != 1 or buf.format != "B":
            return False
    if n > len(buf):
        return False
    # MicroPython's memoryview hides its typecode: refuse float items here;
    # other int item types only ever yield range-checked ints below.
    return type(buf[0]) is int and buf[0] == _HEADER


def decode_into(buf, n, it):
    """Parse the frame in buf[0:n] into `it`; True on success.

    On any error return False and leave `it` unchanged.
    """
    if not _buf_ok(buf, n):
        return False
    if _MEMO is not None:
        return _decode_memo(buf, n, it)
    if not _parse(buf, n - 3) or not _crc_ok(buf, n) or not _echo_ok():
        return False
    _store(it)
    return True


# On a CPython host many firmware instances share one process (the sim's
# in-process transport, the sweeps): every robot decodes the same frame
# each tick, so the values of a frame are kept by its bytes and each frame
# is parsed once per process. The same result as parsing it: decoding is a
# function of the bytes alone. (Not on MicroPython: the key would allocate.)
_MEMO = None if _IS_MP else {}
_MEMO_MAX = 16384


def _decode_memo(buf, n, it):
    key = bytes(buf[0:n])
    v = _MEMO.get(key)
    if v is None:
        ok = _parse(buf, n - 3) and _crc_ok(buf, n) and _echo_ok()
        v = tuple(_vals) if ok else ()
        if len(_MEMO) >= _MEMO_MAX:
            _MEMO.clear()
        _MEMO[key] = v
    if not v:
        return False
    _vals[:] = v
    _store(it)
    return True


def _parse(buf, end):
    # The 14 values into _vals; they must end exactly at `end`, where the
    # CRC's tag is. (Not in decode_into: more locals there would make
    # MicroPython heap-allocate its call frame. One loop, the fixints
    # inline: most values are small, and a call per value costs more than
    # reading it.)
    i = 1
    k = 0
    while k < _N:
        if i >= end:
            return False
        v = buf[i]
        if 0 <= v < 0x80:
            i += 1
        elif 0xe0 <= v <= 0xff:
            v -= 256
            i += 1
        else:
            i = _read_tagged(buf, end, i, k)
            if i == 0:
                return False
            v = _vals[k]
        if v < _LO[k] or v > _HI[k]:
            return False
        _vals[k] = v
        k += 1
    return i == end


def _echo_ok():
    # echo parts without the echo bit are never sent (the yield bit above
    # them stands alone)
    w = _vals[12] & 0x1fffffff
    return w < 16 or (w & 16) != 0


def _crc_ok(buf, n):
    # the uint16 tag, then the CRC of everything before its two bytes
    if buf[n - 3] != _U16:
        return False
    return crc16(buf, 0, n - 2) == ((buf[n - 2] & 0xff) << 8) | (buf[n - 1] & 0xff)
