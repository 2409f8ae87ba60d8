"""The simulated bus: parses the host's bytes as the servos on the wire would, and answers with their bytes.

:meth:`SimBus.feed` takes what the host wrote (at the host's baud rate) and returns the reply chunks with the
bus time at which each would be on the wire. The parser never trusts its input: it resynchronises on every
bad header, length, CRC or checksum, and an incomplete frame never blocks a complete one behind it.
"""

from __future__ import annotations

import random
import threading
import time
from collections import deque
from dataclasses import dataclass, field

from drivers.control_table import Register
from drivers.sim import protocol as proto
from drivers.sim.servo import (
    ERR_CRC,
    ERR_DATA_LENGTH,
    ERR_INSTRUCTION,
    ERR_RESULT_FAIL,
    P1_CHECKSUM,
    P1_INSTRUCTION,
    SimServo,
)

MAX_PACKET_LEN = 1024
"""Longest LEN field the simulated servos accept; longer ones are garbage (the SDK's own limit is 1000)."""

P2_BAUDS = {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000, 6: 4_000_000, 7: 4_500_000}


def servo_baudrate(servo: SimServo) -> float:
    """The bit rate a servo listens at, from its Baud Rate register."""
    raw = servo.get(Register.BAUD_RATE)
    if servo.p1:
        return 2_000_000 / (raw + 1)
    return float(P2_BAUDS.get(raw, 57600))


def baud_register_value(servo: SimServo, baudrate: int) -> int:
    """The Baud Rate register value that makes ``servo`` listen at ``baudrate`` bit/s."""
    if servo.p1:
        return max(0, min(254, round(2_000_000 / baudrate) - 1))
    for raw, bps in P2_BAUDS.items():
        if bps == baudrate:
            return raw
    raise ValueError(f"no Protocol 2.0 baud rate register value for {baudrate} bit/s; "
                     f"choose one of {', '.join(map(str, P2_BAUDS.values()))}")


@dataclass
class Faults:
    """Faults on request. Probabilities are per reply; ``seed`` makes them reproducible.

    ``silent``: ids that stop answering; ``drop``: replies lost; ``corrupt``: a byte of a reply flipped;
    ``garbage``: random bytes put on the line before a reply; ``delay_s``: extra time before replies;
    ``overload``: id → bus time (s) at which that servo overloads (alert bit, torque off until REBOOT).
    """

    silent: set[int] = field(default_factory=set)
    overload: dict[int, float] = field(default_factory=dict)
    drop: float = 0.0
    corrupt: float = 0.0
    garbage: float = 0.0
    delay_s: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class Instruction:
    """An instruction packet as a servo received it: bus time (s), id, instruction, parameters."""

    t_s: float
    servo_id: int
    inst: int
    params: bytes


class Clock:
    """Bus time in seconds: real time (optionally sped up by ``rate``), or manual (advanced by hand)."""

    def __init__(self, rate: float | None = 1.0) -> None:
        self.rate = rate
        self._t0 = time.monotonic()
        self._manual = 0.0

    @property
    def manual(self) -> bool:
        return self.rate is None

    def now(self) -> float:
        if self.rate is None:
            return self._manual
        return (time.monotonic() - self._t0) * self.rate

    def advance(self, dt_s: float) -> None:
        """Move a manual clock forward (a real clock ignores this)."""
        if self.rate is None:
            self._manual += dt_s


class SimBus:
    """Servos on one wire, with one protocol (1 or 2).

    ``wire_timing``: replies become readable only after the request and reply bytes would have crossed the
    wire at the host's baud rate (10 bits a byte) plus each servo's Return Delay Time; otherwise at once.
    """

    def __init__(self, servos: list[SimServo], protocol: int = 2, clock: Clock | None = None,
                 faults: Faults | None = None, wire_timing: bool = False, log_size: int = 100_000) -> None:
        if protocol not in (1, 2):
            raise ValueError(f"protocol must be 1 or 2, got {protocol!r}")
        self.servos = list(servos)
        self.protocol = protocol
        self.clock = clock or Clock()
        self.faults = faults or Faults()
        self.wire_timing = wire_timing
        self.log: deque[Instruction] = deque(maxlen=log_size)
        self.wire: deque[tuple[str, bytes]] = deque(maxlen=log_size)
        """Raw bytes as they crossed the wire: ("in", host → servos) and ("out", servos → host)."""
        self.lock = threading.RLock()
        self._rx = bytearray()
        self._rng = random.Random(self.faults.seed)
        self._wire_free_at = 0.0

    # ---------------------------------------------------------------------------------------------- servos
    def servo(self, servo_id: int) -> SimServo | None:
        """The servo that currently has ``servo_id`` (ids can be rewritten over the bus)."""
        for s in self.servos:
            if s.servo_id == servo_id:
                return s
        return None

    def advance(self, dt_s: float) -> None:
        """Let time pass on a manual clock, running every servo's motion model."""
        with self.lock:
            self.clock.advance(dt_s)
            self._run_motion()

    def _run_motion(self) -> None:
        now = self.clock.now()
        for s in self.servos:
            s.advance_to(now)
        for sid, at in list(self.faults.overload.items()):
            if now >= at:
                s = self.servo(sid)
                if s is not None:
                    s.trip()
                del self.faults.overload[sid]

    # ---------------------------------------------------------------------------------------------- input
    def feed(self, data: bytes, baudrate: float) -> list[tuple[float, bytes]]:
        """Bytes the host wrote at ``baudrate`` → reply chunks as (bus time readable, bytes)."""
        with self.lock:
            self._run_motion()
            now = self.clock.now()
            byte_s = 10.0 / baudrate
            # the wire carries one thing at a time: earlier bytes may still be on it
            t = max(now, self._wire_free_at) + len(data) * byte_s if self.wire_timing else now
            self._rx += data
            self.wire.append(("in", bytes(data)))
            out: list[tuple[float, bytes]] = []
            frames = self._frames2() if self.protocol == 2 else self._frames1()
            for frame in frames:
                for servo, reply in self._dispatch(frame, baudrate):
                    t = self._emit(out, servo, reply, t, byte_s)
            for _, chunk in out:
                self.wire.append(("out", chunk))
            if self.wire_timing:
                self._wire_free_at = t
            return out

    def _emit(self, out: list, servo: SimServo | None, reply: bytes, t: float, byte_s: float) -> float:
        f = self.faults
        if servo is not None and servo.servo_id in f.silent:
            return t
        if f.drop and self._rng.random() < f.drop:
            return t
        if f.garbage and self._rng.random() < f.garbage:
            junk = bytes(self._rng.randrange(256) for _ in range(self._rng.randrange(1, 8)))
            out.append((t, junk))
        if f.corrupt and self._rng.random() < f.corrupt:
            b = bytearray(reply)
            i = self._rng.randrange(len(b))
            b[i] ^= 1 << self._rng.randrange(8)
            reply = bytes(b)
        if self.wire_timing:
            delay = 2e-6 * servo.get(Register.RETURN_DELAY_TIME) if servo is not None else 0.0
            t = t + delay + f.delay_s + len(reply) * byte_s
        else:
            t = t + f.delay_s
        out.append((t, reply))
        return t

    # ---------------------------------------------------------------------------------------------- framing
    def _frames2(self) -> list[tuple[int, int, bytes, bool]]:
        return _take_frames(self._rx, _P2)

    def _frames1(self) -> list[tuple[int, int, bytes, bool]]:
        return _take_frames(self._rx, _P1)

    # ---------------------------------------------------------------------------------------------- dispatch
    def _listening(self, baudrate: float) -> list[SimServo]:
        """Servos that hear the host: a servo at another baud rate receives only noise."""
        return [s for s in self.servos if abs(servo_baudrate(s) - baudrate) <= 0.03 * baudrate]

    def _dispatch(self, frame: tuple[int, int, bytes, bool], baudrate: float) -> list[tuple[SimServo | None, bytes]]:
        sid, inst, params, ok = frame
        self.log.append(Instruction(self.clock.now(), sid, inst, bytes(params)))
        listening = self._listening(baudrate)
        if self.protocol == 1:
            return self._dispatch1(sid, inst, params, ok, listening)
        if not ok:
            s = next((x for x in listening if x.servo_id == sid), None)
            return [(s, proto.status2(sid, ERR_CRC | s.status_error_bits()))] if s else []
        targets = listening if sid == proto.BROADCAST else [x for x in listening if x.servo_id == sid]
        handler = _P2_HANDLERS.get(inst)
        if handler is None:
            return [(s, proto.status2(s.servo_id, ERR_INSTRUCTION | s.status_error_bits()))
                    for s in targets if sid != proto.BROADCAST]
        silent = self.faults.silent
        return handler(self, sid, params, targets, [x for x in listening if x.servo_id not in silent])

    def _dispatch1(self, sid: int, inst: int, params: bytes, ok: bool, listening: list[SimServo]
                   ) -> list[tuple[SimServo | None, bytes]]:
        broadcast = sid == proto.BROADCAST
        targets = listening if broadcast else [x for x in listening if x.servo_id == sid]
        replies: list[tuple[SimServo | None, bytes]] = []

        def status(s: SimServo, err: int, data: bytes = b"", always: bool = False) -> None:
            level = s.get(Register.STATUS_RETURN_LEVEL)
            if broadcast or (not always and level == 0):
                return
            replies.append((s, proto.packet1(s.servo_id, err | s.status_error_bits(), data)))

        if not ok:
            for s in targets:
                status(s, P1_CHECKSUM)
            return replies
        for s in targets:
            if inst == 0x01:
                status(s, 0, always=True)
            elif inst == 0x02 and len(params) == 2:
                err, data = s.read(params[0], params[1])
                if s.get(Register.STATUS_RETURN_LEVEL) >= 1 and not broadcast:
                    replies.append((s, proto.packet1(s.servo_id, err | s.status_error_bits(), data)))
            elif inst == 0x03 and len(params) >= 2:
                status(s, s.write(params[0], params[1:]))
            elif inst == 0x04 and len(params) >= 2:
                err = s.write(params[0], params[1:], check_only=True)
                if not err:
                    s.registered = (params[0], bytes(params[1:]))
                    s.set(Register.REGISTERED_INSTRUCTION, 1)
                status(s, err)
            elif inst == 0x05:
                _apply_registered(s)
                status(s, 0)
            elif inst == 0x06:
                status(s, 0)
                s.factory_reset()
            elif inst == 0x83 and broadcast and len(params) >= 2:
                _p1_sync_write(s, params)
            elif inst == 0x92 and broadcast and s.model.name.startswith("MX"):
                pass  # handled below, in list order
            else:
                status(s, P1_INSTRUCTION)
        if inst == 0x92 and broadcast and len(params) >= 1:
            body = params[1:]
            for k in range(0, len(body) - 2, 3):
                length, bid, addr = body[k], body[k + 1], body[k + 2]
                s = next((x for x in listening if x.servo_id == bid and x.model.name.startswith("MX")), None)
                if s is not None:
                    err, data = s.read(addr, length)
                    replies.append((s, proto.packet1(bid, err | s.status_error_bits(), data)))
        return replies


# -------------------------------------------------------------------------------------------------- framing
@dataclass(frozen=True)
class _Framing:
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


class _Framing2(_Framing):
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


class _Framing1(_Framing):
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


_P2 = _Framing2(proto.HEADER2, 7)
_P1 = _Framing1(proto.HEADER1, 4)


def _take_frames(buf: bytearray, f: _Framing) -> list[tuple[int, int, bytes, bool]]:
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


def _next_complete(buf: bytearray, f: _Framing) -> int | None:
    """Where the next complete frame that passes its check starts (after position 0), if any."""
    j = buf.find(f.header, 1)
    while j >= 0:
        if len(buf) >= j + f.head_len:
            total = f.total(buf, j)
            if total is not None and len(buf) >= j + total and f.check(bytes(buf[j:j + total])):
                return j
        j = buf.find(f.header, j + 1)
    return None


# -------------------------------------------------------------------------------------------------- P2 handlers
Replies = list[tuple[SimServo | None, bytes]]


def _status_ok(s: SimServo, err: int, data: bytes = b"") -> tuple[SimServo, bytes]:
    return s, proto.status2(s.servo_id, err | s.status_error_bits(), data)


def _level(s: SimServo) -> int:
    return s.get(Register.STATUS_RETURN_LEVEL)


def _ping(bus: SimBus, sid: int, params: bytes, targets: list[SimServo], _all: list[SimServo]) -> Replies:
    out = []
    for s in sorted(targets, key=lambda x: x.servo_id):
        data = proto.le(s.get(Register.MODEL_NUMBER), 2) + bytes([s.get(Register.FIRMWARE_VERSION)])
        out.append(_status_ok(s, 0, data))
    return out


def _read(bus: SimBus, sid: int, params: bytes, targets: list[SimServo], _all: list[SimServo]) -> Replies:
    if sid == proto.BROADCAST:
        return []
    out = []
    for s in targets:
        if len(params) != 4:
            out.append(_status_ok(s, ERR_DATA_LENGTH))
            continue
        err, data = s.read(params[0] | params[1] << 8, params[2] | params[3] << 8)
        if _level(s) >= 1:
            out.append(_status_ok(s, err, data))
    return out


def _write(bus: SimBus, sid: int, params: bytes, targets: list[SimServo], _all: list[SimServo]) -> Replies:
    out = []
    for s in targets:
        level = _level(s)  # a write that changes Status Return Level is answered as the old level says
        err = s.write(params[0] | params[1] << 8, params[2:]) if len(params) > 2 else ERR_DATA_LENGTH
        if sid != proto.BROADCAST and level == 2:
            out.append(_status_ok(s, err))
    return out


def _reg_write(bus: SimBus, sid: int, params: bytes, targets: list[SimServo], _all: list[SimServo]) -> Replies:
    out = []
    for s in targets:
        if len(params) <= 2:
            err = ERR_DATA_LENGTH
        else:
            addr = params[0] | params[1] << 8
            err = s.write(addr, params[2:], check_only=True)
            if not err:
                s.registered = (addr, bytes(params[2:]))
                s.set(Register.REGISTERED_INSTRUCTION, 1)
        if sid != proto.BROADCAST and _level(s) == 2:
            out.append(_status_ok(s, err))
    return out


def _apply_registered(s: SimServo) -> int:
    if s.registered is None:
        return ERR_RESULT_FAIL
    addr, data = s.registered
    s.registered = None
    s.set(Register.REGISTERED_INSTRUCTION, 0)
    return s.write(addr, data)


def _action(bus: SimBus, sid: int, params: bytes, targets: list[SimServo], _all: list[SimServo]) -> Replies:
    out = []
    for s in targets:
        err = _apply_registered(s)
        if sid != proto.BROADCAST and _level(s) == 2:
            out.append(_status_ok(s, err))
    return out


def _factory_reset(bus: SimBus, sid: int, params: bytes, targets: list[SimServo], _all: list[SimServo]) -> Replies:
    out = []
    option = params[0] if params else 0xFF
    for s in targets:
        if s.torque_on:
            err = 7
        elif option not in (0x01, 0x02, 0xFF):
            err = 4
        else:
            err = 0
        if sid != proto.BROADCAST and _level(s) == 2:
            out.append(_status_ok(s, err))
        if not err:
            s.factory_reset(keep_id=option in (0x01, 0x02), keep_baud=option == 0x02)
    return out


def _reboot(bus: SimBus, sid: int, params: bytes, targets: list[SimServo], _all: list[SimServo]) -> Replies:
    out = []
    for s in targets:
        if sid != proto.BROADCAST and _level(s) == 2:
            out.append(_status_ok(s, 0))
        s.reboot()
    return out


def _clear(bus: SimBus, sid: int, params: bytes, targets: list[SimServo], _all: list[SimServo]) -> Replies:
    out = []
    for s in targets:
        if bytes(params) != b"\x01\x44\x58\x4c\x22":
            err = 4
        elif s.get(Register.MOVING):
            err = ERR_RESULT_FAIL
        else:
            tpr = s.model.ticks_per_rev
            s.motion.position = s.motion.position % tpr
            s.advance_to(s.time_s)
            err = 0
        if sid != proto.BROADCAST and _level(s) == 2:
            out.append(_status_ok(s, err))
    return out


def _by_id(listening: list[SimServo]) -> dict[int, SimServo]:
    return {s.servo_id: s for s in listening}


def _sync_read(bus: SimBus, sid: int, params: bytes, targets: list[SimServo], listening: list[SimServo],
               fast: bool = False) -> Replies:
    if sid != proto.BROADCAST or len(params) < 5:
        return []
    addr, length = params[0] | params[1] << 8, params[2] | params[3] << 8
    return _gather(listening, [(i, addr, length) for i in params[4:]], fast)


def _fast_sync_read(bus: SimBus, sid: int, params: bytes, targets: list[SimServo], listening: list[SimServo]
                    ) -> Replies:
    return _sync_read(bus, sid, params, targets, listening, fast=True)


def _bulk_read(bus: SimBus, sid: int, params: bytes, targets: list[SimServo], listening: list[SimServo],
               fast: bool = False) -> Replies:
    if sid != proto.BROADCAST or len(params) < 5 or len(params) % 5:
        return []
    items = [(params[k], params[k + 1] | params[k + 2] << 8, params[k + 3] | params[k + 4] << 8)
             for k in range(0, len(params), 5)]
    return _gather(listening, items, fast)


def _fast_bulk_read(bus: SimBus, sid: int, params: bytes, targets: list[SimServo], listening: list[SimServo]
                    ) -> Replies:
    return _bulk_read(bus, sid, params, targets, listening, fast=True)


def _gather(listening: list[SimServo], items: list[tuple[int, int, int]], fast: bool) -> Replies:
    """Replies of a (fast) sync/bulk read, in list order. A fast read is one status packet from 0xFE that
    every servo extends with [ERR, ID, data, CRC-so-far]; a missing servo leaves a hole (the host sees a
    corrupt packet), as on a real bus."""
    servos = _by_id(listening)
    if not fast:
        out = []
        for i, addr, length in items:
            s = servos.get(i)
            if s is None:
                continue
            err, data = s.read(addr, length)
            if _level(s) >= 1:
                out.append(_status_ok(s, err, data))
        return out
    total = sum(4 + length for _, _, length in items)
    n = 1 + total + 2
    pkt = bytearray(proto.HEADER2 + bytes([proto.BROADCAST, n & 0xFF, n >> 8, 0x55]))
    last: SimServo | None = None
    for i, addr, length in items:
        s = servos.get(i)
        if s is None:
            continue
        err, data = s.read(addr, length)
        data = data if len(data) == length else bytes(length)
        pkt += bytes([err | s.status_error_bits(), i]) + data
        crc = proto.crc16(pkt)
        pkt += bytes([crc & 0xFF, crc >> 8])
        last = s
    if last is None:
        return []
    crc = proto.crc16(pkt)
    pkt += bytes([crc & 0xFF, crc >> 8])
    return [(None, bytes(pkt))]


def _sync_write(bus: SimBus, sid: int, params: bytes, targets: list[SimServo], listening: list[SimServo]
                ) -> Replies:
    if sid != proto.BROADCAST or len(params) < 4:
        return []
    addr, length = params[0] | params[1] << 8, params[2] | params[3] << 8
    servos = _by_id(listening)
    body = params[4:]
    step = 1 + length
    for k in range(0, len(body) - step + 1, step):
        s = servos.get(body[k])
        if s is not None:
            s.write(addr, body[k + 1:k + step])
    return []


def _bulk_write(bus: SimBus, sid: int, params: bytes, targets: list[SimServo], listening: list[SimServo]
                ) -> Replies:
    if sid != proto.BROADCAST:
        return []
    servos = _by_id(listening)
    k = 0
    while k + 5 <= len(params):
        i, addr, length = params[k], params[k + 1] | params[k + 2] << 8, params[k + 3] | params[k + 4] << 8
        data = params[k + 5:k + 5 + length]
        s = servos.get(i)
        if s is not None and len(data) == length:
            s.write(addr, data)
        k += 5 + length
    return []


_P2_HANDLERS = {
    0x01: _ping, 0x02: _read, 0x03: _write, 0x04: _reg_write, 0x05: _action, 0x06: _factory_reset,
    0x08: _reboot, 0x10: _clear, 0x82: _sync_read, 0x83: _sync_write, 0x8A: _fast_sync_read,
    0x92: _bulk_read, 0x93: _bulk_write, 0x9A: _fast_bulk_read,
}


def _p1_sync_write(s: SimServo, params: bytes) -> None:
    addr, length = params[0], params[1]
    body = params[2:]
    step = 1 + length
    for k in range(0, len(body) - step + 1, step):
        if body[k] == s.servo_id:
            s.write(addr, body[k + 1:k + step])
