"""The RVO and ORCA baselines inside the robots: same HAL, route, speeds and
spray stops as the itinerary firmware; only conflict handling differs. Like
the paper's modified RVO/ORCA they never swerve into the crop."""
import math

import numpy as np
import pytest

from gateway.baselines import time_to_collision
from runs import assert_clean, ridgelink, summary
from sim.running.launcher import run
from sim.scenario import load

BASELINES = ("rvo", "orca")


@pytest.mark.parametrize("method", BASELINES)
def test_on_the_paper_scenario(method, tmp_path):
    s = run(load("paper"), method, str(tmp_path), transport="inproc")
    assert_clean(s)                       # crop_damage == 0: no row corridor crossed
    assert s["method"] == method
    assert s["avoidance"]["vo_adjust"] > 0


@pytest.mark.parametrize("method", BASELINES)
def test_on_the_forced_head_on(method, tmp_path):
    s = run(load("headon"), method, str(tmp_path), transport="inproc")
    assert_clean(s)
    # the lower priority waited outside the row instead of swerving
    assert s["avoidance"]["1_wait"] >= 1


@pytest.mark.parametrize("method,targets,seed", [
    ("orca", 25, 2), ("orca", 25, 3), ("orca", 25, 4),
    # sampled RVO stalled in a headland cluster in these before it escaped
    ("rvo", 15, 1), ("rvo", 15, 8), ("rvo", 35, 10), ("rvo", 45, 2)])
def test_other_seeds(method, targets, seed, tmp_path):
    assert_clean(run(load("paper", targets=targets, seed=seed), method, str(tmp_path),
                     transport="inproc"))


def test_rvo_is_deterministic(tmp_path):
    a = run(load("paper", targets=15, seed=2), "rvo", str(tmp_path / "a"), transport="inproc")
    b = run(load("paper", targets=15, seed=2), "rvo", str(tmp_path / "b"), transport="inproc")
    assert (tmp_path / "a" / "trajectory.csv").read_bytes() == \
        (tmp_path / "b" / "trajectory.csv").read_bytes()
    assert a["makespan_s"] == b["makespan_s"]


def test_time_to_collision():
    r = 1.0
    # head-on at 2 m/s closing speed, 5 m apart: contact after (5 - 1) / 2 s
    assert time_to_collision(np.array([5.0, 0.0]), np.array([2.0, 0.0]), r) == \
        pytest.approx(2.0)
    # moving apart, or passing 1.5 m to the side: never
    assert math.isinf(time_to_collision(np.array([5.0, 0.0]), np.array([-2.0, 0.0]), r))
    assert math.isinf(time_to_collision(np.array([5.0, 1.5]), np.array([2.0, 0.0]), r))
    # a graze at 0.6 m offset: the chord starts at 5 - sqrt(1 - 0.36) = 4.2 m
    assert time_to_collision(np.array([5.0, 0.6]), np.array([1.0, 0.0]), r) == \
        pytest.approx(4.2)
    # already overlapping: closing in is a collision now, moving apart is the way out
    assert time_to_collision(np.array([0.5, 0.0]), np.array([1.0, 0.0]), r) == 0.0
    assert math.isinf(time_to_collision(np.array([0.5, 0.0]), np.array([-1.0, 0.0]), r))
    # broadcasts over candidates x neighbours
    p = np.array([[[5.0, 0.0], [0.0, 3.0]]])                # 1 x 2 neighbours
    v = np.array([[[1.0, 0.0], [1.0, 0.0]], [[0.0, 1.0], [0.0, 1.0]]])   # 2 candidates
    t = time_to_collision(p, v, r)
    assert t.shape == (2, 2)
    assert t[0, 0] == pytest.approx(4.0) and math.isinf(t[0, 1])
    assert math.isinf(t[1, 0]) and t[1, 1] == pytest.approx(2.0)


@pytest.mark.slow
@pytest.mark.parametrize("method", BASELINES)
def test_in_robot_processes_over_zenoh(method, tmp_path):
    # the same run over Zenoh (robot processes) and in-process: identical
    outs = {}
    for transport in ("zenoh", "inproc"):
        out = tmp_path / transport
        r = ridgelink("run", "paper", "--method", method, "--targets", "15", "--out", out,
                      "--transport", transport, "--quiet")
        assert r.returncode == 0, r.stderr
        outs[transport] = out
    s = summary(outs["zenoh"])
    assert s["transport"] == "zenoh" and s["method"] == method
    assert_clean(s)
    for name in ("trajectory.csv", "events.jsonl"):
        assert (outs["zenoh"] / name).read_bytes() == (outs["inproc"] / name).read_bytes()
