"""A session with a real (or simulated) arm: the arm model, its bus and the joint ↔ tick mappings together.

    with robokin.connect("configs/openmanipulator_x.yaml", sim=True) as arm:
        print(arm.read_joints())                     # rad / m, from the servos
        report = arm.move_to([0.2, 0.0, 0.1])        # IK → plan → stream → verify
        print(report.reached, report.position_m)

The pipeline of :meth:`ArmSession.move_to`: read the present positions, bring any joint that is outside its
limits back inside at its own limits, solve IK seeded from there (nearest solution), plan a synchronised
minimum-jerk trajectory (or a straight line) inside the velocity, acceleration and joint limits, and only then
touch the servos: Goal = Present by acknowledged write and read-back, torque on, stream the plan with
SYNC_WRITE on its own clock (:mod:`robokin.streaming`: no burst after a stall, a stop decelerates at the
limits) while reading positions back (:mod:`robokin.monitor`: a joint that does not follow stops the move),
and verify arrival from the read-back (:mod:`robokin.verify`).
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from drivers.bus import DynamixelBus
from drivers.control_table import Register
from drivers.errors import (
    CommunicationError,
    CorruptReplyError,
    DriverError,
    HardwareAlertError,
    NoReplyError,
    PortError,
    StatusError,
)
from drivers.joints import JointMapping
from robokin.arm import Arm, load_arm
from robokin.calibration import apply_calibration, recorded_frames, resolve_calibration
from robokin.errors import ConfigError, RobokinError
from robokin.monitor import FollowingMonitor
from robokin.planning import Trajectory, concat, into_limits, joint_move, linear_move, min_duration_s
from robokin.servo_check import CheckReport, check_servos
from robokin.servos import bus_settings, joint_limits, joint_mappings
from robokin.streaming import PlanClock, StreamStep

__all__ = ["ArmSession", "MotionError", "MoveInterruptedError", "MoveReport", "TorqueRefusedError", "bus_settings",
           "connect", "joint_limits", "joint_mappings"]
from robokin.verify import arrival, settle

if TYPE_CHECKING:
    from drivers.sim.bus import SimBus

DEFAULT_RATE_HZ = 100.0
DEFAULT_TOLERANCE_M = 0.002
SETTLE_TICKS = 2
"""A joint within this many ticks of its goal has arrived (servos dither by ±1 tick)."""
MISSED_READS = 10
"""A servo that misses this many read-backs in a row mid-move has stopped answering (a miss is read again next
cycle: a loaded host or a noisy cable loses a status packet now and then; 10 cycles are 0.1 s at 100 Hz)."""
READ_BUDGET = 0.8
"""Mid-move, a read-back waits at most this fraction of a cycle for the servos' replies (a lost reply must not
turn into a stall)."""
LIMIT_TOLERANCE_TICKS = 1
"""A joint this close outside its configured limits (rounding of ticks) counts as inside."""


class MotionError(RobokinError):
    """A move stopped on the way: communication lost, a hardware alert, a following error, a lost port. The
    message says which servo and what to do; ``joints`` is where the arm was last seen (rad / m), if known."""

    def __init__(self, message: str, joints: np.ndarray | None = None) -> None:
        super().__init__(message)
        self.joints = joints


class MoveInterruptedError(RobokinError):
    """The move was interrupted (Ctrl-C or :meth:`ArmSession.stop`); the arm decelerated and holds, torque on."""

    def __init__(self, message: str, joints: np.ndarray) -> None:
        super().__init__(message)
        self.joints = joints


class TorqueRefusedError(RobokinError):
    """Torque was not enabled because it would make a joint jump; the message names the joint and the fix."""


@dataclass(frozen=True)
class MoveReport:
    """The outcome of a move: ``position_m`` and ``joints`` come from the servos' read-back positions."""

    reached: bool
    joints: np.ndarray
    position_m: np.ndarray
    error_m: float
    duration_s: float
    target_m: np.ndarray
    cycles: int = 0
    achieved_rate_hz: float = 0.0
    rate_hz: float = DEFAULT_RATE_HZ
    first_motion_s: float = 0.0
    orientation_error_rad: float | None = None
    stalls: int = 0
    """Cycles longer than two periods (the host stalled); the plan resumed on its own time after each."""
    max_cycle_s: float = 0.0
    goal_joints: np.ndarray | None = None
    """Where the plan put the joints (rad / m): compare with ``joints`` to see which one fell short."""
    max_following_error: np.ndarray | None = None
    """Per joint (rad / m), as the monitor measured it (see :class:`robokin.monitor.FollowingMonitor`)."""
    goals: list[np.ndarray] = field(default_factory=list, repr=False)


@dataclass
class _Fault:
    """Why a stream is stopping early; ``hold_ticks``: where a blocked servo is held instead of following the
    deceleration."""

    message: str
    servo_id: int | None = None
    hold_ticks: int | None = None


@dataclass
class _Stream:
    """The state of one streamed move: its plan clock and monitor, the start, what was sent, and how it went."""

    clock: PlanClock
    monitor: FollowingMonitor
    q0: np.ndarray
    sent: list[np.ndarray] = field(default_factory=list)
    fault: _Fault | None = None
    missed: dict[int, int] = field(default_factory=dict)
    """Consecutive read-backs each servo has missed."""
    last_ticks: dict[int, int] = field(default_factory=dict)
    stalls: int = 0
    max_cycle_s: float = 0.0
    t_sent: float = 0.0


class ArmSession:
    """An :class:`Arm` on a :class:`DynamixelBus`. Use as a context manager; ``close()`` is idempotent and
    leaves torque as it is (turning it off would drop a raised arm)."""

    def __init__(self, arm: Arm, bus: DynamixelBus, on_close: Callable[[], None] | None = None,
                 sim: SimBus | None = None) -> None:
        self.arm = arm
        self.bus = bus
        self.sim = sim
        """The in-process simulated bus behind ``bus`` (``connect(..., sim=True)``), else None."""
        self._on_close = on_close
        self.lock = threading.RLock()
        """Held for every bus exchange and for a whole move: one thread talks to the servos at a time."""
        self._stop_request = threading.Event()
        self.moving = False
        """True while a move streams (other threads: read :attr:`last_joints` instead of the bus)."""
        self.last_joints: np.ndarray | None = None
        """The most recent joint values read from the servos (rad / m), by any thread."""
        self.last_read_s = 0.0
        """``time.monotonic()`` of :attr:`last_joints`."""
        self.mappings = joint_mappings(arm.spec)
        self.ids = [m.servo_id for m in self.mappings]
        self.v_max, self.a_max = joint_limits(arm.spec, self.mappings)
        self.check_report: CheckReport | None = None
        """What :meth:`check` read, set and noticed (None until it ran)."""
        self.expected_registers: dict[int, dict[Register, int]] = {}
        """Register values a calibration wrote to the servos, which :meth:`check` verifies."""

    # ---------------------------------------------------------------------------------------------- set-up
    def check(self) -> CheckReport:
        """Every servo answers with its model and is set up as the moves need (see :mod:`robokin.servo_check`);
        raises :class:`~robokin.servo_check.ServoSetupError` listing every problem with its fix."""
        with self.lock:
            self.check_report = check_servos(self.bus, self.arm.spec, self.mappings, self.v_max,
                                             self.expected_registers)
        return self.check_report

    def close(self) -> None:
        self.bus.close()
        if self._on_close is not None:
            self._on_close()
            self._on_close = None

    def __enter__(self) -> ArmSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------------------------------------------- state
    def read_ticks(self, ids: list[int] | None = None, retries: int | None = None) -> dict[int, int]:
        """Present Position ticks of ``ids`` (default all); ``retries`` overrides the bus's."""
        ids = self.ids if ids is None else ids
        with self.lock:
            if self.bus.protocol == 2:
                return self.bus.sync_read(Register.PRESENT_POSITION, ids, retries=retries)
            return {sid: self.bus.read(sid, Register.PRESENT_POSITION, retries=retries) for sid in ids}

    def _joints_of(self, ticks: dict[int, int]) -> np.ndarray:
        return np.array([m.from_ticks(ticks[m.servo_id]) for m in self.mappings])

    def read_joints(self) -> np.ndarray:
        """Present joint values (rad / m) from the servos."""
        q = self._joints_of(self.read_ticks())
        self.last_joints, self.last_read_s = q, time.monotonic()
        return q

    def tool_position_m(self, q: np.ndarray | None = None) -> np.ndarray:
        return self.arm.fk(self.read_joints() if q is None else q)[:3, 3]

    def stop(self) -> None:
        """Ask a running move (in another thread) to decelerate at the acceleration limits and hold; it then
        raises :class:`MoveInterruptedError`. Safe to call from any thread; does nothing when nothing moves."""
        if self.moving:
            self._stop_request.set()

    # ---------------------------------------------------------------------------------------------- torque
    def torque(self, on: bool) -> None:
        """Torque on for every joint — only where nothing can jump: Goal = Present is written with an
        acknowledged write and read back first, and a joint outside its configured or servo limits is refused
        (:class:`TorqueRefusedError`) — or off for every joint (all are tried; one error names those that
        failed)."""
        with self.lock:
            if on:
                self._torque_on(strict=True)
            else:
                self._torque_off()

    def _servo_limits(self, m: JointMapping) -> tuple[int, int] | None:
        report = self.check_report
        state = report.servos.get(m.servo_id) if report else None
        return state.tick_limits if state else None

    def _torque_on(self, strict: bool) -> dict[int, int]:
        """Goal = Present (acknowledged, read back), then torque on; returns the present ticks. ``strict``:
        also refuse a joint outside its configured limits (a move instead brings it inside)."""
        ticks = {sid: self.bus.read(sid, Register.PRESENT_POSITION) for sid in self.ids}
        spec = self.arm.spec
        for i, m in enumerate(self.mappings):
            t = ticks[m.servo_id]
            name = spec.joints[i].name
            lim = self._servo_limits(m)
            if lim is not None and not lim[0] <= t <= lim[1]:
                raise TorqueRefusedError(
                    f"joint {name!r} (servo {m.servo_id}) is at tick {t}, outside the servo's position limits "
                    f"[{lim[0]}, {lim[1]}]: the servo would refuse Goal = Present and drive back at full speed; "
                    "with torque off, move it inside by hand (or widen the servo's limits)")
            lo, hi = sorted((m.to_ticks(m.lower), m.to_ticks(m.upper)))
            if strict and not lo - LIMIT_TOLERANCE_TICKS <= t <= hi + LIMIT_TOLERANCE_TICKS:
                unit = spec.angle_unit if spec.joints[i].is_revolute else spec.length_unit
                f = unit.to_si
                raise TorqueRefusedError(
                    f"joint {name!r} (servo {m.servo_id}) is at {m.from_ticks(t) / f:.4g} {unit.value}, outside its "
                    f"limits [{m.lower / f:.4g}, {m.upper / f:.4g}] {unit.value}: torque stays off; move it inside "
                    "by hand, or use 'robokin move'/'home', which bring it inside at the joint's own limits")
        for sid, t in ticks.items():
            try:
                self.bus.write(sid, Register.GOAL_POSITION, t)
            except StatusError as exc:
                raise TorqueRefusedError(f"servo {sid} refused Goal Position = its present {t} ({exc.name}); "
                                         "torque stays off") from None
            back = self.bus.read(sid, Register.GOAL_POSITION)
            if back != t:
                raise TorqueRefusedError(f"servo {sid}: Goal Position reads back {back}, not the present {t}; "
                                         "torque stays off")
        for sid in self.ids:
            self.bus.write(sid, Register.TORQUE_ENABLE, 1)
        return ticks

    def _torque_off(self) -> None:
        failed = []
        for sid in self.ids:
            try:
                self.bus.write(sid, Register.TORQUE_ENABLE, 0)
            except HardwareAlertError:  # written and answered: the alert bit reports a latched error, whose
                pass  # shutdown has turned torque off already
            except DriverError as exc:
                failed.append(f"servo {sid} ({exc})")
        if failed:
            raise MotionError("torque off failed for " + "; ".join(failed) + "; the other servos are off")

    # ---------------------------------------------------------------------------------------------- planning
    def plan_to(self, target: np.ndarray, q_now: np.ndarray, *, linear: bool = False, rate_hz: float,
                duration_s: float | None = None, speed_m_s: float | None = None) -> tuple[np.ndarray, Trajectory]:
        """(goal joints, trajectory) for a point (3,) or pose (4, 4) from where the arm is (``q_now``, which
        may lie outside the limits: the plan first brings it inside); raises before anything moves."""
        inside = into_limits(self.arm, q_now, self.v_max, self.a_max, rate_hz)
        q_seed = inside.q[-1] if inside is not None else np.asarray(q_now, dtype=float)
        res = self.arm.ik(target, q_seed)
        if not res.success:
            raise RobokinError(res.reason if "unreachable" in res.reason
                               else f"no joint values reach the target inside the limits: {res.reason}")
        target = np.asarray(target, dtype=float)
        if linear:
            T_goal = target if target.shape == (4, 4) else None
            p_goal = target[:3, 3] if target.shape == (4, 4) else target
            traj = linear_move(self.arm, q_seed, T_goal, p_goal, self.v_max, self.a_max, rate_hz, duration_s,
                               speed_m_s)
        else:
            dur = duration_s
            if dur is None and speed_m_s:
                dist = float(np.linalg.norm(self.arm.fk(res.q)[:3, 3] - self.arm.fk(q_seed)[:3, 3]))
                dur = max(dist / speed_m_s, min_duration_s(res.q - q_seed, self.v_max, self.a_max))
            traj = joint_move(self.arm, q_seed, res.q, self.v_max, self.a_max, rate_hz, dur)
        return traj.q[-1], (concat(inside, traj) if inside is not None else traj)

    def move_to(self, target: np.ndarray | list, *, linear: bool = False, rate_hz: float = DEFAULT_RATE_HZ,
                duration_s: float | None = None, speed_m_s: float | None = None,
                tolerance_m: float = DEFAULT_TOLERANCE_M, progress: Callable[[float], None] | None = None,
                t_start: float | None = None) -> MoveReport:
        """Put the tool at ``target`` (point (3,) or pose (4, 4), world frame, m). See the module docstring."""
        t_start = time.perf_counter() if t_start is None else t_start
        target = np.asarray(target, dtype=float)
        _, traj = self.plan_to(target, self.read_joints(), linear=linear, rate_hz=rate_hz, duration_s=duration_s,
                               speed_m_s=speed_m_s)
        return self.follow(traj, target, tolerance_m=tolerance_m, progress=progress, t_start=t_start,
                           rate_hz=rate_hz)

    def move_joints(self, q_goal: np.ndarray, *, rate_hz: float = DEFAULT_RATE_HZ, duration_s: float | None = None,
                    tolerance_m: float = DEFAULT_TOLERANCE_M, progress: Callable[[float], None] | None = None,
                    ) -> MoveReport:
        """A joint-space move to ``q_goal`` (rad / m), e.g. home; a joint outside its limits is brought in."""
        t_start = time.perf_counter()
        q_goal = self.arm.check_q(q_goal, within_limits=True, what="goal joints")
        if not rate_hz > 0:
            raise RobokinError(f"rate must be > 0 Hz, got {rate_hz}")
        q_now = self.read_joints()
        inside = into_limits(self.arm, q_now, self.v_max, self.a_max, rate_hz)
        q_from = inside.q[-1] if inside is not None else q_now
        traj = joint_move(self.arm, q_from, q_goal, self.v_max, self.a_max, rate_hz, duration_s)
        traj = concat(inside, traj) if inside is not None else traj
        return self.follow(traj, self.arm.fk(q_goal)[:3, 3], tolerance_m=tolerance_m, progress=progress,
                           t_start=t_start, rate_hz=rate_hz)

    # ---------------------------------------------------------------------------------------------- streaming
    def follow(self, traj: Trajectory, target: np.ndarray, *, tolerance_m: float, rate_hz: float,
               progress: Callable[[float], None] | None = None, t_start: float | None = None) -> MoveReport:
        """Stream a planned trajectory (its first waypoint is where the arm is) and verify arrival."""
        if not rate_hz > 0:
            raise RobokinError(f"rate must be > 0 Hz, got {rate_hz}")
        t_start = time.perf_counter() if t_start is None else t_start
        with self.lock, self._sigint_stops():
            self._stop_request.clear()
            self.moving = True
            try:
                return self._follow(traj, np.asarray(target, dtype=float), tolerance_m, rate_hz, progress, t_start)
            except PortError as exc:
                raise MotionError(f"lost the bus mid-move: {exc}; the servos hold their last goal",
                                  self.last_joints) from None
            finally:
                self.moving = False
                self._stop_request.clear()

    @contextlib.contextmanager
    def _sigint_stops(self) -> Iterator[None]:
        """While a move streams from the main thread, Ctrl-C asks it to stop instead of raising mid-packet."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        old = signal.signal(signal.SIGINT, lambda _s, _f: self._stop_request.set())
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, old)

    def _goal_ticks(self, q: np.ndarray, q_start: np.ndarray) -> dict[int, int]:
        """Joint values → Goal Position ticks, clamped to the limits widened to include ``q_start`` (a move
        that starts outside the limits comes inside along its plan, never in one jump)."""
        out = {}
        for m, v, v0 in zip(self.mappings, q, q_start):
            out[m.servo_id] = m.to_ticks(min(max(v, min(m.lower, v0)), max(m.upper, v0)), clamp=False)
        return out

    def _write_goals(self, goals: dict[int, int]) -> None:
        if not goals:
            return
        if self.bus.protocol == 2:
            self.bus.sync_write(Register.GOAL_POSITION, goals)
        else:
            for sid, g in goals.items():
                self.bus.write(sid, Register.GOAL_POSITION, g)

    def _follow(self, traj: Trajectory, target: np.ndarray, tolerance_m: float, rate_hz: float,
                progress: Callable[[float], None] | None, t_start: float) -> MoveReport:
        self._torque_on(strict=False)
        st = _Stream(PlanClock(traj, self.a_max, 1.0 / rate_hz),
                     FollowingMonitor.for_joints([m.prismatic for m in self.mappings]), traj.q[0])
        t_first = st.t_sent = time.perf_counter()
        while True:
            step = self._cycle(st)
            if progress is not None:
                progress(step.tau_s / max(st.clock.duration_s, 1e-9))
            if step.done:
                break
        if st.fault is not None:
            raise MotionError(st.fault.message, self.last_joints)
        if st.clock.stopping:
            q_hold = self._settle(st.sent[-1], st.q0)
            p_mm = np.round(self.arm.fk(q_hold)[:3, 3] * 1000, 1).tolist()
            raise MoveInterruptedError(f"interrupted: the arm decelerated and holds at {p_mm} mm (torque on)", q_hold)
        elapsed = st.t_sent - t_first
        q_read = self._settle(traj.q[-1], st.q0)
        if self._stop_request.is_set():
            raise MoveInterruptedError("interrupted while settling: the arm holds its goal (torque on)", q_read)
        a = arrival(self.arm, q_read, target, tolerance_m)
        n = len(st.sent)
        return MoveReport(reached=a.reached, joints=q_read, position_m=a.position_m, error_m=a.error_m,
                          duration_s=time.perf_counter() - t_start, target_m=a.target_m, cycles=n,
                          achieved_rate_hz=(n - 1) / elapsed if elapsed > 0 else 0.0, rate_hz=rate_hz,
                          first_motion_s=t_first - t_start, orientation_error_rad=a.orientation_error_rad,
                          stalls=st.stalls, max_cycle_s=st.max_cycle_s, goal_joints=traj.q[-1].copy(),
                          max_following_error=st.monitor.max_lag.copy(), goals=st.sent)

    def _cycle(self, st: _Stream) -> StreamStep:
        """One streaming cycle: wait for the period, advance the plan by the time since the last goal went out
        (measured when this one is computed), send the goal, read back, and stop the plan on a fault."""
        period = st.clock.period_s
        if st.sent:
            wait = st.t_sent + period - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
        dt = time.perf_counter() - st.t_sent if st.sent else 0.0
        if self._stop_request.is_set() and not st.clock.stopping:
            st.clock.stop()
        step = st.clock.step(dt)
        goals = self._goal_ticks(step.q, st.q0)
        if st.fault is not None and st.fault.hold_ticks is not None:  # a blocked joint holds where it stuck
            goals[st.fault.servo_id] = st.fault.hold_ticks
        # (a silent servo still gets the deceleration: if it hears, it stops smoothly with the others)
        self._write_goals(goals)
        t_now = time.perf_counter()
        cycle = t_now - st.t_sent if st.sent else 0.0
        if cycle > st.clock.stall_s:  # this goal went out late: the servos stood at the last one meanwhile
            st.clock.pause()
            st.stalls += 1
        st.max_cycle_s, st.t_sent = max(st.max_cycle_s, cycle), t_now
        st.sent.append(step.q)
        st.monitor.sent(step.q)
        if st.fault is None:
            st.fault = self._watch(st)
            if st.fault is not None:
                st.clock.stop()
        return step

    def _read_back(self, period_s: float) -> dict[int, int]:
        """Present ticks of the servos that answer within the cycle's read budget (absent: missed)."""
        if self.bus.protocol == 2:
            return self.bus.read_positions_for_control(self.ids, timeout_ms=max(2.0, READ_BUDGET * period_s * 1e3))
        out = {}
        for sid in self.ids:
            with contextlib.suppress(NoReplyError, CorruptReplyError):
                out[sid] = self.bus.read(sid, Register.PRESENT_POSITION, retries=0)
        return out

    def _watch(self, st: _Stream) -> _Fault | None:
        """Read back once (no retry: the next cycle reads again); a fault — a servo silent for
        :data:`MISSED_READS` cycles in a row or alerting, a joint that does not follow — or None."""
        try:
            ticks = self._read_back(st.clock.period_s)
        except (CommunicationError, HardwareAlertError) as exc:
            return self._comm_fault(exc)
        for sid in self.ids:
            st.missed[sid] = 0 if sid in ticks else st.missed.get(sid, 0) + 1
            if st.missed[sid] >= MISSED_READS:
                return self._comm_fault(NoReplyError(f"servo {sid}: no status packet in {MISSED_READS} read-backs "
                                                     "in a row", sid, "present_position"))
        st.last_ticks.update(ticks)
        if len(st.last_ticks) < len(self.ids):
            return None  # not every servo has been read yet
        return self._follow_error(st.monitor, dict(st.last_ticks))

    def _comm_fault(self, exc: DriverError) -> _Fault:
        sid = getattr(exc, "servo_id", None)
        what = "stopped answering" if isinstance(exc, CommunicationError) else "raised a hardware alert"
        hint = (f"check its power and cable, then 'robokin servo {self.bus.port_name} {sid} reboot'"
                if sid is not None else "check the bus")
        return _Fault(f"servo {sid} {what} mid-move ({exc}); the other joints decelerated and hold; {hint}", sid)

    def _follow_error(self, monitor: FollowingMonitor, ticks: dict[int, int]) -> _Fault | None:
        q = self._joints_of(ticks)
        self.last_joints, self.last_read_s = q, time.monotonic()
        lag = monitor.check(q)
        if lag is None:
            return None
        sid = self.ids[lag.joint]
        return _Fault(f"joint {self.arm.joint_names[lag.joint]!r} (servo {sid}) lags its trajectory by "
                      f"{lag.lag:.3g} (rad/m, bound {lag.bound:.3g}): blocked? It holds where it is; the other "
                      "joints decelerated and hold", sid, ticks[sid])

    def _settle(self, q_goal: np.ndarray, q_start: np.ndarray) -> np.ndarray:
        tol = np.array([SETTLE_TICKS / m.ticks_per_unit for m in self.mappings])
        goal_ticks = self._goal_ticks(q_goal, q_start)
        goal = self._joints_of(goal_ticks)
        return settle(self.read_joints, goal, tol, interrupted=self._stop_request.is_set)


def connect(config: str | Path | Arm, *, port: str | None = None, sim: bool = False,
            baudrate: int | None = None, check: bool = True, sim_faults=None, wire_timing: bool = False,
            calibration=None, sim_mounting: str | Path | None = None) -> ArmSession:
    """Open a session with the arm of ``config``: on ``port`` (default: the config's ``bus.port``), or on an
    in-process simulated bus built from the config (``sim=True``). Checks every servo (``check``).
    ``calibration``: a servo calibration file (default: the config's ``calibration.file``; False: none).
    ``sim_mounting``: with ``sim``, a mounting file for the simulated servos (the truth a calibration finds)."""
    arm = config if isinstance(config, Arm) else load_arm(config)
    config_spec = arm.spec
    cal = resolve_calibration(arm, calibration)
    if cal is not None:
        arm = Arm(apply_calibration(arm.spec, cal))
    spec = arm.spec
    if not any(j.servo for j in spec.joints):
        raise ConfigError("the config names no servos (joints[*].servo): there is nothing to move",
                          path=spec.path, key="joints")
    rate, protocol = bus_settings(spec)
    rate = baudrate or rate
    on_close = None
    sim_bus: SimBus | None = None
    if sim:
        from robokin.simulated import load_mounting, open_sim  # only a simulated session loads the simulator

        mounting = load_mounting(sim_mounting, config_spec) if sim_mounting else None
        port_name, sim_bus, on_close = open_sim(config_spec, faults=sim_faults, wire_timing=wire_timing,
                                                mounting=mounting)
    else:
        port_name = port or spec.bus.port
        if not port_name:
            raise ConfigError("no port: give --port PATH (or --sim), or set bus.port in the config",
                              path=spec.path, key="bus.port")
    bus = DynamixelBus(port_name, baudrate=rate, protocol=protocol)
    try:
        bus.open()
        session = ArmSession(arm, bus, on_close, sim=sim_bus)
        if cal is not None:
            session.expected_registers = recorded_frames(cal)
        if check:
            session.check()
    except BaseException:
        bus.close()
        if on_close:
            on_close()
        raise
    return session
