# Itinerary frame tests; run under CPython (pytest) and MicroPython (mprun.py).
import sys

from fwtest import IS_MICROPYTHON, Lcg

if not IS_MICROPYTHON:
    try:
        import firmware  # noqa: F401
    except ImportError:  # pytest without the repo root on sys.path
        import os
        sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

from firmware import itinerary as iti
from firmware.crc import crc16

# The 12 plain values, in frame order (after the version).
FIELDS = ("robot", "seq", "priority", "path_type", "direction",
          "x", "y", "tx", "ty", "jc", "jl", "state")
# The parts of the claim word (the 13th value), low bits first.
PARTS = ("tm", "held", "ldir", "sides", "lo", "hi", "into", "dside")
SHIFTS = (0, 8, 9, 10, 12, 20, 28, 29)
WIDTHS = (8, 1, 1, 2, 8, 8, 1, 1)
# the echo's parts, in the state word (the 12th value) above the state
EPARTS = ("echo", "echo_robot", "echo_seq", "yields")
ESHIFTS = (4, 5, 13, 29)
# the one-bit parts: exactly the int 0 or 1 (a bool is refused)
BITS = ("held", "ldir", "into", "dside", "yields")
# bit 1 of the direction element (bit 0: the direction)
DPARTS = ("lane",)
ATTRS = FIELDS + PARTS + EPARTS + DPARTS
XY = 2 ** 30 - 1
CLAIM_MAX = 2 ** 30 - 1
RANGES = {
    "robot": (0, 255), "seq": (0, 65535), "priority": (0, 255),
    "path_type": (0, 1), "direction": (0, 1),
    "x": (-XY, XY), "y": (-XY, XY), "tx": (-XY, XY), "ty": (-XY, XY),
    "jc": (0, 255), "jl": (0, 255), "state": (0, 15),
    "tm": (0, 255), "held": (0, 1), "ldir": (0, 1), "sides": (0, 3),
    "lo": (0, 255), "hi": (0, 255), "into": (0, 1), "dside": (0, 1),
    "echo": (0, 1), "echo_robot": (0, 255), "echo_seq": (0, 65535), "yields": (0, 1),
    "lane": (0, 1),
}
STATE_MAX = 2 ** 30 - 1
# Index of each element in a frame whose earlier elements are all single
# bytes (the zero frame): header 0, version 1, robot 2, ... state 13, claim 14.
AT = {}
for _k, _name in enumerate(FIELDS):
    AT[_name] = 2 + _k
AT["claim"] = 14
X_AT = AT["x"]
CLAIM_AT = AT["claim"]
TAIL = 3          # the CRC element: 0xcd, high byte, low byte
ZERO_LEN = 18     # header, 14 one-byte values, the CRC element
MAX_LEN = 48      # every value at its widest (state and claim words 5 bytes)


def claim_of(parts):
    # the claim word from its 8 parts, straight from the bit layout
    w = 0
    for p, s in zip(parts, SHIFTS):
        w |= p << s
    return w


def parts_of(w):
    out = []
    for s, b in zip(SHIFTS, WIDTHS):
        out.append((w >> s) & ((1 << b) - 1))
    return out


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
    # header + 14 values -> a whole frame: the uint16 CRC of all bytes before it
    body = bytes(body) + b"\xcd"
    c = crc_bits(body)
    return body + bytes([c >> 8, c & 0xff])


def body_of(frame):
    return frame[:-TAIL]


def put(body, name, enc):
    # a zero-frame body with element `name` replaced by the bytes enc
    i = AT[name]
    return body[:i] + enc + body[i + 1:]


def uint_enc(v):
    # smallest msgpack encoding of 0 <= v < 2**32, written out independently
    if v < 128:
        return bytes([v])
    if v < 256:
        return bytes([0xcc, v])
    if v < 65536:
        return bytes([0xcd, v >> 8, v & 0xff])
    return bytes([0xce, v >> 24, (v >> 16) & 0xff, (v >> 8) & 0xff, v & 0xff])


def make(values):
    # values for ATTRS in order; missing trailing ones (the claim parts) stay 0
    it = iti.Itinerary()
    for name, v in zip(ATTRS, values):
        setattr(it, name, v)
    return it


def values_of(it):
    return [getattr(it, name) for name in ATTRS]


def encode(it):
    buf = bytearray(iti.MAX_FRAME)
    n = iti.encode_into(it, buf)
    return bytes(buf[:n])


def decodes(frame):
    it = iti.Itinerary()
    ok = iti.decode_into(frame, len(frame), it)
    return values_of(it) if ok else None


SAMPLE_CLAIM = (200, 1, 1, 2, 5, 9, 1, 1)   # tm, held, ldir, sides, lo, hi, into, dside


def sample():
    return make([3, 4242, 7, iti.WORKING, iti.B_TO_A,
                 12345, -8765, 16000, -9000, 12, 11, iti.SPRAYING] + list(SAMPLE_CLAIM))


def biggest():
    return make([255, 65535, 255, 1, 1, -XY, XY, -XY, XY, 255, 255, 15,
                 255, 1, 1, 3, 255, 255, 1, 1, 1, 255, 65535, 1])


def state_of(state, echo, robot, seq, yields=0):
    # the state word, straight from the bit layout
    return (state | (echo << ESHIFTS[0]) | (robot << ESHIFTS[1]) | (seq << ESHIFTS[2])
            | (yields << ESHIFTS[3]))


ZEROS = [0] * len(ATTRS)


def test_constants():
    assert iti.VERSION == 6 and iti.MAX_FRAME == 48
    assert (iti.WORKING, iti.TRANSITION) == (0, 1)
    assert (iti.A_TO_B, iti.B_TO_A, iti.UP, iti.DOWN) == (0, 1, 0, 1)
    states = (iti.GARAGE, iti.TO_ROW, iti.IN_ROW, iti.SPRAYING, iti.WAITING,
              iti.DETOUR, iti.HOMING, iti.DONE, iti.NO_FIX)
    assert states == tuple(range(9))


def test_claim_layout():
    # the parts tile bits 0..29 exactly, without gaps or overlaps
    mask = 0
    for s, b in zip(SHIFTS, WIDTHS):
        part = ((1 << b) - 1) << s
        assert mask & part == 0, s
        mask |= part
    assert mask == CLAIM_MAX
    for name, b in zip(PARTS, WIDTHS):
        assert RANGES[name] == (0, (1 << b) - 1), name
    assert claim_of((255, 1, 1, 3, 255, 255, 1, 1)) == CLAIM_MAX
    assert parts_of(CLAIM_MAX) == [255, 1, 1, 3, 255, 255, 1, 1]
    # each part's field written out: tm 0..7, held 8, ldir 9, sides 10..11,
    # lo 12..19, hi 20..27, into 28, dside 29
    assert [((1 << b) - 1) << s for s, b in zip(SHIFTS, WIDTHS)] == [
        0xff, 0x100, 0x200, 0xc00, 0xff000, 0xff00000, 0x10000000, 0x20000000]
    assert claim_of(SAMPLE_CLAIM) == 0x30905bc8
    assert parts_of(0x30905bc8) == list(SAMPLE_CLAIM)


def test_defaults_are_zero_ints():
    it = iti.Itinerary()
    for name in ATTRS:
        v = getattr(it, name)
        assert type(v) is int and v == 0, name


def test_copy_from():
    a = sample()
    b = iti.Itinerary()
    b.copy_from(a)
    assert values_of(b) == values_of(a)
    c = biggest()
    b.copy_from(c)
    assert values_of(b) == values_of(c)
    # every attribute is copied, the new claim parts too: each one alone
    for name in ATTRS:
        src = iti.Itinerary()
        setattr(src, name, RANGES[name][1])
        dst = biggest()
        setattr(dst, name, RANGES[name][0])
        dst.copy_from(src)
        assert values_of(dst) == values_of(src), name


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
    # claim: tm 200 | held 1 << 8 | ldir 1 << 9 | sides 2 << 10 | lo 5 << 12
    # | hi 9 << 20 | into 1 << 28 | dside 1 << 29
    # = 0xc8 + 0x100 + 0x200 + 0x800 + 0x5000 + 0x900000 + 0x10000000 + 0x20000000
    expected = bytes([
        0x9f, 0x06, 0x03, 0xcd, 0x10, 0x92, 0x07, 0x00, 0x01,
        0xcd, 0x30, 0x39,            # x 12345
        0xd1, 0xdd, 0xc3,            # y -8765
        0xcd, 0x3e, 0x80,            # tx 16000
        0xd1, 0xdc, 0xd8,            # ty -9000
        0x0c, 0x0b, 0x03,            # jc, jl, state (no echo)
        0xce, 0x30, 0x90, 0x5b, 0xc8,  # claim 0x30905bc8
        0xcd, 0xea, 0x63])           # crc 0xea63 of the 30 bytes before it (binascii.crc_hqx)
    assert frame == expected, frame
    assert len(frame) == 32
    assert crc_bits(expected[:-2]) == 0xea63
    assert crc_bits(frame) == 0              # a whole frame is one codeword
    assert decodes(frame) == values_of(sample())


def test_known_small_claims():
    # claim words that fit in 1, 2 and 3 bytes, each frame written out whole
    z = body_of(encode(iti.Itinerary()))
    cases = (
        ((100, 0, 0, 0, 0, 0, 0, 0), b"\x64"),              # tm only: positive fixint
        ((200, 0, 0, 0, 0, 0, 0, 0), b"\xcc\xc8"),          # uint8
        ((0, 1, 0, 0, 0, 0, 0, 0), b"\xcd\x01\x00"),        # held: bit 8
        ((0, 0, 1, 0, 0, 0, 0, 0), b"\xcd\x02\x00"),        # ldir: bit 9
        ((0, 0, 0, 1, 0, 0, 0, 0), b"\xcd\x04\x00"),        # sides A: bit 10
        ((0, 0, 0, 2, 0, 0, 0, 0), b"\xcd\x08\x00"),        # sides B: bit 11
        ((0, 0, 0, 0, 1, 0, 0, 0), b"\xcd\x10\x00"),        # lo 1: bit 12
        ((0, 0, 0, 0, 15, 0, 0, 0), b"\xcd\xf0\x00"),       # lo 15: bits 12..15
        ((255, 1, 1, 3, 15, 0, 0, 0), b"\xcd\xff\xff"),     # the widest uint16
        ((0, 0, 0, 0, 16, 0, 0, 0), b"\xce\x00\x01\x00\x00"),  # lo 16: bit 16
        ((0, 0, 0, 0, 128, 0, 0, 0), b"\xce\x00\x08\x00\x00"),  # lo 128: bit 19
        ((0, 0, 0, 0, 255, 0, 0, 0), b"\xce\x00\x0f\xf0\x00"),  # lo 255: bits 12..19
        ((0, 0, 0, 0, 0, 1, 0, 0), b"\xce\x00\x10\x00\x00"),  # hi 1: bit 20
        ((0, 0, 0, 0, 0, 128, 0, 0), b"\xce\x08\x00\x00\x00"),  # hi 128: bit 27
        ((0, 0, 0, 0, 0, 255, 0, 0), b"\xce\x0f\xf0\x00\x00"),  # hi 255: bits 20..27
        ((0, 0, 0, 0, 0, 0, 1, 0), b"\xce\x10\x00\x00\x00"),  # into: bit 28
        ((0, 0, 0, 0, 0, 0, 0, 1), b"\xce\x20\x00\x00\x00"),  # dside: bit 29
        ((0, 0, 0, 0, 20, 20, 1, 1), b"\xce\x31\x41\x40\x00"),  # paper field's last cell
    )
    for parts, enc in cases:
        it = make([0] * 12 + list(parts))
        frame = encode(it)
        assert frame == seal(z[:CLAIM_AT] + enc), (parts, frame)
        assert decodes(frame) == values_of(it), parts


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
        assert len(frame) == ZERO_LEN - 1 + len(enc), v
        assert decodes(frame)[5] == v, v
        if v < 0:
            continue
        # the same value as the claim word (the last value, before the CRC)
        it = make([0] * 12 + parts_of(v))
        frame = encode(it)
        assert frame[CLAIM_AT:-TAIL] == enc, (v, frame)
        assert len(frame) == ZERO_LEN - 1 + len(enc), v
        assert decodes(frame) == values_of(it), v


def test_frame_sizes():
    assert len(encode(iti.Itinerary())) == ZERO_LEN == 18
    assert len(encode(biggest())) == MAX_LEN == 48
    assert MAX_LEN <= iti.MAX_FRAME
    assert len(encode(sample())) == 32


def test_extremes_round_trip():
    for name in ATTRS:
        lo, hi = RANGES[name]
        for v in (lo, hi, lo + 1, hi - 1, (lo + hi) // 2):
            for it in (iti.Itinerary(), biggest()):
                setattr(it, name, v)
                echo_consistent(it, name)
                assert decodes(encode(it)) == values_of(it), (name, v)


def echo_consistent(it, name):
    # the echo's parts are sent only with the echo bit set
    if name in EPARTS[1:3]:
        it.echo = 1
    elif not it.echo:
        it.echo_robot = it.echo_seq = 0


def test_state_word():
    z = body_of(encode(iti.Itinerary()))
    at = AT["state"]
    # state 0..15 in bits 0..3, echo bit 4, echo_robot 5..12, echo_seq 13..28
    cases = (
        ((8, 0, 0, 0), b"\x08"),
        ((3, 1, 0, 0), b"\x13"),
        ((0, 1, 1, 0), b"\x30"),
        ((2, 1, 7, 0), b"\xcc\xf2"),
        ((0, 1, 255, 0), b"\xcd\x1f\xf0"),
        ((0, 1, 0, 1), b"\xcd\x20\x10"),
        ((4, 1, 3, 4242), b"\xce\x02\x12\x40\x74"),
        ((15, 1, 255, 65535), b"\xce\x1f\xff\xff\xff"),
    )
    for (st, e, r, q), enc in cases:
        assert uint_enc(state_of(st, e, r, q)) == enc
        it = iti.Itinerary()
        it.state, it.echo, it.echo_robot, it.echo_seq = st, e, r, q
        frame = encode(it)
        assert frame == seal(z[:at] + enc + z[at + 1:]), (st, e, r, q, frame)
        assert decodes(frame) == values_of(it)
    assert state_of(15, 1, 255, 65535, 1) == STATE_MAX
    # the yield bit, with or without an echo
    for e in (0, 1):
        it = iti.Itinerary()
        it.state, it.echo, it.yields = 6, e, 1
        assert decodes(encode(it)) == values_of(it)
        assert uint_enc(state_of(6, e, 0, 0, 1)) == body_of(encode(it))[at:at + 5]
    buf = bytearray(iti.MAX_FRAME)
    # echo parts without the echo bit, or out of range, are never sent ...
    for name, bad in (("echo_robot", 1), ("echo_seq", 1), ("echo", 2), ("echo", True),
                      ("echo_robot", 256), ("echo_seq", 65536), ("echo_seq", -1),
                      ("state", 16), ("state", -1), ("echo_robot", 1.0)):
        it = sample()
        setattr(it, name, bad)
        if name != "echo" and bad != 1:
            it.echo = 1
        assert iti.encode_into(it, buf) == 0, (name, bad)
    # ... nor accepted: a state word with robot or seq bits but no echo bit,
    # or beyond 30 bits
    for w in (32, 1 << 13, (1 << 29) - 1 - 16, (1 << 30) - 1 - 16, 1 << 30):
        assert decodes(seal(z[:at] + uint_enc(w) + z[at + 1:])) is None, w
    assert decodes(seal(z[:at] + uint_enc(STATE_MAX) + z[at + 1:])) is not None


def test_each_claim_part_lands_in_its_bits():
    for k in range(len(PARTS)):
        hi = RANGES[PARTS[k]][1]
        for v in (1, hi):
            parts = [0] * len(PARTS)
            parts[k] = v
            it = make([0] * 12 + parts)
            frame = encode(it)
            assert frame[CLAIM_AT:-TAIL] == uint_enc(v << SHIFTS[k]), (PARTS[k], v)
            assert decodes(frame) == values_of(it), (PARTS[k], v)
            # every other part at its maximum: no part leaks into another
            parts = [RANGES[p][1] for p in PARTS]
            parts[k] = 0
            it = make([0] * 12 + parts)
            frame = encode(it)
            assert frame[CLAIM_AT:-TAIL] == uint_enc(CLAIM_MAX ^ (hi << SHIFTS[k])), k
            assert decodes(frame) == values_of(it), (PARTS[k], v)


def test_random_claims_round_trip():
    rng = Lcg(4711)
    z = body_of(encode(iti.Itinerary()))
    buf = bytearray(iti.MAX_FRAME)
    dst = iti.Itinerary()
    for trial in range(3000):
        parts = []
        for name in PARTS:
            hi = RANGES[name][1]
            r = rng.next(10)
            parts.append(0 if r == 0 else (hi if r == 1 else rng.next(hi + 1)))
        it = make([0] * 12 + parts)
        frame = encode(it)
        assert frame == seal(z[:CLAIM_AT] + uint_enc(claim_of(parts))), (parts, frame)
        assert decodes(frame) == values_of(it), parts
        # the same claim behind a sample's values, through one buffer as the
        # firmware does it
        s = sample()
        for name, v in zip(PARTS, parts):
            setattr(s, name, v)
        n = iti.encode_into(s, buf)
        assert n == 27 + len(uint_enc(claim_of(parts))), (n, parts)
        assert iti.decode_into(buf, n, dst) and values_of(dst) == values_of(s), parts


def test_encode_rejects_out_of_range_and_non_ints():
    buf = bytearray(iti.MAX_FRAME)
    for name in FIELDS:
        lo, hi = RANGES[name]
        for bad in (lo - 1, hi + 1, 2 ** 40, -2 ** 40, 1.0, None, True, "1"):
            it = sample()
            setattr(it, name, bad)
            assert iti.encode_into(it, buf) == 0, (name, bad)


def test_encode_rejects_out_of_range_claim_parts():
    buf = bytearray(iti.MAX_FRAME)
    for k in range(len(PARTS)):
        name = PARTS[k]
        lo, hi = RANGES[name]
        # hi + 1 would spill into the next part's bits (or beyond bit 29);
        # bools are refused even where their value is in range
        for bad in (lo - 1, hi + 1, 2 * hi + 1, -hi, 2 ** 31, 2 ** 40, -2 ** 40,
                    1.0, 0.0, None, True, False, "1", b"\x01"):
            for it in (sample(), iti.Itinerary(), biggest()):
                setattr(it, name, bad)
                assert iti.encode_into(it, buf) == 0, (name, bad)
    # the bounds themselves are sent
    for name in PARTS:
        for v in RANGES[name]:
            it = sample()
            setattr(it, name, v)
            assert iti.encode_into(it, buf) > 0, (name, v)


def test_claim_part_spill_is_not_sent():
    # One past a part's top is the lowest bit of its neighbour (or bit 30):
    # were it packed unchecked it would read back as a different claim.
    buf = bytearray(iti.MAX_FRAME)
    for k in range(len(PARTS)):
        over = [0] * len(PARTS)
        over[k] = RANGES[PARTS[k]][1] + 1
        if k + 1 < len(PARTS):
            nxt = [0] * len(PARTS)
            nxt[k + 1] = 1
            assert claim_of(over) == claim_of(nxt), PARTS[k]
        else:
            assert claim_of(over) == CLAIM_MAX + 1
        assert iti.encode_into(make([0] * 12 + over), buf) == 0, PARTS[k]
        # nor with every other part set: no carry into the rest
        full = [RANGES[p][1] for p in PARTS]
        full[k] += 1
        assert iti.encode_into(make([0] * 12 + full), buf) == 0, PARTS[k]
    # the old layout's lo and hi of 9 bits are out of range now
    for name in ("lo", "hi"):
        for v in (256, 300, 511):
            it = sample()
            setattr(it, name, v)
            assert iti.encode_into(it, buf) == 0, (name, v)


def test_bit_parts_take_only_int_0_and_1():
    buf = bytearray(iti.MAX_FRAME)
    for name in BITS:
        for v in (0, 1):
            it = sample()
            setattr(it, name, v)
            n = iti.encode_into(it, buf)
            dst = iti.Itinerary()
            # (the sample's state word is one byte; with the yield bit, 5)
            assert n == (36 if name == "yields" and v else 32), (name, v)
            assert iti.decode_into(buf, n, dst), (name, v)
            got = getattr(dst, name)
            assert type(got) is int and got == v, (name, v)
        for bad in (True, False, 2, -1, 1.0, 0.0, None, "0", "1"):
            for it in (sample(), iti.Itinerary(), biggest()):
                setattr(it, name, bad)
                assert iti.encode_into(it, buf) == 0, (name, bad)


def test_encode_rejects_short_buffer():
    assert iti.encode_into(sample(), bytearray(iti.MAX_FRAME - 1)) == 0
    assert iti.encode_into(biggest(), bytearray(iti.MAX_FRAME - 1)) == 0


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


def test_decode_claim_word_bounds():
    z = body_of(encode(iti.Itinerary()))
    good = (
        (b"\x00", 0), (b"\x7f", 127), (b"\xcc\x05", 5), (b"\xcd\x00\x05", 5),
        (b"\xd0\x05", 5), (b"\xd1\x00\x05", 5), (b"\xd2\x00\x00\x00\x05", 5),
        (b"\xcd\xff\xff", 65535), (b"\xce\x00\x01\x00\x00", 2 ** 16),
        (b"\xce\x00\x10\x00\x00", 2 ** 20), (b"\xce\x0f\xf0\x00\x00", 255 << 20),
        (b"\xce\x10\x00\x00\x00", 2 ** 28), (b"\xce\x20\x00\x00\x00", 2 ** 29),
        (b"\xd2\x30\x00\x00\x00", 3 << 28),
        (b"\xce\x3f\xff\xff\xff", CLAIM_MAX), (b"\xd2\x3f\xff\xff\xff", CLAIM_MAX),
    )
    for enc, w in good:
        got = decodes(seal(put(z, "claim", enc)))
        assert got == [0] * 12 + parts_of(w) + [0, 0, 0, 0, 0], (enc, got)
    # the top bits, part by part as the layout says (tm, held, ldir, sides,
    # lo, hi, into, dside)
    for enc, parts in (
            (b"\xce\x00\x0f\xf0\x00", [0, 0, 0, 0, 255, 0, 0, 0]),
            (b"\xce\x0f\xf0\x00\x00", [0, 0, 0, 0, 0, 255, 0, 0]),
            (b"\xce\x10\x00\x00\x00", [0, 0, 0, 0, 0, 0, 1, 0]),
            (b"\xce\x20\x00\x00\x00", [0, 0, 0, 0, 0, 0, 0, 1]),
            (b"\xce\x31\x41\x40\x00", [0, 0, 0, 0, 20, 20, 1, 1]),
            (b"\xce\x30\x90\x5b\xc8", list(SAMPLE_CLAIM)),
            (b"\xce\x3f\xff\xff\xff", [255, 1, 1, 3, 255, 255, 1, 1])):
        assert decodes(seal(put(z, "claim", enc))) == [0] * 12 + parts + [0, 0, 0, 0, 0], enc
    bad = (
        b"\xce\x40\x00\x00\x00",          # 2**30: one beyond the 30 bits
        b"\xce\x7f\xff\xff\xff", b"\xce\x80\x00\x00\x00", b"\xce\xff\xff\xff\xff",
        b"\xd2\x40\x00\x00\x00", b"\xd2\x7f\xff\xff\xff",
        b"\xff", b"\xe0",                 # negative fixint -1, -32
        b"\xd0\xff", b"\xd0\x80",         # int8 -1, -128
        b"\xd1\xff\xff", b"\xd1\x80\x00",  # int16
        b"\xd2\xff\xff\xff\xff",          # int32 -1
        b"\xd2\xc0\x00\x00\x01",          # -(2**30 - 1): a valid coordinate, not a claim
        b"\xd2\xc0\x00\x00\x00", b"\xd2\x80\x00\x00\x00",
        b"\xcf\x00\x00\x00\x00\x00\x00\x00\x05",   # uint64
        b"\xd3\x00\x00\x00\x00\x00\x00\x00\x05",   # int64
        b"\xc0", b"\xc2", b"\xc3",        # nil, false, true
        b"\xca\x00\x00\x00\x00", b"\xa1a", b"\x90", b"\x80",
    )
    for enc in bad:
        assert decodes(seal(put(z, "claim", enc))) is None, enc
    # the same under the sample's values, where the claim sits further on
    g = body_of(encode(sample()))
    at = len(g) - 5                        # the sample's claim is a uint32
    assert g[at] == 0xce
    assert decodes(seal(g[:at] + b"\xce\x3f\xff\xff\xff")) == values_of(sample())[:12] + parts_of(CLAIM_MAX) + values_of(sample())[20:]
    for enc in bad:
        assert decodes(seal(g[:at] + enc)) is None, enc


def v2_frame(values):
    # the VERSION 2 format: fixarray of 14 = version 2, the 12 values, the CRC
    body = bytearray(b"\x9e\x02")
    for v in values:
        if v >= 0:
            body += uint_enc(v)
        elif v >= -32:
            body.append(v & 0xff)
        elif v >= -128:
            body += bytes([0xd0, v & 0xff])
        elif v >= -32768:
            body += bytes([0xd1, (v >> 8) & 0xff, v & 0xff])
        else:
            body += bytes([0xd2, (v >> 24) & 0xff, (v >> 16) & 0xff, (v >> 8) & 0xff, v & 0xff])
    return seal(body)


def test_version_2_frames_are_rejected():
    s = values_of(sample())[:12]
    old = v2_frame(s)
    # what the previous firmware sent for the sample (the old known frame)
    assert old == bytes([
        0x9e, 0x02, 0x03, 0xcd, 0x10, 0x92, 0x07, 0x00, 0x01,
        0xcd, 0x30, 0x39, 0xd1, 0xdd, 0xc3, 0xcd, 0x3e, 0x80, 0xd1, 0xdc, 0xd8,
        0x0c, 0x0b, 0x03, 0xcd, 0x2b, 0x55]), old
    for values in (s, [0] * 12, values_of(biggest())[:12]):
        old = v2_frame(values)
        assert decodes(old) is None, old
        assert decodes(bytearray(old)) is None, old
        # neither with the new version number, nor with a 15 header
        assert decodes(seal(old[:1] + bytes([iti.VERSION]) + old[2:-TAIL])) is None
        assert decodes(seal(b"\x9f" + old[1:-TAIL])) is None
        assert decodes(seal(b"\x9f" + bytes([iti.VERSION]) + old[2:-TAIL])) is None
        # a new frame with the old header or the old version
        new = body_of(encode(make(values)))
        assert decodes(seal(b"\x9e" + new[1:])) is None
        assert decodes(seal(new[:1] + b"\x02" + new[2:])) is None
        assert decodes(seal(b"\x9e\x02" + new[2:])) is None
        assert decodes(seal(new)) is not None


def test_decode_rejects_bad_frames():
    good = encode(sample())
    g = body_of(good)
    z = body_of(encode(iti.Itinerary()))
    # malformed bodies, each sealed with a correct CRC: the structure alone
    # must reject them
    bad_bodies = [
        b"\x9f", g[:-1], g + b"\x00",
        b"\x9e" + g[1:], b"\x9d" + g[1:], b"\x90" + g[1:],
        b"\x9e" + g[1:-5],                               # 14 elements, no claim
        b"\xdc\x00\x0f" + g[1:],                         # array16 of 15
        b"\xdc\x00\x10" + g[1:] + b"\x00",               # array16 of 16
        b"\xdd\x00\x00\x00\x0f" + g[1:],                 # array32
        g[:1] + b"\x01" + g[2:],                         # version 1 ...
        g[:1] + b"\x02" + g[2:],
        g[:1] + b"\x03" + g[2:],                         # version 3 (no echo)
        g[:1] + b"\x04" + g[2:],                         # version 4 (no yield bit)
        g[:1] + b"\x05" + g[2:],                         # version 5 (no lane bit)
        g[:1] + b"\x07" + g[2:],
        g[:1] + b"\x00" + g[2:],
        put(z, "x", b"\xc0"),                            # nil
        put(z, "x", b"\xc3"),                            # true
        put(z, "x", b"\xca\x00\x00\x00\x00"),            # float32
        put(z, "x", b"\xa1a"),                           # str
        put(z, "x", b"\xcf" + b"\x00" * 7 + b"\x05"),
        put(z, "x", b"\xd3" + b"\x00" * 7 + b"\x05"),
        put(z, "x", b"\xce\x40\x00\x00\x00"),            # 2**30
        put(z, "x", b"\xce\xff\xff\xff\xff"),
        put(z, "x", b"\xd2\xc0\x00\x00\x00"),            # -2**30
        put(z, "x", b"\xd2\x80\x00\x00\x00"),
        put(z, "x", b"\xd2\x7f\xff\xff\xff"),
        put(z, "robot", b"\xcd\x01\x00"),                # robot 256
        put(z, "robot", b"\xff"),                        # robot -1
        put(z, "path_type", b"\x02"),                    # path_type 2
        put(z, "direction", b"\x04"),                    # direction 4 (bit 0 direction, bit 1 lane)
        put(z, "state", b"\xcd\x01\x00"),                # echo parts without the echo bit
        put(z, "state", b"\xce\x40\x00\x00\x00"),        # state word 2**30
        put(z, "jc", b"\xcd\x01\x00"),                   # jc 256
        put(z, "claim", b"\xce\x40\x00\x00\x00"),        # claim 2**30
        put(z, "claim", b"\xff"),                        # claim -1
        z[:-1] + b"\xcd\x00",                            # claim cut in two
        z[:-1],                                          # claim missing
        z + b"\x00",                                     # one value too many
        put(z, "state", b"\xcd\x00")[:-1],               # state cut in two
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
        bytes([0x9e]) + g[1:],                           # a version-2 header
        b"\x9e" + seal(g)[1:],
        v2_frame(values_of(sample())[:12]),              # a whole version-2 frame
    ]
    v1 = bytearray(z[:-1])                               # 13 elements, no CRC
    v1[0] = 0x9d
    v1[1] = 1
    bad += [b"", b"\x9f", b"\x9f\xcd\x00\x00", bytes(v1)]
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
    assert values_of(it) == ZEROS


def test_decode_failure_leaves_target_unchanged():
    before = values_of(sample())
    # last value (the claim) out of range: every earlier element parsed fine first
    for enc in (b"\xce\x40\x00\x00\x00", b"\xff", b"\xc0"):
        frame = seal(put(body_of(encode(iti.Itinerary())), "claim", enc))
        it = sample()
        assert not iti.decode_into(frame, len(frame), it)
        assert values_of(it) == before
    # and a good frame does touch every attribute, the claim parts included
    it = sample()
    assert iti.decode_into(encode(biggest()), MAX_LEN, it)
    assert values_of(it) == values_of(biggest())


def check_decoded(it):
    for name in ATTRS:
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
            buf[0] = 0x9f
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
    for it in (iti.Itinerary(), sample(), biggest()):
        frame = encode(it)
        for weight in (1, 2):
            acc = flips_accepted(frame, weight)
            assert acc[0] == 0, (frame, weight, acc)
            # the parser alone would have taken many of them: the CRC did it
            assert acc[1] > 0, (frame, weight, acc)


def test_every_three_bit_flip_is_rejected():
    # 18 bytes: C(144, 3) = 487344 patterns
    acc = flips_accepted(encode(iti.Itinerary()), 3)
    assert acc[0] == 0 and acc[1] > 1000, acc


def test_every_truncation_is_rejected():
    for it in (iti.Itinerary(), sample(), biggest()):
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
        assert values_of(dst) == ZEROS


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
    ext = biggest()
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
    assert (n1, n2) == (48, 32)
    assert values_of(dst) == values_of(src)
