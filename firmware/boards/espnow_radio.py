# The radio HAL on ESP-NOW (ESP32, ESP8266): itinerary frames broadcast to
# every robot in range, received with recvinto into buffers made once.
# `e` is an active espnow.ESPNow with the broadcast address added as a peer
# (board_main.make_hal does both).
from firmware.boards.memory import copy_into
from firmware.boards.views import length_views

BROADCAST = b"\xff\xff\xff\xff\xff\xff"
MAX_DATA = 250          # ESP-NOW's largest message: recvinto needs room for it


class EspNowRadio:
    """send(buf, n) broadcasts buf[0:n] without waiting for acknowledgements
    (a broadcast has none); recv_into(buf) -> the length of the oldest frame
    waiting, 0 when none. Counters: sent, failed (the driver refused a send:
    its queue full), dropped (a received message too long for buf)."""

    def __init__(self, e, peer=BROADCAST):
        self.e = e
        self.peer = peer
        self.rx = [bytearray(6), bytearray(MAX_DATA)]
        self.src = None         # the firmware's send buffer, and a view of
        self.views = ()         # each length of it (a slice would allocate)
        self.sent = 0
        self.failed = 0
        self.dropped = 0

    def send(self, buf, n):
        if buf is not self.src:          # (once: the firmware sends from one buffer)
            self.views = length_views(buf)
            self.src = buf
        try:
            self.e.send(self.peer, self.views[n], False)
            self.sent += 1
        except OSError:
            self.failed += 1

    def recv_into(self, buf):
        while True:
            n = self.e.recvinto(self.rx, 0)
            if not n:
                return 0
            if n <= len(buf):
                return copy_into(buf, self.rx[1], 0, n)
            self.dropped += 1
