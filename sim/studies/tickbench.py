# Time the firmware's tick by replaying one robot's recorded inputs.
# The SAME script runs under CPython and MicroPython (it imports only
# firmware.*, time and gc), so the two interpreters tick the same firmware on
# the same inputs:
#   python tickbench.py DIR [REPEATS]
#   MICROPYPATH=<repo root> micropython -X heapsize=64M tickbench.py DIR [REPEATS]
# DIR holds what sim/studies/bench.py recorded: config.txt, ticks.txt, inputs.bin.
# Prints one line "tickbench key=value ...": per-tick times in ns of the
# fastest repeat (each repeat is a fresh firmware) and the number of ticks
# whose motor command differs from the recorded run (0: same behaviour).
import gc
import sys
import time

from firmware.boards.memory import Hal
from firmware.field import PointLineMap
from firmware.gnss import LocalFrame
from firmware.robot import Config, Firmware
from firmware import itinerary

# the plain decode on both interpreters (CPython's per-process frame memo
# only pays where many robots share a process)
itinerary._MEMO = None

try:
    _clock = time.ticks_us          # MicroPython: µs, wraps; use ticks_diff
    _diff = time.ticks_diff
    _NS = 1000
except AttributeError:
    _clock = time.perf_counter_ns   # CPython: ns

    def _diff(a, b):
        return a - b
    _NS = 1


def _ints(words):
    return [int(w) for w in words]


def load_config(path):
    d = {}
    with open(path) as f:
        for line in f.read().split("\n"):
            w = line.split()
            if w:
                d[w[0]] = w[1:]
    v = lambda k: int(d[k][0])
    a1 = _ints(d["a1"])
    b1 = _ints(d["b1"])
    plm = PointLineMap((a1[0], a1[1]), (b1[0], b1[1]), v("spacing"), v("rows"))
    frame = LocalFrame(float(d["origin"][0]), float(d["origin"][1]))
    t = _ints(d.get("targets", []))
    targets = [(t[k], t[k + 1]) for k in range(0, len(t), 2)]
    g = _ints(d["garage"])
    return Config(v("robot"), v("priority"), plm, frame, targets, (g[0], g[1]),
                  speed=v("speed"), safe_distance=v("safe_distance"),
                  spray_ms=v("spray_ms"), tick_ms=v("tick_ms"), radius=v("radius"),
                  headland=v("headland"), peer_timeout_ms=v("peer_timeout_ms"),
                  avoid=v("avoid") != 0)


class Recording:
    def __init__(self, folder, nmea_max, frame_max):
        self.ms = []
        self.cmd = []
        self.nmea = []
        self.frames = []
        with open(folder + "/inputs.bin", "rb") as f:
            blob = f.read()
        with open(folder + "/ticks.txt") as f:
            lines = f.read().split("\n")
        at = 0
        for line in lines:
            w = line.split()
            if not w:
                continue
            v = _ints(w)
            self.ms.append(v[0])
            self.cmd.append((v[1], v[2], v[3]))
            n = v[4]
            self.nmea.append(blob[at:at + min(n, nmea_max)])
            at += n
            fr = []
            for n in v[5:]:
                if 0 < n <= frame_max:
                    fr.append(blob[at:at + n])
                at += n
            self.frames.append(fr)


def replay(cfg, rec, times):
    """Tick a fresh firmware through the recording; times[k] = ns of tick k."""
    hal = Hal(keep=False)
    fw = Firmware(cfg, hal)
    g = hal.gnss
    r = hal.radio
    m = hal.motors
    bad = 0
    gc.collect()
    for k in range(len(rec.ms)):
        g.feed(rec.nmea[k])
        r.deliver(rec.frames[k])
        now = rec.ms[k]
        t0 = _clock()
        fw.tick(now)
        t1 = _clock()
        times[k] = _diff(t1, t0) * _NS
        c = rec.cmd[k]
        if m.vx != c[0] or m.vy != c[1] or m.spray != c[2]:
            bad += 1
    return fw, bad


def main(folder, repeats):
    cfg = load_config(folder + "/config.txt")
    probe = Firmware(cfg, Hal(keep=False))
    rec = Recording(folder, len(probe.nmea), len(probe.rxbuf))
    n = len(rec.ms)
    times = [0] * n
    best = None
    for _ in range(repeats):
        fw, bad = replay(cfg, rec, times)
        total = 0
        for t in times:
            total += t
        if best is None or total < best[0]:
            best = (total, sorted(times), bad, fw)
    total, st, bad, fw = best
    impl = sys.implementation.name
    version = ".".join(str(v) for v in sys.implementation.version[:3])
    print("tickbench impl=%s version=%s ticks=%d repeats=%d mean_ns=%d p50_ns=%d p99_ns=%d max_ns=%d "
          "mismatches=%d peers=%d frames_rx=%d replans=%d"
          % (impl, version, n, repeats, total // n, st[n // 2], st[min(n - 1, (99 * n) // 100)],
             st[n - 1], bad, fw.peers.n, fw.counters.frames_rx, fw.counters.replans))


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 3)
