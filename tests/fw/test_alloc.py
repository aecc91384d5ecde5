# The tick allocates nothing in steady state: 200+ ticks with 3 peers (the
# windows in alloc_check.WINDOWS: the paper one holds a claim and echoes), counted
# with gc.mem_alloc() and micropython.mem_total() (which also catches
# heap-allocated bytecode frames), then 20 more under heap_lock(). On the
# paper field a spray completes inside the measured ticks, so the NVS
# record's update and write are measured too.
# Under CPython only the record/replay path is checked (same commands).
import alloc_check
from alloc_check import IS_MICROPYTHON, measure, paper_case, km_case, record, ReplayHal, replay
from firmware.robot import Firmware


def _check(name, writes):
    fw, allocated, frames, locked_ok, same = measure(getattr(alloc_check, name)(),
                                                     *alloc_check.WINDOWS[name])
    assert same, "replayed commands differ from the recorded ones"
    assert fw.peers.n == 3
    assert fw.counters.replans == 0
    assert fw.counters.nvs_writes == writes
    assert fw.counters.frames_rx > 500
    assert allocated == 0, "tick allocated %d bytes" % allocated
    assert frames == 0, "tick allocated %d bytes of frames (mem_total)" % frames
    assert locked_ok, "MemoryError under heap_lock"


def test_tick_allocates_nothing_paper_field():
    if IS_MICROPYTHON:
        _check("paper_case", 2)


def test_tick_allocates_nothing_km_rows():
    if IS_MICROPYTHON:
        _check("km_case", 0)


def test_replay_reproduces_the_run():
    warm, n, locked = alloc_check.WINDOWS["paper_case"]
    ticks = warm + n + locked
    recorded, rec = record(paper_case(), ticks)
    hal = ReplayHal(rec)
    fw = Firmware(recorded.cfg, hal)
    replay(fw, hal, 0, ticks)
    m = hal.motors
    assert [(m.lvx[k], m.lvy[k], m.lspray[k]) for k in range(ticks)] == rec.cmd
    assert fw.peers.n == 3
    assert fw.x == recorded.x and fw.y == recorded.y
    # the second spray ends inside the measured window (its NVS write too)
    last = [k for k in range(ticks) if m.lspray[k]][-1]
    assert warm < last < warm + n
    assert hal.nvs.writes == 2 and fw.counters.nvs_writes == 2
    # and the subject's claim for its second row was granted there
    assert fw.counters.claims == 2
