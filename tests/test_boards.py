"""Hardware in the loop: the serial link's two sides agree (the board's
allocation-free codec against the host's cobs + msgpack), damaged frames are
dropped and counted on the host too, and robots run as the unix-port
MicroPython behind the link (pseudo-terminals) give the same run as CPython
robots, in process and over Zenoh, with a kill and a restart among them."""
import os
import random
import subprocess

import pytest

from firmware.boards import link
from gateway import serial_link
from runs import pid_alive, ridgelink, summary


def board_frame(message):
    # the board's way: msgpack written in place, then framed
    w = link.Writer(8192)
    w.start()
    w.array(len(message))
    for v in message:
        if isinstance(v, bytes):
            w.bin(v, len(v))
        elif isinstance(v, list):
            w.array(len(v))
            for x in v:
                w.int(x)
        else:
            w.int(v)
    assert w.ok
    out = bytearray(9000)
    return bytes(out[0:link.frame_into(w.buf, w.n, out)])


def messages(rng, n):
    for _ in range(n):
        yield ([link.CMD, rng.randrange(1 << 20), rng.randrange(-500, 501), rng.randrange(-500, 501),
                rng.randrange(2), rng.randrange(9), rng.randrange(1 << 16),
                [rng.randrange(-(2 ** 30) + 1, 2 ** 30) for _ in range(rng.randrange(30))]]
               + [rng.randbytes(rng.randrange(0, 300)) for _ in range(rng.randrange(4))])


def test_board_frames_decode_on_the_host_and_back():
    rng = random.Random(1)
    host = serial_link.Deframer()
    board = link.Deframer(9000)
    for m in messages(rng, 500):
        f = board_frame(m)
        assert host.feed(f) == [m]
        g = serial_link.frame(m)            # the host's way, read by the board
        i = board.take(g, 0, len(g))
        assert i == len(g) and board.ready
        v, ok = link.unpack(board.frame, board.ready)
        assert ok and v == m
    assert host.bad == 0 and board.bad == 0


def test_host_drops_and_counts_damaged_frames():
    rng = random.Random(2)
    host = serial_link.Deframer()
    good = 0
    wire = bytearray()
    for k, m in enumerate(messages(rng, 10000)):
        f = bytearray(serial_link.frame(m))
        how = rng.randrange(6)              # 4, 5: untouched
        if how == 0:
            for _ in range(rng.randrange(1, 4)):
                f[rng.randrange(len(f) - 1)] ^= 1 << rng.randrange(8)
        elif how == 1:
            f = f[:rng.randrange(len(f) - 1)] + b"\x00"
        elif how == 2:
            j = rng.randrange(len(f) - 1)
            del f[j:j + rng.randrange(1, 4)]
        elif how == 3:
            f = f[:-1]                          # runs into the next one
        wire += f
    chunks = sum(1 for c in bytes(wire).split(b"\x00")[:-1] if c)
    for i in range(0, len(wire), 997):          # reads of any size
        good += len(host.feed(bytes(wire[i:i + 997])))
    assert good + host.bad == chunks
    assert host.bad > 5000 and good >= 1500
    # noise without a delimiter does not grow the buffer without bound
    host.feed(bytes(rng.randrange(1, 256) for _ in range(20000)))
    assert len(host.pending) <= host.max and host.bad > 5000


def same_run(a, b):
    return (a / "trajectory.csv").read_bytes() == (b / "trajectory.csv").read_bytes()


def test_micropython_robots_in_process(tmp_path):
    args = ("run", "paper", "--targets", "12", "--seed", "4", "--transport", "inproc", "--quiet")
    r = ridgelink(*args, "--out", tmp_path / "cp")
    assert r.returncode == 0, r.stdout + r.stderr
    r = ridgelink(*args, "--micropython", "1,3", "--out", tmp_path / "mp")
    assert r.returncode == 0, r.stdout + r.stderr
    assert same_run(tmp_path / "cp", tmp_path / "mp")
    assert summary(tmp_path / "mp")["complete"]
    # as deployed: the firmware from .mpy files (mpy-cross)
    r = ridgelink(*args, "--micropython", "all", "--mpy", "--out", tmp_path / "mpy")
    assert r.returncode == 0, r.stdout + r.stderr
    assert same_run(tmp_path / "cp", tmp_path / "mpy")


def _boards_below(root):
    # the board processes (micropython running unix_main) among the
    # descendants of pid `root` (-ww: whole command lines, whatever COLUMNS)
    out = subprocess.run(["ps", "-ww", "-eo", "pid=,ppid=,args="], capture_output=True,
                         text=True).stdout
    kids, cmd = {}, {}
    for ln in out.splitlines():
        f = ln.split(None, 2)
        if len(f) >= 2:
            kids.setdefault(int(f[1]), []).append(int(f[0]))
            cmd[int(f[0])] = f[2] if len(f) > 2 else ""
    found, todo = set(), [root]
    while todo:
        for c in kids.get(todo.pop(), ()):
            todo.append(c)
            if "unix_main" in cmd[c] and "heapsize=" in cmd[c]:     # (not mpy-cross)
                found.add(c)
    return found


def run_with_boards(*args, timeout=600):
    """`ridgelink ARGS` as a user runs it, noting the board processes it
    starts (other test workers may run boards of their own meanwhile):
    (exit status, its output, the boards' pids)."""
    boards = set()
    r = ridgelink(*args, timeout=timeout, watch=lambda pid: boards.update(_boards_below(pid)))
    return r.returncode, r.stdout + r.stderr, boards


# (one test per set of boards, each with its own CPython run: each is a
# whole paper mission on MicroPython, so the two can run on two workers)
@pytest.mark.slow
@pytest.mark.parametrize("which,image", [("1,3", ()), ("all", ("--mpy", "--board-heap", "224K"))])
def test_micropython_robots_over_zenoh(which, image, tmp_path):
    # the CPython run in process: a Zenoh run is byte-identical to it
    # (tests/test_e2e_zenoh.py)
    r = ridgelink("run", "paper", "--transport", "inproc", "--quiet", "--out", tmp_path / "cp")
    assert r.returncode == 0, r.stdout + r.stderr
    out = tmp_path / which.replace(",", "_")
    rc, said, boards = run_with_boards("run", "paper", "--micropython", which, *image,
                                       "--quiet", "--out", out)
    assert rc == 0, said
    assert same_run(tmp_path / "cp", out), which
    s = summary(out)
    assert s["complete"] and s["verdict"]["safe"]
    assert len(boards) == (2 if which == "1,3" else 4), boards
    assert not [b for b in boards if pid_alive(b)]      # no board left running


@pytest.mark.slow
def test_a_micropython_robot_killed_or_restarted(tmp_path):
    # a killed board's gateway process goes (SIGKILL): the board sees its
    # line hang up and ends; a restarted one boots from its NVS file
    faults = ("--fault", "kill at=60 robots=1", "--fault", "restart at=100 duration=3 robots=2")
    args = ("run", "paper", "--targets", "10", "--seed", "3", "--quiet") + faults
    r = ridgelink(*args, "--out", tmp_path / "cp")
    assert r.returncode in (0, 1), r.stderr
    rc, said, boards = run_with_boards(*args, "--micropython", "all", "--out", tmp_path / "mp")
    assert rc in (0, 1), said
    assert same_run(tmp_path / "cp", tmp_path / "mp")
    s = summary(tmp_path / "mp")
    assert s["unresponsive"] == [1] and s["verdict"]["live"]
    assert os.path.getsize(tmp_path / "mp" / "robot-2.nvs") > 0
    assert len(boards) >= 4, boards                     # (the restarted one is a fifth)
    assert not [b for b in boards if pid_alive(b)]


def test_board_errors_are_one_line(tmp_path):
    bad = [(("--micropython", "7"), "no robot 7"),
           (("--micropython", "1,x"), "--micropython"),
           (("--micropython", "all", "--method", "rvo"), "CPython baseline"),
           (("--micropython", "1", "--board-heap", "6x"), "--board-heap '6x'"),
           (("--mpy",), "go with --micropython"),
           # a board that runs out of memory says so at once, in one line
           (("--micropython", "0", "--board-heap", "32K"), "MemoryError"),
           # a mission whose configuration the board's line buffer cannot take
           (("--micropython", "1", "--targets", "700"),
            "bytes on the serial link, more than a board takes (4096")]
    for extra, words in bad:
        r = ridgelink("run", "paper", "--transport", "inproc", "--out", tmp_path / "x", *extra)
        assert r.returncode == 2 and words in r.stderr and r.stderr.count("\n") == 1, r.stderr
    r = ridgelink("robot", "--id", "0", "--run", "r1", "--connect", "tcp/127.0.0.1:9",
                  "--serial", "/dev/ttyNOPE", "--timeout", "1")
    assert r.returncode == 2 and r.stderr.count("\n") == 1
