"""Fault schedules: `[[faults]]` tables in a scenario and `--fault SPEC` strings.

A fault has a kind, a start `at` (s), a `duration` (s; None = to the end of
the run), whom it hits (`robots`, default all) and the parameters of its
kind. SPEC is the same keys as one string, the kind first::

    partition at=60 duration=30 groups=0,1/2,3
    loss at=0 p=0.3 robots=1
    loss p=0.5 from=0 to=2,3          (one direction only: an asymmetric link)
    gnss_wrong at=20 duration=5 offset=0.5,-0.2 robots=2

`validate()` turns the raw tables into `Fault` objects with one-line
ScenarioErrors naming the fault and the key, like the rest of the scenario.
A Fault also carries `stats`: what its injector did (frames dropped,
sentences withheld, signals sent, ...), which the checker reports.
"""
from __future__ import annotations

import math

RADIO = ("loss", "burst", "delay", "duplicate", "corrupt", "partition", "radio_off", "range")
GNSS = ("gnss_off", "gnss_stuck", "gnss_wrong", "gnss_degraded", "gnss_noise",
        "gnss_garbage", "gnss_slow")
PROCESS = ("kill", "pause", "restart")
TRANSPORT = ("disconnect", "router_restart")
KINDS = RADIO + GNSS + PROCESS + TRANSPORT
# kinds that act on robot processes or their Zenoh links (the sim calls the
# transport for them)
ZENOH_ONLY = PROCESS + TRANSPORT
# of those, the kinds the in-process transport does too (sim/running/transport.py)
INPROC_TOO = ("kill", "pause")

COMMON = ("kind", "at", "duration", "robots")

# kind -> {key: (parser name, default)}; a default of None = required
_P = "prob"
_NN = "nonneg"
_POS = "pos"
PARAMS = {
    "loss": {"p": (_P, None), "from": ("ids", []), "to": ("ids", [])},
    "burst": {"p_gb": (_P, None), "p_bg": (_P, None), "loss_good": (_P, 0.0),
              "loss_bad": (_P, 1.0)},
    "delay": {"delay": (_NN, None), "jitter": (_NN, 0.0)},
    "duplicate": {"p": (_P, None)},
    "corrupt": {"p": (_P, None)},
    "partition": {"groups": ("groups", None)},
    "radio_off": {"direction": ("direction", "both")},
    "range": {"range": (_POS, None)},
    "gnss_off": {},
    "gnss_stuck": {},
    "gnss_wrong": {"offset": ("pair", None)},
    "gnss_degraded": {"quality": ("quality", None)},
    "gnss_noise": {"sigma": (_NN, None)},
    "gnss_garbage": {"p": (_P, None)},
    "gnss_slow": {"rate": (_POS, None)},
    "kill": {},
    "pause": {},
    "restart": {},
    "disconnect": {},
    "router_restart": {},
}
DIRECTIONS = ("tx", "rx", "both")
QUALITIES = ("float", "single", "none")
# kinds whose effect needs an end: a restart without a down time is a kill
NEEDS_DURATION = ("restart", "router_restart")
# kinds that have no duration (they happen once)
NO_DURATION = ("kill",)


class Fault:
    """One scheduled fault. Times in the run's ms; `robots` None = every robot."""

    def __init__(self, index, kind, at, duration, robots, params):
        self.index = index
        self.kind = kind
        self.at = at                  # s
        self.duration = duration      # s or None (to the end)
        self.robots = robots          # sorted list of ids, or None
        self.params = params
        self.start_ms = int(round(at * 1000))
        self.end_ms = None if duration is None else int(round((at + duration) * 1000))
        self.stats = {}
        self.started = self.ended = False

    def active(self, t_ms):
        return self.start_ms <= t_ms and (self.end_ms is None or t_ms < self.end_ms)

    def hits(self, robot):
        return self.robots is None or robot in self.robots

    def count(self, what, n=1):
        self.stats[what] = self.stats.get(what, 0) + n

    def spec(self):
        """This fault as a --fault string (parses back to an equal fault)."""
        parts = [self.kind, "at=%s" % _num(self.at)]
        if self.duration is not None:
            parts.append("duration=%s" % _num(self.duration))
        if self.robots is not None:
            parts.append("robots=%s" % ",".join(str(i) for i in self.robots))
        for k in sorted(self.params):
            v = self.params[k]
            if k in ("from", "to") and not v:
                continue
            parts.append("%s=%s" % (k, _spec_value(k, v)))
        return " ".join(parts)

    def as_dict(self):
        """The fault as given (TOML-able), plus nothing the run added."""
        d = {"kind": self.kind, "at": self.at}
        if self.duration is not None:
            d["duration"] = self.duration
        if self.robots is not None:
            d["robots"] = list(self.robots)
        for k, v in self.params.items():
            if k in ("from", "to") and not v:
                continue
            d[k] = [list(g) for g in v] if k == "groups" else (list(v) if isinstance(v, (list, tuple)) else v)
        return d

    def report(self):
        """summary.json's entry: the fault as given, its spec and what it injected."""
        d = self.as_dict()
        d["spec"] = self.spec()
        d["started"] = self.started
        d["ended"] = self.ended
        d["injected"] = dict(sorted(self.stats.items()))
        return d

    def __eq__(self, other):
        return (isinstance(other, Fault) and self.index == other.index
                and self.as_dict() == other.as_dict())

    def __hash__(self):
        return hash((self.index, self.spec()))

    def __repr__(self):
        return "Fault(%s)" % self.spec()


def _num(v):
    v = float(v)
    return ("%d" % v) if v == int(v) else repr(v)


def _spec_value(k, v):
    if k == "groups":
        return "/".join(",".join(str(i) for i in g) for g in v)
    if isinstance(v, (list, tuple)):
        return ",".join(_num(x) if isinstance(x, float) else str(x) for x in v)
    if isinstance(v, float):
        return _num(v)
    return str(v)


# ---------------------------------------------------------------- parsing SPEC

def parse_spec(spec):
    """A --fault string -> a TOML-shaped dict (values still raw); ValueError
    with a one-line reason on bad syntax."""
    words = str(spec).split()
    if not words:
        raise ValueError("empty fault (give a kind, e.g. \"loss p=0.3\")")
    d = {}
    if "=" not in words[0]:
        d["kind"] = words[0]
        words = words[1:]
    for w in words:
        if "=" not in w:
            raise ValueError("%r: expected key=value" % w)
        k, v = w.split("=", 1)
        if not k or k in d:
            raise ValueError("%r: %s" % (w, "empty key" if not k else "key given twice"))
        d[k] = _spec_raw(k, v)
    return d


def _spec_raw(k, v):
    if k == "groups":
        return [[_atom(x) for x in g.split(",") if x != ""] for g in v.split("/")]
    if k in ("robots", "from", "to", "offset") or "," in v:
        return [_atom(x) for x in v.split(",") if x != ""]
    return _atom(v)


def _atom(v):
    for cast in (int, float):
        try:
            return cast(v)
        except ValueError:
            pass
    return v


# ---------------------------------------------------------------- validation

def validate(raw_faults, count, err, label="[[faults]]"):
    """Raw fault tables -> [Fault]. `count`: robots in the run (ids 0..count-1);
    `err(where, value, why)` builds the one-line error."""
    if not isinstance(raw_faults, list):
        raise err(label, raw_faults, "must be a list of fault tables")
    return [_one(i, f, count, err, "%s[%d]" % (label, i)) for i, f in enumerate(raw_faults)]


def _one(index, f, count, err, where):
    if not isinstance(f, dict):
        raise err(where, f, "must be a table with kind = ...")
    kind = f.get("kind")
    if kind not in KINDS:
        raise err(where + " kind", kind, "unknown fault kind (known: %s)" % ", ".join(KINDS))
    where = "%s (%s)" % (where, kind)
    spec = PARAMS[kind]
    for k in f:
        if k not in COMMON and k not in spec:
            known = ", ".join(list(COMMON) + list(spec))
            raise err(where + " " + k, f[k], "unknown key for %s (known: %s)" % (kind, known))
    at = _nonneg(f.get("at", 0.0), err, where + " at")
    duration = f.get("duration")
    if duration is not None:
        if kind in NO_DURATION:
            raise err(where + " duration", duration, "a %s happens once: give no duration" % kind)
        duration = _nonneg(duration, err, where + " duration")
        if duration <= 0:
            raise err(where + " duration", duration, "must be > 0 (leave it out: to the end)")
    elif kind in NEEDS_DURATION:
        raise err(where + " duration", None, "a %s needs a duration (the time down)" % kind)
    robots = f.get("robots")
    if robots is not None:
        robots = _ids(robots, count, err, where + " robots")
        if not robots:
            raise err(where + " robots", robots, "must name at least one robot")
    params = {}
    for k, (kind_of, default) in spec.items():
        if k not in f:
            if default is None:
                raise err(where + " " + k, None, "missing (a %s needs %s)" % (kind, k))
            params[k] = list(default) if isinstance(default, list) else default
            continue
        v = f[k]
        w = where + " " + k
        if kind_of == _P:
            v = _num_of(v, err, w)
            if not 0.0 <= v <= 1.0:
                raise err(w, v, "must be a probability in [0, 1]")
        elif kind_of == _NN:
            v = _nonneg(v, err, w)
        elif kind_of == _POS:
            v = _num_of(v, err, w)
            if v <= 0:
                raise err(w, v, "must be > 0")
        elif kind_of == "ids":
            v = _ids(v, count, err, w)
        elif kind_of == "pair":
            if not (isinstance(v, list) and len(v) == 2):
                raise err(w, v, "must be a pair [dx, dy] of numbers (m)")
            v = [_num_of(x, err, w) for x in v]
        elif kind_of == "direction":
            if v not in DIRECTIONS:
                raise err(w, v, "must be one of %s" % ", ".join(DIRECTIONS))
        elif kind_of == "quality":
            if v not in QUALITIES:
                raise err(w, v, "must be one of %s" % ", ".join(QUALITIES))
        elif kind_of == "groups":
            v = _groups(v, count, err, w)
        params[k] = v
    if kind == "router_restart" and robots is not None:
        raise err(where + " robots", robots, "the router serves every robot: give no robots")
    if kind == "partition" and robots is not None:
        raise err(where + " robots", robots, "a partition names its groups, not robots")
    return Fault(index, kind, at, duration, robots, params)


def _num_of(v, err, where):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise err(where, v, "must be a number")
    v = float(v)
    if not math.isfinite(v):
        raise err(where, v, "must be a finite number")
    return v


def _nonneg(v, err, where):
    v = _num_of(v, err, where)
    if v < 0:
        raise err(where, v, "must be >= 0")
    return v


def _ids(v, count, err, where):
    if isinstance(v, int) and not isinstance(v, bool):
        v = [v]
    if not isinstance(v, list) or not all(isinstance(x, int) and not isinstance(x, bool)
                                          for x in v):
        raise err(where, v, "must be a list of robot ids")
    for x in v:
        if not 0 <= x < count:
            raise err(where, v, "robot %d is not in the run (ids 0..%d)" % (x, count - 1))
    return sorted(set(v))


def _groups(v, count, err, where):
    if not (isinstance(v, list) and len(v) >= 2 and all(isinstance(g, list) for g in v)):
        raise err(where, v, "must be two or more groups of robot ids, e.g. [[0, 1], [2, 3]]")
    out = [_ids(g, count, err, where) for g in v]
    seen = set()
    for g in out:
        if not g:
            raise err(where, v, "a group is empty")
        if seen & set(g):
            raise err(where, v, "robot %d is in two groups" % sorted(seen & set(g))[0])
        seen |= set(g)
    return out


def needs_zenoh(faults):
    """The kinds in `faults` that act on robot processes over Zenoh."""
    return sorted({f.kind for f in faults if f.kind in ZENOH_ONLY})


def needs_processes(faults):
    """The kinds in `faults` that only robot processes over Zenoh can take."""
    return sorted({f.kind for f in faults if f.kind in ZENOH_ONLY and f.kind not in INPROC_TOO})
