"""What a run leaves to look at (issue 12): run.mcap read back with the MCAP
reader library, the GIF, timeline.png and field.png, the decisions' events
(peer, duration), the state names, and `ridgelink replay` as a user runs it."""
import csv
import json

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from PIL import Image

from runs import ridgelink
from sim.running.launcher import run
from sim.running.outputs import STATES
from sim.scenario import load

# three robots and two radio faults: decisions and faults happen in a run
# of a few seconds wall time
FAULTS = ["loss at=20 duration=15 p=0.5", "partition at=50 duration=10 groups=0,1/2"]


def _scenario():
    sc = load(None, robots=3, targets=8, seed=4)
    sc.add_faults(list(FAULTS))
    return sc


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec")
    s = run(_scenario(), "itinerary", str(d / "a"), transport="inproc", record=True)
    return d, s


def _messages(path, topics=None):
    """(topic, schema, message, decoded) in time order: protobuf decoded by
    the reader's decoder, json by json."""
    out = []
    with open(path, "rb") as f:
        r = make_reader(f)
        pb = DecoderFactory()
        for sch, ch, m in r.iter_messages(topics=topics, log_time_order=True):
            if ch.message_encoding == "json":
                dec = json.loads(m.data)
            else:
                dec = pb.decoder_for(ch.message_encoding, sch)(m.data)
            out.append((ch.topic, sch, m, dec))
    return out


def _trajectory(d):
    with open(d / "trajectory.csv") as f:
        return [dict((k, int(v)) for k, v in row.items()) for row in csv.DictReader(f)]


def _events(d):
    return [json.loads(line) for line in (d / "events.jsonl").read_text().splitlines()]


def test_mcap_channels_schemas_and_counts(recorded):
    d, s = recorded
    a = d / "a"
    with open(a / "run.mcap", "rb") as f:
        summ = make_reader(f).get_summary()
    chans = {c.topic: c for c in summ.channels.values()}
    schema = {t: summ.schemas[c.schema_id].name for t, c in chans.items()}
    counts = {t: summ.statistics.channel_message_counts[c.id] for t, c in chans.items()}
    ids = [p["id"] for p in s["per_robot"]]
    # Foxglove's well-known schemas where Foxglove has one
    assert schema["/field"] == schema["/robots"] == "foxglove.SceneUpdate"
    assert schema["/decisions"] == schema["/faults"] == "foxglove.Log"
    for i in ids:
        assert schema["/robot/%d/pose" % i] == "foxglove.PoseInFrame"
        assert schema["/robot/%d/itinerary" % i] == "ridgelink.Itinerary"
        assert schema["/robot/%d/state" % i] == "ridgelink.State"
    traj = _trajectory(a)
    ticks = len(traj) // len(ids)
    assert ticks == round(s["sim_time_s"] * 10)
    # one pose and one state per robot per tick, one robot scene per tick
    for i in ids:
        assert counts["/robot/%d/pose" % i] == counts["/robot/%d/state" % i] == ticks
    assert counts["/robots"] == ticks
    # every frame a robot sent (its own count), one log per decision and fault
    for p in s["per_robot"]:
        assert counts["/robot/%d/itinerary" % p["id"]] == p["frames_tx"] > 0
    ev = _events(a)
    decisions = [e for e in ev if e["type"] == "avoid"]
    faults = [e for e in ev if e["type"] not in ("avoid", "spray", "home")]
    assert len(decisions) == sum(sum(p["decisions"].values()) for p in s["per_robot"]) > 0
    assert counts["/decisions"] == len(decisions)
    assert counts["/faults"] == len(faults) >= 4      # 2 starts, 2 ends
    assert counts["/summary"] == 1
    # the field once, and again each time a target was sprayed
    assert counts["/field"] == 1 + len({e["t_ms"] for e in ev if e["type"] == "spray"})


def test_mcap_pose_is_the_trajectory_and_time_is_sim_time(recorded):
    d, s = recorded
    a = d / "a"
    traj = _trajectory(a)
    by = {(r["t_ms"], r["robot"]): r for r in traj}
    n = 0
    for topic, _, m, dec in _messages(a / "run.mcap", ["/robot/0/pose", "/robot/1/pose"]):
        i = int(topic.split("/")[2])
        t_ms = m.log_time // 1_000_000
        assert dec.timestamp.seconds * 1000 + dec.timestamp.nanos // 1_000_000 == t_ms
        r = by[(t_ms, i)]
        assert round(dec.pose.position.x * 1000) == r["x_mm"]
        assert round(dec.pose.position.y * 1000) == r["y_mm"]
        yaw = 2 * np.arctan2(dec.pose.orientation.z, dec.pose.orientation.w)
        assert abs((np.degrees(yaw) * 1000 - r["heading_mdeg"] + 180000) % 360000 - 180000) < 2
        n += 1
    assert n == 2 * len(traj) // 3
    # the decoded frames are what the robot broadcast; the summary is summary.json
    frames = _messages(a / "run.mcap", ["/robot/1/itinerary"])
    first = frames[0][3]
    assert first["robot"] == 1 and bytes.fromhex(first["bytes"])[0] == 0x9f
    (summ,) = _messages(a / "run.mcap", ["/summary"])
    assert summ[3] == {k: v for k, v in s.items() if k != "wall_s"}
    logs = _messages(a / "run.mcap", ["/faults"])
    assert any(dec.message.startswith("fault partition start") for _, _, _, dec in logs)


def test_foxglove_layout_names_recorded_topics(recorded):
    d, s = recorded
    lay = json.loads((d / "a" / "foxglove-layout.json").read_text())
    with open(d / "a" / "run.mcap", "rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    named = set()

    def walk(node):
        if isinstance(node, dict):
            for k, v in node.items():
                if k == "topics":
                    named.update(v)
                elif k in ("value", "topicToRender") and isinstance(v, str):
                    named.add(v.split(".")[0])
                else:
                    walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)
    walk(lay)
    panels = json.dumps(lay)
    for kind in ("ThreeDee", "StateTransitions", "Plot", "Log"):
        assert '"panelType":"%s"' % kind in panels.replace(" ", "")
    assert named and named <= topics
    assert {"/field", "/robots", "/decisions", "/faults"} <= named


def test_mcap_is_byte_identical_across_repeats(recorded, tmp_path):
    d, _ = recorded
    run(_scenario(), "itinerary", str(tmp_path / "b"), transport="inproc", record=True)
    assert (tmp_path / "b" / "run.mcap").read_bytes() == (d / "a" / "run.mcap").read_bytes()


def test_decisions_name_their_peer_and_duration(recorded):
    d, s = recorded
    ev = _events(d / "a")
    assert [e["t_ms"] for e in ev] == sorted(e["t_ms"] for e in ev)
    decisions = [e for e in ev if e["type"] == "avoid"]
    ids = {p["id"] for p in s["per_robot"]}
    for e in decisions:
        assert e["duration_s"] >= 0 and e["peer"] in ids | {None} and e["peer"] != e["robot"]
        assert e["x"] == round(e["x"], 3)
    # a decision after the start is about one robot (at the start a robot
    # waits for all to hear its claim) and lasts while the robot waits (the
    # trajectory shows it waiting for that long)
    stops = [e for e in decisions if e["t_ms"] > 0 and e["decision"] != "vo_adjust"]
    assert stops and all(e["peer"] is not None for e in stops)
    traj = _trajectory(d / "a")
    for e in stops[:5]:
        waiting = [r for r in traj if r["robot"] == e["robot"]
                   and e["t_ms"] < r["t_ms"] <= e["t_ms"] + e["duration_s"] * 1000]
        assert all(STATES[r["state"]] in ("waiting", "detour") for r in waiting)
    assert s["states"] == {str(k): name for k, name in enumerate(STATES)}


def test_state_names_are_the_firmware_states():
    from firmware import itinerary
    assert [getattr(itinerary, n.upper()) for n in STATES] == list(range(len(STATES)))


def test_replay_command_gif_and_pictures(recorded, tmp_path):
    d, _ = recorded
    a = d / "a"
    r = ridgelink("replay", a, "--out", tmp_path / "page.html", "--gif", tmp_path / "run.gif",
                  "--fps", "4", "--gif-seconds", "2.5")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "page.html").is_file()
    im = Image.open(tmp_path / "run.gif")
    assert im.n_frames == 10                       # 4 frames/s for 2.5 s
    from sim.replay.data import RunData
    from sim.replay.timeline import draw
    draw(RunData(a), tmp_path / "timeline.png")
    tl = np.asarray(Image.open(tmp_path / "timeline.png").convert("RGB"))
    assert tl.shape[1] == 1400 and tl.shape[0] > 200
    # the waiting orange of the state lanes is in the picture
    assert (np.abs(tl.astype(int) - (253, 141, 60)).sum(axis=2) < 10).sum() > 20


def test_replay_errors_are_one_line(tmp_path):
    r = ridgelink("replay", tmp_path / "nothing")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "trajectory.csv" in r.stderr


def test_cli_run_writes_the_views_and_no_record_skips_the_mcap(tmp_path):
    r = ridgelink("run", "paper", "--robots", "2", "--targets", "3", "--transport", "inproc",
                  "--out", tmp_path / "r", "--no-record")
    assert r.returncode == 0, r.stderr
    assert "replay: " in r.stdout
    names = {p.name for p in (tmp_path / "r").iterdir()}
    assert {"replay.html", "timeline.png", "field.png"} <= names and "run.mcap" not in names
