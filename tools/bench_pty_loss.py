#!/usr/bin/env python3
"""Packets lost between a client and ``robokin sim-bus`` when the client flushes its port's queues before
every packet (tcflush of both queues, as several hand-written Dynamixel libraries do), per transport.

    .venv/bin/python tools/bench_pty_loss.py [--writes 300] [--period 0.01] [--repeat 3]

A ``robokin sim-bus`` process serves three AX-12A (Protocol 1.0, 1 Mbps) with ``--trace``; the client is the
SDK's PortHandler (pty) or drivers.port.URLPortHandler (``socket://``, the same SDK code), sending broadcast
SYNC_WRITE goals fire-and-forget. Before each packet it calls ``reset_input_buffer()`` and
``reset_output_buffer()`` (pyserial: tcflush TCIFLUSH and TCOFLUSH on a tty; on a socket the first drains
what has arrived, the second does nothing), or only the input one (what the SDK itself does). Applied =
SYNC_WRITE records in the sim-bus trace (what the servos received), read once the client has finished.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import dynamixel_sdk as sdk  # noqa: E402

from drivers.port import URLPortHandler  # noqa: E402

CONFIG = """name: ax_bench
units: {length: mm, angle: deg}
convention: standard
joints:
""" + "".join(f"""  - {{name: j{i}, type: revolute, a: 50, alpha: 0, d: 0, theta: 0, limits: [-100, 100],
     servo: {{id: {i}, model: AX-12A}}}}
""" for i in (1, 2, 3)) + "bus: {baudrate: 1000000, protocol: 1}\n"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_once(tmp: Path, transport: str, flush: str, writes: int, period_s: float) -> int:
    cfg, link, trace = tmp / "ax.yaml", tmp / "ax", tmp / "trace.jsonl"
    cfg.write_text(CONFIG)
    for p in (link, trace):
        if p.exists() or p.is_symlink():
            p.unlink()
    tcp = f"tcp://127.0.0.1:{free_port()}"
    where = ["--link", str(link)] if transport == "pty" else ["--listen", tcp]
    proc = subprocess.Popen([sys.executable, "-m", "robokin", "sim-bus", str(cfg), *where, "--trace", str(trace)],
                            cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(200):
            if trace.exists() and (transport != "pty" or link.is_symlink()):
                break
            time.sleep(0.05)
        time.sleep(0.3)
        port = sdk.PortHandler(str(link)) if transport == "pty" else URLPortHandler(tcp.replace("tcp", "socket"))
        assert port.openPort() and port.setBaudRate(1_000_000)
        ph = sdk.PacketHandler(1.0)
        for k in range(writes):
            w = sdk.GroupSyncWrite(port, ph, 30, 2)
            for sid in (1, 2, 3):
                w.addParam(sid, [(400 + k) & 0xFF, (400 + k) >> 8])
            port.ser.reset_input_buffer()
            if flush == "both":
                port.ser.reset_output_buffer()
            w.txPacket()
            if period_s:
                time.sleep(period_s)
        # a last read-back answers only once everything before it was handled
        for _ in range(20):
            if ph.read2ByteTxRx(port, 1, 30)[1] == sdk.COMM_SUCCESS:
                break
        port.closePort()
        time.sleep(0.3)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)
    lines = trace.read_text().splitlines()
    return sum(1 for line in lines if json.loads(line)["inst"] == "SYNC_WRITE")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--writes", type=int, default=300)
    ap.add_argument("--period", type=float, default=0.01, help="seconds between packets (default 0.01)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"# {platform.node()} {platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}; "
          f"{args.writes} P1.0 broadcast SYNC_WRITEs, {args.period * 1000:g} ms apart")
    print("| transport | client flushes | applied (of each run) | lost |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        for transport in ("pty", "tcp"):
            for flush in ("both", "input"):
                got = [run_once(Path(d), transport, flush, args.writes, args.period) for _ in range(args.repeat)]
                lost = sum(args.writes - g for g in got)
                print(f"| {transport} | {'input + output' if flush == 'both' else 'input only (the SDK)'} | "
                      f"{', '.join(map(str, got))} | {lost} of {args.writes * args.repeat} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
