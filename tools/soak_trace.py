"""The soak's servo-side measurements: the goal stream as the servos received it, and the platform's own floor.

The goal stream comes from ``robokin sim-bus --trace FILE``: one JSON line per packet the servos received, with
the bus's own timestamps. A streaming cycle sends one SYNC_WRITE of Goal Position and one SYNC_READ of Present
Position, nothing else, so two goal writes with exactly one read between them are consecutive cycles of one
move; anything else between them (settling reads, torque, the next move's first reads) ends a move. (A cycle
that sent something more — a barrier READ to a servo owed the reply to another request, drivers/packets.py — is
left out with it: rare; the report shows it as cycles − moves − intervals.) The
interval between consecutive goal writes is when the servos got their goals: a deadline miss is an interval
over 2 periods. (The host-side interval between ``progress`` callbacks also counts the read-back's wait for a
lost reply, up to 0.8 of a period, on top of the period: it is reported beside this, not instead of it.)

The floor: bare ``time.sleep(period)`` calls in this process, nothing else, counted the same way — what the
machine itself does to a 100 Hz loop (a VM's vCPU descheduled, another process's time slice).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from drivers.control_table import Register, model


def position_addresses(model_name: str) -> tuple[int, int]:
    """(Goal Position, Present Position) addresses in ``model_name``'s control table."""
    regs = model(model_name).registers
    return regs[Register.GOAL_POSITION].address, regs[Register.PRESENT_POSITION].address


def goal_intervals(trace: Path, model_name: str) -> list[float]:
    """Intervals (s, bus clock) between consecutive goal SYNC_WRITEs of one move, in trace order, on servos of
    ``model_name`` (its control table names the addresses)."""
    goal_address, present_address = position_addresses(model_name)
    out: list[float] = []
    last_goal_t: float | None = None
    reads_between = 0
    other_between = False
    with trace.open(encoding="utf-8") as f:
        for line in f:
            rec = json.loads(line)
            inst, address = rec["inst"], rec.get("address")
            if inst == "SYNC_WRITE" and address == goal_address:
                if last_goal_t is not None and reads_between == 1 and not other_between:
                    out.append(rec["t"] - last_goal_t)
                last_goal_t, reads_between, other_between = rec["t"], 0, False
            elif inst == "SYNC_READ" and address == present_address:
                reads_between += 1
            else:
                other_between = True
    return out


def goal_stream_report(trace: Path, period_s: float, model_name: str) -> dict:
    """Deadline misses of the goal stream (intervals over 2 periods) as the servos (``model_name``) received it."""
    iv = goal_intervals(trace, model_name)
    misses = sorted((d for d in iv if d > 2 * period_s), reverse=True)
    return {"intervals": len(iv), "deadline_misses": len(misses),
            "deadline_miss_fraction": len(misses) / len(iv) if iv else 0.0,
            "worst_intervals_ms": [round(d * 1e3, 1) for d in misses[:10]],
            "trace_bytes": trace.stat().st_size}


def platform_floor(period_s: float, duration_s: float) -> dict:
    """Bare sleeps of one period for ``duration_s``: how many took over 2 periods (the machine's own misses)."""
    n = max(1, round(duration_s / period_s))
    over: list[float] = []
    t = time.perf_counter()
    for _ in range(n):
        time.sleep(period_s)
        now = time.perf_counter()
        if now - t > 2 * period_s:
            over.append(now - t)
        t = now
    over.sort(reverse=True)
    return {"sleeps": n, "over_2_periods": len(over), "fraction": len(over) / n,
            "worst_ms": [round(d * 1e3, 1) for d in over[:5]], "load1": round(os.getloadavg()[0], 2)}
