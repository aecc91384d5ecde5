"""Put a robot onto a MicroPython board (ESP32, RP2040, ...) over USB.

    python deploy/board/install.py --board deploy/board/esp32-espnow.json \\
        --robot 0 --scenario paper --port /dev/ttyUSB0

1. writes mission.json: robot N's configuration in the scenario (the same
   dict a robot process gets from the sim);
2. checks board.json (the pin map) and compiles the firmware to .mpy with
   mpy-cross (gateway/board_image.py has the module list);
3. installs with mpremote: the .mpy tree, mission.json, board.json, main.py;
   micropython-lib's LoRa driver with `mip` when the radio is a LoRa modem;
   the old non-volatile record is removed (a new mission starts afresh);
   then resets the board, which starts the robot.

--dry-run builds everything into --out and prints the mpremote command
instead of running it. Errors are one line and exit with status 2.
"""
import argparse
import json
import os
import pathlib
import shlex
import shutil
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent.parent
sys.path.insert(0, str(ROOT))

from gateway import board_image  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
RADIOS = {"espnow": None, "sx1262": "lora-sx126x", "sx1276": "lora-sx127x"}
_NEEDS = {
    "gnss": ("tx", "rx"),
    "motors": ("left", "right", "max_mm_s"),
    "valve": ("pin",),
    "heading": (),
    "radio": ("kind",),
}
_LORA_PINS = {"sx1262": ("sck", "mosi", "miso", "cs", "busy", "dio1", "reset"),
              "sx1276": ("sck", "mosi", "miso", "cs", "dio0", "reset")}


class InstallError(Exception):
    pass


def check_board(spec, name):
    """The pin map's mistakes, as one message naming the first."""
    for sec, keys in _NEEDS.items():
        if sec not in spec:
            raise InstallError("%s: no \"%s\" section" % (name, sec))
        for k in keys:
            if k not in spec[sec]:
                raise InstallError("%s: %s needs \"%s\"" % (name, sec, k))
    kind = spec["radio"]["kind"]
    if kind not in RADIOS:
        raise InstallError("%s: radio kind %r: choose %s" % (name, kind, ", ".join(RADIOS)))
    for k in _LORA_PINS.get(kind, ()):
        if k not in spec["radio"]:
            raise InstallError("%s: radio %s needs pin \"%s\"" % (name, kind, k))
    for side in ("left", "right"):
        for k in ("pwm", "dir"):
            if k not in spec["motors"][side]:
                raise InstallError("%s: motors.%s needs \"%s\"" % (name, side, k))
    h = spec["heading"]
    if h.get("kind") != "bno055" and "module" not in h:
        raise InstallError("%s: heading: give kind \"bno055\" or a \"module\" of yours "
                           "(copied with --extra)" % name)


def mission(scenario, robot, method, **overrides):
    from sim import scenario as scenario_mod
    from sim.running.configs import robot_configs
    try:
        sc = scenario_mod.load(scenario, **overrides)
        configs = robot_configs(sc, method)
    except Exception as e:
        raise InstallError("scenario %s: %s" % (scenario, e))
    if not 0 <= robot < len(configs):
        raise InstallError("--robot %d: the scenario has robots 0..%d" % (robot, len(configs) - 1))
    return configs[robot]


def prepare(args):
    """Build the board's files into args.out; -> (board spec, out folder)."""
    try:
        with open(args.board) as f:
            spec = json.load(f)
    except (OSError, ValueError) as e:
        raise InstallError("--board %s: %s" % (args.board, e))
    check_board(spec, args.board)
    out = pathlib.Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    with open(out / "mission.json", "w") as f:
        json.dump(mission(args.scenario, args.robot, args.method, robots=args.robots,
                          targets=args.targets, seed=args.seed), f)
    with open(out / "board.json", "w") as f:
        json.dump(spec, f)
    shutil.copy(HERE / "main.py", out / "main.py")
    for extra in args.extra:
        if not os.path.isfile(extra):
            raise InstallError("--extra %s: no such file" % extra)
        shutil.copy(extra, out / os.path.basename(extra))
    arch = board_image.ARCHS.get(args.arch, args.arch) if args.arch else None
    try:
        sizes = board_image.build(out, arch=arch, native=args.native)
    except board_image.ImageError as e:
        raise InstallError(str(e))
    return spec, out, sizes


def mpremote_command(spec, out, args):
    """One mpremote invocation, its commands chained with `+` (run in out)."""
    mp = os.path.join(os.path.dirname(sys.executable), "mpremote")
    cmd = [mp if os.path.exists(mp) else "mpremote", "connect", args.port]
    steps = [["fs", "cp", "-r", "firmware", ":"]]
    names = ["mission.json", "board.json", "main.py"] + [os.path.basename(e) for e in args.extra]
    for n in names:
        steps.append(["fs", "cp", n, ":" + n])
    driver = RADIOS[spec["radio"]["kind"]]
    if driver:
        steps.append(["mip", "install", driver])
    nvs = spec.get("nvs", "nvs.bin")
    steps.append(["exec", "import os; %r in os.listdir() and os.remove(%r)" % (nvs, nvs)])
    steps.append(["reset"])
    for k, s in enumerate(steps):
        cmd += (["+"] if k else []) + s
    return cmd


def main(argv=None):
    p = argparse.ArgumentParser(prog="install.py", description=__doc__.split("\n")[0])
    p.add_argument("--board", required=True, help="the board's pin map (board.json)")
    p.add_argument("--robot", type=int, required=True, help="robot id in the scenario")
    p.add_argument("--scenario", default="paper", help="scenario name or file (default paper)")
    p.add_argument("--method", default="itinerary")
    p.add_argument("--robots", type=int, help="as ridgelink run --robots")
    p.add_argument("--targets", type=int, help="as ridgelink run --targets")
    p.add_argument("--seed", type=int, help="as ridgelink run --seed")
    p.add_argument("--port", default="auto", help="serial port of the board (mpremote's)")
    p.add_argument("--arch", help="esp32, rp2040, stm32 or an mpy-cross -march value "
                                  "(needed with --native)")
    p.add_argument("--native", action="store_true",
                   help="compile to the board's machine code (faster, ~4x larger)")
    p.add_argument("--extra", action="append", default=[],
                   help="another file for the board (e.g. your heading module)")
    p.add_argument("--out", default="build/board", help="where the files are built")
    p.add_argument("--dry-run", action="store_true", help="print the mpremote command only")
    args = p.parse_args(argv)
    try:
        if args.native and not args.arch:
            raise InstallError("--native needs --arch (the board's machine code)")
        spec, out, sizes = prepare(args)
        cmd = mpremote_command(spec, out, args)
        total = sum(sizes.values())
        print("built %d modules, %d bytes of .mpy, in %s" % (len(sizes), total, out))
        if args.dry_run:
            print("cd %s && %s" % (shlex.quote(str(out)), " ".join(shlex.quote(c) for c in cmd)))
            return 0
        r = subprocess.run(cmd, cwd=out)
        if r.returncode != 0:
            raise InstallError("mpremote failed (status %d) on %s" % (r.returncode, args.port))
        print("robot %d installed on %s" % (args.robot, args.port))
        return 0
    except InstallError as e:
        sys.stderr.write("install.py: error: %s\n" % e)
        return 2


if __name__ == "__main__":
    sys.exit(main())
