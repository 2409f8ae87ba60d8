#!/usr/bin/env python3
"""Bus benchmark: a control cycle of one SYNC_WRITE (goal positions) + one SYNC_READ (present positions) for
6 servos, through DynamixelBus / dynamixel-sdk, against the simulated bus.

    python3 tools/dev.py bench-bus            # or: .venv/bin/python tools/bench_bus.py --cycles 2000

Modes: in-process unpaced (replies at once; the simulator's own time is measured and taken out, leaving the
host's overhead), in-process with wire timing at 1 Mbps and 4 Mbps (Return Delay Time 0: a reply is readable
only when its bytes would have crossed the wire), and over a pseudo-terminal to a ``robokin sim-bus`` process
(wire timing at 1 Mbps). Wire bytes per cycle: SYNC_WRITE 14 + 6·5 = 44, SYNC_READ 14 + 6 = 20, six replies of
15 = 90: 154 bytes of 10 bits (FAST_SYNC_READ: one 58-byte reply, 122 bytes).
"""

from __future__ import annotations

import argparse
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from drivers.bus import DynamixelBus  # noqa: E402
from drivers.control_table import Register, model  # noqa: E402
from drivers.sim import SimBus, SimServo  # noqa: E402
from drivers.sim.bus import Clock, baud_register_value  # noqa: E402
from drivers.sim.port import register  # noqa: E402

IDS = [1, 2, 3, 4, 5, 6]
WIRE_BYTES = {False: 44 + 20 + 6 * 15, True: 44 + 20 + 10 + 6 * 8}
"""Bytes on the wire per cycle: a FAST_SYNC_READ answers with one packet of 10 + 6 × (ERR ID data CRC)."""


def wire_time_s(baudrate: int, fast: bool) -> float:
    return WIRE_BYTES[fast] * 10 / baudrate


def make_sim(baudrate: int, wire_timing: bool) -> SimBus:
    servos = []
    for i in IDS:
        s = SimServo(model("XM430-W350"), i)
        s.set(Register.BAUD_RATE, baud_register_value(s, baudrate))
        s.set(Register.RETURN_DELAY_TIME, 0)
        servos.append(s)
    return SimBus(servos, clock=Clock(1.0), wire_timing=wire_timing)


class TimedFeed:
    """Accumulates the time the simulator spends answering (to separate it from the host's time)."""

    def __init__(self, sim: SimBus) -> None:
        self.total = 0.0
        self._feed = sim.feed

        def feed(data: bytes, baudrate: float):
            t0 = time.perf_counter()
            try:
                return self._feed(data, baudrate)
            finally:
                self.total += time.perf_counter() - t0

        sim.feed = feed  # type: ignore[method-assign]


def cycles(bus: DynamixelBus, n: int, fast: bool) -> float:
    goals = {i: 2048 + 10 * i for i in IDS}
    for _ in range(20):  # warm-up
        bus.sync_write(Register.GOAL_POSITION, goals)
        bus.sync_read(Register.PRESENT_POSITION, IDS, fast=fast)
    t0 = time.perf_counter()
    for k in range(n):
        goals[1] = 2048 + (k % 100)
        bus.sync_write(Register.GOAL_POSITION, goals)
        bus.sync_read(Register.PRESENT_POSITION, IDS, fast=fast)
    return (time.perf_counter() - t0) / n


def in_process(baudrate: int, wire_timing: bool, n: int, fast: bool) -> dict:
    sim = make_sim(baudrate, wire_timing)
    timer = TimedFeed(sim)
    url = register(f"bench-{baudrate}-{wire_timing}-{fast}", sim)
    with DynamixelBus(url, baudrate=baudrate) as bus:
        bus.connect({i: "XM430-W350" for i in IDS})
        timer.total = 0.0
        per = cycles(bus, n, fast)
    sim_per = timer.total / (n + 20)
    return {"per_cycle_s": per, "sim_s": sim_per}


def over_pty(n: int, fast: bool) -> dict | None:
    cfg = Path(tempfile.mkdtemp()) / "six.yaml"
    joints = "\n".join(f"  - {{name: j{i}, type: revolute, a: 0.1, limits: [-90, 90], "
                       f"servo: {{id: {i}, model: XM430-W350}}}}" for i in IDS)
    cfg.write_text(f"name: six\nsource: benchmark\nbus: {{baudrate: 1000000}}\njoints:\n{joints}\n")
    link = str(cfg.parent / "link")
    proc = subprocess.Popen([sys.executable, "-m", "robokin", "sim-bus", str(cfg), "--link", link, "--wire-timing"],
                            cwd=ROOT, stderr=subprocess.DEVNULL)
    try:
        for _ in range(200):
            if os.path.islink(link):
                break
            time.sleep(0.05)
        with DynamixelBus(link) as bus:
            bus.connect({i: "XM430-W350" for i in IDS})
            for i in IDS:
                bus.write(i, Register.RETURN_DELAY_TIME, 0)
            return {"per_cycle_s": cycles(bus, n, fast), "sim_s": None}
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cycles", type=int, default=2000, help="control cycles per mode (default 2000)")
    ap.add_argument("--no-pty", action="store_true", help="skip the pseudo-terminal mode")
    args = ap.parse_args()
    rows = []
    for fast in (False, True):
        kind = "fast sync read" if fast else "sync read"
        r = in_process(1_000_000, False, args.cycles, fast)
        rows.append(("in-process, unpaced", kind, fast, r, None))
        for baud in (1_000_000, 4_000_000):
            rows.append((f"in-process, wire timing {baud // 1_000_000} Mbps", kind, fast,
                         in_process(baud, True, args.cycles, fast), baud))
        if not args.no_pty:
            r = over_pty(max(200, args.cycles // 4), fast)
            if r:
                rows.append(("pty to robokin sim-bus, wire timing 1 Mbps", kind, fast, r, 1_000_000))
    print(f"Python {platform.python_version()}, {platform.machine()}, {platform.platform()}")
    print("| mode | read | cycles/s | time per cycle | wire-time bound | over the bound | simulator's own time |")
    print("|---|---|---|---|---|---|---|")
    for mode, kind, fast, r, baud in rows:
        per = r["per_cycle_s"]
        sim_s = "-" if r["sim_s"] is None else f"{r['sim_s'] * 1e3:.3f} ms"
        if baud is None:
            bound, over = "-", f"host overhead {(per - r['sim_s']) * 1e3:.3f} ms"
        else:
            wire = wire_time_s(baud, fast)
            bound, over = f"{wire * 1e3:.3f} ms ({1 / wire:.0f} Hz)", f"{(per - wire) * 1e3:+.3f} ms"
        print(f"| {mode} | {kind} | {1 / per:.0f} | {per * 1e3:.3f} ms | {bound} | {over} | {sim_s} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
