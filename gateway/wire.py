"""Bus messages between the sim and the robot processes (msgpack).

Keys (DESIGN.md contract; <run> is the run id):
  ridgelink/<run>/robot/<id>/gnss    sim -> robot  [tick, sim_ms, nmea bytes, rx_total]
  ridgelink/<run>/robot/<id>/cmd     robot -> sim  [tick, vx, vy, spray, state, tx_total, counters]
  ridgelink/<run>/radio/tx/<id>      robot -> air  one itinerary frame
  ridgelink/<run>/radio/rx/<id>      air -> robot  one itinerary frame
  ridgelink/<run>/robot/<id>/alive   liveliness token of a robot process
  ridgelink/<run>/robot/<id>/config  queryable of the sim: the robot's configuration;
                                     the query's payload is the asking process's
                                     nonce: one process per id, others get an error reply
  ridgelink/<run>/ctl                sim -> robots {"op": "end"} when the run is over
  ridgelink/<run>/sim/alive          liveliness token of the sim

rx_total and tx_total are running counts of the radio frames sent to / by a
robot. Two subscribers of one process are dispatched independently, so a
robot waits until it holds rx_total frames before it ticks, and the sim waits
for tx_total frames before it moves the air on: no tick sees a partial inbox.
rx_total = -1 (realtime clock) means "do not wait".

Both counts stay exact across process and transport faults because nothing
is sent to a robot while it is offline (paused, cut off, reconnecting, the
router down) and it sends nothing then (it ticks only on GNSS); a restarted
robot process counts from 0 and the sim resets its books for it. Should
frames still go missing, a robot that has waited rx_wait_s says so in its
log and counts on from rx_total: one slow tick, never a stuck run.

Timestamps ride in Zenoh *attachments*, never in the payloads, so the keys
and payloads above stay as they are: a robot attaches `stamp()` (its
CLOCK_MONOTONIC in ns, 8 bytes little-endian) to every radio/tx frame; with
the realtime clock the air forwards that stamp with the frame on radio/rx,
and the receiving robot attaches to its next cmd the ages in µs of the
frames it handed to the firmware (a msgpack list of ints). Stamps compare
only between processes on one host (`ridgelink bench` measures with them).
"""
import struct
import time

import msgpack


def key(run, *parts):
    return "/".join(("ridgelink", run) + tuple(str(p) for p in parts))


def gnss_msg(tick, sim_ms, nmea, rx_total):
    return msgpack.packb([tick, sim_ms, nmea, rx_total])


def cmd_msg(tick, vx, vy, spray, state, tx_total, counters):
    return msgpack.packb([tick, vx, vy, spray, state, tx_total, list(counters)])


def end_msg():
    return msgpack.packb({"op": "end"})


def unpack(payload):
    """Decode a bus payload; None if it is not valid msgpack."""
    try:
        return msgpack.unpackb(payload)
    except (ValueError, msgpack.exceptions.ExtraData, msgpack.exceptions.UnpackException):
        return None


def stamp():
    """This process's monotonic clock, as an attachment (8 bytes)."""
    return struct.pack("<q", time.monotonic_ns())


def stamp_ns(att):
    """The ns of a stamp attachment (a Zenoh attachment or None), or None."""
    if att is None:
        return None
    b = att.to_bytes() if hasattr(att, "to_bytes") else att
    return struct.unpack("<q", b)[0] if len(b) == 8 else None
