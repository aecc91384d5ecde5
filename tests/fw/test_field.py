# Point-line map (Algorithm 1). Runs under CPython and MicroPython.
from firmware.field import PointLineMap
from firmware.fixed import mulq, hypot, isqrt, scale
from fwtest import raises


def test_paper_map_section_4_2():
    # Eq. 41 as the paper's field gives it: A1 = (0, -9 m), B1 = (16 m, -9 m),
    # D = 1 m, 19 working paths: row j is y = -9 + (j - 1) m from x = 0 to 16 m.
    plm = PointLineMap((0, -9000), (16000, -9000), 1000, 19)
    assert plm.rows == 19
    assert plm.length == 16000
    for j in range(1, 20):
        assert plm.endpoints(j) == (0, -9000 + (j - 1) * 1000, 16000, -9000 + (j - 1) * 1000)
    assert plm.nearest_row(5000, -9000) == 1
    assert plm.nearest_row(5000, -8501) == 1
    assert plm.nearest_row(5000, -8499) == 2
    assert plm.nearest_row(5000, 9000) == 19
    assert plm.nearest_row(5000, 50000) == 19     # clamped to the field
    assert plm.nearest_row(5000, -50000) == 1
    assert plm.along(7, 4321, -2900) == 4321
    assert plm.offset(7, 4321, -2900) == 100
    assert plm.offset(7, 4321, -3100) == -100


def test_vertical_baseline():
    # Rows parallel to the y axis break slope/intercept; not here.
    plm = PointLineMap((1000, 0), (1000, 20000), 750, 5)
    assert plm.endpoints(1) == (1000, 0, 1000, 20000)
    # left of "north" is west: row 2 is 750 mm west of row 1
    assert plm.endpoints(2) == (250, 0, 250, 20000)
    assert plm.nearest_row(-1000, 5000) == 4
    assert plm.along(3, -500, 5000) == 5000
    assert plm.offset(3, -400, 5000) == -100     # east of row 3


def test_reverse_baseline_puts_rows_on_the_other_side():
    plm = PointLineMap((16000, 0), (0, 0), 1000, 3)
    assert plm.endpoints(2) == (16000, -1000, 0, -1000)


def _check_rotated(deg_x, deg_y, length, spacing):
    plm = PointLineMap((3000, -2000), (3000 + deg_x, -2000 + deg_y), spacing, 10)
    assert abs(plm.length - length) <= 1
    for j in range(1, 11):
        ax, ay, bx, by = plm.endpoints(j)
        # every endpoint lies on its own row, at the row's ends
        assert plm.nearest_row(ax, ay) == j
        assert abs(plm.offset(j, ax, ay)) <= 2
        assert abs(plm.offset(j, bx, by)) <= 2
        assert abs(plm.along(j, ax, ay)) <= 2
        assert abs(plm.along(j, bx, by) - plm.length) <= 2
        # rows are parallel and `spacing` apart
        d = hypot(ax - plm.endpoints(1)[0], ay - plm.endpoints(1)[1])
        assert abs(d - (j - 1) * spacing) <= 3


def test_rotated_30_degrees():
    # cos 30 = 0.8660254, sin 30 = 0.5, |AB| = 20 m
    _check_rotated(17321, 10000, 20000, 1000)


def test_rotated_137_degrees():
    # cos 137 = -0.7313537, sin 137 = 0.6819984, |AB| = 12 m
    _check_rotated(-8776, 8184, 12000, 900)


def test_world_field_round_trip():
    plm = PointLineMap((-500, 700), (9100, 5600), 800, 12)
    for p in ((0, 0), (12345, -6789), (-40000, 25000), (60000000, -30000000)):
        s = plm.s_of(p[0], p[1])
        t = plm.t_of(p[0], p[1])
        # Q20 rotation: exact to 2 mm near the field, then ~1 mm per km
        tol = 2 + (abs(p[0]) + abs(p[1])) // 1000000
        assert abs(plm.x_of(s, t) - p[0]) <= tol
        assert abs(plm.y_of(s, t) - p[1]) <= tol


def test_kilometre_rows():
    plm = PointLineMap((0, 0), (1000000, 1000000), 1000, 200)
    assert abs(plm.length - 1414214) <= 1
    ax, ay, bx, by = plm.endpoints(200)
    assert abs(plm.offset(200, bx, by)) <= 2
    assert abs(plm.along(200, bx, by) - plm.length) <= 2


def test_bad_maps_are_refused_at_construction():
    assert raises(ValueError, PointLineMap, (0, 0), (0, 0), 1000, 3)
    assert raises(ValueError, PointLineMap, (0, 0), (10, 0), 0, 3)
    assert raises(ValueError, PointLineMap, (0, 0), (10, 0), 1000, 0)


def test_fixed_point_helpers():
    assert mulq(1000, 1 << 20) == 1000
    assert mulq(-1000, 1 << 19) == -500
    assert mulq((1 << 27) - 1, -(1 << 20)) == -((1 << 27) - 1)
    assert mulq(3, 349525) == 1              # 3 * 1/3, rounded
    # exact on both sides of the short path's edge (|a| < 523776)
    for a in (523775, 523776, 523777, -523775, -523776, -523777, 524287, -524288):
        for q in (1 << 20, -(1 << 20), 349525, -777777, 1):
            assert mulq(a, q) == (a * q + (1 << 19)) >> 20, (a, q)
    assert isqrt(0) == 0 and isqrt(15) == 3 and isqrt(16) == 4
    assert isqrt((1 << 30) - 1) == 32767
    assert hypot(3000, 4000) == 5000
    assert abs(hypot(300000000, 400000000) - 500000000) < 1 << 15
    assert scale(500, 3, 5) == 300
    assert scale(500, -3000000, 5000000) == -300
