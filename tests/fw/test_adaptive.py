# Method adaptive against the paper's rules (method itinerary) in the
# situation of Figure 2A (type 1a: a robot about to enter a row that another
# works towards it), built so that the answer is known from the geometry.
#
# Robot `high` (priority 0) works rows 3, 5 and 19 of the paper field from
# a garage on the A side level with row 8 — row 3 is the nearer end of its
# rows, so it works them upwards (plan.garage_path, as the paper's Eq. 42-45);
# after row 3 it is at the B end and row 5 is next. Robot `low` works row 5
# from the A side, towards high. Deferring row 5 (the only place for it is
# behind row 19, Eq. 34) makes high drive 3 -> 19 -> 5 -> home: 14 m more
# along the lanes (2 m -> 16 m to row 19's B end, the same 14 m back down
# to row 5, and home from row 5's B end round the field's near end instead
# of from row 19's round its far end: 13 m either way), 14 m = 28 s at
# 0.5 m/s, with the same corners. So waiting for low to come out of row 5
# is cheaper when low is less than about 28 s from high's end of it, and
# deferring is cheaper when it is further. The paper defers in both.
# Runs under CPython and MicroPython.
import alloc_check
from firmware.avoid import C1A
from firmware.plan import route_ms
from world import World

A_GARAGE = -2500
WAITS = 20000       # low's start (ms) in the case where waiting is cheaper


def y(j):
    return -9000 + (j - 1) * 1000


def case(adaptive, low_start_ms, rows=(3, 5, 19), home_row=8):
    w = World()
    high = w.add(0, 0, [(5000 + 900 * i, y(r)) for i, r in enumerate(rows)],
                 (A_GARAGE, y(home_row)), adaptive=adaptive, turn_ms=1000)
    low = w.add(1, 1, [(8000, y(5))], (A_GARAGE, y(5)), start_ms=low_start_ms)
    return w, high, low


def finish(w):
    assert w.run(600), "not every robot got home"
    assert w.min_dist >= 600, "robots came %d mm close" % w.min_dist
    assert w.opposite_in_row == 0
    for b in w.bodies:
        assert b.fw.counters.sprayed == len(b.fw.cfg.targets)
    return w.now


def rows(b):
    return [p.row for p in b.fw.paths]


def test_adaptive_waits_where_waiting_is_cheaper():
    # low starts 20 s late: when high comes out of row 3, low has sprayed
    # and drives the last metres of row 5 towards high
    w, high, _ = case(False, WAITS)
    t_paper = finish(w)
    assert high.fw.counters.defer_1a == 1 and rows(high) == [3, 19, 5]
    w, high, _ = case(True, WAITS)
    t = finish(w)
    c = high.fw.counters
    assert c.defer_1a == 0 and c.wait_1 == 1 and c.replans == 0
    assert rows(high) == [3, 5, 19]
    # what it weighed the wait against: the deferral's 28 s (above)
    assert abs(high.fw.alt_gain - 28000) <= 20, high.fw.alt_gain
    assert t < t_paper - 5000


def test_adaptive_defers_where_deferring_is_cheaper():
    # low starts 40 s late: when high comes out of row 3, low has only just
    # entered row 5 at its far end (more than 28 s from high's)
    w, high, _ = case(False, 40000)
    t_paper = finish(w)
    w, high, _ = case(True, 40000)
    t = finish(w)
    c = high.fw.counters
    assert c.defer_1a == 1 and c.wait_1 == 0
    assert rows(high) == [3, 19, 5]
    assert t == t_paper


def test_adaptive_puts_a_deferred_row_where_it_costs_least():
    # with row 6 after row 5, row 5 fits in behind row 6 for 2 m more
    # (3 -> 6 -> 5 -> 19), where Eq. 34 puts it last for 6 m more
    w, high, _ = case(False, 40000, rows=(3, 5, 6, 19))
    t_paper = finish(w)
    assert rows(high) == [3, 6, 19, 5]
    w, high, _ = case(True, 40000, rows=(3, 5, 6, 19))
    t = finish(w)
    assert high.fw.counters.defer_1a == 1
    assert rows(high) == [3, 6, 5, 19]
    assert t < t_paper - 5000


def wait_window():
    """The ticks (first, end) of high's wait in the waiting case."""
    w, high, _ = case(True, WAITS)
    k = 0
    while high.fw.counters.wait_1 == 0 and k < 1500:
        w.step()
        k += 1
    start = k
    while high.fw.stop_code == C1A and k < 1500:
        w.step()
        k += 1
    return start, k


def wait_recording():
    """high's inputs in the waiting case up to just after its wait, and the
    measuring window inside the wait: (recording, warm, n, locked). The
    decision is costed on the wait's first tick (a re-plan may allocate)."""
    start, end = wait_window()
    assert end - start > 40, "the wait lasted %d ticks" % (end - start)
    w, high, _ = case(True, WAITS)
    _, rec = alloc_check.record_world(w, high, end + 5)
    return rec, start + 3, end - start - 13, 5


def test_adaptive_wait_allocates_nothing():
    rec, warm, n, locked = wait_recording()
    if not alloc_check.IS_MICROPYTHON:
        return
    cfg = case(True, WAITS)[1].fw.cfg
    fw, allocated, frames, locked_ok, same = alloc_check.measure_replay(cfg, rec, warm, n, locked)
    assert same, "replayed commands differ from the recorded ones"
    assert fw.counters.wait_1 == 1 and fw.counters.replans == 0
    assert allocated == 0, "waiting allocated %d bytes" % allocated
    assert frames == 0, "waiting allocated %d bytes of frames" % frames
    assert locked_ok, "MemoryError under heap_lock"


def test_route_ms_counts_legs_and_corners():
    # 3 m straight, a quarter turn, 4 m, a half turn, 4 m back; 0.5 m/s
    wps = [(3000, 0, 0, 0), (3000, 4000, 0, 0), (3000, 0, 0, 0)]
    assert route_ms(wps, 0, 0, 500, 1000) == 6000 + 1000 + 8000 + 2000 + 8000
    assert route_ms(wps[:1], 0, 0, 500, 1000) == 6000
    assert route_ms([], 0, 0, 500, 1000) == 0
