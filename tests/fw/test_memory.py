# The in-memory devices (firmware/boards/memory.py) every host drives the
# firmware through: the robot processes, the in-process transport, these
# tests' world and the bench's replays. Runs under CPython and MicroPython.
from firmware.boards import memory


def test_gnss_bytes_are_read_once_and_cut_to_the_buffer():
    g = memory.Gnss()
    buf = bytearray(8)
    assert g.read_into(buf) == 0
    g.feed(b"$GPGGA,1")
    assert g.read_into(buf) == 8 and bytes(buf) == b"$GPGGA,1"
    assert g.read_into(buf) == 0                   # read once
    g.feed(b"0123456789AB")                         # longer than the UART buffer
    assert g.read_into(buf) == 8 and bytes(buf) == b"01234567"
    g.feed(b"xxabcxx", 2, 5)                        # a stretch of a recording
    assert g.read_into(buf) == 3 and bytes(buf[0:3]) == b"abc"


def test_radio_queues_drops_and_rejects():
    r = memory.Radio()
    buf = bytearray(4)
    r.deliver([b"ab", b"", b"toolong", b"cd"])
    assert r.recv_into(buf) == 2 and bytes(buf[0:2]) == b"ab"
    assert r.recv_into(buf) == 2 and bytes(buf[0:2]) == b"cd"
    assert r.recv_into(buf) == 0
    assert r.dropped == 2                           # the empty and the oversize one
    r.deliver([bytes([k & 255]) for k in range(memory.Radio.QUEUE + 3)])
    assert r.dropped == 5 and len(r.inbox) == memory.Radio.QUEUE
    assert r.recv_into(buf) == 1 and buf[0] == 3    # the oldest went first


def test_radio_replays_a_recording_before_its_queue():
    r = memory.Radio()
    blob = b"aabbbc"
    off = (0, 2, 5, 6)
    r.deliver([b"q"])
    r.source(blob, off, off[1:])
    r.due(1, 3)                                     # frames 1 and 2 of it
    buf = bytearray(8)
    assert r.recv_into(buf) == 3 and bytes(buf[0:3]) == b"bbb"
    assert r.recv_into(buf) == 1 and buf[0] == ord("c")
    assert r.recv_into(buf) == 1 and buf[0] == ord("q")
    assert r.recv_into(buf) == 0


def test_radio_keeps_or_counts_what_is_sent():
    r = memory.Radio()
    buf = bytearray(b"hello")
    r.send(buf, 3)
    buf[0] = ord("j")                               # the firmware reuses its buffer
    r.send(buf, 5)
    assert r.take() == [b"hel", b"jello"] and r.take() == [] and r.sent == 2
    q = memory.Radio(keep=False)
    q.send(buf, 5)
    assert q.sent == 1 and q.take() == []


def test_motors_log_by_tick():
    m = memory.Motors(log=3)
    for k in range(3):
        m.k = k
        m.command(k, -k, k & 1)
    assert (m.vx, m.vy, m.spray) == (2, -2, 0)
    assert m.lvx == [0, 1, 2] and m.lvy == [0, -1, -2] and m.lspray == [0, 1, 0]


def test_nvs_keeps_the_last_record():
    n = memory.Nvs(size=4)
    buf = bytearray(8)
    assert n.read_into(buf) == 0                    # a new board
    n.write(bytearray(b"abc"), 3)
    n.write(bytearray(b"defgh"), 5)                 # bigger than the page: it grows
    assert n.data == b"defgh" and n.writes == 2
    assert n.read_into(buf) == 5 and bytes(buf[0:5]) == b"defgh"
    n.data = b"xy"                                  # a test tampers with the flash
    assert n.read_into(buf) == 2 and bytes(buf[0:2]) == b"xy"


def test_hal_devices():
    h = memory.Hal()
    assert h.nvs.writes == 0
    assert not hasattr(memory.Hal(False), "nvs")    # a board without a store
    keep = memory.Nvs()
    assert memory.Hal(keep).nvs is keep
