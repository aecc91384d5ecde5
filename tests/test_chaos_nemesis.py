"""The chaos nemesis: `high` stays inside the safety envelope the firmware
is designed for (README, Coordination), `extreme` goes beyond it."""
import numpy as np
import pytest

from sim.scenario import load
from sim.studies.chaos import CUTS, INTENSITIES, available_kinds, draw_schedule

GONE_S = 30.0      # firmware Config.gone_ms


def schedules(intensity, n=400):
    kinds, _ = available_kinds()
    for r in range(n):
        rng = np.random.default_rng([7, r])
        yield draw_schedule(rng, kinds, intensity, 4, 600.0, 1800.0)


def words(spec):
    kind, *rest = spec.split()
    return kind, dict(w.split("=", 1) for w in rest)


def test_intensities():
    assert INTENSITIES == ("low", "medium", "high", "extreme")


@pytest.mark.parametrize("intensity", ["low", "medium", "high"])
def test_inside_the_envelope(intensity):
    seen = set()
    for specs in schedules(intensity):
        cuts = []
        kinds = set()
        for spec in specs:
            kind, kw = words(spec)
            kinds.add(kind)
            seen.add(kind)
            if kind in CUTS:
                at, dur = float(kw["at"]), float(kw["duration"])
                assert dur < GONE_S, spec
                cuts.append((at, at + dur))
            if kind == "gnss_wrong":
                dx, dy = map(float, kw["offset"].split(","))
                assert np.hypot(dx, dy) <= 0.0505, spec       # (3 decimals)
        cuts.sort()
        for (a0, e0), (a1, e1) in zip(cuts, cuts[1:]):
            assert a1 >= e0 + 5.0 - 1e-9, specs        # cut-offs never overlap
        assert not {"kill", "restart"} <= kinds, specs
    # (every kind still occurs)
    if intensity == "high":
        assert {"partition", "kill", "restart", "delay", "range"} <= seen


def test_extreme_goes_beyond():
    long_cut = overlap = kill_restart = False
    for specs in schedules("extreme"):
        cuts = []
        kinds = set()
        for spec in specs:
            kind, kw = words(spec)
            kinds.add(kind)
            if kind in CUTS:
                at, dur = float(kw["at"]), float(kw["duration"])
                long_cut |= dur > GONE_S
                cuts.append((at, at + dur))
        cuts.sort()
        overlap |= any(a1 < e0 for (a0, e0), (a1, e1) in zip(cuts, cuts[1:]))
        kill_restart |= {"kill", "restart"} <= kinds
    assert long_cut and overlap and kill_restart


def test_every_drawn_schedule_is_a_valid_one():
    for intensity in INTENSITIES:
        for specs in schedules(intensity, 50):
            sc = load("paper")
            sc.add_faults(list(specs))
            assert len(sc.faults) == len(specs)
