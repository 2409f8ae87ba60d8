"""The bus trace: one record per packet the servos received, with exactly the keys the contract names,
in-process (``SimBus.trace_records``) and as ``robokin sim-bus --trace FILE`` lines read while the bus runs."""

from __future__ import annotations

import time

import dynamixel_sdk as sdk
import numpy as np

from drivers.control_table import Register
from drivers.sim import Faults
from tests.bus_helpers import PatientPacketHandler, make_servos, packet_handler, sdk_port, sim_url
from tests.test_cli_bus import sim_bus_process
from tests.trace_helpers import goal_stream, load_trace

OK = sdk.COMM_SUCCESS
KEYS = {"t", "inst", "id", "address", "values"}


def test_every_instruction_kind_is_traced_with_decoded_values():
    servos = make_servos("XM430-W350", (1, 2))
    with sim_url(servos) as (sim, url), sdk_port(url) as port:
        ph = packet_handler()
        ph.ping(port, 1)
        ph.write1ByteTxRx(port, 1, 11, 4)                                  # extended position mode
        ph.write4ByteTxRx(port, 1, 116, (-5000) & 0xFFFFFFFF)             # a signed goal
        sim.advance(0.5)
        w = sdk.GroupSyncWrite(port, ph, 116, 4)
        w.addParam(1, list((-4000 & 0xFFFFFFFF).to_bytes(4, "little")))
        w.addParam(2, list((2100).to_bytes(4, "little")))
        w.txPacket()
        bw = sdk.GroupBulkWrite(port, ph)
        bw.addParam(1, 65, 1, [1])
        bw.addParam(2, 116, 4, list((2200).to_bytes(4, "little")))
        bw.txPacket()
        ph.regWriteTxRx(port, 2, 65, 1, [1])
        ph.action(port, sdk.BROADCAST_ID)
        ph.read4ByteTxRx(port, 2, 132)
        r = sdk.GroupSyncRead(port, ph, 132, 4)
        r.addParam(1)
        r.addParam(2)
        r.txRxPacket()
        recs = sim.trace_records()
    assert all(set(rec) == KEYS for rec in recs)
    got = [(r["inst"], r["id"], r["address"], r["values"]) for r in recs]
    assert got == [
        ("PING", 1, None, {}),
        ("WRITE", 1, 11, {"1": 4}),
        ("WRITE", 1, 116, {"1": -5000}),
        ("SYNC_WRITE", 254, 116, {"1": -4000, "2": 2100}),
        ("BULK_WRITE", 254, 65, {"1": 1}),                                 # one record per address
        ("BULK_WRITE", 254, 116, {"2": 2200}),
        ("REG_WRITE", 2, 65, {"2": 1}),
        ("ACTION", 254, None, {}),
        ("READ", 2, 132, {"2": 4}),                                        # reads: the length asked for
        ("SYNC_READ", 254, 132, {"1": 4, "2": 4}),
    ]
    t = [r["t"] for r in recs]
    assert t == sorted(t) and t[2] < 0.5 <= t[3]                          # bus time, from the bus clock


def test_protocol1_sync_write_and_lost_packets_are_not_traced():
    servos = make_servos("AX-12A", (1, 2))
    with sim_url(servos, protocol=1, faults=Faults(lost=1.0)) as (sim, url), sdk_port(url) as port:
        ph = packet_handler(1)
        assert ph.write2ByteTxRx(port, 1, 30, 700)[0] == sdk.COMM_RX_TIMEOUT  # never reached the servo
        assert sim.trace_records() == [] and servos[0].get(Register.GOAL_POSITION) == 512
        sim.faults.lost = 0.0
        w = sdk.GroupSyncWrite(port, ph, 30, 2)
        w.addParam(1, [0x00, 0x02])
        w.addParam(2, [0x00, 0x03])
        assert w.txPacket() == OK
        assert [(r["inst"], r["address"], r["values"]) for r in sim.trace_records()] == [
            ("SYNC_WRITE", 30, {"1": 512, "2": 768})]


def test_lost_packets_are_exactly_the_ones_not_applied():
    servos = make_servos("XM430-W350", (1,))
    with sim_url(servos, faults=Faults(lost=0.3, seed=4)) as (sim, url), sdk_port(url) as port:
        ph = packet_handler()
        sent = list(range(1000, 1200))
        for v in sent:
            w = sdk.GroupSyncWrite(port, ph, 116, 4)
            w.addParam(1, list(v.to_bytes(4, "little")))
            w.txPacket()
            ph.read4ByteTxRx(port, 1, 116)
        _, applied = goal_stream(sim.trace_records(), 1)
    assert 0 < len(applied) < len(sent) and set(applied) <= set(sent)
    assert servos[0].get(Register.GOAL_POSITION) == applied[-1]


def test_sim_bus_trace_file_is_readable_while_the_bus_runs(tmp_path):
    link, trace = str(tmp_path / "omx"), str(tmp_path / "trace.jsonl")
    with sim_bus_process(link, "--trace", trace):
        port = sdk.PortHandler(link)
        assert port.openPort() and port.setBaudRate(1_000_000)
        ph = PatientPacketHandler(2.0)
        goals = [2048 + 10 * k for k in range(20)]
        for g in goals:
            w = sdk.GroupSyncWrite(port, ph, 116, 4)
            for sid in (11, 12):
                w.addParam(sid, list(g.to_bytes(4, "little")))
            assert w.txPacket() == OK
        value, result, _ = ph.read4ByteTxRx(port, 11, 116)  # (repeated after a timeout: one READ or more)
        assert result == OK and value == goals[-1]  # answered: every packet before it was handled
        for _ in range(100):                        # the writer flushes per line; let the file catch up
            recs = load_trace(trace)
            if recs and recs[-1]["inst"] == "READ":
                break
            time.sleep(0.05)
        port.closePort()
    assert all(set(r) == KEYS for r in recs) and recs[-1]["inst"] == "READ"
    for sid in (11, 12):
        t, ticks = goal_stream(recs, sid)
        assert list(ticks) == goals and np.all(np.diff(t) >= 0)
