# Global path (Algorithm 2), deferral (Eq. 34) and transition segments.
# Runs under CPython and MicroPython.
#
# The paper's numerical examples (Figure 3A, Eq. 27-31, 46-48) could not be
# retrieved here; these tests rebuild them from the paper's description:
# targets on rows 1, 3, 5, 6, 12 and 16 of the Section 4.2 field.
from firmware.field import PointLineMap
from firmware.plan import (A_TO_B, B_TO_A, LocalPath, global_path, defer_row,
                           route, transition, WP_LANE, WP_ENTRY, WP_SPRAY,
                           WP_EXIT, WP_OUT, WP_GARAGE, SIDE_A, SIDE_B)


def paper():
    return PointLineMap((0, -9000), (16000, -9000), 1000, 19)


def y(j):
    return -9000 + (j - 1) * 1000


# Figure 3A: targets as the detector reports them (unordered, a little off
# the row lines), Eq. 27.
FIG3A = [(9000, y(5) + 120), (2000, y(1)), (13000, y(12) - 300), (4000, y(3)),
         (11000, y(1) + 80), (3000, y(16)), (7000, y(6) - 150), (12000, y(3) + 40),
         (1500, y(5)), (6000, y(12)), (14000, y(16) + 200), (5500, y(1) - 60)]


def rows(paths):
    return [p.row for p in paths]


def dirs(paths):
    return [p.direction for p in paths]


def test_figure_3a_global_path():
    # Eq. 28 -> 31: nearest rows, sorted, alternating directions, targets
    # ordered along each direction.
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


def test_eq_46_to_47_defer_a_row():
    # Eq. 46: the robot has done rows 1 and 3 and finds row 5 taken (type 1):
    # row 5 goes to the end, rows after it re-alternate from row 3's B->A.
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


def test_eq_48_defer_again():
    # Eq. 48: in the re-planned path, row 12 is taken too when the robot
    # leaves row 6: it goes behind row 5, directions still continuous.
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

