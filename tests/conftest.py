import os
import pathlib
import sys

# firmware tests import their helpers (world, fwtest) as top-level modules,
# under pytest as under MicroPython's mprun.py
sys.path.insert(0, str(pathlib.Path(__file__).parent / "fw"))
sys.path.insert(0, str(pathlib.Path(__file__).parent))

# The longest tests, in seconds as measured on this 2-core machine
# (2026-12-24, two workers): used only to order the run, longest first. A
# stale figure costs a little wall time, never a result.
LONGEST = {
    "test_coordination.py::test_thirty_two_robots_on_sixty_four_rows": 122,
    "test_coordination.py::test_eight_robots_on_the_paper_field[45]": 109,
    "test_coordination.py::test_eight_robots_on_the_paper_field[35]": 94,
    "test_fleet_inproc.py::test_fleet_runs_are_safe_and_complete": 85,
    "test_sweep.py::test_runs_csv_every_column_filled": 68,     # (its fixture: the sweep)
    "test_boards.py::test_micropython_robots_over_zenoh": 66,
    "test_coordination.py::test_eight_robots_on_the_paper_field[25]": 65,
    "test_run_verdict.py::test_chaos_end_to_end_and_replay": 57,
    "test_coordination.py::test_small_fields_are_safe_and_live": 57,
    "test_coordination.py::test_sixteen_robots_on_forty_rows": 53,
    "test_coordination.py::test_eight_robots_on_the_paper_field[15]": 51,
    "test_bench.py::test_quick_bench_is_a_bounded_part_of_the_full_one": 46,
    "test_boards.py::test_a_micropython_robot_killed_or_restarted": 45,
    "test_boards.py::test_micropython_robots_in_process": 38,
}


def _seconds(item):
    name = item.nodeid.split("/")[-1]
    for key, s in LONGEST.items():
        if name == key or name.startswith(key + "["):
            return s
    return 0


def _unit(item):
    # Tests that share a module-scoped fixture (a sweep, a bench, a run that
    # several tests read) go to one worker together: apart, each worker
    # would make the fixture again.
    defs = getattr(item, "_fixtureinfo", None)
    shared = sorted(n for n, d in (defs.name2fixturedefs.items() if defs else ())
                    if d and d[-1].scope == "module")
    return (item.nodeid.split("::")[0], tuple(shared)) if shared else item.nodeid


def pytest_collection_modifyitems(config, items):
    # The slow end-to-end runs first, the longest first, and dealt out in
    # turn to the slices pytest-xdist hands each worker at the start (it
    # gives worker k the k-th contiguous slice of this list, and an idle
    # worker later steals from the end of another's): each worker starts
    # on long runs, and none is left with a long one at the end.
    units = {}
    for it in items:
        units.setdefault(_unit(it), []).append(it)
    slow, fast = [], []
    for u in units.values():
        if any(i.get_closest_marker("slow") for i in u):
            slow.append(u)
        else:
            fast.extend(u)
    slow.sort(key=lambda u: sum(_seconds(i) for i in u), reverse=True)   # (stable)
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    if workers <= 1:
        items[:] = [i for u in slow for i in u] + fast
        return
    # (the sizes of xdist's first slices: what is left over the workers left)
    size, left = [], len(items)
    for k in range(workers):
        size.append(left // (workers - k))
        left -= size[-1]
    chunks = [[i for u in slow[k::workers] for i in u] for k in range(workers)]
    rest = iter(fast)
    for k in range(workers):
        while len(chunks[k]) < size[k]:
            nxt = next(rest, None)
            if nxt is None:
                break
            chunks[k].append(nxt)
    items[:] = [i for c in chunks for i in c] + list(rest)
