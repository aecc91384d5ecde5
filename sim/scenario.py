"""Scenario files: TOML in human units (metres, seconds, degrees).

``load()`` reads a scenario file (or a shipped one by name), fills missing
sections and keys with the paper defaults, applies the ``--robots`` /
``--targets`` / ``--seed`` overrides, generates random targets, and validates
everything. Every problem is a :class:`ScenarioError` whose message is one line
naming the file, the key and the bad value, e.g.::

    paper.toml: [field] spacing = 0.0: must be > 0

Unknown sections and keys are errors (they are usually typos). Besides the
contract sections, a file may have the top-level keys ``name`` (string),
``seed`` (the run seed; default: the targets seed) and ``description``.

Geometry (DESIGN.md, Algorithm 1): working path j (1-based) is the baseline
a1->b1 shifted by (j-1)*spacing along the left-hand normal (-uy, ux) of the
unit direction u of a1->b1.
"""
from __future__ import annotations

import dataclasses
import importlib.resources
import math
import pathlib
import re
import tomllib
from dataclasses import dataclass, field as _dcfield

__all__ = [
    "ScenarioError", "Field", "Robots", "Targets", "Timing", "Radio", "Gnss",
    "Scenario", "paper_path", "builtin", "builtin_names", "load", "from_dict",
    "FIXES", "ASSIGNMENTS", "resolved_toml",
]

FIXES = ("rtk", "float", "dgps", "gps", "none")
ASSIGNMENTS = ("random", "explicit", "balanced")
BUILTINS = ("paper", "rotated", "headon", "large")
_TOL = 1e-3          # m: tolerance of "on a row line" / "inside the field"
_LANE_MARGIN = 0.2   # m: headland >= 2 * radius + this
# m: garages at least 2 * radius + this apart, so that a robot parks beside a
# parked neighbour with room for GNSS noise and its last approach
_GARAGE_MARGIN = 0.1


class ScenarioError(ValueError):
    """Bad scenario: one-line message naming the file, the key and the bad value."""


# ---------------------------------------------------------------- dataclasses

@dataclass
class Field:
    a1: tuple[float, float]
    b1: tuple[float, float]
    spacing: float
    rows: int
    headland: float
    origin: tuple[float, float]          # (lat, lon) degrees

    @property
    def length(self) -> float:
        """|a1 b1| in metres (the length of every working path)."""
        return math.hypot(self.b1[0] - self.a1[0], self.b1[1] - self.a1[1])

    @property
    def unit(self) -> tuple[float, float]:
        """Unit direction of a1 -> b1."""
        L = self.length
        return ((self.b1[0] - self.a1[0]) / L, (self.b1[1] - self.a1[1]) / L)

    @property
    def normal(self) -> tuple[float, float]:
        """Left-hand unit normal (-uy, ux): the direction in which rows are stacked."""
        ux, uy = self.unit
        return (-uy, ux)

    def row(self, j: int) -> tuple[tuple[float, float], tuple[float, float]]:
        """(A_j, B_j) of working path j (1-based), metres."""
        nx, ny = self.normal
        o = (j - 1) * self.spacing
        return ((self.a1[0] + nx * o, self.a1[1] + ny * o),
                (self.b1[0] + nx * o, self.b1[1] + ny * o))

    def local(self, x: float, y: float) -> tuple[float, float]:
        """(along, offset) of a world point: metres along a1->b1 from a1, and
        metres along the left normal from the baseline (row j lies at (j-1)*spacing)."""
        ux, uy = self.unit
        dx, dy = x - self.a1[0], y - self.a1[1]
        return (dx * ux + dy * uy, -dx * uy + dy * ux)

    def world(self, along: float, offset: float) -> tuple[float, float]:
        ux, uy = self.unit
        return (self.a1[0] + ux * along - uy * offset,
                self.a1[1] + uy * along + ux * offset)

    def nearest_row(self, x: float, y: float) -> int:
        _, off = self.local(x, y)
        return min(self.rows, max(1, int(round(off / self.spacing)) + 1))


@dataclass
class Robots:
    count: int
    priorities: list[int]
    speed: float          # m/s
    radius: float         # m
    turn_rate: float      # deg/s
    garage: list[tuple[float, float]]   # exactly `count` slots after loading
    cmd_timeout: float = 0.3            # s: the motor watchdog (a body stops on older commands)
    takeover: float = 30.0              # s: a robot silent so long has its targets taken over (0: never)
    home_lane: bool = False             # ways home on a lane of their own, where there is room
    passing_lane: bool = True           # with the home lane: a blocked way to the next row may pass on it


@dataclass
class Targets:
    count: int
    seed: int
    assignment: str       # "random" | "explicit" | "balanced" (sim/assign.py)
    points: list[tuple[float, float]] = _dcfield(default_factory=list)
    owners: list[int] = _dcfield(default_factory=list)

    def of(self, robot: int) -> list[tuple[float, float]]:
        """The points owned by one robot index."""
        return [p for p, o in zip(self.points, self.owners) if o == robot]


@dataclass
class Timing:
    tick: float           # s
    spray: float          # s per target
    safe_distance: float  # m
    max_time: float       # s of sim time before a run is stopped
    stall_time: float = 60.0  # s: no live robot moved for so long with work left -> the run ends


@dataclass
class Radio:
    loss: float           # probability per frame per receiver
    delay: float          # s
    range: float          # m, 0 = unlimited


@dataclass
class Gnss:
    rate: float           # Hz
    noise: float          # m, standard deviation
    fix: str              # one of FIXES


@dataclass
class Scenario:
    name: str
    source: str           # the path as given, or the builtin name ("paper", ...)
    field: Field
    robots: Robots
    targets: Targets
    timing: Timing
    radio: Radio
    gnss: Gnss
    seed: int
    faults: list = _dcfield(default_factory=list)   # [sim.faults.schedule.Fault]

    def to_dict(self) -> dict:
        """JSON-able dict (tuples become lists); ``from_dict`` reads it back."""
        faults = self.faults
        try:
            self.faults = []
            d = _jsonable(dataclasses.asdict(self))
        finally:
            self.faults = faults
        if faults:
            d["faults"] = [f.as_dict() for f in faults]
        else:
            d.pop("faults")
        return d

    def add_faults(self, specs, label="--fault"):
        """Append faults given as --fault SPEC strings (one-line ScenarioError)."""
        from sim.faults import schedule
        raw = []
        for spec in specs:
            try:
                raw.append(schedule.parse_spec(spec))
            except ValueError as e:
                raise ScenarioError(f"{label} {_fmt(spec)}: {e}") from None
        for k, (spec, f) in enumerate(zip(specs, raw)):
            def err(where, value, why, spec=spec):
                # "[[faults]][0] (loss) p" -> "p": the spec already names the fault
                where = re.sub(r"^\[\[faults\]\]\[\d+\]( \(\w+\))? ?", "", where) or "fault"
                return ScenarioError(f"{label} {_fmt(spec)}: {where} = {_fmt(value)}: {why}")
            fault = schedule.validate([f], self.robots.count, err)[0]
            fault.index = len(self.faults)
            self.faults.append(fault)


def _jsonable(v):
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


# ---------------------------------------------------------------- shipped files

def _scenario_dir():
    return importlib.resources.files("sim").joinpath("scenarios")


def builtin_names() -> tuple[str, ...]:
    return BUILTINS


def builtin(name: str) -> pathlib.Path:
    """Path of a shipped scenario ("paper", "rotated", "headon"; ".toml" optional)."""
    stem = str(name)
    if stem.endswith(".toml"):
        stem = stem[:-5]
    if stem not in BUILTINS:
        raise ScenarioError(
            f"{name}: unknown builtin scenario (known: {', '.join(BUILTINS)})")
    return pathlib.Path(str(_scenario_dir().joinpath(stem + ".toml")))


def paper_path() -> pathlib.Path:
    return builtin("paper")


_PAPER_CACHE: dict | None = None


def _paper_raw() -> dict:
    global _PAPER_CACHE
    if _PAPER_CACHE is None:
        _PAPER_CACHE = _read_toml(paper_path(), "paper.toml")
    return _PAPER_CACHE


def _read_toml(path: pathlib.Path, label: str) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{label}: TOML syntax error: {_one_line(e)}") from None
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{label}: not UTF-8 text: {_one_line(e)}") from None
    except OSError as e:
        raise ScenarioError(f"{label}: cannot read: {e.strerror or _one_line(e)}") from None


def _one_line(e) -> str:
    return " ".join(str(e).split())


# ---------------------------------------------------------------- the schema

# section -> allowed keys (None = no paper default; handled specially)
_SCHEMA = {
    "field": ("a1", "b1", "spacing", "rows", "headland", "origin"),
    "robots": ("count", "priorities", "speed", "radius", "turn_rate", "garage", "cmd_timeout",
               "takeover", "home_lane", "passing_lane"),
    "targets": ("count", "seed", "assignment", "points", "owners"),
    "timing": ("tick", "spray", "safe_distance", "max_time", "stall_time"),
    "radio": ("loss", "delay", "range"),
    "gnss": ("rate", "noise", "fix"),
}
_TOP_KEYS = ("name", "seed", "description", "faults")


def _fmt(v) -> str:
    if isinstance(v, bool):
        s = "true" if v else "false"
    elif isinstance(v, str):
        s = '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    elif isinstance(v, (list, tuple)):
        s = "[" + ", ".join(_fmt(x) for x in v) + "]"
    elif isinstance(v, dict):
        s = "{" + ", ".join(f"{k} = {_fmt(x)}" for k, x in v.items()) + "}"
    else:
        s = repr(v)
    s = " ".join(s.split())
    return s if len(s) <= 80 else s[:77] + "..."


class _Ctx:
    """Builds error messages for one file."""

    def __init__(self, label: str):
        self.label = label

    def err(self, section, key, value, why, via=""):
        where = f"[{section}] {key}" if section else key
        if via:
            where += f" ({via})"
        return ScenarioError(f"{self.label}: {where} = {_fmt(value)}: {why}")


def _is_num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _num(ctx, sec, key, v):
    if not _is_num(v):
        raise ctx.err(sec, key, v, "must be a number")
    v = float(v)
    if not math.isfinite(v):
        raise ctx.err(sec, key, v, "must be a finite number")
    return v


def _int(ctx, sec, key, v, via=""):
    if isinstance(v, bool) or not isinstance(v, int):
        raise ctx.err(sec, key, v, "must be an integer", via)
    return v


def _str(ctx, sec, key, v):
    if not isinstance(v, str):
        raise ctx.err(sec, key, v, "must be a string")
    return v


def _pair(ctx, sec, key, v, what="an [x, y] pair of numbers"):
    if not (isinstance(v, (list, tuple)) and len(v) == 2 and all(_is_num(c) for c in v)):
        raise ctx.err(sec, key, v, f"must be {what}")
    p = (float(v[0]), float(v[1]))
    if not all(math.isfinite(c) for c in p):
        raise ctx.err(sec, key, v, "must be finite numbers")
    return p


def _pairs(ctx, sec, key, v):
    if not isinstance(v, (list, tuple)):
        raise ctx.err(sec, key, v, "must be a list of [x, y] pairs")
    out = []
    for p in v:
        if not (isinstance(p, (list, tuple)) and len(p) == 2 and all(_is_num(c) for c in p)):
            raise ctx.err(sec, key, v, f"must be a list of [x, y] pairs (bad entry {_fmt(p)})")
        q = (float(p[0]), float(p[1]))
        if not all(math.isfinite(c) for c in q):
            raise ctx.err(sec, key, v, f"must be finite numbers (bad entry {_fmt(p)})")
        out.append(q)
    return out


# ---------------------------------------------------------------- loading

def load(path=None, *, robots=None, targets=None, seed=None, assignment=None) -> Scenario:
    """Load a scenario.

    ``path``: None (the paper scenario), a file path, or a builtin name
    ("paper", "rotated", "headon") when no such file exists.
    ``robots`` / ``targets`` / ``seed`` / ``assignment``: the CLI overrides
    ``--robots N``, ``--targets N``, ``--seed S``, ``--assignment A``.
    """
    if path is None:
        p, label, source = paper_path(), "paper.toml", "paper"
    else:
        p = pathlib.Path(path)
        if p.exists():
            label = source = str(path)
        else:
            stem = str(path)[:-5] if str(path).endswith(".toml") else str(path)
            if stem in BUILTINS and "/" not in stem and "\\" not in stem:
                p, label, source = builtin(stem), stem + ".toml", stem
            else:
                label = source = str(path)
                if not p.exists() and "/" not in str(path):
                    raise ScenarioError(
                        f"{path}: no such scenario file, and not a built-in scenario "
                        f"(built-ins: {', '.join(BUILTINS)})")
    raw = _read_toml(p, label)
    default_name = pathlib.Path(str(path)).stem if path is not None else "paper"
    return _build(raw, _Ctx(label), source, default_name,
                  robots=robots, targets=targets, seed=seed, assignment=assignment)


def from_dict(d: dict, *, source="<dict>", robots=None, targets=None, seed=None,
              assignment=None) -> Scenario:
    """Build a scenario from a TOML-shaped dict (e.g. ``Scenario.to_dict()`` output).

    Random targets are regenerated from the seed (identical to the originals)."""
    if not isinstance(d, dict):
        raise ScenarioError(f"{source}: scenario must be a table, got {_fmt(d)}")
    d = dict(d)
    src = d.pop("source", source)
    t = d.get("targets")
    if isinstance(t, dict) and t.get("assignment") in ("random", "balanced"):
        t = dict(t)
        if t.get("assignment") == "random":
            t.pop("points", None)
        t.pop("owners", None)           # (a balanced split of the points is made again)
        d["targets"] = t
    name = d.get("name", "scenario")
    return _build(d, _Ctx(str(source)), str(src), name if isinstance(name, str) else "scenario",
                  robots=robots, targets=targets, seed=seed, assignment=assignment)


def _sections(raw: dict, ctx: _Ctx) -> dict:
    """Check for unknown sections/keys; return {section: {key: value}} of what the file gives."""
    got = {}
    for k, v in raw.items():
        if k in _SCHEMA:
            if not isinstance(v, dict):
                raise ctx.err(None, k, v, "must be a [section] table")
            for kk in v:
                if kk not in _SCHEMA[k]:
                    raise ctx.err(k, kk, v[kk],
                                  f"unknown key (known: {', '.join(_SCHEMA[k])})")
            got[k] = v
        elif k in _TOP_KEYS:
            pass
        else:
            if isinstance(v, dict):
                raise ScenarioError(
                    f"{ctx.label}: [{k}]: unknown section (known: {', '.join(_SCHEMA)})")
            raise ctx.err(None, k, v, f"unknown top-level key (known: {', '.join(_TOP_KEYS)}"
                          f" and the sections {', '.join(_SCHEMA)})")
    return got


def _build(raw, ctx, source, default_name, *, robots=None, targets=None, seed=None,
           assignment=None):
    assignment_override = assignment
    got = _sections(raw, ctx)
    paper = _paper_raw()

    def val(sec, key):
        s = got.get(sec, {})
        return s[key] if key in s else paper[sec][key]

    # -- top level
    name = raw.get("name", default_name)
    name = _str(ctx, None, "name", name)
    if "description" in raw:
        _str(ctx, None, "description", raw["description"])

    # -- field
    S = "field"
    a1 = _pair(ctx, S, "a1", val(S, "a1"))
    b1 = _pair(ctx, S, "b1", val(S, "b1"))
    spacing = _num(ctx, S, "spacing", val(S, "spacing"))
    if spacing <= 0:
        raise ctx.err(S, "spacing", spacing, "must be > 0")
    if math.hypot(b1[0] - a1[0], b1[1] - a1[1]) < _TOL:
        raise ctx.err(S, "b1", list(b1), f"must differ from a1 = {_fmt(list(a1))} (rows need a direction)")
    rows = _int(ctx, S, "rows", val(S, "rows"))
    if rows < 1:
        raise ctx.err(S, "rows", rows, "must be >= 1")
    if rows > 254:
        # rows and headland lane cells go on the air as one byte each
        raise ctx.err(S, "rows", rows, "must be <= 254 (the itinerary frame's row numbers)")
    headland = _num(ctx, S, "headland", val(S, "headland"))
    if headland < 0:
        raise ctx.err(S, "headland", headland, "must be >= 0")
    origin = _pair(ctx, S, "origin", val(S, "origin"), "a [lat, lon] pair of numbers (degrees)")
    if not -89.0 < origin[0] < 89.0:
        raise ctx.err(S, "origin", list(origin), "latitude must be inside (-89, 89) degrees")
    if not -180.0 <= origin[1] <= 180.0:
        raise ctx.err(S, "origin", list(origin), "longitude must be inside [-180, 180] degrees")
    fld = Field(a1=a1, b1=b1, spacing=spacing, rows=rows, headland=headland, origin=origin)

    # -- robots
    S = "robots"
    rs = got.get(S, {})
    count = _int(ctx, S, "count", val(S, "count"))
    if count < 1:
        raise ctx.err(S, "count", count, "must be >= 1")
    if robots is not None:
        count = _int(ctx, S, "count", robots, "--robots")
        if count < 1:
            raise ctx.err(S, "count", count, "must be >= 1", "--robots")
    if "priorities" in rs:
        pr = rs["priorities"]
        if not isinstance(pr, list) or not all(
                isinstance(x, int) and not isinstance(x, bool) for x in pr):
            raise ctx.err(S, "priorities", pr, "must be a list of integers")
    else:
        pr = []
    if len(pr) == count:
        priorities = list(pr)
    elif len(pr) == 0 or robots is not None:
        priorities = list(range(count))
    elif len(pr) > count:
        raise ctx.err(S, "priorities", pr, f"has {len(pr)} entries for count = {count} robots")
    else:
        raise ctx.err(S, "priorities", pr,
                      f"has {len(pr)} entries for count = {count} robots (give {count}, or none for 0..{count - 1})")
    if any(x < 0 for x in priorities):
        raise ctx.err(S, "priorities", priorities, "must be >= 0")
    if len(set(priorities)) != len(priorities):
        raise ctx.err(S, "priorities", priorities, "must not repeat (priorities break ties)")
    speed = _num(ctx, S, "speed", val(S, "speed"))
    if speed <= 0:
        raise ctx.err(S, "speed", speed, "must be > 0")
    radius = _num(ctx, S, "radius", val(S, "radius"))
    if radius <= 0:
        raise ctx.err(S, "radius", radius, "must be > 0")
    turn_rate = _num(ctx, S, "turn_rate", val(S, "turn_rate"))
    if turn_rate <= 0:
        raise ctx.err(S, "turn_rate", turn_rate, "must be > 0")
    graw = val(S, "garage")
    garage = _pairs(ctx, S, "garage", graw)
    if not garage:
        raise ctx.err(S, "garage", graw, "must give at least one [x, y] slot")
    garage = _extend_garage(garage, count)
    L = fld.length
    half = spacing / 2.0
    span_hi = (rows - 1) * spacing + half
    for i, g in enumerate(garage):
        al, off = fld.local(*g)
        if 0.0 <= al <= L and -half <= off <= span_hi:
            raise ctx.err(S, f"garage[{i}]", list(g),
                          f"slot of robot {i} lies inside the field rows (along {al:.3f} m of {L:.3f}, "
                          f"row {fld.nearest_row(*g)}); garages must be outside the crop")
    need = 2.0 * radius + _LANE_MARGIN
    if headland < need - 1e-9:
        raise ctx.err("field", "headland", headland,
                      f"must be >= 2 * radius + {_LANE_MARGIN} = {need:g} m (robots need a lane outside the crop)")
    gap = 2.0 * radius + _GARAGE_MARGIN
    for i in range(len(garage)):
        for j in range(i):
            d = math.dist(garage[i], garage[j])
            if d < gap - 1e-9:
                raise ctx.err(S, f"garage[{i}]", list(garage[i]),
                              f"is {d:.3f} m from garage[{j}] = {_fmt(list(garage[j]))}: robots of "
                              f"radius {radius:g} m would touch (slots at least 2 * radius + "
                              f"{_GARAGE_MARGIN:g} = {gap:g} m apart)")
    cmd_timeout = _num(ctx, S, "cmd_timeout", val(S, "cmd_timeout"))
    if cmd_timeout <= 0:
        raise ctx.err(S, "cmd_timeout", cmd_timeout, "must be > 0")
    takeover = _num(ctx, S, "takeover", val(S, "takeover"))
    if takeover < 0:
        raise ctx.err(S, "takeover", takeover, "must be >= 0 (0: never take over)")
    home_lane = val(S, "home_lane")
    if not isinstance(home_lane, bool):
        raise ctx.err(S, "home_lane", home_lane, "must be true or false")
    passing_lane = val(S, "passing_lane")
    if not isinstance(passing_lane, bool):
        raise ctx.err(S, "passing_lane", passing_lane, "must be true or false")
    rob = Robots(count=count, priorities=priorities, speed=speed, radius=radius,
                 turn_rate=turn_rate, garage=garage, cmd_timeout=cmd_timeout, takeover=takeover,
                 home_lane=home_lane, passing_lane=passing_lane)

    # -- targets
    S = "targets"
    ts = got.get(S, {})
    tseed = _int(ctx, S, "seed", val(S, "seed"))
    if seed is not None:
        tseed = _int(ctx, S, "seed", seed, "--seed")
    has_points = "points" in ts
    if "assignment" in ts:
        assignment = _str(ctx, S, "assignment", ts["assignment"])
        if assignment not in ASSIGNMENTS:
            raise ctx.err(S, "assignment", assignment, f"must be one of {', '.join(ASSIGNMENTS)}")
        if assignment == "random" and has_points:
            raise ctx.err(S, "assignment", assignment,
                          "conflicts with the explicit points given (use \"explicit\" or drop points)")
        if assignment == "explicit" and not has_points:
            raise ctx.err(S, "assignment", assignment, "needs points = [[x, y], ...] and owners = [...]")
        if assignment == "balanced" and "owners" in ts:
            raise ctx.err(S, "owners", ts["owners"],
                          "conflicts with assignment = \"balanced\" (the split is computed)")
    else:
        assignment = "explicit" if has_points else "random"
    if assignment_override is not None:
        if assignment_override not in ("random", "balanced"):
            raise ScenarioError(f"--assignment {_fmt(assignment_override)}: must be random or "
                                "balanced")
        if assignment_override == "random" and has_points:
            raise ScenarioError(f"--assignment random: {ctx.label} gives its own points "
                                "(use --assignment balanced, or --targets N for random ones)")
        assignment = assignment_override
    if "owners" in ts and not has_points:
        raise ctx.err(S, "owners", ts["owners"], "given without points")
    if "count" in ts or not has_points:
        tcount = _int(ctx, S, "count", val(S, "count"))
        if tcount < 0:
            raise ctx.err(S, "count", tcount, "must be >= 0")
    else:
        tcount = None
    points: list = []
    owners: list = []
    if has_points and assignment == "balanced":
        points = _pairs(ctx, S, "points", ts["points"])
        if tcount is not None and tcount != len(points):
            raise ctx.err(S, "count", tcount, f"does not match the {len(points)} points given")
        tcount = len(points)
    elif has_points:
        points = _pairs(ctx, S, "points", ts["points"])
        if "owners" not in ts:
            raise ctx.err(S, "points", ts["points"], "needs owners = [robot index, ...] of the same length")
        ow = ts["owners"]
        if not isinstance(ow, list) or not all(
                isinstance(x, int) and not isinstance(x, bool) for x in ow):
            raise ctx.err(S, "owners", ow, "must be a list of robot indices (integers)")
        if len(ow) != len(points):
            raise ctx.err(S, "owners", ow, f"has {len(ow)} entries for {len(points)} points")
        if tcount is not None and tcount != len(points):
            raise ctx.err(S, "count", tcount, f"does not match the {len(points)} points given")
        tcount = len(points)
        owners = list(ow)
    if targets is not None:
        n = _int(ctx, S, "count", targets, "--targets")
        if n < 0:
            raise ctx.err(S, "count", n, "must be >= 0", "--targets")
        if not (assignment != "random" and has_points and n == tcount):
            tcount, points, owners = n, [], []
            has_points = False
            if assignment != "balanced":
                assignment = "random"
    if assignment == "balanced" and not has_points:
        if tcount > 0 and L <= 1.0 + 1e-9:
            raise ctx.err("field", "b1", list(b1),
                          f"rows are {L:g} m long: random targets need rows longer than 1 m")
        points, _ = _random_targets(fld, tcount, count, tseed)
    if assignment == "random":
        if tcount > 0 and L <= 1.0 + 1e-9:
            raise ctx.err("field", "b1", list(b1),
                          f"rows are {L:g} m long: random targets need rows longer than 1 m")
        points, owners = _random_targets(fld, tcount, count, tseed)
    elif assignment == "balanced":
        for i, p in enumerate(points):
            why = _outside(fld, p)
            if why:
                raise ctx.err(S, f"points[{i}]", list(p), f"target {why}")
    else:
        for i, o in enumerate(owners):
            if not 0 <= o < count:
                raise ctx.err(S, f"owners[{i}]", o,
                              f"is not a robot index 0..{count - 1} (count = {count})")
        for i, p in enumerate(points):
            why = _outside(fld, p)
            if why:
                raise ctx.err(S, f"points[{i}]", list(p), f"target {why}")
    tgt = Targets(count=tcount, seed=tseed, assignment=assignment, points=points, owners=owners)

    # -- timing
    S = "timing"
    tick = _num(ctx, S, "tick", val(S, "tick"))
    if tick <= 0:
        raise ctx.err(S, "tick", tick, "must be > 0")
    spray = _num(ctx, S, "spray", val(S, "spray"))
    if spray < 0:
        raise ctx.err(S, "spray", spray, "must be >= 0")
    safe = _num(ctx, S, "safe_distance", val(S, "safe_distance"))
    if safe <= 2.0 * radius:
        raise ctx.err(S, "safe_distance", safe,
                      f"must be > 2 * radius = {2.0 * radius:g} m (robots would touch)")
    max_time = _num(ctx, S, "max_time", val(S, "max_time"))
    if max_time <= 0:
        raise ctx.err(S, "max_time", max_time, "must be > 0")
    stall = _num(ctx, S, "stall_time", val(S, "stall_time"))
    if stall <= 0:
        raise ctx.err(S, "stall_time", stall, "must be > 0")
    if cmd_timeout < tick - 1e-9:
        raise ctx.err("robots", "cmd_timeout", cmd_timeout,
                      f"must be >= the tick ({tick:g} s): a body would stop between commands")
    tim = Timing(tick=tick, spray=spray, safe_distance=safe, max_time=max_time, stall_time=stall)

    # -- radio
    S = "radio"
    loss = _num(ctx, S, "loss", val(S, "loss"))
    if not 0.0 <= loss <= 1.0:
        raise ctx.err(S, "loss", loss, "must be a probability in [0, 1]")
    delay = _num(ctx, S, "delay", val(S, "delay"))
    if delay < 0:
        raise ctx.err(S, "delay", delay, "must be >= 0")
    rng_ = _num(ctx, S, "range", val(S, "range"))
    if rng_ < 0:
        raise ctx.err(S, "range", rng_, "must be >= 0 (0 = unlimited)")
    rad = Radio(loss=loss, delay=delay, range=rng_)

    # -- gnss
    S = "gnss"
    rate = _num(ctx, S, "rate", val(S, "rate"))
    if rate <= 0:
        raise ctx.err(S, "rate", rate, "must be > 0")
    noise = _num(ctx, S, "noise", val(S, "noise"))
    if noise < 0:
        raise ctx.err(S, "noise", noise, "must be >= 0")
    fix = _str(ctx, S, "fix", val(S, "fix"))
    if fix not in FIXES:
        raise ctx.err(S, "fix", fix, f"must be one of {', '.join(FIXES)}")
    gn = Gnss(rate=rate, noise=noise, fix=fix)

    # -- run seed
    if seed is not None:
        run_seed = tseed
    elif "seed" in raw:
        run_seed = _int(ctx, None, "seed", raw["seed"])
    else:
        run_seed = tseed

    # -- faults
    faults = []
    if "faults" in raw:
        from sim.faults import schedule

        def ferr(where, value, why):
            return ScenarioError(f"{ctx.label}: {where} = {_fmt(value)}: {why}")
        faults = schedule.validate(raw["faults"], count, ferr)

    sc = Scenario(name=name, source=source, field=fld, robots=rob, targets=tgt,
                  timing=tim, radio=rad, gnss=gn, seed=run_seed, faults=faults)
    if tgt.assignment == "balanced":
        from sim.assign import balanced_owners
        tgt.owners = balanced_owners(sc)
    return sc


def resolved_toml(sc: Scenario) -> str:
    """The scenario as TOML with every default filled in (garages, priorities,
    random targets written out as explicit points), so loading it repeats the run."""
    import json
    d = sc.to_dict()
    src = d.pop("source")
    d["targets"]["assignment"] = "explicit"
    faults = d.pop("faults", [])
    # JSON numbers, strings, booleans and arrays are TOML inline values
    v = lambda x: json.dumps(x)
    out = [f"# resolved scenario of a ridgelink run (from {src}): every value the run used;",
           "# `ridgelink run` on this file repeats the run (random targets written out)"]
    out += [f"{k} = {v(x)}" for k, x in d.items() if not isinstance(x, dict)]
    for sec, body in d.items():
        if isinstance(body, dict):
            out += ["", f"[{sec}]"] + [f"{k} = {v(x)}" for k, x in body.items()]
    for f in faults:
        out += ["", "[[faults]]"] + [f"{k} = {v(x)}" for k, x in f.items()]
    return "\n".join(out) + "\n"


def _extend_garage(garage, count):
    g = list(garage[:count])
    if len(g) >= count:
        return g
    if len(garage) >= 2:
        sx = garage[-1][0] - garage[-2][0]
        sy = garage[-1][1] - garage[-2][1]
    else:
        sx, sy = 0.0, -1.0
    lx, ly = garage[-1]
    k = 1
    while len(g) < count:
        g.append((round(lx + sx * k, 6), round(ly + sy * k, 6)))
        k += 1
    return g


def _outside(fld: Field, p) -> str:
    """'' if p lies in the field (near a row line, between the row ends), else why not."""
    al, off = fld.local(*p)
    L = fld.length
    if not (-_TOL <= al <= L + _TOL):
        return f"is {al:.3f} m along the rows, outside the row ends 0..{L:.3f} m"
    k = round(off / fld.spacing)
    k = min(fld.rows - 1, max(0, k))
    lateral = abs(off - k * fld.spacing)
    if lateral > fld.spacing / 2.0 + _TOL:
        return (f"is {off:.3f} m from row 1 across the rows, outside rows 1..{fld.rows} "
                f"(spacing {fld.spacing:g} m)")
    if lateral >= fld.spacing / 2.0 - _TOL and 0 < off < (fld.rows - 1) * fld.spacing:
        return (f"lies on the crop row halfway between working paths {k + 1} and "
                f"{k + 2 if off > k * fld.spacing else k}: its row is ambiguous "
                f"(move it towards one of them)")
    return ""


def _random_targets(fld: Field, n: int, robots: int, seed: int):
    """n targets beside the working paths, each owned by a uniformly random robot.

    Plants stand on the ridges beside the furrow a robot drives in, so a target
    is a working path drawn uniformly, a distance along it, and a lateral
    offset from its line. numpy.random.default_rng(seed): rows uniform in
    1..rows, distance along the row uniform in [0.5, L - 0.5] m rounded to the
    mm, owners uniform in 0..robots-1; the lateral offsets, uniform within
    +-0.4 * spacing (so the nearest working path is still the one drawn), come
    from their own stream default_rng([seed, 0x1A7]) (the owner draw uses no
    random bits with one robot, so a shared stream would move them). The
    points do not depend on the robot count (only the owners do), so
    --robots 1 sees the same targets. World coordinates are rounded to the mm."""
    if n <= 0:
        return [], []
    import numpy as np

    rng = np.random.default_rng(seed)
    L = fld.length
    js = rng.integers(1, fld.rows + 1, size=n)
    ds = np.round(rng.uniform(0.5, L - 0.5, size=n), 3)
    owners = rng.integers(0, robots, size=n)
    lateral = np.random.default_rng([seed, 0x1A7]).uniform(-0.4, 0.4, size=n) * fld.spacing
    pts = []
    for j, d, o in zip(js.tolist(), ds.tolist(), lateral.tolist()):
        x, y = fld.world(d, (j - 1) * fld.spacing + o)
        pts.append((round(x, 3) + 0.0, round(y, 3) + 0.0))   # + 0.0: no -0.0
    return pts, [int(o) for o in owners.tolist()]
