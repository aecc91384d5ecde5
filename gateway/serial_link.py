"""The host side of the serial link to a board (hardware in the loop); the
board side and the protocol are in firmware/boards/link.py.

Frames are COBS (the `cobs` package) of a msgpack payload (the `msgpack`
package) plus its CRC-16/CCITT-FALSE (`binascii.crc_hqx`), each ended by a
0x00 byte. `Deframer.feed(data)` yields the payloads of complete, valid
frames and counts the rest in `bad` (it never raises on line noise).
"""
import binascii

import msgpack
from cobs import cobs

from firmware.boards.link import CMD, CONFIG, HELLO, TICK, VERSION  # noqa: F401

MAX_PAYLOAD = 4096


def frame(message):
    """One message (a list) as the bytes to write to the line."""
    p = msgpack.packb(message, use_bin_type=True)
    c = binascii.crc_hqx(p, 0xFFFF)
    return cobs.encode(p + bytes((c >> 8, c & 0xFF))) + b"\x00"


class Deframer:
    def __init__(self, max_payload=MAX_PAYLOAD):
        self.pending = bytearray()
        self.max = max_payload + 2 + (max_payload + 2) // 254 + 2
        self.bad = 0            # frames dropped: COBS, CRC, length, not a message

    def feed(self, data):
        """The messages (decoded lists) completed by `data`."""
        out = []
        self.pending.extend(data)
        while True:
            k = self.pending.find(0)
            if k < 0:
                if len(self.pending) > self.max:
                    self.bad += 1           # no delimiter within a frame's length
                    self.pending.clear()
                return out
            chunk = bytes(self.pending[:k])
            del self.pending[:k + 1]
            if chunk:
                m = self._message(chunk)
                if m is None:
                    self.bad += 1
                else:
                    out.append(m)

    def _message(self, chunk):
        if len(chunk) > self.max:
            return None
        try:
            raw = cobs.decode(chunk)
        except cobs.DecodeError:
            return None
        if len(raw) < 3:
            return None
        p, c = raw[:-2], (raw[-2] << 8) | raw[-1]
        if binascii.crc_hqx(p, 0xFFFF) != c:
            return None
        try:
            m = msgpack.unpackb(p, raw=False, strict_map_key=False)
        except (ValueError, msgpack.UnpackException):
            return None
        if not isinstance(m, list) or not m or not isinstance(m[0], int):
            return None
        return m
