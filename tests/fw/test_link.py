# The board side of the serial link (firmware/boards/link.py): COBS frames
# with a CRC, msgpack payloads written and read in place. Round trips,
# frames split and run together, 10,000 damaged frames (none raises, every
# one counted), and no allocation on MicroPython. Runs under CPython and
# MicroPython; tests/test_serial_link.py checks it against the host side.
from firmware.boards import link
from fwtest import IS_MICROPYTHON, Lcg


def payload(g, n):
    # zeros, runs of 254+ non-zero bytes and anything between
    kind = g.next(3)
    p = bytearray(n)
    for k in range(n):
        if kind == 0:
            p[k] = 0 if g.next(4) == 0 else 1 + g.next(255)
        elif kind == 1:
            p[k] = 1 + g.next(255)
        else:
            p[k] = g.next(256)
    return p


def frames_of(wire, d):
    out = []
    i = 0
    while i < len(wire):
        i = d.take(wire, i, len(wire))
        if d.ready:
            out.append(bytes(d.frame[0:d.ready]))
    return out


def test_round_trip_every_length():
    g = Lcg(1)
    out = bytearray(1200)
    d = link.Deframer(1200)
    for n in list(range(1, 600)) + [253, 254, 255, 508, 509, 1000]:
        p = payload(g, n)
        m = link.frame_into(p, n, out)
        assert m > n and out[m - 1] == 0
        assert all(b != 0 for b in out[0:m - 1])   # zeros only as delimiters
        assert frames_of(out[0:m], d) == [bytes(p)]
    assert d.bad == 0


def test_frames_run_together_and_split_anywhere():
    g = Lcg(2)
    out = bytearray(400)
    wire = bytearray()
    sent = []
    for k in range(50):
        p = payload(g, g.next(300))
        sent.append(bytes(p))
        wire.extend(out[0:link.frame_into(p, len(p), out)])
    d = link.Deframer(400)
    got = []
    i = 0
    while i < len(wire):
        j = min(len(wire), i + 1 + g.next(40))     # reads of any size
        chunk = wire[i:j]
        k = 0
        while k < len(chunk):
            k = d.take(chunk, k, len(chunk))
            if d.ready:
                got.append(bytes(d.frame[0:d.ready]))
        i = j
    assert got == sent and d.bad == 0


def test_ten_thousand_damaged_frames_are_dropped_and_counted():
    g = Lcg(3)
    out = bytearray(300)
    d = link.Deframer(200)
    good = wrong = 0
    chunks = 0          # runs of bytes ended by a delimiter, on the whole line
    pending = False
    p = b""
    for k in range(10000):
        # (a frame run into this one comes out whole if a flipped bit makes
        # a delimiter of this one's first byte)
        before = p
        p = payload(g, 1 + g.next(150))
        m = link.frame_into(p, len(p), out)
        w = bytearray(out[0:m])
        how = k % 4
        if how == 0:                                # bits flipped
            for _ in range(1 + g.next(3)):
                j = g.next(m - 1)
                w[j] ^= 1 << g.next(8)
        elif how == 1:                              # cut short, then a delimiter
            w = w[0:g.next(m - 1)]
            w.append(0)
        elif how == 2:                              # bytes lost
            j = g.next(m - 1)
            w = w[0:j] + w[j + 1 + g.next(3):]
        else:                                       # run into the next frame
            w = w[0:m - 1]
        for b in w:
            if b:
                pending = True
            elif pending:
                chunks += 1
                pending = False
        i = 0
        while i < len(w):
            i = d.take(w, i, len(w))
            if d.ready:
                if bytes(d.frame[0:d.ready]) in (bytes(p), bytes(before)):
                    good += 1
                else:
                    wrong += 1
    # the frames run together (how 3) merge with the next: bad; a damaged
    # frame the CRC misses is a chance of 1 in 65536
    assert wrong <= 1
    assert d.bad + good + wrong == chunks and chunks > 7000 and d.bad > 6000
    # and a clean frame after all that goes through
    p = b"after"
    m = link.frame_into(p, 5, out)
    w = bytearray(1)                                # end whatever was pending
    w.extend(out[0:m])
    assert frames_of(w, d)[-1:] == [p]


def test_overlong_frames_are_dropped():
    d = link.Deframer(16)
    out = bytearray(64)
    p = bytes(range(1, 40))
    m = link.frame_into(p, len(p), out)
    assert frames_of(out[0:m], d) == [] and d.bad == 1
    m = link.frame_into(p, 10, out)
    assert frames_of(out[0:m], d) == [p[0:10]]
    assert link.frame_into(p, 39, bytearray(20)) == 0     # no room: nothing


INTS = [0, 1, 127, 128, 255, 256, 65535, 65536, 2 ** 30 - 1,
        -1, -32, -33, -128, -129, -32768, -32769, -(2 ** 30) + 1]


def test_msgpack_in_place():
    w = link.Writer(2000)
    w.start()
    w.array(3 + len(INTS))
    for v in INTS:
        w.int(v)
    w.bin(b"abc", 3)
    w.bin(bytes(300), 300)
    w.array(20)
    assert w.ok
    r = link.Reader()
    r.start(w.buf, w.n)
    assert r.array() == 3 + len(INTS)
    assert [r.int() for _ in INTS] == INTS
    assert r.bin() == 3 and bytes(w.buf[r.at:r.at + 3]) == b"abc"
    assert r.bin() == 300
    assert r.array() == 20 and r.ok and r.i == w.n
    small = link.Writer(4)
    small.start()
    small.bin(b"abcdef", 6)
    assert not small.ok and small.n == 0


def test_reader_refuses_what_is_not_a_message():
    r = link.Reader()
    for bad in (b"\xca\x00\x00\x00\x00", b"\xa1a", b"\xc0", b"\xce\x40\x00\x00\x00",
                b"\xd2\x80\x00\x00\x00", b"\xcd\x01", b"\xc4\x05ab", b""):
        r.start(bad, len(bad))
        r.int() if bad[:1] != b"\xc4" else r.bin()
        assert not r.ok, bad


def test_nothing_allocates():
    if not IS_MICROPYTHON:
        return
    import micropython
    out = bytearray(300)
    p = bytearray(range(1, 200))
    d = link.Deframer(300)
    w = link.Writer(300)
    r = link.Reader()
    micropython.heap_lock()
    try:
        m = link.frame_into(p, 150, out)
        d.take(out, 0, m)
        w.start()
        w.array(4)
        w.int(-70000)
        w.int(3)
        w.bin(p, 20)
        w.array(0)
        r.start(w.buf, w.n)
        r.array()
        r.int()
        r.int()
        r.bin()
        ok = True
    except MemoryError:
        ok = False
    micropython.heap_unlock()
    assert ok and d.ready == 150 and r.ok
