"""Small-int fixed-point helpers shared by the firmware modules.

32-bit MicroPython boards keep ints within +-2**30 unboxed; anything larger
becomes a heap bigint (an allocation on the tick). These helpers multiply and
measure without ever forming a product that large.
"""

Q = 20                 # fraction bits of the Q20 scale factors (1.0 == 1 << 20)
ONE = 1 << Q


def mulq(a, q):
    # round(a * q / 2**20) for |a| < 2**27 and |q| <= 2**20, exact, with every
    # intermediate within 2**30: a is split into 9-bit chunks (hi, mid, lo);
    # within 2**19 (524 m, a field's size) the hi chunk is 0 and is skipped.
    if -523776 <= a < 523776:            # (a >> 9) * q stays within 2**30
        h = (a >> 9) * q
        return (h >> 11) + ((((h & 2047) << 9) + (a & 511) * q + 524288) >> 20)
    h = (a >> 18) * q
    m = ((a >> 9) & 511) * q
    return (h >> 2) + (m >> 11) + ((((h & 3) << 18) + ((m & 2047) << 9)
                                    + (a & 511) * q + 524288) >> 20)


def isqrt(n):
    # floor(sqrt(n)) by Newton's method; n < 2**30 keeps it small-int.
    if n <= 0:
        return 0
    x = n
    y = (x + 1) >> 1
    while y < x:
        x = y
        y = (x + n // x) >> 1
    return x


def hypot(a, b):
    # Euclidean length of (a, b) in the units of a and b, for |a|, |b| < 2**29.
    # Large vectors are scaled down before squaring (losing < 2**k units).
    if a < 0:
        a = -a
    if b < 0:
        b = -b
    k = 0
    m = a if a > b else b
    while m >= 16384:          # 2 * 16384**2 < 2**30
        m >>= 1
        k += 1
    if k == 0:
        return isqrt(a * a + b * b)
    a >>= k
    b >>= k
    return isqrt(a * a + b * b) << k


def ms_at(d, speed):
    # ms to drive d mm at speed mm/s (d >= 0, speed > 0), without forming
    # d * 1000 (a bigint on 32-bit boards for d beyond about 1 km)
    return d // speed * 1000 + d % speed * 1000 // speed


def scale(v, a, d):
    # v * a / d for |a| <= d (a component of a vector of length d) and
    # |v| < 2**15 (a speed): reduce a and d to 14 bits first.
    while d >= 16384:
        d >>= 1
        a >>= 1
    if d == 0:
        return 0
    # truncate towards zero so that opposite directions get equal speeds
    if (v < 0) != (a < 0):
        return -((-v if v < 0 else v) * (-a if a < 0 else a) // d)
    return v * a // d


def put32(buf, o, v):
    """v (|v| < 2**30) into buf[o:o + 4], big-endian two's complement."""
    for k in range(3, -1, -1):
        buf[o + k] = v & 0xff
        v >>= 8


def get32(buf, o):
    """The inverse of put32, without a bigint on a 32-bit board."""
    b = buf[o]
    if b >= 0x80:
        return -((((b ^ 0xff) << 24) | ((buf[o + 1] ^ 0xff) << 16)
                  | ((buf[o + 2] ^ 0xff) << 8) | (buf[o + 3] ^ 0xff)) + 1)
    return (b << 24) | (buf[o + 1] << 16) | (buf[o + 2] << 8) | buf[o + 3]
