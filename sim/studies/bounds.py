"""Lower bounds on a fleet's makespan, so a sweep can show what conflicts cost.

- **interference-free**: robot i alone in the field doing only its own
  targets, from its own garage, with its own priority (a "solo" run,
  in-process, method ``none``: alone, a robot drives the same route under
  every method, and without rules it never waits — the itinerary firmware
  would let a lane claim settle first); the fleet cannot finish before the
  slowest of those solo runs: ``max(solo_times(sc))``.
- **perfect split**: one robot doing every target (method ``single``) takes
  T1; N robots cannot share that work better than ``T1 / N``. (Not a strict
  bound — N robots start from N garages and the split changes the routes —
  but a yardstick in the paper's sense.)

Solo times depend on the scenario (field, robots, targets, seed) only, not on
the method, so :func:`solo_times` caches them per scenario within a process.
"""
from __future__ import annotations

import dataclasses
import json
import tempfile

__all__ = ["solo_scenario", "solo_time", "solo_times", "bounds", "clear_cache"]

_CACHE: dict[str, list[float]] = {}


def solo_scenario(sc, i):
    """A copy of scenario ``sc`` in which robot ``i`` is the only robot (it
    becomes index 0) and has only its own targets; its garage, priority,
    speed, radius, the field, timing, radio, GNSS and the run seed are kept."""
    r, t = sc.robots, sc.targets
    if not 0 <= i < r.count:
        raise ValueError("robot %r: not a robot index 0..%d" % (i, r.count - 1))
    pts = [tuple(p) for p, o in zip(t.points, t.owners) if o == i]
    robots = dataclasses.replace(r, count=1, priorities=[r.priorities[i]],
                                 garage=[tuple(r.garage[i])])
    targets = dataclasses.replace(t, count=len(pts), assignment="explicit",
                                  points=pts, owners=[0] * len(pts))
    return dataclasses.replace(sc, robots=robots, targets=targets, faults=[])


def solo_time(sc, i):
    """Makespan (s) of robot ``i`` alone doing its own targets, or None if
    that solo run does not finish within the scenario's max_time."""
    from sim.running.launcher import run
    with tempfile.TemporaryDirectory(prefix="ridgelink-solo-") as d:
        s = run(solo_scenario(sc, i), "none", d, transport="inproc", picture=False)
    return None if s["makespan_s"] is None else float(s["makespan_s"])


def _key(sc):
    return json.dumps(sc.to_dict(), sort_keys=True)


def solo_times(sc):
    """[solo_time(sc, i) for every robot i], cached per scenario."""
    k = _key(sc)
    if k not in _CACHE:
        _CACHE[k] = [solo_time(sc, i) for i in range(sc.robots.count)]
    return list(_CACHE[k])


def clear_cache():
    _CACHE.clear()


def bounds(sc, single_makespan, solo=None):
    """{"interference_free_s": max(solo times), "perfect_split_s": single / N}.

    ``solo``: the solo times if already known (else :func:`solo_times`).
    A value is None when what it needs did not finish."""
    solo = solo_times(sc) if solo is None else list(solo)
    n = sc.robots.count
    free = None if (not solo or any(v is None for v in solo)) else max(solo)
    split = None if single_makespan is None else float(single_makespan) / n
    return {"interference_free_s": free, "perfect_split_s": split}
