"""Global path planning (Xu et al. 2024, Algorithm 2) and row deferral (Eq. 34).

Each target belongs to its nearest working path. The targets of one row form a
local path; local paths are sorted by row and given alternating directions
(A->B, B->A, ...) so the robot drives a boustrophedon; inside a local path the
targets are ordered along the travel direction. Deferring a row (conflict
type 1) moves its local path to the end and re-alternates the directions of
the paths after it so the robot still leaves each row on the side where the
next one starts.

Planning runs at start-up and on re-plans (rare events), so it may allocate.
A robot that (re)boots away from its garage plans from where it is:
resume_path orders the rows left, row_exit finishes the row it stands in.
"""
from firmware.fixed import hypot, ms_at, scale

A_TO_B = 0
B_TO_A = 1


class LocalPath:
    __slots__ = ("row", "direction", "targets")

    def __init__(self, row, direction, targets):
        self.row = row
        self.direction = direction
        self.targets = targets        # [(x_mm, y_mm), ...] in travel order

    def __repr__(self):
        return "LocalPath(%d, %d, %r)" % (self.row, self.direction, self.targets)


def _order(plm, path):
    # Insertion sort by the distance along the row (no key=/lambda needed,
    # and local paths are short).
    pts = path.targets
    keys = [plm.s_of(p[0], p[1]) for p in pts]
    if path.direction == B_TO_A:
        keys = [-k for k in keys]
    for i in range(1, len(pts)):
        k = keys[i]
        p = pts[i]
        j = i - 1
        while j >= 0 and keys[j] > k:
            keys[j + 1] = keys[j]
            pts[j + 1] = pts[j]
            j -= 1
        keys[j + 1] = k
        pts[j + 1] = p


def global_path(plm, targets, first_direction=A_TO_B):
    """Algorithm 2: the local paths covering `targets`, in working order."""
    by_row = {}
    for p in targets:
        p = (int(p[0]), int(p[1]))
        j = plm.nearest_row(p[0], p[1])
        if j in by_row:
            by_row[j].append(p)
        else:
            by_row[j] = [p]
    paths = []
    d = first_direction
    for j in sorted(by_row):
        lp = LocalPath(j, d, by_row[j])
        _order(plm, lp)
        paths.append(lp)
        d = 1 - d
    return paths


def defer_row(paths, k):
    """Eq. 34: paths[k] moved to the end, directions re-alternated from k.

    Returns a new list of new LocalPath objects (the input is left as it is).
    A path whose direction flips gets its targets reversed: they were ordered
    along the old direction, so that is their order along the new one.
    """
    return move_row(paths, k, len(paths) - 1)


def move_row(paths, k, p):
    """paths[k] moved to index p (p > k; the end: Eq. 34), directions
    re-alternated from k, as defer_row. (Method `adaptive` puts a deferred
    row where it lengthens the route least.)"""
    out = [LocalPath(q.row, q.direction, list(q.targets)) for q in paths]
    if k < 0 or k >= len(out):
        return out
    first = out[0].direction
    out.insert(p, out.pop(k))
    d = out[k - 1].direction if k > 0 else 1 - first
    for i in range(k, len(out)):
        d = 1 - d
        lp = out[i]
        if lp.direction != d:
            lp.direction = d
            lp.targets.reverse()
    return out


# -- transition segments and the whole route ---------------------------------
# A route is the list of waypoints (s, t, kind, row) in field coordinates (see
# firmware/field.py) that the robot drives through, built once per (re)plan.
WP_LANE = 0     # a point of a transition path in the headland lane
WP_ENTRY = 1    # the row end where a working path starts
WP_SPRAY = 2    # stop and spray (a target projected onto its row line)
WP_EXIT = 3     # the row end where a working path ends
WP_OUT = 4      # back in the lane after a row; the row is still claimed
WP_GARAGE = 5   # home

SIDE_A = 0
SIDE_B = 1


def side_of(plm, s):
    return SIDE_A if 2 * s < plm.length else SIDE_B


def beyond(plm, s):
    """How far s lies beyond the row ends on its side (< 0: between them)."""
    return -s if side_of(plm, s) == SIDE_A else s - plm.length


def lane_s(plm, side, lane):
    """s of the transition lane: `lane` mm beyond the row ends of that side."""
    return -lane if side == SIDE_A else plm.length + lane


def lane_offset(radius):
    """The lane's default distance beyond the row ends (mm): a disc and two
    thirds of a radius, so a robot on it stays clear of the row ends."""
    return radius + (2 * radius) // 3


def home_lane(lane, radius, headland, beyond):
    """Where the home lane runs (mm beyond the row ends), or 0 for none.
    Robots on their way home drive on a lane of their own a corridor and
    0.1 m further out than the lane (so the two pass a corridor apart),
    where the headland holds a disc there and every garage lies a corridor
    beyond it (`beyond`: the least distance of a garage beyond the row
    ends of its side), so that a robot homing leaves the lane traffic as
    it leaves its row, and costs no way: its garage is further out still.
    (Beyond the paper; README, "The home lane".)"""
    corridor = 2 * radius + radius // 3
    h = lane + corridor + 100
    if h + radius > headland or beyond < h + corridor:
        return 0
    return h


def entry_side(direction):
    return SIDE_A if direction == A_TO_B else SIDE_B


def transition(plm, s0, t0, side1, t1, lane, lane1=0, lane0=0):
    """Transition path from (s0, t0), outside the rows, to the lane point of
    side1 at offset t1. On the other side of the field it goes round the
    nearer end of the field (outside the first or the last row). On side1
    it runs `lane1` mm out (0: `lane`), on the side it starts on `lane0`
    (0: `lane`; on one side, `lane0` if given, else `lane1`)."""
    side0 = side_of(plm, s0)
    l0 = lane_s(plm, side0, lane0 or lane)
    if side0 == side1:
        l1 = l0 if lane0 else lane_s(plm, side1, lane1 or lane)
        return [(l1, t0), (l1, t1)]
    l1 = lane_s(plm, side1, lane1 or lane)
    below = -plm.spacing
    above = plm.rows * plm.spacing
    te = below if abs(t0 - below) + abs(t1 - below) <= abs(t0 - above) + abs(t1 - above) else above
    return [(l0, t0), (l0, te), (l1, te), (l1, t1)]


def route(plm, paths, start, garage, lane, first_row=0, home_lane=0, start_lane=0):
    """Waypoints for `paths` from field point `start` (s, t) and home to
    `garage` (s, t): [(s, t, kind, row), ...]. `first_row` is the row the
    robot is leaving (0 = none), so the first transition knows it. The way
    home runs on the lane `home_lane` mm out (0: `lane`); the first
    transition, on the side it starts on, on the lane `start_lane` mm out
    (0: `lane`; a robot standing on the home lane)."""
    out = []
    s, t = start
    for lp in paths:
        tj = plm.row_t(lp.row)
        side = entry_side(lp.direction)
        for p in transition(plm, s, t, side, tj, lane, 0, start_lane):
            out.append((p[0], p[1], WP_LANE, lp.row))
        start_lane = 0
        s_in = 0 if side == SIDE_A else plm.length
        s_out = plm.length - s_in
        out.append((s_in, tj, WP_ENTRY, lp.row))
        for p in lp.targets:
            out.append((plm.s_of(p[0], p[1]), tj, WP_SPRAY, lp.row))
        out.append((s_out, tj, WP_EXIT, lp.row))
        s = lane_s(plm, 1 - side, lane)
        t = tj
        out.append((s, t, WP_OUT, lp.row))
    gs, gt = garage
    for p in transition(plm, s, t, side_of(plm, gs), gt, lane, home_lane, start_lane):
        out.append((p[0], p[1], WP_LANE, 0))
    out.append((gs, gt, WP_GARAGE, 0))
    return out


def quarter_turns(us, ut, a, b):
    """Quarter turns in place from a leg in direction (us, ut) to one in
    direction (a, b) (unit vectors scaled to 14 bits; (0, 0): no leg
    before): 1 at a corner, 2 when the new leg points back, 0 straight on."""
    if not (us or ut):
        return 0
    dot = (a * us + b * ut) >> 14
    if dot >= 15000:
        return 0
    return 1 if dot > -15000 else 2


def route_ms(wps, s, t, speed, turn_ms):
    """Time to drive waypoints `wps` from (s, t) at `speed` mm/s, turning in
    place at each corner (`turn_ms` per quarter turn, a half turn twice
    that), in ms; without spray stops. Integer, every term within 2**30."""
    ms = 0
    us = ut = 0
    for w in wps:
        ds = w[0] - s
        dt = w[1] - t
        d = hypot(ds, dt)
        if d > 0:
            ms += ms_at(d, speed)
            a = scale(16000, ds, d)
            b = scale(16000, dt, d)
            ms += turn_ms * quarter_turns(us, ut, a, b)
            us = a
            ut = b
        s = w[0]
        t = w[1]
    return ms


# -- planning from where a rebooted robot stands --------------------------------
def garage_path(plm, targets, t, first_direction=A_TO_B):
    """Algorithm 2 for a robot whose garage (or standing place) lies at
    lateral position `t` (mm): the rows sorted by j and worked from the end
    of their range nearer to it — descending if the highest row is nearer
    than the lowest, ascending on a tie. The paper's own plans (Eq. 42-45,
    garages beside rows 5-10 of its field) do this: robot 1, beside row 10,
    works rows 15, 9, 6, 4, 3; robots 2-4 ascend from their lowest row.
    Either way round the robot drives out to one end of the range, across
    it and back from the other end (only a crossing round the field's end,
    when it finishes on the far side, can differ); starting at the nearer
    end gets it into the field sooner."""
    paths = global_path(plm, targets, first_direction)
    if paths and from_top(plm, t, paths[0].row, paths[-1].row):
        return backwards(paths, first_direction)
    return paths


def from_top(plm, t, low, high):
    """Rows low..high are worked downwards from lateral position t (mm):
    their highest end is the nearer one (garage_path's rule)."""
    return 2 * t > plm.row_t(low) + plm.row_t(high)


def backwards(paths, first_direction):
    """The same local paths worked in the opposite row order, directions
    alternating from `first_direction` (new LocalPath objects)."""
    out = []
    d = first_direction
    for i in range(len(paths) - 1, -1, -1):
        lp = paths[i]
        pts = list(lp.targets)
        if lp.direction != d:
            pts.reverse()               # ordered along the old direction
        out.append(LocalPath(lp.row, d, pts))
        d = 1 - d
    return out


def resume_path(plm, targets, row, first_direction):
    """Algorithm 2 for a robot that starts next to `row` instead of at its
    garage: garage_path from that row, so it does not first cross the field
    to the far end of its rows."""
    return garage_path(plm, targets, plm.row_t(row), first_direction)


def row_exit(plm, targets, row, s, t, direction, lane, back):
    """A robot inside `row` (between or just beyond the row ends) leaves it
    along its line, in `direction`, spraying on the way the targets of the
    row that lie ahead of it (or at most `back` mm behind: the one it was
    spraying when it stopped). -> (waypoints, sprayed on the way, the other
    targets). Every waypoint has the offset t: the robot never moves across
    the row line, only along it."""
    ahead = []
    rest = []
    for p in targets:
        if plm.nearest_row(p[0], p[1]) == row and _ahead(plm.s_of(p[0], p[1]), s,
                                                        direction, back):
            ahead.append(p)
        else:
            rest.append(p)
    lp = LocalPath(row, direction, ahead)
    _order(plm, lp)
    out = []
    for p in lp.targets:
        out.append((plm.s_of(p[0], p[1]), t, WP_SPRAY, row))
    s_out = plm.length if direction == A_TO_B else 0
    if _ahead(s_out, s, direction, 0):
        out.append((s_out, t, WP_EXIT, row))
    out.append((lane_s(plm, SIDE_B if direction == A_TO_B else SIDE_A, lane), t, WP_OUT, row))
    return out, lp.targets, rest


def row_work(plm, targets, row, s, back):
    """How many of `targets` in `row` lie ahead of s towards B and towards A
    (within `back` behind counts for both): -> (towards_b, towards_a)."""
    nb = na = 0
    for p in targets:
        if plm.nearest_row(p[0], p[1]) == row:
            sp = plm.s_of(p[0], p[1])
            if _ahead(sp, s, A_TO_B, back):
                nb += 1
            if _ahead(sp, s, B_TO_A, back):
                na += 1
    return nb, na


def _ahead(sp, s, direction, back):
    if direction == A_TO_B:
        return sp >= s - back
    return sp <= s + back
