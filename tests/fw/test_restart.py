# A firmware that boots mid-field: the robot's firmware dies part way
# through its mission (a crash, a SIGKILL, a power cut), the body stays where
# it stopped, and a new firmware with the same configuration (and, unless
# said otherwise, the same NVS content) starts there later. It must find out
# where it is from GNSS and finish: every remaining target sprayed exactly
# once, never driving across the crop rows, DONE at its garage.
#
# Ground truth comes from world.py (NMEA from the true positions, the
# bodies' own spray runs), not from the firmware's beliefs. Runs under
# CPython and MicroPython.
from world import World, Nvs
from firmware.itinerary import (A_TO_B, B_TO_A, WORKING, IN_ROW, SPRAYING, TO_ROW,
                                WAITING, HOMING, DONE)
from firmware.robot import Counters

RADIUS = 300
SPRAY_MS = 3000
A_GARAGE = -2500


def y(j):
    # world y of row j on the paper field (A1 = (0, -9 m), D = 1 m)
    return -9000 + (j - 1) * 1000


# six targets in rows 3, 5 and 8, some beside the row line (plants on the
# ridges): row 3 is worked A->B, row 5 B->A, row 8 A->B
TARGETS = [(3000, y(3)), (9000, y(3) + 200), (13000, y(3)),
           (5000, y(5) - 150), (11000, y(5)), (7000, y(8) + 300)]
GARAGE = (A_GARAGE, y(4))


def one_robot(nvs=True):
    w = World()
    b = w.add(0, 0, TARGETS, GARAGE, nvs=nvs)
    return w, b


def c(b):
    return b.fw.counters


def field(w, x, y_):
    return w.field(x, y_)


def spray_counts(w, b):
    return w.spray_counts(b, SPRAY_MS)


def corridor(w, t):
    return w.corridor(t)


def row_violations(w, b):
    return w.row_violations(b)


def crop_hits(w, b):
    return w.crop_hits(b, RADIUS)


def home(w, b):
    return w.home(b)


def finish(w, b, max_s=400):
    assert w.run(max_s), "not home: state %d at %s" % (b.fw.state, (b.x, b.y))
    assert home(w, b)
    assert row_violations(w, b) == []
    assert crop_hits(w, b) == 0
    return spray_counts(w, b)


def sprayed_before(w, b):
    return [k for k, n in enumerate(spray_counts(w, b)) if n]


def test_no_reboot_reference():
    w, b = one_robot()
    assert finish(w, b) == [1] * 6
    assert c(b).resumed == 0 and c(b).nvs_writes == 6
    assert b.hal.nvs.writes == 6


def test_counter_names_appended():
    # the sim relies on the order of the first 20
    assert Counters.NAMES[:3] == ("defer_1a", "defer_1b", "wait_1")
    assert Counters.NAMES[19] == "nmea_rejected"
    assert Counters.NAMES[20:24] == ("resumed", "nvs_restored", "nvs_rejected", "nvs_writes")
    assert Counters.NAMES[24:28] == ("claims", "claim_wait", "fixes_stale", "peers_evicted")
    assert Counters.NAMES[28:] == ("given_up", "taken_over", "given_away", "passes", "peer")


def test_reboot_in_a_row():
    w, b = one_robot()
    # in row 5 (worked B->A), between its two targets, the first sprayed
    assert w.run(200, until=lambda w: b.fw.row == 5 and b.fw.state == IN_ROW
                 and 6000 < b.fw.s < 10000)
    before = sprayed_before(w, b)
    assert before == [0, 1, 2, 4]
    w.reboot(b, after_ms=5000)
    counts = finish(w, b)
    assert counts == [1] * 6, counts
    assert c(b).resumed == 1 and c(b).nvs_restored == 4 and c(b).nvs_rejected == 0
    assert c(b).sprayed == 2                   # this boot: the two left


def test_reboot_while_spraying():
    w, b = one_robot()
    # one second into the spray of the target at 5000 mm in row 5
    assert w.run(200, until=lambda w: b.fw.state == SPRAYING and b.fw.row == 5
                 and b.fw.s < 6000 and w.now - b.fw.spray_start >= 1000)
    w.reboot(b, after_ms=2000)
    counts = finish(w, b)
    assert counts == [1] * 6, counts           # sprayed again, whole, once
    assert c(b).nvs_restored == 4
    # the interrupted run is on record, but it was not a spray
    partial = [ms for x, y_, ms in b.sprays if ms < SPRAY_MS]
    assert len(partial) == 1 and 900 <= partial[0] <= 1200, partial


def test_reboot_in_the_last_spray_tick():
    # The firmware dies right after sending the command that completes a
    # spray: that spray counts, and the new firmware must not repeat it.
    w, b = one_robot()
    assert w.run(200, until=lambda w: b.fw.state == SPRAYING and b.fw.row == 5
                 and b.fw.s < 6000 and w.now - b.fw.spray_start >= SPRAY_MS - 100)
    w.step()                                    # that command is carried out
    w.reboot(b, after_ms=1000)
    assert finish(w, b) == [1] * 6
    assert c(b).nvs_restored == 5


def test_reboot_in_a_headland():
    w, b = one_robot()
    # in the B lane between row 3 (done) and row 5
    assert w.run(200, until=lambda w: b.fw.state == TO_ROW and b.fw.row == 5
                 and b.fw.s > 16300 and abs(b.fw.t - 3000) < 200)
    w.reboot(b, after_ms=3000)
    assert finish(w, b) == [1] * 6
    assert c(b).resumed == 1 and c(b).nvs_restored == 3


def test_reboot_just_beyond_a_row_end():
    # leaving row 3 at its B end, between the row end and the lane: it goes
    # on out along the row line (the nearer end), not back in
    w, b = one_robot()
    assert w.run(200, until=lambda w: b.fw.row == 3 and b.fw.path_type == WORKING
                 and 16050 < b.fw.s < 16300)
    w.reboot(b, after_ms=1000)
    w.run(2, until=lambda w: w.now > b.start_ms)
    assert b.fw.wk[0] == 4 and b.fw.ws[0] == 16500      # WP_OUT, the lane
    assert b.fw.wd[0] == A_TO_B and b.fw.last_row == 3
    assert finish(w, b) == [1] * 6


def test_reboot_going_home():
    # on the way home round the field: on the perimeter beside row 1, then
    # in the A lane
    for where in (lambda b: b.fw.t < -900 and 4000 < b.fw.s < 12000,
                  lambda b: b.fw.s < -400 and b.fw.t > -200):
        w, b = one_robot()
        assert w.run(400, until=lambda w: b.fw.state == HOMING and where(b))
        w.reboot(b, after_ms=2000)
        assert finish(w, b) == [1] * 6
        assert c(b).nvs_restored == 6 and c(b).sprayed == 0 and c(b).resumed == 1


def test_reboot_at_home_when_done():
    w, b = one_robot()
    assert finish(w, b) == [1] * 6
    w.reboot(b, after_ms=1000)
    w.run(10, until=lambda w: False)
    assert b.fw.state == DONE and home(w, b)
    assert spray_counts(w, b) == [1] * 6
    assert c(b).resumed == 0 and c(b).nvs_restored == 6


def test_reboot_without_nvs_sprays_again_but_finishes():
    w, b = one_robot()
    assert w.run(200, until=lambda w: b.fw.row == 5 and b.fw.state == IN_ROW
                 and 6000 < b.fw.s < 10000)
    before = sprayed_before(w, b)
    w.reboot(b, after_ms=1000, keep_nvs=False)
    counts = finish(w, b)
    # everything it had done is done again; nothing is skipped
    assert counts == [2 if k in before else 1 for k in range(6)], counts
    assert c(b).resumed == 1 and c(b).nvs_restored == 0


def test_reboot_without_an_nvs_device():
    w, b = one_robot(nvs=False)
    assert w.run(200, until=lambda w: b.fw.row == 5 and b.fw.state == IN_ROW
                 and 6000 < b.fw.s < 10000)
    w.reboot(b, after_ms=1000)
    assert not hasattr(b.hal, "nvs")
    counts = finish(w, b)
    assert min(counts) >= 1
    assert c(b).nvs_writes == 0


def test_torn_record_is_refused():
    w, b = one_robot()
    assert w.run(200, until=lambda w: b.fw.row == 5 and b.fw.state == IN_ROW
                 and 6000 < b.fw.s < 10000)
    before = sprayed_before(w, b)
    data = bytearray(b.hal.nvs.data)
    data[5] ^= 0x20                            # a bit lost in flash
    b.hal.nvs.data = bytes(data)
    w.reboot(b, after_ms=1000)
    assert c(b).nvs_rejected == 1 and c(b).nvs_restored == 0
    counts = finish(w, b)
    assert counts == [2 if k in before else 1 for k in range(6)], counts


def test_record_of_another_mission_is_refused():
    w = World()
    other = w.add(0, 0, TARGETS[:5] + [(7000, y(9))], GARAGE)
    w.run(400)
    b = w.add(0, 0, TARGETS, GARAGE)
    # the same robot id, a target moved: the stored bits are not about these
    b.hal.nvs.data = other.hal.nvs.data
    w.reboot(b)
    assert c(b).nvs_rejected == 1 and c(b).nvs_restored == 0
    short = Nvs()
    short.data = other.hal.nvs.data[:-1]
    from firmware.robot import Firmware
    from world import Hal
    assert Firmware(b.fw.cfg, Hal(short)).counters.nvs_rejected == 1


def test_record_layout():
    w, b = one_robot()
    assert w.run(200, until=lambda w: c(b).nvs_writes == 4)
    rec = b.hal.nvs.data
    assert len(rec) == 5 + 1 + 4 * 17 + 2
    assert rec[0] == 2 and (rec[3] << 8 | rec[4]) == 6
    from firmware.robot import mission_id
    m = mission_id(0, TARGETS)
    assert (rec[1] << 8 | rec[2]) == m
    assert rec[5] == 0b010111                  # targets 0, 1, 2 and 4
    assert [rec[6 + 17 * k] for k in range(4)] == [0xFF] * 4   # no silent robots
    from firmware.crc import crc16
    assert crc16(rec, 0, len(rec) - 2) == (rec[-2] << 8 | rec[-1])


def test_listens_before_moving():
    w, b = one_robot()
    assert w.run(200, until=lambda w: b.fw.row == 5 and b.fw.state == IN_ROW
                 and 6000 < b.fw.s < 10000)
    w.reboot(b, after_ms=500)
    at = (b.x, b.y)
    w.run(2, until=lambda w: w.now >= b.start_ms + 900)
    assert (b.x, b.y) == at and b.fw.state == WAITING
    assert b.fw.listening and c(b).frames_tx > 0          # heard, not moving
    w.run(2, until=lambda w: w.now >= b.start_ms + 1600)
    assert not b.fw.listening and (b.x, b.y) != at
    # out along row 5 the way it was working it (B->A): where the work is
    assert b.fw.wd[0] == B_TO_A and b.fw.direction == B_TO_A


def test_reboots_all_along_the_mission():
    # One reboot at each of many moments: every target sprayed exactly once.
    for at_s in range(5, 206, 10):         # the mission takes 207 s
        w, b = one_robot()
        w.run(at_s, until=lambda w: w.now >= at_s * 1000)
        assert not w.done()
        w.reboot(b, after_ms=2000)
        assert finish(w, b) == [1] * 6, at_s


def test_several_reboots():
    w, b = one_robot()
    for at_s in (30, 45, 60, 90):
        w.run(at_s, until=lambda w: w.now >= at_s * 1000)
        w.reboot(b, after_ms=1500)
    assert finish(w, b) == [1] * 6


def test_reboot_in_a_row_with_a_peer_behind():
    # R1 has finished its work in row 5 (worked A->B) and drives on to the
    # B end; R0 follows it in the row to its own target. R1 reboots nearer
    # the A end with nothing left in the row: alone it would leave by the A
    # end, but R0 works the row A->B, so R1 goes on A->B too (rule 1).
    w = World()
    r1 = w.add(1, 1, [(3000, y(5)), (8000, y(9))], (A_GARAGE, y(5)))
    r0 = w.add(0, 0, [(12000, y(5))], (A_GARAGE, y(4)), start_ms=4000)
    assert w.run(200, until=lambda w: w.row_of(r0) == 5 and w.row_of(r1) == 5
                 and r1.fw.s > 4000 and r1.fw.state == IN_ROW)
    assert r0.fw.direction == A_TO_B and r1.fw.s < 8000
    w.reboot(r1, after_ms=1000)
    assert w.run(400), "not every robot got home"
    assert r1.fw.counters.resumed == 1
    assert w.opposite_in_row == 0
    assert w.min_dist >= 2 * RADIUS
    for b in (r0, r1):
        assert home(w, b) and row_violations(w, b) == [] and crop_hits(w, b) == 0
        assert spray_counts(w, b) == [1] * len(b.fw.cfg.targets)
    # R1 left row 5 at the B end
    ends = [field(w, x, y_)[0] for x, y_ in r1.path if corridor(w, field(w, x, y_)[1]) == 5]
    assert max(ends) > 16000


def test_first_boot_mid_field():
    # switched on in a row instead of its garage, nothing on record: it
    # works everything from there
    w = World()
    b = w.add(0, 0, TARGETS, GARAGE, start=(10000, y(5)))
    assert finish(w, b) == [1] * 6
    assert c(b).resumed == 1


def test_boot_beside_the_outer_crop_row():
    # between the row ends, just outside row 1's outer crop row (its disc
    # over it): out along that line, never across, then the work as usual
    w = World()
    b = w.add(0, 0, TARGETS, GARAGE, start=(7000, y(1) - 700))
    assert w.run(400) and home(w, b)
    assert row_violations(w, b) == []
    ts = []
    for x, y_ in b.path:                          # until it is out of the field's span
        s, t = field(w, x, y_)
        if not 0 < s < w.plm.length:
            break
        ts.append(t)
    assert len(ts) > 50 and max(ts) - min(ts) <= 2    # along its own offset only
    assert spray_counts(w, b) == [1] * 6


def test_peers_take_a_restarted_seq_after_silence():
    # A rebooted robot counts its frames from seq 1 again: its peers must
    # not drop them as old for the next 32768 frames.
    from firmware.peers import PeerTable
    from firmware.itinerary import Itinerary
    from world import paper_map
    plm = paper_map()
    table = PeerTable(4, 1000)
    it = Itinerary()
    it.robot = 5
    it.seq = 5000
    it.x = 1000
    assert table.update(it, 0, plm)
    it.seq = 4999                   # reordered: old
    assert not table.update(it, 100, plm) and table.old == 1
    it.seq = 1                      # the reboot, but heard within the timeout
    it.x = 2000
    assert not table.update(it, 1000, plm) and table.old == 2
    it.seq = 7                      # silent for longer than the timeout
    assert table.update(it, 1100, plm) and table.s[0] == 2000
    it.seq = 8
    assert table.update(it, 1200, plm)
    it.seq = 6                      # and in order again afterwards
    assert not table.update(it, 1300, plm)
    plain = PeerTable(4)            # without a timeout: seq order only
    it.seq = 5000
    plain.update(it, 0, plm)
    it.seq = 1
    assert not plain.update(it, 60000, plm)


def test_row_exit_waypoints():
    from firmware.plan import row_exit, WP_SPRAY, WP_EXIT, WP_OUT
    from world import paper_map
    plm = paper_map()
    tg = [(3000, y(5)), (9000, y(5) + 200), (12000, y(5)), (8950, y(5)), (4000, y(6))]
    t5 = plm.row_t(5)
    # from s = 9000 towards B: the target at 9000 (at the robot), the one
    # 50 mm behind it (within 0.1 m), then 12000; out at B
    wps, here, rest = row_exit(plm, tg, 5, 9000, t5, A_TO_B, 500, 100)
    assert [w[2] for w in wps] == [WP_SPRAY, WP_SPRAY, WP_SPRAY, WP_EXIT, WP_OUT]
    assert [w[0] for w in wps] == [8950, 9000, 12000, 16000, 16500]
    assert all(w[1] == t5 and w[3] == 5 for w in wps)
    assert here == [(8950, y(5)), (9000, y(5) + 200), (12000, y(5))]
    assert rest == [(3000, y(5)), (4000, y(6))]
    # the other way: 9000 and 8950, then 3000, out at A
    wps, here, rest = row_exit(plm, tg, 5, 9000, t5, B_TO_A, 500, 100)
    assert [w[0] for w in wps] == [9000, 8950, 3000, 0, -500]
    # beyond the A end, leaving by it: no exit waypoint, straight to the lane
    wps, here, rest = row_exit(plm, tg, 5, -200, t5, B_TO_A, 500, 100)
    assert [(w[0], w[2]) for w in wps] == [(-500, WP_OUT)] and here == []


def test_resume_path_starts_at_the_nearer_end():
    from firmware.plan import resume_path
    from world import paper_map
    plm = paper_map()
    tg = [(3000, y(2)), (5000, y(9)), (7000, y(14)), (9000, y(14)), (4000, y(17))]
    up = resume_path(plm, tg, 4, A_TO_B)
    assert [p.row for p in up] == [2, 9, 14, 17]
    assert [p.direction for p in up] == [A_TO_B, B_TO_A, A_TO_B, B_TO_A]
    down = resume_path(plm, tg, 15, B_TO_A)
    assert [p.row for p in down] == [17, 14, 9, 2]
    assert [p.direction for p in down] == [B_TO_A, A_TO_B, B_TO_A, A_TO_B]
    assert down[1].targets == [(7000, y(14)), (9000, y(14))]   # along A->B
    assert resume_path(plm, [], 5, A_TO_B) == []
