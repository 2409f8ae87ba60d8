#!/usr/bin/env python3
"""How long this machine freezes a process now and then: the floor under every timeout on the bus.

A loop sleeps ``--sleep-ms`` (default 2 ms) and records every wake-up that came more than ``--over-ms`` (default
30 ms) after the one before. It runs at real-time priority where the OS allows it (root: SCHED_FIFO 20), so
another process's time slice cannot delay it: what is left is the machine itself (a VM's vCPU descheduled by
its host, which a guest does not see as steal time). The SDK waits ~35 ms for a status packet; a freeze longer
than the driver's retries cover fails a read (``drivers.bus.RETRY_WINDOW_S``).

    python3 tools/dev.py robokin --help >/dev/null; .venv/bin/python tools/bench_freeze.py --seconds 60 [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time


def raise_priority() -> str:
    """Real-time FIFO scheduling where allowed; the name of what was applied."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(20))
        return "SCHED_FIFO 20"
    except (AttributeError, PermissionError, OSError):
        return "normal priority (real-time not allowed)"


def measure(seconds: float, sleep_s: float, over_s: float) -> dict:
    """Wake-ups later than ``over_s`` after the previous one, over ``seconds``."""
    gaps_ms: list[float] = []
    t_end = time.monotonic() + seconds
    prev = time.monotonic()
    wakeups = 0
    while prev < t_end:
        time.sleep(sleep_s)
        now = time.monotonic()
        wakeups += 1
        if now - prev > over_s:
            gaps_ms.append((now - prev) * 1e3)
        prev = now
    gaps_ms.sort(reverse=True)
    return {"seconds": seconds, "wakeups": wakeups, "over_ms": over_s * 1e3, "freezes": len(gaps_ms),
            "per_minute": round(len(gaps_ms) * 60 / seconds, 1),
            "over_100_ms": sum(g > 100 for g in gaps_ms), "over_200_ms": sum(g > 200 for g in gaps_ms),
            "worst_ms": [round(g) for g in gaps_ms[:8]], "frozen_fraction": round(sum(gaps_ms) / 1e3 / seconds, 4)}


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="how long to watch (default 60 s)")
    ap.add_argument("--sleep-ms", type=float, default=2.0, help="each sleep (default 2 ms)")
    ap.add_argument("--over-ms", type=float, default=30.0, help="a wake-up later than this is a freeze (30 ms)")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    args = ap.parse_args(argv)
    if not (args.seconds > 0 and args.sleep_ms > 0 and args.over_ms > args.sleep_ms):
        print("bench_freeze: error: need --seconds > 0, --sleep-ms > 0 and --over-ms > --sleep-ms", file=sys.stderr)
        return 2
    priority = raise_priority()
    out = {"priority": priority, "load1_start": round(os.getloadavg()[0], 2),
           **measure(args.seconds, args.sleep_ms / 1e3, args.over_ms / 1e3),
           "load1_end": round(os.getloadavg()[0], 2)}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{out['freezes']} freezes over {args.over_ms:g} ms in {args.seconds:g} s ({out['per_minute']}/min), "
              f"{out['over_100_ms']} over 100 ms, {out['over_200_ms']} over 200 ms, worst {out['worst_ms']} ms, "
              f"frozen {out['frozen_fraction']:.2%} of the time; {priority}, load {out['load1_start']} → "
              f"{out['load1_end']}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
