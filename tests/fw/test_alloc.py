# The tick allocates nothing in steady state: 200 ticks with 3 peers, counted
# with gc.mem_alloc() and micropython.mem_total() (which also catches
# heap-allocated bytecode frames), then 20 more under heap_lock(). On the
# paper field a spray completes inside the measured ticks, so the NVS
# record's update and write are measured too.
# Under CPython only the record/replay path is checked (same commands).
import alloc_check
from alloc_check import IS_MICROPYTHON, measure, paper_case, km_case, record, ReplayHal, replay
from firmware.robot import Firmware


def _check(case, writes):
    fw, allocated, frames, locked_ok, same = measure(case)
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
        _check(paper_case(), 1)


def test_tick_allocates_nothing_km_rows():
    if IS_MICROPYTHON:
        _check(km_case(), 0)


def test_replay_reproduces_the_run():
    recorded, rec = record(paper_case(), 300)
    hal = ReplayHal(rec)
    fw = Firmware(recorded.cfg, hal)
    replay(fw, hal, 0, 300)
    m = hal.motors
    assert [(m.vx[k], m.vy[k], m.spray[k]) for k in range(300)] == rec.cmd
    assert fw.peers.n == 3
    assert fw.x == recorded.x and fw.y == recorded.y
    # the spray completed at tick 256 is on record, inside the measured window
    assert [k for k in range(300) if m.spray[k]][-1] == 256
    assert hal.nvs.writes == 1 and fw.counters.nvs_writes == 1
