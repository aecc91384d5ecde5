# The board's main loop on the MicroPython unix port, its serial line a
# pseudo-terminal: what `ridgelink run --micropython IDS` starts for those
# robots (the gateway holds the other end, as it would a board on USB).
#
#   MICROPYPATH=<repo root> micropython firmware/boards/unix_main.py PTY ROBOT [NVS]
#
# PTY: the terminal's device (its other end raw); NVS: a file for the
# non-volatile record (a board's flash), kept across a restart. The loop
# ends when the line hangs up (the gateway went).
import select
import sys

from firmware.boards.devices import FileNvs
from firmware.boards.hil import Board


class PtyPort:
    """A terminal device as a UART: readinto returns what has arrived (0
    after a second of nothing), byte by byte as the unix port's file
    reads block until a buffer is full."""

    def __init__(self, path):
        self.f = open(path, "r+b")
        self.p = select.poll()
        self.p.register(self.f, select.POLLIN)
        self.one = bytearray(1)
        self.hup = False

    def readinto(self, buf):
        n = 0
        while n < len(buf) and self._ready(0 if n else 1000):
            self.f.readinto(self.one, 1)
            buf[n] = self.one[0]
            n += 1
        return n

    def _ready(self, ms):
        for obj, ev in self.p.ipoll(ms):
            if ev & (select.POLLHUP | select.POLLERR):
                self.hup = True
                return False
            return True
        return False

    def write(self, buf):
        try:
            self.f.write(buf)
        except OSError:
            self.hup = True     # (EIO: the gateway closed its end first)


def main(argv):
    port = PtyPort(argv[1])
    board = Board(port, int(argv[2]))
    if len(argv) > 3:
        board.hal.nvs = FileNvs(argv[3])
    board.hello()
    while not port.hup:
        if not board.poll() and board.fw is None:
            board.hello()       # nothing yet: ask again
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
