"""GNSS injection: NMEA GGA + RMC per robot from the true position.

GNSS faults (sim.faults.schedule.GNSS, after PX4's failure injection) act per
robot they hit while active. The base noise is drawn exactly as without
faults (for every robot at every fix), and each fault draws from its own
stream [seed, 0xFB, fault.index], the same draws whatever the other faults
do, so adding a fault never changes another's draws. Per fix, in order:
gnss_off (nothing), gnss_slow (nothing between its fixes), gnss_stuck (the
last sentences the robot got, time fields included), else a fix built with
gnss_wrong's offset, gnss_noise's noise and gnss_degraded's quality; then
gnss_garbage replaces whole sentences by noise bytes on the wire.
"""
import math

import numpy as np

from sim.faults.schedule import GNSS
from sim.world import nmea

FIX_QUALITY = {"rtk": 4, "float": 5, "dgps": 2, "gps": 1, "none": 0}
_RMC_MODE = {4: "R", 5: "F", 2: "D", 1: "A", 0: "N"}
_DEGRADED = {"float": 5, "single": 1, "none": 0}
# GGA qualities from worst to best: a degraded fault never improves a fix
_RANK = {0: 0, 1: 1, 2: 2, 5: 3, 4: 4}
_FAULT_STREAM = 0xFB


class _GnssFault:
    def __init__(self, fault, seed, every, tick_s):
        self.fault = fault
        self.kind = fault.kind
        self.p = fault.params
        self.rng = np.random.default_rng([seed, _FAULT_STREAM, fault.index])
        if self.kind == "gnss_slow":
            # fixes only every `skip` of the receiver's own fixes
            self.skip = max(1, round(1.0 / (self.p["rate"] * tick_s * every)))

    def draw(self):
        """This fault's draws for one fix of one robot it hits."""
        if self.kind == "gnss_noise":
            return self.rng.normal(0.0, self.p["sigma"], 2)
        if self.kind == "gnss_garbage":
            return self.rng.random(2) < self.p["p"]     # GGA, RMC
        return None


class GnssInjector:
    def __init__(self, origin, rate_hz, tick_s, noise_m=0.0, fix="rtk", seed=0, faults=()):
        self.origin = origin
        self.every = max(1, round(1.0 / (rate_hz * tick_s)))   # ticks per fix
        self.tick_ms = int(round(tick_s * 1000))
        self.noise = noise_m
        self.quality = FIX_QUALITY[fix]
        self.rng = np.random.default_rng([seed, 0x65])
        self.faults = [_GnssFault(f, seed, self.every, tick_s) for f in faults if f.kind in GNSS]
        self.last = {}              # robot -> [GGA, RMC] it got last (before garbage)

    def sentences(self, tick, t_s, pos, heading, speed):
        """NMEA bytes for each robot at this tick (b"" between fixes)."""
        out = []
        fresh = tick % self.every == 0
        t_ms = tick * self.tick_ms
        active = [x for x in self.faults if x.fault.active(t_ms)]
        for i in range(len(pos)):
            if not fresh:
                out.append(b"")
                continue
            x, y = pos[i]
            if self.noise > 0:
                x += self.rng.normal(0.0, self.noise)
                y += self.rng.normal(0.0, self.noise)
            hit = [(f, f.draw()) for f in active if f.fault.hits(i)]
            if not hit:
                self.last[i] = self._fix(x, y, t_s, heading[i], speed[i], self.quality)
                out.append(b"".join(self.last[i]))
                continue
            out.append(self._faulted(i, hit, tick, x, y, t_s, heading[i], speed[i]))
        return out

    def _fix(self, x, y, t_s, heading, speed, q):
        lat, lon = nmea.to_latlon(self.origin[0], self.origin[1], x, y)
        course = (90.0 - math.degrees(heading)) % 360.0
        return [nmea.gga(lat, lon, t_s, quality=q),
                nmea.rmc(lat, lon, t_s, speed_mps=speed, course_deg=course,
                         valid=q > 0, mode=_RMC_MODE.get(q, "A"))]

    def _faulted(self, i, hit, tick, x, y, t_s, heading, speed):
        kinds = {}
        for f, d in hit:
            kinds.setdefault(f.kind, []).append((f, d))
        withheld = kinds.get("gnss_off", [])[:1] + [
            (f, d) for f, d in kinds.get("gnss_slow", ()) if (tick // self.every) % f.skip]
        if withheld:
            withheld[0][0].fault.count("sentences_withheld", 2)
            return b""
        if "gnss_stuck" in kinds:
            stuck = kinds["gnss_stuck"][0][0].fault
            sent = self.last.get(i)
            if sent is None:        # stuck before its first fix: nothing to repeat
                stuck.count("sentences_withheld", 2)
                return b""
            stuck.count("sentences_repeated", len(sent))
        else:
            q = self.quality
            for f, d in kinds.get("gnss_wrong", ()):
                x += f.p["offset"][0]
                y += f.p["offset"][1]
                f.fault.count("fixes_shifted")
            for f, d in kinds.get("gnss_noise", ()):
                x += d[0]
                y += d[1]
                f.fault.count("fixes_noised")
            for f, d in kinds.get("gnss_degraded", ()):
                fq = _DEGRADED[f.p["quality"]]
                if _RANK[fq] < _RANK[q]:
                    q = fq
                    f.fault.count("fixes_degraded")
            sent = self._fix(x, y, t_s, heading, speed, q)
            self.last[i] = sent
        # garbage is on the wire: what the receiver keeps (self.last) is clean
        sent = list(sent)
        for f, d in kinds.get("gnss_garbage", ()):
            for k in range(len(sent)):
                if d[k]:
                    sent[k] = f.rng.bytes(len(sent[k]))
                    f.fault.count("sentences_garbled")
        return b"".join(sent)
