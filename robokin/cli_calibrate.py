"""``robokin calibrate``: find each joint's zero tick, direction and range on the arm, torque off, and keep them in
a calibration file (see :mod:`robokin.calibration`); optionally store them in the servos' EEPROM; check a file
against the servos. Guided (interactive) without ``--step``; one step per command with it."""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from drivers.control_table import Register
from drivers.joints import JointMapping
from robokin.calibration import (
    SERVO_FRAME_REGISTERS,
    STEPS,
    Calibration,
    CalibrationError,
    CalibrationMismatchError,
    JointCalibration,
    RangeTracker,
    check_same_arm,
    config_mapping,
    direction_from_poses,
    full_turn,
    joint_range,
    load_calibration,
    now_iso,
    range_warnings,
    save_calibration,
    servo_frame,
    zero_tick,
)
from robokin.cli_move import MoveCliError
from robokin.config import load_arm_spec
from robokin.console import console
from robokin.session import ArmSession, connect
from robokin.spec import DIRECTION_MIN_MOVE_M, DIRECTION_MIN_MOVE_RAD, ArmSpec, CalibrationPose

SAMPLE_PERIOD_S = 0.02
"""The range step reads every joint about this often (a hand cannot turn a joint half a turn in 20 ms)."""


# ------------------------------------------------------------------------------------------------ helpers
class _Job:
    """One calibrate command: the config (uncalibrated), the session, the file and its state."""

    def __init__(self, spec: ArmSpec, session: ArmSession, path: Path) -> None:
        self.spec = spec
        self.session = session
        self.path = path
        self.base = [config_mapping(spec, i) for i in range(spec.dof)]
        self.cal: Calibration | None = load_calibration(path) if path.exists() else None
        if self.cal is not None:
            check_same_arm(spec, self.cal)
        self.warnings: list[str] = []

    def show(self, i: int) -> Callable[[float], str]:
        j = self.spec.joints[i]
        f = self.spec.angle_unit.to_si if j.is_revolute else self.spec.length_unit.to_si
        unit = self.spec.angle_unit.value if j.is_revolute else self.spec.length_unit.value
        return lambda v: f"{v / f:.4g} {unit}"

    def to_cfg(self, i: int, v: float) -> float:
        j = self.spec.joints[i]
        return round(v / (self.spec.angle_unit.to_si if j.is_revolute else self.spec.length_unit.to_si), 6)

    def mapping(self, i: int, jc: JointCalibration) -> JointMapping:
        return replace(self.base[i], zero_tick=jc.zero_tick, direction=jc.direction)

    def pose(self, name: str | None, index: int) -> CalibrationPose:
        poses = self.spec.calibration.poses
        if name is not None:
            for p in poses:
                if p.name == name:
                    return p
            if not poses and index == 0 and name == "zero":
                return self.zero_pose()
            raise MoveCliError(f"--pose: no pose {name!r}; the config's calibration.poses are: "
                               f"{', '.join(p.name for p in poses) or 'none (the zero pose is every joint at 0)'}", 2)
        if index < len(poses):
            return poses[index]
        if index == 0:
            return self.zero_pose()
        raise MoveCliError(f"{self.spec.path}: calibration.poses declares no second (direction) pose; directions "
                           "come from each joint's servo.direction", 2)

    def zero_pose(self) -> CalibrationPose:
        return CalibrationPose("zero", tuple(0.0 for _ in self.spec.joints), "every joint at its zero")

    def pose_named(self, name: str) -> CalibrationPose:
        if name == "zero" and not any(p.name == "zero" for p in self.spec.calibration.poses):
            return self.zero_pose()
        return self.pose(name, 0)

    def read_ticks(self, samples: int = 5) -> dict[int, int]:
        """Present Position of every servo, the median of a few reads."""
        reads = []
        for _ in range(samples):
            with self.session.lock:
                reads.append(self.session.read_ticks())
        return {sid: round(statistics.median(r[sid] for r in reads)) for sid in self.session.ids}

    def read_frame(self, sid: int, mapping: JointMapping) -> dict[str, int]:
        """The EEPROM values that set the Present Position frame (those the model has)."""
        with self.session.lock:
            return {k: self.session.bus.read(sid, r) for k, r in SERVO_FRAME_REGISTERS.items() if mapping.model.has(r)}

    def fresh(self) -> Calibration:
        """A calibration as the config alone says (zeros, directions, range = the limits)."""
        joints = {}
        for j, m in zip(self.spec.joints, self.base):
            jc = JointCalibration(id=m.servo_id, model=j.servo.model, zero_tick=m.zero, direction=m.direction,
                                  range_ticks=(0, 1))
            joints[j.name] = replace(jc, range_ticks=self.limits_range(len(joints), jc))
        return Calibration(arm=self.spec.name, created=now_iso(), joints=joints, path=str(self.path))

    def limits_range(self, i: int, jc: JointCalibration) -> tuple[int, int]:
        """The configured limits in ticks, rounded outward (the range until the range step records one)."""
        m = self.mapping(i, jc)
        a, b = sorted(m.zero + m.direction * v * m.ticks_per_unit for v in (m.lower, m.upper))
        return math.floor(a), math.ceil(b)

    def save(self, cal: Calibration, step: str | None = None) -> Calibration:
        steps = cal.steps if step is None else tuple(s for s in STEPS if s in cal.steps or s == step)
        cal = replace(cal, steps=steps, created=now_iso(), path=str(self.path))
        save_calibration(cal, self.path)
        self.cal = cal
        return cal


def _add_step(cal: Calibration, joints: dict[str, JointCalibration]) -> Calibration:
    return replace(cal, joints=joints)


# ------------------------------------------------------------------------------------------------ the steps
def step_zero(job: _Job, pose: CalibrationPose) -> Calibration:
    """Each joint's zero tick from the readings at ``pose`` (with the directions known so far)."""
    cal = job.cal or job.fresh()
    ticks = job.read_ticks()
    joints = {}
    for i, j in enumerate(job.spec.joints):
        old = cal.joints[j.name]
        m = job.base[i]
        frame = job.read_frame(m.servo_id, m)
        same_frame = not old.servo or dict(old.servo) == frame
        r = ticks[m.servo_id]
        jc = replace(old, zero_tick=zero_tick(r, pose.joints[i], old.direction, m.ticks_per_unit),
                     readings={pose.name: r}, servo=frame)
        if "range" not in cal.steps or not same_frame:
            jc = replace(jc, range_ticks=job.limits_range(i, jc))
        joints[j.name] = jc
    steps = cal.steps if all(dict(cal.joints[n].servo) == dict(joints[n].servo) for n in joints) else ()
    return job.save(replace(cal, joints=joints, written_to_servos=cal.written_to_servos and bool(steps),
                            steps=steps), "zero")


def _need_zero(job: _Job) -> Calibration:
    cal = job.cal
    if cal is None or "zero" not in cal.steps or any(not jc.readings for jc in cal.joints.values()):
        raise CalibrationError(f"{job.path}: no zero step yet; run 'robokin calibrate CONFIG --step zero' first")
    for i, j in enumerate(job.spec.joints):
        m = job.base[i]
        frame = job.read_frame(m.servo_id, m)
        if frame != dict(cal.joints[j.name].servo):
            raise CalibrationError(f"{j.name}: the servo's EEPROM frame changed since the zero step "
                                   f"({dict(cal.joints[j.name].servo)} → {frame}); run --step zero again")
    return cal


def step_direction(job: _Job, pose: CalibrationPose) -> Calibration:
    """Each joint's direction from the readings at the zero pose and ``pose``; zeros recomputed with it. A
    joint the poses do not move keeps its configured servo.direction. Refuses, naming every joint that moved
    less than a few degrees."""
    cal = _need_zero(job)
    ticks = job.read_ticks()
    joints, refused = {}, []
    for i, j in enumerate(job.spec.joints):
        jc = cal.joints[j.name]
        m = job.base[i]
        zero_name, r1 = next(iter(jc.readings.items()))
        q1 = job.pose_named(zero_name).joints[i]
        dq = pose.joints[i] - q1
        need = DIRECTION_MIN_MOVE_RAD if j.is_revolute else DIRECTION_MIN_MOVE_M
        r2 = ticks[m.servo_id]
        direction = m.direction
        if abs(dq) >= 2 * need:
            try:
                direction = direction_from_poses(j.name, r1, r2, dq, m.ticks_per_unit, full_turn(m.model),
                                                 j.is_revolute, job.show(i))
            except CalibrationError as exc:
                refused.append(str(exc))
                continue
        new = replace(jc, direction=direction, zero_tick=zero_tick(r1, q1, direction, m.ticks_per_unit),
                      readings={zero_name: r1, pose.name: r2})
        if "range" not in cal.steps:
            new = replace(new, range_ticks=job.limits_range(i, new))
        joints[j.name] = new
    if refused:
        raise CalibrationError("; ".join(refused))
    return job.save(_add_step(cal, joints), "direction")


def track_range(job: _Job, stop: Callable[[], bool], show: Callable[[dict[str, RangeTracker]], None] | None = None
                ) -> dict[str, RangeTracker]:
    """Read every joint until ``stop()``, tracking each one's continuous tick range (wrap-aware)."""
    first = job.read_ticks(samples=1)
    trackers = {j.name: RangeTracker(first[m.servo_id], full_turn(m.model)) for j, m in zip(job.spec.joints, job.base)}
    while not stop():
        t0 = time.monotonic()
        ticks = job.read_ticks(samples=1)
        for j, m in zip(job.spec.joints, job.base):
            trackers[j.name].update(ticks[m.servo_id])
        if show is not None:
            show(trackers)
        rest = SAMPLE_PERIOD_S - (time.monotonic() - t0)
        if rest > 0:
            time.sleep(rest)
    return trackers


def step_range(job: _Job, trackers: dict[str, RangeTracker]) -> Calibration:
    """Store the tracked ranges (shifted by whole turns to the zero tick) and collect the warnings."""
    cal = _need_zero(job)
    joints = {}
    for i, j in enumerate(job.spec.joints):
        jc = cal.joints[j.name]
        rng = trackers[j.name].range_near(jc.zero_tick)
        joints[j.name] = replace(jc, range_ticks=rng)
        job.warnings += range_warnings(j.name, job.mapping(i, jc), rng, j.limits, job.show(i))
    return job.save(_add_step(cal, joints), "range")


def write_servos(job: _Job) -> dict[str, dict[str, list[int]]]:
    """Store each joint's frame in its servo's EEPROM (torque off; read before write; only what differs;
    verified by read-back) and the file in that frame. Returns {joint: {register: [old, new]}} of the writes."""
    cal = _need_zero(job)
    frames = {j.name: servo_frame(j.name, cal.joints[j.name], job.mapping(i, cal.joints[j.name]))
              for i, j in enumerate(job.spec.joints)}  # every value checked before anything is written
    bus = job.session.bus
    changed: dict[str, dict[str, list[int]]] = {}
    q_before = _joints_now(job, cal)
    with job.session.lock:
        for j, m in zip(job.spec.joints, job.base):
            sid = m.servo_id
            if bus.read(sid, Register.TORQUE_ENABLE) != 0:
                bus.write(sid, Register.TORQUE_ENABLE, 0)
            for reg, value in frames[j.name].writes.items():
                old = bus.read(sid, reg)
                if old == value:
                    continue
                bus.write(sid, reg, value)
                back = bus.read(sid, reg)
                if back != value:
                    raise CalibrationError(f"{j.name} (servo {sid}): wrote {reg.value} = {value}, read back {back}")
                changed.setdefault(j.name, {})[reg.value] = [old, value]
    new = replace(cal, joints={n: f.joint for n, f in frames.items()}, written_to_servos=True)
    q_after = _joints_now(job, new)
    for i, j in enumerate(job.spec.joints):
        if abs(q_after[i] - q_before[i]) * job.base[i].ticks_per_unit > 2.5:
            raise CalibrationError(f"{j.name}: after writing, the servo reads {job.show(i)(q_after[i])} where it "
                                   f"read {job.show(i)(q_before[i])}; the file was not changed")
    job.save(new)
    return changed


def _joints_now(job: _Job, cal: Calibration) -> list[float]:
    ticks = job.read_ticks(samples=3)
    return [job.mapping(i, cal.joints[j.name]).from_ticks(ticks[job.base[i].servo_id])
            for i, j in enumerate(job.spec.joints)]


def check(job: _Job) -> tuple[list[str], dict[str, Any]]:
    """Differences between the file and the servos: the arm (names, ids, models), present readings inside the
    recorded ranges, the EEPROM frame."""
    if job.cal is None:
        raise CalibrationError(f"{job.path}: no such calibration file (make one with 'robokin calibrate CONFIG')")
    cal = job.cal
    diffs: list[str] = []
    ticks = job.read_ticks(samples=3)
    out: dict[str, Any] = {}
    for i, j in enumerate(job.spec.joints):
        jc, m = cal.joints[j.name], job.base[i]
        r = ticks[m.servo_id]
        lo, hi = jc.range_ticks
        mp = job.mapping(i, jc)
        out[j.name] = {"ticks": r, "range_ticks": [lo, hi], "joint": job.to_cfg(i, mp.from_ticks(r))}
        turn = full_turn(m.model)
        if not lo - 2 <= r <= hi + 2:
            if turn and any(lo - 2 <= r + k * turn <= hi + 2 for k in (-2, -1, 1, 2)):
                diffs.append(f"{j.name}: reads {r} ticks, whole turns off its recorded range [{lo}, {hi}] (the servo "
                             "reset its turn count: torque on in Position Control Mode or a power cycle; "
                             "--write-servos keeps the range inside one turn)")
            else:
                a, b = joint_range(mp, (lo, hi))
                diffs.append(f"{j.name}: reads {r} ticks ({job.show(i)(mp.from_ticks(r))}), outside its recorded "
                             f"range [{lo}, {hi}] ticks ([{job.show(i)(a)}, {job.show(i)(b)}])")
        frame = job.read_frame(m.servo_id, m)
        for key, value in jc.servo.items():
            if frame.get(key) != value:
                diffs.append(f"{j.name} (servo {m.servo_id}): {key} is {frame.get(key)} on the servo, {value} in "
                             "the file")
    return diffs, out


# ------------------------------------------------------------------------------------------------ output
def _summary(job: _Job, cal: Calibration, step: str, pose: str | None, changed: dict | None) -> dict[str, Any]:
    joints = {}
    for i, j in enumerate(job.spec.joints):
        jc = cal.joints[j.name]
        a, b = joint_range(job.mapping(i, jc), jc.range_ticks)
        joints[j.name] = {"id": jc.id, "zero_tick": jc.zero_tick, "direction": jc.direction,
                          "range_ticks": list(jc.range_ticks), "range": [job.to_cfg(i, a), job.to_cfg(i, b)],
                          "readings": dict(jc.readings)}
    return {"step": step, "pose": pose, "file": str(job.path), "steps": list(cal.steps),
            "host_side_only": not cal.written_to_servos, "written": changed, "joints": joints,
            "warnings": job.warnings,
            "units": {"length": job.spec.length_unit.value, "angle": job.spec.angle_unit.value}}


def _print(job: _Job, out: dict[str, Any], as_json: bool) -> None:
    if as_json:
        sys.stdout.write(json.dumps(out, indent=2) + "\n")
        return
    from rich.table import Table

    con = console()
    t = Table(title=f"{job.spec.name}: servo calibration ({', '.join(out['steps']) or 'no steps'} done)",
              title_justify="left")
    for col in ("joint", "id", "zero tick", "direction", "range (ticks)", "range"):
        t.add_column(col, justify="left" if col == "joint" else "right")
    for i, (name, jo) in enumerate(out["joints"].items()):
        unit = out["units"]["angle"] if job.spec.joints[i].is_revolute else out["units"]["length"]
        t.add_row(name, str(jo["id"]), str(jo["zero_tick"]), f"{jo['direction']:+d}",
                  f"[{jo['range_ticks'][0]}, {jo['range_ticks'][1]}]",
                  f"[{jo['range'][0]:.4g}, {jo['range'][1]:.4g}] {unit}")
    con.print(t)
    if out["written"]:
        for name, regs in out["written"].items():
            con.print(f"  wrote {name}: " + ", ".join(f"{r} {a} → {b}" for r, (a, b) in regs.items()))
    if out["host_side_only"]:
        con.print(f"saved {job.path}; host-side only: the servos are unchanged, every robokin command that moves "
                  "the arm applies this file (--calibration, or the config's calibration.file)")
    else:
        con.print(f"saved {job.path}; the servos' EEPROM holds the correction (Homing Offset, Drive Mode, position "
                  "limits)")
    for w in job.warnings:
        print(f"robokin calibrate: warning: {w}", file=sys.stderr)


def _range_table(job: _Job, trackers: dict[str, RangeTracker]) -> Any:
    from rich.table import Table

    t = Table(title="range: move every joint through its whole range; Enter ends", title_justify="left")
    for col in ("joint", "ticks", "min", "max", "now", "min", "max"):
        t.add_column(col, justify="left" if col == "joint" else "right")
    cal = job.cal
    for i, j in enumerate(job.spec.joints):
        tr = trackers[j.name]
        mp = job.mapping(i, cal.joints[j.name]) if cal else job.base[i]
        lo, hi = tr.range_near(mp.zero)
        shift = lo - tr.lo
        show = job.show(i)
        a, b = joint_range(mp, (lo, hi))
        t.add_row(j.name, str(tr.position + shift), str(lo), str(hi), show(mp.from_ticks(tr.position + shift)),
                  show(a), show(b))
    return t


# ------------------------------------------------------------------------------------------------ commands
def _enter_event() -> threading.Event:
    """An event set when a line (Enter) or end of file arrives on stdin."""
    ev = threading.Event()

    def wait() -> None:
        try:
            sys.stdin.readline()
        finally:
            ev.set()
    threading.Thread(target=wait, daemon=True, name="calibrate-enter").start()
    return ev


def _run_range(job: _Job, args: argparse.Namespace) -> Calibration:
    live = None
    if args.duration is not None:
        end = time.monotonic() + args.duration
        stop: Callable[[], bool] = lambda: time.monotonic() >= end  # noqa: E731
    else:
        ev = _enter_event()
        stop = ev.is_set
    if not args.json and console(stderr=True).is_terminal:
        from rich.live import Live

        live = Live(console=console(stderr=True), refresh_per_second=10, transient=False)
        live.start()
    try:
        trackers = track_range(job, stop, (lambda tr: live.update(_range_table(job, tr))) if live else None)
    finally:
        if live is not None:
            live.stop()
    return step_range(job, trackers)


def _ask(message: str) -> None:
    print(message, file=sys.stderr, flush=True)
    if not sys.stdin.readline():
        raise CalibrationError("stdin closed: the guided calibration needs a person at the keyboard "
                               "(scripts: --step zero|direction|range)")


def _pose_text(job: _Job, pose: CalibrationPose) -> str:
    values = ", ".join(f"{j.name} {job.show(i)(pose.joints[i])}" for i, j in enumerate(job.spec.joints))
    return f"pose {pose.name!r}{': ' + pose.say if pose.say else ''} ({values})"


def guided(job: _Job, args: argparse.Namespace) -> Calibration:
    """Steps 1–4 with a person: zero pose, direction pose (if declared), range (Enter ends), save."""
    poses = job.spec.calibration.poses
    p1 = job.pose(None, 0)
    _ask(f"1/4 zero: put the arm in {_pose_text(job, p1)}, then press Enter")
    step_zero(job, p1)
    if len(poses) > 1:
        while True:
            _ask(f"2/4 direction: put the arm in {_pose_text(job, poses[1])}, then press Enter")
            try:
                step_direction(job, poses[1])
                break
            except CalibrationError as exc:
                print(f"robokin calibrate: {exc}; try again", file=sys.stderr)
    else:
        print("2/4 direction: no second pose in the config; directions are each servo.direction", file=sys.stderr)
    print("3/4 range: move every joint slowly through its whole range; press Enter when done", file=sys.stderr)
    cal = _run_range(job, args)
    print(f"4/4 saved {job.path}", file=sys.stderr)
    return cal


def cmd_calibrate(args: argparse.Namespace) -> int:
    _check_args(args)
    spec = load_arm_spec(args.config)
    file = args.calibration or spec.calibration.file
    if not file:
        raise MoveCliError("no calibration file: give --calibration FILE, or set calibration.file in the config", 2)
    with connect(spec.path, port=args.port, sim=args.sim, baudrate=args.baudrate, calibration=False) as session:
        try:
            job = _Job(spec, session, Path(file))
        except CalibrationMismatchError as exc:
            if not args.check:
                raise
            return _report_check(args, [str(exc)], {}, file)
        if args.check:
            diffs, joints = check(job)
            return _report_check(args, diffs, joints, file)
        if not args.json:
            print("robokin calibrate: torque off — support the arm; it moves only by hand", file=sys.stderr)
        session.torque(False)
        step = args.step or ("write-servos" if args.write_servos else "guided")
        pose = None
        if args.step == "zero":
            pose = job.pose(args.pose, 0)
            cal = step_zero(job, pose)
        elif args.step == "direction":
            pose = job.pose(args.pose, 1)
            cal = step_direction(job, pose)
        elif args.step == "range":
            cal = _run_range(job, args)
        elif args.write_servos:
            cal = _need_zero(job)
        else:
            cal = guided(job, args)
        changed = write_servos(job) if args.write_servos else None
        _print(job, _summary(job, job.cal or cal, step, pose.name if pose else None, changed), args.json)
    return 0


def _report_check(args: argparse.Namespace, diffs: list[str], joints: dict, file: str) -> int:
    if args.json:
        sys.stdout.write(json.dumps({"consistent": not diffs, "file": str(file), "differences": diffs,
                                     "joints": joints}, indent=2) + "\n")
    elif diffs:
        for d in diffs:
            print(f"robokin calibrate --check: {d}", file=sys.stderr)
    else:
        print(f"{file}: consistent with the servos (ids, models, readings inside the recorded ranges, EEPROM)")
    return 1 if diffs else 0


def _check_args(args: argparse.Namespace) -> None:
    if args.check and (args.step or args.write_servos):
        raise MoveCliError("--check compares file and servos; it takes no --step or --write-servos", 2)
    if args.pose is not None and args.step not in ("zero", "direction"):
        raise MoveCliError("--pose goes with --step zero or --step direction", 2)
    if args.duration is not None and (args.step != "range" or not args.duration > 0):
        raise MoveCliError("--duration S (> 0) goes with --step range", 2)


def add_calibrate_verbs(sub: Any) -> None:
    c = sub.add_parser(
        "calibrate", help="servo calibration: zero ticks, directions and ranges, torque off",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Find each joint's zero tick, direction and range with torque off, moving the arm by hand, "
                    "and keep them in a calibration file (YAML) that every command moving the arm applies. "
                    "Without --step: guided (1 zero pose, 2 direction pose, 3 range with a live table, Enter "
                    "ends, 4 save). The poses are the config's calibration.poses (default: every joint at 0).",
        epilog="Examples:\n"
               "  robokin calibrate arm.yaml --port /dev/ttyUSB0                       # guided\n"
               "  robokin calibrate arm.yaml --port P --step zero --calibration cal.yaml\n"
               "  robokin calibrate arm.yaml --port P --step direction --calibration cal.yaml\n"
               "  robokin calibrate arm.yaml --port P --step range --duration 30 --calibration cal.yaml\n"
               "  robokin calibrate arm.yaml --port P --write-servos --calibration cal.yaml\n"
               "  robokin calibrate arm.yaml --port P --check --calibration cal.yaml  # exit 0 consistent, 1 not")
    c.add_argument("config", metavar="CONFIG", help="arm config (YAML)")
    where = c.add_mutually_exclusive_group()
    where.add_argument("--port", metavar="PATH", help="serial device or sim-bus link (default: the config's bus.port)")
    where.add_argument("--sim", action="store_true", help="an in-process simulated bus built from the config")
    c.add_argument("--baudrate", type=int, metavar="B", help="bit/s (default: the config's, else 1000000)")
    c.add_argument("--calibration", metavar="FILE", help="the calibration file (default: the config's "
                                                          "calibration.file); each step updates it atomically")
    c.add_argument("--step", choices=STEPS, help="one step: zero (pose 1), direction (pose 2), range")
    c.add_argument("--pose", metavar="NAME", help="the pose of a zero/direction step (default: the first / second)")
    c.add_argument("--duration", type=float, metavar="S", help="range step: sample S seconds (default: until Enter)")
    c.add_argument("--write-servos", action="store_true",
                   help="also store Homing Offset, Drive Mode and position limits in the servos' EEPROM "
                        "(read before write, only what differs, verified); without it the correction is host-side")
    c.add_argument("--check", action="store_true", help="compare file and servos: exit 0 consistent, 1 with what "
                                                        "differs")
    c.add_argument("--json", action="store_true", help="machine-readable output only")
    c.set_defaults(func=cmd_calibrate)
