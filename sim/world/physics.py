"""Disc robot bodies with speed and turn-rate limits (deterministic numpy float64)."""
from __future__ import annotations

import math

import numpy as np

_EPS = 1e-9


def wrap_angle(a):
    """Wrap to [-pi, pi)."""
    return (np.asarray(a, dtype=np.float64) + math.pi) % (2.0 * math.pi) - math.pi


class Bodies:
    """N disc robots.

    ``step(v_cmd)``: per active body with a non-zero command, the speed is clamped to
    ``max_speed``; if the heading error is at least what it can turn in one tick
    (``turn_rate*tick``) it turns in place by that much (shortest way, the completing tick
    snaps exactly onto the command direction) and does not translate; a smaller error is
    absorbed at once: heading := command direction and it moves ``v*tick``.  So a 90 deg
    turn at 90 deg/s and 0.1 s ticks is 10 ticks in place, then it drives.
    """

    def __init__(self, start_xy, radius: float, max_speed, turn_rate, tick_s: float,
                 heading0=None):
        self.pos = np.array(start_xy, dtype=np.float64).reshape(-1, 2).copy()
        n = self.pos.shape[0]
        self.n = n
        self.radius = float(radius)
        self.max_speed = np.broadcast_to(np.asarray(max_speed, dtype=np.float64), (n,)).copy()
        self.turn_rate = np.broadcast_to(
            np.radians(np.asarray(turn_rate, dtype=np.float64)), (n,)).copy()  # rad/s
        self.tick_s = float(tick_s)
        if heading0 is None:
            self.heading = np.zeros(n)
        else:
            self.heading = wrap_angle(np.broadcast_to(
                np.asarray(heading0, dtype=np.float64), (n,))).copy()
        self.distance = np.zeros(n)
        self.active = np.ones(n, dtype=bool)
        self.speed = np.zeros(n)      # speed actually driven in the last tick (m/s)
        self.turning = np.zeros(n, dtype=bool)  # turned in place in the last tick

    def step(self, v_cmd):
        v = np.asarray(v_cmd, dtype=np.float64).reshape(self.n, 2)
        mag = np.hypot(v[:, 0], v[:, 1])
        moving = self.active & (mag > 0.0)
        speed = np.minimum(mag, self.max_speed)
        want = np.arctan2(v[:, 1], v[:, 0])
        err = wrap_angle(want - self.heading)
        max_turn = self.turn_rate * self.tick_s
        # an error of a full tick's turn or more is turned in place (no translation);
        # the tick that completes the turn lands exactly on the command direction
        turn = moving & (np.abs(err) >= max_turn - _EPS)
        drive = moving & ~turn
        # turn in place (an exact half turn goes counter-clockwise)
        sgn = np.where(err >= 0.0, 1.0, -1.0)
        last = np.abs(err) <= max_turn + _EPS
        turned = np.where(last, want, wrap_angle(self.heading + sgn * max_turn))
        self.heading = np.where(turn, turned, self.heading)
        # drive
        self.heading = np.where(drive, want, self.heading)
        d = np.where(drive, speed * self.tick_s, 0.0)
        unit = v / np.where(mag > 0.0, mag, 1.0)[:, None]
        self.pos += unit * d[:, None]
        self.distance += d
        self.speed = np.where(drive, speed, 0.0)
        self.turning = turn
        return self.pos
