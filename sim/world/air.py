"""The radio medium: every frame a robot sends reaches every other robot,
unless the channel model drops it. Seeded, so lockstep runs repeat exactly.

Channel model (scenario [radio]): `loss` probability per receiver, `delay`
seconds (rounded up to whole ticks, added to `base_ticks`: 1 in lockstep, so
a frame sent during tick k arrives before tick k+1), `range` metres between
sender and receiver (0 = unlimited).

Radio faults (sim.faults.schedule.RADIO) act on each copy sender -> receiver
while active. Every copy within the scenario's range goes through the same
checks in the same order, whatever the outcome: the base loss draw from
`self.rng` (exactly as without faults), then every active fault in schedule
order, each drawing from its own stream [seed, 0xFA, fault.index]. So adding
a fault never changes the base draws nor another fault's. The copy is then
dropped if the base loss or any fault drops it (the first one in that order
is credited), else delayed, duplicated and corrupted as the faults decided.
"""
import math

import numpy as np

from sim.faults.schedule import RADIO

_FAULT_STREAM = 0xFA


def corrupt_frame(rng, frame):
    """A damaged copy of `frame`, never equal to it: half the time 1-3 bit
    flips at distinct positions anywhere in it (distinct, so two flips never
    cancel), else truncation by 1..len-1 trailing bytes."""
    n = len(frame)
    if n == 0:
        return bytes(frame)
    if n >= 2 and rng.random() < 0.5:
        return bytes(frame[:n - int(rng.integers(1, n))])
    out = bytearray(frame)
    k = min(int(rng.integers(1, 4)), 8 * n)
    for b in rng.choice(8 * n, size=k, replace=False):
        out[b >> 3] ^= 1 << (b & 7)
    return bytes(out)


class _Effect:
    """What one fault decided for one copy."""
    __slots__ = ("drop", "extra_s", "twice", "frame")

    def __init__(self, drop=False, extra_s=0.0, twice=False, frame=None):
        self.drop = drop
        self.extra_s = extra_s
        self.twice = twice
        self.frame = frame          # the corrupted bytes, or None


_NOTHING = _Effect()


class _RadioFault:
    """One radio fault's per-copy decisions, from its own RNG stream."""

    def __init__(self, fault, seed):
        self.fault = fault
        self.kind = fault.kind
        self.p = fault.params
        self.rng = np.random.default_rng([seed, _FAULT_STREAM, fault.index])
        self.bad = {}               # burst: (sender, receiver) -> link in the bad state
        if self.kind == "partition":
            # robots not named form one more group
            self.group = {r: g for g, ids in enumerate(self.p["groups"]) for r in ids}
            self.others = len(self.p["groups"])

    def _touches(self, s, r):
        f = self.fault
        if f.robots is not None and s not in f.robots and r not in f.robots:
            return False
        if self.kind == "loss":
            # from/to narrow the loss to one direction (an asymmetric link)
            fr, to = self.p["from"], self.p["to"]
            return (not fr or s in fr) and (not to or r in to)
        return True

    def decide(self, s, r, frame, pos):
        k, p = self.kind, self.p
        if k == "partition":
            g = self.group
            return _Effect(drop=g.get(s, self.others) != g.get(r, self.others))
        if k == "radio_off":
            d, hit = p["direction"], self.fault.hits
            return _Effect(drop=(d != "rx" and hit(s)) or (d != "tx" and hit(r)))
        if not self._touches(s, r):
            return _NOTHING
        if k == "range":
            return _Effect(drop=math.dist(pos[s], pos[r]) > p["range"])
        rng = self.rng
        if k == "loss":
            return _Effect(drop=rng.random() < p["p"])
        if k == "burst":
            # Gilbert-Elliott: the link's state moves first, then the copy
            # is lost with that state's loss probability
            u = rng.random()
            bad = u >= p["p_bg"] if self.bad.get((s, r), False) else u < p["p_gb"]
            self.bad[(s, r)] = bad
            return _Effect(drop=rng.random() < (p["loss_bad"] if bad else p["loss_good"]))
        if k == "delay":
            jitter = rng.uniform(0.0, p["jitter"]) if p["jitter"] > 0 else 0.0
            return _Effect(extra_s=p["delay"] + jitter)
        if k == "duplicate":
            return _Effect(twice=rng.random() < p["p"])
        if k == "corrupt":
            if rng.random() < p["p"]:
                return _Effect(frame=corrupt_frame(rng, frame))
            return _NOTHING
        raise ValueError("not a radio fault: %s" % k)


class Air:
    def __init__(self, n, seed, loss=0.0, delay_s=0.0, range_m=0.0, tick_s=0.1,
                 faults=(), base_ticks=1):
        self.n = n
        self.rng = np.random.default_rng([seed, 0xA1])
        self.loss = loss
        self.delay_s = delay_s
        self.tick_s = tick_s
        self.tick_ms = int(round(tick_s * 1000))
        self.base_ticks = base_ticks
        self.delay_ticks = self._ticks(0.0)
        self.range_m = range_m
        self.faults = [_RadioFault(f, seed) for f in faults if f.kind in RADIO]
        self.queue = {}             # tick -> [(receiver, frame, corrupted)], in send order
        self.sent = 0
        self.delivered = 0
        self.lost = 0               # base loss ([radio] loss)
        self.out_of_range = 0       # the scenario's range
        self.dropped = 0            # by faults
        self.duplicated = 0
        self.corrupted_to = [0] * n     # corrupted copies delivered, by receiver

    def _ticks(self, extra_s):
        return self.base_ticks + max(0, math.ceil((self.delay_s + extra_s) / self.tick_s - 1e-9))

    def transmit(self, tick, sender, frame, pos, receivers):
        """Frame sent by `sender` during `tick`; pos: (N, 2) true positions."""
        self.sent += 1
        t_ms = tick * self.tick_ms
        active = [x for x in self.faults if x.fault.active(t_ms)]
        for j in receivers:
            if j == sender:
                continue
            if self.range_m > 0 and math.dist(pos[sender], pos[j]) > self.range_m:
                self.out_of_range += 1
                continue
            lost = self.loss > 0 and self.rng.random() < self.loss
            effects = [(x, x.decide(sender, j, frame, pos)) for x in active]
            if lost:
                self.lost += 1
                continue
            if active:
                self._faulted(tick, j, frame, effects)
            else:
                self.queue.setdefault(tick + self.delay_ticks, []).append((j, frame, False))

    def _faulted(self, tick, j, frame, effects):
        for x, e in effects:
            if e.drop:
                x.fault.count("frames_dropped")
                self.dropped += 1
                return
        extra, twice, bad = 0.0, False, None
        for x, e in effects:
            if e.extra_s > 0:
                x.fault.count("frames_delayed")
                extra += e.extra_s
            if e.twice and not twice:
                x.fault.count("frames_duplicated")
                twice = True
            if e.frame is not None and bad is None:
                x.fault.count("frames_corrupted")
                bad = e.frame
        copy = (j, frame, False) if bad is None else (j, bad, True)
        due = self.queue.setdefault(tick + self._ticks(extra), [])
        due.append(copy)
        if twice:
            self.duplicated += 1
            due.append(copy)

    def due(self, tick, receivers=None):
        """{receiver: [frames]} to deliver before `tick`'s GNSS message.
        `receivers`: who can take frames now (None = everyone); copies for
        the others (a robot paused, cut off or gone) are lost, uncounted."""
        out = {}
        for j, f, corrupted in self.queue.pop(tick, ()):
            if receivers is not None and j not in receivers:
                continue
            out.setdefault(j, []).append(f)
            self.delivered += 1
            if corrupted:
                self.corrupted_to[j] += 1
        return out
