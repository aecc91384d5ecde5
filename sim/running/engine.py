"""The sim loop: GNSS in, radio through the air, bodies moved, ground truth
measured. Transport-independent, so zenoh and inproc runs are identical.

Lockstep (default): each tick the sim sends every robot its GNSS message,
waits for every robot's command, carries the radio frames, then steps the
physics. Realtime: ticks are paced by the wall clock and nobody waits; a
frame goes through the air the moment it reaches the sim (the transport's
`forward` hook), so with no delay it reaches its receivers within
milliseconds, as a real radio's would.

Faults (sim/faults/schedule.py): radio kinds act in the air, GNSS kinds in
the GNSS injection, process and transport kinds in the transport
(`fault_start` / `fault_end`; robots it reports `offline()` get nothing and
are not waited for). Each fault's start and end is an event. The motor
watchdog stops a body whose last command is older than `cmd_timeout`. A run
ends when every live robot is home, at max_time, or when no live robot has
moved for `stall_time` with work left (a `stalled` violation); the checker
(sim/faults/checker.py) then gives the verdict.

A realtime run's summary has a "realtime" section: deadline misses (robot
i misses tick k when its command for tick k has not reached the sim by the
time the sim, at tick k+1, has sent that tick's inputs and moves the bodies,
so its body moves on an older command), how late
the sim's own ticks started against the wall-clock schedule, and (over
Zenoh) the radio's latency from the robots' timestamps.
"""
import math
import threading
import time

import numpy as np

from firmware.itinerary import DETOUR, DONE, NO_FIX, WAITING
from firmware.robot import Counters
from gateway.runner import AVOID_COUNTERS
from sim.faults import checker
from sim.faults.schedule import GNSS, RADIO, ZENOH_ONLY
from sim.world.air import Air
from sim.world.geometry import FieldGeometry
from sim.world.gnss_inject import GnssInjector
from sim.world.metrics import Metrics
from sim.running.outputs import STATES, RunFiles
from sim.world.physics import Bodies

# summary names of the decisions (conflict types of the paper, Section 2.2)
DECISIONS = {"defer_1a": "1a", "defer_1b": "1b", "wait_1": "1_wait", "stop_2": "2",
             "stop_3": "3", "detour_4": "4", "yield_4": "4_yield",
             "stop_other": "other", "head_on": "head_on", "back_off": "back_off",
             "vo_adjust": "vo_adjust", "claim_wait": "claim"}
_CIDX = {name: k for k, name in enumerate(Counters.NAMES)}


def percentiles(values):
    """{"p50", "p99", "max", "n"} of a list of numbers (None when empty)."""
    if not len(values):
        return {"p50": None, "p99": None, "max": None, "n": 0}
    a = np.asarray(values, dtype=float)
    p50, p99 = np.percentile(a, [50, 99])
    return {"p50": round(float(p50), 3), "p99": round(float(p99), 3),
            "max": round(float(a.max()), 3), "n": int(a.size)}


class Run:
    def __init__(self, scenario, configs, transport, out_dir, method, clock="lockstep",
                 progress=None, picture=True, record=False, progress_every_s=0.5):
        self.sc = scenario
        self.configs = configs
        self.ids = [c["robot"] for c in configs]
        self.transport = transport
        self.method = method
        self.clock = clock
        self.progress = progress
        self.progress_every_s = progress_every_s     # wall time; 0: after every tick
        self.picture = picture          # False: no field.png (benchmarks)
        f, r, tm = scenario.field, scenario.robots, scenario.timing
        self.tick_ms = configs[0]["tick_ms"]
        self.tick_s = self.tick_ms / 1000.0
        self.geo = FieldGeometry(f.a1, f.b1, f.spacing, f.rows, f.headland)
        n = len(configs)
        self.garages = np.array([r.garage[i] for i in self.ids], dtype=float)
        self.bodies = Bodies(self.garages.copy(), r.radius, r.speed, r.turn_rate, self.tick_s)
        self.targets = np.array(scenario.targets.points, dtype=float).reshape(-1, 2)
        self.owners = list(scenario.targets.owners) if method != "single" else [0] * len(self.targets)
        # a garage is a parking spot the robot's size: "home" is within a
        # radius of it (GNSS noise leaves the firmware's own stop a few cm off)
        self.metrics = Metrics(self.geo, r.radius, self.targets, tm.spray, self.tick_ms,
                               self.garages, home_tolerance=r.radius)
        rd, g = scenario.radio, scenario.gnss
        self.faults = list(scenario.faults)
        radio = [x for x in self.faults if x.kind in RADIO]
        gnss = [x for x in self.faults if x.kind in GNSS]
        # realtime: frames go through the air as they arrive (see _forward)
        self.forwarding = clock == "realtime" and hasattr(transport, "forward")
        air_extra = {"faults": radio} if radio else {}
        if self.forwarding:
            air_extra["base_ticks"] = 0
        self.air = Air(n, scenario.seed, rd.loss, rd.delay, rd.range, self.tick_s, **air_extra)
        self.gnss = GnssInjector(f.origin, g.rate, self.tick_s, g.noise, g.fix, scenario.seed,
                                 **({"faults": gnss} if gnss else {}))
        self.lock = threading.Lock()        # the air and the bodies, against _forward
        self.offline_now = set()
        self.files = RunFiles(out_dir)
        self.files.scenario(scenario)
        self.recorder = None            # run.mcap (sim/replay/mcap_record.py)
        if record:
            from sim.replay.mcap_record import Recorder
            self.recorder = Recorder(self.files.dir / "run.mcap", scenario, self.geo,
                                     self.ids, self.garages, self.targets)
        self.deciding = {}              # robot index -> its avoid event still open
        self.states = [0] * n
        self.counters = [[0] * len(Counters.NAMES) for _ in range(n)]   # as last reported
        self.counter_base = [[0] * len(Counters.NAMES) for _ in range(n)]  # of earlier boots
        self.unresponsive = {}          # robot -> t_ms it was given up
        self.last_v = np.zeros((n, 2))
        # the motor controllers: the last command each body got, and when
        self.cmd_v = np.zeros((n, 2))
        self.cmd_spray = np.zeros(n, dtype=bool)
        self.cmd_ms = np.full(n, -(1 << 40), dtype=np.int64)
        self.cmd_timeout_ms = int(round(r.cmd_timeout * 1000))
        self.takeover_ms = int(round(r.takeover * 1000))
        self.watchdog_stops = [0] * n
        self._watchdog_on = [False] * n
        self.stall_ms = int(round(tm.stall_time * 1000))
        self.moved_ms = 0               # last time a live robot moved (or a fault changed)
        self.stalled = None             # the stalled violation, when the run ended so
        self.history = []               # collisions and crop damage, for the checker
        self.killed = {}                # robot -> t_ms a kill fault took it
        self.path_log = []              # true positions per tick, for the picture
        self.tick = 0
        self.max_ticks = int(math.ceil(tm.max_time / self.tick_s))
        self.late_ms = []               # realtime: how late each tick started
        self.deadline_checks = self.deadline_misses = 0

    def _live(self):
        return [k for k, i in enumerate(self.ids) if i not in self.unresponsive]

    def _offline(self):
        return self.transport.offline()

    def _receivers(self, offline):
        return [self.ids[q] for q in self._live() if self.ids[q] not in offline]

    def step(self):
        k, t_ms = self.tick, self.tick * self.tick_ms
        self._faults(t_ms)
        b = self.bodies
        live = self._live()
        offline = self._offline()
        self.offline_now = offline      # for _forward, which runs in a Zenoh callback
        speed = np.hypot(self.last_v[:, 0], self.last_v[:, 1])
        nmea = self.gnss.sentences(k, t_ms / 1000.0, b.pos, b.heading, speed)
        with self.lock:
            due = self.air.due(k, set(self._receivers(offline)))
        inputs = {self.ids[j]: (nmea[j], due.get(self.ids[j], []))
                  for j in live if self.ids[j] not in offline}
        answers = self.transport.exchange(k, t_ms, inputs, wait=self.clock == "lockstep")
        gone = self.transport.gone()
        # a robot whose link a fault had cut may drop out again while it
        # reconnects: not an unresponsive robot, the transport brings it back
        offline = offline | self._offline()
        receivers = self._receivers(offline)
        with self.lock:
            for j in live:
                i = self.ids[j]
                a = answers.get(i) if i in inputs else None
                if self.clock == "realtime" and k > 0 and i in inputs:
                    self.deadline_checks += 1
                    if a is None or a[0][0] < k - 1:
                        self.deadline_misses += 1
                if a is None:
                    if i in gone or (self.clock == "lockstep" and i in inputs
                                     and i not in offline):
                        self._give_up(j, t_ms, "left" if i in gone else "timeout")
                    continue
                cmd, tx = a
                self.cmd_v[j] = (cmd[1] / 1000.0, cmd[2] / 1000.0)
                self.cmd_spray[j] = bool(cmd[3])
                self.cmd_ms[j] = cmd[0] * self.tick_ms
                self.states[j] = cmd[4]
                self._decisions(j, t_ms, cmd[6])
                for frame in tx:
                    self.air.transmit(k, i, frame, b.pos, receivers)
                    if self.recorder:
                        self.recorder.frame(t_ms, i, frame)
            v, spray = self._motors(t_ms)
            b.step(v)
            self.last_v = v
            self.tick += 1
        self.path_log.append(b.pos.copy())
        done = np.array([s == DONE for s in self.states])
        t_next = t_ms + self.tick_ms
        for ev in self.metrics.update(t_next, b.pos, spray, done):
            if ev["type"] in ("collision", "crop_damage"):
                self.history.append(ev)
            self.files.event(ev)
        self.files.trajectory(t_next, self.ids, b.pos, b.heading, self.states)
        if self.recorder:
            self.recorder.tick(t_next, b.pos, b.heading, self.states, self.metrics.sprayed)
        self._decided(t_ms)
        self._stall(t_next, spray)

    def _motors(self, t_ms):
        """The velocities the bodies drive this tick: each body's last command
        while it stays no older than cmd_timeout to the end of this tick,
        else stop (the watchdog)."""
        fresh = (t_ms + self.tick_ms - self.cmd_ms) <= self.cmd_timeout_ms
        fresh &= self.bodies.active
        for j in range(len(self.ids)):
            moving = bool(self.cmd_v[j].any()) or bool(self.cmd_spray[j])
            if not fresh[j] and moving and self.bodies.active[j]:
                if not self._watchdog_on[j]:
                    self._watchdog_on[j] = True
                    self.watchdog_stops[j] += 1
                    self.files.event({"t_ms": t_ms, "type": "watchdog", "robot": self.ids[j],
                                      "cmd_age_ms": int(t_ms - self.cmd_ms[j])})
            elif fresh[j]:
                self._watchdog_on[j] = False
        v = np.where(fresh[:, None], self.cmd_v, 0.0)
        return v, self.cmd_spray & fresh

    def _forward(self, sender, frame):
        """Realtime: a frame reached the sim; through the air at once, and the
        copies due now straight to their receivers (the transport's thread)."""
        with self.lock:
            if sender not in self.ids or sender in self.unresponsive:
                return
            receivers = self._receivers(self.offline_now)
            self.air.transmit(self.tick, sender, frame, self.bodies.pos, receivers)
            now = self.air.due(self.tick, set(receivers))
        for i, frames in now.items():
            self.transport.deliver(i, frames)

    def _faults(self, t_ms):
        """Start and end the scheduled faults whose time has come."""
        for f in self.faults:
            if not f.started and t_ms >= f.start_ms:
                f.started = True
                self.moved_ms = t_ms
                if f.kind in ZENOH_ONLY:
                    self.transport.fault_start(f)
                self.files.event(self._fault_event(f, t_ms, "start"))
                if f.kind == "kill":
                    for j, i in enumerate(self.ids):
                        if f.hits(i) and i not in self.killed:
                            self.killed[i] = t_ms
                            if i not in self.unresponsive:
                                self._give_up(j, t_ms, "killed")
            if f.started and not f.ended and f.end_ms is not None and t_ms >= f.end_ms:
                self._end_fault(f, t_ms)

    def _end_fault(self, f, t_ms, why=None):
        f.ended = True
        self.moved_ms = t_ms
        if f.kind in ZENOH_ONLY:
            self.transport.fault_end(f)
        ev = self._fault_event(f, t_ms, "end")
        ev["injected"] = dict(sorted(f.stats.items()))
        if why:
            ev["reason"] = why
        self.files.event(ev)

    @staticmethod
    def _fault_event(f, t_ms, phase):
        return {"t_ms": t_ms, "type": "fault", "fault": f.kind, "phase": phase,
                "index": f.index, "spec": f.spec()}

    def _stall(self, t_ms, spray):
        """No live robot that still has work moved (or sprayed) for stall_time,
        and no fault that is going to end is still on: the run is stuck."""
        home = self.metrics.home_ms
        working = [j for j in self._live() if home[j] < 0]
        b = self.bodies
        waiting_out = any(f.started and not f.ended and f.end_ms is not None
                          for f in self.faults) or self._takeover_pending(t_ms)
        if waiting_out or any(b.speed[j] > 0 or b.turning[j] or spray[j] for j in working):
            self.moved_ms = t_ms
        elif working and t_ms - self.moved_ms >= self.stall_ms:
            self.stalled = {"t_ms": t_ms, "type": "stalled",
                            "robots": [self.ids[j] for j in working],
                            "where": [[round(float(b.pos[j][0]), 3), round(float(b.pos[j][1]), 3)]
                                      for j in working],
                            "since_ms": self.moved_ms}
            no_fix = [self.ids[j] for j in working if self.states[j] == NO_FIX]
            if no_fix:
                self.stalled["why"] = ("robots %s have no usable GNSS fix: the firmware needs "
                                       "RTK fixed or float (GGA quality 4 or 5)"
                                       % ",".join(str(i) for i in no_fix))
            self.files.event(dict(self.stalled))

    def _takeover_pending(self, t_ms, faults=True):
        """A robot fell silent (given up, or, with `faults`, cut off by a
        fault) so lately that the others may yet take it over and set out
        again."""
        if not self.takeover_ms:
            return False
        wait = self.takeover_ms + checker.TAKEOVER_SLACK_MS
        since = list(self.unresponsive.values())
        if faults:
            since += [f.start_ms for f in self.faults if f.started and f.kind in checker.SILENCING]
        return any(t_ms - t < wait for t in since)

    def _give_up(self, j, t_ms, why):
        i = self.ids[j]
        self.unresponsive[i] = t_ms
        self.bodies.active[j] = False
        self.files.event({"t_ms": t_ms, "type": "fault", "fault": "unresponsive",
                          "robot": i, "reason": why})

    def _decisions(self, j, t_ms, counters):
        old = self.counters[j]
        if len(counters) != len(old):
            return
        if counters[_CIDX["frames_tx"]] < old[_CIDX["frames_tx"]]:
            # a restarted firmware counts from 0 again: keep the run's totals
            base = self.counter_base[j]
            for c in range(len(old)):
                base[c] += old[c]
            old = self.counters[j] = [0] * len(old)
        for name in AVOID_COUNTERS:
            c = _CIDX[name]
            if counters[c] > old[c]:
                self._close_decision(j, t_ms)
                x, y = self.bodies.pos[j]
                peer = counters[_CIDX["peer"]]
                self.deciding[j] = {"t_ms": t_ms, "type": "avoid", "robot": self.ids[j],
                                    "decision": DECISIONS[name],
                                    "peer": peer if peer >= 0 else None,
                                    "x": round(float(x), 3), "y": round(float(y), 3)}
        self.counters[j] = list(counters)

    def _decided(self, t_ms):
        """Close the decisions whose robot is no longer waiting or detouring
        (a decision that did not stop the robot, a deferral, lasts 0 s)."""
        for j in list(self.deciding):
            if self.states[j] != WAITING and self.states[j] != DETOUR:
                self._close_decision(j, t_ms)

    def _close_decision(self, j, t_ms):
        ev = self.deciding.pop(j, None)
        if ev is not None:
            ev["duration_s"] = round((t_ms - ev["t_ms"]) / 1000.0, 3)
            self.files.event(ev)

    def _survivors_home_s(self):
        home = self.metrics.home_ms
        live = self._live()
        if not live or any(home[k] < 0 for k in live):
            return None
        return max(int(home[k]) for k in live) / 1000.0

    def finished(self):
        """Every live robot is home and done, and no robot given up lately
        can still be taken over: until the takeover time (and a little) has
        passed since the last one was, its targets may yet be split among
        the others, who set out again from home (firmware/takeover.py).
        Ending the run when the last survivor got home would end it before
        the takeover that would send them out again."""
        home = self.metrics.home_ms
        for k in self._live():
            if home[k] < 0 or self.states[k] != DONE:
                return False
        return not self._takeover_pending(self.tick * self.tick_ms, faults=False)

    def run(self):
        t0 = time.monotonic()
        wall_next = t0
        last_report = 0.0
        if self.forwarding:
            self.transport.forward = self._forward
        try:
            while self.tick < self.max_ticks and not self.finished() and self.stalled is None:
                if self.clock == "realtime":
                    self.late_ms.append((time.monotonic() - wall_next) * 1000.0)
                self.step()
                if self.clock == "realtime":
                    wall_next += self.tick_s
                    time.sleep(max(0.0, wall_next - time.monotonic()))
                if self.progress and time.monotonic() - last_report >= self.progress_every_s:
                    last_report = time.monotonic()
                    self.progress(self)
            if self.forwarding:
                self.transport.forward = None
            t_end = self.tick * self.tick_ms
            for j in list(self.deciding):
                self._close_decision(j, t_end)
            for f in self.faults:
                if f.started and not f.ended:
                    self._end_fault(f, t_end, "the run ended")
            wall = time.monotonic() - t0
            summary = self.summary(wall)
            self.files.summary(summary)
            if self.recorder:
                self.recorder.finish(self.files.sorted_events(), summary)
            if self.picture:
                self._picture()
            return summary
        finally:
            self.files.close()
            if self.recorder:
                self.recorder.close()

    def summary(self, wall_s):
        m = self.metrics
        n = len(self.ids)
        names = Counters.NAMES
        per = []
        total = {v: 0 for v in DECISIONS.values()}
        for j, i in enumerate(self.ids):
            c = dict(zip(names, (a + b for a, b in zip(self.counters[j], self.counter_base[j]))))
            dec = {DECISIONS[k]: c[k] for k in AVOID_COUNTERS}
            for key, val in dec.items():
                total[key] += val
            mine = [t for t, o in enumerate(self.owners) if o == i]
            per.append({
                "id": i,
                "priority": self.configs[j]["priority"],
                "time_s": m.home_ms[j] / 1000.0 if m.home_ms[j] >= 0 else None,
                "distance_m": round(float(self.bodies.distance[j]), 3),
                "sprayed": int(sum(1 for t in range(len(self.targets)) if m.sprayed_by[t] == j)),
                "targets": len(mine),
                "decisions": dec,
                "frames_tx": c["frames_tx"], "frames_rx": c["frames_rx"],
                "frames_rejected": c["frames_rejected"], "nmea_rejected": c["nmea_rejected"],
                "given_up": c["given_up"],
                # targets of silent robots it took over (firmware/takeover.py)
                "taken_over": c["taken_over"],
                # ... and of its own that others took while it was cut off
                "given_away": c["given_away"],
                # ways to its next row it ran on the passing lane
                "passes": c["passes"],
                "unresponsive": i in self.unresponsive,
                "watchdog_stops": self.watchdog_stops[j],
            })
        unsprayed = [{"target": t, "owner": self.owners[t],
                      "x": round(float(self.targets[t][0]), 3),
                      "y": round(float(self.targets[t][1]), 3)}
                     for t in range(len(self.targets)) if not m.sprayed[t]]
        complete = (self.finished() and not self.unresponsive
                    and bool(m.sprayed.all()))
        out = {
            "method": self.method, "seed": self.sc.seed, "scenario": self.sc.name,
            "robots": n, "transport": self.transport.name, "clock": self.clock,
            # where the ways home ran ([robots] home_lane; None: on the lane)
            "home_lane_m": (self.configs[0].get("home_lane", 0) / 1000.0
                            if self.configs[0].get("home_lane") else None),
            "makespan_s": m.makespan_ms / 1000.0 if m.makespan_ms >= 0 else None,
            # every robot still running home (those killed or given up left
            # out): the makespan of a run that lost robots
            "makespan_survivors_s": self._survivors_home_s(),
            "complete": complete,
            "timed_out": self.tick >= self.max_ticks and not self.finished(),
            "stalled": self.stalled is not None,
            "sim_time_s": self.tick * self.tick_ms / 1000.0,
            "collisions": m.collisions, "crop_damage": m.crop_damage,
            "min_distance_m": round(float(m.min_distance_m), 4) if n > 1 else None,
            "targets_total": len(self.targets), "targets_sprayed": int(m.sprayed.sum()),
            # targets sprayed more than once (a whole spray run again)
            "targets_resprayed": int((m.resprayed > 0).sum()),
            "unsprayed": unsprayed,
            "avoidance": total, "per_robot": per,
            "unresponsive": sorted(self.unresponsive),
            "frames": {"sent": self.air.sent, "delivered": self.air.delivered,
                       "lost": self.air.lost, "out_of_range": self.air.out_of_range,
                       "fault_dropped": self.air.dropped, "duplicated": self.air.duplicated,
                       "corrupted": int(sum(self.air.corrupted_to))},
            "wall_s": round(wall_s, 3),
            # trajectory.csv's state codes
            "states": {str(k): name for k, name in enumerate(STATES)},
        }
        if self.faults:
            out["faults"] = [f.report() for f in self.faults]
        out["verdict"] = checker.verdict(self, out)
        if self.clock == "realtime":
            out["realtime"] = self._realtime()
        return out

    def _realtime(self):
        c, m = self.deadline_checks, self.deadline_misses
        late = self.late_ms
        out = {"ticks": self.tick, "deadline_checks": c, "deadline_misses": m,
               "miss_rate": round(m / c, 6) if c else 0.0,
               # ticks the sim started more than one tick period late
               "late_ticks": sum(1 for v in late if v > self.tick_ms),
               "lateness_ms": percentiles(late)}
        radio = getattr(self.transport, "radio_latency", None)
        if radio is not None:
            for name, us in radio().items():
                out[name.replace("_us", "_ms")] = percentiles([v / 1000.0 for v in us])
        return out

    def _picture(self):
        from sim.studies.picture import draw
        paths = [np.array(p) for p in zip(*self.path_log)] if self.path_log else []
        draw(str(self.files.dir / "field.png"), self.geo, self.targets, self.metrics.sprayed,
             paths, self.garages,
             title="%s, %s, %d robots, seed %d" % (self.sc.name, self.method,
                                                   len(self.ids), self.sc.seed),
             events=self.files.sorted_events(), radius=self.sc.robots.radius)
