"""Deploying to a board: deploy/board/install.py builds what goes onto the
board (mission.json from the scenario, the pin map, the .mpy tree, main.py)
and the mpremote command; the freeze manifest lists the same modules; the
.mpy image runs the board tests on the unix port; native builds for the
boards' architectures."""
import json
import subprocess
import sys

import pytest

from gateway import board_image
from mpy import FW_TESTS, ROOT, unix_binary
from sim import scenario
from sim.running.configs import robot_configs

INSTALL = ROOT / "deploy" / "board" / "install.py"
ESP32 = ROOT / "deploy" / "board" / "esp32-espnow.json"
RP2040 = ROOT / "deploy" / "board" / "rp2040-sx1262.json"


def install(*args):
    return subprocess.run([sys.executable, str(INSTALL)] + [str(a) for a in args],
                          capture_output=True, text=True, timeout=120)


def test_a_dry_run_builds_everything_the_board_gets(tmp_path):
    out = tmp_path / "board"
    r = install("--board", RP2040, "--robot", 2, "--seed", 5, "--out", out,
                "--port", "/dev/ttyACM0", "--dry-run")
    assert r.returncode == 0, r.stderr
    want = robot_configs(scenario.load("paper", seed=5), "itinerary")[2]
    assert json.loads((out / "mission.json").read_text()) == want
    assert json.loads((out / "board.json").read_text()) == json.loads(RP2040.read_text())
    assert (out / "main.py").read_text() == (ROOT / "deploy/board/main.py").read_text()
    built = sorted(str(p.relative_to(out)) for p in out.rglob("*.mpy"))
    assert built == sorted(m[:-3] + ".mpy" for m in board_image.BOARD_MODULES)
    cmd = r.stdout.strip().splitlines()[-1]
    assert cmd.startswith("cd %s && " % out) and "connect /dev/ttyACM0" in cmd
    for step in ("fs cp -r firmware :", "fs cp mission.json :mission.json",
                 "fs cp board.json :board.json", "fs cp main.py :main.py",
                 "mip install lora-sx126x", "os.remove", "+ reset"):
        assert step in cmd, step
    r = install("--board", ESP32, "--robot", 0, "--out", out, "--dry-run")
    assert r.returncode == 0 and "mip install" not in r.stdout     # ESP-NOW is built in


@pytest.mark.parametrize("change, words", [
    (lambda b: b["radio"].update(kind="wifi"), "radio kind 'wifi'"),
    (lambda b: b["radio"].pop("busy"), 'radio sx1262 needs pin "busy"'),
    (lambda b: b.pop("valve"), 'no "valve" section'),
    (lambda b: b["motors"]["left"].pop("dir"), 'motors.left needs "dir"'),
    (lambda b: b.update(heading={}), "heading: give kind"),
])
def test_a_bad_pin_map_is_one_line(tmp_path, change, words):
    spec = json.loads(RP2040.read_text())
    change(spec)
    f = tmp_path / "board.json"
    f.write_text(json.dumps(spec))
    r = install("--board", f, "--robot", 0, "--out", tmp_path / "b", "--dry-run")
    assert r.returncode == 2 and words in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_bad_arguments_are_one_line(tmp_path):
    for args, words in ((["--board", tmp_path / "none.json", "--robot", 0], "none.json"),
                        (["--board", ESP32, "--robot", 9], "--robot 9: the scenario has robots"),
                        (["--board", ESP32, "--robot", 0, "--scenario", "nowhere"], "nowhere"),
                        (["--board", ESP32, "--robot", 0, "--native"], "--native needs --arch"),
                        (["--board", ESP32, "--robot", 0, "--extra", tmp_path / "x.py"],
                         "x.py: no such file")):
        r = install(*args, "--out", tmp_path / "b", "--dry-run")
        assert r.returncode == 2 and words in r.stderr, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1


def test_the_freeze_manifest_lists_the_board_modules():
    got = {}

    def package(name, files=None, base_path="."):
        got["files"] = ["%s/%s" % (name, f) for f in files]
        got["base"] = base_path

    code = (ROOT / "deploy/board/manifest.py").read_text()
    exec(compile(code, "manifest.py", "exec"),
         {"include": lambda p: None, "package": package, "require": lambda p: None})
    assert sorted(got["files"]) == sorted(board_image.BOARD_MODULES)
    assert (ROOT / "deploy/board" / got["base"] / "firmware").resolve() == ROOT / "firmware"


@pytest.mark.micropython
def test_the_mpy_image_passes_the_board_tests(tmp_path):
    # only .mpy files on the path (the tests' own helpers aside): the
    # firmware that runs is the one deploy/board/install.py installs
    board_image.build(tmp_path, modules=board_image.UNIX_MODULES
                      + ("sim/__init__.py", "sim/world/__init__.py", "sim/world/nmea.py"))
    assert not list(tmp_path.rglob("*.py"))
    r = subprocess.run([unix_binary(), "-X", "heapsize=64M", "mprun.py", "test_board_hal",
                        "test_hil"], cwd=FW_TESTS, capture_output=True, text=True,
                       env={"MICROPYPATH": "%s:%s" % (tmp_path, FW_TESTS)}, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert " 0 failed" in r.stdout, r.stdout


def test_native_builds_for_the_boards(tmp_path):
    bytecode = sum(board_image.build(tmp_path / "bc").values())
    for arch in ("xtensawin", "armv6m", "armv7m"):
        sizes = board_image.build(tmp_path / arch, arch=arch, native=True)
        assert sum(sizes.values()) > 2 * bytecode, arch
    with pytest.raises(board_image.ImageError, match="mpy-cross"):
        board_image.build(tmp_path / "bad", modules=("firmware/robot.py",), arch="pdp11")
