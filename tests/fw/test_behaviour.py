# Behaviour of the firmware in the situations of the paper's Figure 2 (A-F)
# and Figure 14, plus lost frames, lost GNSS fix and bad radio input.
# Every case runs real firmware instances against the kinematic stand-in in
# world.py (NMEA in, itinerary frames between robots, discs that turn in
# place at 90 deg/s and drive at 0.5 m/s). Runs under CPython and MicroPython.
#
# Figure 2 as this project reads the paper's Section 2.2:
#   A  type 1a: a robot about to enter a row that another works the other way
#      gives it up, even with the higher priority
#   B  type 1b: two robots head for one row from opposite ends; the lower
#      priority gives it up
#   C  type 2: same row, same direction; the rear waits while the front sprays
#   D  type 3: same lane, same direction; the rear waits while the front turns
#      into its row
#   E  type 4: same lane, opposite directions; the lower priority detours
#   F  type 4 with the priorities the other way round: the other robot detours
from world import World

RADIUS = 300


def y(j):
    # world y of row j on the paper field (A1 = (0, -9 m), D = 1 m)
    return -9000 + (j - 1) * 1000


A_GARAGE = -2500      # x of garages on the A side (west of the rows)
B_GARAGE = 18500      # ... on the B side (east)


def run(w, max_s=400):
    assert w.run(max_s), "not every robot got home"
    assert w.min_dist >= 2 * RADIUS, "robots came %d mm close" % w.min_dist
    assert w.opposite_in_row == 0
    for b in w.bodies:
        assert b.fw.counters.sprayed == len(b.fw.cfg.targets)
        assert b.fw.counters.head_on == 0
    return w


def c(b):
    return b.fw.counters


def rows(b):
    return [p.row for p in b.fw.paths]


def test_fig2a_type_1a_defer_regardless_of_priority():
    w = World()
    low = w.add(1, 1, [(8000, y(5))], (A_GARAGE, y(5)))
    # the higher-priority robot comes later, from the B side, for rows 5 and 8
    # (once `low` works in row 5: before, it only heads for it, type 1b)
    high = w.add(0, 0, [(4000, y(5)), (6000, y(8))], (B_GARAGE, y(6)), start_ms=10000)
    run(w)
    assert c(high).defer_1a == 1 and c(high).replans == 1
    assert rows(high) == [8, 5]
    assert c(low).defer_1a == 0 and c(low).defer_1b == 0


def test_fig2b_type_1b_lower_priority_defers():
    w = World()
    low = w.add(1, 1, [(8000, y(5)), (5000, y(8))], (A_GARAGE, y(5)))
    high = w.add(0, 0, [(4000, y(5))], (B_GARAGE, y(5)))
    run(w)
    assert c(low).defer_1b == 1
    assert rows(low) == [8, 5]
    assert c(high).defer_1a == 0 and c(high).defer_1b == 0


def test_fig2c_type_2_rear_waits_while_front_sprays():
    w = World()
    front = w.add(0, 0, [(6000, y(5))], (A_GARAGE, y(5)))
    rear = w.add(1, 1, [(10000, y(5))], (A_GARAGE, y(4)))
    run(w)
    assert c(rear).stop_2 >= 1
    assert c(front).stop_2 == 0
    # it waited close behind, not far away
    assert w.min_dist < 1100


def test_fig2d_type_3_rear_waits_while_front_turns_into_row():
    w = World()
    front = w.add(0, 0, [(4000, y(8))], (A_GARAGE, y(3)))
    rear = w.add(1, 1, [(10000, y(12))], (A_GARAGE, y(2) + 300))
    run(w)
    assert c(rear).stop_3 >= 1
    assert c(front).stop_3 == 0


# Figure 2E/F and Figure 14: opposite robots in one lane. Lane claims keep
# them from meeting (test_lane_claims_keep_opposite_robots_apart); the
# paper's type-4 detour underneath is tested with the claims switched off,
# as where robots meet in a lane after lost frames.
def test_fig2e_type_4_lower_priority_detours():
    w = World()
    up = w.add(0, 0, [(4000, y(12))], (A_GARAGE, y(2)), lane_claims=False)
    down = w.add(1, 1, [(10000, y(2))], (A_GARAGE, y(12)), lane_claims=False)
    run(w)
    assert c(down).detour_4 == 1
    assert c(up).detour_4 == 0
    # the detour went into the headland, beyond the lane (x < -0.5 m)
    assert min(p[0] for p in down.path[100:250]) < -1000


def test_fig2f_type_4_priorities_reversed():
    w = World()
    up = w.add(1, 1, [(4000, y(12))], (A_GARAGE, y(2)), lane_claims=False)
    down = w.add(0, 0, [(10000, y(2))], (A_GARAGE, y(12)), lane_claims=False)
    run(w)
    assert c(up).detour_4 == 1
    assert c(down).detour_4 == 0


def test_fig14_three_robots_two_detours():
    w = World()
    r0 = w.add(0, 0, [(4000, y(14))], (A_GARAGE, y(2)), lane_claims=False)
    r1 = w.add(1, 1, [(10000, y(2))], (A_GARAGE, y(12)), lane_claims=False)
    r2 = w.add(2, 2, [(12000, y(3))], (A_GARAGE, y(14)), lane_claims=False)
    run(w)
    assert c(r0).detour_4 == 0
    assert c(r1).detour_4 >= 1
    assert c(r2).detour_4 >= 1


def test_silent_robot_keeps_its_row_blocked():
    w = World()
    # (a cut-off shorter than gone_ms: inside the envelope)
    quiet = w.add(0, 0, [(8000, y(5))], (A_GARAGE, y(5)), gone_ms=300000)
    other = w.add(1, 1, [(4000, y(5))], (B_GARAGE, y(5)), start_ms=2000, gone_ms=300000)
    # `quiet` goes silent once it is working in row 5 (it still hears;
    # `other` heard it heading for the row)
    assert w.run(60, until=lambda w: quiet.fw.path_type == 0 and quiet.fw.row == 5)
    quiet.mute = True
    w.run(20, until=lambda w: False)
    assert c(other).wait_1 >= 1
    assert all(j != 5 for log in w.in_row_log for r, j in log if r == 1)
    # Unheard, it claims no way home (rule 5: nobody echoes its claim): it
    # waits in its row's siding, beyond the gate
    w.run(130, until=lambda w: False)
    assert quiet.fw.state != 7 and quiet.fw.path_type == 0 and quiet.fw.row == 5
    assert quiet.fw.s > 15000 and c(quiet).claim_wait >= 1
    # once it is heard again, it goes home and the row is free
    quiet.mute = False
    run(w)
    assert quiet.fw.state == 7
    assert c(other).sprayed == 1


def test_a_dead_robot_in_a_row_is_worked_round():
    # A robot dies in the middle of row 5 (its body stays). Once silent for
    # gone_ms the other takes it for dead: it sprays its targets in row 5 up
    # to the body from one end, turns back, and the rest from the other end.
    w = World()
    dead = w.add(0, 0, [(12000, y(5))], (A_GARAGE, y(5)))
    other = w.add(1, 1, [(3000, y(5)), (14000, y(5))], (B_GARAGE, y(5)), start_ms=2000)
    assert w.run(60, until=lambda w: dead.fw.path_type == 0 and dead.fw.s > 8000)
    w.reboot(dead, after_ms=10 ** 9)               # never starts again
    assert w.run(400, until=lambda w: other.fw.state == 7)
    assert c(other).sprayed == 2
    # it was in row 5 twice (once from each end), and no robot touched another
    inside = [any(r == 1 and j == 5 for r, j in log) for log in w.in_row_log]
    visits = sum(1 for k in range(1, len(inside)) if inside[k] and not inside[k - 1])
    assert visits == 2 and other.fw.counters.replans >= 1
    assert w.min_dist >= 2 * RADIUS


def test_a_target_beside_a_dead_body_is_given_up_until_it_is_heard():
    # A robot dies in row 5 with another's target 0.4 m on: there is no
    # room to spray it from either end (chaos run 74 of 2026-12-17: turned
    # back from each end in turn for 20 minutes). It is given up, the rest
    # sprayed, and home; when the dead robot is heard again (it was only
    # cut off), its body may have moved: out again for the target.
    w = World()
    dead = w.add(0, 0, [(12000, y(5))], (A_GARAGE, y(5)))
    other = w.add(1, 1, [(3000, y(5)), (8450, y(5))], (B_GARAGE, y(5)), start_ms=2000)
    assert w.run(60, until=lambda w: dead.fw.path_type == 0 and dead.fw.s >= 8000)
    w.reboot(dead, after_ms=10 ** 9)
    assert 8000 <= dead.x <= 8060
    assert w.run(400, until=lambda w: other.fw.state == 7)
    assert c(other).sprayed == 1 and c(other).given_up == 1
    w.run(30, until=lambda w: False)
    assert other.fw.state == 7                      # stays home while it lies there
    dead.start_ms = w.now                           # heard again
    run(w)
    assert c(other).sprayed == 2 and c(dead).sprayed == 1


def test_a_rebooted_robot_still_knows_a_dead_body():
    # A robot dies in row 5; the other reboots 5 s later, before it takes
    # the first for dead (its peer table starts empty, and the dead robot
    # sends nothing). Its NVS record kept where the silent robot was last
    # heard: after the reboot it is in the table, silent, taken for dead
    # gone_ms later, and worked round as before (a restart after a kill in
    # a Zenoh run brushed the body at 0.5999 m without this).
    w = World()
    dead = w.add(0, 0, [(12000, y(5))], (A_GARAGE, y(5)))
    other = w.add(1, 1, [(14000, y(5)), (3000, y(5))], (B_GARAGE, y(4)), start_ms=2000)
    assert w.run(60, until=lambda w: dead.fw.path_type == 0 and dead.fw.s > 8000)
    w.reboot(dead, after_ms=10 ** 9)
    w.run(5, until=lambda w: False)
    rec = other.hal.nvs.data
    assert rec[0] == 2 and 0 in [rec[5 + 1 + 17 * k] for k in range(4)]
    w.reboot(other, after_ms=2000)
    w.run(5, until=lambda w: w.now >= other.start_ms + 200)
    p = other.fw.peers
    i = p.find(0)
    assert i >= 0 and not p.gone(i, w.now)
    assert abs(p.s[i] - dead.fw.plm.s_of(int(dead.x), int(dead.y))) < 60
    assert w.run(400, until=lambda w: other.fw.state == 7)
    assert c(other).sprayed == 2
    assert w.min_dist >= 2 * RADIUS


def test_a_dead_body_that_coasted_is_passed_clear():
    # A robot dies on the lane; its motors drive on for the watchdog's
    # 300 ms, past where its last frame put it. The robot behind it detours
    # round all of where the body may stand (chaos run 94 of 2026-12-17:
    # stepping back into the lane 0.5 m past the true body).
    w = World()
    dead = w.add(0, 0, [(4000, y(12))], (A_GARAGE, y(2)))
    other = w.add(1, 1, [(6000, y(14))], (A_GARAGE, y(1)), start_ms=3000)
    assert w.run(100, until=lambda w: dead.fw.path_type == 1 and dead.fw.t > 6000
                 and dead.fw.s < 0)
    w.reboot(dead, after_ms=10 ** 9, coast_ms=300)
    assert w.run(400, until=lambda w: other.fw.state == 7)
    assert dead.y - dead.boots[-1][2] > 100         # it coasted on
    assert c(other).sprayed == 1 and c(other).detour_4 >= 1
    assert w.min_dist >= 2 * RADIUS + 100


def test_no_rtk_fix_stops_the_robot():
    w = World()
    b = w.add(0, 0, [(8000, y(5))], (A_GARAGE, y(5)))
    w.run(20, until=lambda w: w.now >= 20000)
    b.quality = 1                                  # plain GPS: not good enough
    w.run(5, until=lambda w: False)
    assert b.fw.state == 8                         # NO_FIX
    p = b.path[-1]
    assert all(q == p for q in b.path[-45:])
    b.quality = 5                                  # RTK float is enough
    w.run(10, until=lambda w: False)
    assert b.fw.state != 8
    b.gnss_on = False                              # no sentences at all
    w.run(2, until=lambda w: False)
    assert b.fw.state == 8
    b.gnss_on = True
    run(w)
    assert c(b).no_fix == 2


def test_slow_fixes_do_not_drive_past_the_goal():
    # fixes 0.3 s apart: between them the robot counts the way it was
    # commanded and brakes on its waypoints, instead of driving on blind
    # (up to two steps) past them - into the lane a neighbour uses
    def furthest(every):
        w = World()
        b = w.add(0, 0, [(8000, y(5))], (A_GARAGE, y(5)))
        b.fix_every = every
        run(w)
        return min(p[0] for p in b.path), max(p[0] for p in b.path), b.sprays

    lo1, hi1, s1 = furthest(1)
    lo3, hi3, s3 = furthest(3)
    assert abs(lo3 - lo1) < 30 and abs(hi3 - hi1) < 30
    assert len(s3) == 1 and abs(s3[0][0] - s1[0][0]) < 30


def test_bad_radio_input_is_rejected_and_counted():
    w = World()
    a = w.add(0, 0, [(8000, y(5))], (A_GARAGE, y(5)))
    w.add(1, 1, [(8000, y(9))], (A_GARAGE, y(9)))
    junk = [b"\x00", b"\x9d", b"\xff" * 40, b"\x93\x01\x02\x03", bytes(range(48))]
    for k in range(50):
        w.step()
        a.hal.radio.inbox.append(junk[k % len(junk)])
    run(w)
    assert c(a).frames_rejected == 50
    assert c(a).frames_rx > 500


def test_lower_priority_makes_room_at_crossings():
    # Beyond the paper: R0 leaves row 3 at the B end and drives home round
    # the field; R1 comes up the B lane and later goes home round the field
    # the other way. Where they would block each other (a row end, the
    # perimeter), the lower priority backs off or steps aside.
    for start_ms in (0, 3000, 15000):
        w = World()
        r0 = w.add(0, 0, [(15000, y(3))], (A_GARAGE, y(3)), lane_claims=False)
        r1 = w.add(1, 1, [(8000, y(9))], (B_GARAGE, y(1)), start_ms=start_ms,
                   lane_claims=False)
        run(w)
        assert c(r1).back_off >= 1
        assert c(r0).back_off == 0


def test_a_detour_at_a_field_corner_never_cuts_across_the_crop():
    # Homing round the far end of the field, on a detour lane round a dead
    # body in the B lane near the corner: the lane point of the other side
    # used to be moved onto this side's detour lane, so the robot took it
    # as reached and drove straight for its garage, across 7 crop rows
    # (chaos seed 19 of 2026-12-18, two kills). It must keep off the crop
    # (here it waits at the corner: the body leaves no way it can argue).
    w = World()
    sub = w.add(0, 0, [(12000, y(18))], (A_GARAGE, y(12)))
    body = w.add(1, 1, [], (16500, y(19) + 500))
    w.run(3, until=lambda w: False)
    w.reboot(body, after_ms=10 ** 9)          # heard, then dead for good
    w.run(300, until=lambda w: w.home(sub))
    assert c(sub).detour_4 >= 1
    assert w.crop_hits(sub) == 0 and w.row_violations(sub) == []
    assert w.min_dist >= 2 * RADIUS


def test_robots_in_single_file_behind_a_dead_body_turn_back_last_first():
    # A robot dies in the middle of row 8 while two others work it behind
    # it: the rear one turns back first (nobody follows it), then the
    # front one; what lies beyond the body is worked from the other end.
    # (A body further on, behind the robot it stopped for, used to count
    # only at the row's end: both waited for ever.)
    w = World()
    body = w.add(2, 2, [(10000, y(8))], (A_GARAGE, y(9)), gone_ms=20000)
    front = w.add(0, 0, [(12500, y(8))], (A_GARAGE, y(8)), gone_ms=20000, start_ms=3000)
    rear = w.add(1, 1, [(9000, y(8)), (13500, y(8))], (A_GARAGE, y(7)), gone_ms=20000,
                 start_ms=6000)
    w.run(120, until=lambda w: body.fw.counters.sprayed == 1)
    w.reboot(body, after_ms=10 ** 9)
    assert w.run(900, until=lambda w: w.home(front) and w.home(rear))
    assert w.min_dist >= 2 * RADIUS
    assert w.crop_hits(front) == w.crop_hits(rear) == 0
    assert w.spray_counts(front) == [1] and w.spray_counts(rear) == [1, 1]
