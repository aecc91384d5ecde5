"""GNSS input for the firmware: an NMEA 0183 reader and the local field frame.

Runs unchanged on CPython and MicroPython. The tick path (``NmeaReader.feed``,
``LocalFrame.x_mm`` / ``y_mm``) allocates nothing and keeps every integer
within +-2**30, the small-int range of 32-bit boards.

Units
-----
- Angles as two ints: whole degrees and minutes x 10**7 ("min7"), both with
  the sign of the hemisphere (south / west negative). 34 deg 12.5' S is
  ``(-34, -125000000)``; 0 deg 30' S is ``(0, -300000000)``. Degrees x 10**7
  would not fit in 2**30; minutes x 10**7 always does (< 6e8).
- Time: milliseconds of the UTC day (``time_ms``), -1 when the sentence had
  no time.
- Local frame: millimetres, x east, y north of the frame origin.

NMEA accepted: GGA and RMC from any two-letter talker (GP, GN, GL, GA, BD,
...), latitude ``DDMM.m`` / longitude ``DDDMM.m`` with 0 to 8 decimals of
minutes (rounded to 7), mandatory ``*hh`` checksum. Other sentences with a
good checksum are counted in ``ignored``; anything malformed is counted in
``rejected``. Nothing raises.
"""
try:
    from micropython import const
except ImportError:
    def const(x):
        return x


_LINE = const(100)        # longest sentence kept, without '$' and CR LF
_FIELDS = const(16)       # commas noted per sentence (RMC's mode ends at the 13th)
_MIN_DEG = const(600000000)   # min7 units per degree
_M20 = const(0xFFFFF)
_HALF20 = const(0x80000)
# 10**k for the decimal scaling; a constant tuple, so indexing allocates nothing.
_P10 = (1, 10, 100, 1000, 10000, 100000, 1000000, 10000000, 100000000)


def _hex(c):
    if 48 <= c <= 57:
        return c - 48
    if 65 <= c <= 70:
        return c - 55
    if 97 <= c <= 102:
        return c - 87
    return -1


def _upper(c):
    return 65 <= c <= 90


class NmeaReader:
    """Feed raw receiver bytes; read integer fixes.

    After ``feed`` returns True: ``lat_deg``, ``lat_min7``, ``lon_deg``,
    ``lon_min7``, ``quality`` (GGA fix quality: 0 invalid, 1 GPS, 2 DGPS,
    4 RTK fixed, 5 RTK float, ...) and ``time_ms`` describe the newest fix.
    ``quality`` also drops to 0 on a no-fix GGA or RMC (feed returns False
    then), which is what the firmware watches to stop when the fix is lost.

    Counters: ``fixes`` (new fixes), ``sentences`` (accepted GGA / RMC,
    with or without fix), ``rejected`` (malformed, bad checksum, truncated,
    overlong), ``ignored`` (other sentence types with a good checksum).
    """

    def __init__(self):
        self._ln = bytearray(_LINE)   # a sentence cut off by the end of a read
        self._n = -1          # bytes kept in _ln; -1: none (hunting for '$')
        self._b = self._ln    # the buffer the current sentence is parsed in
        self._cp = [0] * _FIELDS  # where its commas are
        self._commas = 0      # fields after the sentence id
        self._e = 0           # index of its '*'
        self._ci = 0          # field cursor: the comma that starts the next field
        self._x = 0           # xor of the bytes _scan went over
        self._s = 0           # current field is _b[_s:_f]
        self._f = 0
        self._m7 = 0          # minutes out of _angle
        self._i = 0           # where _int stopped
        self._t = -1          # pending values of the sentence being parsed
        self._la = 0
        self._lam = 0
        self._lo = 0
        self._lom = 0
        self._got = False
        self.lat_deg = 0
        self.lat_min7 = 0
        self.lon_deg = 0
        self.lon_min7 = 0
        self.quality = 0
        self.time_ms = -1
        self.fixes = 0
        self.sentences = 0
        self.rejected = 0
        self.ignored = 0

    # Host inspection only: these build floats (heap), never use them on the tick.
    @property
    def lat(self):
        return self.lat_deg + self.lat_min7 / 600000000.0

    @property
    def lon(self):
        return self.lon_deg + self.lon_min7 / 600000000.0

    def feed(self, buf, n):
        """Consume buf[0:n]; True if at least one new fix was parsed."""
        if n > len(buf):
            n = len(buf)
        self._got = False
        i = 0
        if self._n >= 0:
            i = self._carry(buf, n)
        # Sentences are parsed where they lie in buf, in one pass over their
        # bytes (a receiver's stream is almost all sentences): only one cut
        # off by the end of the read is copied, to be finished by the next.
        # (Small functions: MicroPython puts a call frame of more than
        # about 11 words of locals and stack on the heap.)
        while i < n:
            if buf[i] != 36:                  # noise between sentences: hunt for '$'
                i += 1
                continue
            j = self._scan(buf, i + 1, n)
            if j == n:                        # the read ends inside it: keep it
                self._keep(buf, i + 1, n)
                break
            c = buf[j]
            if c == 13 or c == 10:
                self._end(buf, i + 1, j)
                i = j + 1
            else:
                self.rejected += 1            # binary noise, overlong, or cut off by a '$'
                i = j if c == 36 else j + 1
        return self._got

    def _scan(self, b, j, n):
        # Go over b[j:n] up to the first byte that cannot be inside a
        # sentence (or the 101st), xor-ing the bytes into _x and noting the
        # commas; -> where it stopped (n: at the end of b).
        if n > j + _LINE:
            n = j + _LINE
        x = 0
        k = 0
        while j < n:
            c = b[j]
            if c > 44:                        # digits, letters, '.': the most, first
                if c > 126:
                    break
            elif c == 44:
                if k < _FIELDS:
                    self._cp[k] = j
                k += 1
            elif c < 32 or c == 36:
                break
            x ^= c
            j += 1
        self._x = x
        self._commas = k
        return j

    def _keep(self, buf, s, n):
        # buf[s:n] into _ln, to be finished by the next read
        ln = self._ln
        k = 0
        while s < n:
            ln[k] = buf[s]
            k += 1
            s += 1
        self._n = k

    def _carry(self, buf, n):
        # Finish the sentence kept in _ln from an earlier read, byte by byte
        # (its end is in this read, or it grows); -> where buf goes on.
        ln = self._ln
        k = self._n
        i = 0
        while i < n:
            c = buf[i]
            if c == 36:                       # '$' starts over: that one never ended
                self.rejected += 1
                self._n = -1
                return i
            i += 1
            if c == 13 or c == 10:
                self._n = -1
                self._scan(ln, 0, k)
                self._end(ln, 0, k)
                return i
            if c < 32 or c > 126 or k >= _LINE:
                self.rejected += 1            # binary noise or overlong: drop it
                self._n = -1
                return i
            ln[k] = c
            k += 1
        self._n = k
        return n

    def _end(self, b, s, j):
        # The sentence b[s:j] (after '$', before CR / LF), _scan-ned.
        r = self._check(b, s, j)
        if r > 0:
            if b[s + 2] == 71 and b[s + 3] == 71 and b[s + 4] == 65:      # GGA
                r = self._gga()
            elif b[s + 2] == 82 and b[s + 3] == 77 and b[s + 4] == 67:    # RMC
                r = self._rmc()
            else:
                r = 0
                self.ignored += 1
            if r > 0:
                self.fixes += 1
                self._got = True
                return
        if r < 0:
            self.rejected += 1

    def _check(self, b, s, e):
        # 1: checksum good, talker sentence; 0: good checksum, something else; -1: bad
        e -= 3
        if e < s + 1 or b[e] != 42:
            return -1
        h = _hex(b[e + 1])
        if h < 0:
            return -1
        c = _hex(b[e + 2])
        # (_x went over the '*' and the two digits too: xor-ing them again takes them out)
        if c < 0 or self._x ^ 42 ^ b[e + 1] ^ b[e + 2] != (h << 4) + c:
            return -1
        self._b = b
        self._e = e
        # "ttXXX," or a bare "ttXXX" (a GGA / RMC like that lacks its fields)
        if e < s + 5 or (b[s + 5] != 44 and b[s + 5] != 42) or not _upper(b[s]):
            self.ignored += 1             # checksum fine, not a talker sentence
            return 0
        if not _upper(b[s + 1]):
            self.ignored += 1
            return 0
        self._ci = 0
        return 1

    def _next(self):
        # Advance to the next field; callers check _commas first, so it
        # exists (and _FIELDS covers the fields they read).
        i = self._ci
        cp = self._cp
        self._s = cp[i] + 1
        i += 1
        self._f = cp[i] if i < self._commas and i < _FIELDS else self._e
        self._ci = i

    def _int(self, s, e):
        # Value of the decimal digits from s up to the first other byte or e
        # (e - s <= 9 keeps it a small int); where it stopped goes in _i.
        b = self._b
        v = 0
        while s < e:
            c = b[s] - 48
            if c < 0 or c > 9:
                break
            v = v * 10 + c
            s += 1
        self._i = s
        return v

    def _frac(self, d, places):
        # Decimals after the '.' at d, as an int of `places` digits (truncated).
        e = self._f
        k = e - d - 1
        if k <= 0:
            return 0                      # no '.', or a bare trailing '.'
        if k > 9:
            return -1
        v = self._int(d + 1, e)
        if self._i < e:
            return -1
        if k <= places:
            return v * _P10[places - k]
        return v // _P10[k - places]

    def _whole(self, lo, hi):
        # The current field's digits before its '.' (or its end), when there
        # are lo..hi of them and only a '.' follows; else -1. Its '.' (or
        # end) goes in _i.
        s = self._s
        e = s + hi + 1                    # (one digit too many is looked at)
        if e > self._f:
            e = self._f
        v = self._int(s, e)
        s = self._i - s                   # digits read
        if s < lo or s > hi:
            return -1
        if self._i < self._f and self._b[self._i] != 46:
            return -1
        return v

    def _angle(self):
        # Current field as [D]DDMM.m: degrees returned, min7 in _m7.
        # -2: empty field, -1: malformed. _deg range-checks the result.
        if self._s == self._f:
            return -2
        v = self._whole(3, 5)             # 1-3 degree digits and two of minutes
        if v < 0 or self._f - self._i > 9:    # <= 8 decimals
            return -1
        m = v % 100
        d = self._frac(self._i, 8)
        if m > 59 or d < 0:
            return -1
        self._m7 = m * 10000000 + (d + 5) // 10
        return v // 100

    def _deg(self, deg, top):
        # Degrees within 0..top (exactly top only with zero minutes), after
        # carrying the rounding of _m7; negative codes of _angle pass through.
        if deg < 0:
            return deg
        if self._m7 >= _MIN_DEG:          # 59.999999995' rounds up to a degree
            self._m7 -= _MIN_DEG
            deg += 1
        if deg > top or (deg == top and self._m7 > 0):
            return -1
        return deg

    def _hemi(self, pos, neg):
        # Current field as a hemisphere letter: 1, -1, 0 when empty, -2 bad.
        s = self._s
        e = self._f
        if s == e:
            return 0
        c = self._b[s]
        if e - s != 1:
            return -2
        if c == pos:
            return 1
        if c == neg:
            return -1
        return -2

    def _pos(self):
        # Four fields lat, N/S, lon, E/W into _la.._lom.
        # 1 valid, 0 all empty (no position), -1 malformed.
        self._next()
        la = self._deg(self._angle(), 90)
        self._lam = self._m7
        self._next()
        h = self._hemi(78, 83)            # N S
        if la >= 0 and h != 0 and h != -2:
            self._la = la * h
            self._lam *= h
            la = 1
        elif la == -2 and h == 0:
            la = 0
        else:
            return -1
        self._next()
        lo = self._deg(self._angle(), 180)
        self._lom = self._m7
        self._next()
        h = self._hemi(69, 87)            # E W
        if lo >= 0 and h != 0 and h != -2 and la == 1:
            self._lo = lo * h
            self._lom *= h
            return 1
        if lo == -2 and h == 0 and la == 0:
            return 0
        return -1

    def _time(self):
        # Next field as hhmmss[.sss] into _t (-1 if empty); -1 if malformed.
        self._next()
        if self._s == self._f:
            self._t = -1
            return 0
        v = self._whole(6, 6)
        if v < 0:
            return -1
        h = v // 10000
        m = v // 100 % 100
        c = v % 100
        s = self._frac(self._i, 3)
        if h > 23 or m > 59 or c > 60 or s < 0:     # 60: leap second
            return -1
        self._t = ((h * 60 + m) * 60 + c) * 1000 + s
        return 0

    def _commit(self, q):
        self.lat_deg = self._la
        self.lat_min7 = self._lam
        self.lon_deg = self._lo
        self.lon_min7 = self._lom
        self.quality = q

    def _gga(self):
        # time, lat, N/S, lon, E/W, quality, sats, hdop, alt, M, sep, M, age, station
        if self._commas < 14 or self._time() < 0:
            return -1
        p = self._pos()
        if p < 0:
            return -1
        self._next()
        if self._f - self._s != 1:        # one digit
            return -1
        q = self._int(self._s, self._f)
        if self._i < self._f:
            return -1
        self.sentences += 1
        self.time_ms = self._t
        if q == 0 or p == 0:
            self.quality = 0
            return 0
        self._commit(q)
        return 1

    def _rmc(self):
        # time, status, lat, N/S, lon, E/W, speed, course, date, magvar, E/W[, mode[, nav]]
        if self._commas < 11 or self._time() < 0:
            return -1
        self._next()
        a = self._hemi(65, 86)            # status A (valid) / V (void)
        if a == 0 or a == -2:
            return -1
        p = self._pos()
        if p < 0:
            return -1
        q = self._mode()
        if q == -2:
            return -1
        self.sentences += 1
        self.time_ms = self._t
        if a < 0 or q == 0 or p == 0:
            self.quality = 0
            return 0
        if q < 0:                         # no mode field: keep GGA's quality,
            q = self.quality if self.quality > 0 else 1   # but status A is a fix
        self._commit(q)
        return 1

    def _mode(self):
        # RMC mode indicator -> quality; -1 if absent or empty, -2 malformed.
        if self._commas < 12:
            return -1
        self._ci += 5                     # skip speed .. magvar E/W
        self._next()
        s = self._s
        if s == self._f:
            return -1
        if self._f - s != 1:
            return -2
        s = self._b[s]
        if s == 82:                       # R: RTK fixed
            return 4
        if s == 70:                       # F: RTK float
            return 5
        if s == 68:                       # D: differential
            return 2
        if s == 65:                       # A: autonomous
            return 1
        return 0                          # E, N, anything else: no usable fix


def _q40(s):
    # Split a scale factor s >= 0 into (int part, 2**-20 digit, 2**-40 digit).
    i = int(s)
    fr = (s - i) * 1048576.0
    hi = int(fr)
    lo = int((fr - hi) * 1048576.0 + 0.5)
    if lo > _M20:
        lo -= 1048576
        hi += 1
    if hi > _M20:
        hi -= 1048576
        i += 1
    return i, hi, lo


def _split(v):
    # Float degrees -> (deg, min7) with the sign of v on both.
    d = int(v)
    return d, int(round((v - d) * 600000000.0))


class LocalFrame:
    """WGS84 latitude / longitude -> local field frame in mm (x east, y north).

    Equirectangular about the origin: x = dlon * (pi/180) * N(lat0) * cos(lat0),
    y = dlat * (pi/180) * M(lat0), with M, N the WGS84 meridional and
    prime-vertical radii. Floats only in the constructor: the scale factors
    are kept as Q40 fixed point (three small ints), and ``x_mm`` / ``y_mm``
    multiply by them in 9 x 20-bit pieces, so every intermediate stays below
    2**30 for points within 1.78 degrees of the origin in each axis (so at
    least 20 km in every direction below 84 deg latitude). Error < 0.7 mm: the mm rounding plus the input
    resolution (1e-7 minute, 0.19 mm) of the point and of the origin.

    The origin is taken from float degrees: on a board with single-precision
    floats that alone costs decimetres, so build the frame on a host or from
    a double-precision build.
    """

    def __init__(self, origin_lat, origin_lon):
        import math
        if not (-89.0 < origin_lat < 89.0 and -180.0 <= origin_lon <= 180.0):
            raise ValueError("origin out of range")
        a = 6378137.0
        f = 1.0 / 298.257223563
        e2 = f * (2.0 - f)
        phi = origin_lat * math.pi / 180.0
        w = 1.0 - e2 * math.sin(phi) ** 2
        self.radius_n = a / math.sqrt(w)                    # m, prime vertical
        self.radius_m = a * (1.0 - e2) / (w * math.sqrt(w))  # m, meridional
        mm_per_unit = math.pi / 180.0 * 1000.0 / 600000000.0  # per metre of radius
        self._xi, self._xh, self._xl = _q40(self.radius_n * math.cos(phi) * mm_per_unit)
        self._yi, self._yh, self._yl = _q40(self.radius_m * mm_per_unit)
        # Origins as (deg, min7) with min7 in [0, 6e8), so a difference of
        # minutes never exceeds one degree of units.
        d, m = _split(origin_lat)
        if m < 0:
            d -= 1
            m += _MIN_DEG
        self._lat0 = d
        self._latm0 = m
        d, m = _split(origin_lon)
        if m < 0:
            d -= 1
            m += _MIN_DEG
        self._lon0 = d
        self._lonm0 = m
        self._r = 0

    def x_mm(self, lon_deg, lon_min7):
        """mm east of the origin; ints as NmeaReader gives them."""
        d = self._delta(lon_deg, lon_min7, self._lon0, self._lonm0)
        return self._mul(d, self._xi, self._xh, self._xl)

    def y_mm(self, lat_deg, lat_min7):
        """mm north of the origin."""
        d = self._delta(lat_deg, lat_min7, self._lat0, self._latm0)
        return self._mul(d, self._yi, self._yh, self._yl)

    def to_local(self, lat, lon):
        """Float degrees -> (x_mm, y_mm) through the integer path (host use)."""
        d, m = _split(lon)
        x = self.x_mm(d, m)
        d, m = _split(lat)
        return x, self.y_mm(d, m)

    def _delta(self, deg, m, deg0, m0):
        # (deg, m) - (deg0, m0) in min7 units, the longitude wrapped to +-180.
        if m < 0:
            m += _MIN_DEG
            deg -= 1
        deg -= deg0
        if deg > 180:
            deg -= 360
        elif deg < -180:
            deg += 360
        # Add whole degrees one at a time rather than deg * 6e8: the sum moves
        # monotonically from |m - m0| < 6e8 to the result, so it stays a small
        # int whenever the result does (up to 1.78 degrees).
        m -= m0
        while deg > 0:
            m += _MIN_DEG
            deg -= 1
        while deg < 0:
            m -= _MIN_DEG
            deg += 1
        return m

    def _mul(self, a, i, hi, lo):
        # round(a * (i + hi/2**20 + lo/2**40)), half away from zero.
        if a < 0:
            return -self._mul(-a, i, hi, lo)
        lo = self._mulq20(a, lo)          # a*lo/2**20 (< a), to be shifted 20 more
        hi = self._mulq20(a, hi)
        return a * i + hi + (lo >> 20) + ((self._r + (lo & _M20) + _HALF20) >> 20)

    def _mulq20(self, a, f):
        # floor(a * f / 2**20) for 0 <= a < 2**36, 0 <= f < 2**20, remainder
        # in _r: long multiplication by 9-bit chunks of a, top chunk first,
        # carrying quotient and remainder so nothing reaches 2**30.
        q = 0
        r = 0
        s = 27
        while s >= 0:
            t = (r << 9) + ((a >> s) & 511) * f
            q = (q << 9) + (t >> 20)
            r = t & _M20
            s -= 9
        self._r = r
        return q
