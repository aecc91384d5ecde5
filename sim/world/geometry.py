"""Field geometry: the baseline A1->B1, working paths and crop rows (any orientation).

Field frame: ``s`` along A1->B1 measured from A1, ``t`` along the left-hand normal
``n = (-u_y, u_x)``.  Working path j (1-based) is the line t = (j-1)*spacing for
0 <= s <= length.  The plants stand on the crop rows, which lie half a spacing either side
of every working path: crop row k (0-based, k = 0..rows) is t = (k - 0.5)*spacing for
0 <= s <= length, so working path j runs between crop rows j-1 and j (20 crop rows for 19
working paths).
"""
from __future__ import annotations

import numpy as np


class FieldGeometry:
    def __init__(self, a1, b1, spacing: float, rows: int, headland: float = 2.0):
        self.a1 = np.asarray(a1, dtype=np.float64).reshape(2)
        self.b1 = np.asarray(b1, dtype=np.float64).reshape(2)
        self.spacing = float(spacing)
        self.rows = int(rows)
        self.headland = float(headland)
        d = self.b1 - self.a1
        self.length = float(np.hypot(d[0], d[1]))
        if not self.length > 0.0:
            raise ValueError("field baseline a1 and b1 must be distinct points")
        if not self.spacing > 0.0:
            raise ValueError("field spacing must be positive")
        if self.rows < 1:
            raise ValueError("field must have at least one row")
        self.u = d / self.length
        self.n = np.array([-self.u[1], self.u[0]])

    # -- frames ---------------------------------------------------------------
    def to_field(self, xy):
        """World (..., 2) -> (s, t) arrays of shape (...)."""
        p = np.asarray(xy, dtype=np.float64) - self.a1
        s = p[..., 0] * self.u[0] + p[..., 1] * self.u[1]
        t = p[..., 0] * self.n[0] + p[..., 1] * self.n[1]
        return s, t

    def to_world(self, s, t):
        """(s, t) (scalars or arrays) -> world points of shape (..., 2)."""
        s = np.asarray(s, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64)
        x = self.a1[0] + s * self.u[0] + t * self.n[0]
        y = self.a1[1] + s * self.u[1] + t * self.n[1]
        return np.stack([x, y], axis=-1)

    # -- rows -----------------------------------------------------------------
    def row_t(self, j: int) -> float:
        """t of working path j (1-based)."""
        return (j - 1) * self.spacing

    def row_ends(self, j: int):
        """(A_j, B_j) world points of working path j (1-based)."""
        t = self.row_t(j)
        return self.to_world(0.0, t), self.to_world(self.length, t)

    @property
    def crop_rows(self) -> int:
        """Number of crop rows (rows + 1)."""
        return self.rows + 1

    def crop_row_t(self, k=None):
        """t of crop row k (0-based, 0..rows); all of them as an array if k is None."""
        if k is None:
            return (np.arange(self.rows + 1, dtype=np.float64) - 0.5) * self.spacing
        return (k - 0.5) * self.spacing

    def crop_row_ends(self, k: int):
        t = self.crop_row_t(k)
        return self.to_world(0.0, t), self.to_world(self.length, t)

    def nearest_row(self, xy):
        """1-based index of the nearest working path (clipped to 1..rows)."""
        _, t = self.to_field(xy)
        j = np.rint(t / self.spacing).astype(np.int64) + 1
        return np.clip(j, 1, self.rows)

    def outline(self):
        """Corners (5,2) of the headland outline, closed: s in [-headland, length+headland],
        t in [-spacing, rows*spacing] (one spacing of perimeter around the outer paths)."""
        h = self.headland
        s = np.array([-h, self.length + h, self.length + h, -h, -h])
        t = np.array([-1.0, -1.0, self.rows, self.rows, -1.0]) * self.spacing
        return self.to_world(s, t)

    def __repr__(self):
        return (f"FieldGeometry(a1={self.a1.tolist()}, b1={self.b1.tolist()}, "
                f"spacing={self.spacing}, rows={self.rows}, headland={self.headland})")
