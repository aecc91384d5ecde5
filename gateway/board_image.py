"""What goes onto a MicroPython board: the firmware's modules, compiled to
.mpy with mpy-cross as deploy/board/install.py installs them (and as
deploy/board/manifest.py freezes them), and their sizes."""
import os
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent

# the firmware a board runs (the logic, its devices, the main loops)
BOARD_MODULES = (
    "firmware/__init__.py", "firmware/avoid.py", "firmware/claims.py", "firmware/crc.py",
    "firmware/field.py", "firmware/fixed.py", "firmware/gnss.py", "firmware/itinerary.py",
    "firmware/peers.py", "firmware/plan.py", "firmware/robot.py", "firmware/takeover.py",
    "firmware/boards/__init__.py", "firmware/boards/board_main.py", "firmware/boards/bno055.py",
    "firmware/boards/devices.py", "firmware/boards/espnow_radio.py",
    "firmware/boards/lora_radio.py", "firmware/boards/hil.py", "firmware/boards/link.py",
    "firmware/boards/memory.py", "firmware/boards/views.py",
)
# ... and on the unix port, the board on a pseudo-terminal
UNIX_MODULES = BOARD_MODULES + ("firmware/boards/unix_main.py",)

# mpy-cross -march values of the boards the README covers
ARCHS = {"esp32": "xtensawin", "rp2040": "armv6m", "stm32": "armv7emsp", "unix": "x64"}


class ImageError(Exception):
    """One line: why the image cannot be built or used."""


class Image:
    """How a MicroPython robot runs on the unix port: from the sources or,
    as on a board, from .mpy files (mpy=True), in a heap of `heap` bytes
    (MicroPython's -X heapsize: 64K, 256K, 1M). By default 256K from .mpy
    files and 512K from the sources: compiling them on the board takes
    far more room than running them (256K was at the edge: a few lines
    more in a module made robot.py's compile run out)."""

    def __init__(self, heap=None, mpy=False):
        self.default = "256K" if mpy else "512K"
        heap = heap or self.default
        if not re.fullmatch(r"[1-9][0-9]*[KM]?", str(heap)):
            raise ImageError("--board-heap %r: give a size like 64K, 256K or 1M" % heap)
        self.heap = str(heap)
        self.mpy = bool(mpy)

    def args(self):
        """The same image as `ridgelink robot` arguments."""
        a = [] if self.heap == self.default else ["--board-heap", self.heap]
        return a + (["--mpy"] if self.mpy else [])


def mpy_cross():
    exe = os.path.join(os.path.dirname(sys.executable), "mpy-cross")
    if os.path.isfile(exe) and os.access(exe, os.X_OK):
        return exe
    raise ImageError("no mpy-cross next to %s (pip install mpy-cross)" % sys.executable)


def build(out, modules=BOARD_MODULES, arch=None, native=False):
    """Compile modules into out/ (the same tree: firmware/...mpy); ->
    {module path: .mpy size in bytes}. arch: an mpy-cross -march value
    (bytecode runs on any arch; native code needs the board's); native:
    emit machine code for every function (-X emit=native)."""
    out = pathlib.Path(out)
    sizes = {}
    flags = ["-X", "emit=native"] if native else []
    if arch:
        flags.append("-march=" + arch)
    for m in modules:
        dst = out / (m[:-3] + ".mpy")
        dst.parent.mkdir(parents=True, exist_ok=True)
        # -s: tracebacks name the module's path in the repository
        r = subprocess.run([mpy_cross()] + flags + ["-s", m, "-o", str(dst), str(ROOT / m)],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise ImageError("mpy-cross %s: %s" % (m, (r.stderr or r.stdout).strip()))
        sizes[m] = dst.stat().st_size
    return sizes
