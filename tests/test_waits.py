# `ridgelink waits`: where a run's robots lost time waiting, and what the
# robot each one waited for was doing, from the true positions. A run
# folder written by hand so that the answer is known.
import json

from runs import ridgelink
from sim.replay.waits import table, waits

SCENARIO = """
[field]
a1 = [0.0, -9.0]
b1 = [16.0, -9.0]
spacing = 1.0
rows = 19
headland = 2.0

[robots]
count = 2
radius = 0.3
garage = [[-2.5, 0.0], [-2.5, -1.0]]

[targets]
points = [[5.0, -8.5]]
owners = [0]
"""


def _run(tmp_path):
    # robot 0 stands at the A gate of row 5 from 2 s to 8 s (a claim wait)
    # while robot 1 drives up the A headland lane to its row; then both drive
    d = tmp_path / "run"
    d.mkdir()
    (d / "scenario.toml").write_text(SCENARIO)
    rows = ["t_ms,robot,x_mm,y_mm,heading_mdeg,state"]
    for k in range(1, 101):
        t = 100 * k
        waiting = 2000 <= t <= 8000
        x0 = 300 if waiting else 300 + (t - 8000 if t > 8000 else 0) // 2
        rows.append("%d,0,%d,%d,0,%d" % (t, x0, -5000, 4 if waiting else 2))
        rows.append("%d,1,%d,%d,90000,1" % (t, -500, -9000 + t // 2))
    (d / "trajectory.csv").write_text("\n".join(rows) + "\n")
    ev = [{"type": "avoid", "decision": "claim", "robot": 0, "peer": None, "t_ms": 0,
           "duration_s": 3.0, "x": -2.5, "y": 0.0},             # leaving the garage
          {"type": "avoid", "decision": "claim", "robot": 0, "peer": 1, "t_ms": 2000,
           "duration_s": 6.0, "x": 0.3, "y": -5.0},
          {"type": "avoid", "decision": "3", "robot": 1, "peer": 0, "t_ms": 9000,
           "duration_s": 0.5, "x": -0.5, "y": -4.5}]            # too short to count
    (d / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in ev))
    (d / "summary.json").write_text(json.dumps(
        {"scenario": "hand", "method": "itinerary", "seed": 1,
         "per_robot": [{"id": 0, "time_s": 10.0}, {"id": 1, "time_s": 9.0}]}))
    return d


def test_a_wait_and_what_its_robot_did(tmp_path):
    d = _run(tmp_path)
    ws = waits(d)
    assert [(w["robot"], w["last"], w["decision"], w["peer"], w["duration_s"], w["doing"],
             w["where"], w["state"]) for w in ws] == [
        (0, True, "claim", None, 3.0, None, None, None),
        (0, True, "claim", 1, 6.0, "drove", "headland", "to_row")]
    t = table(ws, 1)
    assert "| claim | drove, headland (to_row) | 6.0 (1) | 6.0 (1) |" in t
    assert "| claim | (no robot) | 3.0 (1) | 3.0 (1) |" in t
    # the other way round: robot 1 waits 0.5 s for robot 0, driving in its row by then
    ws = waits(d, min_s=0.5)
    assert [(w["robot"], w["last"], w["doing"], w["where"], w["state"]) for w in ws][2] == (
        1, False, "drove", "row", "in_row")


def test_the_command(tmp_path):
    d = _run(tmp_path)
    r = ridgelink("waits", "--list", d)
    assert r.returncode == 0, r.stderr
    assert "robot 0 (last) waited 6.0 s at 2.0 s (claim) for robot 1, which drove, headland" in r.stdout
    assert "| all | | 9.0 (2) | 9.0 (2) |" in r.stdout
    empty = tmp_path / "empty"
    empty.mkdir()
    r = ridgelink("waits", d, empty)
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(err) == 1 and "no trajectory.csv" in err[0], r.stderr
    r = ridgelink("waits", "--min", "-1", d)
    assert r.returncode == 2 and "--min must be >= 0" in r.stderr
