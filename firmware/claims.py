"""Headland lane claims: the rule that keeps robots out of each other's way
between the rows (beyond the paper; see the README, "Coordination").

The drivable space outside the rows is two transit lanes, one per headland
side, each cut into lane cells, one per row end (cell j is the end of row j;
cell 0 lies beyond row 1, cells beyond `rows` past the last row). A robot
stops only in a *siding*: inside a row beyond the gate (far enough from the
row end that lane traffic passes it), or at its garage. To move from one
siding to the next it claims, in its itinerary frame, every lane cell of the
way (the sides it crosses and the cells lo..hi), and leaves the siding only
when the claim is granted:

1. Post the claim only when the next row is free for me (the paper's
   types 1a/1b: otherwise defer the row, or wait in the siding without a
   claim) and no robot ahead of me in my row will leave before me.
2. A posted claim is granted once every peer that could contest it has
   echoed it (`heard`: its frames carry my robot id and the seq of a frame
   of mine with the claim), and it has stood for `settle_ms` (a few
   frames), if no peer's claim overlaps it that is in use (held), or posted
   by a robot with right of way. A peer's echoing frame shows what it
   decided after hearing my claim, so two claims that overlap are never
   both granted, whatever the delay. Peers that cannot reach my cells
   before I am through need not echo; nor peers silent for longer than
   `Config.gone_ms`, taken for dead.
3. A held claim shrinks as the robot drives (it keeps only what lies ahead)
   and is released when the robot is in its next siding.
4. A silent peer keeps the claim it last sent: it runs these rules, so it
   cannot be beyond it (until it is taken for dead, `gone`: its body
   stays an obstacle for the motion checks, its claims no longer bind).

Two claims overlap when they share a side and their cell ranges come closer
than `sep` (a disc diameter plus margin) across the lane. All functions act
on the firmware object (as firmware/avoid.py does) and allocate nothing.
"""
from firmware.avoid import outranks
from firmware.itinerary import DONE
from firmware.fixed import hypot, scale
from firmware.plan import WP_ENTRY, WP_GARAGE, WP_SPRAY, side_of, lane_s, beyond, quarter_turns

_MAX_CELL = 255


def cell_lo(plm, t):
    """Lane cell at or below the field offset t (row j's end is cell j)."""
    c = t // plm.spacing + 1
    return 0 if c < 0 else (_MAX_CELL if c > _MAX_CELL else c)


def cell_hi(plm, t):
    """Lane cell at or above the field offset t."""
    c = -((-t) // plm.spacing) + 1
    return 0 if c < 0 else (_MAX_CELL if c > _MAX_CELL else c)


def cell_t(plm, c):
    return (c - 1) * plm.spacing


def _iv(plm, it, side):
    # Is a range of cells claimed in `it` on `side`? Its lo, hi into _r.
    sd = it.sides
    if not (sd & (1 << side)):
        return False
    if sd != 3:
        _r[0] = it.lo
        _r[1] = it.hi
        return True
    # A crossing: both ranges run to the corner it goes round (ldir: 0
    # beyond the last row, 1 before the first); lo is side A's far end,
    # hi side B's.
    c = it.lo if side == 0 else it.hi
    corner = plm.rows + 1 if it.ldir == 0 else 0
    _r[0] = c if c < corner else corner
    _r[1] = corner if c < corner else c
    return True


_r = [0, 0, 0, 0]       # cell ranges: _iv's, and the first one's in overlap


def overlap(plm, a, b, sep):
    """Do the claims in itineraries a and b share a side, on which their
    cell ranges come closer than sep (mm) across the lane?"""
    return _side_overlap(plm, a, b, sep, 0) or _side_overlap(plm, a, b, sep, 1)


def _side_overlap(plm, a, b, sep, side):
    if not _iv(plm, a, side):
        return False
    _r[2] = _r[0]
    _r[3] = _r[1]
    if not _iv(plm, b, side):
        return False
    if not _near(plm, sep):
        return False
    if _one_lane(plm, a, b):
        return True
    _q[0] = side
    _q[1] = sep
    if _off(plm, a) or _off(plm, b):
        return True
    return _crosses(plm, a, 0) or _crosses(plm, b, 2)


def _near(plm, sep):
    # the ranges in _r[0..1] and _r[2..3] come closer than sep
    return (cell_t(plm, _r[2]) - cell_t(plm, _r[1]) < sep
            and cell_t(plm, _r[0]) - cell_t(plm, _r[3]) < sep)


_q = [0, 0]             # _side_overlap's side and sep, for _crosses


def _one_lane(plm, a, b):
    # Are both ways on one lane? A way on the home lane says so in its
    # frame (`lane`); a crossing round a field's end counts as on both.
    return not plm.home_lane or a.sides == 3 or b.sides == 3 or a.lane == b.lane


def _crosses(plm, it, k):
    # One way on the home lane, one on the lane (a's cells in _r[2..3], b's
    # in _r[0..1]): they meet only where one crosses the other's lane --
    # where its robot stands, while it is yet to cross out of its row onto
    # the home lane (one on the lane out there counts wholly, _off), and at
    # the end of its way if that lies across the other lane (a way home on
    # the lane ends at a garage beyond the home lane). Does `it` cross at a
    # cell of _r[k..k+1] (within sep)?
    if _yet(plm, it) and _in(plm, it.hi if it.ldir else it.lo, k):
        return True
    return it.lane == it.into and _in(plm, it.lo if it.ldir else it.hi, k)


def _off(plm, it):
    # A way on the lane whose robot stands, or heads, within sep of the
    # home lane (a detour steps out onto it; a robot leaving its garage
    # crosses it) counts as on both lanes, all of it: where along its cells
    # it will stand out there is not in its frame. So does a way on the
    # home lane whose robot, out of its row, heads within sep of the lane
    # (a detour in to the lane; one crossing the lane out of its row heads
    # for the home lane).
    if not it.lane:
        return (_out_of(plm, it.x, it.y) > plm.home_lane - _q[1]
                or _out_of(plm, it.tx, it.ty) > plm.home_lane - _q[1])
    return _out_of(plm, it.x, it.y) > 0 and _out_of(plm, it.tx, it.ty) < plm.lane + _q[1]


def _out_of(plm, x, y):
    # mm beyond the row ends on side _q[0]
    d = plm.s_of(x, y)
    return -d if _q[0] == 0 else d - plm.length


def _in(plm, c, k):
    t = cell_t(plm, c)
    return cell_t(plm, _r[k]) - t < _q[1] and t - cell_t(plm, _r[k + 1]) < _q[1]


def _yet(plm, it):
    # on the home lane: until a corridor beyond the lane (a way on the
    # lane that is out there counts as on both lanes, _off)
    return it.lane and _out_of(plm, it.x, it.y) < plm.lane + _q[1]


def other_taken(fw):
    """Does a peer's way on the other lane (the home lane; from the home
    lane, the lane) -- posted or held, a silent peer's too -- come within a
    corridor of my claimed cells on my side? Then I do not step out
    towards it (a detour): its grant counted on my staying on my lane, or
    will see me out there (_off)."""
    p = fw.peers
    for i in range(p.n):
        if not (p.away(i, fw.now) or p.gone(i, fw.now)) and _other_near(fw, p.its[i]):
            fw.conflict_peer = p.its[i].robot
            return True
    return False


def _other_near(fw, it):
    # `it` claims a way on the other lane than mine, near my cells on my side
    side = side_of(fw.plm, fw.s)
    lane = 0 if fw.inward else 1
    return (it.sides and it.lane == lane and it.state != DONE and _iv(fw.plm, it, side)
            and _mine(fw, side))


def _mine(fw, side):
    # my cells on `side` come within a corridor of the range in _r (no
    # claim: all of the lane is mine to fear)
    _r[2] = _r[0]
    _r[3] = _r[1]
    if not _iv(fw.plm, fw.me, side):
        return not fw.me.sides
    return _near(fw.plm, fw.corridor)


def home_clear(fw):
    """Is the home lane free of bodies taken for dead (on my garage's
    side)? A robot takes its way home on the lane when it is not: a body on
    the home lane would wall it in (it cannot detour round it on a lane its
    claim does not hold). Decided when the way home is posted, and said in
    its frame (`lane`), so every robot knows which lane the claim is on."""
    return not _dead_on_lane(fw, _home_side(fw), None)


def walled(fw, end_t):
    """Does a body taken for dead stand on the home lane ahead of me on my
    way along it to end_t (or within a corridor beyond)?"""
    return _dead_on_lane(fw, _home_side(fw), end_t)


def _dead_on_lane(fw, side, end_t):
    # a body taken for dead within a corridor of the home lane on `side`
    # (with end_t, only one ahead of me on my way along it to end_t)
    for i in range(fw.peers.n):
        if _dead_at(fw, i, side, end_t):
            return True
    return False


def _dead_at(fw, i, side, end_t):
    p = fw.peers
    if not (p.gone(i, fw.now) and _home_lane_near(fw, side, p.s[i])):
        return False
    return end_t is None or _before(fw, p.t[i], end_t)


def _before(fw, t, end_t):
    # t lies ahead of me on my way along the lane to end_t (or within a
    # corridor beyond it)
    a = t - fw.t
    e = end_t - fw.t
    if e < 0:
        a = -a
        e = -e
    return 0 < a < e + fw.corridor


def _home_side(fw):
    # the side whose home lane I mean: my garage's, or on the passing lane
    # the one I am on
    return side_of(fw.plm, fw.s if fw.outer else fw.gs)


def _home_lane_near(fw, side, s):
    # s lies within a corridor of the home lane on `side`
    return abs(s - lane_s(fw.plm, side, fw.cfg.home_lane)) < fw.corridor


def way(fw, i):
    """The claim for the route from where I am through waypoint i onwards,
    up to the next row entry or the garage, into fw.me (sides, lo, hi,
    ldir), and into fw.way_mm how far I drive until I am in my next siding
    (past the gate of my row, or of my garage's spur), with its corners and
    the margins for hold-ups on it (claims._first). Returns the row the way
    ends in (0: the garage)."""
    side = side_of(fw.plm, fw.s)
    _w[4] = 1 << side
    _w[2 * side] = _w[2 * side + 1] = fw.t
    _w[5] = fw.t
    _w[6] = 0
    _w[7] = fw.s
    _w[8] = fw.t
    _w[9] = _w[10] = 0
    # in a row I face its exit already; from the garage or the lane I may
    # have to turn round first
    _w[11] = 0 if in_row(fw) else 2
    n = len(fw.wk)
    if fw.sided:
        _step(fw.tmp_s, fw.t)       # in from the home lane first
    while i < n:
        _take(fw, i)
        k = fw.wk[i]
        if k == WP_ENTRY:
            _end(fw, fw.gate + _hold_ups(fw, i))
            fw.me.into = 1
            fw.me.lane = fw.outer
            fw.me.dside = side_of(fw.plm, fw.ws[i])
            return fw.wr[i]
        if k == WP_GARAGE:
            _home_leg(fw, i)
            break
        i += 1
    _end(fw, fw.news_mm)      # (no row to enter, so no spray on the way)
    fw.me.into = 0
    fw.me.lane = fw.home_out
    fw.me.dside = side_of(fw.plm, fw.gs)
    return 0


def _hold_ups(fw, i):
    # the margin for hold-ups on a way that ends at row entry i: the news
    # about me (twice the delay designed for), and a spray if my first one
    # in the row is short of its gate (then I spray on the claimed way;
    # a spray beyond the gate is in my siding and holds up nobody)
    k = i + 1
    if k < len(fw.wk) and fw.wk[k] == WP_SPRAY and _short_of_gate(fw, fw.ws[i], fw.ws[k]):
        return fw.first_mm
    return fw.news_mm


def _short_of_gate(fw, entry, s):
    # a point at s in a row entered at s = entry lies short of its gate
    if side_of(fw.plm, entry) == 0:
        return s < fw.gate
    return s > fw.plm.length - fw.gate


def _home_leg(fw, i):
    # the way home counts only up to the garage spur's gate
    _w[6] -= spur(fw, fw.ws[i])


def _end(fw, margin):
    # the claim from _w into fw.me, and the way with its corners and margin
    # into fw.way_mm (apart from way: small frames stay off the heap on
    # MicroPython)
    _set(fw)
    _w[6] += _w[11] * fw.turn_mm
    fw.way_mm = _w[6] + margin


def spur(fw, gs):
    """How far a garage at s = gs lies beyond its spur's gate: the part of
    the way home that is a corridor or more out from the lane, where lane
    traffic passes a corridor apart (a siding, as a row beyond its gate).
    0 for a garage nearer the lane than that."""
    plm = fw.plm
    side = side_of(plm, gs)
    out = lane_s(plm, side, fw.cfg.home_lane if fw.home_out else fw.cfg.lane_offset) - gs
    if side:
        out = -out
    out -= fw.corridor
    return out if out > 0 else 0


def in_spur(fw):
    """On the way into my garage, past its spur's gate."""
    return fw.wk[fw.wi] == WP_GARAGE and spur(fw, fw.s) > 0


def _take(fw, i):
    # waypoint i into _w: its side, and its t into that side's range
    _step(fw.ws[i], fw.wt[i])
    side = side_of(fw.plm, fw.ws[i])
    t = fw.wt[i]
    if not (_w[4] & (1 << side)):
        _w[4] |= 1 << side
        _w[2 * side] = _w[2 * side + 1] = t
    elif t < _w[2 * side]:
        _w[2 * side] = t
    elif t > _w[2 * side + 1]:
        _w[2 * side + 1] = t


def _step(s, t):
    # the way goes on to (s, t): its length, the point reached, last t
    d = hypot(s - _w[7], t - _w[8])
    if d > 0:
        _w[6] += d
        _corner(scale(16000, s - _w[7], d), scale(16000, t - _w[8], d))
    _w[7] = s
    _w[8] = t
    _w[5] = t


def _corner(us, ut):
    # a leg in direction (us, ut) (14-bit unit vector) after the last one:
    # its turns in place, as the planner counts them
    _w[11] += quarter_turns(_w[9], _w[10], us, ut)
    _w[9] = us
    _w[10] = ut


def _set(fw):
    # _w into the claim of fw.me
    plm = fw.plm
    m = fw.me
    m.sides = _w[4]
    if m.sides != 3:
        side = m.sides >> 1
        m.ldir = 1 if _w[5] < fw.t else 0
        m.lo = cell_lo(plm, _w[2 * side])
        m.hi = cell_hi(plm, _w[2 * side + 1])
        return
    # a crossing, round the field's end beyond the last row or before the
    # first: each side's range from its far end to that corner
    top = _w[1] > plm.row_t(plm.rows) or _w[3] > plm.row_t(plm.rows)
    m.ldir = 0 if top else 1
    m.lo = cell_lo(plm, _w[0]) if top else cell_hi(plm, _w[1])
    m.hi = cell_lo(plm, _w[2]) if top else cell_hi(plm, _w[3])


# way(): A's lo, hi, B's lo, hi (mm), sides, last t, the way's length (mm),
# the point it has reached, the last leg's direction, quarter turns
_w = [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]


def free(fw):
    """1: no peer holds a claim overlapping mine, and no peer with right of
    way has posted one (silent peers count with their last claim). 2: the
    only such claims are held ones that lie ahead of me on the lane my way
    ends on, far enough that I gain a row's pitch driving up to them:
    granted, my claim yields to them (I stop short of their cells, `hold`).
    0: neither. (A way on the passing lane: _free_out.)"""
    if fw.outer:
        return _free_out(fw)
    y = 1
    for i in range(fw.peers.n):
        if _contests(fw, i):
            fw.conflict_peer = fw.peers.its[i].robot
            if not _yieldable(fw, i):
                return 0
            y = 2
    return y


def _waits(fw, i):
    # Peer i's claim yields, and it has no right of way over me: I do not
    # yield to it (nor wait out on the passing lane for it). A robot waits
    # on its way only for a claim that yields to nobody, or for one of a
    # robot with right of way: along any chain of such waits the priority
    # rises, and it ends at a robot that drives on -- no two robots stop
    # for each other, nor any ring of them.
    return fw.peers.its[i].yields and not outranks(fw, i)


def _yieldable(fw, i):
    # (A claim that yields: _waits.) A crossing yields only on its far side.
    it = fw.peers.its[i]
    if not it.held or _waits(fw, i) or not _iv(fw.plm, it, fw.me.dside):
        return False
    if fw.me.sides == 3 and _side_overlap(fw.plm, fw.me, it, fw.corridor, 1 - fw.me.dside):
        return False
    return _gain(fw, _hold_t(fw, it)) >= fw.plm.spacing


def _gain(fw, h):
    # how far I get on my way before the hold point h
    t0 = _corner_t(fw) if fw.me.sides == 3 else fw.t
    return h - t0 if hold_dir(fw) == 0 else t0 - h


def hold_dir(fw):
    """My way along the lane it ends on (0 up, 1 down); a crossing comes
    down from the corner beyond the last row, up from the one before the
    first."""
    return fw.me.ldir if fw.me.sides != 3 else 1 - fw.me.ldir


def _hold_t(fw, it):
    # the t on the lane my way ends on, short of the cells `it` claims
    # there by a corridor and the safe distance (its robot at the end of
    # its way does not see me within that: it is not held up by me)
    _iv(fw.plm, it, fw.me.dside)
    if hold_dir(fw) == 0:
        return cell_t(fw.plm, _r[0]) - fw.hold_mm
    return cell_t(fw.plm, _r[1]) + fw.hold_mm


def hold(fw):
    """My claim yields: is a held claim that does not yield itself still
    overlapping it on that lane? Then fw.hold_t is the t I drive no
    further than there. (On the passing lane: is a held way on the lane
    over the cell where I cross into my next row? Then I wait out there.)"""
    if fw.outer:
        return _hold_out(fw)
    p = fw.peers
    found = False
    for i in range(p.n):
        if _binds(fw, i):
            h = _hold_t(fw, p.its[i])     # (its cells into _r, for _behind)
            if _behind(fw):
                continue
            if not found or (h < fw.hold_t if hold_dir(fw) == 0 else h > fw.hold_t):
                fw.hold_t = h
                fw.conflict_peer = p.its[i].robot
                found = True
    return found


# -- the passing lane -----------------------------------------------------------
# With a home lane, a way from one row to the next on the same side may run
# out on the home lane (fw.outer; `lane` set in its frame, `into` too). It
# crosses the lane twice: out of my row, and into the next one. The lane's
# traffic passes it a corridor apart everywhere else, so a way on the lane
# contests it only at those two cells (_crosses counts them for every
# other robot: such a way is never granted over them while mine is held).


def _free_out(fw):
    # A way on the lane that contests mine only where I cross it: out of my
    # row, cleared if I am out across it before its robot can get there;
    # into my next one, if it is held (I wait out on the home lane while it
    # covers that cell, _hold_out). Any other contest: not free. Granted, a
    # way on the passing lane always yields (2): it waits for ways on the
    # lane, so none may wait for it.
    for i in range(fw.peers.n):
        if _contests(fw, i) and not _crossing(fw, i):
            fw.conflict_peer = fw.peers.its[i].robot
            return 0
    return 2


def _crossing(fw, i):
    it = fw.peers.its[i]
    if it.lane or it.sides == 3 or not it.into or not _iv(fw.plm, it, fw.me.sides >> 1):
        return False
    _q[0] = fw.me.sides >> 1
    _q[1] = fw.corridor
    if _off(fw.plm, it):
        return False            # (out there on the home lane itself)
    if _in(fw.plm, _cross_end(fw.me), 0) and (not it.held or _waits(fw, i)):
        return False
    return not _in(fw.plm, _cross_start(fw.me), 0) or _out_first(fw, i)


def _cross_start(it):
    return it.hi if it.ldir else it.lo


def _cross_end(it):
    return it.lo if it.ldir else it.hi


def _out_first(fw, i):
    # I am out across the lane onto the home lane before peer i can be
    # within a corridor of where I cross it, even at full speed from where
    # it may be by now; with a turn and the news about me (twice the delay
    # designed for) to spare
    _m[0] = _m[1] = fw.t
    d = _dist_to(fw, i, fw.me.sides >> 1) - fw.corridor - _drift(fw, i)
    return d > abs(fw.s - lane_s(fw.plm, fw.me.sides >> 1, fw.cfg.home_lane)) + _spare(fw)


def _spare(fw):
    return fw.turn_mm + fw.news_mm


def _hold_out(fw):
    p = fw.peers
    for i in range(p.n):
        if _binds_out(fw, i):
            fw.conflict_peer = p.its[i].robot
            return True
    return False


def _binds_out(fw, i):
    # A held way on the lane (or round the field's end) over the cell where
    # I cross into my next row, whose robot may be within a corridor of it
    # before I am in, past the gate. (A way on the home lane is not: the
    # only one held with mine follows me there.)
    p = fw.peers
    if p.away(i, fw.now) or p.gone(i, fw.now):
        return False
    it = p.its[i]
    if it.state == DONE or not it.held or (it.lane and it.sides != 3) or _waits(fw, i):
        return False
    if not _iv(fw.plm, it, fw.me.sides >> 1):
        return False
    _q[1] = fw.corridor
    return _in(fw.plm, _cross_end(fw.me), 0) and not _in_first(fw, i)


def _in_first(fw, i):
    _m[0] = _m[1] = cell_t(fw.plm, _cross_end(fw.me))
    d = _dist_to(fw, i, fw.me.sides >> 1) - fw.corridor - _drift(fw, i)
    return d > _in_mm(fw) + _spare(fw) + fw.turn_mm


def _in_mm(fw):
    # my way from here into my next row, past its gate
    e = 0 if fw.me.sides == 1 else fw.plm.length
    return abs(fw.t - _m[0]) + abs(fw.s - e) + fw.gate


def worth_passing(fw):
    """Would I wait on the lane for longer than the passing lane costs (out
    to the home lane and back, and a turn)? The wait: until the last robot
    whose claim contests mine is a corridor past my cells, driving on at
    full speed from where it was heard."""
    w = 0
    for i in range(fw.peers.n):
        if _contests(fw, i):
            d = _clear_mm(fw, i)
            if d > w:
                w = d
    return w > 2 * (fw.cfg.home_lane - fw.cfg.lane_offset) + fw.turn_mm


def _clear_mm(fw, i):
    it = fw.peers.its[i]
    _iv(fw.plm, fw.me, fw.me.sides >> 1)
    if it.ldir:
        return fw.peers.t[i] - cell_t(fw.plm, _r[0]) + fw.corridor
    return cell_t(fw.plm, _r[1]) + fw.corridor - fw.peers.t[i]


def lane_clear(fw):
    """No robot taken for dead stands within a corridor of the home lane
    on my side (a way on the passing lane could not get round it)."""
    return not _dead_on_lane(fw, side_of(fw.plm, fw.s), None)


def beyond_lane(fw):
    """A corridor or more beyond the lane, out in the headland on my side:
    the lane's traffic passes me."""
    return beyond(fw.plm, fw.s) >= fw.cfg.lane_offset + fw.corridor


def _behind(fw):
    # The cells _hold_t measured (in _r) reach back to where I am on that
    # lane: a robot coming behind me, which follows me (its motion check
    # keeps it there), not one I can stop short of. (A claim I yielded to
    # lay ahead when granted, and only shrinks away from me.)
    if side_of(fw.plm, fw.s) != fw.me.dside:
        return False
    if hold_dir(fw) == 0:
        return cell_t(fw.plm, _r[0]) <= fw.t
    return cell_t(fw.plm, _r[1]) >= fw.t


def _binds(fw, i):
    p = fw.peers
    if p.away(i, fw.now) or p.gone(i, fw.now):
        return False
    it = p.its[i]
    if it.state == DONE or not it.held or _waits(fw, i):
        return False
    return (_side_overlap(fw.plm, fw.me, it, fw.corridor, fw.me.dside)
            and not _follow(fw, i))


def heard(fw):
    """Every peer that could contest my posted claim has echoed it (rule
    5: a robot that cannot tell whether it is heard claims nothing)."""
    p = fw.peers
    crowd = p.crowd()
    for i in range(p.n):
        if not p.acked[i] and _must_echo(fw, i, crowd):
            fw.conflict_peer = p.its[i].robot
            return False
    return True


def _must_echo(fw, i, crowd):
    # A peer keeps the nearest robots it hears (firmware/peers.py); with my
    # table full to Chebyshev distance `crowd`, one nearer than half of it
    # has fewer than a full table of robots nearer to it than I am, so it
    # keeps me and can echo. Beyond that it may not know me (more robots
    # within reach than a table holds: outside the envelope).
    p = fw.peers
    if p.away(i, fw.now) or p.gone(i, fw.now) or p.its[i].state == DONE:
        return False
    if 2 * p.cheb(i) >= crowd:
        return False
    return not _first(fw, i)


def _contests(fw, i):
    if fw.peers.away(i, fw.now) or fw.peers.gone(i, fw.now):
        return False
    it = fw.peers.its[i]
    if it.state == DONE or not it.sides:
        return False
    if not overlap(fw.plm, fw.me, it, fw.corridor) or _follow(fw, i):
        return False
    if fw.sided and _walled_behind(fw, i):
        return False
    if not (it.held or outranks(fw, i)):
        return False
    return not _first(fw, i)


def _walled_behind(fw, i):
    # Stepping in from the home lane past a body on it (fw.sided): a robot
    # behind me on the home lane going my way cannot get past me, nor past
    # the body, to where my way runs or crosses the home lane.
    it = fw.peers.its[i]
    return (it.lane and it.sides == fw.me.sides and it.ldir == fw.me.ldir
            and _home_lane_near(fw, _home_side(fw), fw.peers.s[i])
            and _ahead(fw, i, fw.t, fw.me.ldir) <= -fw.corridor)


def _first(fw, i):
    # Am I through the cells I claim before peer i can be near them, even
    # driving straight there at full speed from where it may be by now?
    # My way into my next siding with its turns (fw.way_mm), and a margin
    # for hold-ups on it (a spray ahead of me at the row entry; the news
    # about me getting to the peer, twice the delay designed for).
    # (Tick functions here stay small: MicroPython puts a call frame of
    # more than about 11 words of locals and stack on the heap.)
    d = _least(_dist(fw, i, 0), _dist(fw, i, 1)) - fw.corridor - _drift(fw, i)
    return d > fw.way_mm


def _drift(fw, i):
    # how far peer i may have driven since the frame I have of it
    return fw.cfg.speed * fw.peers.info_age(i, fw.now) // 1000


def _dist(fw, i, side):
    # at least the mm peer i drives to my claimed cells on `side` (a lane
    # segment), from where it was last heard
    if not _iv(fw.plm, fw.me, side):
        return 0x3fffffff
    _m[0] = cell_t(fw.plm, _r[0])
    _m[1] = cell_t(fw.plm, _r[1])
    return _dist_to(fw, i, side)


def _dist_to(fw, i, side):
    # at least the mm peer i drives to the stretch _m[0].._m[1] of the lane
    # on `side`
    s = fw.peers.s[i]
    return _reach(fw, s if side == 0 else fw.plm.length - s, fw.peers.t[i])


def _reach(fw, u, t):
    # At least how far a robot at (u, t) drives to my lane from _m[0] to _m[1]
    # (u: mm from their side's row ends, inwards). Beside the crop it goes
    # straight; from a row only out by its end (or the far end and all the
    # way back); from elsewhere round the field's end before the first row
    # or beyond the last: no robot drives across the crop rows.
    if u <= 0:
        return _seg(fw, u, t)
    _m[2] = u
    _m[3] = t
    if u <= fw.plm.length and _beside_rows(fw, t):
        return _from_row(fw)
    return _least(_round(fw, 1), _round(fw, 0))


def _beside_rows(fw, t):
    half = fw.plm.spacing >> 1
    return -half < t < fw.plm.row_t(fw.plm.rows) + half


def _from_row(fw):
    # out of the row by its near end, or by the far one and all the way back
    return _least(_m[2] + _seg(fw, 0, _m[3]), 2 * fw.plm.length - _m[2])


def _round(fw, below):
    # from (_m[2], _m[3]) to the row ends' line beyond the corner before the
    # first row (below) or beyond the last, then to my cells (each part at
    # least its straight distance)
    half = fw.plm.spacing >> 1
    if below:
        c = -half
        return hypot(_m[2], _past(_m[3], c)) + _lane_leg(fw, _past(_m[0], c))
    c = fw.plm.row_t(fw.plm.rows) + half
    return hypot(_m[2], _past(c, _m[3])) + _lane_leg(fw, _past(c, _m[1]))


def _lane_leg(fw, d):
    return hypot(fw.cfg.lane_offset, d)


def _past(a, b):
    return a - b if a > b else 0


def _least(a, b):
    return a if a < b else b


def _seg(fw, u, t):
    # straight from (u, t) to my lane from _m[0] to _m[1]
    return hypot(u + fw.cfg.lane_offset, _out(t, _m[0], _m[1]))


_m = [0, 0, 0, 0]   # the lane stretch (t, mm) _reach measures to, and its point (u, t)


def _out(t, lo, hi):
    # how far t lies outside lo..hi
    return lo - t if t < lo else (t - hi if t > hi else 0)


def _follow(fw, i):
    # Same-way traffic shares the lane (the paper's type 3): I may go
    # behind a robot that is already on the lane ahead of me going my way
    # (it never waits for me; where it stops, I stop behind it), also round
    # a corner behind a robot crossing there before me; and a robot behind
    # me that has not left its siding yet may follow me. Never in front of
    # a robot that is moving towards me.
    it = fw.peers.its[i]
    if not it.held:
        return (fw.me.sides != 3 and it.sides == fw.me.sides and it.ldir == fw.me.ldir
                and _ahead(fw, i, fw.t, fw.me.ldir) <= -fw.corridor)
    if _in_crop_s(fw, fw.peers.s[i]) and not _in_strip(fw, fw.peers.t[i]):
        # Not on a lane: one turning into its row ahead of me is left
        # behind as on the lane; one coming out may come out any time, so
        # only behind me, late enough.
        if fw.me.sides == 3 or it.sides == 3 or it.sides != fw.me.sides:
            return False
        if _entering(fw, i):
            return it.ldir == fw.me.ldir and _ahead(fw, i, fw.t, it.ldir) >= fw.corridor
        return _comes_after(fw, i)
    if it.sides == 3:
        # (ldir names the corner; the same way round it: to the same side)
        return (fw.me.sides == 3 and it.ldir == fw.me.ldir and it.dside == fw.me.dside
                and _crossing_ahead(fw, i))
    if side_of(fw.plm, fw.peers.s[i]) != it.sides >> 1:
        return False            # (the peer's one side: the lane it is on)
    if fw.me.sides != 3:
        return (fw.me.sides == it.sides and it.ldir == fw.me.ldir
                and _ahead(fw, i, fw.t, it.ldir) >= fw.corridor) or _comes_after(fw, i)
    if it.sides >> 1 == side_of(fw.plm, fw.s):
        # on my side, towards the corner (0 up for the top one, 1 down)
        return it.ldir == fw.me.ldir and _ahead(fw, i, fw.t, it.ldir) >= fw.corridor
    # on the far side, from the corner on, or still in my corner's strip on
    # its way there (its claim keeps only the far side by then)
    if it.ldir == fw.me.ldir:
        return False
    if _in_my_strip(fw, fw.peers.t[i]):
        return side_of(fw.plm, fw.peers.ts[i]) != side_of(fw.plm, fw.s)
    return _ahead(fw, i, _corner_t(fw), it.ldir) >= fw.corridor


def _comes_after(fw, i):
    # Peer i comes my way along my lane from behind where I join it (on
    # the lane, out of a row, or crossing onto it round the corner behind
    # me), so far back that I am on the lane a corridor ahead of it before
    # it can get there, even at full speed from where it may be by now: it
    # follows me (its motion check keeps it behind me, type 3), as I may
    # follow it.
    return _comes_my_way(fw, i) and _far_behind(fw, i)


def _comes_my_way(fw, i):
    it = fw.peers.its[i]
    if it.sides == 3:
        return it.dside == fw.me.sides >> 1 and it.ldir != fw.me.ldir
    return (it.sides == fw.me.sides and it.ldir == fw.me.ldir
            and _ahead(fw, i, fw.t, it.ldir) <= -fw.corridor)


def _far_behind(fw, i):
    _m[0] = _m[1] = fw.t
    d = _dist_to(fw, i, fw.me.sides >> 1) - _drift(fw, i)
    return d > _onto_lane(fw) + fw.corridor + fw.news_mm


def _onto_lane(fw):
    # my way from where I am onto my lane
    e = fw.s - lane_s(fw.plm, fw.me.sides >> 1, fw.cfg.lane_offset)
    return e if e >= 0 else -e


def _entering(fw, i):
    # peer i drives into the crop (its announced point lies deeper in)
    p = fw.peers
    d = p.ts[i] - p.s[i]
    return d > 0 if side_of(fw.plm, p.s[i]) == 0 else d < 0


def _ahead(fw, i, t, d):
    # mm peer i is ahead of the lane point t on the way d (0 up, 1 down)
    a = fw.peers.t[i] - t
    return -a if d else a


def _corner_t(fw):
    # t of the corner my crossing goes round (beyond the last row, or the first)
    return cell_t(fw.plm, fw.plm.rows + 1 if fw.me.ldir == 0 else 0)


def _in_strip(fw, t):
    # beyond the outer rows, where crossings go round the field
    half = fw.plm.spacing >> 1
    return t < -half or t > fw.plm.row_t(fw.plm.rows) + half


def _in_my_strip(fw, t):
    # in the strip round the corner my crossing takes
    half = fw.plm.spacing >> 1
    if fw.me.ldir == 0:
        return t > fw.plm.row_t(fw.plm.rows) + half
    return t < -half


def _crossing_ahead(fw, i):
    # Peer i crosses round my corner too: is it ahead of me on the way?
    # On my side it is nearer the corner; in the strip it drives away from
    # my side (its announced point lies on the other side).
    p = fw.peers
    if _in_strip(fw, p.t[i]):
        return side_of(fw.plm, p.ts[i]) != side_of(fw.plm, fw.s)
    if side_of(fw.plm, p.s[i]) != side_of(fw.plm, fw.s):
        return False            # coming round from the other side
    return _ahead(fw, i, fw.t, fw.me.ldir) >= fw.corridor


def _in_crop_s(fw, s):
    return 0 <= s <= fw.plm.length


def in_row(fw):
    """Am I inside the crop's rows (between the row ends, on a row line)?"""
    plm = fw.plm
    half = plm.spacing >> 1
    return (0 <= fw.s <= plm.length and -half < fw.t < plm.row_t(plm.rows) + half)


def _exit_b(fw):
    # my way out of the row is by its B end
    return 2 * fw.ws[fw.wi] > fw.plm.length


def ahead_in_row(fw):
    """A peer in my row between me and the end I leave by: it leaves
    first (I post no claim before it has gone)."""
    tr = fw.plm.row_t(fw.plm.row_of_t(fw.t))
    for i in range(fw.peers.n):
        if _ahead_in(fw, i, tr):
            return True
    return False


def _ahead_in(fw, i, tr):
    p = fw.peers
    if p.away(i, fw.now):
        return False
    d = p.t[i] - tr
    if d >= fw.plm.spacing >> 1 or d <= -(fw.plm.spacing >> 1) or p.its[i].state == DONE:
        return False
    if p.s[i] < 0 or p.s[i] > fw.plm.length:
        return False
    return (p.s[i] > fw.s) if _exit_b(fw) else (p.s[i] < fw.s)


def gate_s(fw):
    """s of the gate of the row end I leave by (the siding's edge)."""
    if _exit_b(fw):
        return fw.plm.length - fw.gate
    return fw.gate


def at_gate(fw):
    """At (or beyond) the gate of the row end I leave by."""
    g = gate_s(fw)
    if _exit_b(fw):
        return fw.s >= g - fw.cfg.arrive_mm
    return fw.s <= g + fw.cfg.arrive_mm


def past_entry_gate(fw):
    """In my row, beyond the gate of the end I entered by."""
    if fw.direction == 0:       # A_TO_B
        return fw.s >= fw.gate
    return fw.s <= fw.plm.length - fw.gate
