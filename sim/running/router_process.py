"""The Zenoh router as its own OS process, for runs with a `router_restart`
fault (otherwise the router lives inside the sim):

    python -m sim.running.router_process --listen tcp/127.0.0.1:7447 [--listen ...]

It prints `ready` on stdout once it listens, and runs until SIGTERM / SIGINT
or until its stdin closes (the sim that started it is gone); the session is
always closed. `RouterProcess` is the launcher's handle on it.
"""
import argparse
import os
import select
import signal
import subprocess
import sys
import time

import zenoh

from gateway import zconf

READY = "ready"


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m sim.running.router_process")
    p.add_argument("--listen", action="append", required=True, metavar="ENDPOINT")
    a = p.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    try:
        session = zenoh.open(zconf.router(a.listen))
    except zenoh.ZError as e:
        sys.stderr.write("router: cannot listen on %s: %s\n"
                         % (", ".join(a.listen), str(e).split(" at ")[0]))
        return 2
    try:
        print(READY, flush=True)
        sys.stdin.buffer.read()           # until the sim closes the pipe (or dies)
    except (KeyboardInterrupt, SystemExit):
        pass
    finally:
        session.close()
    return 0


class RouterProcess:
    """The router process of one run, started and stopped by PID."""

    def __init__(self, listen, log_path):
        self.listen = list(listen)
        self.log_path = log_path
        self.proc = None

    def start(self, timeout_s=10.0):
        """Start it and wait until it listens; RuntimeError with its reason."""
        with open(self.log_path, "ab") as log:
            args = [sys.executable, "-m", "sim.running.router_process"]
            for ep in self.listen:
                args += ["--listen", ep]
            self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         stderr=log, start_new_session=True)
        deadline = time.monotonic() + timeout_s
        line = b""
        while not line.endswith(b"\n") and time.monotonic() < deadline:
            ready, _, _ = select.select([self.proc.stdout], [], [], 0.1)
            if ready:
                c = os.read(self.proc.stdout.fileno(), 64)
                if not c:
                    break
                line += c
        if line.strip() != READY.encode():
            self.stop()
            with open(self.log_path, "rb") as f:
                tail = f.read().decode(errors="replace").strip().splitlines()
            raise RuntimeError(tail[-1] if tail else "the router process did not start")

    @property
    def pid(self):
        return self.proc.pid if self.proc is not None else None

    def kill(self):
        """SIGKILL (a router crash); -> True when it was running."""
        if self.proc is None:
            return False
        running = self.proc.poll() is None
        if running:
            self.proc.kill()
        self._reap()
        return running

    def stop(self):
        """The clean end: SIGTERM, then SIGKILL after 2 s."""
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(2.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        self._reap()

    def _reap(self):
        self.proc.wait()
        for f in (self.proc.stdin, self.proc.stdout):
            try:
                f.close()
            except OSError:
                pass
        self.proc = None


if __name__ == "__main__":
    sys.exit(main())
