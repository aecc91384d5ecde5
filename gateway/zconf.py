"""Zenoh session configuration shared by the sim (router) and robots (clients)."""
import json

import zenoh

_LOG = []

LEASE_MS = 1000           # a stopped or cut-off process is noticed within a second
# how a client retries its router: at open, and after it lost an established
# session (router restart, link down, lease expired); one object, see ZENOH.md
RETRY = {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 1.5}


def init_log():
    if not _LOG:
        zenoh.init_log_from_env_or("error")
        _LOG.append(True)


def config(mode, listen=(), connect=(), **extra):
    init_log()
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("listen/endpoints", json.dumps(list(listen)))
    c.insert_json5("connect/endpoints", json.dumps(list(connect)))
    # no multicast discovery: endpoints are explicit (and tests stay local)
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/delay", "0")
    for k, v in extra.items():
        c.insert_json5(k, json.dumps(v))
    return c


def router(listen):
    return config("router", listen=listen, **{"transport/link/tx/lease": LEASE_MS})


def client(connect, timeout_s):
    """A client of the router at `connect`: open waits up to timeout_s for it;
    a client that loses its router later reconnects by itself (RETRY) and
    keeps its subscribers, publishers and liveliness tokens."""
    return config("client", connect=[connect], **{
        "connect/timeout_ms": int(timeout_s * 1000),
        "connect/retry": RETRY,
        "transport/link/tx/lease": LEASE_MS,
    })


def router_from_file(path):
    """A router config from a json5 file (deploy/router.json5) and the
    endpoint local robot processes should connect to."""
    init_log()
    try:
        c = zenoh.Config.from_file(str(path))
    except (zenoh.ZError, OSError, ValueError) as e:
        raise ValueError("Zenoh config %s: %s" % (path, str(e).split(" at ")[0]))
    c.insert_json5("mode", json.dumps("router"))
    listen = json.loads(c.get_json("listen/endpoints") or "[]")
    if isinstance(listen, dict):            # per-mode form {router: [...]}
        listen = listen.get("router", [])
    if not listen:
        raise ValueError("Zenoh config %s: no listen/endpoints" % path)
    local = listen[0].replace("0.0.0.0", "127.0.0.1").replace("[::]", "[::1]")
    return c, local
