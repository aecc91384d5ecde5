# A minimal kinematic stand-in for the world, for firmware behaviour tests.
# Runs under CPython and MicroPython. Bodies are holonomic discs that move by
# the commanded velocity each tick; GNSS is real NMEA (GGA) from the true
# position; the radio delivers every frame of tick k to all others at k+1,
# optionally dropping frames of chosen robots. Each body has an in-memory
# NVS device, and World.reboot() replaces a body's firmware by a new one
# that boots where the body stands. Ground truth of spraying: each body's
# completed spray runs (where, how long), in Body.sprays.
from firmware.boards import memory
from firmware.boards.memory import Nvs
from firmware.field import PointLineMap
from firmware.gnss import LocalFrame
from firmware.robot import Config, Firmware
import math

from sim.world import nmea

ORIGIN = (34.2, 117.2)


def paper_map():
    return PointLineMap((0, -9000), (16000, -9000), 1000, 19)


class Hal(memory.Hal):
    # nvs: the store to keep (a Nvs), or None for a body without one
    def __init__(self, nvs=None):
        memory.Hal.__init__(self, nvs if nvs is not None else False)


class Body:
    def __init__(self, fw, hal, x, y):
        self.fw = fw
        self.hal = hal
        self.x = float(x)          # mm
        self.y = float(y)
        self.mute = False          # True: its frames are lost
        self.deaf = False          # True: it receives nothing
        self.unheard_by = ()       # bodies that do not receive its frames
        self.gnss_on = True
        self.fix_every = 1         # ticks from one fix to the next (a slow receiver)
        self.quality = 4
        self.path = []
        self.start_ms = 0          # the firmware is switched on at this time
        self.heading = None        # rad; None until the first move
        self.sprays = []           # completed spray runs: (x, y, ms)
        self.spray_ms = 0          # the current run so far
        self.boots = [(0, x, y)]   # (ms, x, y) of each firmware start
        self.coast = (0, 0, 0)     # (vx, vy, until ms): driving on after a death


class World:
    def __init__(self, plm=None, tick_ms=100, turn_rate=90.0):
        self.plm = plm if plm is not None else paper_map()
        self.frame = LocalFrame(ORIGIN[0], ORIGIN[1])
        self.tick_ms = tick_ms
        self.turn = math.radians(turn_rate) * tick_ms / 1000.0   # rad per tick
        self.bodies = []
        self.now = 0
        self.min_dist = 1e9
        self.min_pair = None
        self.opposite_in_row = 0   # ticks with two robots in a row, opposite ways
        self.in_row_log = []       # per tick: [(robot, row or 0), ...]

    def add(self, robot, priority, targets, garage, start=None, start_ms=0, nvs=True, **kw):
        cfg = Config(robot, priority, self.plm, self.frame, targets, garage,
                     tick_ms=self.tick_ms, **kw)
        hal = Hal(Nvs() if nvs else None)
        fw = Firmware(cfg, hal)
        p = start if start is not None else garage
        b = Body(fw, hal, p[0], p[1])
        b.start_ms = start_ms
        b.boots = [(start_ms, b.x, b.y)]
        self.bodies.append(b)
        return b

    def reboot(self, b, after_ms=0, keep_nvs=True, coast_ms=0):
        """b's firmware dies now; a new one with the same configuration
        starts after_ms later where the body stands (it stops meanwhile,
        after driving on for coast_ms on the last command: the motor
        watchdog). keep_nvs: the new one finds the NVS as the old one left
        it, else the store is new and empty (a body without one stays
        without)."""
        m = b.hal.motors
        b.coast = (m.vx, m.vy, self.now + coast_ms)
        nvs = getattr(b.hal, "nvs", None)
        if nvs is not None and not keep_nvs:
            nvs = Nvs()
        b.hal = Hal(nvs)
        b.fw = Firmware(b.fw.cfg, b.hal)
        b.start_ms = self.now + after_ms
        b.boots.append((b.start_ms, b.x, b.y))
        self._end_spray(b)

    def step(self):
        t_s = self.now / 1000.0
        for b in self.bodies:
            if b.gnss_on and (self.now // self.tick_ms) % b.fix_every == 0:
                lat, lon = nmea.to_latlon(ORIGIN[0], ORIGIN[1], b.x / 1000.0, b.y / 1000.0)
                b.hal.gnss.feed(nmea.gga(lat, lon, t_s, quality=b.quality))
        for b in self.bodies:
            if self.now >= b.start_ms:
                b.fw.tick(self.now)
        for b in self.bodies:
            for f in b.hal.radio.take():
                if b.mute:
                    continue
                for o in self.bodies:
                    # (a radio that is switched off hears nothing)
                    if (o is not b and not o.deaf and self.now >= o.start_ms
                            and o not in b.unheard_by):
                        o.hal.radio.deliver((f,))
            self._spray(b)
            self._move(b)
            b.path.append((b.x, b.y))
        self._distances()
        self._rows()
        self.now += self.tick_ms

    def _spray(self, b):
        # a run of spraying ticks at one spot (the body stands while it sprays)
        if b.hal.motors.spray and self.now >= b.start_ms:
            b.spray_ms += self.tick_ms
        else:
            self._end_spray(b)

    def _end_spray(self, b):
        if b.spray_ms:
            b.sprays.append((b.x, b.y, b.spray_ms))
            b.spray_ms = 0

    def _move(self, b):
        # Turn in place towards the commanded direction, then drive.
        vx, vy = b.hal.motors.vx, b.hal.motors.vy
        if self.now < b.coast[2]:
            vx, vy = b.coast[0], b.coast[1]
        if vx == 0 and vy == 0:
            return
        want = math.atan2(vy, vx)
        if b.heading is None or self.turn <= 0:
            b.heading = want
        err = (want - b.heading + math.pi) % (2 * math.pi) - math.pi
        if abs(err) > self.turn:
            b.heading += self.turn if err > 0 else -self.turn
            return
        b.heading = want
        b.x += vx * self.tick_ms / 1000.0
        b.y += vy * self.tick_ms / 1000.0

    def _distances(self):
        n = len(self.bodies)
        for i in range(n):
            for j in range(i + 1, n):
                a = self.bodies[i]
                c = self.bodies[j]
                d = ((a.x - c.x) ** 2 + (a.y - c.y) ** 2) ** 0.5
                if d < self.min_dist:
                    self.min_dist = d
                    self.min_pair = (i, j, self.now)

    def row_of(self, b):
        # Ground truth: the row whose corridor the body is in, between the
        # row ends, else 0.
        s = self.plm.s_of(int(b.x), int(b.y))
        t = self.plm.t_of(int(b.x), int(b.y))
        if s <= 0 or s >= self.plm.length:
            return 0
        j = self.plm.row_of_t(t)
        if abs(t - self.plm.row_t(j)) * 2 >= self.plm.spacing:
            return 0
        return j

    def _rows(self):
        seen = {}
        log = []
        for b in self.bodies:
            j = self.row_of(b)
            log.append((b.fw.cfg.robot, j))
            if not j or self.now < b.start_ms or b.fw.path_type != 0:
                continue        # (no way along the row: not running yet, or
                                # a restart listening before it plans)
            # heading along the row: +1 towards B, -1 towards A
            d = 1 if b.fw.direction == 0 else -1
            if j in seen and seen[j] != d:
                self.opposite_in_row += 1
            seen[j] = d
        self.in_row_log.append(log)

    def done(self):
        for b in self.bodies:
            if b.fw.state != 7:
                return False
        return True

    def run(self, max_s=600, until=None):
        for _ in range(int(max_s * 1000 // self.tick_ms)):
            self.step()
            if until is not None and until(self):
                return True
            if until is None and self.done():
                return True
        return False

    # -- ground truth for the reboot tests --------------------------------------
    def field(self, x, y):
        return self.plm.s_of(int(x), int(y)), self.plm.t_of(int(x), int(y))

    def spray_counts(self, b, spray_ms=3000):
        """How often each of b's targets was sprayed: complete spray runs
        (the whole spray time) on the target's row line within 0.1 m of its
        projection."""
        plm = self.plm
        tg = [self.field(p[0], p[1]) for p in b.fw.cfg.targets]
        counts = [0] * len(tg)
        for x, y, ms in b.sprays:
            if ms < spray_ms:
                continue
            s, t = self.field(x, y)
            for k in range(len(tg)):
                sp, tp = tg[k]
                if plm.row_of_t(t) == plm.row_of_t(tp) and abs(s - sp) <= 100:
                    counts[k] += 1
        return counts

    def corridor(self, t):
        # the row whose corridor t is in, 0 beside the field
        half = self.plm.spacing // 2
        if t < -half or t >= self.plm.row_t(self.plm.rows) + half:
            return 0
        return self.plm.row_of_t(t)

    def row_violations(self, b):
        """Moves between the row ends from one row corridor into another (or
        in from beside the field): driving across crop rows."""
        bad = []
        prev = None
        for x, y in b.path:
            s, t = self.field(x, y)
            inside = 0 < s < self.plm.length
            here = self.corridor(t)
            if prev is not None and inside and prev[0] and here != prev[1]:
                bad.append((int(x), int(y)))
            prev = (inside, here)
        return bad

    def crop_hits(self, b, radius=300):
        """Ticks with b's disc over a crop row between the row ends."""
        plm = self.plm
        half = plm.spacing // 2
        n = 0
        for x, y in b.path:
            s, t = self.field(x, y)
            if s <= -radius or s >= plm.length + radius:
                continue
            crop = ((t + plm.spacing) // plm.spacing) * plm.spacing - half  # nearest
            if abs(t - crop) < radius:
                n += 1
        return n

    def home(self, b):
        g = b.fw.cfg.garage
        return b.fw.state == 7 and abs(b.x - g[0]) < 50 and abs(b.y - g[1]) < 50

