# A silent robot's targets taken over by the others (firmware/takeover.py),
# on the world stand-in: every robot configured with the whole mission.
# Runs under CPython and MicroPython.
from firmware.itinerary import SPRAYING
from world import World

A_GARAGE = -2500
DEAD = 10 ** 9          # a reboot this far ahead: the firmware is dead


def y(j):
    return -9000 + (j - 1) * 1000


# owner -> targets (rows 2..16 of the paper field)
PLAN = {0: [(4000, y(2)), (9000, y(5))],
        1: [(6000, y(6)), (12000, y(9)), (3000, y(12)), (8000, y(15)), (10000, y(16))],
        2: [(5000, y(3)), (7000, y(8))]}


def fleet(takeover_ms=10000, robots=(0, 1, 2), garages=None):
    # garages: robot -> the row its garage stands beside (default 2 + robot)
    w = World()
    mission = []
    owners = []
    for r in sorted(PLAN):
        mission += PLAN[r]
        owners += [r] * len(PLAN[r])
    bodies = {}
    for r in robots:
        row = (garages or {}).get(r, 2 + r)
        bodies[r] = w.add(r, r, PLAN[r], (A_GARAGE, y(row)), mission=mission, owners=owners,
                          fleet=len(PLAN), takeover_ms=takeover_ms, gone_ms=20000)
    return w, bodies


def living_home(w, dead):
    return all(b.fw.state == 7 for b in w.bodies if b not in dead)


def sprayed_once_or_more(w, bodies):
    # ground truth: every mission target sprayed by some body (a whole spray
    # run within 0.1 m of its point on the row line)
    plm = w.plm
    out = []
    for r in sorted(PLAN):
        for p in PLAN[r]:
            s, t = plm.s_of(p[0], p[1]), plm.row_t(plm.nearest_row(p[0], p[1]))
            n = 0
            for b in w.bodies:
                for x, yy, ms in b.sprays:
                    bs, bt = w.field(x, yy)
                    if ms >= 3000 and abs(bs - s) <= 100 and abs(bt - t) <= 100:
                        n += 1
            out.append(n)
    return out


def run_until_first_spray(w, b):
    k = 0
    while b.fw.counters.sprayed == 0 and k < 3000:
        w.step()
        k += 1
    assert b.fw.counters.sprayed == 1


def test_a_dead_robots_targets_are_sprayed_by_the_others():
    w, b = fleet()
    run_until_first_spray(w, b[1])
    w.reboot(b[1], after_ms=DEAD)          # robot 1 dies after its first spray
    assert w.run(1500, until=lambda w: living_home(w, [b[1]]))
    assert w.min_dist >= 600
    assert sprayed_once_or_more(w, b) == [1] * 9, sprayed_once_or_more(w, b)
    taken = b[0].fw.counters.taken_over + b[2].fw.counters.taken_over
    assert taken == 4                      # robot 1's four left, each taken once
    assert b[0].fw.counters.taken_over and b[2].fw.counters.taken_over


def test_no_takeover_without_a_majority():
    # two of three robots dead: the one left cannot tell that from being cut
    # off itself, so it takes nothing over (and keeps its own targets)
    w, b = fleet()
    run_until_first_spray(w, b[1])
    w.reboot(b[1], after_ms=DEAD)
    w.reboot(b[2], after_ms=DEAD)
    assert w.run(1500, until=lambda w: living_home(w, [b[1], b[2]]))
    assert b[0].fw.counters.taken_over == 0
    assert b[0].fw.counters.sprayed == 2


def test_a_cut_off_robot_that_comes_back_resumes_only_what_nobody_took():
    # robot 1's radio fails both ways for 40 s after its first spray: the
    # others take its four targets left over; heard again, it is told so by
    # their frames and gives away what it has not sprayed. Every target is
    # sprayed; twice only what it sprayed while cut off (the takers could
    # not see that).
    w, b = fleet()
    run_until_first_spray(w, b[1])
    b[1].mute = b[1].deaf = True
    w.run(40, until=lambda w: False)
    # sprays it made while cut off (one it is in the middle of counts: it
    # finishes it)
    cut_off = b[1].fw.counters.sprayed - 1 + (b[1].fw.state == 3)
    b[1].mute = b[1].deaf = False
    assert w.run(1500)
    assert w.min_dist >= 600
    n = sprayed_once_or_more(w, b)
    assert min(n) >= 1, n
    assert sum(n) - len(n) <= cut_off, (n, cut_off)
    c = b[1].fw.counters
    assert b[0].fw.counters.taken_over + b[2].fw.counters.taken_over == 4
    # (what it was spraying when told counts as given: it was not sprayed yet)
    assert c.given_away >= 4 - cut_off > 0 and c.sprayed == 1 + cut_off
    # the split it records is the takers': a later takeover passes the
    # same targets on
    assert bytes(b[1].fw.resp) == bytes(b[0].fw.resp) == bytes(b[2].fw.resp)


def test_takers_that_heard_different_sprays_split_alike():
    # Chaos run 159 of 2026-12-24: the takers split only the targets they
    # did not know sprayed, and one had missed a spray of the dead robot's
    # (a short radio range), so they cut its rows differently and a target
    # fell to nobody. Here robot 1 (garage by row 17) sprays its row 16
    # first while robot 2 hears nothing, and dies: robot 0 knows that
    # target sprayed, robot 2 does not. Split before: robot 0 took rows 6
    # and 9 and left 12 and 15 to robot 2; robot 2 took 15 and 16 and left
    # 6, 9 and 12 to robot 0 -- row 12 to nobody. Now both split all five
    # rows alike: row 12 has one sprayer.
    w, b = fleet(garages={1: 17})
    b[2].deaf = True                       # (alone, it is no majority: it takes nothing)
    run_until_first_spray(w, b[1])
    while b[1].fw.state == SPRAYING:
        w.step()
    b[2].deaf = False
    for _ in range(5):                     # robot 0 hears it done (robot 2 too)
        w.step()
    assert b[1].fw.counters.sprayed == 1
    w.reboot(b[1], after_ms=DEAD)
    assert w.run(1500, until=lambda w: living_home(w, [b[1]]))
    assert w.min_dist >= 600
    assert min(sprayed_once_or_more(w, b)) == 1, sprayed_once_or_more(w, b)
    assert bytes(b[0].fw.resp) == bytes(b[2].fw.resp)
    # what robot 2 did not see sprayed it may spray again (the safe failure)
    assert b[0].fw.counters.taken_over + b[2].fw.counters.taken_over in (4, 5)


def test_a_robot_not_taken_over_keeps_its_targets():
    # cut off for less than the takeover time: nobody took anything, nobody
    # tells it so, it sprays all of its own
    w, b = fleet()
    run_until_first_spray(w, b[1])
    b[1].mute = b[1].deaf = True
    w.run(8, until=lambda w: False)
    b[1].mute = b[1].deaf = False
    assert w.run(1500)
    assert sprayed_once_or_more(w, b) == [1] * 9
    assert b[1].fw.counters.given_away == 0 and b[1].fw.counters.sprayed == len(PLAN[1])
    assert b[0].fw.counters.taken_over + b[2].fw.counters.taken_over == 0


def test_takeover_off():
    w, b = fleet(takeover_ms=0)
    run_until_first_spray(w, b[1])
    w.reboot(b[1], after_ms=DEAD)
    assert w.run(1500, until=lambda w: living_home(w, [b[1]]))
    assert b[0].fw.counters.taken_over == b[2].fw.counters.taken_over == 0


def test_watching_the_fleet_allocates_nothing():
    # with takeover on, every tick follows the peers' sprays and checks for
    # silent robots: allocation-free (the takeover itself is a re-plan)
    import alloc_check
    w, b = fleet()
    fw, rec = alloc_check.record_world(w, b[0], 700)
    if not alloc_check.IS_MICROPYTHON:
        return
    fw, allocated, frames, locked_ok, same = alloc_check.measure_replay(
        fw.cfg, rec, 300, 380, 20)
    assert same, "replayed commands differ from the recorded ones"
    assert fw.counters.frames_rx > 1000 and fw.counters.replans == 0
    assert sum(1 for m in range(len(fw.mrow)) if fw.seen[m >> 3] & (1 << (m & 7))) >= 3
    assert allocated == 0, "tick allocated %d bytes" % allocated
    assert frames == 0, "tick allocated %d bytes of frames" % frames
    assert locked_ok, "MemoryError under heap_lock"


def test_a_fleet_wide_receive_outage_leaves_no_target():
    # every robot deaf for 40 s (chaos seed 20 of 2026-12-18: a receive
    # outage and a router restart): each is alone, nobody is a majority,
    # nobody takes over, and nobody gives its targets up
    w, b = fleet()
    run_until_first_spray(w, b[1])
    for r in b:
        b[r].deaf = True
    w.run(40, until=lambda w: False)
    for r in b:
        b[r].deaf = False
    assert w.run(1500)
    assert sprayed_once_or_more(w, b) == [1] * 9
    assert sum(b[r].fw.counters.taken_over for r in b) == 0
    assert sum(b[r].fw.counters.given_away for r in b) == 0


def test_a_returning_robot_gives_only_the_blocks_of_those_that_took_it():
    # Chaos 2026-12-25 (home lane, 200 runs), run 162: a robot cut off for
    # about its takeover time was taken over by one robot only (the others
    # heard it again just before their time came); told so, it gave all
    # its targets away, split among all three, and the blocks of the two
    # that had taken nothing were sprayed by nobody. Here robot 1 is cut
    # off after its first spray, then heard by robot 0 again but not yet
    # by robot 2: robot 2 takes it over, robot 0 does not.
    w, b = fleet()
    run_until_first_spray(w, b[1])
    b[1].mute = b[1].deaf = True
    w.run(6, until=lambda w: False)
    b[1].mute = False
    b[1].unheard_by = (b[2],)
    w.run(6, until=lambda w: False)
    assert b[2].fw.taken[0] & 2 and not b[0].fw.taken[0] & 2
    b[1].deaf = False
    b[1].unheard_by = ()
    assert w.run(1500)
    assert w.min_dist >= 600
    n = sprayed_once_or_more(w, b)
    assert min(n) >= 1, n
    assert b[0].fw.counters.taken_over == 0 and b[2].fw.counters.taken_over > 0
    given = b[1].fw.counters.given_away
    assert 0 < given == b[2].fw.counters.taken_over, (given, b[2].fw.counters.taken_over)
