# Helpers shared by firmware tests; importable by CPython (pytest) and MicroPython.
import sys

IS_MICROPYTHON = sys.implementation.name == "micropython"


def raises(exc_type, fn, *args):
    try:
        fn(*args)
    except exc_type:
        return True
    return False


class Lcg:
    # MicroPython has no portable `random`; a fixed LCG makes the fuzz
    # repeatable (the same numbers on both interpreters).
    def __init__(self, seed):
        self.s = seed

    def next(self, n):
        self.s = (self.s * 1103515245 + 12345) & 0x7fffffff
        return (self.s >> 8) % n
