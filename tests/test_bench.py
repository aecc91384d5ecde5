"""`ridgelink bench --quick`: a bounded amount of work (its settings, well
under the full bench's), prints its table and writes bench.json with every
section. No assertion on the timings themselves, nor on the bench's wall
time (machines are noisy; `wall_s` is reported), only that they are there
and make sense."""
import json
import math

import pytest

from mpy import unix_binary
from runs import ridgelink
from sim.studies.bench import MODES

pytestmark = pytest.mark.slow


def _positive(v, what):
    assert isinstance(v, (int, float)) and math.isfinite(v) and v > 0, (what, v)


def _ratio(v, what):
    # a ratio is None only when its baseline is zero (e.g. no missed deadline at all)
    assert v is None or (math.isfinite(v) and v > 0), (what, v)


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    r = ridgelink("bench", "--quick", "--out", out, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    with open(out / "bench.json") as f:
        return r, json.load(f)


def test_quick_bench_is_a_bounded_part_of_the_full_one(quick):
    # (quick takes about 25 s on an idle 2-core machine, the full one about
    # 140 s: what keeps it quick is the work it does, checked here)
    r, res = quick
    assert res["mode"] == "quick" and res["complete"] is True
    q, full = res["settings"], MODES["full"]
    assert q == {k: list(v) if isinstance(v, tuple) else v for k, v in MODES["quick"].items()}
    for k in ("tick_ticks", "lockstep_ticks", "realtime_s"):
        assert 0 < q[k] <= full[k] / 3, k
    assert max(q["lockstep_robots"]) <= max(full["lockstep_robots"]) // 2
    assert max(q["realtime_robots"]) <= max(full["realtime_robots"]) // 4
    assert q["fuel_parts"] is False
    _positive(res["wall_s"], "wall_s")
    for k in ("cpus", "python", "platform"):
        assert res["machine"][k]
    assert res["date"][:2] == "20"
    # the table names every section
    for words in ("firmware tick", "fuel", "board image", "lockstep", "realtime", "bench.json"):
        assert words in r.stdout, r.stdout


def test_firmware_tick_section(quick):
    ft = quick[1]["firmware_tick"]
    assert [c["peers"] for c in ft["cases"]] == [3, 15]
    have_mp = unix_binary() is not None
    for c in ft["cases"]:
        assert c["moving_ticks"] > 0                  # the robot drove its route
        for name in ("cpython",) + (("micropython",) if have_mp else ()):
            d = c[name]
            assert "error" not in d, d
            for k in ("mean_us", "p50_us", "p99_us"):
                _positive(d[k], (name, k))
            assert d["p50_us"] <= d["p99_us"] <= d["max_us"]
            assert d["peers"] == c["peers"] and d["frames_rx"] > 0
            # same inputs, same firmware: the same commands as in the recorded run
            assert d["mismatches"] == 0, (name, c["peers"], d)
        if not have_mp:
            assert "not installed" in c["micropython"]["error"]
        # fuel: WebAssembly instructions per tick on the 32-bit WASI build
        f = c["fuel"]
        assert "error" not in f, f
        assert f["peers"] == c["peers"] and f["mismatches"] == 0, f
        _positive(f["per_tick"], "fuel")
        _positive(f["hal_per_tick"], "hal fuel")
        assert "parts_per_tick" not in f                 # (the full bench's)
        assert f["heap_start_bytes"] > 1000 and f["heap_growth_bytes"] >= 0, f
    f3, f15 = (c["fuel"]["per_tick"] for c in ft["cases"])
    assert f15 > f3                                  # every peer's frame is work
    # DESIGN.md's keys
    assert quick[1]["fuel_per_tick"] == {"3": f3, "15": f15}
    assert set(quick[1]["firmware_heap_bytes"]) == {"3", "15"}
    im = quick[1]["image"]
    assert im["modules"] > 10 and im["bytecode"] > 10000, im
    for arch in ("xtensawin", "armv6m", "armv7m"):
        assert im["native_" + arch] > im["bytecode"], (arch, im)
    fb = ft["frame_bytes"]
    assert 10 <= fb["min"] <= fb["mean"] <= fb["max"] <= 48
    r = ft["ratios"]
    for peers in ("3", "15"):
        _ratio(r["micropython_over_cpython"][peers], peers)
    _positive(r["15_over_3_peers"]["cpython"], "15/3")
    if have_mp:
        _positive(r["micropython_over_cpython"]["15"], "mpy/cpy")


def test_lockstep_section(quick):
    ls = quick[1]["lockstep"]
    got = {(c["robots"], c["transport"]) for c in ls["cases"]}
    assert got == {(4, "inproc"), (4, "zenoh"), (8, "inproc"), (8, "zenoh")}
    for c in ls["cases"]:
        assert c["ticks"] == ls["ticks"] and not c["unresponsive"], c
        _positive(c["ticks_per_s"], c)
    for v in ls["ratios"]["zenoh_over_inproc"].values():
        _positive(v, "zenoh/inproc")
    for v in ls["ratios"]["8_over_4_robots"].values():
        _positive(v, "8/4")


def test_realtime_section(quick):
    rt = quick[1]["realtime"]
    assert [c["robots"] for c in rt["cases"]] == [4, 8]
    for c in rt["cases"]:
        assert not c["unresponsive"], c
        assert c["ticks"] == int(round(rt["seconds"] * rt["hz"]))
        assert c["deadline_checks"] == c["robots"] * (c["ticks"] - 1)
        assert 0 <= c["deadline_misses"] <= c["deadline_checks"]
        assert 0 <= c["late_ticks"] <= c["ticks"]
        # one latency per frame and receiver: at most one frame per robot
        # and tick reaches each of the others
        lat = c["latency_ms"]
        assert 0 < lat["n"] <= c["robots"] * (c["robots"] - 1) * c["ticks"], lat
        for d in (lat, c["uplink_ms"], c["arrival_ms"]):
            _positive(d["p50"], d)
            assert d["p50"] <= d["p99"] <= d["max"]
        # the latency floor: a frame sent during tick k reaches its receivers
        # within milliseconds and their firmware at tick k+1 (not 2-3 ticks later)
        assert c["arrival_ms"]["p50"] < 50.0, c["arrival_ms"]
        assert lat["p50"] < 100.0, lat
    for key in ("latency_p50", "latency_p99", "uplink_p50", "uplink_p99"):
        _positive(rt["ratios"]["8_over_4_robots"][key], key)
    _ratio(rt["ratios"]["8_over_4_robots"]["miss_rate"], "miss_rate")


def test_unwritable_out_is_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    r = ridgelink("bench", "--quick", "--out", blocker / "bench", timeout=60)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "bench --out" in lines[0], r.stderr


def test_fuel_in_parts(tmp_path):
    # The full bench splits the tick's fuel into its GNSS part, its radio
    # part and the rest, each replayed apart: here on a short recording.
    from sim.studies import bench, fuel
    bench.record(4, 70, str(tmp_path / "rec"))
    f = fuel.fuel(tmp_path / "rec", window=(30, 30), parts=True)
    assert f["mismatches"] == 0 and f["peers"] == 3, f
    parts = f["parts_per_tick"]
    for k in ("gnss", "radio", "rest"):
        _positive(parts[k], k)
    # the parts add up to the tick (each a difference of replays, rounded down)
    assert f["per_tick"] - 2 <= parts["gnss"] + parts["radio"] + parts["rest"] <= f["per_tick"] + 2
    # three peers' frames cost more than nothing, and the fix is read every tick
    assert parts["radio"] > 100000 and parts["gnss"] > 100000, parts
