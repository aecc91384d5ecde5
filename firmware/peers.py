"""Fixed-size table of the peers heard on the radio.

Each slot keeps the last itinerary of one robot, when it was heard and its
position in field coordinates. Nothing is ever removed: a peer that falls
silent keeps its last claimed row and position (the firmware never assumes a
silent robot has left). Updating is allocation-free.

A full table makes room for the robots that matter: a frame of a robot not
in the table evicts the peer farthest from me if that one is farther than
the newcomer (`evicted`); otherwise the newcomer is dropped (`dropped`).
So the table always holds the `size` nearest robots heard (by their last
known positions), and no robot nearer than one it keeps is ever ignored.

Each slot also keeps the frame's transit time (`lag`, ms: its age when it
arrived, from the GNSS time it carries), so that `info_age` tells how old
what I know of a peer is: the firmware grows a peer's possible position by
its speed times that age.

With a limited radio range (`range_mm`), silence means two different
things: a peer that falls silent well within range may have died there and
keeps its place and claims, as any silent peer; one that was last heard at
the edge of the range has driven out of it (`away`) and is ignored until it
is heard again. (A robot that dies exactly at the edge of another's range is
then not avoided by that one: the price of a short radio.)

Echoes (rule 5 of the headland rules, firmware/claims.py): while I have a
lane claim posted (`post_seq`: the seq of my first frame that carries it),
a peer's frame that echoes me with a seq at or after it tells me that the
peer has heard my claim (`acked`); `post(seq)` starts a new claim with no
peer having acked it. A peer silent for longer than `gone` ms is taken for
dead (`gone`): it is no longer asked to ack.

Frames of a peer that are not newer than its last one (duplicates, reordered
frames) are dropped, unless the peer has been silent for longer than
`timeout`: a robot that reboots counts its seq from 1 again, and without this
its new frames would look old for up to 32768 frames (an hour at 10 Hz)
while its stale claim stood.
"""
from firmware.fixed import get32, hypot
from firmware.itinerary import Itinerary


def age(now, then):
    # ms from `then` to `now`, correct across a 2**30 wrap of a board's
    # ticks_ms (as time.ticks_diff) and for plain growing host times.
    d = (now - then) & 0x3FFFFFFF
    if d >= 0x20000000:
        d -= 0x40000000
    return d


class PeerTable:
    def __init__(self, size, timeout=None, range_mm=0, edge_mm=0, robot=0, gone_ms=0):
        self.size = size
        self.robot = robot                           # my id (echoes of me)
        self.gone_ms = gone_ms                       # silent so long: dead (0: never)
        self.post_seq = 0                            # my posted claim's first seq
        self.acked = [0] * size                      # it has heard my posted claim
        self.timeout = timeout                       # ms; None: seq order only
        self.range = range_mm                        # the radio's range (0: unlimited)
        self.edge = edge_mm
        self.fs = [0] * size                         # where I was when it was last heard
        self.ft = [0] * size                         # (field mm)
        self.n = 0                                   # slots in use (0..n-1)
        self.its = [Itinerary() for _ in range(size)]
        self.heard = [0] * size                      # ms of the last frame
        self.s = [0] * size                          # field coordinates, mm
        self.t = [0] * size
        self.ts = [0] * size                         # where it is driving to
        self.tt = [0] * size
        self.lag = [0] * size                        # ms the last frame was in transit
        self.ms = self.mt = 0                        # my position (field mm), set by the owner
        self.dropped = 0                             # frames of robots beyond `size`
        self.evicted = 0                             # far peers replaced by nearer ones
        self.old = 0                                 # duplicate / out-of-order frames
        self.last = -1                               # slot of the last frame update stored
        self.slot_of = bytearray(256)                # robot id -> its slot + 1 (0: none)
        # The farthest peer kept, while the table is full (newcomers are
        # measured against it): found again only when I have moved, or it
        # came nearer; a peer that moved farther than it takes its place.
        self._fk = -1                                # its slot (-1: to be found)
        self._fd = 0                                 # its Chebyshev distance
        self._fms = self._fmt = 0                    # where I was then

    def find(self, robot):
        if 0 <= robot < 256:
            return self.slot_of[robot] - 1
        return -1

    def update(self, it, now, plm, lag=0):
        """Store a decoded frame (its transit time `lag` ms); returns False
        if it was old or had no slot. Set `ms`, `mt` (my position, field mm)
        first: a full table keeps the nearest robots."""
        i = self.find(it.robot)
        if i < 0:
            i = self._slot(it, plm)
            if i < 0:
                return False
            self._goal(i, it, plm)
        elif not _newer(it.seq, self.its[i].seq) and not self._restarted(i, now):
            self.old += 1
            return False
        elif self.its[i].tx != it.tx or self.its[i].ty != it.ty:
            # (the point it drives to changes a few times per row: most
            # frames need only their position mapped)
            self._goal(i, it, plm)
        self.last = i
        self.its[i].copy_from(it)
        self._echoed(i, it)
        self.heard[i] = now
        self.lag[i] = lag
        self.s[i] = plm.s_of(it.x, it.y)
        self.t[i] = plm.t_of(it.x, it.y)
        self.fs[i] = self.ms
        self.ft[i] = self.mt
        if self._fk >= 0:
            self._moved(i)
        return True

    def _moved(self, i):
        # peer i's position changed: keep the farthest one known
        d = self.cheb(i)
        if i == self._fk:
            if d < self._fd:
                self._fk = -1
            else:
                self._fd = d
        elif d > self._fd or (d == self._fd and i < self._fk):
            self._fk = i
            self._fd = d

    def body(self, rec, o, plm, heard):
        """Put a silent robot in the table as a robot's record kept it (at
        rec[o]: its id, then its last position and announced point, world
        mm, 4 bytes each), last heard at `heard` (a reboot restoring them);
        -> its slot, or -1 (heard already, or no room)."""
        if self.find(rec[o]) >= 0 or self.n >= self.size:
            return -1
        i = self.n
        self.n += 1
        self._fk = -1
        it = self.its[i]
        it.robot = rec[o]
        self.slot_of[rec[o]] = i + 1
        it.seq = it.state = it.sides = it.held = it.jc = it.jl = 0
        it.x = get32(rec, o + 1)
        it.y = get32(rec, o + 5)
        it.tx = get32(rec, o + 9)
        it.ty = get32(rec, o + 13)
        self.heard[i] = heard
        self.lag[i] = self.acked[i] = 0
        self.s[i] = self.fs[i] = plm.s_of(it.x, it.y)
        self.t[i] = self.ft[i] = plm.t_of(it.x, it.y)
        self.ts[i] = plm.s_of(it.tx, it.ty)     # (not _goal: one call more would
        self.tt[i] = plm.t_of(it.tx, it.ty)     # put this frame on the heap)
        return i

    def _goal(self, i, it, plm):
        # where peer i drives to, in field coordinates
        self.ts[i] = plm.s_of(it.tx, it.ty)
        self.tt[i] = plm.t_of(it.tx, it.ty)

    def _echoed(self, i, it):
        # its frame echoes my posted claim
        if it.echo and it.echo_robot == self.robot and _at_or_after(it.echo_seq, self.post_seq):
            self.acked[i] = 1

    def _slot(self, it, plm):
        # a slot for a robot not in the table, or -1
        if self.n < self.size:
            self.n += 1
            self._fk = -1
            self.acked[self.n - 1] = 0
            self.slot_of[it.robot] = self.n
            return self.n - 1
        i = self._farthest(_cheb(plm.s_of(it.x, it.y) - self.ms, plm.t_of(it.x, it.y) - self.mt))
        if i < 0:
            self.dropped += 1
        else:
            self.evicted += 1
            self.acked[i] = 0
            self.slot_of[self.its[i].robot] = 0
            self.slot_of[it.robot] = i + 1
        return i

    def _farthest(self, far):
        # slot of the peer farthest from me (Chebyshev mm; the first such
        # slot), if farther than `far`; else -1
        if self._fk < 0 or self._fms != self.ms or self._fmt != self.mt:
            self._find_farthest()
        return self._fk if self._fd > far else -1

    def _find_farthest(self):
        k = -1
        far = -1
        for i in range(self.n):
            d = self.cheb(i)
            if d > far:
                far = d
                k = i
        self._fk = k
        self._fd = far
        self._fms = self.ms
        self._fmt = self.mt

    def cheb(self, i):
        """Chebyshev distance (mm) from me to peer i's last position."""
        return _cheb(self.s[i] - self.ms, self.t[i] - self.mt)

    def crowd(self):
        """Chebyshev mm to the farthest peer kept when the table is full (a
        nearer newcomer would evict it); unbounded while there is room."""
        if self.n < self.size:
            return 0x3fffffff
        return self.cheb(self._farthest(-1))

    def info_age(self, i, now):
        """ms since peer i's last frame was sent (arrival age + transit)."""
        return age(now, self.heard[i]) + self.lag[i]

    def _restarted(self, i, now):
        # silent for longer than the timeout: a new stream (a reboot) may begin
        return self.timeout is not None and age(now, self.heard[i]) > self.timeout

    def away(self, i, now):
        """Peer i fell silent at the edge of my radio's range: it has driven
        out of range (alive: its last position and claim are not kept). A
        peer that falls silent well within range keeps both: it may be dead
        there, or cut off."""
        return (self.range > 0 and age(now, self.heard[i]) > self.timeout
                and hypot(self.s[i] - self.fs[i], self.t[i] - self.ft[i])
                >= self.range - self.edge)

    def post(self, seq):
        """A new claim of mine, first sent with `seq`: nobody has heard it."""
        self.post_seq = seq
        for i in range(self.n):
            self.acked[i] = 0

    def gone(self, i, now):
        """Peer i has been silent for so long that it is taken for dead."""
        return self.gone_ms > 0 and age(now, self.heard[i]) > self.gone_ms

    def silent(self, i, now, timeout):
        return age(now, self.heard[i]) > timeout


def _cheb(a, b):
    a = a if a >= 0 else -a
    b = b if b >= 0 else -b
    return a if a > b else b


def _at_or_after(a, b):
    # 16-bit sequence numbers: a is b or newer
    return ((a - b) & 0xFFFF) < 0x8000


def _newer(a, b):
    # 16-bit sequence numbers with wrap (RFC 1982 style)
    d = (a - b) & 0xFFFF
    return 0 < d < 0x8000
