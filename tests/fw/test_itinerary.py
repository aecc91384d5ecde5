# Itinerary frame tests; run under CPython (pytest) and MicroPython (mprun.py).
import sys

from fwtest import IS_MICROPYTHON

if not IS_MICROPYTHON:
    try:
        import firmware  # noqa: F401
    except ImportError:  # pytest without the repo root on sys.path
        import os
        sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

from firmware import itinerary as iti
from firmware.crc import crc16

FIELDS = ("robot", "seq", "priority", "path_type", "direction",
          "x", "y", "tx", "ty", "jc", "jl", "state")
XY = 2 ** 30 - 1
RANGES = {
    "robot": (0, 255), "seq": (0, 65535), "priority": (0, 255),
    "path_type": (0, 1), "direction": (0, 1),
    "x": (-XY, XY), "y": (-XY, XY), "tx": (-XY, XY), "ty": (-XY, XY),
    "jc": (0, 65535), "jl": (0, 65535), "state": (0, 255),
}
# Index of x in a frame whose earlier fields are all single-byte ints.
X_AT = 7
TAIL = 3          # the CRC element: 0xcd, high byte, low byte


def crc_bits(data):
    # CRC-16/CCITT-FALSE bit by bit, straight from its definition (poly
    # 0x1021, init 0xFFFF): independent of the firmware's table.
    c = 0xffff
    for b in data:
        c ^= b << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x1021) & 0xffff if c & 0x8000 else (c << 1) & 0xffff
    return c


def seal(body):
    # header + 13 values -> a whole frame: the uint16 CRC of all bytes before it
    body = bytes(body) + b"\xcd"
    c = crc_bits(body)
    return body + bytes([c >> 8, c & 0xff])


def body_of(frame):
    return frame[:-TAIL]


def make(values):
    it = iti.Itinerary()
    for name, v in zip(FIELDS, values):
        setattr(it, name, v)
    return it


def values_of(it):
    return [getattr(it, name) for name in FIELDS]


def encode(it):
    buf = bytearray(iti.MAX_FRAME)
    n = iti.encode_into(it, buf)
    return bytes(buf[:n])


def decodes(frame):
    it = iti.Itinerary()
    ok = iti.decode_into(frame, len(frame), it)
    return values_of(it) if ok else None


def sample():
    return make([3, 4242, 7, iti.WORKING, iti.B_TO_A,
                 12345, -8765, 16000, -9000, 12, 11, iti.SPRAYING])


class Lcg:
    # MicroPython has no portable `random`; a fixed LCG makes the fuzz repeatable.
    def __init__(self, seed):
        self.s = seed

    def next(self, n):
        self.s = (self.s * 1103515245 + 12345) & 0x7fffffff
        return (self.s >> 8) % n


def test_constants():
    assert iti.VERSION == 2 and iti.MAX_FRAME == 48
    assert (iti.WORKING, iti.TRANSITION) == (0, 1)
    assert (iti.A_TO_B, iti.B_TO_A, iti.UP, iti.DOWN) == (0, 1, 0, 1)
    states = (iti.GARAGE, iti.TO_ROW, iti.IN_ROW, iti.SPRAYING, iti.WAITING,
              iti.DETOUR, iti.HOMING, iti.DONE, iti.NO_FIX)
    assert states == tuple(range(9))


def test_defaults_are_zero_ints():
    it = iti.Itinerary()
    for name in FIELDS:
        v = getattr(it, name)
        assert type(v) is int and v == 0, name


def test_copy_from():
    a = sample()
    b = iti.Itinerary()
    b.copy_from(a)
    assert values_of(b) == values_of(a)


def test_crc_check_value():
    from firmware.crc import crc16_byte
    data = b"123456789"
    assert crc_bits(data) == 0x29b1           # the catalogue's check value
    assert crc16(data, 0, len(data)) == 0x29b1
    assert crc16(bytearray(data), 3, 9, crc16(data, 0, 3)) == 0x29b1
    c = 0xffff
    for b in data:
        c = crc16_byte(c, b)
    assert c == 0x29b1
    for n in range(1, 48):
        blob = bytes((i * 37 + n) & 0xff for i in range(n))
        assert crc16(blob, 0, n) == crc_bits(blob), n


def test_known_frame():
    frame = encode(sample())
    expected = bytes([
        0x9e, 0x02, 0x03, 0xcd, 0x10, 0x92, 0x07, 0x00, 0x01,
        0xcd, 0x30, 0x39,            # x 12345
        0xd1, 0xdd, 0xc3,            # y -8765
        0xcd, 0x3e, 0x80,            # tx 16000
        0xd1, 0xdc, 0xd8,            # ty -9000
        0x0c, 0x0b, 0x03,
        0xcd, 0x2b, 0x55])           # crc 0x2b55 of the 24 bytes before it
    assert frame == expected, frame
    assert crc_bits(frame[:-2]) == 0x2b55
    assert crc_bits(frame) == 0              # a whole frame is one codeword
    assert decodes(frame) == values_of(sample())


def test_smallest_encoding_at_every_boundary():
    cases = (
        (0, b"\x00"), (127, b"\x7f"), (128, b"\xcc\x80"), (255, b"\xcc\xff"),
        (256, b"\xcd\x01\x00"), (65535, b"\xcd\xff\xff"),
        (65536, b"\xce\x00\x01\x00\x00"), (XY, b"\xce\x3f\xff\xff\xff"),
        (-1, b"\xff"), (-32, b"\xe0"), (-33, b"\xd0\xdf"), (-128, b"\xd0\x80"),
        (-129, b"\xd1\xff\x7f"), (-32768, b"\xd1\x80\x00"),
        (-32769, b"\xd2\xff\xff\x7f\xff"), (-XY, b"\xd2\xc0\x00\x00\x01"),
    )
    for v, enc in cases:
        it = iti.Itinerary()
        it.x = v
        frame = encode(it)
        assert frame[X_AT:X_AT + len(enc)] == enc, (v, frame)
        assert len(frame) == 13 + len(enc) + TAIL, v
        assert decodes(frame)[5] == v, v


def test_frame_sizes():
    assert len(encode(iti.Itinerary())) == 17
    big = make([255, 65535, 255, 1, 1, -XY, XY, -XY, XY, 65535, 65535, 255])
    assert len(encode(big)) == 42 <= iti.MAX_FRAME


def test_extremes_round_trip():
    for name in FIELDS:
        lo, hi = RANGES[name]
        for v in (lo, hi, lo + 1, hi - 1, (lo + hi) // 2):
            it = iti.Itinerary()
            setattr(it, name, v)
            assert decodes(encode(it)) == values_of(it), (name, v)


def test_encode_rejects_out_of_range_and_non_ints():
    buf = bytearray(iti.MAX_FRAME)
    for name in FIELDS:
        lo, hi = RANGES[name]
        for bad in (lo - 1, hi + 1, 2 ** 40, -2 ** 40, 1.0, None, True, "1"):
            it = sample()
            setattr(it, name, bad)
            assert iti.encode_into(it, buf) == 0, (name, bad)


def test_encode_rejects_short_buffer():
    assert iti.encode_into(sample(), bytearray(iti.MAX_FRAME - 1)) == 0


def test_decode_accepts_buffer_types_and_longer_buffers():
    frame = encode(sample())
    want = values_of(sample())
    for buf in (frame, bytearray(frame), memoryview(frame), memoryview(bytearray(frame))):
        assert decodes(buf) == want
    padded = bytearray(iti.MAX_FRAME)
    padded[0:len(frame)] = frame
    it = iti.Itinerary()
    assert iti.decode_into(padded, len(frame), it)
    assert values_of(it) == want


def test_decode_accepts_non_minimal_ints():
    frame = body_of(encode(iti.Itinerary()))
    # x = 5 as uint16, uint32, int8, int16, int32
    for enc in (b"\xcd\x00\x05", b"\xce\x00\x00\x00\x05", b"\xd0\x05",
                b"\xd1\x00\x05", b"\xd2\x00\x00\x00\x05"):
        f = seal(frame[:X_AT] + enc + frame[X_AT + 1:])
        assert decodes(f)[5] == 5, enc
    f = seal(frame[:X_AT] + b"\xd1\xff\xff" + frame[X_AT + 1:])
    assert decodes(f)[5] == -1


def test_decode_rejects_bad_frames():
    good = encode(sample())
    g = body_of(good)
    z = body_of(encode(iti.Itinerary()))
    # malformed bodies, each sealed with a correct CRC: the structure alone
    # must reject them
    bad_bodies = [
        b"\x9e", g[:-1], g + b"\x00",
        b"\x9d" + g[1:], b"\x9f" + g[1:] + b"\x00",
        b"\xdc\x00\x0e" + g[1:],                       # array16
        g[:1] + b"\x01" + g[2:],                         # version 1 ...
        g[:1] + b"\x03" + g[2:],
        g[:1] + b"\x00" + g[2:],
        z[:X_AT] + b"\xc0" + z[X_AT + 1:],                # nil
        z[:X_AT] + b"\xc3" + z[X_AT + 1:],                # true
        z[:X_AT] + b"\xca\x00\x00\x00\x00" + z[X_AT + 1:],  # float32
        z[:X_AT] + b"\xa1a" + z[X_AT + 1:],               # str
        z[:X_AT] + b"\xcf" + b"\x00" * 7 + b"\x05" + z[X_AT + 1:],
        z[:X_AT] + b"\xd3" + b"\x00" * 7 + b"\x05" + z[X_AT + 1:],
        z[:X_AT] + b"\xce\x40\x00\x00\x00" + z[X_AT + 1:],  # 2**30
        z[:X_AT] + b"\xce\xff\xff\xff\xff" + z[X_AT + 1:],
        z[:X_AT] + b"\xd2\xc0\x00\x00\x00" + z[X_AT + 1:],  # -2**30
        z[:X_AT] + b"\xd2\x80\x00\x00\x00" + z[X_AT + 1:],
        z[:X_AT] + b"\xd2\x7f\xff\xff\xff" + z[X_AT + 1:],
        z[:2] + b"\xcd\x01\x00" + z[3:],                # robot 256
        z[:2] + b"\xff" + z[3:],                         # robot -1
        z[:5] + b"\x02" + z[6:],                         # path_type 2
        z[:6] + b"\x02" + z[7:],                         # direction 2
        z[:-1] + b"\xcd\x01\x00",                       # state 256
        z[:-3] + b"\xce\x00\x01\x00\x00" + z[-2:],     # jc 65536
        z[:-1] + b"\xcd\x00",                            # state cut in two
    ]
    bad = [seal(b) for b in bad_bodies]
    # the CRC element itself
    c = crc_bits(g + b"\xcd")
    bad += [
        g + b"\xcd" + bytes([c >> 8, (c & 0xff) ^ 1]),   # wrong CRC
        g + b"\xcd" + bytes([c & 0xff, c >> 8]),         # byte order
        g + b"\xcc" + bytes([c >> 8]),                   # uint8: not the width
        g + b"\xce\x00\x00" + bytes([c >> 8, c & 0xff]),  # uint32
        g + b"\xd1" + bytes([c >> 8, c & 0xff]),         # int16
        g + b"\x00" + bytes([c >> 8, c & 0xff]),         # no tag
        g, g + b"\xcd", g + b"\xcd" + bytes([c >> 8]),
        good + b"\x00", good + good,
        bytes([0x9d]) + g[1:],                           # a version-1 frame
        b"\x9d" + seal(g)[1:],
    ]
    v1 = bytearray(z)                                    # 13 elements, no CRC
    v1[0] = 0x9d
    v1[1] = 1
    bad += [b"", b"\x9e", b"\x9e\xcd\x00\x00", bytes(v1)]
    bad += [good[:n] for n in range(len(good))]
    for frame in bad:
        assert decodes(frame) is None, frame
        assert decodes(bytearray(frame)) is None, frame


def test_decode_rejects_bad_lengths():
    frame = encode(sample())
    buf = bytearray(64)
    buf[0:len(frame)] = frame
    it = iti.Itinerary()
    for n in (0, -1, len(frame) - 1, len(frame) + 1, iti.MAX_FRAME + 1, 64, 65, None, 1.5):
        assert not iti.decode_into(buf, n, it), n
    assert not iti.decode_into(frame, len(frame) + 1, it)
    assert not iti.decode_into(b"", 0, it) and not iti.decode_into(b"", 1, it)
    assert values_of(it) == [0] * 12


def test_decode_failure_leaves_target_unchanged():
    before = values_of(sample())
    # last value out of range: every earlier element parsed fine first
    frame = seal(body_of(encode(iti.Itinerary()))[:-1] + b"\xcd\x01\x00")
    it = sample()
    assert not iti.decode_into(frame, len(frame), it)
    assert values_of(it) == before


def check_decoded(it):
    for name in FIELDS:
        v = getattr(it, name)
        lo, hi = RANGES[name]
        assert type(v) is int and lo <= v <= hi, (name, v)


def flip_distinct(rng, buf, n, k):
    # k distinct bits of buf[0:n] inverted
    done = []
    while len(done) < k:
        bit = rng.next(8 * n)
        if bit not in done:
            done.append(bit)
            buf[bit >> 3] ^= 1 << (bit & 7)


def test_fuzz_never_raises():
    rng = Lcg(12345)
    base = encode(sample())
    buf = bytearray(iti.MAX_FRAME + 8)
    out = bytearray(iti.MAX_FRAME)
    it = iti.Itinerary()
    accepted = [0, 0, 0, 0]
    for trial in range(4000):
        kind = trial % 4
        if kind == 0:      # random bytes behind a valid header
            n = rng.next(iti.MAX_FRAME + 4)
            for i in range(n):
                buf[i] = rng.next(256)
            buf[0] = 0x9e
        elif kind == 3:    # a corrupted body under a correct CRC: the parser decides
            body = bytearray(body_of(base))
            flip_distinct(rng, body, len(body), 1 + rng.next(3))
            f = seal(body)
            n = len(f)
            buf[0:n] = f
        else:              # valid frame with 1-3 bit flips, or truncated
            n = len(base)
            buf[0:n] = base
            if kind == 1:
                flip_distinct(rng, buf, n, 1 + rng.next(3))
            else:
                n = rng.next(n)
        if iti.decode_into(buf, n, it):
            accepted[kind] += 1
            check_decoded(it)
            again = iti.Itinerary()
            m = iti.encode_into(it, out)
            assert m > 0 and iti.decode_into(out, m, again)
            assert values_of(again) == values_of(it)
    # flips and truncations never pass; the parser behind the CRC still
    # accepts what is well formed
    assert accepted[1] == 0 and accepted[2] == 0, accepted
    assert accepted[3] > 100, accepted


_scratch = iti.Itinerary()


def flips_accepted(frame, weight):
    # every pattern of exactly `weight` (1..3) distinct bit flips of frame;
    # -> (accepted, rejected by the CRC alone)
    n = len(frame)
    buf = bytearray(frame)
    it = iti.Itinerary()
    bits = 8 * n
    acc = [0, 0]
    _flips(buf, n, it, 0, bits, weight, acc)
    return acc


def _flips(buf, n, it, lo, bits, left, acc):
    for b in range(lo, bits):
        buf[b >> 3] ^= 1 << (b & 7)
        if left > 1:
            _flips(buf, n, it, b + 1, bits, left - 1, acc)
        else:
            if iti.decode_into(buf, n, it):
                acc[0] += 1
            elif _well_formed(buf, n):
                acc[1] += 1
        buf[b >> 3] ^= 1 << (b & 7)


def _well_formed(buf, n):
    # would the frame pass without its CRC check? (given a correct CRC, does
    # it parse)
    if n < 4 or buf[n - TAIL] != 0xcd:
        return False
    c = crc16(buf, 0, n - 2)
    b1 = buf[n - 2]
    b2 = buf[n - 1]
    buf[n - 2] = c >> 8
    buf[n - 1] = c & 0xff
    ok = iti.decode_into(buf, n, _scratch)
    buf[n - 2] = b1
    buf[n - 1] = b2
    return ok


def test_every_one_and_two_bit_flip_is_rejected():
    big = make([255, 65535, 255, 1, 1, -XY, XY, -XY, XY, 65535, 65535, 255])
    for it in (iti.Itinerary(), sample(), big):
        frame = encode(it)
        for weight in (1, 2):
            acc = flips_accepted(frame, weight)
            assert acc[0] == 0, (frame, weight, acc)
            # the parser alone would have taken many of them: the CRC did it
            assert acc[1] > 0, (frame, weight, acc)


def test_every_three_bit_flip_is_rejected():
    # 17 bytes: C(136, 3) = 410040 patterns
    acc = flips_accepted(encode(iti.Itinerary()), 3)
    assert acc[0] == 0 and acc[1] > 1000, acc


def test_every_truncation_is_rejected():
    big = make([255, 65535, 255, 1, 1, -XY, XY, -XY, XY, 65535, 65535, 255])
    for it in (iti.Itinerary(), sample(), big):
        frame = encode(it)
        buf = bytearray(iti.MAX_FRAME)
        buf[0:len(frame)] = frame
        dst = iti.Itinerary()
        for n in range(len(frame)):
            assert not iti.decode_into(frame[:n], n, dst), n
            assert not iti.decode_into(buf, n, dst), n          # the rest still there
            # cut and re-sealed: still not a frame (the values end too early)
            if n > TAIL:
                assert decodes(seal(frame[:n - TAIL])) is None, n
        assert values_of(dst) == [0] * 12


def round_trip(a, buf, dst):
    # one encode + decode as the firmware does it; 0 if the decode failed
    n = iti.encode_into(a, buf)
    if not iti.decode_into(buf, n, dst):
        return 0
    return n


def test_zero_allocation():
    if not IS_MICROPYTHON:
        return
    import gc
    import micropython
    src = sample()
    ext = make([255, 65535, 255, 1, 1, -XY, XY, -XY, XY, 65535, 65535, 255])
    dst = iti.Itinerary()
    buf = bytearray(iti.MAX_FRAME)
    n1 = n2 = 0
    for _ in range(10):
        n1 = round_trip(ext, buf, dst)
        n2 = round_trip(src, buf, dst)
    locked_ok = True
    gc.collect()
    gc.disable()
    alloc0 = gc.mem_alloc()
    total0 = micropython.mem_total()
    for _ in range(1000):
        n1 = round_trip(ext, buf, dst)
        n2 = round_trip(src, buf, dst)
    total1 = micropython.mem_total()
    alloc1 = gc.mem_alloc()
    micropython.heap_lock()
    try:
        n1 = round_trip(ext, buf, dst)
        n2 = round_trip(src, buf, dst)
    except MemoryError:
        locked_ok = False
    micropython.heap_unlock()
    gc.enable()
    assert alloc1 == alloc0, (alloc0, alloc1)
    assert total1 == total0, (total0, total1)
    assert locked_ok
    assert (n1, n2) == (42, 27)
    assert values_of(dst) == values_of(src)
