"""Following a live stream of joint targets (jog, leader–follower) on a session, safely.

A target stream is not a planned trajectory: targets arrive when they arrive, may jump, and may stop. Each
control cycle passes the targets through :class:`~robokin.motion.tracking.TrackingFilter` (velocity feed-forward from
successive targets inside the velocity, acceleration and per-cycle step limits of the arm and its joint limits) and
writes the result as the servos' goals. When no target has arrived for
``stale_s`` (the client vanished, the leader stopped publishing) the filter's target becomes its own stopping
point: the arm decelerates within the acceleration limits and holds, torque on.

With a config ``workspace:``, a target that puts a link below the floor or in a keep-out box is refused when it
is pushed (:attr:`TargetStream.refusal` says why), and the stream keeps one invariant: from the goal just sent,
braking every joint to rest at the filter's acceleration limit takes no link into an obstacle. Each cycle the
filter's next goal is sent only if the step to it and its braking path from there
(:meth:`~robokin.motion.tracking.TrackingFilter.braking_path`: the goals braking would send, one a cycle), as
the servos receive them (rounded to ticks), stay clear, checked densely (no link point moves more than 1 mm
between checks). Otherwise the stream sends the next goal of the last goal's braking path, checked clear the
cycle before, and reports the hold (:attr:`TargetStream.held`; ``on_hold`` once per obstacle while the stream
runs). The filter's goal is tried again every cycle: the arm comes to rest short of the obstacle and follows
again as soon as its targets lead somewhere clear.
"""

from __future__ import annotations

import collections
import contextlib
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drivers.control_table import Register
from drivers.errors import DriverError
from robokin.errors import RobokinError
from robokin.motion.tracking import FilterLimits, TrackingFilter
from robokin.servos.mapping import as_written
from robokin.session.arm_session import ArmSession
from robokin.workspace.guard import planned_contact, workspace_of
from robokin.workspace.path import Contact, Obstacle, check_pose

DEFAULT_STALE_S = 0.2
DEFAULT_STREAM_RATE_HZ = 100.0


@dataclass(frozen=True)
class StreamStats:
    """The state of a target stream and its measured lag: origin time of a target (``t`` it carried, wall
    clock) to the goal write it caused, in ms."""

    active: bool
    targets: int
    lag_median_ms: float | None
    lag_p99_ms: float | None
    ended: str | None
    error: str | None

    def as_dict(self) -> dict:
        return {"active": self.active, "targets": self.targets, "lag_median_ms": self.lag_median_ms,
                "lag_p99_ms": self.lag_p99_ms, "ended": self.ended, "error": self.error}


class TargetStream:
    """Follow targets pushed from any thread (:meth:`push`) on ``session``, in a control thread of its own that
    starts with the first target and ends when the stream goes stale or :meth:`stop` is called (after
    decelerating and holding). ``acquire()``/``release()`` claim the arm's one motion slot (a target that
    arrives while another command moves the arm is refused); ``on_hold(message)`` hears of the stream braking for
    an obstacle, once per obstacle while the stream runs (the message names them, config units)."""

    def __init__(self, session: ArmSession, *, stale_s: float = DEFAULT_STALE_S,
                 rate_hz: float = DEFAULT_STREAM_RATE_HZ, acquire: Callable[[], bool] | None = None,
                 release: Callable[[], None] | None = None, on_cycle: Callable[[], None] | None = None,
                 on_hold: Callable[[str], None] | None = None) -> None:
        if not stale_s > 0 or not rate_hz > 0:
            raise ValueError(f"stale_s and rate_hz must be > 0, got {stale_s}, {rate_hz}")
        self.session = session
        self.stale_s = stale_s
        self.dt_s = 1.0 / rate_hz
        self._acquire = acquire or (lambda: True)
        self._release = release or (lambda: None)
        self._on_cycle = on_cycle
        self._on_hold = on_hold
        self._holds_reported: set[tuple[Obstacle, str | None]] = set()
        self._cv = threading.Condition()
        self._target: np.ndarray | None = None
        self._target_t: float | None = None
        self._target_rx_s = 0.0
        self._fresh = False
        self._stop = False
        self._thread: threading.Thread | None = None
        self.targets = 0
        self.refused = 0
        self.refusal = ""
        """Why the last refused target was refused (another command holds the arm, or the workspace)."""
        self.held: str | None = None
        """Which link the last goal not sent would have taken into which obstacle, itself or braking from it
        (config units; None: the stream never braked for an obstacle)."""
        self.lags_s: collections.deque[float] = collections.deque(maxlen=5000)
        self.ended: str | None = None
        self.error: str | None = None
        arm = session.arm
        self.limits = FilterLimits(arm.lower, arm.upper, session.v_max, session.a_max, session.v_max * self.dt_s)

    @property
    def active(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def push(self, q_target: np.ndarray, t_origin: float | None = None) -> bool:
        """A new target (rad / m, checked by the caller); ``t_origin`` its wall-clock origin for the lag.
        Returns False when refused (another command holds the arm, or the target puts a link into the config's
        workspace obstacles): :attr:`refusal` says which."""
        ws = workspace_of(self.session.arm)
        v = None if ws is None else check_pose(self.session.arm, q_target, ws)
        if v is not None:
            with self._cv:
                self.refused += 1
                self.refusal = v.message(self.session.arm.spec.length_unit)
            return False
        with self._cv:
            self._target = np.asarray(q_target, dtype=float)
            self._target_t = t_origin
            self._target_rx_s = time.monotonic()
            self._fresh = True
            self.targets += 1
            if self.active:
                return True
            if not self._acquire():
                self.refused += 1
                self.refusal = "another command moves the arm"
                return False
            self._stop = False
            self.ended = self.error = None
            self.lags_s.clear()
            self._holds_reported.clear()
            self._thread = threading.Thread(target=self._run, name="robokin-target-stream", daemon=True)
            self._thread.start()
            return True

    def stop(self, wait: bool = True) -> bool:
        """Decelerate and hold now; True if a stream was running."""
        with self._cv:
            was = self.active
            self._stop = True
            th = self._thread
        if wait and th is not None:
            th.join()
        return was

    def stats(self) -> StreamStats:
        lags = np.array(self.lags_s) * 1000.0
        med = round(float(np.median(lags)), 3) if len(lags) else None
        p99 = round(float(np.percentile(lags, 99)), 3) if len(lags) else None
        return StreamStats(self.active, self.targets, med, p99, self.ended, self.error)

    # ------------------------------------------------------------------------------------------ control loop
    def _write(self, q: np.ndarray) -> None:
        s = self.session
        goals = {m.servo_id: m.to_ticks(v) for m, v in zip(s.mappings, q)}
        if s.bus.supports_sync_read:
            s.bus.sync_write(Register.GOAL_POSITION, goals)
        else:
            for sid, g in goals.items():
                s.bus.write(sid, Register.GOAL_POSITION, g)

    def _run(self) -> None:
        s = self.session
        try:
            with s.lock:
                q0 = s.read_joints()
                s.torque(True)
                self._loop(TrackingFilter(self.limits, q0))
        except (DriverError, RobokinError) as exc:
            self.error = " ".join(str(exc).split())
            self.ended = "error"
            with contextlib.suppress(DriverError, RobokinError):
                self._write(s.read_joints())
        finally:
            self._release()

    def _clear_step(self, filt: TrackingFilter, fresh: np.ndarray | None, t_rx_s: float, t_origin_s: float | None,
                    holding_at: np.ndarray | None) -> np.ndarray:
        """The filter's next goal (:func:`_next_goal`) when the step there and the braking from it to rest stay
        clear of the workspace's obstacles (checked densely); else the next goal braking from the last one, whose
        braking was checked clear when it was sent (the cycle's target is taken up again next cycle)."""
        arm = self.session.arm
        if workspace_of(arm) is None:
            return _next_goal(filt, fresh, t_rx_s, t_origin_s, holding_at, self.dt_s)
        sent = filt.save()
        _next_goal(filt, fresh, t_rx_s, t_origin_s, holding_at, self.dt_s)
        path = as_written(self.session.mappings, np.vstack([sent.q[None], filt.braking_path(self.dt_s)]))
        contact = planned_contact(arm, path)
        if contact is None:
            return filt.q
        filt.restore(sent)
        self._report_hold(contact)
        return filt.brake(self.dt_s)

    def _report_hold(self, contact: Contact) -> None:
        """:attr:`held`, and ``on_hold`` the first time the stream brakes for this obstacle."""
        self.held = contact.message(self.session.arm.spec.length_unit)
        key = (contact.obstacle, None if contact.box is None else contact.box.name)
        if key not in self._holds_reported:
            self._holds_reported.add(key)
            if self._on_hold is not None:
                self._on_hold(self.held)

    def _loop(self, filt: TrackingFilter) -> None:
        holding_at: np.ndarray | None = None
        t_next = time.perf_counter()
        while True:
            with self._cv:
                target, t_origin, fresh, t_rx = self._target, self._target_t, self._fresh, self._target_rx_s
                self._fresh = False
                stale = time.monotonic() - self._target_rx_s > self.stale_s
                stop = self._stop
            if stop or stale:
                if holding_at is None:
                    holding_at = filt.stopping_point()
                    self.ended = "stopped" if stop else "stale"
                target = holding_at
            elif holding_at is not None:  # fresh targets again before coming to rest: follow them
                holding_at, self.ended = None, None
            q = self._clear_step(filt, target if fresh else None, t_rx, t_origin, holding_at)
            self._write(q)
            if fresh and t_origin is not None and holding_at is None:
                self.lags_s.append(time.time() - t_origin)
            self.session.read_joints()
            if self._on_cycle is not None:
                self._on_cycle()
            if holding_at is not None and filt.at_rest:
                self._write(filt.q)
                return
            t_next += self.dt_s
            wait = t_next - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            else:
                t_next = time.perf_counter()


def _next_goal(filt: TrackingFilter, fresh: np.ndarray | None, t_rx_s: float, t_origin_s: float | None,
               holding_at: np.ndarray | None, dt_s: float) -> np.ndarray:
    """This cycle's goal: toward the stream's targets (``fresh``: one that arrived since the last cycle, received
    at ``t_rx_s`` on the monotonic clock, measured at ``t_origin_s``), or to rest at ``holding_at``."""
    if fresh is not None:
        filt.observe(fresh, t_rx_s, t_origin_s)
    if holding_at is not None:
        filt.estimate.clear()
        return filt.step(holding_at, dt_s)
    return filt.track(dt_s, time.monotonic())
