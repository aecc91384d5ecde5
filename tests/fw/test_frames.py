# MicroPython puts the call frame of a function whose locals and value stack
# need more than about 11 words on the heap (and frees it at return): the
# heap allocation tests catch that only on the paths their windows happen
# to take. A frame's size is fixed when the function is compiled, so one
# call of each function, on any path, shows it: every firmware function
# that a steady-state tick may call keeps its frame off the heap. The
# exceptions are the re-plans (they build lists anyway) and the host-side
# helpers below. Runs under MicroPython (CPython's frames are not on the
# MicroPython heap: there it only checks that the functions are found).
import gc
import sys

from firmware import avoid, claims, takeover
from firmware.robot import Firmware

IS_MP = sys.implementation.name == "micropython"

# functions and methods that re-plan, or run once at boot: they allocate
PLANNING = ("take", "give", "_heard", "_all", "_split", "_give_away", "_work_changed",
            "_mission", "_restore", "_plan_from_garage", "_unsprayed",
            "_build_route", "_locate", "_resume", "_resume_direction", "_rebuild",
            "_new_work", "_wait_home", "_turn_back", "_dead_on", "_replan_here",
            "_flip_next", "_cost_places",
            # (these end in a re-plan, or cost one when their cache is cold:
            # called here, they do)
            "_listened", "_cost_deferral", "_wait_cheaper",
            "tick", "_broadcast")   # (these go through the test world's HAL, which
#                                      allocates; tests/fw/test_alloc.py replays them
#                                      through an allocation-free one)

_SAME_ARITY = (lambda: 0, lambda a: 0, lambda a, b: 0, lambda a, b, c: 0,
               lambda a, b, c, d: 0, lambda a, b, c, d, e: 0)


def _cost(f, args):
    # heap bytes a call takes (the harness's own share included), or None
    # if these arguments do not fit it
    if not IS_MP:
        return 0
    import micropython
    gc.collect()
    t0 = micropython.mem_total()
    try:
        f(*args)
    except Exception:
        return None
    return micropython.mem_total() - t0


def _firmware():
    import test_takeover
    w, b = test_takeover.fleet()
    w.run(60, until=lambda w: False)
    return b[0].fw


def _big_frames(fw):
    big = []
    seen = 0
    modules = (("claims", claims), ("avoid", avoid), ("takeover", takeover))
    for label, mod in modules:
        for name in dir(mod):
            f = getattr(mod, name)
            if type(f).__name__ != "function" or name in PLANNING:
                continue
            for args in ((fw,), (fw, 0), (fw, 0, 0), (fw, 0, 0, 0),
                         (fw.plm, fw.me, fw.me, 700, 0)):
                c = _cost(f, args)
                if c is not None:
                    seen += 1
                    if c > _cost(_SAME_ARITY[len(args)], (0,) * len(args)):
                        big.append("%s.%s" % (label, name))
                    break
    for name in dir(Firmware):
        if name.startswith("__") or name in PLANNING:
            continue
        f = getattr(fw, name)
        if type(f).__name__ not in ("bound_method", "method"):
            continue
        for args in ((), (0,), (0, 0), (0, 0, 0)):
            c = _cost(f, args)
            if c is not None:
                seen += 1
                # (a bound method's call takes one word more)
                if c > _cost(_SAME_ARITY[len(args)], (0,) * len(args)) + 16:
                    big.append("Firmware." + name)
                break
    return big, seen


def test_tick_functions_keep_their_frames_off_the_heap():
    fw = _firmware()
    big, seen = _big_frames(fw)
    assert seen >= 120, seen
    assert not big, "call frames on the heap: " + ", ".join(big)
