# NMEA reader and local-frame tests; run under CPython (pytest) and MicroPython (mprun.py).
import math
import sys

from fwtest import IS_MICROPYTHON

if not IS_MICROPYTHON:
    try:
        import firmware  # noqa: F401
    except ImportError:  # pytest without the repo root on sys.path
        import os
        sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

from firmware.gnss import NmeaReader, LocalFrame
from sim.world import nmea

PAPER = (34.2, 117.2)           # origin of the paper scenario
TOL_MM = 5                      # contract: <= 5 mm within 2 km
TALKERS = ("GP", "GN", "GL", "GA", "BD")


def feed_all(r, data):
    return r.feed(data, len(data))


def local(r, frame):
    return frame.x_mm(r.lon_deg, r.lon_min7), frame.y_mm(r.lat_deg, r.lat_min7)


def check_round_trip(origin, points, make):
    frame = LocalFrame(origin[0], origin[1])
    worst = 0
    for k, (x, y) in enumerate(points):
        lat, lon = nmea.to_latlon(origin[0], origin[1], x, y)
        r = NmeaReader()
        assert feed_all(r, make(lat, lon, TALKERS[k % len(TALKERS)]))
        xm, ym = local(r, frame)
        err = max(abs(xm - x * 1000.0), abs(ym - y * 1000.0))
        assert err <= TOL_MM, (origin, x, y, xm, ym)
        worst = max(worst, err)
    return worst


def make_gga(lat, lon, talker):
    return nmea.gga(lat, lon, 100.0, talker=talker)


def make_rmc(lat, lon, talker):
    return nmea.rmc(lat, lon, 100.0, talker=talker)


def grid(half, step):
    pts = []
    v = -half
    while v <= half:
        pts.append((v, -v * 0.37 + 0.123))
        pts.append((v * 0.61 - 0.0005, v))
        v += step
    return pts


def ring(radius):
    # 16 points on a circle of the given radius (metres), axes included
    pts = []
    for k in range(16):
        a = k * math.pi / 8
        pts.append((radius * math.cos(a), radius * math.sin(a)))
    return pts


def sentences_body(body):
    return nmea.sentence(body)


# --- round trip ---------------------------------------------------------

def test_round_trip_paper_field_gga_and_rmc():
    pts = grid(20.0, 0.731) + [(0.0, 0.0), (16.0, -9.0), (0.0, -9.0), (-2.5, -3.0)]
    assert check_round_trip(PAPER, pts, make_gga) <= 1.0   # in fact < 0.7 mm: mm rounding + 1e-7' input steps
    assert check_round_trip(PAPER, pts, make_rmc) <= 1.0


def test_round_trip_2km_and_20km():
    for origin in (PAPER, (-34.2, -58.4), (51.5, -0.1), (-0.3, 0.2), (0.0, 179.9), (69.6, 18.9)):
        check_round_trip(origin, ring(2000.0), make_gga)
        check_round_trip(origin, ring(2000.0), make_rmc)
        check_round_trip(origin, ring(20000.0), make_gga)


def test_round_trip_across_degree_and_hemisphere_lines():
    # origins just beside 0 deg and whole degrees: positions straddle them
    for origin in ((0.00001, -0.00001), (-0.00001, 0.00001), (35.0, 118.0),
                   (-34.99999, -117.99999), (33.999999, 179.999999), (-12.0, -180.0)):
        check_round_trip(origin, ring(50.0) + ring(2000.0), make_gga)


def test_southern_western_hemispheres():
    r = NmeaReader()
    assert feed_all(r, sentences_body("GPGGA,000001,3412.50000000,S,05824.25000000,W,1,08,1.0,5.0,M,0,M,,"))
    assert (r.lat_deg, r.lat_min7) == (-34, -125000000)
    assert (r.lon_deg, r.lon_min7) == (-58, -242500000)
    assert abs(r.lat - (-34.208333333)) < 1e-8 and abs(r.lon - (-58.404166667)) < 1e-8
    # within one degree south / west: degrees 0, minutes negative
    assert feed_all(r, sentences_body("GPGGA,000001,0030.0,S,00015.0,W,1,08,1.0,5.0,M,0,M,,"))
    assert (r.lat_deg, r.lat_min7, r.lon_deg, r.lon_min7) == (0, -300000000, 0, -150000000)
    assert feed_all(r, sentences_body("GPGGA,000001,0030.0,N,00015.0,E,1,08,1.0,5.0,M,0,M,,"))
    assert (r.lat_deg, r.lat_min7, r.lon_deg, r.lon_min7) == (0, 300000000, 0, 150000000)


def test_zero_to_eight_decimals():
    bodies = (
        ("3412", 120000000), ("3412.", 120000000), ("3412.3", 123000000),
        ("3412.34", 123400000), ("3412.345", 123450000), ("3412.3456", 123456000),
        ("3412.34567", 123456700), ("3412.345678", 123456780),
        ("3412.3456789", 123456789),
        ("3412.34567891", 123456789), ("3412.34567895", 123456790),  # rounded to 7
        ("3459.99999999", 600000000),
    )
    for lat, m7 in bodies:
        r = NmeaReader()
        assert feed_all(r, sentences_body("GNGGA,120000.00," + lat + ",N,11712.0,E,4,12,0.8,30,M,0,M,,")), lat
        if m7 == 600000000:       # 59.99999999' rounds up to the next degree
            assert (r.lat_deg, r.lat_min7) == (35, 0)
        else:
            assert (r.lat_deg, r.lat_min7) == (34, m7), (lat, r.lat_min7)
    r = NmeaReader()
    assert not feed_all(r, sentences_body("GNGGA,120000.00,3412.345678901,N,11712.0,E,4,12,0.8,30,M,0,M,,"))
    assert r.rejected == 1


def test_time_ms():
    cases = (("000000", 0), ("123456.789", 45296789), ("235959.99", 86399990),
             ("120000.5", 43200500), ("000001.0001", 1000), ("", -1))
    for t, ms in cases:
        r = NmeaReader()
        assert feed_all(r, sentences_body("GPGGA," + t + ",3412.0,N,11712.0,E,1,08,1.0,5.0,M,0,M,,"))
        assert r.time_ms == ms, (t, r.time_ms)
    r = NmeaReader()
    assert feed_all(r, nmea.rmc(34.0, 117.0, 3723.25))
    assert r.time_ms == 3723250
    for bad in ("240000", "126000", "1234", "12345a.0", "123456.7x"):
        r = NmeaReader()
        assert not feed_all(r, sentences_body("GPGGA," + bad + ",3412.0,N,11712.0,E,1,08,1.0,5.0,M,0,M,,"))
        assert r.rejected == 1, bad


def test_talkers_and_lowercase_checksum():
    for t in TALKERS + ("GB", "QZ"):
        r = NmeaReader()
        assert feed_all(r, nmea.gga(34.2, 117.2, 0.0, talker=t))
        assert feed_all(r, nmea.rmc(34.2, 117.2, 0.0, talker=t))
        assert r.sentences == 2 and r.fixes == 2
    s = nmea.gga(34.2, 117.2, 0.0).decode()
    r = NmeaReader()
    assert feed_all(r, (s[:-4] + s[-4:-2].lower() + "\r\n").encode())


# --- streaming -------------------------------------------------------------

def stream(n):
    out = bytearray()
    pts = []
    for k in range(n):
        x = k * 1.25 - 3.0
        y = -9.0 + k * 0.5
        pts.append((x, y))
        lat, lon = nmea.to_latlon(PAPER[0], PAPER[1], x, y)
        if k % 2:
            out += nmea.rmc(lat, lon, k * 0.1, talker=TALKERS[k % 5])
        else:
            out += nmea.gga(lat, lon, k * 0.1, talker=TALKERS[k % 5])
    return out, pts


def collect(r, frame, data, sizes):
    # Feed data in chunks of the given sizes (cycled); positions after each True.
    got = []
    i = 0
    k = 0
    while i < len(data):
        n = sizes[k % len(sizes)]
        k += 1
        chunk = data[i:i + n]
        if r.feed(chunk, len(chunk)):
            got.append(local(r, frame))
        i += n
    return got


def test_split_across_feeds():
    data, pts = stream(12)
    frame = LocalFrame(PAPER[0], PAPER[1])
    for sizes in ((1,), (2,), (3, 7), (13, 1, 40), (len(data),)):
        r = NmeaReader()
        got = collect(r, frame, data, sizes)
        assert r.fixes == 12 and r.sentences == 12 and r.rejected == 0, sizes
        if sizes == (1,):         # one fix per True: compare each
            assert len(got) == 12
            for (xm, ym), (x, y) in zip(got, pts):
                assert abs(xm - x * 1000) <= TOL_MM and abs(ym - y * 1000) <= TOL_MM
    # the last fix wins when several arrive in one feed
    r = NmeaReader()
    assert feed_all(r, data)
    xm, ym = local(r, frame)
    assert abs(xm - pts[-1][0] * 1000) <= TOL_MM and abs(ym - pts[-1][1] * 1000) <= TOL_MM


def test_feed_uses_only_n_bytes_and_any_buffer():
    s = nmea.gga(34.2, 117.2, 1.0)
    r = NmeaReader()
    assert not r.feed(s, len(s) - 2)          # CR LF not given yet
    assert r.feed(s[len(s) - 2:], 2)
    buf = bytearray(200)
    buf[0:len(s)] = s
    assert r.feed(memoryview(buf), len(s))
    assert r.feed(buf, len(s))
    assert not r.feed(buf, 0)
    assert r.feed(s, 10 ** 6)                 # n beyond the buffer is clamped
    assert r.fixes == 4 and r.rejected == 0


def test_garbage_between_and_inside_sentences():
    good = nmea.gga(34.2, 117.2, 1.0)
    noise = bytes(range(256)).replace(b"$", b"")
    r = NmeaReader()
    assert feed_all(r, noise + good + b"\r\n\n  junk  " + good + noise)
    assert r.fixes == 2 and r.rejected == 0
    # binary noise inside a sentence rejects it, the next one parses
    r = NmeaReader()
    bad = good[:20] + b"\x00\x91" + good[20:]
    assert feed_all(r, bad + good)
    assert r.rejected == 1 and r.fixes == 1
    # a '$' inside restarts: the cut-off part is rejected
    r = NmeaReader()
    assert feed_all(r, good[:30] + good)
    assert r.rejected == 1 and r.fixes == 1
    # a printable character swapped inside: checksum catches it
    r = NmeaReader()
    s = bytearray(good)
    s[25] = 0x37 if s[25] != 0x37 else 0x38
    assert not feed_all(r, s)
    assert r.rejected == 1 and r.fixes == 0
    assert feed_all(r, good)
    # pseudo-random binary bursts between good sentences
    r = NmeaReader()
    seed = 12345
    data = bytearray()
    for k in range(40):
        for j in range(k % 17):
            seed = (seed * 75 + 74) % 65537
            c = (seed >> 5) & 255
            data.append(c if c != 36 else 35)
        data += good
    assert feed_all(r, data)
    assert r.fixes == 40


def test_bad_checksum():
    s = nmea.gga(34.2, 117.2, 1.0)
    r = NmeaReader()
    wrong = s[:-4] + (b"00" if s[-4:-2] != b"00" else b"01") + b"\r\n"
    assert not feed_all(r, wrong)
    for bad in (s[:-5] + b"\r\n",              # no checksum
                s[:-3] + b"\r\n",              # one hex digit
                s[:-4] + b"G0\r\n",            # not hex
                s[:-4] + s[-4:-2] + b"0\r\n"):  # three digits
        assert not feed_all(r, bad)
    assert r.rejected == 5 and r.fixes == 0 and r.sentences == 0


def test_truncated():
    s = nmea.gga(34.2, 117.2, 1.0)
    r = NmeaReader()
    for cut in (1, 5, 17, 40, len(s) - 6):
        assert not feed_all(r, s[:cut] + b"\r\n")
    assert r.rejected == 5
    # cut off without an end: rejected when the next '$' arrives
    assert not feed_all(r, s[:33])
    assert feed_all(r, s)
    assert r.rejected == 6 and r.fixes == 1
    # complete checksum but fields missing
    r = NmeaReader()
    assert not feed_all(r, sentences_body("GPGGA,120000,3412.0,N,11712.0,E,1"))
    assert not feed_all(r, sentences_body("GPRMC,120000,A,3412.0,N,11712.0,E"))
    assert not feed_all(r, sentences_body("GPGGA"))
    assert not feed_all(r, b"$*00\r\n$\r\n")
    assert r.rejected == 5


def test_overlong_line():
    s = nmea.gga(34.2, 117.2, 1.0)
    r = NmeaReader()
    long = sentences_body("GPGGA,120000,3412.0,N,11712.0,E,1,08,1.0,5.0,M,0,M,," + "0" * 60)
    assert not feed_all(r, long)
    assert r.rejected == 1
    assert not feed_all(r, b"$" + b"A" * 5000 + b"\r\n")
    assert r.rejected == 2
    assert feed_all(r, s)
    # exactly the buffer length is still fine
    body = "GPGGA,120000,3412.0,N,11712.0,E,1,08,1.0,5.0,M,0,M,,"
    body += "0" * (100 - 3 - len(body))
    assert len(nmea.sentence(body)) == 100 + 3
    assert feed_all(r, nmea.sentence(body))


def test_malformed_fields_rejected():
    base = ["GPGGA", "120000", "3412.0", "N", "11712.0", "E", "1", "08", "1.0", "5.0", "M", "0", "M", "", ""]
    bad = ((2, "3460.0"), (2, "9100.0"), (2, "9000.1"), (4, "18000.5"), (4, "18100.0"),
           (2, "34a2.0"), (2, "34.5"), (2, "341234.0"), (4, "11712.0.1"), (2, "3412.-1"),
           (3, "X"), (3, "NN"), (3, "n"), (5, "N"), (5, ""), (2, ""), (6, ""), (6, "x"), (6, "12"),
           (1, "1200"), (1, "12:00:00"))
    for i, v in bad:
        f = list(base)
        f[i] = v
        r = NmeaReader()
        assert not feed_all(r, nmea.sentence(",".join(f))), (i, v)
        assert r.rejected == 1 and r.sentences == 0, (i, v)
    for i, v in ((2, "9000.0"), (4, "18000.0"), (4, "012.5"), (2, "012.5")):
        f = list(base)
        f[i] = v
        r = NmeaReader()
        assert feed_all(r, nmea.sentence(",".join(f))), (i, v)


def test_other_sentences_ignored():
    r = NmeaReader()
    data = (nmea.sentence("GPGSV,1,1,00") + nmea.sentence("GNVTG,,T,,M,0.0,N,0.0,K,A") +
            nmea.sentence("PUBX,00,foo") + nmea.sentence("GPGGAX,1,2") + nmea.gga(34.2, 117.2, 0.0))
    assert feed_all(r, data)
    assert r.ignored == 4 and r.rejected == 0 and r.sentences == 1


# --- quality ----------------------------------------------------------------

def test_gga_quality_zero_is_not_a_fix():
    r = NmeaReader()
    assert feed_all(r, nmea.gga(34.2, 117.2, 1.0, quality=4))
    assert r.quality == 4
    lat_deg, lat_min7 = r.lat_deg, r.lat_min7
    assert not feed_all(r, nmea.gga(35.0, 118.0, 2.0, quality=0))
    assert r.quality == 0 and r.fixes == 1 and r.sentences == 2 and r.rejected == 0
    assert (r.lat_deg, r.lat_min7) == (lat_deg, lat_min7)    # position not overwritten
    assert r.time_ms == 2000
    # a receiver without a fix leaves the position empty
    assert feed_all(r, nmea.gga(34.2, 117.2, 3.0, quality=5)) and r.quality == 5
    assert not feed_all(r, nmea.gga(None, None, 4.0, quality=0))
    assert r.quality == 0
    assert not feed_all(r, nmea.gga(None, None, 4.0, quality=1))    # empty position
    assert r.quality == 0 and r.rejected == 0 and r.sentences == 5
    assert not feed_all(r, nmea.sentence("GPGGA,,,,,,0,00,99.99,,,,,,"))
    assert r.quality == 0 and r.rejected == 0 and r.sentences == 6
    for q in (1, 2, 4, 5, 6):
        assert feed_all(r, nmea.gga(34.2, 117.2, 5.0, quality=q)) and r.quality == q


def test_rmc_status_and_mode():
    r = NmeaReader()
    assert feed_all(r, nmea.gga(34.2, 117.2, 1.0, quality=4))
    assert not feed_all(r, nmea.rmc(34.2, 117.2, 1.1, valid=False))
    assert r.quality == 0 and r.sentences == 2 and r.fixes == 1
    for mode, q in (("R", 4), ("F", 5), ("D", 2), ("A", 1)):
        assert feed_all(r, nmea.rmc(34.2, 117.2, 2.0, mode=mode)) and r.quality == q, mode
    for mode in ("E", "N", "S", "M"):
        assert not feed_all(r, nmea.rmc(34.2, 117.2, 2.0, mode=mode)) and r.quality == 0, mode
    assert not feed_all(r, nmea.rmc(34.2, 117.2, 2.0, mode="RR"))
    assert r.rejected == 1
    # no mode field (NMEA < 2.3), or an empty one: keep GGA's quality
    assert feed_all(r, nmea.gga(34.2, 117.2, 3.0, quality=5))
    assert feed_all(r, nmea.rmc(34.2, 117.2, 3.1, mode=None)) and r.quality == 5
    assert feed_all(r, nmea.rmc(34.2, 117.2, 3.1, mode="")) and r.quality == 5
    # ... and status A alone is a GPS fix when no GGA said better
    r = NmeaReader()
    assert feed_all(r, nmea.rmc(34.2, 117.2, 3.1, mode=None)) and r.quality == 1
    # NMEA 4.1 nav status after the mode is fine
    assert feed_all(r, nmea.sentence("GNRMC,120000.00,A,3412.0,N,11712.0,E,0.0,,010125,,,F,V"))
    assert r.quality == 5
    assert not feed_all(r, nmea.sentence("GNRMC,120000.00,X,3412.0,N,11712.0,E,0.0,,010125,,,F"))
    assert not feed_all(r, nmea.sentence("GNRMC,120000.00,,3412.0,N,11712.0,E,0.0,,010125,,,F"))
    assert r.rejected == 2
    assert not feed_all(r, nmea.sentence("GNRMC,120000.00,V,,,,,,,010125,,,N"))
    assert r.quality == 0 and r.rejected == 2


# --- local frame ------------------------------------------------------------

def test_local_frame_integer_api():
    f = LocalFrame(34.2, 117.2)
    assert f.x_mm(117, 120000000) == 0 and f.y_mm(34, 120000000) == 0
    assert f.to_local(34.2, 117.2) == (0, 0)
    # one minute of latitude is about 1849 m here; symmetric about the origin
    n = f.y_mm(34, 130000000)
    s = f.y_mm(34, 110000000)
    assert 1848000 < n < 1851000 and n == -s
    # the same point given with either sign convention of the minutes
    assert f.x_mm(117, 110000000) == f.x_mm(118, -490000000)
    # across the antimeridian
    g = LocalFrame(-16.5, 179.99)
    assert abs(g.to_local(-16.5, -179.99)[0] - 2 * 0.01 * 106720000) < 200000
    assert g.to_local(-16.5, -179.99)[0] == -g.to_local(-16.5, 179.97)[0]


def test_local_frame_far_points_match_float_formula():
    for origin in (PAPER, (-45.0, -170.0), (60.0, 10.0), (0.5, -0.5)):
        f = LocalFrame(origin[0], origin[1])
        for dx, dy in ((20000.0, -20000.0), (-20000.0, 20000.0), (1234.5678, 0.0)):
            lat, lon = nmea.to_latlon(origin[0], origin[1], dx, dy)
            x, y = f.to_local(lat, lon)
            assert abs(x - dx * 1000) <= 1 and abs(y - dy * 1000) <= 1, (origin, dx, dy, x, y)


def test_feed_never_raises_on_junk():
    r = NmeaReader()
    seed = 7
    buf = bytearray(64)
    for k in range(300):
        for j in range(64):
            seed = (seed * 75 + 74) % 65537      # small ints on 32-bit boards too
            c = (seed >> 3) & 127
            buf[j] = (44, 42, 36, 13, 48 + c % 10, 46, 78, 71, 65)[c % 9] if c & 1 else c
        r.feed(buf, 64)
    assert r.rejected > 0
    assert feed_all(r, nmea.gga(34.2, 117.2, 0.0))


# --- zero allocation (MicroPython only) ------------------------------------

class _Bench:
    # What a tick does with GNSS bytes; a method, not a closure: calling a
    # closure with many captured cells allocates its argument array.
    def __init__(self, data, origin):
        self.data = data
        self.n = len(data)
        self.r = NmeaReader()
        self.f = LocalFrame(origin[0], origin[1])
        self.x = 0
        self.y = 0

    def run(self, times):
        i = 0
        while i < times:
            self.r.feed(self.data, self.n)
            self.x = self.f.x_mm(self.r.lon_deg, self.r.lon_min7)
            self.y = self.f.y_mm(self.r.lat_deg, self.r.lat_min7)
            i += 1


def bench_data(origin, rounds):
    # 8 sentences (fixes, no-fix GGA / RMC, ignored, bad) plus noise per round
    data = bytearray()
    for k in range(rounds):
        lat, lon = nmea.to_latlon(origin[0], origin[1], 1500.0 - k * 100.0, k * 80.0 - 1900.0)
        data += nmea.gga(lat, lon, k * 0.1, quality=(4, 0, 5, 1)[k % 4], talker=TALKERS[k % 5])
        data += nmea.rmc(lat, lon, k * 0.1, valid=k % 3 > 0, mode=("R", "F", None, "N")[k % 4])
        data += nmea.gga(None, None, k * 0.1, quality=0)
        data += b"\x00\xff junk \r\n$GPGSV,1,1,00*79\r\n$GPGGA,12*00\r\n$GPGGA,1234"
        data += nmea.sentence("GPGGA,120000,3460.0,N,11712.0,E,1,08,1.0,5.0,M,0,M,,")
    return data


def test_feed_and_frame_allocate_nothing():
    if not IS_MICROPYTHON:
        return          # the check needs gc.mem_alloc / micropython.mem_total
    import gc
    import micropython
    for origin in ((-34.2, -117.2), PAPER):
        b = _Bench(bench_data(origin, 25), origin)
        b.run(2)                 # warm up
        gc.collect()
        gc.disable()
        try:
            a0 = gc.mem_alloc()
            t0 = micropython.mem_total()
            b.run(8)             # 8 x 200 sentences
            a1 = gc.mem_alloc()
            t1 = micropython.mem_total()
            locked_ok = True
            micropython.heap_lock()
            try:
                b.run(1)
            except MemoryError:
                locked_ok = False
            micropython.heap_unlock()
        finally:
            gc.enable()
        assert a1 == a0, (a0, a1)
        assert t1 == t0, (t0, t1)   # catches heap frames of big functions too
        assert locked_ok
        assert b.r.fixes > 100 and b.r.rejected > 100 and b.r.ignored > 10
        assert b.x != 0 and b.y != 0
