"""Property tests of firmware.gnss against sim.world.nmea (CPython, hypothesis)."""
import math
import os
import sys

from hypothesis import assume, given, settings, strategies as st

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from firmware.gnss import LocalFrame, NmeaReader  # noqa: E402
from sim.world import nmea  # noqa: E402

TOL_MM = 5
TALKERS = ("GP", "GN", "GL", "GA", "BD", "GB")

# Origins anywhere below 80 deg, plus ones hugging whole degrees (and so the
# equator, the prime meridian and the antimeridian), where positions nearby
# change degree and sign.
near_whole = st.integers(-79, 79).flatmap(
    lambda d: st.floats(d - 2e-5, d + 2e-5, allow_nan=False))
near_whole_lon = st.integers(-180, 180).flatmap(
    lambda d: st.floats(max(-180.0, d - 2e-5), min(180.0, d + 2e-5), allow_nan=False))
lat0s = st.one_of(st.floats(-80.0, 80.0, allow_nan=False), near_whole)
lon0s = st.one_of(st.floats(-180.0, 180.0, allow_nan=False), near_whole_lon)
origins = st.tuples(lat0s, lon0s)
offsets = st.tuples(st.floats(-2000.0, 2000.0), st.floats(-2000.0, 2000.0)).filter(
    lambda p: p[0] ** 2 + p[1] ** 2 <= 2000.0 ** 2)
kinds = st.sampled_from(("gga", "rmc"))
talkers = st.sampled_from(TALKERS)


def sentence(kind, lat, lon, t, talker):
    if kind == "gga":
        return nmea.gga(lat, lon, t, talker=talker)
    return nmea.rmc(lat, lon, t, talker=talker)


def feed_chunks(r, data, sizes):
    # Feed in chunks of the given sizes (cycled), each from a fresh bytearray
    # like a UART driver's buffer; returns how many feeds said True.
    trues = i = k = 0
    while i < len(data):
        n = sizes[k % len(sizes)]
        k += 1
        buf = bytearray(data[i:i + n]) + b"\xee" * 3   # buffer longer than n
        trues += bool(r.feed(buf, min(n, len(data) - i)))
        i += n
    return trues


def err_mm(frame, r, x, y):
    return max(abs(frame.x_mm(r.lon_deg, r.lon_min7) - x * 1000.0),
               abs(frame.y_mm(r.lat_deg, r.lat_min7) - y * 1000.0))


@settings(max_examples=400, deadline=None)
@given(origins, offsets, kinds, talkers, st.floats(0.0, 86399.999))
def test_round_trip_within_5mm(origin, xy, kind, talker, t):
    frame = LocalFrame(*origin)
    lat, lon = nmea.to_latlon(origin[0], origin[1], xy[0], xy[1])
    s = sentence(kind, lat, lon, t, talker)
    r = NmeaReader()
    assert r.feed(s, len(s))
    assert r.rejected == 0 and r.fixes == 1 and r.quality == 4
    assert err_mm(frame, r, xy[0], xy[1]) <= TOL_MM
    assert abs(r.time_ms - round(t * 1000) % 86400000) <= 0
    # the float view agrees with the integers
    assert abs(r.lat - lat) < 1e-9 and abs(((r.lon - lon) + 180) % 360 - 180) < 1e-9


@settings(max_examples=200, deadline=None)
@given(origins, st.lists(st.tuples(offsets, kinds, talkers), min_size=1, max_size=8),
       st.lists(st.integers(1, 40), min_size=1, max_size=10),
       st.lists(st.binary(max_size=30), min_size=9, max_size=9))
def test_stream_chunked_with_garbage(origin, items, sizes, junk):
    frame = LocalFrame(*origin)
    data = bytearray()
    for k, (xy, kind, talker) in enumerate(items):
        lat, lon = nmea.to_latlon(origin[0], origin[1], xy[0], xy[1])
        data += junk[k] + sentence(kind, lat, lon, k * 0.1, talker)
    data += junk[-1]
    r = NmeaReader()
    trues = feed_chunks(r, bytes(data), sizes)
    assert r.fixes == len(items) and r.sentences == len(items)
    assert 1 <= trues <= len(items)
    assert err_mm(frame, r, items[-1][0][0], items[-1][0][1]) <= TOL_MM


@settings(max_examples=200, deadline=None)
@given(origins, offsets, kinds, st.data())
def test_any_changed_body_byte_is_rejected(origin, xy, kind, data):
    lat, lon = nmea.to_latlon(origin[0], origin[1], xy[0], xy[1])
    s = bytearray(sentence(kind, lat, lon, 1.0, "GN"))
    star = s.index(b"*")
    i = data.draw(st.integers(1, star - 1))
    c = data.draw(st.integers(0, 255).filter(lambda v: v != s[i]))
    s[i] = c
    r = NmeaReader()
    assert not r.feed(s, len(s))
    assert r.fixes == 0 and r.rejected >= 1
    good = sentence(kind, lat, lon, 1.0, "GN")
    assert r.feed(good, len(good))          # and the reader recovers


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400), st.lists(st.integers(1, 64), min_size=1, max_size=5))
def test_random_bytes_never_raise(blob, sizes):
    r = NmeaReader()
    feed_chunks(r, blob, sizes)
    assert r.fixes == 0 or r.sentences >= r.fixes
    s = nmea.gga(34.2, 117.2, 0.0)
    assert r.feed(s, len(s))


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 89), st.integers(0, 59), st.text("0123456789", max_size=8),
       st.sampled_from("NS"), st.integers(0, 179), st.integers(0, 59),
       st.text("0123456789", max_size=8), st.sampled_from("EW"))
def test_decimals_zero_to_eight(ld, lm, lf, ns, od, om, of, ew):
    def field(d, m, f, width):
        return "%0*d%02d" % (width, d, m) + ("." + f if f else "")

    def expect(d, m, f, neg):
        m7 = m * 10 ** 7 + (int((f + "00000000")[:8]) + 5) // 10
        if m7 >= 600000000:
            d, m7 = d + 1, m7 - 600000000
        return (-d, -m7) if neg else (d, m7)

    body = "GPGGA,120000.00,%s,%s,%s,%s,1,08,1.0,5.0,M,0,M,," % (
        field(ld, lm, lf, 2), ns, field(od, om, of, 3), ew)
    r = NmeaReader()
    assert r.feed(nmea.sentence(body), 200)
    assert (r.lat_deg, r.lat_min7) == expect(ld, lm, lf, ns == "S")
    assert (r.lon_deg, r.lon_min7) == expect(od, om, of, ew == "W")


@settings(max_examples=300, deadline=None)
@given(st.floats(-70.0, 70.0), lon0s,
       st.floats(-20000.0, 20000.0), st.floats(-20000.0, 20000.0))
def test_frame_matches_float_formula_to_20km(lat0, lon0, x, y):
    frame = LocalFrame(lat0, lon0)
    lat, lon = nmea.to_latlon(lat0, lon0, x, y)
    assume(-90 < lat < 90)
    fx, fy = frame.to_local(lat, lon)
    assert abs(fx - x * 1000) <= 1 and abs(fy - y * 1000) <= 1


def test_scale_factors_are_wgs84():
    f = LocalFrame(0.0, 0.0)
    assert abs(f.radius_n - 6378137.0) < 1e-6
    assert abs(f.radius_m - 6335439.327) < 1e-3
    g = LocalFrame(45.0, 0.0)
    assert abs(g.radius_n - 6388838.290) < 1e-3
    assert abs(g.radius_m * math.pi / 180 - 111131.777) < 1e-3   # m per degree north
