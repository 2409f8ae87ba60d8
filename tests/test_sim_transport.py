"""sim-bus transports and options seen from outside: a TCP socket (``--listen``) that loses nothing even
when the client flushes both queues before every packet, and a mounting (``--mounting``) that decides where
true joint values put the ticks."""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import dynamixel_sdk as sdk
import serial

from drivers.port import URLPortHandler
from tests.bus_helpers import PatientPacketHandler
from tests.conftest import ROOT
from tests.test_cli_bus import OMX, sim_bus_process
from tests.trace_helpers import goal_stream, load_trace

TICKS_PER_DEG = 4096 / 360


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def open_url(url: str) -> URLPortHandler:
    for _ in range(100):  # the server may still be starting
        port = URLPortHandler(url)
        try:
            if port.openPort():
                return port
        except serial.SerialException:  # until the socket listens
            pass
        time.sleep(0.05)
    raise AssertionError(f"cannot open {url}")


def test_tcp_listen_loses_no_packet_when_the_client_flushes_both_queues(tmp_path):
    tcp, trace = free_port(), str(tmp_path / "trace.jsonl")
    with sim_bus_process(None, "--listen", f"tcp://127.0.0.1:{tcp}", "--trace", trace):
        port = open_url(f"socket://127.0.0.1:{tcp}")
        ph = PatientPacketHandler(2.0)
        found, result = ph.broadcastPing(port)
        assert result == sdk.COMM_SUCCESS and sorted(found) == [11, 12, 13, 14]
        goals = [2048 + k for k in range(100)]
        for g in goals:
            w = sdk.GroupSyncWrite(port, ph, 116, 4)
            w.addParam(11, list(g.to_bytes(4, "little")))
            port.ser.reset_input_buffer()
            port.ser.reset_output_buffer()     # what loses packets on a pty
            assert w.txPacket() == sdk.COMM_SUCCESS
        assert ph.read4ByteTxRx(port, 11, 116)[:2] == (goals[-1], sdk.COMM_SUCCESS)
        port.closePort()
        _, ticks = goal_stream(load_trace(trace), 11)
    assert list(ticks) == goals


def test_mounting_puts_true_joint_values_at_the_mountings_ticks(tmp_path):
    link, hand, mount = str(tmp_path / "omx"), str(tmp_path / "hand"), tmp_path / "mount.yaml"
    mount.write_text("joints:\n  waist: {zero_tick: 1000, direction: -1}\n  elbow: {zero_tick: 3000}\n")
    with sim_bus_process(link, "--hand", hand, "--mounting", str(mount)):
        port = sdk.PortHandler(link)
        assert port.openPort() and port.setBaudRate(1_000_000)
        ph = PatientPacketHandler(2.0)
        assert [ph.read4ByteTxRx(port, i, 132)[0] for i in (11, 12, 13)] == [1000, 2048, 3000]  # true zero
        done = subprocess.run([sys.executable, "-m", "robokin", "sim-hand", hand, "pose", "20", "0", "-10", "0"],
                              cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        assert [ph.read4ByteTxRx(port, i, 132)[0] for i in (11, 13)] == [
            round(1000 - 20 * TICKS_PER_DEG), round(3000 - 10 * TICKS_PER_DEG)]
        port.closePort()


def test_bad_mounting_and_listen_are_one_line_exit_2(tmp_path):
    mount = tmp_path / "mount.yaml"
    mount.write_text("joints:\n  wrist2: {zero_tick: 10}\n")
    for extra, needle in ((["--link", str(tmp_path / "l"), "--mounting", str(mount)], "no joint 'wrist2'"),
                          (["--listen", "udp://x:1"], "expected tcp://HOST:PORT"),
                          ([], "needs --link PATH")):
        got = subprocess.run([sys.executable, "-m", "robokin", "sim-bus", OMX, *extra], cwd=ROOT,
                             capture_output=True, text=True, timeout=60)
        assert got.returncode == 2 and needle in got.stderr and "Traceback" not in got.stderr
        assert len(got.stderr.strip().splitlines()) == 1
