# The board's main loop over the serial link (firmware/boards/hil.py), fed
# a recorded robot's ticks as TICK frames through a stand-in port: the same
# motor commands as the recording, CMD answers that decode, bad input
# counted, and no allocation per tick on MicroPython (the link's reading
# and writing included). Runs under CPython and MicroPython.
import gc

import alloc_check
from alloc_check import IS_MICROPYTHON, paper_case, record
from firmware.boards import link, memory
from firmware.boards.hil import Board
from firmware.robot import Counters


class Port:
    # the line: one prepared frame per readinto (in pieces of the buffer's
    # size), what the board writes kept in one buffer made once
    def __init__(self, frames):
        self.frames = frames
        self.k = 0
        self.i = 0
        self.written = bytearray(4096)
        self.wn = 0
        self.writes = 0

    def readinto(self, buf):
        if self.k >= len(self.frames):
            return 0
        n = self._piece(buf, self.frames[self.k])
        self.i += n
        if self.i >= len(self.frames[self.k]):
            self.k += 1
            self.i = 0
        return n

    def _piece(self, buf, f):
        return memory.copy_into(buf, f, self.i, len(f))

    def write(self, buf):
        self.wn = memory.copy_into(self.written, buf, 0, len(buf))
        self.writes += 1


def tick_frames(rec, ticks, config_frame):
    # TICK messages of the recording, framed, as the gateway sends them
    w = link.Writer(4096)
    out = bytearray(5000)
    frames = [config_frame]
    nmea = bytes(rec.nmea)
    fr = bytes(rec.frames)
    for k in range(ticks):
        lo, hi = rec.ftick[k], rec.ftick[k + 1]
        w.start()
        w.array(4 + hi - lo)
        w.int(link.TICK)
        w.int(k)
        w.int(k * alloc_check.TICK)
        a, b = rec.noff[k], rec.noff[k + 1]
        w.bin(nmea[a:b], b - a)
        for j in range(lo, hi):
            a, b = rec.foff[j], rec.foff[j + 1]
            w.bin(fr[a:b], b - a)
        frames.append(bytes(out[0:link.frame_into(w.buf, w.n, out)]))
    return frames


def config_msg(cfg_dict):
    # CONFIG in msgpack, written by hand (MicroPython has no msgpack)
    w = link.Writer(4096)
    w.start()
    w.array(2)
    w.int(link.CONFIG)
    _put(w, cfg_dict)
    out = bytearray(5000)
    return bytes(out[0:link.frame_into(w.buf, w.n, out)])


def _put(w, v):
    if isinstance(v, dict):
        w.buf[w.n] = 0xde                   # map16
        w.buf[w.n + 1] = len(v) >> 8
        w.buf[w.n + 2] = len(v) & 0xff
        w.n += 3
        for k in v:
            _put(w, k)
            _put(w, v[k])
    elif isinstance(v, (list, tuple)):
        w.array(len(v))
        for x in v:
            _put(w, x)
    elif isinstance(v, str):
        b = v.encode()
        w.buf[w.n] = 0xa0 | len(b)
        w.n += 1
        for x in b:
            w.buf[w.n] = x
            w.n += 1
    elif isinstance(v, float):
        import struct
        w.buf[w.n] = 0xcb
        b = struct.pack(">d", v)
        for j in range(8):
            w.buf[w.n + 1 + j] = b[j]
        w.n += 9
    else:
        w.int(v)


def config_dict():
    # the subject of the allocation checks, as the sim would hand it out
    targets, garage = alloc_check.subject(paper_case())
    return {"robot": 0, "priority": 0, "method": "itinerary",
            "a1": [0, -9000], "b1": [16000, -9000], "spacing": 1000, "rows": 19,
            "headland": 2000, "origin": [34.2, 117.2],
            "targets": [list(p) for p in targets], "garage": list(garage),
            "speed": 500, "radius": 300, "safe_distance": 1000, "spray_ms": 3000,
            "tick_ms": alloc_check.TICK, "peer_timeout_ms": 1000}


def run_board(ticks):
    recorded, rec = record(paper_case(), ticks)
    port = Port(tick_frames(rec, ticks, config_msg(config_dict())))
    board = Board(port, 0)
    return board, port, rec


def cmd_of(port):
    d = link.Deframer(4096)
    d.take(port.written, 0, port.wn)
    r = link.Reader()
    r.start(d.frame, d.ready)
    c = r.array()
    vals = [r.int() for _ in range(7)]
    nc = r.array()
    counters = [r.int() for _ in range(nc)]
    frames = [r.bin() for _ in range(c - 8)]
    return vals, counters, frames, r.ok


def test_the_board_ticks_as_recorded():
    ticks = 300
    board, port, rec = run_board(ticks)
    while port.k < 1:
        board.poll()                            # CONFIG (longer than a read)
    assert board.fw is not None and board.bad == 0
    for k in range(ticks):
        while port.k <= k + 1 and port.k < len(port.frames):
            board.poll()
        vals, counters, frames, ok = cmd_of(port)
        assert ok and vals[0] == link.CMD and vals[1] == k
        assert (vals[2], vals[3], vals[4]) == rec.cmd[k], k
        assert len(counters) == len(Counters.NAMES) and len(frames) == 1
    assert board.ticks == ticks and board.bad == 0 and port.writes == ticks


def test_bad_messages_are_counted():
    board, port, rec = run_board(5)
    out = bytearray(64)
    w = link.Writer(64)
    for msg in ((link.TICK, 1), (9, 1, 2), (link.CMD,)):
        w.start()
        w.array(len(msg))
        for v in msg:
            w.int(v)
        port.frames.insert(0, bytes(out[0:link.frame_into(w.buf, w.n, out)]))
    port.frames.insert(0, b"\x05junk\x00")
    for _ in range(40):
        board.poll()
    assert board.d.bad == 1 and board.bad == 3      # (the TICK before the config)
    assert board.ticks == 5


def test_the_link_and_tick_allocate_nothing():
    if not IS_MICROPYTHON:
        return
    import micropython
    warm, n, locked = alloc_check.WINDOWS["paper_case"]
    board, port, rec = run_board(warm + n + locked)
    while port.k < 1:
        board.poll()
    for _ in range(warm):
        board.poll()
    gc.collect()
    gc.disable()
    a0 = gc.mem_alloc()
    t0 = micropython.mem_total()
    for _ in range(n):
        board.poll()
    a1 = gc.mem_alloc()
    t1 = micropython.mem_total()
    ok = True
    micropython.heap_lock()
    try:
        for _ in range(locked):
            board.poll()
    except MemoryError:
        ok = False
    micropython.heap_unlock()
    gc.enable()
    assert board.ticks == warm + n + locked and board.bad == 0
    assert a1 - a0 == 0, "allocated %d bytes" % (a1 - a0)
    assert t1 - t0 == 0, "allocated %d bytes of frames" % (t1 - t0)
    assert ok, "MemoryError under heap_lock"
