# Global path (Algorithm 2), deferral (Eq. 34) and transition segments.
# Runs under CPython and MicroPython.
#
# The paper's worked examples are rebuilt as it prints them (Xu et al. 2024,
# Section 3.2 and 4.3-4.4.1): Figure 3A's ten targets (Eq. 27, 28, 31), the
# four robots' plans on the 35-target field (Eq. 42-45) and the two re-plans
# (Eq. 46-47, Eq. 48). The paper names its targets but gives no coordinates:
# here each sits in its row at a place that gives the paper's order.
from firmware.field import PointLineMap
from firmware.plan import (A_TO_B, B_TO_A, LocalPath, global_path, garage_path,
                           defer_row, resume_path, route, transition, WP_LANE, WP_ENTRY, WP_SPRAY,
                           WP_EXIT, WP_OUT, WP_GARAGE, SIDE_A, SIDE_B)


def paper():
    return PointLineMap((0, -9000), (16000, -9000), 1000, 19)


def y(j):
    return -9000 + (j - 1) * 1000


# Targets on the rows of Figure 3A as a detector reports them (unordered,
# a little off the row lines).
FIG3A = [(9000, y(5) + 120), (2000, y(1)), (13000, y(12) - 300), (4000, y(3)),
         (11000, y(1) + 80), (3000, y(16)), (7000, y(6) - 150), (12000, y(3) + 40),
         (1500, y(5)), (6000, y(12)), (14000, y(16) + 200), (5500, y(1) - 60)]


def rows(paths):
    return [p.row for p in paths]


def dirs(paths):
    return [p.direction for p in paths]


def test_global_path_of_targets_off_their_rows():
    # As Eq. 28 -> 31 for twelve detections a little off the row lines:
    # nearest rows, sorted, alternating directions, targets ordered along
    # each direction.
    gp = global_path(paper(), FIG3A)
    assert rows(gp) == [1, 3, 5, 6, 12, 16]
    assert dirs(gp) == [A_TO_B, B_TO_A, A_TO_B, B_TO_A, A_TO_B, B_TO_A]
    assert gp[0].targets == [(2000, y(1)), (5500, y(1) - 60), (11000, y(1) + 80)]
    assert gp[1].targets == [(12000, y(3) + 40), (4000, y(3))]
    assert gp[2].targets == [(1500, y(5)), (9000, y(5) + 120)]
    assert gp[3].targets == [(7000, y(6) - 150)]
    assert gp[4].targets == [(6000, y(12)), (13000, y(12) - 300)]
    assert gp[5].targets == [(14000, y(16) + 200), (3000, y(16))]


def test_first_direction_b_to_a():
    gp = global_path(paper(), FIG3A, B_TO_A)
    assert dirs(gp) == [B_TO_A, A_TO_B, B_TO_A, A_TO_B, B_TO_A, A_TO_B]
    assert gp[0].targets == [(11000, y(1) + 80), (5500, y(1) - 60), (2000, y(1))]


def test_defer_a_row():
    # Eq. 34 on targets a little off their rows: the robot has done rows 1
    # and 3 and finds row 5 taken (type 1): row 5 goes to the end, rows after
    # it re-alternate from row 3's B->A.
    gp = global_path(paper(), FIG3A)
    re = defer_row(gp, 2)
    assert rows(re) == [1, 3, 6, 12, 16, 5]
    assert dirs(re) == [A_TO_B, B_TO_A, A_TO_B, B_TO_A, A_TO_B, B_TO_A]
    assert re[2].targets == [(7000, y(6) - 150)]                  # now A->B
    assert re[3].targets == [(13000, y(12) - 300), (6000, y(12))]  # now B->A
    assert re[4].targets == [(3000, y(16)), (14000, y(16) + 200)]  # now A->B
    assert re[5].targets == [(9000, y(5) + 120), (1500, y(5))]     # now B->A
    # the input is left as it was
    assert rows(gp) == [1, 3, 5, 6, 12, 16]
    assert gp[3].direction == B_TO_A and gp[3].targets == [(7000, y(6) - 150)]


def test_defer_again():
    # In the re-planned path, row 12 is taken too when the robot leaves
    # row 6: it goes behind row 5, directions still continuous.
    re = defer_row(defer_row(global_path(paper(), FIG3A), 2), 3)
    assert rows(re) == [1, 3, 6, 16, 5, 12]
    assert dirs(re) == [A_TO_B, B_TO_A, A_TO_B, B_TO_A, A_TO_B, B_TO_A]
    assert re[3].targets == [(14000, y(16) + 200), (3000, y(16))]
    assert re[4].targets == [(1500, y(5)), (9000, y(5) + 120)]
    assert re[5].targets == [(13000, y(12) - 300), (6000, y(12))]


def test_defer_first_and_last():
    gp = global_path(paper(), FIG3A)
    re = defer_row(gp, 0)
    assert rows(re) == [3, 5, 6, 12, 16, 1]
    assert dirs(re) == [A_TO_B, B_TO_A, A_TO_B, B_TO_A, A_TO_B, B_TO_A]
    re = defer_row(gp, 5)
    assert rows(re) == rows(gp) and dirs(re) == dirs(gp)
    assert rows(defer_row(gp, 9)) == rows(gp)


def test_empty_and_single():
    assert global_path(paper(), []) == []
    gp = global_path(paper(), [(8000, y(19))])
    assert rows(gp) == [19] and gp[0].direction == A_TO_B


def test_transition_same_side_and_round_the_field():
    plm = paper()
    # from the A lane at row 3 to row 9 on side A: along the lane
    assert transition(plm, -500, 2000, SIDE_A, 8000, 500) == [(-500, 2000), (-500, 8000)]
    # from side A at row 17 to side B at row 15: round the far end (t = 19 m)
    assert transition(plm, -500, 16000, SIDE_B, 14000, 500) == [
        (-500, 16000), (-500, 19000), (16500, 19000), (16500, 14000)]
    # from side A at row 2 to side B: round the near end (t = -1 m)
    assert transition(plm, -2500, 1000, SIDE_B, 3000, 500) == [
        (-500, 1000), (-500, -1000), (16500, -1000), (16500, 3000)]


def test_route_from_garage_and_back():
    plm = paper()
    gp = global_path(plm, [(3000, y(1)), (12000, y(3)), (5000, y(3))])
    wps = route(plm, gp, (-2500, 9000), (-2500, 9000), 500)
    kinds = [w[2] for w in wps]
    assert kinds == [WP_LANE, WP_LANE, WP_ENTRY, WP_SPRAY, WP_EXIT, WP_OUT,
                     WP_LANE, WP_LANE, WP_ENTRY, WP_SPRAY, WP_SPRAY, WP_EXIT,
                     WP_OUT, WP_LANE, WP_LANE, WP_GARAGE]
    pts = [(w[0], w[1]) for w in wps]
    assert pts == [(-500, 9000), (-500, 0), (0, 0), (3000, 0), (16000, 0), (16500, 0),
                   (16500, 0), (16500, 2000), (16000, 2000), (12000, 2000),
                   (5000, 2000), (0, 2000), (-500, 2000),
                   (-500, 2000), (-500, 9000), (-2500, 9000)]
    assert [w[3] for w in wps] == [1, 1, 1, 1, 1, 1, 3, 3, 3, 3, 3, 3, 3, 0, 0, 0]
    # lateral moves happen only outside the rows (s < 0 or s > length)
    for a, b in zip(pts, pts[1:]):
        if a[1] != b[1]:
            assert a[0] == b[0] and (a[0] < 0 or a[0] > plm.length)


def test_local_path_repr():
    assert repr(LocalPath(3, 1, [(1, 2)])) == "LocalPath(3, 1, [(1, 2)])"



# -- the paper's own examples ---------------------------------------------------
def named(plm, points, paths):
    """Each local path as the paper writes it: (j, direction, [names])."""
    name = {}
    for k in points:
        name[points[k]] = k
    return [(lp.row, lp.direction, [name[p] for p in lp.targets]) for lp in paths]


def at(j, s_m):
    # a target on row j, s_m metres from A_j
    return (int(s_m * 1000), y(j))


# Figure 3A (Eq. 27): p1, p2 on row 1 (p1 nearer A_1), p3-p5 on row 3, p6 on
# row 5, p7 on row 6, p8, p9 on row 12, p10 on row 16.
FIG3A_PAPER = {"p1": at(1, 3), "p2": at(1, 11), "p3": at(3, 2), "p4": at(3, 7),
               "p5": at(3, 13), "p6": at(5, 9), "p7": at(6, 5), "p8": at(12, 4),
               "p9": at(12, 10), "p10": at(16, 8)}


def test_figure_3a_eq_27_28_31():
    plm = paper()
    pts = FIG3A_PAPER
    gp = global_path(plm, [pts[k] for k in ("p7", "p3", "p10", "p1", "p9", "p5", "p2",
                                             "p6", "p8", "p4")])
    # Eq. 31: r1(0->1), r3(1->0), r5(0->1), r6(1->0), r12(0->1), r16(1->0), with
    # Eq. 28's orders: r3 = {B3, p5, p4, p3, A3}
    assert named(plm, pts, gp) == [
        (1, A_TO_B, ["p1", "p2"]), (3, B_TO_A, ["p5", "p4", "p3"]), (5, A_TO_B, ["p6"]),
        (6, B_TO_A, ["p7"]), (12, A_TO_B, ["p8", "p9"]), (16, B_TO_A, ["p10"])]


# Section 4.3: the 35 targets and their owners (Eq. 42-45), each in the row
# and order the paper's plans give it. R1-R4's garages stand beside the A
# ends of rows 10, 8, 6 and 5 (Figure 6).
EQ42_45 = {
    # robot 1: r15 {A15, p11, B15}, r9 {B9, p12, A9}, r6 {A6, p17, p15, B6},
    # r4 {B4, p18, p14, A4}, r3 {A3, p13, p16, B3}
    "p11": at(15, 6), "p12": at(9, 10), "p17": at(6, 3), "p15": at(6, 12),
    "p18": at(4, 14), "p14": at(4, 5), "p13": at(3, 2), "p16": at(3, 9),
    # robot 2: r2 {A2, p29, B2}, r11 {B11, p213, A11}, r14 {A14, p211, p210, B14},
    # r15 {B15, p215, A15}, r17 {A17, p214, B17}, r19 {B19, p212, p216, A19}
    "p29": at(2, 8), "p213": at(11, 4), "p211": at(14, 2), "p210": at(14, 11),
    "p215": at(15, 13), "p214": at(17, 7), "p212": at(19, 15), "p216": at(19, 1),
    # robot 3: r1 {A1, p322, B1}, r2 {B2, p318, A2}, r4 {A4, p317, B4},
    # r7 {B7, p320, A7}, r10 {A10, p324, p319, B10}, r11 {B11, p321, A11},
    # r12 {A12, p323, B12}
    "p322": at(1, 5), "p318": at(2, 12), "p317": at(4, 9), "p320": at(7, 6),
    "p324": at(10, 3), "p319": at(10, 14), "p321": at(11, 10), "p323": at(12, 8),
    # robot 4: r3 {A3, p426, B3}, r5 {B5, p433, p432, A5}, r8 {A8, p425, B8},
    # r10 {B10, p428, A10}, r13 {A13, p427, B13}, r16 {B16, p434, A16},
    # r17 {A17, p435, p431, B17}, r18 {B18, p429, A18}
    "p426": at(3, 12), "p433": at(5, 13), "p432": at(5, 4), "p425": at(8, 10),
    "p428": at(10, 7), "p427": at(13, 5), "p434": at(16, 11), "p435": at(17, 3),
    "p431": at(17, 12), "p429": at(18, 9),
}
GARAGE_ROW = {1: 10, 2: 8, 3: 6, 4: 5}


# the paper numbers its targets across the robots: R1 p1..p8, R2 p9..p16,
# R3 p17..p24, R4 p25..p35 (Eq. 45 lists ten of R4's eleven: not p430)
NUMBERS = {1: (1, 9), 2: (9, 17), 3: (17, 25), 4: (25, 36)}


def targets_of(n):
    # robot n's targets, in an order the planner has to sort out
    lo, hi = NUMBERS[n]
    ks = ["p%d%d" % (n, i) for i in range(hi - 1, lo - 1, -1)]
    return [EQ42_45[k] for k in ks if k in EQ42_45]


def plan_of(n):
    plm = paper()
    return garage_path(plm, targets_of(n), plm.row_t(GARAGE_ROW[n]), A_TO_B)


def test_eq_42_to_45_four_robots_plans():
    plm = paper()
    assert named(plm, EQ42_45, plan_of(1)) == [           # Eq. 42: from the top
        (15, A_TO_B, ["p11"]), (9, B_TO_A, ["p12"]), (6, A_TO_B, ["p17", "p15"]),
        (4, B_TO_A, ["p18", "p14"]), (3, A_TO_B, ["p13", "p16"])]
    assert named(plm, EQ42_45, plan_of(2)) == [           # Eq. 43
        (2, A_TO_B, ["p29"]), (11, B_TO_A, ["p213"]), (14, A_TO_B, ["p211", "p210"]),
        (15, B_TO_A, ["p215"]), (17, A_TO_B, ["p214"]), (19, B_TO_A, ["p212", "p216"])]
    assert named(plm, EQ42_45, plan_of(3)) == [           # Eq. 44
        (1, A_TO_B, ["p322"]), (2, B_TO_A, ["p318"]), (4, A_TO_B, ["p317"]),
        (7, B_TO_A, ["p320"]), (10, A_TO_B, ["p324", "p319"]), (11, B_TO_A, ["p321"]),
        (12, A_TO_B, ["p323"])]
    assert named(plm, EQ42_45, plan_of(4)) == [           # Eq. 45
        (3, A_TO_B, ["p426"]), (5, B_TO_A, ["p433", "p432"]), (8, A_TO_B, ["p425"]),
        (10, B_TO_A, ["p428"]), (13, A_TO_B, ["p427"]), (16, B_TO_A, ["p434"]),
        (17, A_TO_B, ["p435", "p431"]), (18, B_TO_A, ["p429"])]


def test_eq_46_47_robot_3_gives_row_2_up():
    # Section 4.4.1, Figure 9: R3, done in row 1, finds R2 working row 2 the
    # other way (type 1a): r2 goes to the end (Eq. 46) and the paths after
    # r1 re-alternate (Eq. 47).
    plm = paper()
    re = defer_row(plan_of(3), 1)
    assert named(plm, EQ42_45, re) == [
        (1, A_TO_B, ["p322"]), (4, B_TO_A, ["p317"]), (7, A_TO_B, ["p320"]),
        (10, B_TO_A, ["p319", "p324"]), (11, A_TO_B, ["p321"]), (12, B_TO_A, ["p323"]),
        (2, A_TO_B, ["p318"])]


def test_eq_48_robot_2_gives_row_15_up():
    # Figure 10: R1 and R2 head for row 15 from transition paths, R1 has
    # right of way (type 1b): R2 moves r15 to the end (Eq. 48).
    plm = paper()
    re = defer_row(plan_of(2), 3)
    assert named(plm, EQ42_45, re) == [
        (2, A_TO_B, ["p29"]), (11, B_TO_A, ["p213"]), (14, A_TO_B, ["p211", "p210"]),
        (17, B_TO_A, ["p214"]), (19, A_TO_B, ["p216", "p212"]), (15, B_TO_A, ["p215"])]


def test_garage_path_starts_at_the_nearer_end():
    plm = paper()
    pts = [at(3, 4), at(15, 9), at(9, 2)]
    up = garage_path(plm, pts, plm.row_t(8), A_TO_B)      # row 8: 5 to row 3, 7 to 15
    down = garage_path(plm, pts, plm.row_t(10), A_TO_B)   # row 10: 7 to row 3, 5 to 15
    tie = garage_path(plm, pts, plm.row_t(9), A_TO_B)
    assert rows(up) == [3, 9, 15] and rows(tie) == [3, 9, 15] and rows(down) == [15, 9, 3]
    assert dirs(down) == [A_TO_B, B_TO_A, A_TO_B] == dirs(up)
    # from the B side the first row is entered B->A either way round
    assert dirs(garage_path(plm, pts, plm.row_t(12), B_TO_A)) == [B_TO_A, A_TO_B, B_TO_A]
    # resume_path is the same rule from a row
    assert rows(resume_path(plm, pts, 10, A_TO_B)) == [15, 9, 3]
