"""run.mcap: a run recorded for Foxglove, written with the Foxglove SDK.

Topics (sim time; log_time = the tick's time in ns from 0):

    /field                 foxglove.SceneUpdate   the field, garages, targets (again at each spray)
    /robots                foxglove.SceneUpdate   every robot's disc, heading and label, per tick
    /robot/<id>/pose       foxglove.PoseInFrame   true pose per tick (frame "field", metres)
    /robot/<id>/state      ridgelink.State (json) state code and name, spraying, per tick
    /robot/<id>/itinerary  ridgelink.Itinerary (json)  each frame the robot sent, decoded
    /decisions             foxglove.Log           one per avoidance decision
    /faults                foxglove.Log           faults, collisions, crop damage, watchdog, stalls
    /summary               ridgelink.Summary (json)  summary.json but its wall_s, at the end

Foxglove's 3D panel shows /field and /robots in the display frame "field";
its plot panel plots /robot/<id>/pose.pose.position.x or the state;
foxglove-layout.json (sim/replay/foxglove_layout.py), written beside the
file, arranges those panels. A
lockstep run's file is byte-identical across repeats: every time stamp is
sim time and the writer compresses on one thread.
"""
import json
import math
import pathlib

import foxglove
from foxglove import Channel, Context, Schema
from foxglove.channels import LogChannel, PoseInFrameChannel, SceneUpdateChannel
from foxglove.mcap import MCAPWriteOptions
from foxglove.messages import (Color, CubePrimitive, CylinderPrimitive, LinePrimitive,
                               LinePrimitiveLineType, Log, LogLevel, Point3, Pose, PoseInFrame,
                               Quaternion, SceneEntity, SceneUpdate, SpherePrimitive,
                               TextPrimitive, Timestamp, Vector3)

from firmware.itinerary import Itinerary, decode_into
from sim.replay import foxglove_layout
from sim.replay.colours import robot_rgb
from sim.replay.events import describe
from sim.running.outputs import STATES

FRAME = "field"
_NS = 1_000_000          # ns per ms

_ITINERARY_FIELDS = ("robot", "seq", "priority", "path_type", "direction", "x", "y", "tx", "ty",
                     "jc", "jl", "state", "tm", "held", "ldir", "sides", "lo", "hi", "into",
                     "dside", "echo", "echo_robot", "echo_seq", "yields")


def _schema(name, props):
    return Schema(name=name, encoding="jsonschema",
                  data=json.dumps({"type": "object", "title": name,
                                   "properties": props}).encode())


def _ts(t_ms):
    return Timestamp(sec=t_ms // 1000, nsec=(t_ms % 1000) * _NS)


def _quat(yaw):
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def _colour(rgb, a=1.0):
    return Color(r=rgb[0] / 255.0, g=rgb[1] / 255.0, b=rgb[2] / 255.0, a=a)


class Recorder:
    def __init__(self, path, scenario, geo, ids, garages, targets):
        self.ids = list(ids)
        self.geo = geo
        self.radius = float(scenario.robots.radius)
        self.garages = garages
        self.targets = targets
        self.ctx = Context()
        self.writer = foxglove.open_mcap(
            str(path), allow_overwrite=True, context=self.ctx,
            writer_options=MCAPWriteOptions(compression_threads=0))
        c = self.ctx
        self.field = SceneUpdateChannel("/field", context=c)
        self.robots = SceneUpdateChannel("/robots", context=c)
        self.poses = [PoseInFrameChannel("/robot/%d/pose" % i, context=c) for i in self.ids]
        state = _schema("ridgelink.State", {
            "state": {"type": "integer"}, "name": {"type": "string", "enum": list(STATES)},
            "spraying": {"type": "boolean"}})
        self.states = [Channel("/robot/%d/state" % i, schema=state, message_encoding="json",
                               context=c) for i in self.ids]
        itin = _schema("ridgelink.Itinerary", dict(
            {k: {"type": "integer"} for k in _ITINERARY_FIELDS},
            state_name={"type": "string"}, bytes={"type": "string"}))
        self.itineraries = {i: Channel("/robot/%d/itinerary" % i, schema=itin,
                                       message_encoding="json", context=c) for i in self.ids}
        self.decisions = LogChannel("/decisions", context=c)
        self.faults = LogChannel("/faults", context=c)
        self.summary = Channel("/summary", schema=_schema("ridgelink.Summary", {}),
                               message_encoding="json", context=c)
        self._it = Itinerary()
        self._sprayed = 0               # targets sprayed when /field was last sent
        self._scene(0, None)
        out = geo.outline()
        lo, hi = out.min(axis=0), out.max(axis=0)
        foxglove_layout.write(pathlib.Path(path).parent / "foxglove-layout.json", self.ids,
                              (lo + hi) / 2.0, 1.3 * float((hi - lo).max()))

    # -- the field -------------------------------------------------------------
    def _scene(self, t_ms, sprayed):
        g = self.geo
        grey, green = Color(r=0.55, g=0.55, b=0.55, a=1.0), Color(r=0.17, g=0.63, b=0.17, a=1.0)

        def line(points, colour, thickness):
            return LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=Pose(
                position=Vector3(x=0, y=0, z=0), orientation=_quat(0.0)),
                thickness=thickness, scale_invariant=False,
                points=[Point3(x=float(p[0]), y=float(p[1]), z=0.0) for p in points],
                color=colour)

        lines = [line(g.outline(), Color(r=0.3, g=0.3, b=0.3, a=1.0), 0.04)]
        lines += [line(g.row_ends(j), grey, 0.02) for j in range(1, g.rows + 1)]
        lines += [line(g.crop_row_ends(k), green, 0.05) for k in range(g.crop_rows)]
        garages = [CubePrimitive(pose=Pose(position=Vector3(x=float(x), y=float(y), z=0.01),
                                           orientation=_quat(0.0)),
                                 size=Vector3(x=2 * self.radius, y=2 * self.radius, z=0.02),
                                 color=Color(r=0.2, g=0.2, b=0.2, a=0.35))
                   for x, y in self.garages]
        spheres = []
        for m, (x, y) in enumerate(self.targets):
            done = sprayed is not None and bool(sprayed[m])
            spheres.append(SpherePrimitive(
                pose=Pose(position=Vector3(x=float(x), y=float(y), z=0.05), orientation=_quat(0.0)),
                size=Vector3(x=0.15, y=0.15, z=0.15),
                color=green if done else Color(r=0.84, g=0.15, b=0.16, a=1.0)))
        ents = [SceneEntity(timestamp=_ts(t_ms), frame_id=FRAME, id="field", lines=lines,
                            cubes=garages),
                SceneEntity(timestamp=_ts(t_ms), frame_id=FRAME, id="targets", spheres=spheres)]
        self.field.log(SceneUpdate(entities=ents), log_time=t_ms * _NS)

    # -- per tick ----------------------------------------------------------------
    def tick(self, t_ms, pos, heading, states, sprayed):
        ts, lt = _ts(t_ms), t_ms * _NS
        ents = []
        for k, i in enumerate(self.ids):
            x, y, h = float(pos[k][0]), float(pos[k][1]), float(heading[k])
            q = _quat(h)
            self.poses[k].log(PoseInFrame(timestamp=ts, frame_id=FRAME, pose=Pose(
                position=Vector3(x=x, y=y, z=0.0), orientation=q)), log_time=lt)
            s = int(states[k])
            self.states[k].log({"state": s, "name": STATES[s] if 0 <= s < len(STATES) else "?",
                                "spraying": s == 3}, log_time=lt)
            rgb = robot_rgb(k)
            ents.append(SceneEntity(
                timestamp=ts, frame_id=FRAME, id="robot/%d" % i,
                cylinders=[CylinderPrimitive(
                    pose=Pose(position=Vector3(x=x, y=y, z=0.1), orientation=q),
                    size=Vector3(x=2 * self.radius, y=2 * self.radius, z=0.2),
                    bottom_scale=1.0, top_scale=1.0, color=_colour(rgb))],
                cubes=[CubePrimitive(  # the heading: a bar from the centre forwards
                    pose=Pose(position=Vector3(x=x + 0.5 * self.radius * math.cos(h),
                                               y=y + 0.5 * self.radius * math.sin(h), z=0.22),
                              orientation=q),
                    size=Vector3(x=self.radius, y=0.06, z=0.04), color=Color(r=0, g=0, b=0, a=1))],
                texts=[TextPrimitive(pose=Pose(position=Vector3(x=x, y=y, z=0.5),
                                               orientation=_quat(0.0)),
                                     billboard=True, font_size=14.0, scale_invariant=True,
                                     color=Color(r=0, g=0, b=0, a=1), text="R%d" % i)]))
        self.robots.log(SceneUpdate(entities=ents), log_time=lt)
        n = int(sprayed.sum())
        if n != self._sprayed:
            # the whole field again, not only the targets: after a seek, the
            # last /field message alone draws everything
            self._scene(t_ms, sprayed)
            self._sprayed = n

    def frame(self, t_ms, robot, frame):
        it = self._it
        if not decode_into(frame, len(frame), it):
            return
        msg = {k: getattr(it, k) for k in _ITINERARY_FIELDS}
        s = it.state & 15
        msg["state_name"] = STATES[s] if s < len(STATES) else "?"
        msg["bytes"] = bytes(frame).hex()
        self.itineraries[robot].log(msg, log_time=t_ms * _NS)

    # -- at the end -------------------------------------------------------------
    def finish(self, events, summary):
        for ev in events:
            kind = ev.get("type")
            if kind == "avoid":
                self.decisions.log(Log(timestamp=_ts(ev["t_ms"]), level=LogLevel.Info,
                                       name="robot %d" % ev["robot"], message=describe(ev)),
                                   log_time=ev["t_ms"] * _NS)
            elif kind not in ("spray", "home"):
                bad = kind in ("collision", "crop_damage", "stalled")
                self.faults.log(Log(timestamp=_ts(ev["t_ms"]),
                                    level=LogLevel.Error if bad else LogLevel.Warning,
                                    name=kind, message=describe(ev)), log_time=ev["t_ms"] * _NS)
        end = int(round((summary.get("sim_time_s") or 0) * 1000))
        # (without the wall time, the one figure that differs between repeats)
        self.summary.log({k: v for k, v in summary.items() if k != "wall_s"},
                         log_time=end * _NS)

    def close(self):
        if self.writer is not None:
            self.writer.close()
            self.writer = None
