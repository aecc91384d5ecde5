"""GNSS fault injectors (sim.world.gnss_inject), one test per kind, plus:
no faults = the earlier implementation, byte for byte."""
import math

import numpy as np
import pytest

from firmware.gnss import LocalFrame, NmeaReader
from sim.faults.schedule import parse_spec, validate
from sim.world import nmea
from sim.world.gnss_inject import GnssInjector

ORIGIN = (35.0, 139.0)
N = 3


def err(where, value, why):
    return ValueError(f"{where} = {value}: {why}")


def faults(*specs, n=N):
    return validate([parse_spec(s) for s in specs], n, err)


def inj(faults_=(), rate=10.0, tick=0.1, noise=0.0, fix="rtk", seed=5):
    return GnssInjector(ORIGIN, rate, tick, noise, fix, seed, faults=faults_)


def positions(k):
    """Robots driving east at 0.5 m/s, 1 m apart (m)."""
    return np.array([[1.0 + 0.05 * k, float(i)] for i in range(N)])


def run(g, ticks, tick=0.1):
    """-> per tick, the list of each robot's bytes."""
    out = []
    for k in range(ticks):
        out.append(g.sentences(k, k * tick, positions(k), np.zeros(N), np.full(N, 0.5)))
    return out


def parse(data):
    """One robot's bytes through the firmware's reader -> (reader, x m, y m)."""
    r = NmeaReader()
    got = r.feed(data, len(data))
    f = LocalFrame(*ORIGIN)
    x = f.x_mm(r.lon_deg, r.lon_min7) / 1000.0 if got else None
    y = f.y_mm(r.lat_deg, r.lat_min7) / 1000.0 if got else None
    return r, x, y


def fields(data, kind):
    for line in data.decode(errors="replace").split("\r\n"):
        if line[3:6] == kind:
            return line.split("*")[0].split(",")
    return None


class _OldGnss:
    """sim/world/gnss_inject.py before the fault injectors, verbatim (the reference)."""

    _Q = {"rtk": 4, "float": 5, "dgps": 2, "gps": 1, "none": 0}
    _M = {4: "R", 5: "F", 2: "D", 1: "A", 0: "N"}

    def __init__(self, origin, rate_hz, tick_s, noise_m=0.0, fix="rtk", seed=0):
        self.origin = origin
        self.every = max(1, round(1.0 / (rate_hz * tick_s)))
        self.noise = noise_m
        self.quality = self._Q[fix]
        self.rng = np.random.default_rng([seed, 0x65])

    def sentences(self, tick, t_s, pos, heading, speed):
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
                                  valid=q > 0, mode=self._M.get(q, "A")))
        return out


def _trace(g, ticks=200, seed=8, tick=0.1):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(ticks):
        pos = rng.uniform(0, 20, (N, 2))
        out.append(g.sentences(k, k * tick, pos, rng.uniform(-3, 3, N), rng.uniform(0, 1, N)))
    return out


@pytest.mark.parametrize("rate, tick, noise, fix", [
    (10.0, 0.1, 0.0, "rtk"), (3.0, 0.1, 0.02, "float"), (5.0, 0.05, 0.5, "none"),
    (10.0, 0.1, 0.01, "gps")])
def test_no_faults_same_as_before(rate, tick, noise, fix):
    old = _trace(_OldGnss(ORIGIN, rate, tick, noise, fix, 5), tick=tick)
    assert _trace(inj(rate=rate, tick=tick, noise=noise, fix=fix), tick=tick) == old
    # faults outside their window, and kinds GNSS does not handle, change nothing
    later = faults("gnss_noise at=100 sigma=1", "gnss_off at=30 duration=1", "loss p=1")
    assert _trace(inj(later, rate=rate, tick=tick, noise=noise, fix=fix), tick=tick) == old


def test_faults_leave_the_base_noise_alone():
    # the base noise of robots 0 and 2 is the same with a fault on robot 1
    base = run(inj(noise=0.05), 100)
    hit = run(inj(faults("gnss_noise sigma=1 robots=1", "gnss_slow rate=1 robots=1"),
                  noise=0.05), 100)
    assert [[o[0], o[2]] for o in base] == [[o[0], o[2]] for o in hit]
    assert [o[1] for o in base] != [o[1] for o in hit]


def test_gnss_off():
    g = inj(faults("gnss_off at=1 duration=2 robots=1"))
    out = run(g, 50)
    for k, o in enumerate(out):
        assert (o[1] == b"") == (10 <= k < 30), k
        assert o[0] and o[2]
    assert g.faults[0].fault.stats == {"sentences_withheld": 40}


def test_gnss_stuck_repeats_the_last_sentences():
    g = inj(faults("gnss_stuck at=1 duration=1 robots=0"))
    out = run(g, 30)
    last = out[9][0]
    for k in range(10, 20):
        assert out[k][0] == last
        assert out[k][1] != out[k - 1][1]
    r, x, _ = parse(out[15][0])
    assert r.time_ms == 900 and x == pytest.approx(1.0 + 0.05 * 9, abs=0.005)
    assert out[20][0] != last and parse(out[20][0])[0].time_ms == 2000
    assert g.faults[0].fault.stats == {"sentences_repeated": 20}


def test_gnss_stuck_before_any_fix_gives_nothing():
    g = inj(faults("gnss_stuck duration=0.5"))
    out = run(g, 10)
    assert all(o == [b""] * N for o in out[:5]) and all(all(o) for o in out[5:])
    assert g.faults[0].fault.stats == {"sentences_withheld": 2 * N * 5}


def test_gnss_wrong_shifts_the_position():
    g = inj(faults("gnss_wrong offset=0.5,-0.2 robots=2"))
    for k, o in enumerate(run(g, 20)):
        for i in range(N):
            r, x, y = parse(o[i])
            assert r.quality == 4
            dx, dy = (0.5, -0.2) if i == 2 else (0.0, 0.0)
            assert x == pytest.approx(positions(k)[i][0] + dx, abs=0.005)
            assert y == pytest.approx(positions(k)[i][1] + dy, abs=0.005)
    assert g.faults[0].fault.stats == {"fixes_shifted": 20}


@pytest.mark.parametrize("quality, gga, rmc_valid, mode", [
    ("float", 5, "A", "F"), ("single", 1, "A", "A"), ("none", 0, "V", "N")])
def test_gnss_degraded(quality, gga, rmc_valid, mode):
    g = inj(faults("gnss_degraded quality=%s robots=0" % quality))
    o = run(g, 5)[4]
    assert int(fields(o[0], "GGA")[6]) == gga
    rmc = fields(o[0], "RMC")
    assert rmc[2] == rmc_valid and rmc[-1] == mode
    assert parse(o[0])[0].quality == gga
    assert int(fields(o[1], "GGA")[6]) == 4 and fields(o[1], "RMC")[-1] == "R"
    assert g.faults[0].fault.stats == {"fixes_degraded": 5}


def test_gnss_degraded_never_improves_the_fix():
    g = inj(faults("gnss_degraded quality=float"), fix="gps")
    assert int(fields(run(g, 1)[0][0], "GGA")[6]) == 1
    assert g.faults[0].fault.stats == {}


def test_gnss_noise():
    g = inj(faults("gnss_noise sigma=0.3 robots=1"))
    err_x, err_y = [], []
    for k, o in enumerate(run(g, 400)):
        _, x, y = parse(o[1])
        err_x.append(x - positions(k)[1][0])
        err_y.append(y - positions(k)[1][1])
        _, x0, _ = parse(o[0])
        assert x0 == pytest.approx(positions(k)[0][0], abs=0.005)
    for e in (err_x, err_y):
        assert abs(np.mean(e)) < 0.06 and 0.25 < np.std(e) < 0.35
    assert g.faults[0].fault.stats == {"fixes_noised": 400}


def test_gnss_garbage_all():
    g = inj(faults("gnss_garbage p=1 robots=0"))
    out = run(g, 30)
    clean = run(inj(), 30)
    r = NmeaReader()
    for o, c in zip(out, clean):
        assert len(o[0]) == len(c[0]) and o[0] != c[0]
        assert o[1] == c[1]
        r.feed(o[0], len(o[0]))
    assert r.fixes == 0
    assert g.faults[0].fault.stats == {"sentences_garbled": 60}


def test_gnss_garbage_per_sentence():
    g = inj(faults("gnss_garbage p=0.5"))
    out = run(g, 300)
    clean = run(inj(), 300)
    garbled = 0
    for o, c in zip(out, clean):
        for i in range(N):
            gga, rmc = c[i].split(b"\r\n")[:2]
            garbled += (not o[i].startswith(gga + b"\r\n")) + (not o[i].endswith(rmc + b"\r\n"))
    assert garbled == g.faults[0].fault.stats["sentences_garbled"]
    assert abs(garbled / (300 * N * 2) - 0.5) < 0.05


def test_gnss_slow():
    g = inj(faults("gnss_slow rate=1 at=1 duration=3 robots=1"))
    out = run(g, 50)
    fixes = [k for k, o in enumerate(out) if o[1]]
    assert fixes == list(range(10)) + [10, 20, 30] + list(range(40, 50))
    assert all(o[0] for o in out)
    assert g.faults[0].fault.stats == {"sentences_withheld": 2 * 27}


def test_gnss_slow_on_a_slower_receiver():
    # a 5 Hz receiver (every 2 ticks) slowed to 1 Hz: every 5th of its fixes
    g = inj(faults("gnss_slow rate=1"), rate=5.0)
    fixes = [k for k, o in enumerate(run(g, 40)) if o[0]]
    assert fixes == [0, 10, 20, 30]
