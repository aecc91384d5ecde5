# The radio HAL on a LoRa modem (SX126x, SX127x) with micropython-lib's
# `lora` drivers (`mpremote mip install lora-sx126x` or `lora-sx127x`),
# through their non-blocking modem API: start_recv(continuous=True),
# poll_recv, prepare_send + start_send, poll_send.
#
# LoRa is half duplex and slow: a frame takes airtime_us(...) on the air
# (an itinerary frame of 48 bytes: ~25 ms at SF7 and 500 kHz, ~98 ms at
# 125 kHz), and the modem hears nothing while it sends. A frame the
# firmware sends while the previous one is still on the air is not sent
# (counted in `busy`): the firmware's frames carry their own time, and a
# peer's are read with the age the firmware measures, so a slower stream
# of frames is a longer radio delay, which the firmware is built for. The
# drivers allocate a little on the SPI path (struct packing); the tick's
# own logic does not.
from firmware.boards.views import length_views


def airtime_us(n, sf=7, bw_hz=500000, cr=5, preamble=8, crc=True, explicit=True):
    """Time on the air of an n-byte LoRa packet (Semtech AN1200.13), in µs;
    cr: the coding rate's denominator (5..8 for 4/5..4/8)."""
    de = 1 if sf >= 11 and bw_hz <= 125000 else 0     # low data rate optimisation
    sym_us = (1 << sf) * 1000000 // bw_hz
    num = 8 * n - 4 * sf + 28 + (16 if crc else 0) - (0 if explicit else 20)
    den = 4 * (sf - 2 * de)
    k = (num + den - 1) // den if num > 0 else 0
    symbols = 8 + k * cr
    return (preamble * 4 + 17) * sym_us // 4 + symbols * sym_us


class LoraRadio:
    """send(buf, n) starts sending buf[0:n] unless a send is on the air;
    recv_into(buf) -> the length of a packet received since the last call
    (0: none). Counters: sent, busy (not sent: the modem was sending),
    dropped (received with a CRC error, or too long for buf)."""

    def __init__(self, modem):
        self.m = modem
        self.pkt = None         # the driver refills it when the length matches
        self.src = None
        self.views = ()
        self.sent = 0
        self.busy = 0
        self.dropped = 0
        self.sending = False
        modem.start_recv(continuous=True)

    def send(self, buf, n):
        if self.sending and self.m.poll_send() is True:
            self.busy += 1
            return
        if buf is not self.src:          # (once: the firmware sends from one buffer)
            self.views = length_views(buf)
            self.src = buf
        self.m.prepare_send(self.views[n])
        self.m.start_send()
        self.sending = True
        self.sent += 1

    def recv_into(self, buf):
        if self.sending and self.m.poll_send() is not True:
            self.sending = False        # (the driver resumes receiving)
        p = self.m.poll_recv(self.pkt)
        if p is True or p is False or p is None:
            return 0
        self.pkt = p
        if self._bad(p) or len(p) > len(buf):
            self.dropped += 1
            return 0
        n = len(p)
        i = 0
        while i < n:            # (a slice store from a bytearray subclass
            buf[i] = p[i]       # is refused by MicroPython)
            i += 1
        return n

    def _bad(self, p):
        # (a driver set to pass packets with CRC errors marks them)
        return getattr(p, "crc_error", False) or not getattr(p, "valid_crc", True)
