"""`ridgelink sweep --robots 1,2,4`: the scaling study (sim/studies/scaling.py)
on a small case — every fleet size run with its bound, the table, the
report and the plot — and its argument errors."""
import json

from runs import ridgelink
from sim.scenario import load


def test_a_small_scaling_study(tmp_path):
    out = tmp_path / "sc"
    r = ridgelink("sweep", "--robots", "1,2,4", "--targets", "10", "--seeds", "1",
                  "--assignment", "balanced", "--out", out, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    d = json.loads((out / "scaling.json").read_text())
    table = {row["robots"]: row for row in d["by_robots"]}
    assert sorted(table) == [1, 2, 4] and d["meta"]["assignment"] == "balanced"
    for n, row in table.items():
        assert row["complete"] == row["runs"] == 1 and row["collisions"] == 0, row
        assert row["crop_damage"] == 0 and row["ticks_per_s"] > 0
        # the fleet cannot beat its bound
        assert row["makespan_s"] >= row["interference_free_s"] - 1e-6, row
    assert table[1]["speedup"] == 1.0 and table[1]["efficiency"] == 1.0
    assert table[4]["speedup"] > table[2]["speedup"] > 1.0
    md = (out / "scaling.md").read_text()
    assert "| 4 |" in md and "speed-up" in md
    assert (out / "scaling.png").stat().st_size > 10000
    assert len((out / "runs.csv").read_text().strip().splitlines()) == 1 + 3


def test_scaling_arguments_are_one_line(tmp_path):
    for args, words in ((["--robots", "1,2", "--methods", "itinerary,rvo"], "one method"),
                        (["--robots", "1,2", "--targets", "5,6"], "one target count"),
                        (["--robots", "1,x"], "--robots"),
                        (["--robots", "0,2"], ">= 1")):
        r = ridgelink("sweep", *args, "--out", tmp_path / "x")
        assert r.returncode == 2 and words in r.stderr, (args, r.stderr)
        assert r.stderr.count("\n") == 1


def test_the_large_field():
    sc = load("large")
    assert (sc.field.rows, round(sc.field.length), sc.targets.count, sc.robots.count) == (
        60, 100, 300, 16)
    ys = [g[1] for g in sc.robots.garage]
    assert max(ys) == 8.0 and min(ys) == -7.0          # a column centred on the field
