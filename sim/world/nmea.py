"""NMEA sentences from true positions (the sim's GNSS receiver).

Pure Python on ``math`` only, so it also imports under MicroPython (the
firmware tests there use it). Positions in the local field frame are metres,
x east and y north of an origin given in degrees; the projection is the
equirectangular WGS84 one of DESIGN.md, the exact inverse of what
``firmware.gnss.LocalFrame`` computes, written out independently here so the
tests compare two implementations.
"""
import math

_A = 6378137.0
_F = 1.0 / 298.257223563
_E2 = _F * (2.0 - _F)


def radii(lat0):
    """WGS84 (meridional M, prime-vertical N) radii in metres at lat0 degrees."""
    s = math.sin(math.radians(lat0))
    w = 1.0 - _E2 * s * s
    return _A * (1.0 - _E2) / (w * math.sqrt(w)), _A / math.sqrt(w)


def to_latlon(origin_lat, origin_lon, x_m, y_m):
    """Local (x east, y north) metres -> (lat, lon) degrees."""
    m, n = radii(origin_lat)
    k = math.pi / 180.0
    lat = origin_lat + y_m / (k * m)
    lon = origin_lon + x_m / (k * n * math.cos(math.radians(origin_lat)))
    if lon >= 180.0:
        lon -= 360.0
    elif lon < -180.0:
        lon += 360.0
    return lat, lon


def checksum(body):
    """XOR of the characters between '$' and '*'."""
    x = 0
    for c in body.encode():
        x ^= c
    return x


def sentence(body):
    """'$' + body + '*hh' CR LF, as bytes."""
    return ("$%s*%02X\r\n" % (body, checksum(body))).encode()


def _angle(v, width, pos, neg):
    # Degrees -> ("DDMM.mmmmmmmm", hemisphere); rounding carries into degrees.
    h = pos if v >= 0 else neg
    v = abs(v)
    d = int(v)
    mins = (v - d) * 60.0
    mi = int(mins)
    fr = int(round((mins - mi) * 1e8))
    if fr >= 100000000:
        fr -= 100000000
        mi += 1
    if mi >= 60:
        mi -= 60
        d += 1
    return "%0*d%02d.%08d" % (width, d, mi, fr), h


def _fields(lat, lon):
    if lat is None:
        return ",,,"
    a, ns = _angle(lat, 2, "N", "S")
    b, ew = _angle(lon, 3, "E", "W")
    return "%s,%s,%s,%s" % (a, ns, b, ew)


def _time(t_s):
    ms = int(round(t_s * 1000.0)) % 86400000
    s = ms // 1000
    return "%02d%02d%02d.%03d" % (s // 3600, s // 60 % 60, s % 60, ms % 1000)


def gga(lat, lon, t_s, quality=4, talker="GN", sats=12, hdop=0.8, alt=30.0):
    """GGA sentence; t_s seconds of the UTC day; lat None -> empty position."""
    return sentence("%sGGA,%s,%s,%d,%02d,%.1f,%.3f,M,0.000,M,,"
                    % (talker, _time(t_s), _fields(lat, lon), quality, sats, hdop, alt))


def rmc(lat, lon, t_s, speed_mps=0.0, course_deg=0.0, valid=True, mode="R", talker="GN"):
    """RMC sentence; mode None -> the pre-2.3 form without a mode field."""
    body = "%sRMC,%s,%s,%s,%.3f,%.2f,010125,," % (
        talker, _time(t_s), "A" if valid else "V", _fields(lat, lon),
        speed_mps * 3600.0 / 1852.0, course_deg)
    if mode is not None:
        body += "," + mode
    return sentence(body)
