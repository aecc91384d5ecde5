"""Fixed-size table of the peers heard on the radio.

Each slot keeps the last itinerary of one robot, when it was heard and its
position in field coordinates. Nothing is ever removed: a peer that falls
silent keeps its last claimed row and position (the firmware never assumes a
silent robot has left). Updating is allocation-free.

Frames of a peer that are not newer than its last one (duplicates, reordered
frames) are dropped, unless the peer has been silent for longer than
`timeout`: a robot that reboots counts its seq from 1 again, and without this
its new frames would look old for up to 32768 frames (an hour at 10 Hz)
while its stale claim stood.
"""
from firmware.itinerary import Itinerary


def age(now, then):
    # ms from `then` to `now`, correct across a 2**30 wrap of a board's
    # ticks_ms (as time.ticks_diff) and for plain growing host times.
    d = (now - then) & 0x3FFFFFFF
    if d >= 0x20000000:
        d -= 0x40000000
    return d


class PeerTable:
    def __init__(self, size, timeout=None):
        self.size = size
        self.timeout = timeout                       # ms; None: seq order only
        self.n = 0                                   # slots in use (0..n-1)
        self.its = [Itinerary() for _ in range(size)]
        self.heard = [0] * size                      # ms of the last frame
        self.s = [0] * size                          # field coordinates, mm
        self.t = [0] * size
        self.ts = [0] * size                         # where it is driving to
        self.tt = [0] * size
        self.dropped = 0                             # frames of robots beyond `size`
        self.old = 0                                 # duplicate / out-of-order frames

    def find(self, robot):
        for i in range(self.n):
            if self.its[i].robot == robot:
                return i
        return -1

    def update(self, it, now, plm):
        """Store a decoded frame; returns False if it was old or had no slot."""
        i = self.find(it.robot)
        if i < 0:
            if self.n == self.size:
                self.dropped += 1
                return False
            i = self.n
            self.n += 1
        elif not _newer(it.seq, self.its[i].seq) and not self._restarted(i, now):
            self.old += 1
            return False
        self.its[i].copy_from(it)
        self.heard[i] = now
        self.s[i] = plm.s_of(it.x, it.y)
        self.t[i] = plm.t_of(it.x, it.y)
        self.ts[i] = plm.s_of(it.tx, it.ty)
        self.tt[i] = plm.t_of(it.tx, it.ty)
        return True

    def _restarted(self, i, now):
        # silent for longer than the timeout: a new stream (a reboot) may begin
        return self.timeout is not None and age(now, self.heard[i]) > self.timeout

    def silent(self, i, now, timeout):
        return age(now, self.heard[i]) > timeout


def _newer(a, b):
    # 16-bit sequence numbers with wrap (RFC 1982 style)
    d = (a - b) & 0xFFFF
    return 0 < d < 0x8000
