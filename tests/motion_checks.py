"""The goal stream the simulated servos received, with the simulator's own timestamps, and its velocity and
acceleration measured over windows of that clock (never a nominal dt)."""

from __future__ import annotations

import itertools

import numpy as np

from drivers.joints import JointMapping

GOAL_POSITION_P2 = 116


def goal_stream(sim, mappings: list[JointMapping], since: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(t_s (N,), q (N, n)): every SYNC_WRITE of Goal Position the servos received (from log entry
    ``since`` on), in joint units, at the bus time it arrived."""
    t, rows = [], []
    by_id = {m.servo_id: m for m in mappings}
    last = {}
    for ins in list(sim.log)[since:]:
        if ins.inst != 0x83 or ins.params[0] | ins.params[1] << 8 != GOAL_POSITION_P2:
            continue
        body = ins.params[4:]
        for k in range(0, len(body), 5):
            last[body[k]] = int.from_bytes(body[k + 1:k + 5], "little", signed=True)
        if set(last) >= set(by_id):
            t.append(ins.t_s)
            rows.append([by_id[i].from_ticks(last[i]) for i in sorted(by_id)])
    return np.array(t), np.array(rows)


TICK_RAD = 2 * np.pi / 4096


def rounding_allowance(w_s: float = 0.25, tick: float = TICK_RAD) -> tuple[float, float]:
    """How much one-tick rounding of the goals can add to :func:`windowed`'s velocity and acceleration."""
    return tick / w_s, 2 * tick / w_s ** 2


BUNCH = 0.4
"""A goal whose successor reached the servos within this fraction of the stream's median spacing was queued on
the way (the pty's kernel worker starved, a USB adapter's latency timer) and superseded on arrival: only the last
of such a bunch is kept (an arrival can be late, never early, so the last is the least delayed). Measured on a
loaded machine: after a 49 ms stall four goals sent ~13 ms apart arrived within 2.3 ms, which fits over their
arrival times read as 1.3 a_max."""


def unbunched(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The stream without the goals superseded on arrival (:data:`BUNCH`)."""
    if len(t) < 3:
        return t, q
    dt = np.diff(t)
    keep = np.ones(len(t), dtype=bool)
    keep[:-1] = dt >= BUNCH * float(np.median(dt))
    return t[keep], q[keep]


ACROSS_S = 0.03
"""The velocity across a stall is measured from a goal this long before it to one this long after it: a host
that jumps ahead after a stall still shows, and a goal that reached the servos a few ms late (their arrival
stamps jitter that much on a loaded machine) no longer reads as 1.12 v_max from a single pair of goals (seen
in a follow test: 101 deg/s on 90)."""


def segments(t: np.ndarray, gap_s: float = 0.02) -> list[slice]:
    """The stream cut where the host sent nothing for longer than ``gap_s`` (a stall: the servos stood at the
    last goal meanwhile, which no host can prevent; what the host sends after it is checked)."""
    cuts = [0, *(np.flatnonzero(np.diff(t) > gap_s) + 1).tolist(), len(t)]
    return [slice(a, b) for a, b in itertools.pairwise(cuts) if b - a > 1]


def _fits(t: np.ndarray, q: np.ndarray, w_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration (N', n) over every window of ``w_s`` seconds: the slope of a least-squares
    line (a weighted mean of the pairwise slopes, so never above the fastest pair) and twice the leading
    coefficient of a least-squares quadratic. One packet that reached the bus a few ms late barely moves a
    fit; a burst or a velocity step shows."""
    vs, acs = [], []
    j = 0
    for i in range(len(t)):
        while j < len(t) and t[j] - t[i] < w_s:
            j += 1
        if j >= len(t):
            break
        tt = t[i:j + 1] - 0.5 * (t[i] + t[j])
        A = np.stack([np.ones_like(tt), tt, tt * tt], axis=1)
        vs.append(np.linalg.lstsq(A[:, :2], q[i:j + 1], rcond=None)[0][1])
        acs.append(2 * np.linalg.lstsq(A, q[i:j + 1], rcond=None)[0][2])
    n = q.shape[1]
    return np.array(vs).reshape(-1, n), np.array(acs).reshape(-1, n)


def windowed(t: np.ndarray, q: np.ndarray, w_s: float = 0.25, gap_s: float = 0.02
             ) -> tuple[np.ndarray, np.ndarray]:
    """(|velocity| max per joint, |acceleration| max per joint) of the goal stream on its own clock, from
    quadratic fits over windows of ``w_s`` seconds inside each stall-free :func:`segments` piece; velocity
    also from the positions across each stall (:data:`ACROSS_S`; a burst after one shows). Goals superseded
    on arrival are left out first (:func:`unbunched`)."""
    t, q = unbunched(t, q)
    n = q.shape[1]
    vmax, amax = np.zeros(n), np.zeros(n)
    for seg in segments(t, gap_s):
        v, a = _fits(t[seg], q[seg], w_s)
        if len(v):
            vmax, amax = np.maximum(vmax, np.abs(v).max(axis=0)), np.maximum(amax, np.abs(a).max(axis=0))
    for g in np.flatnonzero(np.diff(t) > gap_s):
        a = max(int(np.searchsorted(t, t[g] - ACROSS_S, side="right")) - 1, 0)
        b = min(int(np.searchsorted(t, t[g + 1] + ACROSS_S)), len(t) - 1)
        vmax = np.maximum(vmax, np.abs(q[b] - q[a]) / (t[b] - t[a]))
    return vmax, amax


def trace_goal_stream(records: list[dict], mappings: list[JointMapping], address: int = GOAL_POSITION_P2
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(t_s (N,), q (N, n)) from a bus trace (``robokin sim-bus --trace``): every SYNC_WRITE of Goal Position
    that reached every servo, in joint units, at the bus time it arrived."""
    t, rows = [], []
    for r in records:
        if r["inst"] == "SYNC_WRITE" and r["address"] == address and all(str(m.servo_id) in r["values"]
                                                                          for m in mappings):
            t.append(r["t"])
            rows.append([m.from_ticks(r["values"][str(m.servo_id)]) for m in mappings])
    return np.array(t), np.array(rows).reshape(-1, len(mappings))
