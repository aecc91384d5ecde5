"""GNSS injection: NMEA GGA + RMC per robot from the true position."""
import math

import numpy as np

from sim.world import nmea

FIX_QUALITY = {"rtk": 4, "float": 5, "dgps": 2, "gps": 1, "none": 0}
_RMC_MODE = {4: "R", 5: "F", 2: "D", 1: "A", 0: "N"}


class GnssInjector:
    def __init__(self, origin, rate_hz, tick_s, noise_m=0.0, fix="rtk", seed=0):
        self.origin = origin
        self.every = max(1, round(1.0 / (rate_hz * tick_s)))   # ticks per fix
        self.noise = noise_m
        self.quality = FIX_QUALITY[fix]
        self.rng = np.random.default_rng([seed, 0x65])

    def sentences(self, tick, t_s, pos, heading, speed):
        """NMEA bytes for each robot at this tick (b"" between fixes)."""
        out = []
        fresh = tick % self.every == 0
        for i in range(len(pos)):
            if not fresh:
                out.append(b"")
                continue
            x, y = pos[i]
            if self.noise > 0:
                x += self.rng.normal(0.0, self.noise)
                y += self.rng.normal(0.0, self.noise)
            lat, lon = nmea.to_latlon(self.origin[0], self.origin[1], x, y)
            q = self.quality
            course = (90.0 - math.degrees(heading[i])) % 360.0
            out.append(nmea.gga(lat, lon, t_s, quality=q)
                       + nmea.rmc(lat, lon, t_s, speed_mps=speed[i], course_deg=course,
                                  valid=q > 0, mode=_RMC_MODE.get(q, "A")))
        return out
