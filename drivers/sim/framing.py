"""Frames on the servo side of the wire: where a packet starts and ends, whether it passes its check, and
its (id, instruction, parameters). One :class:`Framing` per protocol; :func:`take_frames` resynchronises on
every bad header, length, CRC or checksum, and an incomplete frame never hides a complete one behind it."""

from __future__ import annotations

from dataclasses import dataclass

from drivers.sim import protocol as proto

MAX_PACKET_LEN = 1024
"""Longest LEN field the simulated servos accept; longer ones are garbage (the SDK's own limit is 1000)."""

Frame = tuple[int, int, bytes, bool]
"""(id, instruction, parameters, check passed)."""


@dataclass(frozen=True)
class Framing:
    """What tells one protocol's frames apart: header, where the length is, how long the frame then is, how
    it is checked, and how it decodes to (id, instruction, parameters)."""

    header: bytes
    head_len: int           # bytes before the body: enough to read the length field

    @staticmethod
    def total(buf: bytearray, j: int) -> int | None:
        raise NotImplementedError

    @staticmethod
    def check(pkt: bytes) -> bool:
        raise NotImplementedError

    @staticmethod
    def decode(pkt: bytes) -> tuple[int, int, bytes]:
        raise NotImplementedError

    @staticmethod
    def align(buf: bytearray) -> None:
        """Move the front of ``buf`` (which starts with a header) to where the frame really begins."""


class _Framing2(Framing):
    @staticmethod
    def total(buf: bytearray, j: int) -> int | None:
        n = buf[j + 5] | (buf[j + 6] << 8)
        return 7 + n if 3 <= n <= MAX_PACKET_LEN else None

    @staticmethod
    def check(pkt: bytes) -> bool:
        return proto.crc16(pkt[:-2]) == (pkt[-2] | (pkt[-1] << 8))

    @staticmethod
    def decode(pkt: bytes) -> tuple[int, int, bytes]:
        body = proto.unstuff(pkt[7:-2])
        return pkt[4], body[0], body[1:]


class _Framing1(Framing):
    @staticmethod
    def align(buf: bytearray) -> None:
        while len(buf) >= 3 and buf[2] == 0xFF:  # FF FF FF …: the header is the last two
            del buf[:1]

    @staticmethod
    def total(buf: bytearray, j: int) -> int | None:
        n = buf[j + 3]
        return 4 + n if n >= 2 else None

    @staticmethod
    def check(pkt: bytes) -> bool:
        return proto.checksum1(pkt[2:-1]) == pkt[-1]

    @staticmethod
    def decode(pkt: bytes) -> tuple[int, int, bytes]:
        return pkt[2], pkt[4], pkt[5:-1]


P2 = _Framing2(proto.HEADER2, 7)
P1 = _Framing1(proto.HEADER1, 4)


def take_frames(buf: bytearray, f: Framing) -> list[Frame]:
    """Complete frames at the front of ``buf`` as (id, inst, params, check_ok), consumed from it. Resyncs on a
    bad length or check; an incomplete frame never hides a complete, valid one behind it."""
    frames = []
    h = len(f.header)
    while True:
        i = buf.find(f.header)
        if i < 0:
            del buf[:max(0, len(buf) - (h - 1))]  # keep a possible partial header
            return frames
        if i:
            del buf[:i]
        f.align(buf)
        if len(buf) < f.head_len:
            return frames
        total = f.total(buf, 0)
        if total is None:
            del buf[:1]
            continue
        if len(buf) < total:
            j = _next_complete(buf, f)
            if j is None:
                return frames
            del buf[:j]
            continue
        pkt = bytes(buf[:total])
        ok = f.check(pkt)
        if not ok and _next_complete(buf, f) is not None:
            del buf[:1]  # the "frame" was garbage that happened to contain a header
            continue
        del buf[:total]
        frames.append((*f.decode(pkt), ok))


def _next_complete(buf: bytearray, f: Framing) -> int | None:
    """Where the next complete frame that passes its check starts (after position 0), if any."""
    j = buf.find(f.header, 1)
    while j >= 0:
        if len(buf) >= j + f.head_len:
            total = f.total(buf, j)
            if total is not None and len(buf) >= j + total and f.check(bytes(buf[j:j + total])):
                return j
        j = buf.find(f.header, j + 1)
    return None


