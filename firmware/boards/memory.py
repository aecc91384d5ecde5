# In-memory devices: the HAL of a robot whose world is a program. The sim's
# robot processes and in-process transport, the firmware tests' kinematic
# world and the bench's replays all drive the firmware through these, so the
# same device behaviour (what is truncated, queued, dropped) holds in every
# one of them. MicroPython-safe; no call the firmware makes (read_into,
# recv_into, send without keeping, command, write) allocates.
#
# Each input device is fed by its host between ticks, either with fresh
# bytes (feed / deliver) or with a stretch of a recording (a blob and
# offsets made once: Gnss.feed with offsets, Radio.source and due), which
# reads without allocating.


def copy_into(buf, src, a, b):
    """src[a:b] into buf from 0, cut to len(buf); -> bytes copied (no slice
    is read: a slice read allocates on MicroPython)."""
    n = b - a
    if n > len(buf):
        n = len(buf)        # a real UART or radio chip drops the overflow too
    if a == 0 and n == len(src):
        buf[0:n] = src      # (slice assignment does not allocate)
        return n
    i = 0
    while i < n:
        buf[i] = src[a + i]
        i += 1
    return n


class Gnss:
    """The receiver's bytes for the coming tick, read once."""

    def __init__(self):
        self.src = b""
        self.a = self.b = 0

    def feed(self, data, a=0, b=-1):
        self.src = data
        self.a = a
        self.b = len(data) if b < 0 else b

    def read_into(self, buf):
        n = copy_into(buf, self.src, self.a, self.b)
        self.a = self.b
        return n


class Radio:
    """Frames received, oldest first, read by the firmware up to its limit
    per tick; what it has not read waits, up to QUEUE frames (a full queue
    drops the oldest). An empty or oversize frame is rejected by the radio
    chip (counted in `dropped`). Sent frames go to `outbox` (as bytes), or
    are only counted (keep=False, as a replay needs)."""
    QUEUE = 256

    def __init__(self, keep=True):
        self.inbox = []
        self.outbox = []
        self.keep = keep
        self.sent = 0
        self.dropped = 0
        self.blob = b""             # frames read in place (replay)
        self.lo = self.hi = ()
        self.fi = self.fend = 0

    def deliver(self, frames):
        self.inbox.extend(frames)
        over = len(self.inbox) - self.QUEUE
        if over > 0:
            del self.inbox[:over]
            self.dropped += over

    def source(self, blob, lo, hi):
        """Frames read in place: frame j is blob[lo[j]:hi[j]] (a recording,
        or the message a board received them in); set once."""
        self.blob = blob
        self.lo = lo
        self.hi = hi

    def due(self, fi, fend):
        """Frames fi..fend-1 of the source are received now (before the queue)."""
        self.fi = fi
        self.fend = fend

    def take(self):
        """The frames sent since the last take."""
        out = self.outbox
        self.outbox = []
        return out

    def send(self, buf, n):
        self.sent += 1
        if self.keep:
            self.outbox.append(bytes(buf[0:n]))

    def _in_place(self, buf):
        # (its own small function: MicroPython puts big call frames on the heap)
        i = self.fi
        self.fi = i + 1
        return copy_into(buf, self.blob, self.lo[i], self.hi[i])

    def recv_into(self, buf):
        if self.fi < self.fend:
            return self._in_place(buf)
        while self.inbox:
            f = self.inbox.pop(0)
            if 0 < len(f) <= len(buf):
                return copy_into(buf, f, 0, len(f))
            self.dropped += 1
        return 0


class Motors:
    """The last command; with log=N, also command k of N at index `k` (set
    by the host), for a replay to compare after the run."""

    def __init__(self, log=0):
        self.vx = self.vy = self.spray = 0
        self.k = 0
        self.log = log
        if log:
            self.lvx = [0] * log
            self.lvy = [0] * log
            self.lspray = [0] * log

    def command(self, vx, vy, spray):
        self.vx = vx
        self.vy = vy
        self.spray = spray
        if self.log:
            self.lvx[self.k] = vx
            self.lvy[self.k] = vy
            self.lspray[self.k] = spray


class Nvs:
    """A flash page: the last record written survives the firmware (a new
    firmware on the same HAL finds it). The record is copied into a page
    made once, as a board's driver would, so the firmware's write path
    allocates nothing; `data` gives (and replaces) the record as bytes."""

    def __init__(self, size=64):
        self.page = bytearray(size)
        self.n = 0
        self.writes = 0

    @property
    def data(self):
        return bytes(self.page[0:self.n])

    @data.setter
    def data(self, v):
        if len(v) > len(self.page):
            self.page = bytearray(len(v))
        self.n = copy_into(self.page, v, 0, len(v))

    def read_into(self, buf):
        return copy_into(buf, self.page, 0, self.n)

    def write(self, buf, n):
        if n > len(self.page):
            self.page = bytearray(n)    # (a bigger page, once)
        copy_into(self.page, buf, 0, n)
        self.n = n
        self.writes += 1


class Hal:
    """The four devices the firmware uses. nvs: a store to use (one that a
    rebooted firmware should find), False for none, None for a new one."""

    def __init__(self, nvs=None, keep=True, log=0):
        self.gnss = Gnss()
        self.radio = Radio(keep)
        self.motors = Motors(log)
        if nvs is None:
            nvs = Nvs()
        if nvs is not False:
            self.nvs = nvs
