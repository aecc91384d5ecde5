"""Ground-truth measurements: collisions, crop damage, spraying, homecoming.

``Metrics.update`` is called once per tick after the physics step and returns the
JSON-able events of that tick.
"""
from __future__ import annotations

import math

import numpy as np

from .geometry import FieldGeometry

_EPS = 1e-9


class Metrics:
    def __init__(self, geometry: FieldGeometry, radius: float, targets, spray_s: float,
                 tick_ms: int, garages, spray_tolerance: float = 0.1,
                 home_tolerance: float = 0.1):
        self.geometry = geometry
        self.radius = float(radius)
        self.targets = np.asarray(targets, dtype=np.float64).reshape(-1, 2)
        self.garages = np.asarray(garages, dtype=np.float64).reshape(-1, 2)
        self.spray_s = float(spray_s)
        self.tick_ms = int(tick_ms)
        self.spray_tolerance = float(spray_tolerance)
        self.home_tolerance = float(home_tolerance)
        # consecutive ticks a robot must stand at a target with the spray on
        self.spray_ticks = max(1, math.ceil(self.spray_s * 1000.0 / self.tick_ms - _EPS))

        n = self.garages.shape[0]
        m = self.targets.shape[0]
        self.n = n
        self._crop_t = geometry.crop_row_t()          # (rows+1,)
        self._iu = np.triu_indices(n, 1)              # pairs i < j

        self.collisions = 0
        self.crop_damage = 0
        self.crop_damage_s = np.zeros(n)
        self.sprayed = np.zeros(m, dtype=bool)
        self.sprayed_by = np.full(m, -1, dtype=np.int64)
        # whole spray runs at a target already sprayed (wasted spray: a
        # target taken over and sprayed by its owner as well, say)
        self.resprayed = np.zeros(m, dtype=np.int64)
        self.home_ms = np.full(n, -1, dtype=np.int64)
        self.min_distance_m = math.inf

        self._contact = np.zeros((n, n), dtype=bool)  # pair currently overlapping
        self._in_crop = np.zeros(n, dtype=bool)       # robot currently damaging crop
        # a target is a plant on a ridge beside the path: it is sprayed from
        # its projection onto its nearest working path (Eq. 22-24)
        if m:
            ts, tt = geometry.to_field(self.targets)
            self._target_s = ts
            self._target_t = (geometry.nearest_row(self.targets) - 1) * geometry.spacing
        else:
            self._target_s = self._target_t = np.zeros(0)
        self._spray_target = np.full(n, -1, dtype=np.int64)
        self._spray_count = np.zeros(n, dtype=np.int64)

    # ------------------------------------------------------------------------
    @property
    def makespan_ms(self) -> int:
        if self.n and bool(np.all(self.home_ms >= 0)):
            return int(self.home_ms.max())
        return -1

    @property
    def all_home(self) -> bool:
        return bool(np.all(self.home_ms >= 0))

    def crop_distance(self, pos):
        """(N, rows+1) distance from each centre to each crop-row segment."""
        s, t = self.geometry.to_field(np.asarray(pos, dtype=np.float64).reshape(-1, 2))
        ds = np.maximum(0.0, np.maximum(-s, s - self.geometry.length))
        dt = t[:, None] - self._crop_t[None, :]
        return np.hypot(ds[:, None], dt)

    def spray_room(self, pos):
        """(N, targets) distance from each centre to the point each target
        is sprayed from: a body nearer than the fleet's clearance leaves no
        room to spray it."""
        s, t = self.geometry.to_field(np.asarray(pos, dtype=np.float64).reshape(-1, 2))
        return np.hypot(s[:, None] - self._target_s[None, :], t[:, None] - self._target_t[None, :])

    # ------------------------------------------------------------------------
    def update(self, t_ms: int, pos, spray, done) -> list[dict]:
        t_ms = int(t_ms)
        pos = np.asarray(pos, dtype=np.float64).reshape(self.n, 2)
        spray = np.asarray(spray, dtype=bool).reshape(self.n)
        done = np.asarray(done, dtype=bool).reshape(self.n)
        events: list[dict] = []

        # -- collisions (pairwise, vectorised) --------------------------------
        if self.n > 1:
            diff = pos[:, None, :] - pos[None, :, :]
            dist = np.hypot(diff[..., 0], diff[..., 1])
            iu, ju = self._iu
            pd = dist[iu, ju]
            self.min_distance_m = min(self.min_distance_m, float(pd.min()))
            overlap = pd < 2.0 * self.radius - _EPS
            new = overlap & ~self._contact[iu, ju]
            for k in np.flatnonzero(new):
                i, j = int(iu[k]), int(ju[k])
                mid = 0.5 * (pos[i] + pos[j])
                self.collisions += 1
                events.append({"t_ms": t_ms, "type": "collision", "robots": [i, j],
                               "distance_m": round(float(pd[k]), 3),
                               "x": round(float(mid[0]), 3), "y": round(float(mid[1]), 3)})
            self._contact[iu, ju] = overlap

        # -- crop damage ------------------------------------------------------
        cd = self.crop_distance(pos)
        hit = cd < self.radius
        in_crop = hit.any(axis=1)
        self.crop_damage_s += np.where(in_crop, self.tick_ms / 1000.0, 0.0)
        for i in np.flatnonzero(in_crop & ~self._in_crop):
            i = int(i)
            k = int(np.argmin(cd[i]))
            self.crop_damage += 1
            events.append({"t_ms": t_ms, "type": "crop_damage", "robot": i,
                           "x": round(float(pos[i, 0]), 3), "y": round(float(pos[i, 1]), 3),
                           "crop_row": k})
        self._in_crop = in_crop

        # -- spraying ---------------------------------------------------------
        if self.targets.shape[0]:
            # the robot stands on the target's working path within the
            # tolerance of the target's projection onto it
            rs, rt = self.geometry.to_field(pos)
            ds = np.abs(rs[:, None] - self._target_s[None, :])
            dt = np.abs(rt[:, None] - self._target_t[None, :])
            tdist = np.where(dt <= self.spray_tolerance, ds, np.inf)
            for i in range(self.n):
                if not spray[i]:
                    self._spray_target[i] = -1
                    self._spray_count[i] = 0
                    continue
                d = np.where(self.sprayed, np.inf, tdist[i])
                m = int(np.argmin(d))
                again = not d[m] <= self.spray_tolerance
                if again:
                    # (no unsprayed target here: one sprayed before?)
                    m = int(np.argmin(tdist[i]))
                    if not tdist[i, m] <= self.spray_tolerance:
                        self._spray_target[i] = -1
                        self._spray_count[i] = 0
                        continue
                key = m + len(self.targets) if again else m
                if self._spray_target[i] == key:
                    self._spray_count[i] += 1
                else:
                    self._spray_target[i] = key
                    self._spray_count[i] = 1
                if self._spray_count[i] < self.spray_ticks:
                    continue
                # a whole spray run
                self._spray_target[i] = -1
                self._spray_count[i] = 0
                if again:
                    self.resprayed[m] += 1
                    continue
                self.sprayed[m] = True
                self.sprayed_by[m] = i
                events.append({"t_ms": t_ms, "type": "spray", "robot": i, "target": m,
                               "x": round(float(self.targets[m, 0]), 3),
                               "y": round(float(self.targets[m, 1]), 3)})

        # -- homecoming -------------------------------------------------------
        gd = np.hypot(*(pos - self.garages).T)
        # a robot that set out again (it took over a silent robot's targets,
        # or went back for targets it had given up beside a body): its time
        # is that of its next homecoming
        self.home_ms[(~done) & (gd > self.home_tolerance) & (self.home_ms >= 0)] = -1
        for i in np.flatnonzero(done & (gd <= self.home_tolerance) & (self.home_ms < 0)):
            i = int(i)
            self.home_ms[i] = t_ms
            events.append({"t_ms": t_ms, "type": "home", "robot": i})

        return events

    # ------------------------------------------------------------------------
    def summary(self) -> dict:
        return {
            "makespan_s": (self.makespan_ms / 1000.0) if self.makespan_ms >= 0 else None,
            "collisions": int(self.collisions),
            "crop_damage": int(self.crop_damage),
            "crop_damage_s": [float(x) for x in self.crop_damage_s],
            "targets_total": int(self.targets.shape[0]),
            "targets_sprayed": int(self.sprayed.sum()),
            "min_distance_m": (None if math.isinf(self.min_distance_m)
                               else float(self.min_distance_m)),
        }
