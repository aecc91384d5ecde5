"""The sim loop: GNSS in, radio through the air, bodies moved, ground truth
measured. Transport-independent, so zenoh and inproc runs are identical.

Lockstep (default): each tick the sim sends every robot its GNSS message,
waits for every robot's command, carries the radio frames, then steps the
physics. Realtime: ticks are paced by the wall clock and nobody waits.

A realtime run's summary has a "realtime" section: deadline misses (robot
i misses tick k when its command for tick k has not reached the sim by the
time the sim, at tick k+1, has sent that tick's inputs and moves the bodies,
so its body moves on an older command), how late
the sim's own ticks started against the wall-clock schedule, and (over
Zenoh) the radio's latency from the robots' timestamps.
"""
import math
import time

import numpy as np

from firmware.itinerary import DONE
from firmware.robot import Counters
from gateway.runner import AVOID_COUNTERS
from sim.world.air import Air
from sim.world.geometry import FieldGeometry
from sim.world.gnss_inject import GnssInjector
from sim.world.metrics import Metrics
from sim.running.outputs import RunFiles
from sim.world.physics import Bodies

# summary names of the decisions (conflict types of the paper, Section 2.2)
DECISIONS = {"defer_1a": "1a", "defer_1b": "1b", "wait_1": "1_wait", "stop_2": "2",
             "stop_3": "3", "detour_4": "4", "yield_4": "4_yield",
             "stop_other": "other", "head_on": "head_on", "back_off": "back_off",
             "vo_adjust": "vo_adjust"}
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
                 progress=None, picture=True):
        self.sc = scenario
        self.configs = configs
        self.ids = [c["robot"] for c in configs]
        self.transport = transport
        self.method = method
        self.clock = clock
        self.progress = progress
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
        self.air = Air(n, scenario.seed, rd.loss, rd.delay, rd.range, self.tick_s)
        self.gnss = GnssInjector(f.origin, g.rate, self.tick_s, g.noise, g.fix, scenario.seed)
        self.files = RunFiles(out_dir)
        self.states = [0] * n
        self.counters = [[0] * len(Counters.NAMES) for _ in range(n)]
        self.unresponsive = {}          # robot -> t_ms it was given up
        self.last_v = np.zeros((n, 2))
        self.path_log = []              # true positions per tick, for the picture
        self.tick = 0
        self.max_ticks = int(math.ceil(tm.max_time / self.tick_s))
        self.late_ms = []               # realtime: how late each tick started
        self.deadline_checks = self.deadline_misses = 0

    def _live(self):
        return [k for k, i in enumerate(self.ids) if i not in self.unresponsive]

    def step(self):
        k, t_ms = self.tick, self.tick * self.tick_ms
        b = self.bodies
        live = self._live()
        speed = np.hypot(self.last_v[:, 0], self.last_v[:, 1])
        nmea = self.gnss.sentences(k, t_ms / 1000.0, b.pos, b.heading, speed)
        due = self.air.due(k)
        inputs = {self.ids[j]: (nmea[j], due.get(self.ids[j], [])) for j in live}
        answers = self.transport.exchange(k, t_ms, inputs, wait=self.clock == "lockstep")
        v = np.zeros((len(self.ids), 2))
        spray = np.zeros(len(self.ids), dtype=bool)
        gone = self.transport.gone()
        for j in live:
            i = self.ids[j]
            a = answers.get(i)
            if self.clock == "realtime" and k > 0:
                self.deadline_checks += 1
                if a is None or a[0][0] < k - 1:
                    self.deadline_misses += 1
            if a is None:
                if self.clock == "lockstep" or i in gone:
                    self._give_up(j, t_ms, "left" if i in gone else "timeout")
                continue
            cmd, tx = a
            v[j] = (cmd[1] / 1000.0, cmd[2] / 1000.0)
            spray[j] = bool(cmd[3])
            self.states[j] = cmd[4]
            self._decisions(j, t_ms, cmd[6])
            receivers = [self.ids[q] for q in live]
            for frame in tx:
                self.air.transmit(k, i, frame, b.pos, receivers)
        b.step(v)
        self.last_v = v
        self.path_log.append(b.pos.copy())
        done = np.array([s == DONE for s in self.states])
        t_next = t_ms + self.tick_ms
        for ev in self.metrics.update(t_next, b.pos, spray, done):
            self.files.event(ev)
        self.files.trajectory(t_next, self.ids, b.pos, b.heading, self.states)
        self.tick += 1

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
        for name in AVOID_COUNTERS:
            c = _CIDX[name]
            if counters[c] > old[c]:
                x, y = self.bodies.pos[j]
                self.files.event({"t_ms": t_ms, "type": "avoid", "robot": self.ids[j],
                                  "decision": DECISIONS[name],
                                  "x": round(float(x), 3), "y": round(float(y), 3)})
        self.counters[j] = list(counters)

    def finished(self):
        home = self.metrics.home_ms
        for k in self._live():
            if home[k] < 0:
                return False
        return True

    def run(self):
        t0 = time.monotonic()
        wall_next = t0
        last_report = 0.0
        try:
            while self.tick < self.max_ticks and not self.finished():
                if self.clock == "realtime":
                    self.late_ms.append((time.monotonic() - wall_next) * 1000.0)
                self.step()
                if self.clock == "realtime":
                    wall_next += self.tick_s
                    time.sleep(max(0.0, wall_next - time.monotonic()))
                if self.progress and time.monotonic() - last_report > 0.5:
                    last_report = time.monotonic()
                    self.progress(self)
            wall = time.monotonic() - t0
            summary = self.summary(wall)
            self.files.summary(summary)
            if self.picture:
                self._picture()
            return summary
        finally:
            self.files.close()

    def summary(self, wall_s):
        m = self.metrics
        n = len(self.ids)
        names = Counters.NAMES
        per = []
        total = {v: 0 for v in DECISIONS.values()}
        for j, i in enumerate(self.ids):
            c = dict(zip(names, self.counters[j]))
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
                "unresponsive": i in self.unresponsive,
            })
        unsprayed = [{"target": t, "owner": self.owners[t],
                      "x": float(self.targets[t][0]), "y": float(self.targets[t][1])}
                     for t in range(len(self.targets)) if not m.sprayed[t]]
        complete = self.finished() and not self.unresponsive
        out = {
            "method": self.method, "seed": self.sc.seed, "scenario": self.sc.name,
            "robots": n, "transport": self.transport.name, "clock": self.clock,
            "makespan_s": m.makespan_ms / 1000.0 if m.makespan_ms >= 0 else None,
            "complete": complete,
            "timed_out": self.tick >= self.max_ticks and not self.finished(),
            "sim_time_s": self.tick * self.tick_ms / 1000.0,
            "collisions": m.collisions, "crop_damage": m.crop_damage,
            "min_distance_m": round(float(m.min_distance_m), 4) if n > 1 else None,
            "targets_total": len(self.targets), "targets_sprayed": int(m.sprayed.sum()),
            "unsprayed": unsprayed,
            "avoidance": total, "per_robot": per,
            "unresponsive": sorted(self.unresponsive),
            "frames": {"sent": self.air.sent, "delivered": self.air.delivered,
                       "lost": self.air.lost, "out_of_range": self.air.out_of_range},
            "wall_s": round(wall_s, 3),
        }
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
                                                   len(self.ids), self.sc.seed))
