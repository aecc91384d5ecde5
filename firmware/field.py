"""Point-line map (Xu et al. 2024, Algorithm 1) for a field of parallel rows.

A baseline A1->B1 (two surveyed points, mm) and a row spacing D (mm) define the
working paths A_j B_j, j = 1..rows: the baseline shifted by (j-1)*D along the
left-hand normal of A1->B1. The paper states this with slope and intercept,
which fails for rows parallel to the y axis; here it is direction vectors, so
any orientation works.

Internally every point is also expressed in *field coordinates* (s, t): s is
mm along A1->B1 from the A end, t is mm along the left normal from the
baseline, so row j is the line t = (j-1)*D between s = 0 and s = length. The
rotation uses a Q20 unit vector and mulq(), so all intermediates stay within
+-2**30 for points within 2**26 mm (67 km) of A1.
"""
from firmware.fixed import mulq, ONE


class PointLineMap:
    def __init__(self, a1, b1, spacing, rows):
        ax = int(a1[0])
        ay = int(a1[1])
        dx = int(b1[0]) - ax
        dy = int(b1[1]) - ay
        if dx == 0 and dy == 0:
            raise ValueError("a1 and b1 are the same point")
        if spacing <= 0:
            raise ValueError("row spacing must be > 0")
        if rows < 1:
            raise ValueError("rows must be >= 1")
        # Construction may use bigints (not on the tick): exact rounding.
        n2 = dx * dx + dy * dy
        length = isqrt_big(n2)
        if (length + 1) * (length + 1) - n2 < n2 - length * length:
            length += 1
        self.ax = ax
        self.ay = ay
        self.length = length              # mm, |A1B1|
        self.lane = 0                     # the lanes (mm beyond the row ends),
        self.home_lane = 0                # set by the firmware's Config
        self.spacing = int(spacing)
        self.rows = int(rows)
        # Q20 unit vector along A->B, from the length to 2**-20 mm (not the
        # rounded mm length, whose error would tilt the rows).
        fine = isqrt_big(n2 << 40)
        self.ux = _div_round(dx * ONE * ONE, fine)
        self.uy = _div_round(dy * ONE * ONE, fine)

    # -- field coordinates ------------------------------------------------
    def s_of(self, x, y):
        """mm along A1->B1 of the point (x, y), from the A end."""
        return mulq(x - self.ax, self.ux) + mulq(y - self.ay, self.uy)

    def t_of(self, x, y):
        """mm along the left normal of A1->B1 of (x, y), from the baseline."""
        return mulq(y - self.ay, self.ux) - mulq(x - self.ax, self.uy)

    def x_of(self, s, t):
        """World x (mm) of the field point (s, t)."""
        return self.ax + mulq(s, self.ux) - mulq(t, self.uy)

    def y_of(self, s, t):
        """World y (mm) of the field point (s, t)."""
        return self.ay + mulq(s, self.uy) + mulq(t, self.ux)

    def row_t(self, j):
        """t of working path j (1-based)."""
        return (j - 1) * self.spacing

    def row_of_t(self, t):
        """Nearest working path to the field offset t, clamped to 1..rows."""
        j = (t + (self.spacing >> 1)) // self.spacing + 1
        if j < 1:
            return 1
        if j > self.rows:
            return self.rows
        return j

    # -- the contract API (world mm) ----------------------------------------
    def endpoints(self, j):
        """(ax, ay, bx, by) of working path j in world mm."""
        t = self.row_t(j)
        return (self.x_of(0, t), self.y_of(0, t),
                self.x_of(self.length, t), self.y_of(self.length, t))

    def nearest_row(self, x, y):
        return self.row_of_t(self.t_of(x, y))

    def along(self, j, x, y):
        # Rows are parallel shifts of the baseline, so the projection of a
        # point onto any row has the same distance from that row's A end.
        return self.s_of(x, y)

    def offset(self, j, x, y):
        return self.t_of(x, y) - self.row_t(j)


def _div_round(a, b):
    # round(a / b) for b > 0, ties away from zero
    if a >= 0:
        return (2 * a + b) // (2 * b)
    return -((-2 * a + b) // (2 * b))


def isqrt_big(n):
    # floor(sqrt(n)) for any non-negative int (construction time only)
    if n <= 0:
        return 0
    x = 1 << ((n.bit_length() + 1) >> 1) if hasattr(n, "bit_length") else n
    while True:
        y = (x + n // x) >> 1
        if y >= x:
            return x
        x = y
