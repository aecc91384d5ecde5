# Lane claims (firmware/claims.py), the peer table beyond its size and for
# short radios (firmware/peers.py), and the behaviours they make: robots
# leave sidings one claim at a time, never meet head-on in a lane, follow
# each other round a corner, swap last rows without waiting for each other,
# and park beside a parked neighbour. Runs under CPython and MicroPython.
from firmware import claims
from firmware.itinerary import Itinerary
from firmware.peers import PeerTable
from world import World, paper_map

RADIUS = 300
A_GARAGE = -2500
B_GARAGE = 18500


def y(j):
    return -9000 + (j - 1) * 1000


def claim(sides, lo, hi, ldir=0, held=0):
    it = Itinerary()
    it.sides = sides
    it.lo = lo
    it.hi = hi
    it.ldir = ldir
    it.held = held
    return it


def clean(w, max_s=500):
    assert w.run(max_s), "not every robot got home"
    assert w.min_dist >= 2 * RADIUS, "robots came %d mm close" % w.min_dist
    assert w.opposite_in_row == 0
    for b in w.bodies:
        assert b.fw.counters.sprayed == len(b.fw.cfg.targets)
    return w


# -- cells and overlap ---------------------------------------------------------

def test_cells():
    plm = paper_map()                       # rows 1 m apart, row j at t = (j-1) m
    assert claims.cell_lo(plm, plm.row_t(5)) == 5 and claims.cell_hi(plm, plm.row_t(5)) == 5
    assert claims.cell_lo(plm, 4500) == 5 and claims.cell_hi(plm, 4500) == 6
    assert claims.cell_lo(plm, -3000) == 0          # garages beyond row 1: cell 0
    assert claims.cell_hi(plm, 10 ** 8) == 255      # and never beyond the frame's range
    assert claims.cell_t(plm, 1) == 0 and claims.cell_t(plm, 0) == -1000


def test_overlap_on_one_side():
    plm = paper_map()
    sep = 700
    assert claims.overlap(plm, claim(1, 3, 4), claim(1, 4, 6), sep)
    # next cells are a row spacing (1 m) apart: more than a corridor
    assert not claims.overlap(plm, claim(1, 3, 4), claim(1, 5, 6), sep)
    # the same cells on the other side of the field
    assert not claims.overlap(plm, claim(1, 3, 4), claim(2, 3, 4), sep)
    assert not claims.overlap(plm, claim(1, 3, 4), claim(0, 3, 4), sep)   # no claim


def test_crossing_claims_run_to_their_corner():
    plm = paper_map()                       # 19 rows: the top corner is cell 20
    sep = 700
    top = claim(3, 8, 17, ldir=0)           # A from cell 8 up, B from 17 up, to cell 20
    assert claims.overlap(plm, top, claim(1, 12, 12), sep)      # A 8..20
    assert not claims.overlap(plm, top, claim(1, 2, 6), sep)
    assert claims.overlap(plm, top, claim(2, 18, 18), sep)      # B 17..20
    assert not claims.overlap(plm, top, claim(2, 10, 15), sep)
    bottom = claim(3, 5, 9, ldir=1)         # A from 5 down, B from 9 down, to cell 0
    assert claims.overlap(plm, bottom, claim(2, 7, 8), sep)
    assert not claims.overlap(plm, bottom, claim(1, 7, 8), sep)
    # two crossings round the same corner share it; round opposite ones not
    assert claims.overlap(plm, top, claim(3, 19, 19, ldir=0), sep)
    assert not claims.overlap(plm, top, claim(3, 2, 2, ldir=1), sep)


# -- the peer table --------------------------------------------------------------

def _peer(robot, x, seq=1):
    it = Itinerary()
    it.robot = robot
    it.seq = seq
    it.x = x
    it.y = y(1)
    it.tx = x
    it.ty = y(1)
    return it


def test_a_full_table_keeps_the_nearest():
    plm = paper_map()
    t = PeerTable(3, 1000)
    t.ms = 0
    t.mt = 0
    for r, x in ((1, 9000), (2, 3000), (3, 6000)):
        assert t.update(_peer(r, x), 0, plm)
    assert t.update(_peer(4, 1000), 100, plm)        # nearer than 9 m: evicts robot 1
    assert t.evicted == 1 and t.find(1) < 0 and t.find(4) >= 0
    assert not t.update(_peer(5, 12000), 200, plm)   # farther than all: dropped
    assert t.dropped == 1 and t.find(5) < 0
    assert sorted(t.its[i].robot for i in range(t.n)) == [2, 3, 4]
    # once I have moved, the farthest is another one
    t.ms = 12000
    assert t.update(_peer(5, 12000), 300, plm) and t.find(4) < 0


def _brute_farthest(t, far):
    # the table's rule written out: the first slot of the farthest peer
    # (Chebyshev, from me), if farther than `far`
    k = -1
    for i in range(t.n):
        d = max(abs(t.s[i] - t.ms), abs(t.t[i] - t.mt))
        if d > far:
            far = d
            k = i
    return k


def test_a_full_table_tracks_its_farthest_peer_exactly():
    # The table remembers its farthest peer between frames (found again
    # only when I moved or it came nearer): against the rule written out,
    # over frames of 12 robots at moving places (ties included) into 5 slots.
    plm = paper_map()
    t = PeerTable(5, 1000)
    t.ms = t.mt = 0
    kept = []                       # the robots a table by the rule keeps
    seed = 99
    seqs = [0] * 12
    for k in range(3000):
        seed = (seed * 75 + 74) % 65537
        r = seed % 12
        seqs[r] += 1
        if k % 97 == 0:
            t.ms = (seed % 7) * 1500          # I move now and then
        p = _peer(r, (seed >> 4) % 9 * 1000, seq=seqs[r])
        p.y = y(1 + (seed >> 8) % 5)
        if r not in kept:
            d = max(abs(plm.s_of(p.x, p.y) - t.ms), abs(plm.t_of(p.x, p.y) - t.mt))
            if len(kept) < 5:
                kept.append(r)
            else:
                i = _brute_farthest(t, d)
                if i >= 0:
                    kept[kept.index(t.its[i].robot)] = r
        t.update(p, k, plm)
        assert sorted(kept) == sorted(t.its[i].robot for i in range(t.n)), k
        for i in range(t.n):
            assert t.find(t.its[i].robot) == i
        assert t.crowd() == (0x3fffffff if t.n < 5 else t.cheb(_brute_farthest(t, -1))), k
    assert t.evicted > 100 and t.dropped > 100


def test_silent_at_the_edge_of_range_has_left():
    plm = paper_map()
    t = PeerTable(4, 1000, 4000, 800)
    t.ms = 0
    t.mt = 0
    t.update(_peer(1, 3800), 0, plm)        # heard at 3.8 m: the edge of 4 m
    t.update(_peer(2, 1500), 0, plm)        # heard at 1.5 m
    assert not t.away(t.find(1), 900)       # not silent yet
    assert t.away(t.find(1), 1100) and not t.away(t.find(2), 1100)
    t.update(_peer(1, 3000, seq=2), 1200, plm)
    assert not t.away(t.find(1), 1300)      # heard again
    unlimited = PeerTable(4, 1000)          # no range given: nobody has left
    unlimited.ms = unlimited.mt = 0
    unlimited.update(_peer(1, 3800), 0, plm)
    assert not unlimited.away(0, 99000)


def test_echoes_ack_my_posted_claim():
    plm = paper_map()
    t = PeerTable(4, 1000, robot=7, gone_ms=30000)
    t.ms = t.mt = 0
    t.post(500)                                   # my claim: first sent with seq 500
    p = _peer(1, 2000)
    assert t.update(p, 0, plm) and t.acked[0] == 0
    p.seq, p.echo, p.echo_robot, p.echo_seq = 2, 1, 7, 499     # heard me, not the claim
    t.update(p, 100, plm)
    assert t.acked[0] == 0
    p.seq, p.echo_robot, p.echo_seq = 3, 6, 520                # another robot's echo
    t.update(p, 200, plm)
    assert t.acked[0] == 0
    p.seq, p.echo_robot, p.echo_seq = 4, 7, 500                # mine: acked
    t.update(p, 300, plm)
    assert t.acked[0] == 1
    p.seq, p.echo = 5, 0                                       # stays acked
    t.update(p, 400, plm)
    assert t.acked[0] == 1
    t.post(65535)                                 # a new claim (seq wrapping): not acked
    assert t.acked[0] == 0
    p.seq, p.echo, p.echo_robot, p.echo_seq = 6, 1, 7, 2       # 65535 + 3
    t.update(p, 500, plm)
    assert t.acked[0] == 1
    # silent for longer than gone_ms: taken for dead
    assert not t.gone(0, 30500) and t.gone(0, 30501)
    assert not PeerTable(4, 1000).gone(0, 10 ** 8)             # (gone_ms 0: never)


def test_crowd_is_the_full_tables_reach():
    plm = paper_map()
    t = PeerTable(3, 1000)
    t.ms = t.mt = 0
    for r, x in ((1, 2000), (2, 5000)):
        t.update(_peer(r, x), 0, plm)
    assert t.crowd() == 0x3fffffff                # room left: no bound
    t.update(_peer(3, 8000), 0, plm)
    assert t.crowd() == 8000 and t.cheb(t.find(2)) == 5000


# -- behaviour -----------------------------------------------------------------------

def test_an_unheard_robot_is_granted_nothing():
    # b hears a, but a's radio does not reach b: a never echoes b's claim,
    # so b waits in its garage; once a hears it, b goes.
    w = World()
    a = w.add(0, 0, [(6000, y(8))], (A_GARAGE, y(3)))
    b = w.add(1, 1, [(8000, y(12))], (A_GARAGE, y(1)))
    b.mute = True
    w.run(30, until=lambda w: False)
    assert b.fw.counters.claims == 0 and left(w, b) is None and b.fw.counters.claim_wait >= 1
    assert a.fw.counters.claims >= 1
    b.mute = False
    clean(w)



def test_opposite_robots_never_meet_in_a_lane():
    # Figure 2E: both start on the A side, one goes up the lane, the other
    # down. With lane claims, one waits in its garage until the other's way
    # is clear: no type-4 detour needed, and they stay a lane apart.
    w = World()
    up = w.add(0, 0, [(4000, y(12))], (A_GARAGE, y(2)))
    down = w.add(1, 1, [(10000, y(2))], (A_GARAGE, y(12)))
    clean(w)
    assert up.fw.counters.detour_4 == 0 and down.fw.counters.detour_4 == 0
    assert w.min_dist > 1000
    # `down` (no right of way) left its garage once `up` was past it
    assert left(w, down) > left(w, up) + 5000


def left(w, b):
    # ms at which body b first moved out of its garage
    gx, gy = b.fw.cfg.garage
    for k, p in enumerate(b.path):
        if abs(p[0] - gx) + abs(p[1] - gy) > 100:
            return k * w.tick_ms
    return None


def test_same_way_robots_follow_each_other():
    # Figure 2D: both go up the A lane; the second follows the first
    # instead of waiting for its claim to be released
    w = World()
    w.add(0, 0, [(6000, y(14))], (A_GARAGE, y(3)))
    b = w.add(1, 1, [(8000, y(12))], (A_GARAGE, y(1)))
    clean(w)
    # robot b left its garage within the settle time plus a few ticks
    assert left(w, b) <= b.fw.cfg.settle_ms + 1000


def test_last_rows_swapped_do_not_wait_for_each_other():
    # X works row 5 then, last, row 6; Y works row 6 then, last, row 5,
    # both from the A side: at the B end each wants the row the other is
    # in, the other way. Neither can defer a last row: each works it the
    # way the other does, following it, instead of waiting for ever.
    w = World()
    x = w.add(0, 0, [(9000, y(5)), (9000, y(6))], (A_GARAGE, y(5)), first_direction=0)
    yy = w.add(1, 1, [(9000, y(6)), (9000, y(5))], (A_GARAGE, y(7)), first_direction=0)
    # each starts from the end of its rows nearer its garage (plan.garage_path)
    assert [p.row for p in x.fw.paths] == [5, 6] and [p.row for p in yy.fw.paths] == [6, 5]
    clean(w, 600)
    assert x.fw.counters.replans + yy.fw.counters.replans >= 1
    assert x.fw.counters.sprayed == 2 and yy.fw.counters.sprayed == 2


def test_parking_beside_a_parked_neighbour():
    # garages 0.7 m apart (the closest a scenario accepts): the second robot
    # home parks exactly in its slot beside the first
    w = World()
    a = w.add(0, 0, [(3000, y(9))], (A_GARAGE, y(9)))
    b = w.add(1, 1, [(9000, y(11))], (A_GARAGE, y(9) + 700))
    clean(w)
    for body in (a, b):
        gx, gy = body.fw.cfg.garage
        assert abs(body.x - gx) <= 30 and abs(body.y - gy) <= 30


# -- claims that yield ---------------------------------------------------------------

def test_a_claim_that_yields_is_yielded_to_only_by_robots_it_outranks():
    # Two claims that stop for each other would both stand on the lane for
    # ever: a held claim that yields itself may be yielded to only by a
    # robot it has right of way over, so along a chain of such waits the
    # priority rises and no ring can form.
    for mine, theirs, after in ((1, 0, True), (0, 1, False)):
        w = World()
        me = w.add(0, mine, [(8000, y(19))], (A_GARAGE, y(8)))
        w.add(1, theirs, [(8000, y(2))], (A_GARAGE, y(11)))
        fw = me.fw
        fw.s, fw.t = 300, fw.plm.row_t(19)          # at my gate in row 19, going home
        fw.me.sides, fw.me.lo, fw.me.hi, fw.me.ldir = 1, 8, 19, 1
        p = fw.peers
        it = claim(1, 2, 11, ldir=0, held=1)        # coming up the lane to cell 11
        it.robot = 1
        it.priority = theirs
        it.seq = 1
        it.state = 1
        p.update(it, 0, fw.plm)
        fw.now = 0
        i = p.find(1)
        assert claims._yieldable(fw, i)             # 11 m + 1.7 m: ahead of me by 6.3 m
        p.its[i].yields = 1
        assert claims._yieldable(fw, i) is after
        assert claims._waits(fw, i) is not after


def test_a_robot_drives_up_to_a_held_claim_it_yields_to():
    # D exits row 19 at its A end and goes home down the lane to cell 8;
    # U exits row 2 at the A end and goes home up it to cell 11: their ways
    # overlap head-on at cells 8..11. The one granted second does not wait
    # in its row for the whole of the other's way: it drives along the lane
    # up to a corridor and a safe distance short of the other's cells,
    # stops there while that claim stands, and goes on once it is released.
    w = World()
    u = w.add(0, 0, [(8000, y(1)), (8000, y(2))], (A_GARAGE, y(11)))
    d = w.add(1, 1, [(8000, y(18)), (8000, y(19))], (A_GARAGE, y(8)))
    log = []

    def watch(w):
        log.append([(b.fw.me.held, b.fw.me.yields, b.fw.t, b.fw.state) for b in (u, d)])
        return False
    w.run(400, until=watch)
    clean(w)
    yielded = [k for k, e in enumerate(log) for j in (0, 1) if e[j][1] and e[1 - j][0]]
    assert yielded, "nobody yielded"
    k = yielded[0]
    j = 0 if log[k][0][1] else 1
    # while yielding it moved along the lane (it did not wait in its row)
    ts = [e[j][2] for e in log[k:] if e[j][1]]
    assert max(ts) - min(ts) >= 1000
    assert w.min_dist >= 2 * RADIUS + 300


# -- the home lane ---------------------------------------------------------------------

HOME = 1300                 # plan.home_lane for the paper field's defaults


def test_the_home_lane_is_laid_where_there_is_room():
    from firmware.plan import home_lane
    # lane 0.5 m, a corridor (0.7 m) and 0.1 m further out; garages 2.5 m out
    assert home_lane(500, RADIUS, 2000, 2500) == HOME
    assert home_lane(500, RADIUS, 1500, 2500) == 0      # no room for a disc there
    assert home_lane(500, RADIUS, 2000, 1900) == 0      # a garage within a corridor of it
    assert home_lane(500, RADIUS, 2000, 2000) == HOME


def test_the_way_home_runs_on_the_home_lane_at_no_cost():
    from firmware.plan import LocalPath, route, route_ms, WP_GARAGE
    plm = paper_map()
    garage = (A_GARAGE, plm.row_t(2))
    # rows 9 and 10: out of row 10 at its A end, then home
    paths = [LocalPath(9, 0, [(5000, y(9))]), LocalPath(10, 1, [(5000, y(10))])]
    inner = route(plm, paths, garage, garage, 500)
    home = route(plm, paths, garage, garage, 500, 0, HOME)
    k = [w[2] for w in home].index(WP_GARAGE)
    assert home[k - 1][0] == -HOME and home[k - 2][0] == -HOME     # along the home lane
    assert [w[:2] for w in home[:k - 2]] == [w[:2] for w in inner[:k - 2]]
    ms = [route_ms(r, garage[0], garage[1], 500, 1000) for r in (inner, home)]
    assert ms[0] == ms[1]                   # the garage is further out: no way lost
    # home from the B side: round the field's end, on the home lane only on
    # the garage's side
    home = route(plm, paths[:1], garage, garage, 500, 0, HOME)
    lanes = sorted({w[0] for w in home if w[2] not in (WP_GARAGE,) and (w[0] < 0 or w[0] > 16000)})
    assert lanes == [-HOME, -500, 16500], lanes


def _at(it, s, t):
    # the claimant stands at (s, t) on the paper map (s = x, t = y + 9000),
    # and announces that point (_heads: where it drives to)
    it.x = it.tx = s
    it.y = it.ty = t - 9000
    return it


def home_map():
    plm = paper_map()
    plm.lane, plm.home_lane = 500, HOME
    return plm


def test_claims_on_the_two_lanes_meet_only_where_one_crosses_the_other():
    plm = home_map()
    sep = 700
    up = claim(1, 4, 14, ldir=0)            # out of row 4 up the lane into row 14
    up.into = 1
    _at(up, -500, plm.row_t(4))             # on the lane
    down = claim(1, 1, 11, ldir=1)          # out of row 11 home down to cell 1
    down.lane = 1                           # (on the home lane: its frame says so)
    _at(down, -HOME, plm.row_t(9))          # on the home lane at cell 9
    assert not claims.overlap(plm, up, down, sep) and not claims.overlap(plm, down, up, sep)
    _at(down, 300, plm.row_t(11))           # still in its row: to cross the lane at 11
    down.hi = 11
    assert claims.overlap(plm, up, down, sep) and claims.overlap(plm, down, up, sep)
    _at(down, -900, plm.row_t(11))          # crossing: not yet a corridor beyond the lane
    assert claims.overlap(plm, up, down, sep)
    _at(down, -HOME, plm.row_t(11))
    assert not claims.overlap(plm, up, down, sep)
    # one leaving its garage crosses the home lane at its garage's cell
    out = claim(1, 3, 8, ldir=0)
    out.into = 1
    _at(out, A_GARAGE, plm.row_t(3))
    assert claims.overlap(plm, out, down, sep) and claims.overlap(plm, down, out, sep)
    out.lo = 13
    out.hi = 15
    _at(out, A_GARAGE, plm.row_t(13))       # beyond the homing way's cells
    assert not claims.overlap(plm, out, down, sep)
    # two ways home share the home lane, two ways to rows the lane
    other = claim(1, 5, 7, ldir=1)
    other.lane = 1
    _at(other, -HOME, plm.row_t(7))
    assert claims.overlap(plm, down, other, sep)
    # a way home on the lane (a body on the home lane) crosses the home lane
    # at its end, its garage's cell
    inner = claim(1, 2, 6, ldir=1)
    _at(inner, 300, plm.row_t(6))
    assert claims.overlap(plm, inner, down, sep)        # garage cell 2 in 1..9
    inner.lo = 12
    inner.hi = 14
    inner.ldir = 0
    _at(inner, 300, plm.row_t(12))                      # home up to cell 14
    assert not claims.overlap(plm, inner, down, sep)
    # without a home lane every way is on the one lane
    assert claims.overlap(paper_map(), up, down, sep)


def test_a_robot_is_granted_its_way_past_one_homing_on_the_home_lane():
    # U at its gate in row 4 wants up the lane to row 14; D, with right of
    # way, holds its way home from row 11 down to its garage at cell 1. On
    # one lane U waits for all of D's way; with the home lane only while D
    # is still to cross the lane out of its row.
    for home, still_in_row, granted in ((HOME, False, 1), (HOME, True, 0), (0, False, 0)):
        w = World()
        u = w.add(0, 1, [(8000, y(14))], (A_GARAGE, y(6)), home_lane=home)
        w.add(1, 0, [(8000, y(11))], (A_GARAGE, y(1)), home_lane=home)
        fw = u.fw
        fw.s, fw.t = 300, fw.plm.row_t(4)
        fw.me.sides, fw.me.lo, fw.me.hi, fw.me.ldir, fw.me.into = 1, 4, 14, 0, 1
        fw.way_mm = 11500                       # (claims.way: 10 m up, out and in)
        _at(fw.me, 300, fw.plm.row_t(4))
        it = claim(1, 1, 11 if still_in_row else 9, ldir=1, held=1)
        it.robot, it.seq, it.state = 1, 1, 1
        it.lane = 1 if home else 0
        if still_in_row:
            _at(it, 300, fw.plm.row_t(11))
        else:
            _at(it, -HOME if home else -500, fw.plm.row_t(9))
        fw.peers.update(it, 0, fw.plm)
        fw.now = 0
        assert claims.free(fw) == granted, (home, still_in_row)


def test_a_body_on_the_home_lane_sends_the_way_home_by_the_lane():
    # a robot taken for dead on the home lane: the next robot to post its
    # way home moves it onto the lane, says so in its frame, posts anew
    w = World()
    me = w.add(0, 0, [(8000, y(12))], (A_GARAGE, y(2)), home_lane=HOME)
    w.add(1, 1, [(8000, y(15))], (A_GARAGE, y(3)), home_lane=HOME)
    fw = me.fw
    assert fw.home_out == 1 and claims.home_clear(fw)
    home = [k for k in range(len(fw.wk)) if fw.ws[k] == -HOME]
    assert home                                 # the way home on the home lane
    it = claim(0, 0, 0)
    it.robot, it.seq, it.state = 1, 1, 6        # homing ...
    _at(it, -HOME, fw.plm.row_t(7))             # ... on the home lane
    fw.peers.update(it, 0, fw.plm)
    fw.now = fw.cfg.gone_ms + 2000              # silent since: taken for dead
    assert not claims.home_clear(fw)
    fw._home_on_lane()
    assert fw.home_out == 0 and all(fw.ws[k] == -500 for k in home)
    assert -HOME not in fw.ws


def _heads(it, s, t):
    # the claimant's frame shows it driving to (s, t) (its path target)
    it.tx = s
    it.ty = t - 9000
    return it


def test_a_robot_out_towards_the_home_lane_claims_on_both_lanes():
    # Chaos 2026-12-25 (120 runs, run 17): a robot on the lane stepped out
    # onto the detour lane (0.75 m out, on top of the home lane) round a
    # robot coming the other way, within its claimed cells; one homing on
    # the home lane, deaf to it, came down the home lane into it. A way on
    # the lane whose robot stands or heads out there now counts as on both
    # lanes, over all its cells (where along them it stands out there is
    # not in its frame).
    plm = home_map()
    sep = 700
    up = claim(1, 16, 17, ldir=0)
    up.into = 1
    down = claim(1, 7, 20, ldir=1)          # homing down the home lane from row 20
    down.lane = 1
    _heads(_at(down, -HOME, plm.row_t(19)), -HOME, plm.row_t(7))
    _heads(_at(up, -500, plm.row_t(15)), -500, plm.row_t(17))
    assert not claims.overlap(plm, up, down, sep)       # on the lane: a corridor apart
    _heads(up, -1250, plm.row_t(15))                    # steps out (its first frame)
    assert claims.overlap(plm, up, down, sep) and claims.overlap(plm, down, up, sep)
    _heads(_at(up, -1250, plm.row_t(16)), -1250, plm.row_t(17))   # out there
    assert claims.overlap(plm, up, down, sep)
    _heads(_at(up, -550, plm.row_t(17)), -500, plm.row_t(17))     # back on the lane
    assert not claims.overlap(plm, up, down, sep)
    # out there, but its cells a corridor clear of the homing way's
    up.lo, up.hi = 2, 4
    _heads(_at(up, -1250, plm.row_t(2)), -1250, plm.row_t(4))
    down.lo = 7
    assert not claims.overlap(plm, up, down, sep)


def test_no_step_out_of_the_lane_onto_a_way_home_on_the_home_lane():
    # the other half of the rule: a robot on the lane that knows of a way on
    # the home lane near its cells (posted or held, heard or silent) does
    # not step out towards it: that way's grant counted on it staying in.
    w = World()
    me = w.add(1, 1, [(8000, y(17))], (A_GARAGE, y(6)), home_lane=HOME)
    w.add(3, 3, [(8000, y(19))], (A_GARAGE, y(3)), home_lane=HOME)
    fw = me.fw
    fw.s, fw.t = -500, fw.plm.row_t(15)
    fw.me.sides, fw.me.lo, fw.me.hi, fw.me.ldir = 1, 16, 17, 0
    fw.now = 1000
    it = claim(1, 7, 20, ldir=1, held=1)
    it.robot, it.seq, it.state, it.lane = 3, 1, 6, 1
    _heads(_at(it, -HOME, fw.plm.row_t(19)), -HOME, fw.plm.row_t(7))
    fw.peers.update(it, 0, fw.plm)
    assert claims.other_taken(fw)
    fw.now = 20000                          # silent since: it keeps its claim
    assert claims.other_taken(fw)
    fw.now = fw.cfg.gone_ms + 1000          # taken for dead: no longer binds
    assert not claims.other_taken(fw)
    fw.now = 1000
    it.held, it.seq = 0, 2                  # only posted: binds as well
    fw.peers.update(it, 1000, fw.plm)
    assert claims.other_taken(fw)
    it.lo = 1                               # its cells a corridor clear of mine
    it.hi, it.seq = 5, 3
    fw.peers.update(it, 1000, fw.plm)
    assert not claims.other_taken(fw)
    it.lo, it.hi, it.lane, it.seq = 7, 20, 0, 4     # on the lane: claims settle it
    fw.peers.update(it, 1000, fw.plm)
    assert not claims.other_taken(fw)


def _on_home_leg(fw):
    # put fw on a leg of its way home along the home lane, half way
    from firmware.plan import WP_LANE
    k = [i for i in range(1, len(fw.wk)) if fw.wk[i] == WP_LANE
         and fw.ws[i] == fw.ws[i - 1] == -HOME][0]
    fw.wi = k
    fw.s, fw.t = -HOME, (fw.wt[k - 1] + fw.wt[k]) // 2
    fw.now = 1000
    fw._claim()
    return k


def _oncoming(robot, s, t, seq=1):
    # a robot with right of way coming down the lane at (s, t)
    from firmware.itinerary import TRANSITION, DOWN
    it = Itinerary()
    it.robot, it.priority, it.seq = robot, 0, seq
    it.path_type, it.direction, it.state = TRANSITION, DOWN, 1
    return _heads(_at(it, s, t), s, t - 4000)


def test_a_robot_on_the_home_lane_detours_in_to_the_lane_only_where_it_is_free():
    # Its way is claimed on the home lane; the lane's traffic passes it a
    # corridor apart, so a robot coming down the lane is not in its way
    # (in chaos run 17 the homing robot "detoured" round one, as if on the
    # lane, and stepped back onto the lane, where it held no claim). One
    # coming down the home lane with right of way is (robots beyond each
    # other's peer tables, 32 robots on 64 rows): it steps in to the lane
    # round it -- unless a way on the lane is claimed near its cells.
    w = World()
    # (row 15 is left at its B end: home round the field's end below row 1,
    # then up the home lane to the garage)
    me = w.add(3, 3, [(8000, y(15))], (A_GARAGE, y(3)), home_lane=HOME)
    w.add(2, 0, [(8000, y(19))], (A_GARAGE, y(5)), home_lane=HOME)
    fw = me.fw
    k = _on_home_leg(fw)
    fw.me.sides, fw.me.lo, fw.me.hi, fw.me.ldir, fw.me.lane = 1, 1, 3, 0, 1
    assert fw.inward and fw._wp_on_home_lane(k) and not fw._wp_on_home_lane(1)
    fw.peers.update(_oncoming(2, -500, fw.t + 1000), 1000, fw.plm)     # on the lane
    fw._detour()
    assert fw.level == 0 and fw.counters.detour_4 == 0
    fw.peers.update(_oncoming(2, -HOME, fw.t + 1000, 2), 1000, fw.plm)  # on the home lane
    it = claim(1, 1, 4, ldir=0, held=1)     # a way on the lane near my cells
    it.robot, it.seq, it.state = 4, 1, 1
    _at(it, 300, fw.plm.row_t(1))
    fw.peers.update(it, 1000, fw.plm)
    fw._detour()
    assert fw.level == 0                    # not in to a way claimed on the lane
    it.lo, it.hi, it.seq = 8, 9, 2          # that way a corridor clear of mine
    _at(it, 300, fw.plm.row_t(8))
    fw.peers.update(it, 1000, fw.plm)
    fw._detour()
    assert fw.level == 1 and fw.counters.detour_4 == 1
    assert fw.goal_s == -500                # in, onto the lane


def test_a_robot_behind_a_body_on_the_home_lane_gets_round_it():
    # Kill chaos of 2026-12-25 with the home lane (seed 16): a robot
    # following another home on the home lane stood behind its body for
    # good when that one died there (no detours on the home lane then).
    w = World()
    lead = w.add(0, 0, [(9000, y(13)), (9000, y(14))], (A_GARAGE, y(2)), home_lane=HOME)
    back = w.add(1, 1, [(12000, y(15)), (12000, y(16))], (A_GARAGE, y(3)), home_lane=HOME)
    k = 0
    while not (lead.fw.state == 6 and abs(lead.x + HOME) < 30 and lead.y < -1000
               and back.fw.home_out and abs(back.x + HOME) < 30):
        w.step()
        k += 1
        assert k < 3000, "the two robots never homed one behind the other"
    w.reboot(lead, after_ms=10 ** 9)        # dies on the home lane, ahead of the other
    assert w.run(300, until=lambda w: w.home(back)), (back.x, back.y)
    assert w.min_dist >= 2 * RADIUS
    # round the body in on the lane: a detour in (the lane is free near
    # it), or else, once the body is taken for dead, its way home by the
    # lane from where it stands
    c = back.fw.counters
    assert (c.detour_4 >= 1 or back.fw.home_out == 0) and c.sprayed == 2


def test_a_robot_passes_one_coming_down_its_lane_on_the_home_lane():
    # Mine works rows 3, 4, 5: out of row 4 at its A end, up the lane into
    # row 5. The other, with right of way, comes down that lane from row 12
    # into row 2 just then. On the lane mine waits at its gate until the
    # other is a corridor past row 5; on the passing lane it goes out
    # there, waits for the other to pass and crosses in behind it.
    home = {}
    for passing in (False, True):
        w = World()
        me = w.add(0, 1, [(8000, y(j)) for j in (3, 4, 5)], (A_GARAGE, y(1)),
                   home_lane=HOME, passing=passing)
        w.add(1, 0, [(8000, y(12)), (8000, y(2))], (B_GARAGE, y(16)), start_ms=28000,
              home_lane=HOME, passing=passing)
        assert w.run(300, until=lambda w: w.home(me))
        home[passing] = w.now
        assert me.fw.counters.passes == (1 if passing else 0)
        out = [p for p in me.path if abs(p[0] + HOME) < 50 and y(4) < p[1] < y(5)]
        assert bool(out) == passing             # out on the home lane between rows 4 and 5
        clean(w)
    assert home[True] < home[False] - 5000, home


def test_a_robot_out_on_the_passing_lane_gets_round_a_body_at_its_crossing():
    # Chaos 2026-12-25 with the passing lane: the robot it waits for out
    # there dies on the lane at (or near) the cell where it crosses in.
    # Its body blocks that entry, so the row is entered from its other end
    # (type 1a for a body, counting where the body may have coasted to),
    # and the way there runs on along the home lane, not back in to the
    # lane beside the body.
    for above in (700, 0, -300):
        w = World()
        me = w.add(0, 1, [(8000, y(j)) for j in (3, 4, 5)], (A_GARAGE, y(1)), home_lane=HOME)
        other = w.add(1, 0, [(8000, y(12)), (8000, y(2))], (B_GARAGE, y(16)), start_ms=28000,
                      home_lane=HOME)
        k = 0
        while not (me.fw.outer and abs(me.x + HOME) < 30 and abs(other.x + 500) < 50
                   and other.y < y(5) + above):
            w.step()
            k += 1
            assert k < 3000, "never out on the passing lane with the other at its crossing"
        w.reboot(other, after_ms=10 ** 9)
        assert w.run(400, until=lambda w: w.home(me)), (above, me.x, me.y)
        assert me.fw.counters.sprayed == 3
        assert w.min_dist >= 2 * RADIUS
