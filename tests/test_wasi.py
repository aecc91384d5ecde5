"""The firmware tick on the 32-bit WASI MicroPython (small ints are +-2**30,
as on ESP32 / RP2040): 200 ticks with 3 peers allocate nothing and 20 more
run under heap_lock, on the paper field and on a field with 1 km rows. A
value outside the small-int range would be a heap bigint and show up here.

The guest has a ~1 MB heap and must keep its collector off (a collection
inside a function can free live objects in this build), so the inputs are
recorded on the host and replayed in the guest."""
import shutil

import pytest

import alloc_check
from mpy import ROOT, run_wasi

CODE = """
import gc
gc.disable()
sys.path.append('/input/fw')
import alloc_check
rec = alloc_check.load('/input/rec')
cfg = alloc_check.subject_config(alloc_check.%s())
fw, allocated, frames, ok, same = alloc_check.measure_replay(
    cfg, rec, *alloc_check.WINDOWS['%s'], collect=False)
print("RESULT", allocated, frames, ok, same, fw.peers.n, fw.counters.replans,
      fw.counters.frames_rx, sys.maxsize)
"""


@pytest.mark.micropython
@pytest.mark.parametrize("case", ["paper_case", "km_case"])
def test_tick_on_32bit_micropython(case, tmp_path):
    _, rec = alloc_check.record(getattr(alloc_check, case)(), sum(alloc_check.WINDOWS[case]))
    r = _run_guest(tmp_path, rec, CODE % (case, case))
    allocated, frames, ok, same, peers, replans, rx, maxsize = r
    assert maxsize == str(2**31 - 1)          # really the 32-bit build
    assert (peers, replans) == ("3", "0")
    assert int(rx) > 500
    assert same == "True"
    assert allocated == "0" and frames == "0"
    assert ok == "True"


WAIT = """
import gc
gc.disable()
sys.path.append('/input/fw')
import alloc_check, test_adaptive
rec = alloc_check.load('/input/rec')
cfg = test_adaptive.case(True, test_adaptive.WAITS)[1].fw.cfg
fw, allocated, frames, ok, same = alloc_check.measure_replay(cfg, rec, %d, %d, %d, collect=False)
print("RESULT", allocated, frames, ok, same, fw.counters.wait_1, fw.counters.replans, sys.maxsize)
"""


@pytest.mark.micropython
def test_adaptive_wait_on_32bit_micropython(tmp_path):
    # method adaptive waiting for a row (tests/fw/test_adaptive.py): the
    # ticks of the wait stay allocation-free with 32-bit small ints
    import test_adaptive
    rec, warm, n, locked = test_adaptive.wait_recording()
    allocated, frames, ok, same, waits, replans, maxsize = _run_guest(
        tmp_path, rec, WAIT % (warm, n, locked))
    assert maxsize == str(2**31 - 1)
    assert (same, waits, replans) == ("True", "1", "0")
    assert allocated == "0" and frames == "0" and ok == "True"


def _run_guest(tmp_path, rec, code):
    for d in ("firmware", "sim"):
        shutil.copytree(ROOT / d, tmp_path / d, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "tests" / "fw", tmp_path / "fw",
                    ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "rec").mkdir()
    alloc_check.save(rec, str(tmp_path / "rec"))
    r = run_wasi(code, timeout=300, root=tmp_path)
    line = [l for l in r.stdout.splitlines() if l.startswith("RESULT")]
    assert line, r.stdout + r.stderr
    return line[0].split()[1:]
