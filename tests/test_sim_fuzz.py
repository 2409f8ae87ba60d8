"""Fuzzing the simulator's packet parser: random and mutated byte streams must never crash or hang it, and a
well-formed packet afterwards must still be answered."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivers.sim import SimBus
from drivers.sim import protocol as proto
from drivers.sim.bus import MAX_PACKET_LEN, Clock
from tests.bus_helpers import make_servos

PING1 = proto.packet2(1, 0x01)
PING1_P1 = proto.packet1(1, 0x01)


def fresh(protocol: int = 2) -> SimBus:
    model = "XM430-W350" if protocol == 2 else "AX-12A"
    return SimBus(make_servos(model, (1, 2)), protocol=protocol, clock=Clock(None))


def answers_ping(bus: SimBus, ping: bytes) -> bool:
    replies = bus.feed(ping, 1_000_000)
    good = proto.status2(1, 0, b"\xfc\x03\x2e") if bus.protocol == 2 else proto.packet1(1, 0)
    return any(chunk == good for _, chunk in replies)


valid_packets = st.sampled_from([
    proto.packet2(1, 0x02, bytes([132, 0, 4, 0])),
    proto.packet2(2, 0x03, bytes([65, 0, 1])),
    proto.packet2(0xFE, 0x82, bytes([132, 0, 4, 0, 1, 2])),
    proto.packet2(0xFE, 0x83, bytes([116, 0, 4, 0, 1, 0, 8, 0, 0])),
    proto.packet2(1, 0x08),
    proto.packet2(0xFE, 0x8A, bytes([132, 0, 4, 0, 1, 2])),
])


def mutate(data: bytes, edits: list[tuple[int, int, int]]) -> bytes:
    b = bytearray(data)
    for kind, pos, val in edits:
        if not b:
            b.append(val)
            continue
        i = pos % len(b)
        if kind == 0:
            b[i] = val
        elif kind == 1:
            del b[i]
        else:
            b.insert(i, val)
    return bytes(b)


edits = st.lists(st.tuples(st.integers(0, 2), st.integers(0, 10_000), st.integers(0, 255)), max_size=6)


@settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.binary(max_size=300), max_size=8))
def test_random_bytes_never_crash_or_block(chunks):
    bus = fresh()
    for chunk in chunks:
        bus.feed(chunk, 1_000_000)
    assert answers_ping(bus, PING1)
    assert len(bus._rx) <= MAX_PACKET_LEN + 7  # the parser keeps no more than one frame's worth pending


@settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(valid_packets, edits), min_size=1, max_size=6), st.booleans())
def test_mutated_packets_never_crash_and_parser_recovers(items, split):
    bus = fresh()
    stream = b"".join(mutate(p, e) for p, e in items)
    if split:
        for i in range(0, len(stream), 7):
            bus.feed(stream[i:i + 7], 1_000_000)
    else:
        bus.feed(stream, 1_000_000)
    assert answers_ping(bus, PING1)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.binary(max_size=200))
def test_header_with_huge_length_does_not_swallow_later_packets(junk):
    bus = fresh()
    bus.feed(proto.HEADER2 + b"\x01\xff\x03" + junk, 1_000_000)  # claims a 1023-byte body
    assert answers_ping(bus, PING1)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(st.tuples(st.sampled_from([proto.packet1(1, 0x02, bytes([36, 2])),
                                           proto.packet1(2, 0x03, bytes([25, 1])),
                                           proto.packet1(0xFE, 0x83, bytes([30, 2, 1, 0, 2]))]), edits),
                max_size=6))
def test_protocol1_parser_recovers(items):
    bus = fresh(protocol=1)
    bus.feed(b"".join(mutate(p, e) for p, e in items), 1_000_000)
    assert answers_ping(bus, PING1_P1)
