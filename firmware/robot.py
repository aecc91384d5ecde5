"""The robot firmware: configuration and the periodic control tick.

`Firmware.tick(now_ms)` is the whole control loop of one robot: read GNSS
and radio through the HAL, follow the route (garage -> transition -> row ->
spray stops -> ... -> garage -> done), apply the avoidance rules of
firmware/avoid.py, command the motors and broadcast the itinerary. The tick
allocates nothing in steady state; re-planning (deferring a row) allocates.

HAL (duck-typed): hal.gnss.read_into(buf) -> n, hal.radio.send(buf, n),
hal.radio.recv_into(buf) -> n (0 = nothing pending),
hal.motors.command(vx_mm_s, vy_mm_s, spray). Units: mm, ms, mm/s.
Optional: hal.nvs, a small non-volatile store (a flash page on a board):
hal.nvs.read_into(buf) -> n (0 = never written), hal.nvs.write(buf, n)
(the whole record, replacing the last). A HAL without nvs works as before,
but a reboot then forgets what was sprayed.

Booting (a cold start, or a restart mid-field after a crash or power loss)
-------------------------------------------------------------------------
What survives a reboot: only the NVS record, and it holds only which of
this robot's targets are sprayed. The firmware does not trust anything else
it might have stored (row, direction, deferrals, peers): the world moved on
while it was down, and GNSS and the radio say where it and its peers are now.

    NVS record (7 + ceil(targets / 8) bytes, all big-endian):
    [0]      record version (1)
    [1:3]    mission id: CRC-16 of robot id, target count and every target's
             x, y (int32 each): a record of another mission is not ours
    [3:5]    target count
    [5:-2]   bitmask: bit (i & 7) of byte 5 + i // 8 = target i (config
             order) sprayed
    [-2:]    CRC-16/CCITT of every byte before (a torn or worn write fails)

The record is written (whole, allocation-free) only when a spray completes,
a few times a minute at most: at the tick that sends the spray command that
completes the spray time, so that a reboot can neither skip a target nor
spray it twice (the spray is counted done with the command that finishes
it). A record that is unreadable, torn or of another mission is ignored
(`nvs_rejected`) and the robot starts afresh, spraying everything again:
spraying twice is the safe failure, skipping a plant is not. The record is
kept after DONE: a finished robot that reboots stays done (a new mission
with the same targets must start with an erased store).

On the first good fix the firmware checks where it is. At its garage
(within a radius) it runs the plan made at boot: the targets not yet
sprayed, from the garage. Anywhere else it is a restart mid-field
(`resumed`): it stands still for peer_timeout_ms, listening to the radio
and announcing where it is, so that its peer table holds every robot in
range before it moves (peers accept its frames again although its seq
restarted: see firmware/peers.py). Then it plans from where it stands:
- In or beside the crop, between the row ends (the zone where _may_move
  allows motion only along the rows) it leaves the row it is in along the
  row line only, never across the crop. Direction: that of any peer
  claiming the row (two robots in a row always go the same way, rule 1),
  else the way with more of the row's remaining targets ahead, else
  towards the nearer end. It sprays the targets ahead on the way; the
  rest of the plan starts from the lane at that end.
- In the headland it plans the transition as usual, from where it is.
The remaining rows are worked from the end of their range nearer to the
robot (plan.resume_path), and the route ends at the garage, as always.
"""
from firmware import avoid, claims, takeover
from firmware.crc import crc16, crc16_byte, INIT as CRC_INIT
from firmware.fixed import mulq, hypot, put32, scale
from firmware.gnss import NmeaReader
from firmware.itinerary import (Itinerary, encode_into, decode_into, MAX_FRAME,
                                WORKING, TRANSITION, UP, DOWN, GARAGE, TO_ROW,
                                IN_ROW, SPRAYING, WAITING, DETOUR, HOMING, DONE,
                                NO_FIX)
from firmware.peers import PeerTable, age
from firmware.plan import lane_offset as default_lane
from firmware.plan import (A_TO_B, B_TO_A, LocalPath, defer_row, garage_path,
                           move_row, route, route_ms,
                           side_of, lane_s, entry_side, beyond,
                           resume_path, row_exit, row_work,
                           WP_LANE, WP_ENTRY, WP_SPRAY, WP_EXIT, WP_OUT,
                           WP_GARAGE, SIDE_A, SIDE_B)

_RX_PER_TICK = 32       # frames drained per tick at most (bounded work)
_NVS_VERSION = 2
_NVS_HEAD = 5           # version, mission id (2), target count (2); the bitmask follows,
_BODIES = 4             # then this many silent robots (id or 0xFF; x, y, tx, ty: 4 bytes each)
_BODY = 17
# A target this little behind a rebooted robot in its row is the one it was
# spraying when it went down (its stop is within arrive_mm; GNSS noise adds
# a few cm): it is sprayed again from there, driving back along the row line.
_BACK_MM = 100


def _put(d, key, v):
    if key in d:
        d[key].append(v)
    else:
        d[key] = [v]


def mission_id(robot, targets):
    """CRC-16 of the robot id, the number of targets and each target's x, y
    (int32, big-endian): which mission an NVS record belongs to."""
    n = len(targets)
    c = crc16_byte(CRC_INIT, robot & 0xff)
    c = crc16_byte(c, (n >> 8) & 0xff)
    c = crc16_byte(c, n & 0xff)
    for p in targets:
        for v in (int(p[0]), int(p[1])):
            c = crc16_byte(c, (v >> 24) & 0xff)
            c = crc16_byte(c, (v >> 16) & 0xff)
            c = crc16_byte(c, (v >> 8) & 0xff)
            c = crc16_byte(c, v & 0xff)
    return c


class Config:
    def __init__(self, robot, priority, plm, frame, targets, garage, speed=500,
                 safe_distance=1000, spray_ms=3000, tick_ms=100, radius=300,
                 headland=2000, peer_timeout_ms=1000, avoid=True,
                 lane_offset=None, detour_step=None, detour_distance=None,
                 fix_timeout_ms=None, arrive_mm=20, max_peers=16,
                 first_direction=None, max_delay_ms=1000, settle_ms=None,
                 lane_claims=True, radio_range_mm=0, gone_ms=30000, coast_ms=300,
                 adaptive=False, turn_ms=0, mission=None, owners=None, fleet=0,
                 takeover_ms=0, home_lane=0, passing=True):
        self.robot = robot
        self.priority = priority
        self.plm = plm
        self.frame = frame                  # a LocalFrame (GNSS -> local mm)
        self.targets = targets              # [(x_mm, y_mm), ...] to spray
        self.garage = garage                # (x_mm, y_mm): start and end
        self.speed = speed
        self.safe_distance = safe_distance
        self.spray_ms = spray_ms
        self.tick_ms = tick_ms
        self.radius = radius
        self.headland = headland
        self.peer_timeout_ms = peer_timeout_ms
        self.avoid = avoid                  # False: method "none" (no rules)
        # The lane runs outside the crop (disc clear of the row ends); detour
        # lanes lie further out, one disc diameter plus margin apart.
        self.lane_offset = lane_offset if lane_offset else default_lane(radius)
        # the lane robots on their way home take (plan.home_lane; the same
        # for the whole fleet, so every robot knows which lane a claim is on)
        self.home_lane = home_lane
        plm.lane = self.lane_offset
        plm.home_lane = home_lane
        # With a home lane, a way from one row to the next on the same side
        # whose lane is taken (a robot coming the other way) may run out on
        # the home lane instead: the passing lane (claims.py, README "The
        # passing lane")
        self.passing = bool(passing and home_lane)
        self.detour_step = detour_step if detour_step else max(
            2 * radius + radius // 2, (headland - self.lane_offset) // 2)
        self.detour_distance = detour_distance if detour_distance else 2 * safe_distance
        self.fix_timeout_ms = fix_timeout_ms if fix_timeout_ms else 3 * tick_ms
        self.arrive_mm = arrive_mm
        self.max_peers = max_peers
        # Radio delay the time margins are designed for (a claim I am
        # through before a peer can get there; when to post a claim).
        self.max_delay_ms = max_delay_ms
        # A posted claim is granted once every peer that could contest it
        # has echoed it and it has stood for settle_ms (firmware/claims.py).
        self.settle_ms = settle_ms if settle_ms is not None else 3 * tick_ms
        # A peer silent for longer is taken for dead: its claims no longer
        # bind and it is not asked to echo (its body stays an obstacle).
        # Cut-offs shorter than this are inside the safety envelope.
        self.gone_ms = gone_ms
        # How long a body drives on after its firmware's last command (the
        # motor watchdog): a dead robot's body may stand that far, plus a
        # tick and its fix's age, beyond where its last frame put it.
        self.coast_ms = coast_ms
        # False: no lane claims, only the fall-backs underneath them (the
        # paper's types 3 and 4 where robots meet in a lane; for tests of
        # those and for comparison)
        self.lane_claims = lane_claims
        # The range the radio is built for (0: every robot on the field is
        # in range). A peer that falls silent at the edge of it has driven
        # out of range: it is not kept (firmware/peers.py).
        self.radio_range_mm = radio_range_mm
        # The first row is entered from the garage's side of the field.
        if first_direction is None:
            gs = plm.s_of(garage[0], garage[1])
            first_direction = A_TO_B if 2 * gs < plm.length else B_TO_A
        self.first_direction = first_direction
        # Method `adaptive` (beyond the paper): at a type-1a conflict wait
        # for the row to clear when that is expected to cost less than
        # deferring it, and put a deferred row where it lengthens the route
        # least. turn_ms: the body's time for a quarter turn in place (the
        # planner's cost of a corner).
        self.adaptive = adaptive
        self.turn_ms = turn_ms
        # The whole mission (firmware/takeover.py): every target (world mm)
        # and its owner; `targets` are mine among them. fleet: robots 0 ..
        # fleet - 1. takeover_ms: a robot silent so long within range has
        # its targets taken over (0: never).
        self.mission = mission if mission is not None else targets
        self.owners = owners if owners is not None else [robot] * len(self.mission)
        self.fleet = fleet if fleet else max([robot] + list(self.owners)) + 1
        self.takeover_ms = takeover_ms


class Counters:
    """Decisions by conflict type (events, not ticks) and I/O counts."""
    NAMES = ("defer_1a", "defer_1b", "wait_1", "stop_2", "stop_3", "yield_4",
             "detour_4", "stop_other", "head_on", "back_off", "vo_adjust", "no_fix",
             "replans",
             "sprayed", "frames_tx", "frames_rx", "frames_rejected",
             "frames_old", "peers_dropped", "nmea_rejected",
             # booting: restarts away from the garage; targets the NVS record
             # said were sprayed; records refused; records written
             "resumed", "nvs_restored", "nvs_rejected", "nvs_writes",
             # lane claims granted; waits for one in a siding; GNSS fixes
             # repeated with an old time; far peers replaced by nearer ones
             "claims", "claim_wait", "fixes_stale", "peers_evicted",
             # targets given up: a dead body stands where they are sprayed from
             "given_up",
             # takeover (firmware/takeover.py): targets of silent robots that
             # came to me
             "taken_over",
             # ... and of mine that others took while I was cut off (rule 2)
             "given_away",
             # ways to my next row moved out onto the passing lane
             "passes",
             # not a count: the robot the last avoidance decision was about
             # (-1: none or many), so the sim's event can name it
             "peer")

    def __init__(self):
        for name in self.NAMES:
            setattr(self, name, 0)
        self.peer = -1

    def count_stop(self, code, peer):
        # one event per stop, by the avoid code that caused it
        self.peer = peer
        if code == avoid.C1A or code == avoid.C1B:
            self.wait_1 += 1
        elif code == avoid.C2:
            self.stop_2 += 1
        elif code == avoid.C3:
            self.stop_3 += 1
        elif code == avoid.C4:
            self.yield_4 += 1
        elif code == avoid.HEAD_ON:
            self.head_on += 1
        elif code == avoid.CLAIM:
            self.claim_wait += 1
        else:
            self.stop_other += 1

    def as_dict(self):
        return dict((name, getattr(self, name)) for name in self.NAMES)


class Firmware:
    def __init__(self, config, hal):
        c = config
        self.cfg = c
        self.hal = hal
        self.plm = c.plm
        self.frame = c.frame
        self.counters = Counters()
        self.reader = NmeaReader()
        # a peer last heard this near the edge of the radio's range, and
        # silent since, has left it: a second of driving, plus GNSS noise
        self.peers = PeerTable(c.max_peers, c.peer_timeout_ms, c.radio_range_mm,
                               c.speed + c.radius, c.robot, c.gone_ms)
        self.me = Itinerary()
        self.me.robot = c.robot
        self.me.priority = c.priority
        self.rx = Itinerary()
        self.nmea = bytearray(512)
        self.rxbuf = bytearray(MAX_FRAME + 16)
        self.txbuf = bytearray(MAX_FRAME)
        # geometry derived once
        self.corridor = 2 * c.radius + c.radius // 3
        self.parked_gap = 2 * c.radius + c.radius // 12    # clearance from a robot that is done
        self.reach = c.safe_distance + c.detour_distance + self.corridor
        self.detour_distance = c.detour_distance
        self.step = c.detour_step
        # detour lanes stay inside the headland and clear of the garages
        room = c.headland - c.lane_offset
        g = -self.plm.s_of(c.garage[0], c.garage[1])
        if g < 0:
            g = self.plm.s_of(c.garage[0], c.garage[1]) - self.plm.length
        if g > 0:
            room = min(room, g - c.lane_offset - self.corridor)
        self.max_level = max(1, room // c.detour_step)
        self.step_mm = c.speed * c.tick_ms // 1000
        # A robot in its row this far from the row end leaves the lane free
        # (lane traffic passes it a corridor apart): the siding's edge.
        self.gate = max(0, self.corridor - c.lane_offset) + 100
        self.parked = True          # in the garage, not left yet
        # a claim is posted this far before the gate: an echo's round trip
        self.post_mm = c.speed * (c.settle_ms + 2 * c.tick_ms) // 1000 + self.step_mm
        self.echo_i = 0             # the peer slot I echoed last
        self.blockers = []          # robots whose dead bodies made me give targets up
        self.way_mm = 0             # my claimed way into my next siding, with margins (claims.way)
        self.home_out = 0           # 1: my route home runs on the home lane
        self.outer = 0              # 1: my way to my next row runs on the home lane
        self.sided = False          # on the home lane behind a body: posting a way by the lane
        # a claim that I am through before a peer can get there does not
        # wait for it: margin for hold-ups on a way into a row whose first
        # spray is short of its gate (claims._first)
        self.first_mm = c.speed * (c.spray_ms + 2 * c.max_delay_ms) // 1000
        # the drive a quarter turn in place costs (a body whose turn time
        # is not configured is taken to turn at 90 deg/s)
        self.turn_mm = c.speed * (c.turn_ms or 1000) // 1000
        # a claim that yields stops this far short of the cells it yields
        # to, at hold_t on the lane (claims.hold)
        self.hold_mm = self.corridor + c.safe_distance
        self.hold_t = 0
        # how far a robot drives while news of me reaches it (twice the delay designed for)
        self.news_mm = c.speed * 2 * c.max_delay_ms // 1000
        self.claim_row = 0          # the row my held claim ends in (0: garage)
        # method adaptive: the deferral last costed (its row, the plan it
        # was costed on, where the row goes, what it costs over the plan
        # as it is, ms) and the wait for a row in progress
        self.alt_row = self.alt_plan = -1
        self.alt_p = self.alt_gain = 0
        self.wait_row = self.wait_plan = -1
        self.wait_since = 0
        self.claim_since = 0        # when my pending claim was posted
        self.tod = -1               # GNSS time of day of the last fix (ms)
        self.tm_rx = 0              # _tm() while the radio is read (one tick)
        self.gs = self.plm.s_of(c.garage[0], c.garage[1])
        self.gt = self.plm.t_of(c.garage[0], c.garage[1])
        # position (world and field mm) and fix
        self.x = self.y = self.s = self.t = 0
        self.have_pos = False
        self.fix_ms = 0
        self.dr_s = self.dr_t = 0   # way commanded since the last fix (mm)
        self.now = 0
        # motion and claims
        self.state = GARAGE
        self.path_type = TRANSITION
        self.row = 0                # row of the current waypoint (jc)
        self.last_row = 0           # jl
        self.direction = UP
        self.side = side_of(self.plm, self.gs)
        self.lane_base = lane_s(self.plm, self.side, c.lane_offset)
        self.lane_step = self.step  # from one detour lane to the next
        self.inward = False         # on the home lane: a detour steps in to the lane
        self.level = 0              # detour lane (0 = base lane)
        self.tmp_on = False         # a sideways step before the route goes on
        self.tmp_s = 0
        self.goal_s = self.goal_t = 0
        self.path_s = self.path_t = 0
        self.us = self.ut = 0       # unit direction used by avoid (Q10)
        self.along = self.lat = 0
        self.dgoal = 0              # mm to the goal I am aiming at
        self.ps = self.pt = 0       # the peer point avoid.py tests
        self.conflict_peer = -1
        self.detour_peer = -1       # the peer the last detour level was for
        self.want_row = self.want_dir = 0     # the row type 1 is checked for
        self._vs = self._vt = 0
        self.block_i = 0            # peer slot that blocks the way ahead
        self.pus = self.put = 0     # that peer's direction of motion (Q10)
        self.backing = False
        self.stuck_ms = 0           # stopped without making room, for so long
        self.humble = False         # stuck long enough to make room for anyone
        # staggered by priority so that the lowest gives in first
        self.humble_ms = 10 * c.safe_distance * 1000 // c.speed + 2000 * c.priority
        self.fus = self.fut = 0     # my forward direction while making room
        self.stop_code = 0
        self.stop_code_next = 0
        self.state_before = GARAGE
        self.spray_start = 0
        self.vx = self.vy = 0
        self.spray = 0
        # booting: where am I (first good fix), listening before moving
        self.located = False
        self.listening = False
        self.listen_start = 0
        # the sprayed bitmask lives in the NVS record's image
        self.nvs = getattr(hal, "nvs", None)
        n = len(c.targets)
        self.body_at = _NVS_HEAD + (n + 7) // 8
        rec = bytearray(self.body_at + _BODIES * _BODY + 2)
        for k in range(_BODIES):
            rec[self.body_at + k * _BODY] = 0xFF
        # per peer slot: robot id + 1 of the dead body it holds that the
        # record has (0: none)
        self.noted = [0] * c.max_peers
        m = mission_id(c.robot, c.targets)
        rec[0] = _NVS_VERSION
        rec[1] = m >> 8
        rec[2] = m & 0xff
        rec[3] = (n >> 8) & 0xff
        rec[4] = n & 0xff
        self.rec = rec
        self._mission()
        if self.nvs is not None:
            self._restore()
        self._plan_from_garage()

    def _mission(self):
        # what firmware/takeover.py keeps per mission target, and each of my
        # targets' place in the mission (-1: not in it)
        c = self.cfg
        plm = self.plm
        self.mission = [(int(p[0]), int(p[1])) for p in c.mission]
        self.resp = bytearray(c.owners)
        self.seen = bytearray((len(self.mission) + 7) // 8)
        self.mrow = [plm.nearest_row(p[0], p[1]) for p in self.mission]
        self.m_s = [plm.s_of(p[0], p[1]) for p in self.mission]
        self.own_m = []
        for p in c.targets:
            m = 0
            while m < len(self.mission) and not (
                    self.mission[m] == (int(p[0]), int(p[1])) and c.owners[m] == c.robot
                    and m not in self.own_m):
                m += 1
            self.own_m.append(m if m < len(self.mission) else -1)
        self.spr_robot = [takeover.NOBODY] * c.max_peers   # per peer slot: whose spray
        self.spr_m = [-1] * c.max_peers                     # ... at which mission target
        self.taken = bytearray(32)      # robots taken over (a bit per id)
        self.took = 0                   # 1: I took a robot over (rule 1)
        self.note_i = 0                 # the peer slot I told last that I took it (rule 2)
        self.give = 0                   # rule 2: 1 a robot told me it took me over
        self.told = bytearray(32)       # rule 2: robots that told me so (a bit per id)
        self.rework = False             # my targets changed: a new plan in my next siding
        self.home_wait = False          # gone home to wait for my last row
        self.defers = 0                 # rows deferred in turn at this siding
        self.due = -1                   # a robot to take over (rule 1)

    def _plan_from_garage(self):
        # the plan for every target not sprayed yet, from my garage
        self.paths = garage_path(self.plm, self._unsprayed(), self.gt, self.cfg.first_direction)
        self.k = 0
        self._build_route(self.gs, self.gt)

    # -- non-volatile record -------------------------------------------------
    def _restore(self):
        # Boot: take the stored record if it is whole and of this mission.
        rec = self.rec
        size = len(rec)
        buf = bytearray(size + 1)       # one more: a longer record is not ours
        n = self.nvs.read_into(buf)
        if not n:
            return                      # never written: nothing sprayed yet
        if (type(n) is not int or n != size or buf[0:_NVS_HEAD] != rec[0:_NVS_HEAD]
                or crc16(buf, 0, size - 2) != (buf[size - 2] << 8) | buf[size - 1]):
            self.counters.nvs_rejected += 1
            return
        count = (rec[3] << 8) | rec[4]
        for i in range(count, 8 * (self.body_at - _NVS_HEAD)):
            if buf[_NVS_HEAD + (i >> 3)] & (1 << (i & 7)):
                self.counters.nvs_rejected += 1     # bits beyond the targets
                return
        rec[0:size] = buf[0:size]
        for i in range(count):
            if self._sprayed(i):
                self.counters.nvs_restored += 1

    # Silent robots: a robot that reboots starts with an empty peer table,
    # and a dead robot sends nothing, so the record keeps where each peer
    # that fell silent (for a peer timeout, not out of range) was last
    # heard, until it is heard again; at its first fix a rebooted robot puts
    # them back in its table, silent since then (taken for dead gone_ms
    # later, as any silent peer).
    def _restore_bodies(self):
        for k in range(_BODIES):
            self._restore_body(self.body_at + k * _BODY)

    def _restore_body(self, o):
        r = self.rec[o]
        if r == 0xFF:
            return
        i = self.peers.body(self.rec, o, self.plm, self.now - self.cfg.peer_timeout_ms - 1)
        if i >= 0:
            self.noted[i] = r + 1

    def _note_bodies(self):
        # (per tick, allocation-free; a write when a peer is taken for dead
        # or heard again)
        for i in range(self.peers.n):
            self._note(i)

    def _note(self, i):
        p = self.peers
        r = p.its[i].robot + 1
        dead = p.silent(i, self.now, self.cfg.peer_timeout_ms) and not p.away(i, self.now)
        if dead and self.noted[i] != r:
            self.noted[i] = r
            self._body(r - 1, p.its[i])
        elif not dead and self.noted[i] == r:
            self.noted[i] = 0
            self._body(r - 1, None)

    def _body(self, robot, it):
        # record robot's last position and announced point (its last
        # itinerary `it`), or forget it (None: heard again)
        o = self._body_slot(robot)
        if o < 0:
            return
        if it is None:
            self.rec[o] = 0xFF
        else:
            self.rec[o] = robot
            put32(self.rec, o + 1, it.x)
            put32(self.rec, o + 5, it.y)
            put32(self.rec, o + 9, it.tx)
            put32(self.rec, o + 13, it.ty)
        self._save()

    def _body_slot(self, robot):
        # its entry, else a free one (none: -1, the record is full)
        free = -1
        for k in range(_BODIES):
            o = self.body_at + k * _BODY
            if self.rec[o] == robot:
                return o
            if self.rec[o] == 0xFF and free < 0:
                free = o
        return free

    def _sprayed(self, i):
        return self.rec[_NVS_HEAD + (i >> 3)] & (1 << (i & 7))

    def _mine(self, i):
        # my target i is still mine to spray (not sprayed, mine in my view)
        m = self.own_m[i]
        return not self._sprayed(i) and (m < 0 or self.resp[m] == self.cfg.robot)

    def _taken(self, m):
        # mission target m is one I took over and nobody is known to have sprayed
        return (self.resp[m] == self.cfg.robot and self.cfg.owners[m] != self.cfg.robot
                and not takeover.seen(self, m))

    def _still_mine(self, x):
        # the target of spray index x (-1: none known) is still mine to spray
        n = len(self.cfg.targets)
        if x < 0:
            return True
        return self._mine(x) if x < n else self._taken(x - n)

    def _unsprayed(self):
        # what I have to spray: my targets, then those I took over
        out = []
        tg = self.cfg.targets
        for i in range(len(tg)):
            if self._mine(i):
                out.append((int(tg[i][0]), int(tg[i][1])))
        for m in range(len(self.mission)):
            if self._taken(m):
                out.append(self.mission[m])
        return out

    def _point(self, x):
        # the target of spray index x (mine, or n + a mission index)
        n = len(self.cfg.targets)
        return self.cfg.targets[x] if x < n else self.mission[x - n]

    def _mark(self, i):
        # Target i is sprayed: set its bit and write the record. Once per
        # target; allocation-free (the HAL's write is the board's affair).
        n = len(self.cfg.targets)
        if i >= n:
            takeover.see(self, i - n)   # (a target taken over: not in the record)
            return
        if i < 0 or self._sprayed(i):
            return
        if self.own_m[i] >= 0:
            takeover.see(self, self.own_m[i])
        self.rec[_NVS_HEAD + (i >> 3)] |= 1 << (i & 7)
        self._save()

    def _save(self):
        rec = self.rec
        if self.nvs is None:
            return
        n = len(rec)
        c = crc16(rec, 0, n - 2)
        rec[n - 2] = c >> 8
        rec[n - 1] = c & 0xff
        self.nvs.write(rec, n)
        self.counters.nvs_writes += 1

    # -- planning (may allocate) ----------------------------------------------
    def _build_route(self, s0, t0, lead=None, lead_dir=0, lead_pts=None):
        # The route of paths[k:] from (s0, t0). `lead`: waypoints to drive
        # first (a rebooted robot leaving its row, direction lead_dir,
        # spraying lead_pts); with a lead, even an empty plan goes home by
        # the lanes, never straight.
        todo = self.paths[self.k:]
        # Straight home only from the garage itself: from anywhere else an
        # empty plan (every target done or given up on a re-plan) goes home
        # by the lanes too, never straight across the crop.
        self.home_out = 0
        self.outer = 0
        if todo or lead is not None or hypot(s0 - self.gs, t0 - self.gt) > self.cfg.radius:
            # From out on the home lane (passing, or re-planned there), on
            # along it to where I cross in: stepping in to the lane where I
            # stand could be where a body or the lane's traffic is
            out = 0 if lead else self._out_there(s0)
            wps = route(self.plm, todo, (s0, t0), (self.gs, self.gt),
                        self.cfg.lane_offset, 0, self.cfg.home_lane, out)
            self.home_out = 1 if self.cfg.home_lane else 0
            if out and todo and entry_side(todo[0].direction) == side_of(self.plm, s0):
                self.outer = 1          # a way on the passing lane
        else:
            wps = [(self.gs, self.gt, WP_GARAGE, 0)]
        dirs = {}
        pts = []
        for lp in todo:
            dirs[lp.row] = lp.direction
            pts.extend(lp.targets)
        wd = [dirs.get(w[3], 0) for w in wps]
        if lead:
            wps = lead + wps
            wd = [lead_dir] * len(lead) + wd
            pts = list(lead_pts) + pts
        self.ws = [w[0] for w in wps]
        self.wt = [w[1] for w in wps]
        self.wk = [w[2] for w in wps]
        self.wr = [w[3] for w in wps]
        self.wd = wd
        self.wx = self._spray_index(wps, pts)
        self.wi = 0

    def _spray_index(self, wps, pts):
        # The config index of the target of each spray stop (-1 elsewhere),
        # so that a finished spray marks the right bit. pts: the targets of
        # the spray stops in route order; equal points take their unsprayed
        # indices in ascending order.
        avail = {}
        tg = self.cfg.targets
        for i in range(len(tg)):
            if self._mine(i):
                _put(avail, (int(tg[i][0]), int(tg[i][1])), i)
        for m in range(len(self.mission)):
            if self._taken(m):
                _put(avail, self.mission[m], len(tg) + m)
        out = []
        k = 0
        for w in wps:
            x = -1
            if w[2] == WP_SPRAY and k < len(pts):
                free = avail.get(pts[k])
                k += 1
                if free:
                    x = free.pop(0)
            out.append(x)
        return out

    # -- booting mid-field (may allocate: once per boot) ------------------------
    def _locate(self):
        # The first good fix: at home, the plan made at boot stands; anywhere
        # else this is a restart mid-field.
        self.located = True
        self._restore_bodies()
        if hypot(self.s - self.gs, self.t - self.gt) <= self.cfg.radius:
            return
        self.parked = False
        self.counters.resumed += 1
        self.listening = True
        self.listen_start = self.now
        self._resume()                  # provisional: what to announce meanwhile

    def _listened(self):
        # Stand still and announce where I am until every peer in range has
        # been heard (a peer timeout), then plan with them: True when done.
        if age(self.now, self.listen_start) < self.cfg.peer_timeout_ms:
            self._goal()
            self._claim()
            self.state = WAITING
            self.path_s = self.s        # not moving: announce my own position
            self.path_t = self.t
            # and no row or way yet: the plan is only provisional until I
            # have heard my peers (a robot in a row may have to follow them)
            self.path_type = TRANSITION
            self.row = 0
            return False
        self.listening = False
        self._resume()
        return True

    def _in_crop(self):
        # Between the row ends or within a disc and a half of them, and not
        # clear of the outer crop rows: the zone where I may move only along
        # the rows (as _may_move).
        r = self.cfg.radius + (self.cfg.radius >> 1)
        ds = -self.s if self.s < 0 else self.s - self.plm.length
        return ds < r and self._beside_crop() < r

    def _beside_crop(self):
        # mm beyond the outer crop rows across the field (< 0: among them)
        half = self.plm.spacing >> 1
        if self.t < 0:
            return -half - self.t
        return self.t - self.plm.row_t(self.plm.rows) - half

    def _resume(self):
        # Plan from where I stand: the targets not sprayed yet, home after.
        plm = self.plm
        todo = self._unsprayed()
        j = plm.row_of_t(self.t)
        self.tmp_on = self.backing = False
        self.level = 0
        self.k = 0
        self.last_row = 0
        if not self._in_crop():
            side = side_of(plm, self.s)
            self.paths = resume_path(plm, todo, j, A_TO_B if side == SIDE_A else B_TO_A)
            self._build_route(self.s, self.t, [])
            return
        # In row j: out along its line, spraying its targets ahead on the way.
        # Just beside the outer crop row (never on a route): out along my own
        # offset, spraying nothing from there.
        d = self._resume_direction(j, todo)
        if self._beside_crop() < 0:
            tl = plm.row_t(j)
            lead, pts, todo = row_exit(plm, todo, j, self.s, tl, d, self.cfg.lane_offset,
                                       _BACK_MM)
        else:
            tl = self.t
            lead, pts, _ = row_exit(plm, [], j, self.s, tl, d, self.cfg.lane_offset, _BACK_MM)
        self.last_row = j               # already beyond the end I leave by ...
        for w in lead:
            if w[2] == WP_EXIT:
                self.last_row = 0       # ... unless its exit lies ahead
        side = SIDE_B if d == A_TO_B else SIDE_A
        self.paths = resume_path(plm, todo, j, A_TO_B if side == SIDE_A else B_TO_A)
        self._build_route(lead[-1][0], tl, lead, d, pts)

    def _resume_direction(self, j, todo):
        # Which way to leave row j: as a peer that claims it (rule 1: never
        # two robots in a row in opposite directions), else where more of the
        # row's work lies, else out by the nearer end.
        p = self.peers
        for i in range(p.n):
            it = p.its[i]
            if it.jc == j and it.state != DONE and not p.away(i, self.now):
                if it.path_type == WORKING:
                    return it.direction
                return A_TO_B if 2 * p.s[i] < self.plm.length else B_TO_A
        nb, na = row_work(self.plm, todo, j, self.s, _BACK_MM)
        if nb != na:
            return A_TO_B if nb > na else B_TO_A
        return B_TO_A if 2 * self.s < self.plm.length else A_TO_B

    def _defer(self, row):
        k = 0
        while self.paths[k].row != row:
            k += 1
        if self.cfg.adaptive:
            self._cost_deferral(k)
            self.paths = move_row(self.paths, k, self.alt_p)
        else:
            self.paths = defer_row(self.paths, k)
        self.k = k
        self.counters.replans += 1
        self._rebuild()

    def _cost_deferral(self, k):
        # Method adaptive: where paths[k] lengthens my route least when put
        # behind later rows (ties: the later place, as Eq. 34), and by how
        # much (ms; may be < 0). Costed once per row and plan: the planner
        # allocates, a robot waiting for a row asks every tick.
        if self.alt_row != self.paths[k].row or self.alt_plan != self.counters.replans:
            self._cost_places(k)

    def _cost_places(self, k):
        start = (self.s, self.t)
        home = (self.gs, self.gt)
        now = self._plan_ms(self.paths[k:], start, home)
        best = None
        for p in range(len(self.paths) - 1, k, -1):
            ms = self._plan_ms(move_row(self.paths, k, p)[k:], start, home)
            if best is None or ms < best:
                best = ms
                self.alt_p = p
        self.alt_gain = best - now if best is not None else 0
        self.alt_row = self.paths[k].row
        self.alt_plan = self.counters.replans

    def _plan_ms(self, paths, start, home):
        c = self.cfg
        return route_ms(route(self.plm, paths, start, home, c.lane_offset, 0, c.home_lane),
                        start[0], start[1], c.speed, c.turn_ms)

    def _wait_cheaper(self):
        # Method adaptive, a type-1a conflict for the row I am to enter next
        # (a robot works it towards me): wait in my siding for it to come
        # out, or defer the row? I wait while the time waited so far plus
        # the time the robots in it need to come out (avoid.clear_ms, from
        # their itineraries) is at most what the deferral costs: like
        # renting skis until their price is spent, never more than twice
        # the cheaper choice, whatever happens in the row. Only where the
        # wait is safe to make (avoid.row_waitable: they go on without
        # waiting for me, so no cycle of waits forms).
        row = self.want_row
        if self.wait_row != row or self.wait_plan != self.counters.replans:
            self.wait_row = row
            self.wait_plan = self.counters.replans
            self.wait_since = self.now
        if not avoid.row_waitable(self):
            return False
        self._cost_deferral(self._k_of(row))
        return age(self.now, self.wait_since) + avoid.clear_ms(self) <= self.alt_gain

    def _rebuild(self):
        # The route for the new plan from here. Still in my row: out by the
        # end I was heading for (never turning back in a row, where a robot
        # may follow me), then the new plan. (A way I had moved out onto the
        # passing lane goes back onto the lane first: the new plan's claim
        # is the lane's, _build_route.)
        if self.outer:
            self._leg_lane(0)
        lead = []
        i = self.wi
        while i < len(self.wk) and (self.wk[i] == WP_EXIT or self.wk[i] == WP_OUT):
            lead.append((self.ws[i], self.wt[i], self.wk[i], self.wr[i]))
            i += 1
        if lead:
            d = self.wd[self.wi]
            self._build_route(lead[-1][0], lead[-1][1], lead, d, [])
        else:
            self._build_route(self.s, self.t)

    # -- the tick ---------------------------------------------------------------
    def tick(self, now_ms):
        # A gap in my own ticks (the chip was stopped, or cut off from its
        # GNSS feed) means the motor controller's watchdog closed the valve:
        # a spray in progress must start again, it has to be continuous.
        if self.state == SPRAYING and age(now_ms, self.now) > 2 * self.cfg.tick_ms:
            self.spray_start = now_ms
        self.now = now_ms
        self._read_gnss()
        self._read_radio()
        if not self._fix_ok():
            if self.state != NO_FIX:
                self.counters.no_fix += 1
                self.state_before = self.state
            self.state = NO_FIX
            self.vx = self.vy = self.spray = 0
        else:
            if self.state == NO_FIX:
                self.state = self.state_before
                if self.state == SPRAYING:      # the spray must be continuous
                    self.spray_start = now_ms
            if not self.located:
                self._locate()
            self._control()
        self.hal.motors.command(self.vx, self.vy, self.spray)
        if self.vx or self.vy:
            self._reckon()
        if self.have_pos:
            self._broadcast()

    def _read_gnss(self):
        n = self.hal.gnss.read_into(self.nmea)
        if n and self.reader.feed(self.nmea, n):
            r = self.reader
            if r.time_ms >= 0 and r.time_ms == self.tod:
                # the same time again: a receiver repeating an old fix,
                # not a new one (the fix ages, and times out)
                self.counters.fixes_stale += 1
                self.counters.nmea_rejected = self.reader.rejected
                return
            self.tod = r.time_ms
            self.x = self.frame.x_mm(r.lon_deg, r.lon_min7)
            self.y = self.frame.y_mm(r.lat_deg, r.lat_min7)
            self.s = self.plm.s_of(self.x, self.y)
            self.t = self.plm.t_of(self.x, self.y)
            self.fix_ms = self.now
            self.have_pos = True
            self.dr_s = self.dr_t = 0
        self.counters.nmea_rejected = self.reader.rejected

    def _reckon(self):
        # Between fixes (a slow or late receiver) the robot keeps moving on
        # the last fix: the way commanded since then is counted, so that it
        # brakes on its goal instead of driving past it blind. (At most: a
        # body turning in place moves less, and stops short until the fix.)
        self.dr_s += self._vs * self.cfg.tick_ms // 1000
        self.dr_t += self._vt * self.cfg.tick_ms // 1000

    def _read_radio(self):
        c = self.counters
        self.peers.ms = self.s
        self.peers.mt = self.t
        self.tm_rx = self._tm()
        for _ in range(_RX_PER_TICK):
            n = self.hal.radio.recv_into(self.rxbuf)
            if not n:
                break
            self._take(n)
        c.frames_old = self.peers.old
        c.peers_dropped = self.peers.dropped
        c.peers_evicted = self.peers.evicted
        self._note_bodies()
        takeover.check(self)

    def _take(self, n):
        # one received frame of n bytes into the peer table
        if decode_into(self.rxbuf, n, self.rx) and self.rx.robot != self.cfg.robot:
            self.counters.frames_rx += 1
            if self.peers.update(self.rx, self.now, self.plm, self._lag()):
                takeover.watch(self, self.peers.last)
        else:
            self.counters.frames_rejected += 1

    def _tm(self):
        # my GNSS time now, 20 ms units mod 256 (0 before any timed fix)
        if self.tod < 0:
            return 0
        return ((self.tod + age(self.now, self.fix_ms)) // 20) & 255

    def _lag(self):
        # how long the frame in self.rx was on its way (ms), from the GNSS
        # times of sending and of now; 0 if either has no time, or if the
        # sender's clock looks ahead of mine
        if self.tod < 0 or not self.rx.tm:
            return 0
        d = (self.tm_rx - self.rx.tm) & 255
        return 0 if d >= 128 else 20 * d

    def _fix_ok(self):
        q = self.reader.quality
        return (self.have_pos and (q == 4 or q == 5)
                and age(self.now, self.fix_ms) <= self.cfg.fix_timeout_ms)

    def _control(self):
        self.vx = self.vy = self.spray = 0
        if self.due >= 0 and not self.listening:
            self._new_work()
        if self.give == 1 and not self.listening:
            self._give_away()
        if self.rework and self._in_siding():
            self.rework = False
            self._work_changed()
        if self.state == DONE and not (self.blockers and self._revive()):
            return
        if self.listening and not self._listened():
            return
        if self.state == SPRAYING:
            if self._spraying(age(self.now, self.spray_start)):
                return
            self._mark(self.wx[self.wi])    # (done already, unless ticks came late)
            self.counters.sprayed += 1
            self.wi += 1
        for _ in range(4):          # consecutive waypoints may coincide
            self._goal()
            if not self._reached():
                break
            if not self._arrive():
                return
        self._claim()
        if self.cfg.avoid and self.cfg.lane_claims:
            g = self._lane_claim()
            if g == 0 or (g == 2 and self._to_gate()) or (g == 3 and self._to_hold()):
                # Waiting for a claim, in a siding: I will not move before it
                # is granted and heard, so I announce where I stand (peers
                # that hear me late must not think I may be driving on).
                self.path_s = self.s
                self.path_t = self.t
                self._stopped()
                return
        if self.cfg.avoid and not self._avoid():
            self._stopped()      # (a back-off may have set a velocity)
            return
        self.stop_code = 0
        self.stuck_ms = 0
        self._drive()

    def _spraying(self, a):
        # Spray on, `a` ms into the spray; False once the spray time is over.
        # The command that completes the spray time marks the target done
        # (before it goes out: a reboot after it must not spray again).
        if a >= self.cfg.spray_ms:
            return False
        self.spray = 1
        if a + self.cfg.tick_ms >= self.cfg.spray_ms:
            self._mark(self.wx[self.wi])
        return True

    def _reached(self):
        d = hypot(self.goal_s - self.s, self.goal_t - self.t)
        return d <= self.cfg.arrive_mm

    def _goal(self):
        # goal_s/t: where to drive now: a pending sideways step, else the
        # route's waypoint (lane points on the current detour level).
        # path_s/t: the point the itinerary announces; the goal, unless the
        # robot is making room (_back_off says where it goes instead).
        i = self.wi
        if self.tmp_on:
            self.goal_s = self.tmp_s
            # a step to another lane stays a sideways step from where I am,
            # also after I was pushed along the lane to make room
            self.goal_t = self.t
        else:
            k = self.wk[i]
            # (a detour lane is on my side: a lane point of the other side,
            # the far end of a crossing round the field's end, is not moved
            # onto it)
            if ((k == WP_LANE or k == WP_OUT) and self.level
                    and side_of(self.plm, self.ws[i]) == self.side):
                self.goal_s = self._lane_at(self.level)
            else:
                self.goal_s = self.ws[i]
            self.goal_t = self.wt[i]
        self.path_s = self.goal_s
        self.path_t = self.goal_t

    def _base(self, i):
        # The lane my detours start from: the lane, outwards a detour step
        # at a time; on the home lane, inwards, onto the lane itself (the
        # home lane's detour, README "Detours and the home lane").
        c = self.cfg
        inward = self._wp_on_home_lane(i)
        if inward != self.inward:
            self.level = 0          # (a level counts from its own base)
            self.inward = inward
        if inward:
            self.lane_base = lane_s(self.plm, self.side, c.home_lane)
            self.lane_step = c.home_lane - c.lane_offset
        else:
            self.lane_base = lane_s(self.plm, self.side, c.lane_offset)
            self.lane_step = self.step

    def _lane_at(self, level):
        d = level * self.lane_step
        if self.inward:
            d = -d
        if self.side == SIDE_A:
            return self.lane_base - d
        return self.lane_base + d

    def _arrive(self):
        """At the goal: move on. False when the robot stays (spray, home)."""
        if self.tmp_on:
            self.tmp_on = False
            return True
        k = self.wk[self.wi]
        if k == WP_SPRAY and not self._still_mine(self.wx[self.wi]):
            self.wi += 1                # given away (takeover rule 2): driven by
            return True
        if k == WP_SPRAY:
            self.state = SPRAYING
            self.spray_start = self.now
            self._spraying(0)
            return False
        if k == WP_GARAGE and self.home_wait:
            self.home_wait = False      # (_wait_home: out again from here)
            self._release()                 # home: nothing claimed
            self.counters.replans += 1
            self._plan_from_garage()
            self.state = GARAGE
            self.parked = True
            return False
        if k == WP_GARAGE:
            self.state = DONE
            self._release()                 # home: nothing claimed
            return False
        if k == WP_EXIT:
            self.last_row = self.wr[self.wi]
        self.wi += 1
        return True

    def _claim(self):
        # What the itinerary says: path type, rows, direction, side.
        i = self.wi
        k = self.wk[i]
        self.row = self.wr[i]
        self.side = side_of(self.plm, self.s)
        self._base(i)
        if k == WP_SPRAY or k == WP_EXIT or k == WP_OUT:
            self.path_type = WORKING
            self.direction = self.wd[i]
            self.state = IN_ROW
            return
        self.path_type = TRANSITION
        dt = self._lane_dt(i)        # the lane's direction, not a side step's
        if dt > self.cfg.arrive_mm:
            self.direction = UP
        elif dt < -self.cfg.arrive_mm:
            self.direction = DOWN
        else:
            self.direction = UP if self.row > self.last_row else DOWN
        self.state = TO_ROW if self.row else HOMING
        if self.level:
            self.state = DETOUR

    # -- lane claims (firmware/claims.py) ----------------------------------------
    def _lane_claim(self):
        """1: drive on; 2: drive on, but not beyond the gate of my row;
        0: stay (in my garage)."""
        m = self.me
        k = self.wk[self.wi]
        inside = claims.in_row(self)
        if m.held and (self.home_out or self.outer) and self._walled():
            self._step_in()
        if m.held:
            if not (self.path_type == WORKING and self.row == self.claim_row):
                if claims.in_spur(self):
                    self._release()         # on my garage's spur: a siding
                    return 1
                self.claim_row = claims.way(self, self.wi)   # keep what lies ahead
                if m.yields:
                    if claims.hold(self):
                        self.stop_code_next = avoid.CLAIM
                        return 3
                    if not self.outer:
                        m.yields = 0    # nothing left to yield to
                return 1
            if not claims.past_entry_gate(self):
                return 1                # entering my next row
            self._release()             # in my next siding: released
            self.outer = 0
        if not (self.parked or self.sided or (inside and k != WP_SPRAY and k != WP_ENTRY)):
            m.sides = 0
            if not (inside or claims.in_spur(self)):
                # on the lane with no claim (a restart there): it is in use
                self.claim_row = claims.way(self, self.wi)
                m.held = 1
                m.yields = 0
            return 1
        # Leaving a siding: decided and posted just in time, so that the
        # claim settles while I drive to the gate (decided early, it would
        # defer rows that are free by the time I get there, and hold up
        # robots below me for nothing).
        if not m.sides and not (self.parked or self.sided):
            g = claims.gate_s(self) - self.s
            if (g if g >= 0 else -g) > self.post_mm:
                return 2
        # Rule 1: only for a next row that is free for me.
        self.stop_code_next = avoid.CLAIM
        if not self._next_row_free() or claims.ahead_in_row(self):
            m.sides = 0
            return 0 if self.parked else 2
        if not m.sides:
            self.claim_since = self.now
            self.peers.post((m.seq + 1) & 0xFFFF)   # (the next frame carries it)
        self.claim_row = claims.way(self, self.wi)
        if self.home_out and not m.into and not claims.home_clear(self):
            self._home_on_lane()        # a body on the home lane: home by the lane
            self.claim_since = self.now
            self.peers.post((m.seq + 1) & 0xFFFF)   # a new claim: posted anew
            self.claim_row = claims.way(self, self.wi)
        f = 0
        if age(self.now, self.claim_since) >= self.cfg.settle_ms:
            f = claims.free(self)
            if not f and self._may_pass() and self._other_lane():
                return 2                # posted anew, on the other lane
        if f and claims.heard(self):
            m.held = 1
            # (a way on the passing lane always yields: it waits out there
            # for what it crosses, so none may wait for it, claims.hold)
            m.yields = 1 if f == 2 or self.outer else 0
            self.parked = self.sided = False
            self.counters.claims += 1
            return 1
        return 0 if self.parked or self.sided else 2

    def _out_there(self, s0):
        # the home lane, if I stand on it (beyond the lane, within a
        # corridor of the home lane, no body taken for dead near it), else 0
        c = self.cfg
        if not c.passing:
            return 0
        d = beyond(self.plm, s0)
        if not (c.lane_offset + self.corridor <= d < c.home_lane + self.corridor):
            return 0
        return c.home_lane if claims.lane_clear(self) else 0

    def _may_pass(self):
        # My way from this row to the next on this side may run on the
        # home lane (the passing lane), where no body stands on it.
        m = self.me
        return (self.cfg.passing and m.into and m.sides == 1 << self.side
                and m.dside == self.side and not self.sided and claims.in_row(self)
                and claims.lane_clear(self) and (self.outer or claims.worth_passing(self)))

    def _other_lane(self):
        # My way is not free on its lane: is it on the other one? Then it
        # is posted anew there (its peers must hear it again).
        self._leg_lane(1 - self.outer)
        self.claim_row = claims.way(self, self.wi)
        if claims.free(self):
            self.claim_since = self.now
            self.peers.post((self.me.seq + 1) & 0xFFFF)
            if self.outer:
                self.counters.passes += 1
            return True
        self._leg_lane(1 - self.outer)
        self.claim_row = claims.way(self, self.wi)
        return False

    def _leg_lane(self, outer):
        # the lane points of my way to my next row onto the lane (0) or the
        # home lane (1)
        s = lane_s(self.plm, self.side, self.cfg.home_lane if outer else self.cfg.lane_offset)
        k = self.wi
        while k < len(self.wk) and self.wk[k] != WP_ENTRY:
            if self.wk[k] == WP_OUT or self.wk[k] == WP_LANE:
                self.ws[k] = s
            k += 1
        self.outer = outer

    def _walled(self):
        # On the home lane, a body taken for dead ahead of me on it before
        # my garage's spur: I did not get past it there (a detour in to the
        # lane goes only where the lane is not claimed near me, _detour).
        i = self.wi
        # (self.inward: _claim just found waypoint i on the home lane)
        return (self.inward and not self.sided and i > 0 and self.ws[i - 1] == self.ws[i]
                and claims.walled(self, self.wt[i]))

    def _step_in(self):
        # The rest of my way home by the lane, from a sideways step in to it
        # where I stand. The home lane is a siding for the lane's traffic (it
        # passes a corridor apart): I post the way from here, as from a row,
        # and wait here until it is granted (claims.way counts the step).
        self._home_on_lane()
        self._release()
        self.sided = True
        self.tmp_on = True
        self.tmp_s = lane_s(self.plm, self.side, self.cfg.lane_offset)
        self.counters.replans += 1

    def _home_on_lane(self):
        # the rest of my way home moved from the home lane to the lane (and
        # my way to my next row, if it ran there)
        if self.outer:
            self._leg_lane(0)
        side = side_of(self.plm, self.gs)
        far = lane_s(self.plm, side, self.cfg.home_lane)
        near = lane_s(self.plm, side, self.cfg.lane_offset)
        for k in range(self.wi, len(self.wk)):
            if self.wk[k] == WP_LANE and self.ws[k] == far:
                self.ws[k] = near
        self.home_out = 0

    def _next_row_free(self):
        # The paper's type 1 for the row my next move enters (none: home).
        # A row held the other way is deferred, unless it is my last one:
        # then I wait in my siding, claiming nothing.
        i = self.wi
        n = len(self.wk)
        while i < n and self.wk[i] != WP_ENTRY:
            i += 1
        if i == n:
            return True
        self.want_row = self.wr[i]
        self.want_dir = self.wd[i]
        code = avoid.row_conflict(self)
        if not code:
            self.wait_row = -1
            self.defers = 0
            return True
        self.stop_code_next = code
        if self.defers >= len(self.paths) - 1 - self._k_of(self.want_row):
            # My last row, or every row I have left was found worked the
            # other way in turn: no later row to put it behind (deferring
            # again would only go round them). I wait here in my siding,
            # claiming nothing, if the robots in the way will leave it
            # without waiting for me (avoid.row_waitable); else I work it
            # the way they do, from the end they start at (behind them, as
            # type 2), if that way is free (else I wait here too).
            if not avoid.row_waitable(self) and self._other_way_free():
                self._count_defer(code)
                self._flip_next()
            elif self._siding_in(self.want_row):
                self._wait_home()
            return False
        if avoid.row_left(self):
            return False                # (it leaves by the end I wait at)
        if self.cfg.adaptive and code == avoid.C1A and self._wait_cheaper():
            return False
        self._count_defer(code)
        self._defer(self.want_row)      # (the new next row: checked next tick)
        self.defers += 1
        self._goal()
        self._claim()
        return False

    def _siding_in(self, row):
        # Is the siding I stand in inside `row` itself (I turned back from
        # it, or came out of it, and it is my last row)?
        k = self.wk[self.wi]
        return (self.wr[self.wi] == row and (k == WP_EXIT or k == WP_OUT)
                and claims.in_row(self))

    def _wait_home(self):
        # My last row is not free, and I stand in its own siding: the robots
        # working it towards me would come out through me (they stop behind
        # me, I wait for them: no way out). I wait at my garage instead (a
        # siding in no row) and set out again from there for what is left.
        self.home_wait = True
        self.defers = 0
        self.k = len(self.paths)
        self.counters.replans += 1
        self._rebuild()
        self._goal()
        self._claim()

    def _count_defer(self, code):
        self.counters.peer = self.conflict_peer
        if code == avoid.C1A:
            self.counters.defer_1a += 1
        else:
            self.counters.defer_1b += 1

    def _other_way_free(self):
        self.want_dir = 1 - self.want_dir
        code = avoid.row_conflict(self)
        self.want_dir = 1 - self.want_dir
        return not code

    def _flip_next(self):
        # My next row worked from its other end, the rows after it
        # re-alternated (the rows before it are done).
        self.k = self._k_of(self.want_row)
        self.defers = 0
        d = 1 - self.paths[self.k].direction
        for i in range(self.k, len(self.paths)):
            lp = self.paths[i]
            if lp.direction != d:
                lp.direction = d
                lp.targets.reverse()    # (ordered along the old direction)
            d = 1 - d
        self.counters.replans += 1
        self._rebuild()
        self._goal()
        self._claim()

    def _to_gate(self):
        # Drive no further than the gate: True when there (stop).
        if claims.at_gate(self):
            return True
        self.goal_s = claims.gate_s(self)
        self.goal_t = self.plm.row_t(self.plm.row_of_t(self.t))
        self.path_s = self.goal_s
        self.path_t = self.goal_t
        return False

    def _release(self):
        # my claim, held or posted, is gone (a yield with it)
        m = self.me
        m.sides = m.held = m.yields = 0

    def _to_hold(self):
        # My claim yields (claims.hold): on the lane my way ends on, drive
        # no further than hold_t. True when there (stop).
        if self.outer:
            # on the passing lane: out there, before I cross in
            return self.wk[self.wi] == WP_ENTRY and claims.beyond_lane(self)
        if side_of(self.plm, self.s) != self.me.dside:
            return False            # (a crossing, not round its corner yet)
        h = self.hold_t
        up = claims.hold_dir(self) == 0
        if (self.t >= h - self.cfg.arrive_mm) if up else (self.t <= h + self.cfg.arrive_mm):
            return True
        if (self.goal_t > h) if up else (self.goal_t < h):
            self.goal_t = h
            self.path_t = h
        return False

    def _avoid(self):
        """Apply Algorithm 3 for this tick; False when the robot must stop."""
        k = self.wk[self.wi]
        if (k == WP_LANE or k == WP_ENTRY) and self.row and not self.tmp_on:
            self.want_row = self.row
            self.want_dir = self.wd[self.wi]
            code = avoid.row_conflict(self)
            if code and self._k_of(self.row) < len(self.paths) - 1:
                self._count_defer(code)
                self._defer(self.row)
                self._goal()
                self._claim()
            elif code:
                # my last row, found worked the other way only now (a claim
                # I did not hear): join it the same way, as at a gate; a
                # wait here could be one the robot in the row waits on too.
                # (Not if the other way is taken as well: flipping back and
                # forth every tick would be no way out.)
                self.stop_code_next = code
                if self._other_way_free():
                    self._flip_next()
        if k == WP_LANE:
            self._detour()
        self._aim()
        code = avoid.blocked(self)
        if ((code == avoid.HEAD_ON and avoid.outranks(self, self.block_i) or self._dead_ahead(code))
                and self._turn_back()):
            self._aim()
            code = avoid.blocked(self)
        if code:
            self.stop_code_next = code
            self._back_off()
            return False
        self.backing = False
        return True

    def _dead_ahead(self, code):
        # Stopped in my row by a robot taken for dead (silent for gone_ms),
        # in the row or where I leave it, or stopped behind others with a
        # dead body at the end I leave by: it will not move, so the row is a
        # dead end from here. I turn back unless a robot follows me in (it
        # is stopped behind me and turns back first, the last one first).
        if not code:
            return False
        inside = self.path_type == WORKING and claims.in_row(self)
        if self.peers.gone(self.block_i, self.now):
            if not (code == avoid.C2 or code == avoid.HEAD_ON or inside):
                return False
        elif not (inside and avoid.exit_dead(self)):
            return False
        return not avoid.followed(self)

    def _turn_back(self):
        # Head-on in my row with a robot that has right of way (we entered
        # from opposite ends without hearing each other: lost frames, a
        # short radio), or stopped by a dead one: I give the row up for now,
        # as type 1a would have had me do, and leave it by the end I came in
        # by, along its line. Its targets I have not sprayed go to the end
        # of my plan; beyond a dead robot, they are worked from the other
        # end (where the row is a dead end from that side too).
        j = self.wr[self.wi]
        kc = self._k_of(j)
        if self.path_type != WORKING or kc < 0 or self.paths[kc].row != j:
            return False
        # (a dead body further on in the row, behind the robot I stopped
        # for, makes it a dead end from this end as well)
        dead_end = avoid.exit_dead(self)
        left = []
        for i in range(self.wi, len(self.wk)):
            if self.wk[i] == WP_SPRAY and self.wr[i] == j and self.wx[i] >= 0:
                b = self._dead_on(self.ws[i], self.wt[i])
                if b < 0:
                    left.append(self._point(self.wx[i]))
                else:
                    # no room to stand there from either end while it lies
                    # there: given up until it is heard again (_revive)
                    self.counters.given_up += 1
                    if b not in self.blockers:
                        self.blockers.append(b)
        back = B_TO_A if self.wd[self.wi] == A_TO_B else A_TO_B
        s_end = 0 if back == B_TO_A else self.plm.length
        lead = [(s_end, self.t, WP_EXIT, j),
                (lane_s(self.plm, SIDE_A if back == B_TO_A else SIDE_B, self.cfg.lane_offset),
                 self.t, WP_OUT, j)]
        self.paths[kc].targets = [(int(p[0]), int(p[1])) for p in left]
        self.paths = defer_row(self.paths, kc)
        lp = self.paths[-1]
        if not left:
            self.paths.pop()            # (nothing left there)
        elif lp.direction != back and (self.peers.gone(self.block_i, self.now) or dead_end):
            lp.direction = back         # from the other end
            lp.targets.reverse()
        self.k = kc
        self.counters.replans += 1
        if self.gate <= self.s <= self.plm.length - self.gate:
            # in my row's siding: what I held was the way on from the other
            # end; the way out from this end is claimed anew at its gate
            self._release()
        self._build_route(lead[-1][0], lead[-1][1], lead, back, [])
        self._goal()
        self._claim()
        return True

    def _dead_on(self, s, t):
        # The robot whose dead body leaves no room at (s, t), or -1: it
        # stands between its last position and where it coasted to
        # (avoid.coast_end), a corridor apart is the least I keep.
        p = self.peers
        c = self.corridor
        for i in range(p.n):
            if not p.gone(i, self.now) or p.away(i, self.now):
                continue
            dt = p.t[i] - t
            if dt >= c or -dt >= c:
                continue
            e = avoid.coast_end(self, i)
            if min(p.s[i], e) - c < s < max(p.s[i], e) + c:
                return p.its[i].robot
        return -1

    def _new_work(self):
        # Takeover (firmware/takeover.py): a silent robot's targets are split
        # at once, when the takers decide (so that they split the same set:
        # they heard the same last frames of it); those that came to me are
        # planned in my next siding, my current row finished first.
        n = takeover.take(self, self.due)
        self.due = -1
        self.counters.taken_over += n
        if n:
            self.rework = True

    def _give_away(self):
        # Rule 2 of the takeover: a robot I hear took me over while I was
        # cut off: what I have not sprayed is the takers' now, at once (the
        # spray stops on my way pass them by: _arrive); the plan for what is
        # left in my next siding.
        n = takeover.give(self)
        self.give = 0
        if n > 0:
            self.counters.given_away += n
            self.rework = True

    def _work_changed(self):
        # the plan for the targets I have now, from where I am (in a siding)
        self.counters.replans += 1
        if self.state == DONE or self.parked:
            self.blockers = []
            self._plan_from_garage()
            self.state = GARAGE
            self.parked = True
            return
        self._replan_here()

    def _in_siding(self):
        # Home, or past my last spray in a row with no claim held (at or
        # short of its exit gate): where the plan may change (never on a
        # lane claim granted for the old way, nor half-way through a row)
        k = self.wk[self.wi]
        return (self.state == DONE or self.parked
                or ((k == WP_EXIT or k == WP_OUT) and not self.me.held
                    and self.state != SPRAYING))

    def _replan_here(self):
        # Out of the row I am in by the end I was heading for (its path
        # kept, empty, for the rules that act on the row I am in), then a
        # new plan for the rest from that end.
        j = self.wr[self.wi]
        d = self.wd[self.wi]
        side = SIDE_B if d == A_TO_B else SIDE_A
        rest = resume_path(self.plm, self._unsprayed(), j, A_TO_B if side == SIDE_A else B_TO_A)
        self.paths = [LocalPath(j, d, [])] + rest
        self.k = 1
        self._rebuild()
        self._goal()
        self._claim()

    def _revive(self):
        # Home with targets given up for a dead body: if one of those robots
        # is heard again (it was cut off, not dead), its body may have moved:
        # out again for every target not sprayed (a new plan, as at boot).
        # (checked every tick at home: kept small, so that MicroPython
        # keeps its call frame off the heap)
        for r in self.blockers:
            if self._heard_again(r):
                self.blockers = []
                self._plan_from_garage()
                self.counters.replans += 1
                self.state = GARAGE
                self.parked = True
                return True
        return False

    def _heard_again(self, r):
        i = self.peers.find(r)
        return i >= 0 and not self.peers.gone(i, self.now)

    def _back_off(self):
        # I am stopped, and in the way of a robot with right of way: I make
        # room at half speed until I am out of its way (the moves allowed by
        # _may_move keep me in the headland). First sideways away from its
        # line of motion (fw.pus/put, set by yield_to), else back the way I
        # came; never into the crop, never towards its line. If nothing is
        # free I still announce where I want to go, so that a robot behind
        # me can make room in turn.
        self.humble = self.stuck_ms > self.humble_ms
        i = avoid.yield_to(self)
        if i < 0:
            self.backing = False
            return
        self.fus = self.us
        self.fut = self.ut
        ps = -self.put
        pt = self.pus
        if (self.s - self.peers.s[i]) * ps + (self.t - self.peers.t[i]) * pt < 0:
            ps = -ps
            pt = -pt
        if self._escape(ps, pt):
            return
        # backing up helps unless the other robot comes the same way and
        # further than where I am
        if (-self.fus * self.pus - self.fut * self.put < 524288 or self._stops_short(i)) \
                and self._escape(-self.fus, -self.fut):
            return
        self.path_s = self.s - ((self.fus * self.cfg.safe_distance) >> 10)
        self.path_t = self.t - ((self.fut * self.cfg.safe_distance) >> 10)
        self.backing = False

    def _stops_short(self, i):
        # peer i's announced point is nearer to it than I am
        p = self.peers
        return hypot(p.ts[i] - p.s[i], p.tt[i] - p.t[i]) < hypot(self.s - p.s[i], self.t - p.t[i])

    def _escape(self, us, ut):
        self.us = us
        self.ut = ut
        if not self._may_move() or avoid.blocked(self):
            return False
        if not self.backing:
            self.backing = True
            self.counters.back_off += 1
            self.counters.peer = self.conflict_peer
        self.path_s = self.s + ((us * self.cfg.safe_distance) >> 10)
        self.path_t = self.t + ((ut * self.cfg.safe_distance) >> 10)
        v = self.cfg.speed >> 1
        self._vs = (us * v) >> 10
        self._vt = (ut * v) >> 10
        self._world_velocity()
        return True

    def _k_of(self, row):
        for k in range(len(self.paths)):
            if self.paths[k].row == row:
                return k
        return 0

    def _shift(self, level):
        # Step sideways to lane `level` at the current offset, then go on.
        self.level = level
        self.tmp_s = self._lane_at(level)
        self.tmp_on = True
        self._goal()

    def _detour(self):
        # Detours are lateral steps out of a headland lane, which runs along
        # t; the corners round the field ends (along s) have none.
        i = self.wi
        if i == 0 or self.ws[i - 1] != self.ws[i]:
            return
        dt = self._lane_dt(i)
        # Lane direction, not motion direction: who is ahead in the lane.
        self.us = 0
        self.ut = 1024 if dt >= 0 else -1024
        need = avoid.detour_level(self)
        top = 1 if self.inward else self.max_level
        if need > top:
            need = top
        if need > self.level and self.cfg.home_lane and claims.other_taken(self):
            need = self.level           # not onto a way claimed on the other lane
        if need > self.level:
            self.counters.detour_4 += 1
            self.counters.peer = self.detour_peer
            self._shift(need)
        elif need < self.level:
            self._shift(need)

    def _wp_on_home_lane(self, i):
        # waypoint i lies on the home lane
        return self.cfg.home_lane and self.ws[i] == lane_s(self.plm, self.side,
                                                           self.cfg.home_lane)

    def _lane_dt(self, i):
        # The way along t to waypoint i: from the waypoint before it, where
        # I came from (overshooting it, on a late fix, or pushed past it to
        # make room does not turn my lane direction round), else from here.
        if i:
            dt = self.wt[i] - self.wt[i - 1]
            if dt > self.cfg.arrive_mm or dt < -self.cfg.arrive_mm:
                return dt
        return self.wt[i] - self.t

    def _aim(self):
        es = self.goal_s - self.s
        et = self.goal_t - self.t
        d = hypot(es, et)
        self.dgoal = d
        self.us = scale(1024, es, d)
        self.ut = scale(1024, et, d)

    def _may_move(self):
        # May I make room in direction (us, ut)? Never across the crop: in or
        # next to the crop only along the rows; outside it not towards it
        # within a disc and a half, and not out beyond the detour lanes
        # towards the garages.
        r = self.cfg.radius + (self.cfg.radius >> 1)
        half = self.plm.spacing >> 1
        ds = -self.s if self.s < 0 else self.s - self.plm.length      # > 0: beside the row ends
        dt = -half - self.t if self.t < 0 else self.t - self.plm.row_t(self.plm.rows) - half
        if ds < r and dt < r:
            return -128 < self.ut < 128 and self._on_row_line()
        if ds >= r:
            inward = self.us if self.s < 0 else -self.us
            if inward > 128 and ds <= self.cfg.lane_offset and dt < r:
                return False        # no closer to the row ends than the lane
            out = ds - self.cfg.lane_offset
            if inward < -128 and out >= self.max_level * self.step + (self.step >> 1):
                return False
        if dt >= r:
            inward = self.ut if self.t < 0 else -self.ut
            if inward > 128 and dt <= self.cfg.lane_offset and ds < r:
                return False
        return True

    def _on_row_line(self):
        # near enough a row's line that my disc clears the crop rows beside it
        # (moving along the rows between two of them would drive into a crop row)
        d = self.t - self.plm.row_t(self.plm.row_of_t(self.t))
        return (d if d >= 0 else -d) < (self.plm.spacing >> 1) - self.cfg.radius - 50

    def _stopped(self):
        code = self.stop_code_next
        if code != self.stop_code:
            self.counters.count_stop(code, self.conflict_peer)
            self.stop_code = code
        self.state = WAITING
        if not self.backing:
            self.stuck_ms += self.cfg.tick_ms

    def _drive(self):
        # Full speed towards the goal; the last step lands on it (counted
        # from where the way commanded since the last fix took me).
        es = self.goal_s - self.s - self.dr_s
        et = self.goal_t - self.t - self.dr_t
        d = hypot(es, et)
        v = self.cfg.speed
        if d < self.step_mm:
            v = d * 1000 // self.cfg.tick_ms
        self._vs = scale(v, es, d)
        self._vt = scale(v, et, d)
        self._world_velocity()

    def _world_velocity(self):
        ux = self.plm.ux
        uy = self.plm.uy
        self.vx = mulq(self._vs, ux) - mulq(self._vt, uy)
        self.vy = mulq(self._vs, uy) + mulq(self._vt, ux)

    def _broadcast(self):
        m = self.me
        m.seq = (m.seq + 1) & 0xFFFF
        m.path_type = self.path_type
        m.direction = self.direction
        m.x = self.x
        m.y = self.y
        m.tx = self.plm.x_of(self.path_s, self.path_t)
        m.ty = self.plm.y_of(self.path_s, self.path_t)
        m.jc = self.row
        m.jl = self.last_row
        m.state = self.state
        m.tm = self._tm()
        self._echo()
        n = encode_into(m, self.txbuf)
        if n:
            self.hal.radio.send(self.txbuf, n)
            self.counters.frames_tx += 1

    def _echo(self):
        # Echo one peer whose posted claim I heard (in turn, when several
        # have one): it is granted only once all who could contest it did.
        # With none to echo, the echo slot carries a note instead: a robot
        # I took over and hear again is told so (firmware/takeover.py).
        m = self.me
        m.echo = m.echo_robot = m.echo_seq = 0
        j = self.echo_i
        for _ in range(self.peers.n):
            j = j + 1 if j + 1 < self.peers.n else 0
            if self._posted(j):
                m.echo = 1
                m.echo_robot = self.peers.its[j].robot
                m.echo_seq = self.peers.its[j].seq
                self.echo_i = j
                return
        if self.took:
            takeover.note(self)

    def _posted(self, j):
        # peer j has a claim posted (not in use yet), and I hear it
        it = self.peers.its[j]
        return (it.sides and not it.held
                and not self.peers.silent(j, self.now, self.cfg.peer_timeout_ms))
