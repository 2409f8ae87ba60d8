"""Dynamixel framing for the servo side: CRC-16, byte stuffing, Protocol 1.0 checksum, status packets.

Protocol 2.0: ``FF FF FD 00 | ID | LEN_L LEN_H | INST | params | CRC_L CRC_H`` with LEN = params + 3 and the
CRC (polynomial 0x8005, init 0, not reflected) over everything before it, after stuffing ``FF FF FD`` → ``FF FF
FD FD`` in INST..params. Protocol 1.0: ``FF FF | ID | LEN | INST | params | CHK``, LEN = params + 2, CHK =
~(ID + LEN + INST + Σparams) & 0xFF. (ROBOTIS e-manual, Protocol 2.0 / 1.0 pages.)
"""

from __future__ import annotations

HEADER2 = b"\xff\xff\xfd\x00"
HEADER1 = b"\xff\xff"
BROADCAST = 0xFE


def _crc_table() -> list[int]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return table


_CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray) -> int:
    """Dynamixel Protocol 2.0 CRC-16 of ``data``."""
    crc = 0
    table = _CRC_TABLE
    for b in data:
        crc = ((crc << 8) ^ table[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert 0xFD after every ``FF FF FD`` in INST..params."""
    out = bytearray()
    run = 0  # how much of FF FF FD has just been seen
    for b in body:
        out.append(b)
        if run == 2 and b == 0xFD:
            out.append(0xFD)
            run = 0
        elif b == 0xFF:
            run = 2 if run >= 1 else 1
        else:
            run = 0
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Remove the 0xFD inserted by :func:`stuff`."""
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if body[i] == 0xFD and i >= 2 and body[i - 2] == 0xFF and body[i - 1] == 0xFF and \
                i + 1 < len(body) and body[i + 1] == 0xFD:
            i += 1  # skip the stuffed byte
        i += 1
    return bytes(out)


def packet2(servo_id: int, inst: int, params: bytes = b"", stuffed: bool = True) -> bytes:
    """A complete Protocol 2.0 packet (instruction or, with inst 0x55, status)."""
    body = bytes([inst]) + bytes(params)
    if stuffed:
        body = stuff(body)
    n = len(body) + 2
    head = HEADER2 + bytes([servo_id, n & 0xFF, n >> 8])
    crc = crc16(head + body)
    return head + body + bytes([crc & 0xFF, crc >> 8])


def status2(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """A Protocol 2.0 status packet: INST 0x55, ERR, params."""
    return packet2(servo_id, 0x55, bytes([error]) + bytes(params))


def checksum1(body: bytes) -> int:
    """Protocol 1.0 checksum of ID..params."""
    return (~sum(body)) & 0xFF


def packet1(servo_id: int, inst_or_err: int, params: bytes = b"") -> bytes:
    """A complete Protocol 1.0 packet (instruction, or status when ``inst_or_err`` is the ERR byte)."""
    body = bytes([servo_id, len(params) + 2, inst_or_err]) + bytes(params)
    return HEADER1 + body + bytes([checksum1(body)])


def le(value: int, size: int) -> bytes:
    """Little-endian two's-complement bytes of ``value``."""
    return (value & ((1 << (8 * size)) - 1)).to_bytes(size, "little")
