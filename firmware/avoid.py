"""Conflict classification and the rules of Algorithm 3 (Xu et al. 2024, 2.2).

All functions read the firmware's own state (position in field coordinates,
current row, direction, priority) and its peer table, and return a conflict
code; the state machine in firmware/robot.py acts on it. Allocation-free.

Conflict types (paper Section 2.2):
  1a  a peer works in the row I am about to enter, in the other direction:
      I give the row up (defer it), whatever the priorities.
  1b  a peer heads for the same row from the other end: the lower priority
      (higher number) gives it up. A silent peer's claim always wins.
  2   working path, same direction: I stop while the robot ahead is closer
      than the safe distance (e.g. while it sprays), and go on after.
  3   transition path, same direction: as 2, also while it turns into a row.
  4   transition path, opposite directions: the lower priority shifts its
      transition segment sideways into the headland (a detour) and re-joins
      when the other has passed; a third robot detours around the detour.
Beyond the paper: every motion stops while any robot (heard or silent) is in
the corridor ahead within the safe distance (OTHER, e.g. crossing traffic at
a row end), and a peer in my own row coming the other way (HEAD_ON, possible
only if frames were lost) stops both.
"""
from firmware.fixed import hypot, ms_at, scale
from firmware.itinerary import (WORKING, TRANSITION, SPRAYING, WAITING, DETOUR, DONE,
                                NO_FIX, UP)
from firmware.plan import A_TO_B, B_TO_A, SIDE_A

NONE = 0
C1A = 1
C1B = 2
C2 = 3
C3 = 4
C4 = 5        # waiting while a lower-priority robot detours out of my way
OTHER = 6
HEAD_ON = 7
CLAIM = 8     # waiting in a siding for a lane claim (firmware/claims.py)


def outranks(fw, i):
    """True if peer i has right of way over me (lower number wins, then id)."""
    p = fw.peers.its[i]
    if p.priority != fw.cfg.priority:
        return p.priority < fw.cfg.priority
    return p.robot < fw.cfg.robot


def _peer_entry_dir(fw, i):
    # A peer on a transition path enters its row from the side its claimed
    # way ends on (a crossing ends on the other side), else from the side
    # it is on.
    p = fw.peers.its[i]
    if p.into and p.sides:
        return A_TO_B if p.dside == 0 else B_TO_A
    return A_TO_B if 2 * fw.peers.s[i] < fw.plm.length else B_TO_A


def row_conflict(fw):
    """Type 1 for entering row fw.want_row in direction fw.want_dir:
    NONE, C1A or C1B."""
    # (small functions: MicroPython heap-allocates large call frames)
    for i in range(fw.peers.n):
        c = _row_peer(fw, i)
        if c:
            return c
    return NONE


def _row_peer(fw, i):
    if fw.peers.away(i, fw.now):
        return NONE
    if fw.peers.gone(i, fw.now):
        # a robot taken for dead is no traffic, only an obstacle: one deep
        # in the row is met by the motion check and left behind by turning
        # back (firmware/robot.py); one at the end I would enter by makes
        # the row one to enter from its other end, as type 1a does
        if _blocks_entry(fw, i):
            fw.conflict_peer = fw.peers.its[i].robot
            return C1A
        return NONE
    p = fw.peers.its[i]
    if p.state == DONE:
        return NONE
    if p.jc == fw.want_row:
        if p.path_type == WORKING:
            if p.direction == fw.want_dir:
                return NONE
            fw.conflict_peer = p.robot
            return C1A
        if _peer_entry_dir(fw, i) != fw.want_dir:
            return _type_1b(fw, i)
    # a peer still in its row with a claim that ends in the row I want
    if (p.into and p.sides and dest_row(fw.plm, p) == fw.want_row
            and (A_TO_B if p.dside == 0 else B_TO_A) != fw.want_dir):
        return _type_1b(fw, i)
    return NONE


def row_waitable(fw):
    """May I wait in my siding for row fw.want_row to be free? Yes if every
    robot that makes it not free goes on without waiting for me: it has
    right of way, or it has posted the claim it leaves by, or it is heard
    working its way (not waiting). A robot waiting for a row stands still
    and claims nothing, so in a cycle of such waits every robot would wait
    for one that outranks it: none forms. Never for a body taken for dead."""
    for i in range(fw.peers.n):
        if _row_peer(fw, i) and not _goes_on(fw, i):
            return False
    return True


def row_left(fw):
    """Is every robot that makes row fw.want_row not free for me leaving it:
    done in it, with the claim it leaves by posted? (Without lane claims it
    would be gone already: the paper's type 1a is for a row still being
    worked.) Then I wait in my siding, claiming nothing, for it to go."""
    for i in range(fw.peers.n):
        if _row_peer(fw, i) and not _leaving(fw, i):
            return False
    return True


def clear_ms(fw):
    """Method adaptive: how long until the robots that make row
    fw.want_row not free for me are out of it by my end (type 1a: they
    work it towards me), from their itineraries: their way to that end at
    my speed, a spray if one sprays or has its next target ahead in the
    row, and a corridor to clear the end. A lower bound (a peer's later
    targets are not in its frames): Firmware._wait_cheaper caps the wait."""
    w = 0
    for i in range(fw.peers.n):
        ms = _clear_peer(fw, i)
        if ms > w:
            w = ms
    return w


def _clear_peer(fw, i):
    if not _row_peer(fw, i):
        return 0
    end = 0 if fw.want_dir == A_TO_B else fw.plm.length
    d = fw.peers.s[i] - end
    d = -d if d < 0 else d
    if d > fw.plm.length:
        d = fw.plm.length           # (a peer reported beyond the row)
    ms = ms_at(d + fw.corridor, fw.cfg.speed)
    if fw.peers.its[i].state == SPRAYING or _target_ahead(fw, i, end):
        ms += fw.cfg.spray_ms
    return ms


def _target_ahead(fw, i, end):
    # is peer i's next target in the row I want, between it and `end`?
    p = fw.peers.its[i]
    if fw.plm.nearest_row(p.tx, p.ty) != fw.want_row:
        return False
    ts = fw.plm.s_of(p.tx, p.ty)
    s = fw.peers.s[i]
    return (end <= ts and ts <= s) or (s <= ts and ts <= end)


def _leaving(fw, i):
    # (a claim that ends in the row is the way in, not out)
    p = fw.peers.its[i]
    if not p.sides or p.path_type != WORKING or p.jc != fw.want_row:
        return False
    return not (p.into and dest_row(fw.plm, p) == fw.want_row) and not fw.peers.gone(i, fw.now)


def _goes_on(fw, i):
    p = fw.peers
    if p.gone(i, fw.now):
        return False
    if outranks(fw, i) or p.its[i].sides:
        return True
    return p.its[i].state != WAITING and not p.silent(i, fw.now, fw.cfg.peer_timeout_ms)


def _blocks_entry(fw, i):
    # peer i's body stands in the way into row want_row by its entry end
    # for want_dir (in the row's end or in the lane before it): where it
    # was last heard, or where it may have coasted to (the motion check
    # stops me for either; a body found by one and not the other kept a
    # robot at a row's end for good)
    p = fw.peers
    if _at_entry(fw, p.s[i], p.t[i]):
        return True
    return _along_way(fw, i, _coast(fw)) and _at_entry(fw, _p[0], _p[1])


def _at_entry(fw, s, t):
    dt = t - fw.plm.row_t(fw.want_row)
    if dt >= fw.corridor or dt <= -fw.corridor:
        return False
    d = s if fw.want_dir == A_TO_B else fw.plm.length - s
    return -(fw.cfg.lane_offset + fw.corridor) < d < fw.gate + fw.corridor


def exit_dead(fw):
    """Does a body taken for dead stand ahead of me in my row, or block the
    end of it I leave by? (Stopped behind others, I am in a dead end.)"""
    fw.want_row = fw.plm.row_of_t(fw.t)
    fw.want_dir = B_TO_A if fw.direction == A_TO_B else A_TO_B
    for i in range(fw.peers.n):
        if fw.peers.gone(i, fw.now) and (_blocks_entry(fw, i) or _dead_ahead_in(fw, i)):
            return True
    return False


def _dead_ahead_in(fw, i):
    p = fw.peers
    d = p.t[i] - fw.plm.row_t(fw.want_row)
    if not (-(fw.plm.spacing >> 1) < d < fw.plm.spacing >> 1):
        return False
    return p.s[i] > fw.s if fw.direction == A_TO_B else p.s[i] < fw.s


def followed(fw):
    """Is a robot behind me in my row working it my way, or on its way
    into it behind me? (Turning back, I would meet it head-on; one working
    it the other way I would follow out.)"""
    row = fw.plm.row_of_t(fw.t)
    for i in range(fw.peers.n):
        if _behind_in(fw, i, row):
            return True
    return False


def _behind_in(fw, i, row):
    p = fw.peers
    if p.away(i, fw.now) or p.gone(i, fw.now) or p.its[i].state == DONE:
        return False
    d = p.t[i] - fw.plm.row_t(row)
    if -(fw.plm.spacing >> 1) < d < fw.plm.spacing >> 1 and 0 <= p.s[i] <= fw.plm.length:
        if p.its[i].direction != fw.direction:
            return False
    elif p.its[i].jc != row:
        return False
    return p.s[i] < fw.s if fw.direction == A_TO_B else p.s[i] > fw.s


def dest_row(plm, it):
    """The row the lane claim in itinerary `it` ends in (it.into is set):
    the cell at the end of its way, on the side it ends on."""
    if it.sides != 3:
        return it.hi if it.ldir == 0 else it.lo
    return it.lo if it.dside == 0 else it.hi


def _type_1b(fw, i):
    p = fw.peers.its[i]
    # Type 1b by priority, as the paper, between robots that are only
    # heading for the row; a lane claim in use (held) beats one that is not.
    if not fw.peers.silent(i, fw.now, fw.cfg.peer_timeout_ms):
        if fw.me.held and not p.held:
            return NONE
        if p.held and not fw.me.held:
            fw.conflict_peer = p.robot
            return C1B
    if outranks(fw, i) or fw.peers.silent(i, fw.now, fw.cfg.peer_timeout_ms):
        fw.conflict_peer = p.robot
        return C1B
    return NONE


def _rel(fw, i):
    # Peer i relative to me (see _rel_at), at its reported position.
    return _rel_at(fw, fw.peers.s[i], fw.peers.t[i])


def _rel_at(fw, s, t):
    # The point (s, t) relative to me, in my direction of motion (Q10 unit
    # us, ut): fw.along (mm ahead) and fw.lat (mm to the side, >= 0).
    # False if far. The point is kept in fw.ps, fw.pt.
    rs = s - fw.s
    rt = t - fw.t
    far = fw.reach
    if rs > far or rs < -far or rt > far or rt < -far:
        return False
    fw.ps = s
    fw.pt = t
    fw.along = (rs * fw.us + rt * fw.ut) >> 10
    lat = (rt * fw.us - rs * fw.ut) >> 10
    fw.lat = lat if lat >= 0 else -lat
    return True


def blocked(fw):
    """Code of the first peer in my corridor ahead within the safe distance:
    where it was when it sent its last frame, or -- if that frame is older
    than a tick -- as far along its announced way as it could have driven
    since (its speed times the frame's age)."""
    peers = fw.peers
    for i in range(peers.n):
        if peers.away(i, fw.now):
            continue
        if _in_way(fw, i) if _rel(fw, i) else False:
            return _block(fw, i)
        if _moved(fw, i) and _in_way(fw, i):
            return _block(fw, i)
    return NONE


def _block(fw, i):
    fw.conflict_peer = fw.peers.its[i].robot
    fw.block_i = i
    return _kind(fw, i)


def _in_way(fw, i):
    # The point _rel_at placed: in my corridor ahead within the safe
    # distance. A robot that is done never moves again, nor one taken for
    # dead: it is in my way only if my disc, driving on to my goal, would
    # touch it.
    if fw.along <= 0 or fw.along >= fw.cfg.safe_distance or fw.lat >= fw.corridor:
        return False
    if fw.peers.its[i].state == DONE or fw.peers.gone(i, fw.now):
        if fw.along <= fw.dgoal:
            return fw.lat < fw.parked_gap
        return hypot(fw.ps - fw.goal_s, fw.pt - fw.goal_t) < fw.parked_gap
    return not (fw.along > fw.dgoal and _clear_of_goal(fw))


def _moved(fw, i):
    # Where peer i may be by now, if its news is old: _rel_at of that point,
    # `e` mm along its announced way (not beyond the point it announced).
    if fw.peers.gone(i, fw.now):
        return _ahead_of(fw, i, _coast(fw))     # where a dead body may stand
    e = fw.peers.info_age(i, fw.now) - fw.cfg.tick_ms
    if e <= 0 or fw.peers.its[i].state == DONE:
        return False
    if e > 2 * fw.cfg.peer_timeout_ms:
        e = 2 * fw.cfg.peer_timeout_ms
    return _ahead_of(fw, i, fw.cfg.speed * e // 1000)


def _coast(fw):
    # A dead robot's body drove on after its last frame: through that tick
    # and its fix's age, then until its motor watchdog stopped it. It stands
    # between its last position and this far along its announced way.
    return fw.cfg.speed * (fw.cfg.coast_ms + 2 * fw.cfg.tick_ms) // 1000


def coast_end(fw, i):
    """s of the farthest point a dead peer i may have coasted to."""
    return _p[0] if _along_way(fw, i, _coast(fw)) else fw.peers.s[i]


def _ahead_of(fw, i, e):
    return _along_way(fw, i, e) and _rel_at(fw, _p[0], _p[1])


def _along_way(fw, i, e):
    # The point e mm along peer i's announced way into _p; False if it
    # announces no way. Not beyond the point it announced by more than a
    # coast: a robot brakes onto that point tick by tick, but one that
    # stopped ticking (killed, restarted, frozen) drove on with its last
    # command until its motor watchdog stopped it (chaos run 185 of
    # 2026-12-24: a body 0.1 m past its goal, and a robot stepping back into
    # the lane from a detour round it, onto where it stood).
    p = fw.peers
    d = hypot(p.ts[i] - p.s[i], p.tt[i] - p.t[i])
    if d <= fw.cfg.arrive_mm:
        return False
    # (d + _coast twice, not a local: one more word would put this frame,
    # and its callers', on the heap; tests/fw/test_frames.py)
    if e > d + _coast(fw):
        e = d + _coast(fw)
    _p[0] = p.s[i] + scale(e, p.ts[i] - p.s[i], d)
    _p[1] = p.t[i] + scale(e, p.tt[i] - p.t[i], d)
    return True


_p = [0, 0]         # the point _along_way found (s, t)


def _clear_of_goal(fw):
    # A peer beyond the point I drive to is in my way only if it is near
    # that point: I stop there.
    return hypot(fw.ps - fw.goal_s, fw.pt - fw.goal_t) >= fw.corridor


def yield_to(fw):
    """Slot of a peer with right of way whose way I am in, or -1. A robot
    stuck for long (fw.humble) makes room for any robot whose way it is in,
    even one that follows it: a wait cycle of several robots has no pair
    that blocks each other, and the lowest priority turns humble first."""
    for i in range(fw.peers.n):
        if (fw.humble or outranks(fw, i)) and mutual(fw, i):
            return i
    return -1


def mutual(fw, i):
    """Am I in the way of peer i too (ahead of it, in its corridor, within the
    safe distance, as it drives towards the point it announces)? Two robots
    that block each other wait for ever unless one of them backs off."""
    if fw.peers.away(i, fw.now):
        return False
    if not _peer_dir(fw, i):
        return False
    # a robot following me (same way, within 60 degrees) is not helped by
    # my making room: I lead it
    if fw.us * fw.pus + fw.ut * fw.put > 524288 and not fw.humble:
        return False
    rs = fw.s - fw.peers.s[i]
    rt = fw.t - fw.peers.t[i]
    along = (rs * fw.pus + rt * fw.put) >> 10
    lat = (rt * fw.pus - rs * fw.put) >> 10
    if lat < 0:
        lat = -lat
    return 0 < along < fw.cfg.safe_distance and lat < fw.corridor


def _peer_dir(fw, i):
    # Q10 unit direction of peer i's motion into fw.pus, fw.put
    ds = fw.peers.ts[i] - fw.peers.s[i]
    dt = fw.peers.tt[i] - fw.peers.t[i]
    d = hypot(ds, dt)
    if d <= fw.cfg.arrive_mm:
        return False
    fw.pus = scale(1024, ds, d)
    fw.put = scale(1024, dt, d)
    return True


def _kind(fw, i):
    p = fw.peers.its[i]
    if fw.path_type == WORKING:
        if p.path_type == WORKING and p.jc == fw.row:
            return C2 if p.direction == fw.direction else HEAD_ON
        return OTHER
    if p.path_type == TRANSITION:
        if p.direction == fw.direction or p.state == WAITING or p.state == SPRAYING:
            return C3
        return C4
    return OTHER


def detour_level(fw):
    """Type 4: the lane level (0 = base lane) I must drive on to let the
    oncoming robots pass. Oncoming = ahead in my lane, on a transition path
    the other way, with right of way (or silent: it may never move)."""
    need = 0
    for i in range(fw.peers.n):
        lvl = _detour_need(fw, i)
        if lvl > need:
            need = lvl
            fw.detour_peer = fw.peers.its[i].robot
    return need


def _detour_need(fw, i):
    # 1 + the lane level of peer i if it is in my way, else 0
    if fw.peers.away(i, fw.now):
        return 0
    if not fw.peers.silent(i, fw.now, fw.cfg.peer_timeout_ms):
        p = fw.peers.its[i]
        if p.path_type != TRANSITION or p.state == NO_FIX or not outranks(fw, i):
            return 0
        if not _oncoming(fw, i):
            return 0
    need = _need_at(fw, _rel(fw, i))
    # I pass all of where it may be by now (a dead body: where it may have
    # coasted to) before I step back
    far = _need_at(fw, _moved(fw, i))
    return far if far > need else need


def _need_at(fw, near):
    # 1 + the lane level of the point _rel_at placed, if it is in my way.
    # Only points on my lane or between me and the base lane are in the
    # way; the lane beyond the outermost one of them is free.
    if not near or fw.along <= -fw.corridor or fw.along >= fw.detour_distance:
        return 0
    lvl = _lane_level(fw, fw.ps)
    if lvl < 0 and _outwards(fw, fw.ps) > -fw.corridor:
        # short of my lane towards the row ends, but in my corridor (a body
        # stopped at a row end): the motion check stops me there as on the
        # lane itself, so I go round it one lane out
        lvl = 0
    if lvl < 0 or lvl > fw.level:
        return 0
    return lvl + 1


def _oncoming(fw, i):
    # The peer travels the lane towards me: its lane direction is opposite
    # to mine and it drives along the lane, or steps sideways within it
    # (a detour). A robot leaving the lane (into a row, to its garage) is
    # not oncoming.
    p = fw.peers.its[i]
    if (p.direction == UP) == (fw.ut > 0):
        return False
    dt = fw.peers.tt[i] - fw.peers.t[i]
    ds = fw.peers.ts[i] - fw.peers.s[i]
    if (dt if dt >= 0 else -dt) > (ds if ds >= 0 else -ds):
        return True
    return p.state == DETOUR or _lane_level(fw, fw.peers.s[i]) > 0


def _lane_level(fw, s):
    # Which lane (0 = base, 1.. = detour lanes outward; on the home lane,
    # 1 = the lane, inward) the point s is on.
    return (_outwards(fw, s) + (fw.lane_step >> 1)) // fw.lane_step


def _outwards(fw, s):
    # mm from my base lane outwards (into the headland; from the home lane,
    # inwards) to s
    d = fw.lane_base - s if fw.side == SIDE_A else s - fw.lane_base
    return -d if fw.inward else d

