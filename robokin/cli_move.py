"""CLI verbs that move an arm: ``move``, ``pose``, ``home``, ``torque``. Values in the config's units."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from robokin.console import console
from robokin.doctor import warn_high_latency_once
from robokin.session import (
    DEFAULT_RATE_HZ,
    DEFAULT_TOLERANCE_M,
    ArmSession,
    MotionError,
    MoveInterruptedError,
    MoveReport,
    connect,
)
from robokin.transforms import pose_from_xyz_rpy


class MoveCliError(Exception):
    def __init__(self, message: str, code: int = 1) -> None:
        super().__init__(message)
        self.code = code


def _default_tolerance(args: argparse.Namespace, m_per: float) -> None:
    if args.tolerance is None:
        args.tolerance = DEFAULT_TOLERANCE_M / m_per


def _r(v: float) -> float:
    out = round(float(v), 6)
    return 0.0 if out == 0 else out


def open_session(args: argparse.Namespace) -> ArmSession:
    """The session a verb's arguments name (see :func:`add_session_args`): a served arm (--remote), the
    in-process simulator (--sim) or the port; bad combinations raise :class:`MoveCliError` (exit 2)."""
    if args.sim and args.port:
        raise MoveCliError("give either --port PATH or --sim, not both", 2)
    if getattr(args, "remote", None) or getattr(args, "connect", None):
        from robokin.cli_remote import remote_session

        return remote_session(args)  # type: ignore[return-value]  # the session API, served over Zenoh
    if args.config is None:
        raise MoveCliError("give CONFIG (or --remote KEY for a served arm)", 2)
    mounting = getattr(args, "sim_mounting", None)
    if mounting and not args.sim:
        raise MoveCliError("--sim-mounting needs --sim (it mounts the in-process simulated servos)", 2)
    if not args.sim:
        warn_high_latency_once(args.port)
    session = connect(args.config, port=args.port, sim=args.sim, baudrate=args.baudrate,
                      calibration=getattr(args, "calibration", None), sim_mounting=mounting)
    warn_high_latency_once(session.bus.port_name)  # the config's bus.port; once per process
    return session


def say_setup(args: argparse.Namespace, session: ArmSession) -> None:
    """One stderr line of what the connect-time check set up and noticed (not with --json)."""
    report = session.check_report
    if report is None or args.json or not (report.changed or report.notes):
        return
    print(f"robokin {args.verb}: " + "; ".join([*(f"set {c}" for c in report.changed),
                                                *(f"note: {n}" for n in report.notes)]), file=sys.stderr)


def _check_pace(args: argparse.Namespace, names: tuple[str, ...]) -> None:
    """Pace options must be positive numbers (bad input: exit 2, before anything connects)."""
    for name in names:
        v = getattr(args, name, None)
        if v is not None and not (math.isfinite(v) and v > 0):
            raise MoveCliError(f"--{name} must be a number > 0, got {v}", 2)


def _units(session: ArmSession) -> tuple[float, float, str, str]:
    spec = session.arm.spec
    return spec.length_unit.to_si, spec.angle_unit.to_si, spec.length_unit.value, spec.angle_unit.value


def _joints_out(session: ArmSession, q: np.ndarray) -> list[float]:
    return [_r(v) for v in session.arm.spec.to_config_units(q)]


def _where(session: ArmSession, q: np.ndarray) -> str:
    m_per, _, lu, _ = _units(session)
    p = session.arm.fk(q)[:3, 3] / m_per
    return f"[{', '.join(f'{v:.4g}' for v in p)}] {lu}"


def progress_bar(enabled: bool):
    """(a rich Progress to enter, a callback for the fraction done), or (None, None) when not ``enabled``."""
    if not enabled:
        return None, None
    prog = Progress(TextColumn("moving"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"), TimeElapsedColumn(),
                    console=console(stderr=True), transient=True)
    task = prog.add_task("move", total=1.0)
    return prog, (lambda f: prog.update(task, completed=f))


def _print_joints(con: Any, session: ArmSession, joints_cfg: list[float]) -> None:
    _, _, lu, au = _units(session)
    for i, (name, v) in enumerate(zip(session.arm.joint_names, joints_cfg)):
        unit = au if session.arm.spec.joints[i].is_revolute else lu
        con.print(f"  {name:<16} {v:>10.4g} {unit}")


def _run_motion(args: argparse.Namespace, session: ArmSession, verb: str, motion: Any) -> int:
    """Run ``motion(progress_callback) -> MoveReport`` with a progress bar on a terminal; Ctrl-C → 130 with
    where the arm holds; a stop mid-move → one-line error; else the report."""
    say_setup(args, session)
    prog, cb = progress_bar(not args.json and sys.stderr.isatty())
    try:
        if prog:
            prog.start()
        rep = motion(cb)
    except MoveInterruptedError as exc:
        if prog:
            prog.stop()
        print(f"robokin {verb}: {exc}; joints {_joints_out(session, exc.joints)}", file=sys.stderr)
        return 130
    except MotionError as exc:
        where = f"; last seen at {_where(session, exc.joints)}" if exc.joints is not None else ""
        raise MoveCliError(f"{exc}{where}", 1) from None
    finally:
        if prog:
            prog.stop()
    return _report(args, session, rep, verb)


def move_result(session: ArmSession, rep: MoveReport) -> dict[str, Any]:
    """What ``robokin move --json`` prints for a move's report (config units)."""
    m_per, rad_per, lu, au = _units(session)
    return {
        "reached": bool(rep.reached),
        "joints": _joints_out(session, rep.joints),
        "position": [_r(v / m_per) for v in rep.position_m],
        "error": _r(rep.error_m / m_per),
        "duration_s": _r(rep.duration_s),
        "target": [_r(v / m_per) for v in rep.target_m],
        "orientation_error": None if rep.orientation_error_rad is None else _r(rep.orientation_error_rad / rad_per),
        "rate_hz": rep.rate_hz, "achieved_rate_hz": _r(rep.achieved_rate_hz), "cycles": rep.cycles,
        "first_motion_s": _r(rep.first_motion_s), "port": session.bus.port_name,
        "units": {"length": lu, "angle": au},
    }


def _report(args: argparse.Namespace, session: ArmSession, rep: MoveReport, verb: str) -> int:
    out = move_result(session, rep)
    lu = out["units"]["length"]
    if args.json:
        sys.stdout.write(json.dumps(out, indent=2) + "\n")
    else:
        con = console()
        state = "reached" if rep.reached else "did NOT reach"
        con.print(f"{session.arm.name}: {state} [{', '.join(f'{v:.4g}' for v in out['position'])}] {lu} "
                  f"(error {out['error']:.3g} {lu}, {rep.duration_s:.2f} s, {rep.cycles} waypoints at "
                  f"{rep.achieved_rate_hz:.0f} Hz)")
        _print_joints(con, session, out["joints"])
    if not rep.reached:
        print(f"robokin {verb}: the tool stopped {out['error']:.3g} {lu} from the target (tolerance "
              f"{args.tolerance:g} {lu}){_short_of_goal(session, rep)}", file=sys.stderr)
        return 1
    return 0


def _short_of_goal(session: ArmSession, rep: MoveReport) -> str:
    """'; joint X (servo N) stopped D short of its goal' for the joint furthest from where the plan put it."""
    if rep.goal_joints is None:
        return ""
    ticks = np.abs(rep.joints - rep.goal_joints) * np.array([m.ticks_per_unit for m in session.mappings])
    j = int(np.argmax(ticks))
    if ticks[j] < 3:
        return ""
    spec = session.arm.spec
    unit = spec.angle_unit if spec.joints[j].is_revolute else spec.length_unit
    gap = abs(rep.joints[j] - rep.goal_joints[j]) / unit.to_si
    return (f"; joint {spec.joints[j].name!r} (servo {session.ids[j]}) stopped {gap:.3g} {unit.value} short of its "
            "goal (held by a servo limit, an obstacle or a weak supply?)")


def cmd_move(args: argparse.Namespace) -> int:
    import time

    t_start = time.perf_counter()
    for name, values in (("target", [args.x, args.y, args.z]), ("--rpy", args.rpy or [])):
        if not all(math.isfinite(v) for v in values):
            raise MoveCliError(f"{name}: values must be finite numbers", 2)
    _check_pace(args, ("speed", "duration", "rate", "tolerance"))
    with open_session(args) as session:
        m_per, rad_per, _, _ = _units(session)
        _default_tolerance(args, m_per)
        p = np.array([args.x, args.y, args.z]) * m_per
        target = pose_from_xyz_rpy(p, np.array(args.rpy) * rad_per) if args.rpy else p
        speed = args.speed * m_per if args.speed else None
        if not isinstance(session, ArmSession):  # a served arm (--remote) plans on its server
            return _run_motion(args, session, "move", lambda cb: session.move_to(
                target, linear=args.linear, rate_hz=args.rate, duration_s=args.duration, speed_m_s=speed,
                tolerance_m=args.tolerance * m_per, progress=cb, t_start=t_start))
        q_now = session.read_joints()
        _, traj = session.plan_to(target, q_now, linear=args.linear, rate_hz=args.rate,
                                  duration_s=args.duration, speed_m_s=speed)
        return _run_motion(args, session, "move", lambda cb: session.follow(
            traj, target, tolerance_m=args.tolerance * m_per, rate_hz=args.rate, progress=cb, t_start=t_start))


def pose_result(session: ArmSession, q: np.ndarray) -> dict[str, Any]:
    """What ``robokin pose --json`` prints for joints ``q`` (rad / m)."""
    m_per, _, lu, au = _units(session)
    T = session.arm.fk(q)
    return {"joints": _joints_out(session, q), "position": [_r(v / m_per) for v in T[:3, 3]],
            "rotation": [[_r(v) for v in row] for row in T[:3, :3]], "units": {"length": lu, "angle": au}}


def cmd_pose(args: argparse.Namespace) -> int:
    with open_session(args) as session:
        out = pose_result(session, session.read_joints())
        lu = out["units"]["length"]
        if args.json:
            sys.stdout.write(json.dumps(out, indent=2) + "\n")
            return 0
        say_setup(args, session)
        con = console()
        con.print(f"{session.arm.name}: tool at [{', '.join(f'{v:.4g}' for v in out['position'])}] {lu}")
        _print_joints(con, session, out["joints"])
    return 0


def cmd_home(args: argparse.Namespace) -> int:
    _check_pace(args, ("duration", "rate", "tolerance"))
    with open_session(args) as session:
        m_per = session.arm.spec.length_unit.to_si
        _default_tolerance(args, m_per)
        return _run_motion(args, session, "home", lambda cb: session.move_joints(
            session.arm.home_q(), rate_hz=args.rate, duration_s=args.duration, tolerance_m=args.tolerance * m_per,
            progress=cb))


def cmd_torque(args: argparse.Namespace) -> int:
    with open_session(args) as session:
        on = args.state == "on"
        if not on:
            print("robokin torque: torque off — a raised arm will fall; support it", file=sys.stderr)
        session.torque(on)
        say_setup(args, session)
        if args.json:
            sys.stdout.write(json.dumps({"torque": on, "ids": session.ids}) + "\n")
        else:
            print(f"{session.arm.name}: torque {'on' if on else 'off'} for servos {', '.join(map(str, session.ids))}")
    return 0


CALIBRATION_HELP = "servo calibration file (default: the config's calibration.file; see 'robokin calibrate')"


def add_arm_args(p: argparse.ArgumentParser, *, config_optional: bool = False,
                 calibration_help: str = CALIBRATION_HELP) -> argparse._MutuallyExclusiveGroup:
    """CONFIG, ``--port PATH | --sim``, ``--baudrate`` and ``--calibration``: what every verb that opens an arm
    takes (move, pose, home, torque, calibrate, panel, serve, …). Returns the port/sim group (for ``--remote``)."""
    p.add_argument("config", metavar="CONFIG", nargs="?" if config_optional else None,
                   help="arm config (YAML)" + ("; optional with --remote" if config_optional else ""))
    where = p.add_mutually_exclusive_group()
    where.add_argument("--port", metavar="PATH", help="serial device or sim-bus link (default: the config's bus.port)")
    where.add_argument("--sim", action="store_true", help="an in-process simulated bus built from the config")
    p.add_argument("--baudrate", type=int, metavar="B", help="bit/s (default: the config's, else 1000000)")
    p.add_argument("--calibration", metavar="FILE", help=calibration_help)
    return where


def add_sim_mounting_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sim-mounting", metavar="M.yaml", help="with --sim: mount the simulated servos as M.yaml "
                                                            "says (joints: {NAME: {zero_tick, direction}})")


def add_session_args(p: argparse.ArgumentParser) -> None:
    """:func:`add_arm_args` (CONFIG optional), ``--remote KEY`` / ``--connect EP`` (a served arm), ``--json`` and
    ``--sim-mounting``: the arguments of the verbs :func:`open_session` opens an arm for."""
    where = add_arm_args(p, config_optional=True)
    where.add_argument("--remote", metavar="KEY", help="an arm served by 'robokin serve' (e.g. robokin/omx)")
    p.add_argument("--connect", metavar="ENDPOINT", action="append",
                   help="with --remote: where the server listens (default tcp/127.0.0.1:7447; repeatable)")
    p.add_argument("--json", action="store_true", help="machine-readable output only")
    add_sim_mounting_arg(p)


def add_move_verbs(sub: Any) -> None:
    m = sub.add_parser("move", help="put the tool at X Y Z (and --rpy): IK, plan, stream, verify",
                       description="Move the tool to X Y Z (config units), position-only unless --rpy gives the "
                                   "orientation. Reads the servos, solves IK from where the arm is, plans a "
                                   "synchronised minimum-jerk move (or --linear: a straight line) inside the "
                                   "velocity, acceleration and joint limits, then streams it and verifies "
                                   "arrival from the read-back positions. Nothing moves if any step before "
                                   "streaming fails. Ctrl-C stops smoothly and holds (exit 130).")
    add_session_args(m)
    m.add_argument("x", metavar="X", type=float)
    m.add_argument("y", metavar="Y", type=float)
    m.add_argument("z", metavar="Z", type=float)
    m.add_argument("--rpy", metavar=("R", "P", "Y"), type=float, nargs=3, help="tool orientation (config angles)")
    pace = m.add_mutually_exclusive_group()
    pace.add_argument("--speed", type=float, metavar="V", help="tool speed, config length unit per second")
    pace.add_argument("--duration", type=float, metavar="S", help="move time in s (refused if the limits need more)")
    m.add_argument("--linear", action="store_true", help="a straight Cartesian line (IK along it)")
    m.add_argument("--rate", type=float, default=DEFAULT_RATE_HZ, metavar="HZ", help="streaming rate (default 100)")
    m.add_argument("--tolerance", type=float, metavar="LEN",
                   help="arrival tolerance in the config's length unit (default: 2 mm)")
    m.set_defaults(func=cmd_move)

    p = sub.add_parser("pose", help="read the joints and print them with the tool position",
                       description="Read every joint's present position and print the joints and the tool pose.")
    add_session_args(p)
    p.set_defaults(func=cmd_pose)

    h = sub.add_parser("home", help="move every joint to zero (clamped into its limits)",
                       description="A joint-space move to zero joints (clamped into the limits).")
    add_session_args(h)
    h.add_argument("--duration", type=float, metavar="S")
    h.add_argument("--rate", type=float, default=DEFAULT_RATE_HZ, metavar="HZ")
    h.add_argument("--tolerance", type=float, metavar="LEN", help="arrival tolerance (default: 2 mm)")
    h.set_defaults(func=cmd_home)

    t = sub.add_parser("torque", help="torque on (Goal = Present first, nothing jumps) or off",
                       description="Torque on for every joint (after setting Goal = Present, so nothing jumps) "
                                   "or off (a raised arm falls).")
    t.add_argument("state", choices=("on", "off"))
    add_session_args(t)
    t.set_defaults(func=cmd_torque)

