"""Baseline collision avoidance for comparison with the itinerary method
(CPython only; not firmware): RVO (reciprocal velocity obstacles, Van den
Berg et al. 2008) and ORCA (the RVO2 library via pyrvo).

They run in the robot like the firmware — same HAL, same route, speeds and
spray stops, peers known only from received itinerary frames — and differ
only in conflict handling: each tick the velocity towards the route's next
point is replaced by a collision-free one. As in the paper (Section 4.5.2)
one change keeps them out of the crop: robots never swerve inside a row
(there they only go forwards, or stop), and a robot does not enter a row
that a robot with right of way is working or heading for from the other end;
it waits outside until that robot has left.

RVO needs three additions to finish every run of the paper's field (sampled
RVO alone oscillates and freezes in headland clusters): the reciprocal uses
the velocity the robot really moved at (it turns in place first), a small
cost for turning and for passing on the left breaks the reciprocal dance, and
a robot stalled next to one with right of way steps away from it for a while
(counted as `back_off`). ORCA gets that escape too: it froze as well, four
robots in the lane by the garages. Unconstrained, both follow the route
exactly.
"""
import math

import numpy as np

from firmware import avoid
from firmware.itinerary import WORKING
from firmware.plan import WP_ENTRY, WP_LANE
from firmware.robot import Firmware


def _velocity(old, cur):
    """m/s between two (s mm, t mm, ms) samples; None if no time passed."""
    if old is None or cur[2] <= old[2]:
        return None
    dt = (cur[2] - old[2]) / 1000.0
    return np.array([(cur[0] - old[0]) / 1000.0 / dt, (cur[1] - old[1]) / 1000.0 / dt])


class VelocityObstacleFirmware(Firmware):
    horizon_s = 2.0           # how far ahead collisions are avoided
    stall_ms = 2000           # standing still this long with somewhere to go: escape
    escape_ms = 2000
    reach_m = 1.2             # escape only from robots this close

    def __init__(self, config, hal):
        Firmware.__init__(self, config, hal)
        n = self.peers.size
        self.prev = [None] * n       # (s, t, ms) of each peer's previous frame
        self.vel = np.zeros((n, 2))  # estimated peer velocities, m/s (field frame)
        self.seen_ms = [0] * n
        self.adjusting = False
        self.me_v = np.zeros(2)      # the velocity commanded this tick, m/s
        self.last_v = np.zeros(2)    # ... and last tick (0 if it did not drive)
        self.my_vel = np.zeros(2)    # the velocity I moved at (from GNSS), m/s
        self.my_last = None          # (s, t, ms) at the last tick
        self.vo_stuck_ms = 0
        self.escape_until = -1

    # peers' velocities from consecutive frames
    def _peer_velocities(self):
        p = self.peers
        for i in range(p.n):
            if self.seen_ms[i] == p.heard[i]:
                continue
            cur = (p.s[i], p.t[i], p.heard[i])
            v = _velocity(self.prev[i], cur)
            if v is not None:
                self.vel[i] = v
            self.prev[i] = cur
            self.seen_ms[i] = p.heard[i]

    def _control(self):
        self.last_v, self.me_v = self.me_v, np.zeros(2)
        return Firmware._control(self)

    def _lane_claim(self):
        # the velocity-obstacle methods avoid by velocity alone: no claims
        return 1

    def _own_velocity(self):
        # measured, not commanded: the body turns in place before it drives
        cur = (self.s, self.t, self.now)
        v = _velocity(self.my_last, cur)
        if v is not None:
            self.my_vel = v
        self.my_last = cur

    def _avoid(self):
        self._own_velocity()
        self._peer_velocities()
        k = self.wk[self.wi]
        if (k == WP_LANE or k == WP_ENTRY) and self.row:
            # the one change (Section 4.5.2): wait outside a row another
            # robot with right of way works or heads for from the other end
            self.want_row = self.row
            self.want_dir = self.wd[self.wi]
            code = avoid.row_conflict(self)
            if code == avoid.C1A or (code == avoid.C1B and self._other_outranks()):
                if self._near_entry():
                    self.stop_code_next = code
                    return False
        return True

    def _other_outranks(self):
        i = self.peers.find(self.conflict_peer)
        return i >= 0 and avoid.outranks(self, i)

    def _near_entry(self):
        # stop one safe distance before the row end, in the lane
        s_in = 0 if self.wd[self.wi] == 0 else self.plm.length
        return (abs(self.s - s_in) <= self.cfg.lane_offset + self.cfg.safe_distance
                and abs(self.t - self.plm.row_t(self.row)) <= self.cfg.safe_distance)

    def _drive(self):
        Firmware._drive(self)                 # preferred velocity in _vs, _vt
        pref = np.array([self._vs, self._vt], dtype=float) / 1000.0
        v = self._crop_safe(self._solve(self._perturbed(pref), pref), pref)
        # one avoidance decision per episode of deviating from the route
        deviating = bool(np.linalg.norm(v - pref) > 0.05)
        if deviating and not self.adjusting:
            self.counters.vo_adjust += 1
            self.counters.peer = -1       # (every peer shapes the velocity)
        self.adjusting = deviating
        self.me_v = v
        self._vs = int(round(v[0] * 1000))
        self._vt = int(round(v[1] * 1000))
        self._world_velocity()

    def _crop_safe(self, v, pref):
        # in and at the rows: never swerve, only slow down or stop on the
        # route (the one change of the paper's Section 4.5.2)
        if not self._in_rows():
            return v
        p2 = float(pref @ pref)
        k = min(1.0, max(0.0, float(v @ pref) / p2)) if p2 > 0 else 0.0
        return pref * k

    def _perturbed(self, pref):
        # A tiny deterministic turn of the preferred velocity breaks the
        # perfect symmetries in which velocity obstacles stall (as the RVO2
        # examples do with random noise).
        a = 0.05 * (((self.cfg.robot * 7 + self.now // 1000) % 3) - 1)
        c, s = math.cos(a), math.sin(a)
        return np.array([c * pref[0] - s * pref[1], s * pref[0] + c * pref[1]])

    def _in_rows(self):
        r = self.cfg.radius + 50
        return -r < self.s < self.plm.length + r or self.path_type == WORKING

    def _neighbours(self):
        """Positions (m, field frame) and velocities of the peers in reach."""
        p = self.peers
        pos, vel, self.nb = [], [], []
        for i in range(p.n):
            ds, dt = p.s[i] - self.s, p.t[i] - self.t
            if math.hypot(ds, dt) < 5000:
                pos.append((p.s[i] / 1000.0, p.t[i] / 1000.0))
                vel.append(self.vel[i])
                self.nb.append(i)
        return np.array(pos).reshape(-1, 2), np.array(vel).reshape(-1, 2)

    def _unstick(self, pref, route, pos, me):
        # Velocity obstacles stop in local minima (a cluster in a narrow
        # headland where every way out costs more than standing still). After
        # stall_ms without moving, a robot next to one that outranks it steps
        # away from that robot for escape_ms, then resumes its route.
        if self.now < self.escape_until:
            return self._away(pos, me)
        moving = float(np.linalg.norm(self.my_vel)) > 0.05
        if moving or float(np.linalg.norm(route)) < 0.01:
            self.vo_stuck_ms = 0
            return pref
        self.vo_stuck_ms += self.cfg.tick_ms
        if self.vo_stuck_ms >= self.stall_ms and self._outranked_near(pos, me) >= 0:
            self.counters.back_off += 1
            self.vo_stuck_ms = 0
            self.escape_until = self.now + self.escape_ms
            return self._away(pos, me)
        return pref

    def _outranked_near(self, pos, me):
        """Index into pos of the nearest neighbour within reach that has
        right of way over me, or -1."""
        d = np.linalg.norm(pos - me, axis=1)
        best = -1
        for j in np.argsort(d):
            if d[j] > self.reach_m:
                break
            if avoid.outranks(self, self.nb[j]):
                best = int(j)
                break
        return best

    def _away(self, pos, me):
        j = self._outranked_near(pos, me)
        if j < 0:
            self.escape_until = -1
            return np.zeros(2)
        d = me - pos[j]
        n = float(np.linalg.norm(d))
        return 0.5 * self.cfg.speed / 1000.0 * (d / n if n > 1e-6 else np.array([-1.0, 0.0]))

    def _solve(self, pref, route):
        """A collision-free velocity near `pref` (`route`: the unperturbed
        velocity along the route)."""
        raise NotImplementedError


class OrcaFirmware(VelocityObstacleFirmware):
    """ORCA from the RVO2 library (pyrvo): one small simulator per tick with
    me and my neighbours, as in decentralised use of RVO2, and RVO's stall
    escape (four robots froze in the lane by the garage column without
    it)."""

    def _solve(self, pref, route):
        import pyrvo
        pos, vel = self._neighbours()
        if len(pos) == 0:
            self.vo_stuck_ms = 0
            return route
        want = self._unstick(pref, route, pos, np.array([self.s / 1000.0, self.t / 1000.0]))
        escaping = want is not pref
        pref = want
        tick = self.cfg.tick_ms / 1000.0
        vmax = self.cfg.speed / 1000.0
        r = self.cfg.radius / 1000.0 + 0.05
        sim = pyrvo.RVOSimulator(tick, 5.0, 10, self.horizon_s, self.horizon_s, r, vmax)
        me = sim.add_agent((self.s / 1000.0, self.t / 1000.0))
        sim.set_agent_pref_velocity(me, (float(pref[0]), float(pref[1])))
        for (ps, pt), (vs, vt) in zip(pos, vel):
            a = sim.add_agent((float(ps), float(pt)))
            sim.set_agent_velocity(a, (float(vs), float(vt)))
            sim.set_agent_pref_velocity(a, (float(vs), float(vt)))
        sim.do_step()
        v = sim.get_agent_velocity(me)
        v = np.array([v.x, v.y])
        # unconstrained: the route itself, not its perturbed copy (but an
        # escape's way, not the route it steps away from)
        return route if not escaping and float(np.linalg.norm(v - pref)) < 1e-6 else v


class RvoFirmware(VelocityObstacleFirmware):
    """RVO as Van den Berg et al. (2008) select velocities: among admissible
    velocities (a fixed grid over the speed disc, where the paper samples at
    random) the one with the least penalty w * (1/ttc - 1/horizon)+ +
    |v - v_pref| (collisions beyond the horizon cost nothing), the time to
    collision ttc taken in each neighbour's reciprocal velocity obstacle (a
    velocity v collides if 2 v - v_me collides with the neighbour's
    velocity; v_me the velocity the robot moved at)."""
    weight = 0.5           # m: the paper's "aggressiveness" w
    turn_cost = 0.3        # m/s per unit of (1 - cos) turned from the last velocity
    keep_right = 0.1       # m/s per m/s of leftward deviation from v_pref
    def __init__(self, config, hal):
        VelocityObstacleFirmware.__init__(self, config, hal)
        vmax = self.cfg.speed / 1000.0
        ang = np.linspace(0, 2 * math.pi, 32, endpoint=False)
        rings = [np.stack([f * vmax * np.cos(ang), f * vmax * np.sin(ang)], 1)
                 for f in (0.25, 0.5, 0.75, 1.0)]
        self.disc = np.vstack(rings)
        self.steps = np.array([1.0, 0.75, 0.5, 0.25])[:, None]

    def _perturbed(self, pref):
        return pref       # no perturbation needed: the dance cost breaks symmetries

    def _solve(self, pref, route):
        pos, vel = self._neighbours()
        if len(pos) == 0:
            self.vo_stuck_ms = 0
            return route
        me = np.array([self.s / 1000.0, self.t / 1000.0])
        pref = self._unstick(pref, route, pos, me)
        cand = self._admissible(pref, route)
        rr = 2 * self.cfg.radius / 1000.0 + 0.05
        rel_v = 2 * cand[:, None, :] - self.my_vel[None, None, :] - vel[None, :, :]
        ttc = time_to_collision((pos - me)[None, :, :], rel_v, rr).min(axis=1)
        # collisions beyond the horizon cost nothing
        cost = np.linalg.norm(cand - pref, axis=1) + self.weight * np.maximum(
            0.0, 1.0 / np.maximum(ttc, 1e-3) - 1.0 / self.horizon_s)
        cost += self._dance_cost(cand, pref)
        return cand[int(np.argmin(cost))]

    def _crop_safe(self, v, pref):
        return v          # chosen among admissible velocities only

    def _admissible(self, pref, route):
        # in and at the rows: only slower along the route (never a swerve
        # into the crop) or, in the headland, away from the field or, once the
        # body is clear of the crop, sideways along it; elsewhere the whole disc
        if not self._in_rows():
            return np.vstack([pref[None, :], self.disc, np.zeros((1, 2))])
        along = [route[None, :], self.steps * route, np.zeros((1, 2))]
        out = -self.s if self.s < 0 else self.s - self.plm.length   # mm beyond the field
        if self.path_type != WORKING and out > 0:
            away = -1.0 if self.s < 0 else 1.0
            if out > self.cfg.radius:
                # the body is clear of the crop: sideways or away keeps it so
                along.append(self.disc[self.disc[:, 0] * away >= -1e-9])
            else:
                along.append(self.steps * np.array([away * self.cfg.speed / 1000.0, 0.0]))
        return np.vstack(along)

    def _dance_cost(self, cand, pref):
        # Sampled RVO left alone "dances": each tick both robots flip to the
        # other side, and a body that turns in place before it drives never
        # gets anywhere. Turning away from the last velocity costs, and of two
        # equal sides the right one wins, so two robots meeting head-on both
        # pass on the right. v_pref itself costs nothing: unconstrained, the
        # robot follows its route even where the route turns back.
        speed = np.linalg.norm(cand, axis=1)
        cost = np.zeros(len(cand))
        m = float(np.linalg.norm(self.last_v))
        if m > 1e-6:
            cos = (cand @ self.last_v) / (speed * m + 1e-9)
            cost += self.turn_cost * (1.0 - cos) * (speed > 1e-6)
        p = float(np.linalg.norm(pref))
        if p > 1e-6:
            left = (pref[0] * cand[:, 1] - pref[1] * cand[:, 0]) / p
            cost += self.keep_right * np.maximum(0.0, left)
        cost[np.all(np.abs(cand - pref) < 1e-9, axis=1)] = 0.0
        return cost


def time_to_collision(p, v, r):
    """Time until |p - v t| < r for relative positions p and velocities v
    (arrays broadcast over the last axis, which holds x, y); inf if never.
    Already closer than r: 0 if v closes in further, else inf (moving apart
    is how to get out)."""
    a = (v * v).sum(-1)
    b = (p * v).sum(-1)
    c = (p * p).sum(-1) - r * r
    disc = b * b - a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (b - np.sqrt(np.maximum(disc, 0.0))) / a
    t = np.where((disc > 0) & (a > 1e-12) & (t >= 0), t, np.inf)
    return np.where(c <= 0, np.where(b > 0, 0.0, np.inf), t)
