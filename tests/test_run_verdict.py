"""What a user running fault tests needs from every run: exit statuses, the
verdict, the resolved scenario, output folders, scenario errors; and
`ridgelink chaos` end to end with a failing run replayed from its command."""
import csv
import os
import shlex

import pytest

from runs import ridgelink, summary
from sim.scenario import ScenarioError, load


def test_exit_status_follows_the_verdict(tmp_path):
    ok = ridgelink("run", "paper", "--targets", "4", "--transport", "inproc", "--out",
                   tmp_path / "ok", "--quiet")
    assert ok.returncode == 0, ok.stderr
    assert ok.stdout.strip() == "verdict: safe and live"
    # no avoidance on the forced head-on: it collides, the run ran: 1
    bad = ridgelink("run", "headon", "--method", "none", "--transport", "inproc",
                    "--out", tmp_path / "bad")
    assert bad.returncode == 1
    assert "verdict: UNSAFE" in bad.stdout and "collision" in bad.stdout
    v = summary(tmp_path / "bad")["verdict"]
    assert not v["safe"] and v["violations"][0]["type"] == "collision"
    # bad input: 2
    assert ridgelink("run", "paper", "--fault", "loss p=3", "--out", tmp_path / "x").returncode == 2


def test_max_time_ends_unfinished_runs(tmp_path):
    r = ridgelink("run", "paper", "--transport", "inproc", "--max-time", "20", "--quiet",
                  "--out", tmp_path)
    assert r.returncode == 1 and "timed_out" in r.stdout
    s = summary(tmp_path)
    assert s["sim_time_s"] == pytest.approx(20.0) and not s["complete"]
    for v in ("0", "inf", "nan"):
        bad = ridgelink("run", "paper", "--max-time", v, "--out", tmp_path)
        assert bad.returncode == 2 and "--max-time" in bad.stderr and bad.stderr.count("\n") == 1


def test_resolved_scenario_repeats_the_run(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    r = ridgelink("run", "paper", "--robots", "5", "--targets", "10", "--seed", "7",
                  "--radio-loss", "0.1", "--fault", "gnss_noise at=5 duration=20 sigma=0.02",
                  "--transport", "inproc", "--quiet", "--out", a)
    assert r.returncode == 0, r.stdout + r.stderr
    text = (a / "scenario.toml").read_text()
    assert "loss = 0.1" in text and "[[faults]]" in text and "garage = [[" in text
    r = ridgelink("run", a / "scenario.toml", "--transport", "inproc", "--quiet", "--out", b)
    assert r.returncode == 0, r.stderr
    assert (a / "trajectory.csv").read_bytes() == (b / "trajectory.csv").read_bytes()


def test_output_folder_errors_and_reuse(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    r = ridgelink("run", "paper", "--transport", "inproc", "--out", f)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "is a file" in r.stderr
    d = tmp_path / "run"
    d.mkdir()
    (d / "robot-9.log").write_text("stale")
    (d / "notes.txt").write_text("mine")
    assert ridgelink("run", "paper", "--targets", "2", "--transport", "inproc", "--quiet",
                     "--out", d).returncode == 0
    assert not (d / "robot-9.log").exists() and (d / "notes.txt").read_text() == "mine"


def test_process_faults_need_zenoh(tmp_path):
    r = ridgelink("run", "paper", "--transport", "inproc", "--fault", "restart at=1 duration=2",
                  "--out", tmp_path)
    assert r.returncode == 2 and "needs robot processes" in r.stderr


def test_mistyped_builtin_lists_the_builtins(tmp_path):
    r = ridgelink("run", "papr", "--out", tmp_path)
    assert r.returncode == 2 and "built-ins: paper, rotated, headon, large" in r.stderr


def test_ambiguous_target_and_overlapping_garages_are_errors(tmp_path):
    p = tmp_path / "s.toml"
    # halfway between working paths 9 and 10: on a crop row
    p.write_text("[targets]\npoints = [[5.0, -0.5]]\nowners = [0]\n")
    with pytest.raises(ScenarioError, match="ambiguous"):
        load(str(p))
    p.write_text("[robots]\ncount = 2\ngarage = [[-2.5, 0.0], [-2.5, 0.4]]\n")
    with pytest.raises(ScenarioError, match="would touch"):
        load(str(p))
    # beside the path is fine: plants stand on the ridges
    p.write_text("[targets]\npoints = [[5.0, -0.6], [6.0, 0.35]]\nowners = [0, 0]\n")
    assert len(load(str(p)).targets.points) == 2


def test_chaos_end_to_end_and_replay(tmp_path):
    out = tmp_path / "chaos"
    r = ridgelink("chaos", "--runs", "8", "--seed", "3", "--targets", "6", "--intensity", "high",
                  "--faults", "loss,burst,delay,duplicate,corrupt,partition,gnss_noise,gnss_off",
                  "--jobs", "2", "--out", out, timeout=600)
    rows = list(csv.DictReader(open(out / "chaos.csv")))
    assert len(rows) == 8 and [int(x["run"]) for x in rows] == list(range(8))
    for x in rows:
        assert x["faults"] and x["baseline_makespan_s"]
        assert x["safe"] in ("true", "false") and x["live"] in ("true", "false")
    report = (out / "report.md").read_text()
    assert "## By fault kind" in report and ("| loss |" in report or "| burst |" in report)
    bad = [x for x in rows if x["safe"] != "true" or x["live"] != "true"]
    assert r.returncode == (1 if bad else 0), r.stdout + r.stderr

    # a run that must fail (no avoidance on the forced head-on): its printed
    # command replays it byte for byte
    out2 = tmp_path / "chaos2"
    r = ridgelink("chaos", "--runs", "2", "--scenario", "headon", "--method", "none",
                  "--faults", "loss,gnss_noise", "--jobs", "1", "--out", out2, timeout=600)
    assert r.returncode == 1
    rows = list(csv.DictReader(open(out2 / "chaos.csv")))
    failed = [x for x in rows if x["safe"] == "false"]
    assert failed and "repeat: ridgelink run headon" in r.stdout
    x = failed[0]
    # its replay page is written and the report links it
    assert x["replay"] and os.path.isfile(x["replay"]) and "replay page: " in r.stdout
    assert "(runs/run-%03d/replay.html)" % int(x["run"]) in (out2 / "report.md").read_text()
    argv = shlex.split(x["command"])
    assert argv[:2] == ["ridgelink", "run"]
    rr = ridgelink(*argv[1:])
    assert rr.returncode == 1
    replay_dir = argv[argv.index("--out") + 1]
    assert open(replay_dir + "/trajectory.csv", "rb").read() == \
        open(x["folder"] + "/trajectory.csv", "rb").read()
