"""Following a live stream of joint targets inside the limits: the filter between a jog/follow stream and the goals.

Targets arrive when they arrive (a leader read by hand, a jog), may jump, and may stop. :class:`TrackingFilter`
turns them into one goal a control cycle that never exceeds the velocity, acceleration and per-cycle step limits
and stays inside the joint limits (it brakes for a limit in time):

- :meth:`TrackingFilter.observe` takes each fresh target with the time it was received (and, when it carries one,
  the time it was measured: the leader's read). A least-squares line through the last few targets gives the
  target's velocity and where it is *now* (extrapolated from its last sample by its age, at most
  :data:`MAX_EXTRAPOLATION_S`), or rather in the middle of the cycle the next goal stands for.
- :meth:`TrackingFilter.track` heads for that moving reference: velocity = the reference's velocity (feed-forward)
  plus the fastest closing speed from which the error can still be braked to zero at ``BRAKE_FRACTION · a_max``,
  then clipped to the acceleration, velocity and step limits and to the braking distance of each joint limit.
  Without the feed-forward (the filter that preceded this one) a follower heads for each target as if it had to
  stop there and trails a moving leader by v²/(2·a) of error: 87 ms at 100 Hz on a 0.25 Hz, 20° sine
  (BENCHMARKS.md, "Teleoperation").
- :meth:`TrackingFilter.step` heads for a fixed target and stops there (the hold after a stale stream or a stop:
  the target is :meth:`stopping_point`).
- :meth:`TrackingFilter.brake` brakes every joint to rest at the filter's acceleration limit; :meth:`braking_path`
  is the goals it would write, to check before a goal is sent (a workspace guard), :meth:`save` and
  :meth:`restore` take back a goal that was computed and not sent.

Units: SI (rad or m, per s, per s²), seconds on whatever one clock the caller uses.
"""

from __future__ import annotations

import collections
import copy
from dataclasses import dataclass

import numpy as np

ACCEL_FRACTION = 0.95
"""Speed changes by at most this fraction of ``a_max``: the rest is margin for the jitter between the host's clock,
on which the filter steps, and the wire's, on which the servos receive the goals."""
BRAKE_FRACTION = 0.8
"""Braking is planned at this fraction of ``a_max``: the last step onto a target then stays within ``a_max``."""
VELOCITY_WINDOW_S = 0.1
"""The targets of the last this-long (at least two) make the least-squares line that estimates the target's
velocity: long enough that a tick of noise in a target barely moves it, short enough to follow a hand."""
MAX_SAMPLE_GAP_S = 0.25
"""Targets further apart than this start a new estimate (the stream paused: its old velocity means nothing)."""
MAX_EXTRAPOLATION_S = 0.05
"""The reference is extrapolated from the last target by at most this long (a late stream is not guessed on)."""
MAX_LATE_CYCLES = 4.0
"""A late cycle of :meth:`TrackingFilter.track` is stepped by at most this many nominal cycles (its step may be
this many times ``step_max``: ``step_max`` is a speed per nominal cycle, which a late cycle does not exceed)."""
HOLD_MIDPOINT = 0.5
"""A goal stands for a cycle: it is the reference at this fraction of the cycle ahead (its middle), so the
staircase of goals the servo follows is centred on the reference instead of trailing it by half a cycle."""
MIN_CYCLE_FRACTION = 0.25
"""A cycle that came early is stepped by at least this fraction of a nominal cycle."""
CLOSING_TIME_S = 0.05
"""Small errors close at error / this (a tick of noise in the targets is not chased at full acceleration)."""


@dataclass(frozen=True)
class FilterLimits:
    """Per-joint limits of the filter (SI: rad or m, per s, per s²; ``step_max`` per cycle)."""

    lower: np.ndarray
    upper: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    step_max: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.lower)
        for name in ("upper", "v_max", "a_max", "step_max"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (n,):
                raise ValueError(f"{name} needs {n} values, got shape {v.shape}")
            if name != "upper" and not np.all(v > 0):
                raise ValueError(f"{name} must be > 0, got {v.tolist()}")


def reach_speed(distance: np.ndarray, a_max: np.ndarray, dt_s: float) -> np.ndarray:
    """The fastest speed (≥ 0) from which braking by ``BRAKE_FRACTION · a_max`` a cycle stops within
    ``distance`` (≥ 0): the speed m·b·dt with b·dt²·m(m+1)/2 = distance."""
    a_dt = BRAKE_FRACTION * a_max * dt_s
    return a_dt * (np.sqrt(1.0 + 8.0 * np.maximum(distance, 0.0) / (a_dt * dt_s)) - 1.0) / 2.0


class TargetEstimate:
    """Where a stream of targets is and how fast it moves, from the targets of the last :data:`VELOCITY_WINDOW_S`."""

    def __init__(self) -> None:
        self._samples: collections.deque[tuple[float, float, np.ndarray]] = collections.deque()

    def add(self, q: np.ndarray, t_rx_s: float, t_origin_s: float | None = None) -> None:
        """A target received at ``t_rx_s`` (the caller's clock); ``t_origin_s`` the time it was measured on its
        own clock (differences only are used, so that clock may be another machine's). A target measured no later
        than the last one is ignored."""
        t_meas = t_rx_s if t_origin_s is None else t_origin_s
        if self._samples:
            gap_s = t_meas - self._samples[-1][1]
            if gap_s <= 0.0:  # the same reading again (a server republishing it), or one overtaken: no news
                return
            if gap_s > MAX_SAMPLE_GAP_S:
                self._samples.clear()
        self._samples.append((t_rx_s, t_meas, np.array(q, dtype=float)))
        while len(self._samples) > 2 and t_meas - self._samples[0][1] > VELOCITY_WINDOW_S:
            self._samples.popleft()

    def clear(self) -> None:
        self._samples.clear()

    def reference(self, t_now_s: float) -> tuple[np.ndarray, np.ndarray] | None:
        """(position, velocity) of the target at ``t_now_s`` (the receive clock), or None before any target."""
        if not self._samples:
            return None
        t_rx, _, q_last = self._samples[-1]
        if len(self._samples) < 2:
            return q_last.copy(), np.zeros_like(q_last)
        t = np.array([s[1] for s in self._samples])
        q = np.stack([s[2] for s in self._samples])
        tc = t - t[-1]
        tm = tc.mean()
        slope = ((tc - tm)[:, None] * (q - q.mean(axis=0))).sum(axis=0) / ((tc - tm) ** 2).sum()
        q_fit_last = q.mean(axis=0) + slope * (0.0 - tm)
        age = min(max(t_now_s - t_rx, 0.0), MAX_EXTRAPOLATION_S)
        return q_fit_last + slope * age, slope


class TrackingFilter:
    """A target follower that never exceeds ``v_max``, ``a_max`` or ``step_max`` and stays inside the joint
    limits (see the module docstring). ``q``, ``v``: the last goal and its velocity (SI)."""

    def __init__(self, limits: FilterLimits, q0: np.ndarray) -> None:
        self.limits = limits
        self.q = np.clip(np.asarray(q0, dtype=float), limits.lower, limits.upper)
        self.v = np.zeros_like(self.q)
        self.estimate = TargetEstimate()
        self._t_last_s: float | None = None
        self._dt_last_s = 0.0

    def observe(self, q_target: np.ndarray, t_rx_s: float, t_origin_s: float | None = None) -> None:
        """A fresh target (SI), received at ``t_rx_s``; ``t_origin_s`` when it was measured (see
        :meth:`TargetEstimate.add`)."""
        self.estimate.add(q_target, t_rx_s, t_origin_s)

    def stopping_point(self) -> np.ndarray:
        """Where the joints come to rest decelerating at ``a_max`` from the current velocity."""
        lim = self.limits
        return np.clip(self.q + self.v * np.abs(self.v) / (2 * lim.a_max), lim.lower, lim.upper)

    def track(self, dt_s: float, t_now_s: float) -> np.ndarray:
        """The next goal (SI) toward the observed targets' reference at ``t_now_s``; holds still before any.
        ``dt_s`` is the nominal cycle; each cycle is stepped by the time that really passed since the last call
        (a loaded machine's cycles come late, and the next one early), up to :data:`MAX_LATE_CYCLES` cycles: the
        goals keep pace with the leader in real time and inside the limits on the wire's clock, and a stall is
        not followed by a burst."""
        cycle_s = dt_s
        if self._t_last_s is not None:
            dt_s = min(max(t_now_s - self._t_last_s, MIN_CYCLE_FRACTION * dt_s), MAX_LATE_CYCLES * dt_s)
        self._t_last_s = t_now_s
        ref = self.estimate.reference(t_now_s + HOLD_MIDPOINT * cycle_s)
        if ref is None:
            return self._advance(np.zeros_like(self.q), dt_s, cycle_s)
        lim = self.limits
        q_ref, v_ref = ref
        inside = np.clip(q_ref, lim.lower, lim.upper)
        v_ref = np.where(inside == q_ref, np.clip(v_ref, -lim.v_max, lim.v_max), 0.0)
        e = inside - v_ref * dt_s - self.q  # this cycle's goal is for now: measured from the last goal's time
        closing = np.sign(e) * np.minimum(reach_speed(np.abs(e), lim.a_max, dt_s),
                                          np.abs(e) / max(dt_s, CLOSING_TIME_S))
        return self._advance(v_ref + closing, dt_s, cycle_s)  # the reference's speed, closing the error relative to it

    def step(self, target: np.ndarray, dt_s: float) -> np.ndarray:
        """The next goal (SI) toward the fixed ``target``, arriving at rest (cycles of ``dt_s``, however late)."""
        self._t_last_s = None
        lim = self.limits
        e = np.clip(np.asarray(target, dtype=float), lim.lower, lim.upper) - self.q
        v_des = np.sign(e) * np.minimum(reach_speed(np.abs(e), lim.a_max, dt_s), np.abs(e) / dt_s)
        return self._advance(v_des, dt_s, dt_s)

    def brake(self, dt_s: float) -> np.ndarray:
        """The next goal (SI) braking each joint from its velocity to rest, by ``ACCEL_FRACTION · a_max`` a cycle
        of ``dt_s`` (the most the filter changes a speed by; the first cycle's change as :meth:`_advance` allows
        it after the last step), inside the joint limits: the second row of :meth:`braking_path`."""
        path = self.braking_path(dt_s)
        q_new = path[min(1, len(path) - 1)]
        self.v = (q_new - self.q) / dt_s
        self.q = q_new
        self._t_last_s, self._dt_last_s = None, dt_s
        return q_new

    def braking_path(self, dt_s: float) -> np.ndarray:
        """The goals (M, n), SI, braking cycle by cycle from the last goal until every joint is at rest (the
        first row is the last goal, the last the stopping point): the goals :meth:`brake` writes, to within
        the rounding of floats. The filter itself does not change."""
        lim = self.limits
        dv = ACCEL_FRACTION * lim.a_max * dt_s
        dv_first = ACCEL_FRACTION * lim.a_max * (dt_s + self._dt_last_s) / 2
        speed = np.abs(self.v)
        cycles = int(np.max(np.ceil(np.maximum(speed - dv_first, 0.0) / dv))) + 1 if np.any(speed > 0) else 0
        k = np.arange(cycles)[:, None]
        speeds = np.maximum(speed - dv_first - k * dv, 0.0)  # (cycles, n): each cycle's speed, down to 0
        steps = np.sign(self.v) * speeds * dt_s
        return np.vstack([self.q[None], np.clip(self.q + np.cumsum(steps, axis=0), lim.lower, lim.upper)])

    def save(self) -> TrackingFilter:
        """The filter's state (last goal, its velocity, its cycle's timing) for :meth:`restore`; the target
        estimate is shared, not saved."""
        return copy.copy(self)  # _advance and brake rebind q, v: the copy keeps the old arrays

    def restore(self, saved: TrackingFilter) -> None:
        """Back to the state :meth:`save` returned (a goal computed since then is taken back, never sent)."""
        self.q, self.v = saved.q, saved.v
        self._t_last_s, self._dt_last_s = saved._t_last_s, saved._dt_last_s

    def _advance(self, v_des: np.ndarray, dt_s: float, cycle_s: float) -> np.ndarray:
        """Move at ``v_des`` for ``dt_s`` as far as the limits let: acceleration, velocity, the step limit (per
        nominal cycle ``cycle_s``: a late cycle may step that much more, never faster), braking for a joint limit."""
        lim = self.limits
        # two steps' velocities stand (their lengths)/2 apart in time
        dv_max = ACCEL_FRACTION * lim.a_max * (dt_s + self._dt_last_s) / 2
        v_new = np.clip(v_des, self.v - dv_max, self.v + dv_max)
        v_cap = np.minimum(lim.v_max, lim.step_max / cycle_s)
        v_new = np.clip(v_new, -np.minimum(v_cap, reach_speed(self.q - lim.lower, lim.a_max, dt_s)),
                        np.minimum(v_cap, reach_speed(lim.upper - self.q, lim.a_max, dt_s)))
        q_new = np.clip(self.q + v_new * dt_s, lim.lower, lim.upper)
        self.v = (q_new - self.q) / dt_s
        self.q = q_new
        self._dt_last_s = dt_s
        return q_new

    @property
    def at_rest(self) -> bool:
        return bool(np.all(self.v == 0.0))
