#!/usr/bin/env python3
"""What the simulator pays to catch up after bus silence: the time of the first request (a READ of Present
Position, answered in-process by SimBus.feed) after the bus clock jumped by IDLE seconds, six XM430 servos
with torque on, (a) at rest at their goals and (b) in the middle of long slow moves (Profile Velocity 1,
Profile Acceleration 1: minutes to arrive), so the motion model has real work to catch up.

    .venv/bin/python tools/bench_idle.py [--idle 30] [--repeat 200]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from drivers.control_table import Register, model  # noqa: E402
from drivers.sim import SimBus, SimServo  # noqa: E402
from drivers.sim import protocol as proto  # noqa: E402
from drivers.sim.bus import Clock  # noqa: E402


def bus(moving: bool) -> SimBus:
    servos = []
    for i in range(1, 7):
        s = SimServo(model("XM430-W350"), i)
        s.set(Register.BAUD_RATE, 3)
        s.set(Register.TORQUE_ENABLE, 1)
        if moving:
            s.set(Register.PROFILE_VELOCITY, 1)
            s.set(Register.PROFILE_ACCELERATION, 1)
            s.set(Register.OPERATING_MODE, 4)
            s.set(Register.GOAL_POSITION, 1_000_000)
        servos.append(s)
    return SimBus(servos, clock=Clock(None))


def catch_up_ms(idle_s: float, moving: bool, repeat: int) -> list[float]:
    b = bus(moving)
    read = proto.packet2(1, 0x02, bytes([132, 0, 4, 0]))
    out = []
    for _ in range(repeat):
        b.clock.advance(idle_s)
        t0 = time.perf_counter()
        replies = b.feed(read, 1_000_000)
        out.append((time.perf_counter() - t0) * 1000)
        assert replies
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--idle", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=200)
    args = ap.parse_args()
    print(f"# {platform.node()} {platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}, "
          f"Python {platform.python_version()}; first READ after {args.idle:g} s of bus silence, 6 servos")
    print("| servos | median ms | max ms |")
    print("|---|---|---|")
    for moving in (False, True):
        ms = catch_up_ms(args.idle, moving, args.repeat)
        label = "moving (slow profile, mid-move)" if moving else "at rest at their goals"
        print(f"| {label} | {statistics.median(ms):.3f} | {max(ms):.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
