"""Radio fault injectors of the air (sim.world.air), one test per kind, plus:
no faults = the earlier implementation draw for draw, and 10,000 corrupted
itinerary frames through the air into real firmware decoding."""
import collections
import math

import numpy as np
import pytest

from firmware.itinerary import MAX_FRAME, Itinerary, decode_into, encode_into
from sim.faults.schedule import parse_spec, validate
from sim.world.air import Air, corrupt_frame


def err(where, value, why):
    return ValueError(f"{where} = {value}: {why}")


def faults(*specs, n=4):
    return validate([parse_spec(s) for s in specs], n, err)


# robots 1 m apart on a line
LINE = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])


def frame(sender, tick):
    return bytes([0x9d, sender]) + tick.to_bytes(2, "big")


def run(air, ticks, pos=LINE, senders=None, drain=40):
    """The engine's order: due(k), then every sender transmits one frame.
    -> {(sender, receiver): [(tick sent, tick delivered), ...]} in arrival order."""
    n = len(pos)
    senders = range(n) if senders is None else senders
    got = collections.defaultdict(list)
    for k in range(ticks + drain):
        for j, frames in air.due(k).items():
            for f in frames:
                got[(f[1], j)].append((int.from_bytes(f[2:4], "big"), k))
        if k < ticks:
            for s in senders:
                air.transmit(k, s, frame(s, k), pos, list(range(n)))
    return got


class _OldAir:
    """sim/world/air.py before the fault injectors, verbatim (the reference)."""

    def __init__(self, n, seed, loss=0.0, delay_s=0.0, range_m=0.0, tick_s=0.1):
        self.n = n
        self.rng = np.random.default_rng([seed, 0xA1])
        self.loss = loss
        self.delay_ticks = 1 + max(0, math.ceil(delay_s / tick_s - 1e-9))
        self.range_m = range_m
        self.queue = {}
        self.sent = 0
        self.delivered = 0
        self.lost = 0
        self.out_of_range = 0

    def transmit(self, tick, sender, frame, pos, receivers):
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
        out = {}
        for j, f in self.queue.pop(tick, ()):
            out.setdefault(j, []).append(f)
            self.delivered += 1
        return out


def _trace(air, ticks=300, seed=11):
    """Every due() result and the counters, robots moving at random."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(ticks):
        out.append(sorted(air.due(k).items()))
        pos = rng.uniform(0.0, 8.0, (4, 2))
        for s in range(4):
            air.transmit(k, s, frame(s, k), pos, [0, 1, 2, 3])
    return out, (air.sent, air.delivered, air.lost, air.out_of_range)


@pytest.mark.parametrize("kw", [{}, {"loss": 0.3}, {"delay_s": 0.25},
                                {"loss": 0.2, "delay_s": 0.1, "range_m": 5.0},
                                {"range_m": 4.0, "tick_s": 0.05, "delay_s": 0.12}])
def test_no_faults_same_as_before(kw):
    old = _trace(_OldAir(4, 3, **kw))
    assert _trace(Air(4, 3, **kw)) == old
    # faults outside their window, and kinds the air does not handle, change nothing
    later = faults("loss at=100 p=1", "corrupt at=50 duration=1 p=1", "gnss_off", "kill")
    assert _trace(Air(4, 3, faults=later, **kw)) == old


def test_no_faults_digest_unchanged():
    # measured with the implementation before the fault injectors
    air = Air(4, 3, loss=0.3, delay_s=0.25, range_m=6.0)
    rng = np.random.default_rng(7)
    for k in range(400):
        pos = rng.uniform(0, 10, (4, 2))
        for s in range(4):
            air.transmit(k, s, bytes([s, k % 256, 0x9d]), pos, [0, 1, 2, 3])
        air.due(k)
    assert (air.sent, air.delivered, air.lost, air.out_of_range) == (1600, 2054, 894, 1832)


def test_faults_leave_the_base_draws_alone():
    # base loss decides the same copies with or without a partition on top
    base = run(Air(4, 5, loss=0.4), 200)
    cut = run(Air(4, 5, loss=0.4, faults=faults("partition groups=0,1/2,3")), 200)
    for (s, r), got in base.items():
        assert cut.get((s, r), []) == (got if (s < 2) == (r < 2) else [])


def test_faults_leave_each_other_alone():
    # a loss fault drops the same copies whether or not a delay fault is added
    one = run(Air(4, 5, faults=faults("loss p=0.5")), 200)
    two = run(Air(4, 5, faults=faults("loss p=0.5", "delay delay=0.3")), 200)
    assert {k: [s for s, _ in v] for k, v in one.items()} == \
           {k: [s for s, _ in v] for k, v in two.items()}


def test_loss_hits_the_robots_named():
    air = Air(4, 1, faults=faults("loss p=1 robots=1"))
    got = run(air, 50)
    for s in range(4):
        for r in range(4):
            if s != r:
                assert len(got.get((s, r), [])) == (0 if 1 in (s, r) else 50)
    assert air.faults[0].fault.stats == {"frames_dropped": 50 * 6}
    assert air.dropped == 300 and air.lost == 0


def test_loss_one_direction():
    air = Air(4, 1, faults=faults("loss p=1 from=0 to=2,3"))
    got = run(air, 50)
    assert not got.get((0, 2)) and not got.get((0, 3))
    assert len(got[(2, 0)]) == len(got[(3, 0)]) == len(got[(0, 1)]) == 50
    assert len(got[(2, 3)]) == 50


def test_loss_probability():
    air = Air(4, 2, faults=faults("loss p=0.3"))
    run(air, 500)
    copies = 500 * 12
    assert abs(air.dropped / copies - 0.3) < 0.03
    assert air.faults[0].fault.stats["frames_dropped"] == air.dropped


def test_loss_window():
    # at = 1 s, duration = 2 s: the ticks 10..29 (tick 0.1 s)
    got = run(Air(2, 1, faults=faults("loss at=1 duration=2 p=1", n=2)), 50, pos=LINE[:2])
    sent = [s for s, _ in got[(0, 1)]]
    assert sent == [k for k in range(50) if not 10 <= k < 30]


def _bursts(ticks_sent, ticks):
    """Lengths of the runs of lost frames."""
    arrived = set(ticks_sent)
    runs, cur = [], 0
    for k in range(ticks):
        if k in arrived:
            if cur:
                runs.append(cur)
            cur = 0
        else:
            cur += 1
    return runs + ([cur] if cur else [])


def test_burst_losses_come_in_bursts_per_link():
    ticks = 4000
    air = Air(3, 4, faults=faults("burst p_gb=0.05 p_bg=0.2 loss_good=0 loss_bad=1", n=3))
    got = run(air, ticks, pos=LINE[:3])
    rate = air.dropped / (ticks * 6)
    # stationary share of the bad state: p_gb / (p_gb + p_bg) = 0.2
    assert 0.15 < rate < 0.25
    patterns = []
    for link in [(0, 1), (0, 2), (1, 0), (2, 1)]:
        sent = [s for s, _ in got[link]]
        runs = _bursts(sent, ticks)
        # a bad state lasts 1 / p_bg = 5 frames on average; i.i.d. loss at
        # the same rate would give runs of 1.25
        assert 4.0 < np.mean(runs) < 6.0, (link, np.mean(runs))
        patterns.append(sent)
    # every link has its own state
    assert all(a != b for i, a in enumerate(patterns) for b in patterns[i + 1:])
    assert air.faults[0].fault.stats["frames_dropped"] == air.dropped


def test_burst_good_state_loss():
    # never leaving the good state: loss_good alone, i.i.d.
    air = Air(2, 4, faults=faults("burst p_gb=0 p_bg=1 loss_good=0.5 loss_bad=1", n=2))
    run(air, 2000, pos=LINE[:2])
    assert abs(air.dropped / 4000 - 0.5) < 0.04


def test_delay_fixed():
    air = Air(4, 1, faults=faults("delay delay=0.3 robots=2"))
    got = run(air, 30)
    for (s, r), arr in got.items():
        extra = 3 if 2 in (s, r) else 0
        assert all(d == k + 1 + extra for k, d in arr)
    assert air.faults[0].fault.stats == {"frames_delayed": 30 * 6}


def test_delay_adds_to_the_scenario_delay():
    got = run(Air(2, 1, delay_s=0.2, faults=faults("delay delay=0.15", n=2)), 10, pos=LINE[:2])
    # 1 + ceil((0.2 + 0.15) / 0.1)
    assert all(d == k + 5 for k, d in got[(0, 1)])


def test_jitter_reorders_and_loses_nothing():
    air = Air(2, 6, faults=faults("delay delay=0 jitter=0.5", n=2))
    got = run(air, 200, pos=LINE[:2])
    sent = [s for s, _ in got[(0, 1)]]
    assert sorted(sent) == list(range(200))
    assert sent != sorted(sent)
    assert sum(a > b for a, b in zip(sent, sent[1:])) > 20
    assert all(k + 1 <= d <= k + 6 for k, d in got[(0, 1)])


def test_duplicate():
    air = Air(4, 1, faults=faults("duplicate p=1 robots=3"))
    got = run(air, 20)
    for (s, r), arr in got.items():
        want = [(k, k + 1) for k in range(20)]
        if 3 in (s, r):
            want = [x for x in want for _ in (0, 1)]
        assert arr == want
    assert air.faults[0].fault.stats == {"frames_duplicated": 20 * 6}
    assert air.duplicated == 120 and air.delivered == 20 * 12 + 120


def test_duplicate_probability():
    air = Air(4, 2, faults=faults("duplicate p=0.25"))
    run(air, 400)
    assert abs(air.duplicated / (400 * 12) - 0.25) < 0.03


def test_corrupt_changes_every_copy_and_counts_per_receiver():
    # random 20-byte frames: far apart, so a damaged copy is never another frame
    rng = np.random.default_rng(0)
    sent = {(s, k): rng.bytes(20) for s in range(4) for k in range(60)}
    air = Air(4, 1, faults=faults("corrupt p=1 robots=0"))
    bad = [0] * 4
    for k in range(60):
        for j, frames in air.due(k).items():
            for f in frames:
                bad[j] += f not in [sent[(s, k - 1)] for s in range(4)]
        if k < 59:
            for s in range(4):
                air.transmit(k, s, sent[(s, k)], LINE, [0, 1, 2, 3])
    # robot 0 hears only corrupted copies; the others 1 in 3 (those from 0)
    assert air.corrupted_to == bad == [59 * 3, 59, 59, 59]
    assert air.faults[0].fault.stats == {"frames_corrupted": 59 * 6}


def test_corrupt_probability():
    air = Air(4, 9, faults=faults("corrupt p=0.1"))
    for k in range(500):
        air.due(k)
        for s in range(4):
            air.transmit(k, s, frame(s, k), LINE, [0, 1, 2, 3])
    assert abs(air.faults[0].fault.stats["frames_corrupted"] / (500 * 12) - 0.1) < 0.02


def test_corrupt_frame_flips_or_truncates():
    rng = np.random.default_rng(3)
    f = bytes(range(40))
    flips, cuts = collections.Counter(), collections.Counter()
    for _ in range(3000):
        c = corrupt_frame(rng, f)
        assert c != f
        if len(c) == len(f):
            flips[sum(bin(a ^ b).count("1") for a, b in zip(c, f))] += 1
        else:
            assert 1 <= len(c) < len(f) and f.startswith(c)
            cuts[len(f) - len(c)] += 1
    assert set(flips) == {1, 2, 3}
    assert sum(cuts.values()) > 1000 and sum(flips.values()) > 1000
    assert min(cuts) == 1 and max(cuts) == 39
    # a 1-byte frame cannot be truncated to something: flips only
    assert all(len(corrupt_frame(rng, b"\x9d")) == 1 for _ in range(50))


def test_partition():
    # robot 3 is in no group: it forms a group of its own
    air = Air(4, 1, faults=faults("partition at=1 duration=1 groups=0,1/2"))
    got = run(air, 40)
    group = {0: 0, 1: 0, 2: 1, 3: 2}
    for s in range(4):
        for r in range(4):
            if s == r:
                continue
            sent = [k for k, _ in got[(s, r)]]
            if group[s] == group[r]:
                assert sent == list(range(40))
            else:
                assert sent == [k for k in range(40) if not 10 <= k < 20]
    # 10 ticks x the 10 crossing links (of 12)
    assert air.faults[0].fault.stats == {"frames_dropped": 100}


@pytest.mark.parametrize("direction, cut", [
    ("tx", lambda s, r: s == 1),
    ("rx", lambda s, r: r == 1),
    ("both", lambda s, r: 1 in (s, r)),
])
def test_radio_off(direction, cut):
    air = Air(4, 1, faults=faults("radio_off direction=%s robots=1" % direction))
    got = run(air, 20)
    for s in range(4):
        for r in range(4):
            if s != r:
                assert len(got.get((s, r), [])) == (0 if cut(s, r) else 20), (s, r)


def test_radio_off_everyone():
    air = Air(4, 1, faults=faults("radio_off at=0 duration=0.5"))
    got = run(air, 20)
    assert all([k for k, _ in arr] == list(range(5, 20)) for arr in got.values())


def test_range():
    air = Air(4, 1, faults=faults("range range=1.5 at=0 duration=1"))
    got = run(air, 20)
    for (s, r), arr in got.items():
        sent = [k for k, _ in arr]
        assert sent == (list(range(20)) if abs(s - r) == 1 else list(range(10, 20)))
    assert air.faults[0].fault.stats == {"frames_dropped": 10 * 6}


def test_range_never_widens_the_scenario_range():
    air = Air(4, 1, range_m=1.5, faults=faults("range range=10"))
    got = run(air, 10)
    assert set(got) == {(0, 1), (1, 0), (1, 2), (2, 1), (2, 3), (3, 2)}
    assert air.out_of_range == 10 * 6 and air.dropped == 0


def test_range_robots():
    # robot 3 has a short range; 0..2 still hear each other at 2 m
    got = run(Air(4, 1, faults=faults("range range=1.5 robots=3")), 10)
    assert (0, 2) in got and (2, 0) in got
    assert (1, 3) not in got and (3, 1) not in got and (2, 3) in got


def test_realtime_base_ticks_zero():
    # realtime: frames are transmitted as they arrive and due(tick) is popped right after
    air = Air(2, 1, base_ticks=0, delay_s=0.0, faults=faults("delay delay=0.15 robots=1", n=2))
    air2 = Air(2, 1, base_ticks=0)
    air.transmit(7, 0, b"a", LINE, [0, 1])
    air2.transmit(7, 0, b"a", LINE, [0, 1])
    assert air2.due(7) == {1: [b"a"]}
    assert air.due(7) == {} and air.due(8) == {} and air.due(9) == {1: [b"a"]}


def _itineraries(count, seed):
    rng = np.random.default_rng(seed)
    for k in range(count):
        it = Itinerary()
        it.robot = k % 2
        it.seq = int(rng.integers(0, 65536))
        it.priority = int(rng.integers(0, 256))
        it.path_type = int(rng.integers(0, 2))
        it.direction = int(rng.integers(0, 2))
        # coordinates from a few mm to the largest allowed: every int width
        scale = 10 ** int(rng.integers(0, 10))
        it.x, it.y, it.tx, it.ty = (int(v) for v in np.clip(
            rng.integers(-scale, scale + 1, 4), -(2**30 - 1), 2**30 - 1))
        it.jc = int(rng.integers(0, 256))
        it.jl = int(rng.integers(0, 256))
        it.state = int(rng.integers(0, 9))
        if rng.random() < 0.5:          # echoing a peer's claim
            it.echo = 1
            it.echo_robot = int(rng.integers(0, 256))
            it.echo_seq = int(rng.integers(0, 65536))
        yield it


def test_10000_corrupted_frames_none_accepted():
    """10,000 real itinerary frames through a corrupt p=1 air into the
    firmware's decoder (and the firmware itself): 0 accepted, all counted."""
    from gateway.runner import RobotRunner
    from sim.running.configs import robot_configs
    from sim.scenario import load

    count = 10_000
    air = Air(2, 21, faults=faults("corrupt p=1", n=2))
    buf = bytearray(MAX_FRAME)
    sent = []
    for k, it in enumerate(_itineraries(count, 5)):
        n = encode_into(it, buf)
        assert n > 0
        sent.append(bytes(buf[:n]))
        air.transmit(k, it.robot, sent[-1], LINE[:2], [0, 1])
    # into the decoder, as a receiver would read them
    accepted = 0
    delivered = {0: [], 1: []}
    for k in range(count + 2):
        for j, frames in air.due(k).items():
            for f in frames:
                assert f != sent[k - 1]
                out = Itinerary()
                accepted += decode_into(bytearray(f), len(f), out)
                delivered[j].append(f)
    assert accepted == 0
    assert sum(air.corrupted_to) == count and air.corrupted_to == [5000, 5000]
    assert air.faults[0].fault.stats == {"frames_corrupted": count}
    # into a real firmware: every corrupted copy is counted in frames_rejected
    # (the checker compares the two); it drains 32 frames a tick at most
    cfg = robot_configs(load(robots=2), "itinerary")[1]
    runner = RobotRunner(cfg)
    frames = delivered[1]
    for t in range(0, len(frames), 32):
        runner.step(t, t * cfg["tick_ms"], b"", frames[t:t + 32])
    c = runner.fw.counters
    assert c.frames_rx == 0
    assert c.frames_rejected == air.corrupted_to[1]


def test_copies_for_robots_that_cannot_receive_are_not_delivered_or_counted():
    # robot 2 is offline (paused, cut off) when its copies fall due
    air = Air(4, 1, faults=faults("corrupt p=1"))
    for s in range(4):
        air.transmit(0, s, frame(s, 0), LINE, [0, 1, 2, 3])
    got = air.due(1, receivers={0, 1, 3})
    assert sorted(got) == [0, 1, 3] and air.delivered == 9
    assert air.corrupted_to == [3, 3, 0, 3]
