"""Linux network namespaces for `disconnect` faults: every robot process runs
in its own namespace, joined to the root namespace (where the router
listens) by a veth pair, and a disconnect takes the robot's end down.

Addresses: robot block b gets 10.201.(b // 64).(4 * (b % 64)) / 30, the
host end .1 and the robot end .2. Blocks are handed out under a file lock
against the host ends that exist, so parallel runs never share one; names
carry the block (veth rlh<b> / rlr<b>) and the creating PID (namespace
rl-<pid>-<b>), and namespaces left by a process that is gone (a sim killed
with SIGKILL) are removed by the next run that allocates.

    reason = unavailable()          # None, or why namespaces cannot be made here
    links = Links([0, 1, 2])        # NetnsError with a one-line reason
    links.prefix(0)                 # ["ip", "netns", "exec", name]: run a command inside
    links.host_address(0)           # "10.201.0.1": where robot 0 reaches the root namespace
    links.down(0); links.up(0)
    links.close()                   # namespaces and veths gone (idempotent)
"""
import fcntl
import os
import re
import shutil
import subprocess

LOCK = "/run/lock/ridgelink-netns.lock"
NET = (10, 201)
BLOCKS = 256 * 64
_NS = re.compile(r"^rl-(\d+)-(\d+)$")
_REASON = []


class NetnsError(Exception):
    """One-line reason network namespaces could not be set up."""


def _ip(*args, check=True):
    r = subprocess.run(("ip",) + args, capture_output=True, text=True, timeout=10)
    if check and r.returncode != 0:
        raise NetnsError("ip %s: %s" % (" ".join(args), (r.stderr.strip() or "failed").splitlines()[0]))
    return r.stdout


def unavailable():
    """None when this process can create network namespaces and veth pairs,
    else the reason in one line (tried for real once, then remembered)."""
    if _REASON:
        return _REASON[0]
    if os.geteuid() != 0:
        why = "network namespaces need root (CAP_NET_ADMIN); this process runs as uid %d" % os.geteuid()
    elif shutil.which("ip") is None:
        why = "no `ip` command (iproute2) on PATH"
    else:
        why = None
        name = "rl-%d-probe" % os.getpid()
        try:
            _ip("netns", "add", name)
            _ip("-n", name, "link", "add", "rlprobe0", "type", "veth", "peer", "name", "rlprobe1")
        except (NetnsError, OSError, subprocess.TimeoutExpired) as e:
            why = "cannot create a network namespace with a veth pair: %s" % e
        finally:
            _ip("netns", "del", name, check=False)
    _REASON.append(why)
    return why


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    return True


def _address(b, host):
    return "%d.%d.%d.%d" % (NET[0], NET[1], b // 64, 4 * (b % 64) + (1 if host else 2))


def _used_blocks():
    used = set()
    for m in re.finditer(r"inet %d\.%d\.(\d+)\.(\d+)/30" % NET, _ip("-o", "-4", "addr", "show")):
        used.add(int(m.group(1)) * 64 + int(m.group(2)) // 4)
    for m in re.finditer(r"^\d+: rlh(\d+)[@:]", _ip("-o", "link", "show"), re.M):
        used.add(int(m.group(1)))
    return used


def _remove_stale():
    """Namespaces of creators that are gone (their veth pairs go with them)."""
    for line in _ip("netns", "list").splitlines():
        m = _NS.match(line.split()[0]) if line.strip() else None
        if m and not _alive(int(m.group(1))):
            _ip("netns", "del", m.group(0), check=False)


class Links:
    """One namespace and veth pair per robot id."""

    def __init__(self, ids):
        self.block = {}
        self.pid = os.getpid()
        os.makedirs(os.path.dirname(LOCK), exist_ok=True)
        with open(LOCK, "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                _remove_stale()
                free = (b for b in range(BLOCKS) if b not in _used_blocks())
                for i in ids:
                    b = next(free, None)
                    if b is None:
                        raise NetnsError("no free address block in %d.%d.0.0/16" % NET)
                    self.block[i] = b
                    self._make(i, b)
            except BaseException:
                self.close()
                raise

    def name(self, i):
        return "rl-%d-%d" % (self.pid, self.block[i])

    def _make(self, i, b):
        ns, host, peer = self.name(i), "rlh%d" % b, "rlr%d" % b
        _ip("netns", "add", ns)
        _ip("link", "add", host, "type", "veth", "peer", "name", peer, "netns", ns)
        _ip("addr", "add", _address(b, True) + "/30", "dev", host)
        _ip("link", "set", host, "up")
        _ip("-n", ns, "addr", "add", _address(b, False) + "/30", "dev", peer)
        _ip("-n", ns, "link", "set", peer, "up")
        _ip("-n", ns, "link", "set", "lo", "up")

    def host_address(self, i):
        return _address(self.block[i], True)

    def prefix(self, i):
        """The command prefix that runs a program inside robot i's namespace
        (`ip netns exec` execs it: the PID is the program's own)."""
        return ["ip", "netns", "exec", self.name(i)]

    def down(self, i):
        _ip("-n", self.name(i), "link", "set", "rlr%d" % self.block[i], "down")

    def up(self, i):
        _ip("-n", self.name(i), "link", "set", "rlr%d" % self.block[i], "up")

    def close(self):
        for i in list(self.block):
            # deleting a namespace deletes its veth end, and so the pair
            _ip("netns", "del", self.name(i), check=False)
            _ip("link", "del", "rlh%d" % self.block[i], check=False)
            del self.block[i]
