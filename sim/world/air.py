"""The radio medium: every frame a robot sends reaches every other robot,
unless the channel model drops it. Seeded, so lockstep runs repeat exactly.

Channel model (scenario [radio]): `loss` probability per receiver, `delay`
seconds (rounded up to whole ticks; frames always arrive at the earliest on
the next tick), `range` metres between sender and receiver (0 = unlimited).
"""
import math

import numpy as np


class Air:
    def __init__(self, n, seed, loss=0.0, delay_s=0.0, range_m=0.0, tick_s=0.1):
        self.n = n
        self.rng = np.random.default_rng([seed, 0xA1])
        self.loss = loss
        self.delay_ticks = 1 + max(0, math.ceil(delay_s / tick_s - 1e-9))
        self.range_m = range_m
        self.queue = {}             # tick -> [(receiver, frame)], in send order
        self.sent = 0
        self.delivered = 0
        self.lost = 0
        self.out_of_range = 0

    def transmit(self, tick, sender, frame, pos, receivers):
        """Frame sent by `sender` during `tick`; pos: (N, 2) true positions."""
        self.sent += 1
        due = self.queue.setdefault(tick + self.delay_ticks, [])
        for j in receivers:
            if j == sender:
                continue
            if self.range_m > 0 and math.dist(pos[sender], pos[j]) > self.range_m:
                self.out_of_range += 1
                continue
            if self.loss > 0 and self.rng.random() < self.loss:
                self.lost += 1
                continue
            due.append((j, frame))

    def due(self, tick):
        """{receiver: [frames]} to deliver before `tick`'s GNSS message."""
        out = {}
        for j, f in self.queue.pop(tick, ()):
            out.setdefault(j, []).append(f)
            self.delivered += 1
        return out
