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
from firmware.fixed import hypot
from firmware.plan import WP_ENTRY, WP_GARAGE, side_of, lane_s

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
    return (cell_t(plm, _r[2]) - cell_t(plm, _r[1]) < sep
            and cell_t(plm, _r[0]) - cell_t(plm, _r[3]) < sep)


def way(fw, i):
    """The claim for the route from where I am through waypoint i onwards,
    up to the next row entry or the garage, into fw.me (sides, lo, hi,
    ldir). Returns the row the way ends in (0: the garage)."""
    side = side_of(fw.plm, fw.s)
    _w[4] = 1 << side
    _w[2 * side] = _w[2 * side + 1] = fw.t
    _w[5] = fw.t
    _w[6] = 0
    _w[7] = fw.s
    _w[8] = fw.t
    n = len(fw.wk)
    while i < n:
        _take(fw, i)
        k = fw.wk[i]
        if k == WP_ENTRY:
            _set(fw)
            fw.way_mm = _w[6]
            fw.me.into = 1
            fw.me.dside = side_of(fw.plm, fw.ws[i])
            return fw.wr[i]
        if k == WP_GARAGE:
            break
        i += 1
    _set(fw)
    fw.way_mm = _w[6]
    fw.me.into = 0
    fw.me.dside = side_of(fw.plm, fw.gs)
    return 0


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
    _w[6] += hypot(s - _w[7], t - _w[8])
    _w[7] = s
    _w[8] = t
    _w[5] = t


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


# way(): A's lo, hi, B's lo, hi (mm), sides, last t, the way's length (mm)
# and the point it has reached
_w = [0, 0, 0, 0, 0, 0, 0, 0, 0]


def free(fw):
    """No peer holds a claim overlapping mine, and no peer with right of
    way has posted one. Silent peers count with their last claim."""
    for i in range(fw.peers.n):
        if _contests(fw, i):
            fw.conflict_peer = fw.peers.its[i].robot
            return False
    return True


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
    if not (it.held or outranks(fw, i)):
        return False
    return not _first(fw, i)


def _first(fw, i):
    # Am I through the cells I claim before peer i can be near them, even
    # driving straight there at full speed from where it may be by now?
    # My way (fw.way_mm, then into my row past its gate), with a margin for
    # hold-ups on it (a spray ahead of me at the row entry, and the news
    # about me getting to the peer, twice the delay designed for).
    d = _dist(fw, i, 0)
    e = _dist(fw, i, 1)
    if e < d:
        d = e
    d -= fw.corridor + fw.cfg.speed * fw.peers.info_age(i, fw.now) // 1000
    return d > fw.way_mm + fw.gate + fw.first_mm


def _dist(fw, i, side):
    # at least the mm peer i drives to my claimed cells on `side` (a lane
    # segment), from where it was last heard
    if not _iv(fw.plm, fw.me, side):
        return 0x3fffffff
    _m[0] = cell_t(fw.plm, _r[0])
    _m[1] = cell_t(fw.plm, _r[1])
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
    half = fw.plm.spacing >> 1
    top = fw.plm.row_t(fw.plm.rows) + half
    if -half < t < top and u <= fw.plm.length:
        a = u + _seg(fw, 0, t)
        b = 2 * fw.plm.length - u
        return a if a < b else b
    a = _round(fw, u, t, -half, 1)
    b = _round(fw, u, t, top, 0)
    return a if a < b else b


def _round(fw, u, t, c, below):
    # to the row ends' line beyond the corner at c, then to my cells (each
    # part at least its straight distance)
    lo = _m[0]
    hi = _m[1]
    if below:
        return hypot(u, t - c if t > c else 0) + hypot(fw.cfg.lane_offset, lo - c if lo > c else 0)
    return hypot(u, c - t if t < c else 0) + hypot(fw.cfg.lane_offset, c - hi if hi < c else 0)


def _seg(fw, u, t):
    # straight from (u, t) to my lane from _m[0] to _m[1]
    return hypot(u + fw.cfg.lane_offset, _out(t, _m[0], _m[1]))


_m = [0, 0]         # the lane stretch (t, mm) _reach measures to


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
    it = fw.peers.its[i]
    side = fw.me.sides >> 1
    if it.sides == 3:
        if it.dside != side or it.ldir == fw.me.ldir:
            return False
    elif (it.sides != fw.me.sides or it.ldir != fw.me.ldir
          or _ahead(fw, i, fw.t, it.ldir) > -fw.corridor):
        return False
    _m[0] = _m[1] = fw.t
    s = fw.peers.s[i]
    d = _reach(fw, s if side == 0 else fw.plm.length - s, fw.peers.t[i])
    d -= fw.cfg.speed * fw.peers.info_age(i, fw.now) // 1000
    e = fw.s - lane_s(fw.plm, side, fw.cfg.lane_offset)
    return d > (e if e >= 0 else -e) + fw.corridor + fw.news_mm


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
