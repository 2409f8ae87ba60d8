"""A session with a real (or simulated) arm: the arm model, its bus and the joint ↔ tick mappings together.

    with robokin.connect("configs/openmanipulator_x.yaml", sim=True) as arm:
        print(arm.read_joints())                     # rad / m, from the servos
        report = arm.move_to([0.2, 0.0, 0.1])        # IK → plan → stream → verify
        print(report.reached, report.position_m)

The pipeline of :meth:`ArmSession.move_to`: read the present positions, solve IK seeded from them (nearest
solution), plan a synchronised minimum-jerk trajectory (or a straight line) inside the velocity,
acceleration and joint limits, and only then touch the servos: Goal = Present, torque on, stream the
waypoints at a fixed rate with SYNC_WRITE while reading positions back with SYNC_READ, stop on a following
error, and verify arrival by FK of the read-back positions.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from drivers.bus import DynamixelBus
from drivers.control_table import Register, model
from drivers.errors import CommunicationError, DriverError, HardwareAlertError
from drivers.joints import JointMapping
from robokin.arm import Arm, load_arm
from robokin.calibration import calibrated_arm
from robokin.errors import ConfigError, RobokinError
from robokin.planning import Trajectory, joint_move, linear_move, min_duration_s

if TYPE_CHECKING:
    from drivers.sim.bus import SimBus
    from robokin.spec import ArmSpec

DEFAULT_RATE_HZ = 100.0
DEFAULT_MAX_ACCEL_RAD_S2 = 4.0
"""Acceleration limit of a revolute joint whose config names none (m/s² for prismatic: a tenth of it)."""
DEFAULT_VELOCITY_FRACTION = 0.5
"""Without a configured max_velocity a joint moves at most at this fraction of its servo's Velocity Limit."""
DEFAULT_TOLERANCE_M = 0.002
DEFAULT_FOLLOWING_ERROR_RAD = math.radians(20.0)
DEFAULT_FOLLOWING_ERROR_M = 0.02
SETTLE_TIMEOUT_S = 3.0


class MotionError(RobokinError):
    """A move stopped on the way: communication lost, a hardware alert, a following error. The message
    says which servo and what to do; ``joints`` is where the arm was last seen (rad / m), if known."""

    def __init__(self, message: str, joints: np.ndarray | None = None) -> None:
        super().__init__(message)
        self.joints = joints


class MoveInterruptedError(RobokinError):
    """The move was interrupted (Ctrl-C); the arm decelerated and holds, torque on."""

    def __init__(self, message: str, joints: np.ndarray) -> None:
        super().__init__(message)
        self.joints = joints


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
    goals: list[np.ndarray] = field(default_factory=list, repr=False)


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
        self.mappings = self._mappings()
        self.ids = [m.servo_id for m in self.mappings]
        self.v_max, self.a_max = self._limits()

    # ---------------------------------------------------------------------------------------------- set-up
    def _mappings(self) -> list[JointMapping]:
        spec = self.arm.spec
        out = []
        for i, j in enumerate(spec.joints):
            if j.servo is None:
                raise ConfigError("every joint needs a servo to move the arm", path=spec.path,
                                  key=f"joints[{i}].servo")
            try:
                m = model(j.servo.model)
            except DriverError as exc:
                raise ConfigError(str(exc), path=spec.path, key=f"joints[{i}].servo.model") from None
            travel = j.servo.travel_per_rev_m
            if not j.is_revolute and travel is None:
                raise ConfigError("a prismatic joint's servo needs travel_per_rev (length per servo turn)",
                                  path=spec.path, key=f"joints[{i}].servo.travel_per_rev")
            out.append(JointMapping(j.servo.id, m, j.limits[0], j.limits[1], zero_tick=j.servo.zero_tick,
                                    direction=j.servo.direction, gear_ratio=j.servo.gear_ratio,
                                    travel_per_rev_m=None if j.is_revolute else travel))
        return out

    def _limits(self) -> tuple[np.ndarray, np.ndarray]:
        v, a = [], []
        for j, m in zip(self.arm.spec.joints, self.mappings):
            vl = m.model.registers.get(Register.VELOCITY_LIMIT)
            servo_v = (vl.default * vl.unit_si if vl else 5.0) / m.gear_ratio  # rad/s of the joint
            if m.prismatic:
                servo_v *= m.travel_per_rev_m / (2 * math.pi)
            v.append(j.max_velocity or DEFAULT_VELOCITY_FRACTION * servo_v)
            a_default = DEFAULT_MAX_ACCEL_RAD_S2 if j.is_revolute else DEFAULT_MAX_ACCEL_RAD_S2 / 10
            a.append(j.max_acceleration or a_default)
        return np.array(v), np.array(a)

    def check(self) -> None:
        """Every configured servo answers with its configured model (one error lists all that do not), and is
        set up as a streaming arm needs: Status Return Level 2 (every instruction answered, so writes are
        confirmed) and Return Delay Time 0 (the default 0.5 ms per reply would take 3 ms of every 6-servo sync
        read; an EEPROM item, so it is changed only while torque is off)."""
        self.bus.connect({m.servo_id: m.model.name for m in self.mappings})
        for m in self.mappings:
            if m.model.has(Register.STATUS_RETURN_LEVEL) and \
                    self.bus.read(m.servo_id, Register.STATUS_RETURN_LEVEL) != 2:
                self.bus.write(m.servo_id, Register.STATUS_RETURN_LEVEL, 2)
            if self.bus.read(m.servo_id, Register.RETURN_DELAY_TIME) != 0 and \
                    self.bus.read(m.servo_id, Register.TORQUE_ENABLE) == 0:
                self.bus.write(m.servo_id, Register.RETURN_DELAY_TIME, 0)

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
    def read_ticks(self) -> dict[int, int]:
        if self.bus.protocol == 2:
            return self.bus.sync_read(Register.PRESENT_POSITION, self.ids)
        return {sid: self.bus.read(sid, Register.PRESENT_POSITION) for sid in self.ids}

    def read_joints(self) -> np.ndarray:
        """Present joint values (rad / m) from the servos."""
        with self.lock:
            ticks = self.read_ticks()
        q = np.array([m.from_ticks(ticks[m.servo_id]) for m in self.mappings])
        self.last_joints, self.last_read_s = q, time.monotonic()
        return q

    def stop(self) -> None:
        """Ask a running move (in another thread) to decelerate at the acceleration limits and hold; it then
        raises :class:`MoveInterruptedError`. Safe to call from any thread; does nothing when nothing moves."""
        if self.moving:
            self._stop_request.set()

    def tool_position_m(self, q: np.ndarray | None = None) -> np.ndarray:
        return self.arm.fk(self.read_joints() if q is None else q)[:3, 3]

    def torque(self, on: bool) -> None:
        """Torque on (after Goal = Present, so nothing jumps) or off for every joint."""
        with self.lock:
            self._torque(on)

    def _torque(self, on: bool) -> None:
        if on:
            self._goal_equals_present()
        for sid in self.ids:
            self.bus.write(sid, Register.TORQUE_ENABLE, 1 if on else 0)

    def _goal_equals_present(self) -> None:
        ticks = self.read_ticks()
        self._write_goals({sid: ticks[sid] for sid in self.ids})

    def _goal_ticks(self, q: np.ndarray) -> dict[int, int]:
        """Joint values (rad / m) → {servo id: Goal Position ticks}, clamped to the limits."""
        return {m.servo_id: m.to_ticks(v) for m, v in zip(self.mappings, q)}

    def _write_goals(self, goals: dict[int, int]) -> None:
        if self.bus.protocol == 2:
            self.bus.sync_write(Register.GOAL_POSITION, goals)
        else:
            for sid, g in goals.items():
                self.bus.write(sid, Register.GOAL_POSITION, g)

    # ---------------------------------------------------------------------------------------------- moving
    def plan_to(self, target: np.ndarray, q_now: np.ndarray, *, linear: bool = False, rate_hz: float,
                duration_s: float | None = None, speed_m_s: float | None = None) -> tuple[np.ndarray, Trajectory]:
        """(goal joints, trajectory) for a point (3,) or pose (4, 4); raises before anything moves."""
        q_seed = np.clip(q_now, self.arm.lower, self.arm.upper)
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
            return traj.q[-1], traj
        dur = duration_s
        if dur is None and speed_m_s:
            dist = float(np.linalg.norm(self.arm.fk(res.q)[:3, 3] - self.arm.fk(q_seed)[:3, 3]))
            dur = max(dist / speed_m_s, min_duration_s(res.q - q_seed, self.v_max, self.a_max))
        return res.q, joint_move(self.arm, q_seed, res.q, self.v_max, self.a_max, rate_hz, dur)

    def move_to(self, target: np.ndarray | list, *, linear: bool = False, rate_hz: float = DEFAULT_RATE_HZ,
                duration_s: float | None = None, speed_m_s: float | None = None,
                tolerance_m: float = DEFAULT_TOLERANCE_M, progress: Callable[[float], None] | None = None,
                t_start: float | None = None) -> MoveReport:
        """Put the tool at ``target`` (point (3,) or pose (4, 4), world frame, m). See the module docstring."""
        t_start = time.perf_counter() if t_start is None else t_start
        target = np.asarray(target, dtype=float)
        q_now = self.read_joints()
        _, traj = self.plan_to(target, q_now, linear=linear, rate_hz=rate_hz, duration_s=duration_s,
                               speed_m_s=speed_m_s)
        return self.follow(traj, target, tolerance_m=tolerance_m, progress=progress, t_start=t_start,
                           rate_hz=rate_hz)

    def move_joints(self, q_goal: np.ndarray, *, rate_hz: float = DEFAULT_RATE_HZ, duration_s: float | None = None,
                    tolerance_m: float = DEFAULT_TOLERANCE_M, progress: Callable[[float], None] | None = None,
                    ) -> MoveReport:
        """A joint-space move to ``q_goal`` (rad / m), e.g. home."""
        t_start = time.perf_counter()
        q_goal = self.arm.check_q(q_goal, within_limits=True, what="goal joints")
        q_now = np.clip(self.read_joints(), self.arm.lower, self.arm.upper)
        traj = joint_move(self.arm, q_now, q_goal, self.v_max, self.a_max, rate_hz, duration_s)
        return self.follow(traj, self.arm.fk(q_goal)[:3, 3], tolerance_m=tolerance_m, progress=progress,
                           t_start=t_start, rate_hz=rate_hz)

    def follow(self, traj: Trajectory, target: np.ndarray, *, tolerance_m: float, rate_hz: float,
               progress: Callable[[float], None] | None = None, t_start: float | None = None) -> MoveReport:
        """Stream a planned trajectory and verify arrival (the motion part of :meth:`move_to`)."""
        with self.lock:
            self._stop_request.clear()
            self.moving = True
            try:
                return self._follow(traj, target, tolerance_m=tolerance_m, rate_hz=rate_hz, progress=progress,
                                    t_start=t_start)
            finally:
                self.moving = False
                self._stop_request.clear()

    def _follow(self, traj: Trajectory, target: np.ndarray, *, tolerance_m: float, rate_hz: float,
                progress: Callable[[float], None] | None = None, t_start: float | None = None) -> MoveReport:
        t_start = time.perf_counter() if t_start is None else t_start
        goals_ticks = [self._goal_ticks(q) for q in traj.q]
        self.torque(True)
        fe_bound = np.array([DEFAULT_FOLLOWING_ERROR_M if m.prismatic else DEFAULT_FOLLOWING_ERROR_RAD
                             for m in self.mappings])
        t0 = time.perf_counter()
        first_motion = t0 - t_start
        sent: list[np.ndarray] = []
        q_read = traj.q[0]
        k = 0
        try:
            for k, ticks in enumerate(goals_ticks):
                wait = t0 + traj.t_s[k] - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                self._write_goals(ticks)
                sent.append(traj.q[k])
                q_read = self._read_or_stop(q_read)
                lag = np.abs(q_read - traj.q[max(0, k - 2)])
                if np.any(lag > fe_bound + np.abs(traj.q[k] - traj.q[max(0, k - 2)])):
                    j = int(np.argmax(lag - fe_bound))
                    self._hold(q_read)
                    raise MotionError(f"joint {self.arm.joint_names[j]!r} (servo {self.ids[j]}) lags its "
                                      f"trajectory by {lag[j]:.3g} (rad/m): blocked? The other joints hold.",
                                      q_read)
                if progress is not None:
                    progress(traj.t_s[k] / max(traj.duration_s, 1e-9))
                if self._stop_request.is_set():
                    raise KeyboardInterrupt
            elapsed = time.perf_counter() - t0
            q_read = self._settle(q_read)
        except KeyboardInterrupt:
            q_hold = self._stop_smoothly(traj, k, q_read)
            p_mm = np.round(self.arm.fk(q_hold)[:3, 3] * 1000, 1).tolist()
            raise MoveInterruptedError(f"interrupted: the arm decelerated and holds at {p_mm} mm (torque on)",
                                       q_hold) from None
        T = self.arm.fk(q_read)
        target = np.asarray(target, dtype=float)
        p_target = target[:3, 3] if target.shape == (4, 4) else target
        err = float(np.linalg.norm(T[:3, 3] - p_target))
        ang = None
        if target.shape == (4, 4):
            c = (np.trace(target[:3, :3].T @ T[:3, :3]) - 1.0) * 0.5
            ang = float(np.arccos(np.clip(c, -1.0, 1.0)))
        return MoveReport(reached=err <= tolerance_m, joints=q_read, position_m=T[:3, 3].copy(), error_m=err,
                          duration_s=time.perf_counter() - t_start, target_m=p_target.copy(),
                          cycles=len(goals_ticks), achieved_rate_hz=(len(goals_ticks) - 1) / elapsed if elapsed > 0
                          else 0.0, rate_hz=rate_hz, first_motion_s=first_motion, orientation_error_rad=ang,
                          goals=sent)

    def _read_or_stop(self, q_last: np.ndarray) -> np.ndarray:
        try:
            return self.read_joints()
        except (CommunicationError, HardwareAlertError) as exc:
            sid = getattr(exc, "servo_id", None)
            others = [m.servo_id for m in self.mappings if m.servo_id != sid]
            try:  # stop the others where they are
                ticks = {s: self.bus.read(s, Register.PRESENT_POSITION) for s in others}
                self._write_goals(ticks)
            except DriverError:
                pass
            what = "stopped answering" if isinstance(exc, CommunicationError) else "raised a hardware alert"
            hint = (f"check its power and cable, then 'robokin servo {self.bus.port_name} {sid} reboot'"
                    if sid is not None else "check the bus")
            raise MotionError(f"servo {sid} {what} mid-move ({exc}); the other joints hold; {hint}",
                              q_last) from None

    def _hold(self, q: np.ndarray) -> None:
        with contextlib.suppress(DriverError):
            self._write_goals(self._goal_ticks(q))

    def _settle(self, q_read: np.ndarray) -> np.ndarray:
        deadline = time.perf_counter() + SETTLE_TIMEOUT_S
        goal = None
        while time.perf_counter() < deadline:
            q_new = self._read_or_stop(q_read)
            if goal is not None and np.max(np.abs(q_new - goal)) < 1e-6:
                return q_new
            goal = q_new
            time.sleep(0.02)
        return q_read

    def _stop_smoothly(self, traj: Trajectory, k: int, q_read: np.ndarray) -> np.ndarray:
        """Decelerate from the commanded velocity to rest within the acceleration limits, then hold."""
        k = min(k, len(traj.q) - 1)
        q_cmd = traj.q[k]
        v = (traj.q[k] - traj.q[k - 1]) / (traj.t_s[k] - traj.t_s[k - 1]) if k > 0 else np.zeros(self.arm.dof)
        t_stop = float(np.max(np.abs(v) / self.a_max)) if np.any(v) else 0.0
        q_stop = np.clip(q_cmd + 0.5 * v * t_stop, self.arm.lower, self.arm.upper)
        try:
            if t_stop > 0:
                stop = joint_move(self.arm, q_cmd, q_stop, self.v_max, self.a_max, 100.0,
                                  max(2 * t_stop, 0.02))
                t0 = time.perf_counter()
                for i, q in enumerate(stop.q):
                    wait = t0 + stop.t_s[i] - time.perf_counter()
                    if wait > 0:
                        time.sleep(wait)
                    self._write_goals(self._goal_ticks(q))
            q_hold = self.read_joints()
            self._hold(q_hold)
            return q_hold
        except (DriverError, RobokinError):
            self._hold(q_read)
            return q_read


DEFAULT_BAUDRATE = 1_000_000


def bus_settings(spec: ArmSpec) -> tuple[int, int]:
    """(baud rate, protocol) of the arm's bus: the config's, else 1 Mbps and the servos' own protocol."""
    servos = [j.servo for j in spec.joints if j.servo is not None]
    protocol = spec.bus.protocol or (model(servos[0].model).protocol if servos else 2)
    return spec.bus.baudrate or DEFAULT_BAUDRATE, protocol


def connect(config: str | Path | Arm, *, port: str | None = None, sim: bool = False,
            baudrate: int | None = None, check: bool = True, sim_faults=None, wire_timing: bool = False,
            calibration=None) -> ArmSession:
    """Open a session with the arm of ``config``: on ``port`` (default: the config's ``bus.port``), or on an
    in-process simulated bus built from the config (``sim=True``). Checks every servo (``check``).
    ``calibration``: a servo calibration file (default: the config's ``calibration.file``; False: none)."""
    arm = config if isinstance(config, Arm) else load_arm(config)
    arm = calibrated_arm(arm, calibration)
    spec = arm.spec
    if not any(j.servo for j in spec.joints):
        raise ConfigError("the config names no servos (joints[*].servo): there is nothing to move",
                          path=spec.path, key="joints")
    rate, protocol = bus_settings(spec)
    rate = baudrate or rate
    on_close = None
    sim_bus: SimBus | None = None
    if sim:
        from robokin.simulated import open_sim  # only a simulated session loads the simulator

        port_name, sim_bus, on_close = open_sim(spec, faults=sim_faults, wire_timing=wire_timing)
    else:
        port_name = port or spec.bus.port
        if not port_name:
            raise ConfigError("no port: give --port PATH (or --sim), or set bus.port in the config",
                              path=spec.path, key="bus.port")
    bus = DynamixelBus(port_name, baudrate=rate, protocol=protocol)
    try:
        bus.open()
        session = ArmSession(arm, bus, on_close, sim=sim_bus)
        if check:
            session.check()
    except BaseException:
        bus.close()
        if on_close:
            on_close()
        raise
    return session
