# Record one robot's inputs in a world run, then replay them into a fresh
# firmware instance through an allocation-free HAL, so the tick can be
# measured for heap allocations (MicroPython) with nothing else allocating.
# Used by test_alloc.py on the unix port and by tests/test_wasi.py on the
# 32-bit WASI build.
import gc
import sys

from firmware.boards import memory
from firmware.field import PointLineMap
from firmware.robot import Firmware
import world
from world import World

IS_MICROPYTHON = sys.implementation.name == "micropython"
TICK = 100


def paper_case():
    # the subject works rows 14 and 15 from the A side; three peers work
    # rows 1-4 from the B side: heard every tick, never in conflict
    return (PointLineMap((0, -9000), (16000, -9000), 1000, 19), 0, 16000)


# measured ticks per case (warm-up, measured, under heap_lock): on the paper
# field the window holds the subject's claim for its second row (posted,
# echoed, granted), its echoes of the peers' claims, and its second spray
# with the NVS record's write
WINDOWS = {"paper_case": (420, 220, 20), "km_case": (60, 200, 20)}


def km_case():
    # rows 1 km long, far from A1's x: big coordinates and distances
    return (PointLineMap((-400000, -9000), (600000, -9000), 1000, 19), -400000, 1000000)


class Recording:
    def __init__(self):
        self.nmea = bytearray()
        self.noff = [0]
        self.frames = bytearray()
        self.foff = [0]
        self.ftick = [0]
        self.cmd = []


class _RecGnss(memory.Gnss):
    def __init__(self, rec):
        memory.Gnss.__init__(self)
        self.rec = rec

    def read_into(self, buf):
        n = memory.Gnss.read_into(self, buf)
        self.rec.nmea.extend(buf[0:n])
        self.rec.noff.append(len(self.rec.nmea))
        return n


class _RecRadio(memory.Radio):
    def __init__(self, rec):
        memory.Radio.__init__(self)
        self.rec = rec

    def recv_into(self, buf):
        n = memory.Radio.recv_into(self, buf)
        if n:
            self.rec.frames.extend(buf[0:n])
            self.rec.foff.append(len(self.rec.frames))
        return n


def y(j):
    return -9000 + (j - 1) * 1000


def subject(case):
    """Targets and garage of the measured robot (robot 0, priority 0)."""
    plm, x0, length = case
    return [(x0 + length // 4 - 1200, y(14)), (x0 + length - 2000, y(15))], (x0 - 2500, y(10))


def subject_config(case):
    from firmware.gnss import LocalFrame
    from firmware.robot import Config
    targets, garage = subject(case)
    return Config(0, 0, case[0], LocalFrame(world.ORIGIN[0], world.ORIGIN[1]),
                  targets, garage, tick_ms=TICK)


def record(case, ticks):
    plm, x0, length = case
    w = World(plm)
    targets, garage = subject(case)
    subj = w.add(0, 0, targets, garage)
    for i in range(3):
        w.add(i + 1, i + 1, [(x0 + 3000 * (i + 1), y(i + 1)), (x0 + 2000, y(4))],
              (x0 + length + 2500, y(i + 2)))
    return record_world(w, subj, ticks)


def record_world(w, subj, ticks):
    """Run world w for `ticks`, recording body subj's inputs and commands:
    -> (its firmware, the Recording)."""
    rec = Recording()
    hal = subj.hal
    hal.gnss = _RecGnss(rec)
    hal.radio = _RecRadio(rec)
    for _ in range(ticks):
        w.step()
        rec.ftick.append(len(rec.foff) - 1)
        m = subj.hal.motors
        rec.cmd.append((m.vx, m.vy, m.spray))
    return subj.fw, rec


def save(rec, folder):
    # for a guest that cannot afford to record (the WASI build: 1 MB heap)
    with open(folder + "/nmea.bin", "wb") as f:
        f.write(rec.nmea)
    with open(folder + "/frames.bin", "wb") as f:
        f.write(rec.frames)
    with open(folder + "/index.txt", "w") as f:
        for row in (rec.noff, rec.foff, rec.ftick):
            f.write(" ".join(str(v) for v in row) + "\n")
        for c in rec.cmd:
            f.write("%d %d %d\n" % c)


def load(folder):
    rec = Recording()
    with open(folder + "/nmea.bin", "rb") as f:
        rec.nmea = f.read()
    with open(folder + "/frames.bin", "rb") as f:
        rec.frames = f.read()
    with open(folder + "/index.txt") as f:
        lines = f.read().split("\n")
    rec.noff = [int(v) for v in lines[0].split()]
    rec.foff = [int(v) for v in lines[1].split()]
    rec.ftick = [int(v) for v in lines[2].split()]
    rec.cmd = []
    for line in lines[3:]:
        if line:
            v = line.split()
            rec.cmd.append((int(v[0]), int(v[1]), int(v[2])))
    return rec


class ReplayHal(memory.Hal):
    # the recording fed tick by tick from blobs and offsets made once
    # (memory.py's replay feeding: nothing allocates), the commands logged
    def __init__(self, rec):
        memory.Hal.__init__(self, keep=False, log=len(rec.cmd))
        self.rec = rec
        self.nmea = bytes(rec.nmea)
        self.frames = bytes(rec.frames)
        self.radio.source(self.frames, rec.foff, rec.foff[1:])

    def at(self, k):
        r = self.rec
        self.gnss.feed(self.nmea, r.noff[k], r.noff[k + 1])
        self.radio.due(r.ftick[k], r.ftick[k + 1])
        self.motors.k = k


def replay(fw, hal, k0, k1):
    for k in range(k0, k1):
        hal.at(k)
        fw.tick(k * TICK)


def measure(case, warm=60, n=200, locked=20):
    recorded, rec = record(case, warm + n + locked)
    return measure_replay(recorded.cfg, rec, warm, n, locked)


def measure_replay(cfg, rec, warm=60, n=200, locked=20, collect=True):
    """(firmware, bytes allocated, mem_total delta, heap_lock ok, same cmds)."""
    hal = ReplayHal(rec)
    fw = Firmware(cfg, hal)
    replay(fw, hal, 0, warm)
    import micropython
    if collect:
        gc.collect()
    gc.disable()
    a0 = gc.mem_alloc()
    t0 = micropython.mem_total()
    replay(fw, hal, warm, warm + n)
    a1 = gc.mem_alloc()
    t1 = micropython.mem_total()
    ok = True
    micropython.heap_lock()
    try:
        replay(fw, hal, warm + n, warm + n + locked)
    except MemoryError:
        ok = False
    micropython.heap_unlock()
    if collect:
        gc.enable()
    m = hal.motors
    same = True
    for k in range(warm + n + locked):
        if (m.lvx[k], m.lvy[k], m.lspray[k]) != rec.cmd[k]:
            same = False
    return fw, a1 - a0, t1 - t0, ok, same
