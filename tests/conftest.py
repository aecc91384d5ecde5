import pathlib
import sys

# firmware tests import their helpers (world, fwtest) as top-level modules,
# under pytest as under MicroPython's mprun.py
sys.path.insert(0, str(pathlib.Path(__file__).parent / "fw"))
sys.path.insert(0, str(pathlib.Path(__file__).parent))


def pytest_collection_modifyitems(config, items):
    # The slow end-to-end runs first: with several workers (make test runs
    # pytest-xdist) the longest ones then do not start last.
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
